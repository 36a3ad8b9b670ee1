//! The driver has no energy elements: it is a controller, it only sends pedal commands.

use energy::ElementSpec;

/// No elements (the unit's `energy()` annotation is `None`).
pub const ELEMENTS: [ElementSpec; 0] = [];
