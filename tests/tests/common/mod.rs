//! Locating the packaged FMUs and the Python test venv.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::Command;

use fmu_import::{Fmu, Instance};

/// Folder of the packaged FMUs: `$PROPER_FMUS`, else `<workspace>/target/fmus`.
pub fn fmu_dir() -> PathBuf {
    std::env::var_os("PROPER_FMUS")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../target/fmus"))
}

/// Path of a packaged FMU; fails with instructions when it was not built.
pub fn fmu(name: &str) -> PathBuf {
    let path = fmu_dir().join(format!("{name}.fmu"));
    assert!(
        path.is_file(),
        "{} not found: run `cargo xtask fmus` (or the whole suite with `cargo xtask test`)",
        path.display()
    );
    path
}

/// Every packaged FMU.
pub fn all_fmus() -> Vec<PathBuf> {
    let mut list: Vec<PathBuf> = std::fs::read_dir(fmu_dir())
        .unwrap_or_else(|e| panic!("{}: {e}; run `cargo xtask fmus`", fmu_dir().display()))
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "fmu"))
        .collect();
    list.sort();
    assert!(
        !list.is_empty(),
        "no FMUs in {}: run `cargo xtask fmus`",
        fmu_dir().display()
    );
    list
}

/// The venv's python (`$PROPER_PYTHON`, else `<workspace>/target/venv/bin/python`).
pub fn python() -> PathBuf {
    let path = std::env::var_os("PROPER_PYTHON")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../target/venv/bin/python"));
    assert!(
        path.exists(),
        "{} not found: run `cargo xtask venv` (or `cargo xtask test`)",
        path.display()
    );
    path
}

/// Runs a Python script of `tests/python/` with the venv; returns stdout, failing with
/// its stderr.
pub fn run_python(script: &str, args: &[&str]) -> String {
    let script = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("python")
        .join(script);
    let out = Command::new(python())
        .arg(&script)
        .args(args)
        .output()
        .expect("python starts");
    assert!(
        out.status.success(),
        "{} failed: {}\n{}",
        script.display(),
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).expect("utf-8 output")
}

/// An initialized instance with the given Real start values.
pub fn start(fmu: &Fmu, name: &str, starts: &[(&str, f64)]) -> Instance {
    let mut inst = fmu.instantiate(name, false).expect("instantiate");
    for (var, value) in starts {
        let vr = fmu
            .value_reference(var)
            .unwrap_or_else(|| panic!("no variable {var}"));
        inst.set_real(&[vr], &[*value]).expect("set start value");
    }
    inst.setup_experiment(None, 0.0, None).expect("setup");
    inst.enter_initialization_mode().expect("enter init");
    inst.exit_initialization_mode().expect("exit init");
    inst
}

/// Simulates with a fixed step, recording the given Real variables at every
/// communication point (t = n h), like `fmpy simulate` with output_interval = h.
pub fn simulate(
    fmu: &Fmu,
    starts: &[(&str, f64)],
    vars: &[&str],
    stop: f64,
    h: f64,
) -> Vec<Vec<f64>> {
    let mut inst = start(fmu, "sim", starts);
    let vrs = fmu.resolve(vars).expect("variables exist");
    let n = (stop / h).round() as usize;
    let mut rows = Vec::with_capacity(n + 1);
    let mut row = vec![0.0; vrs.len()];
    for k in 0..=n {
        let t = k as f64 * h;
        inst.get_real(&vrs, &mut row).expect("get");
        let mut full = vec![t];
        full.extend_from_slice(&row);
        rows.push(full);
        if k < n {
            inst.do_step(t, h, true).expect("step");
        }
    }
    rows
}
