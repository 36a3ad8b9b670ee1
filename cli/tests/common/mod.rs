//! Shared by the CLI test binaries.

/// Under `cargo xtask test` (PROPER_STRICT set) a missing prerequisite fails the test
/// instead of skipping it, so CI cannot pass by running nothing.
#[allow(unused_macros)] // Not every test binary skips.
macro_rules! skip_or_fail {
    ($($arg:tt)*) => {{
        if std::env::var_os("PROPER_STRICT").is_some() {
            panic!($($arg)*);
        }
        eprintln!($($arg)*);
    }};
}

/// Runs the `proper` binary with `args` in `dir`.
#[allow(dead_code)] // Not every test binary runs it this way.
pub fn proper(args: &[&str], dir: &std::path::Path) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_proper"))
        .args(args)
        .current_dir(dir)
        .output()
        .expect("run proper")
}

/// Runs the `proper` binary with `args` in the test's working directory.
#[allow(dead_code)]
pub fn proper_here(args: &[&str]) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_proper"))
        .args(args)
        .output()
        .expect("run proper")
}

/// Standard output then standard error of a run, as text.
#[allow(dead_code)]
pub fn text(o: &std::process::Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

/// The repository's root.
#[allow(dead_code)]
pub fn root() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// The standard error of a run, as text.
#[allow(dead_code)]
pub fn stderr(o: &std::process::Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// A CSV of numbers (results.csv): its header and its rows.
#[allow(dead_code)]
pub fn read_csv(path: &std::path::Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header = lines
        .next()
        .unwrap()
        .split(',')
        .map(str::to_string)
        .collect();
    let rows = lines
        .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
        .collect();
    (header, rows)
}
