//! Packs a built shared library and its description into a `.fmu` (in progress).
