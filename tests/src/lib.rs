//! Integration tests live in `tests/tests/`; they need the packaged FMUs
//! (`cargo xtask fmus`) and, for the fmpy cross-checks, the test venv — `cargo xtask test`
//! provides both.
