//! Shared by the CLI test binaries.

/// Under `cargo xtask test` (PROPER_STRICT set) a missing prerequisite fails the test
/// instead of skipping it, so CI cannot pass by running nothing.
macro_rules! skip_or_fail {
    ($($arg:tt)*) => {{
        if std::env::var_os("PROPER_STRICT").is_some() {
            panic!($($arg)*);
        }
        eprintln!($($arg)*);
    }};
}
