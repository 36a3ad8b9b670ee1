//! The crate's integration tests, one module per file, built as one test binary
//! (each binary would otherwise compile and link the workspace again).

mod errors;
mod fmpy_xsd;
mod real_files;
mod regenerate;
mod robustness;
mod round_trip;
mod validate;
