//! The crate's integration tests, one module per file, built as one test binary
//! (each binary would otherwise compile and link the workspace again).

mod c_host;
mod common;
mod convergence;
mod fmpy;
mod golden;
mod quoted_figures;
mod reduce;
mod regenerate;
mod roundtrip;
mod semitrailer;
mod ssp;
mod static_check;
mod truck;
