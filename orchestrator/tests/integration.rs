//! The crate's integration tests, one module per file, built as one test binary
//! (each binary would otherwise compile and link the workspace again).

mod common;
mod fmus;
mod hardening;
mod load_errors;
mod master;
mod run_end;
