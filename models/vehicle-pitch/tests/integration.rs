//! The crate's integration tests, one module per file, built as one test binary
//! (each binary would otherwise compile and link the optimised physics again).

mod fmu;
mod kernel;
mod physics;
mod support;
