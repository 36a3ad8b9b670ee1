//! Cross-validation against fmpy (the pinned one in the test venv): the same FMU, inputs,
//! start values, step and output grid under `proper simulate` and `fmpy.simulate_fmu`
//! agree to 1e-12.
//!
//! Needs `PROPER_PYTHON` (a python with fmpy and numpy; `cargo xtask test` sets it) or
//! `PROPER_VENV` (its `bin/python` is used), and the FMUs (`PROPER_FMUS` or `target/fmus`).
//! Without them the test prints why and returns.

use std::path::{Path, PathBuf};
use std::process::Command;

fn python() -> Option<PathBuf> {
    if let Some(p) = std::env::var_os("PROPER_PYTHON") {
        return Some(PathBuf::from(p));
    }
    if let Some(v) = std::env::var_os("PROPER_VENV") {
        return Some(Path::new(&v).join("bin/python"));
    }
    skip_or_fail!(
        "skipping the fmpy cross-validation: set PROPER_PYTHON (or PROPER_VENV) to a python with fmpy"
    );
    None
}

fn fmus() -> Option<PathBuf> {
    let dir = std::env::var_os("PROPER_FMUS")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../target/fmus"));
    if dir.join("Rotor.fmu").exists() {
        Some(dir)
    } else {
        skip_or_fail!(
            "skipping the fmpy cross-validation: no Rotor.fmu in {} (run `cargo xtask fmus`)",
            dir.display()
        );
        None
    }
}

const FMPY_SCRIPT: &str = r#"
import sys, numpy as np
from fmpy import simulate_fmu
fmu, out = sys.argv[1], sys.argv[2]
inp = np.array([(0.0, 0.0), (1.0, 1.0), (3.0, -0.5), (5.0, -0.5)], dtype=[('time', np.float64), ('torque', np.float64)])
r = simulate_fmu(fmu, stop_time=5.0, step_size=0.01, output_interval=0.01, input=inp,
                 start_values={'b': 0.3, 'J': 0.4}, output=['speed', 'angle', 'port_energy'])
with open(out, 'w') as f:
    f.write('time,speed,angle,port_energy\n')
    for row in r:
        f.write(','.join(repr(float(x)) for x in row) + '\n')
"#;

fn read(path: &Path) -> Vec<Vec<f64>> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
        .collect()
}

#[test]
fn proper_simulate_agrees_with_fmpy_to_1e_12() {
    let (Some(py), Some(fmus)) = (python(), fmus()) else {
        return;
    };
    let d = tempfile::tempdir().unwrap();
    let fmu = std::fs::canonicalize(fmus.join("Rotor.fmu")).unwrap();
    std::fs::write(d.path().join("fm.py"), FMPY_SCRIPT).unwrap();
    let o = Command::new(&py)
        .arg("fm.py")
        .arg(&fmu)
        .arg("fmpy.csv")
        .current_dir(d.path())
        .output()
        .expect("run python");
    assert!(
        o.status.success(),
        "fmpy failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    std::fs::write(
        d.path().join("tq.csv"),
        "time,torque\n0,0\n1,1\n3,-0.5\n5,-0.5\n",
    )
    .unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_proper"))
        .args([
            "simulate",
            fmu.to_str().unwrap(),
            "--input",
            "tq.csv",
            "--stop-time",
            "5",
            "--step",
            "0.01",
            "--output-interval",
            "0.01",
        ])
        .args([
            "--start",
            "b=0.3",
            "--start",
            "J=0.4",
            "--record",
            "speed",
            "--record",
            "angle",
            "--record",
            "port_energy",
            "--out",
            "proper.csv",
            "-q",
        ])
        .current_dir(d.path())
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "proper failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let (a, b) = (
        read(&d.path().join("fmpy.csv")),
        read(&d.path().join("proper.csv")),
    );
    assert_eq!(a.len(), 501);
    assert_eq!(a.len(), b.len());
    let mut worst: f64 = 0.0;
    for (x, y) in a.iter().zip(&b) {
        for (u, v) in x.iter().zip(y) {
            worst = worst.max((u - v).abs());
        }
    }
    eprintln!("max |proper - fmpy| over 501 rows x 4 columns: {worst:.3e}");
    assert!(worst <= 1e-12, "proper and fmpy differ by {worst}");
    // The run did something: the rotor turned.
    assert!(b.last().unwrap()[2].abs() > 0.1);
}

/// The two-rotor chain of `systems/examples/two-rotors` under fmpy's SSP runner and
/// `proper run` (Jacobi): the script builds the .ssp, runs both and compares.
#[test]
fn proper_run_jacobi_agrees_with_fmpy_ssp_runner() {
    let (Some(py), Some(fmus)) = (python(), fmus()) else {
        return;
    };
    let script =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../systems/examples/two-rotors/compare.py");
    let o = Command::new(&py)
        .arg(&script)
        .arg("--fmu")
        .arg(fmus.join("Rotor.fmu"))
        .arg("--proper")
        .arg(env!("CARGO_BIN_EXE_proper"))
        .args(["--stop-time", "2", "--tol", "1e-12"])
        .output()
        .expect("run python");
    let out = String::from_utf8_lossy(&o.stdout);
    eprintln!("{out}{}", String::from_utf8_lossy(&o.stderr));
    assert!(
        o.status.success() && out.contains("agree"),
        "fmpy SSP and proper disagree:\n{out}"
    );
}

/// `results.csv` of `proper run` reads back with fmpy's own CSV reader, names intact.
#[test]
fn fmpy_reads_proper_results() {
    let (Some(py), Some(fmus)) = (python(), fmus()) else {
        return;
    };
    let d = tempfile::tempdir().unwrap();
    let system = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../systems/examples/two-rotors/system.toml"),
    )
    .unwrap()
    .replace(
        "../../../target/fmus/Rotor.fmu",
        std::fs::canonicalize(fmus.join("Rotor.fmu"))
            .unwrap()
            .to_str()
            .unwrap(),
    );
    std::fs::write(d.path().join("system.toml"), system).unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_proper"))
        .args([
            "run",
            "system.toml",
            "--stop-time",
            "1",
            "--out",
            "out",
            "-q",
        ])
        .current_dir(d.path())
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let script = "from fmpy.util import read_csv\nr = read_csv('out/results.csv')\nprint(','.join(r.dtype.names))\nprint(len(r), repr(float(r['R2.speed'][-1])))\n";
    let o = Command::new(&py)
        .args(["-c", script])
        .current_dir(d.path())
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "fmpy could not read results.csv: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let out = String::from_utf8_lossy(&o.stdout);
    let mut lines = out.lines();
    assert_eq!(lines.next().unwrap(), "time,R1.speed,R2.speed");
    let text = std::fs::read_to_string(d.path().join("out/results.csv")).unwrap();
    let last: f64 = text
        .lines()
        .last()
        .unwrap()
        .split(',')
        .nth(2)
        .unwrap()
        .parse()
        .unwrap();
    let (rows, value) = lines.next().unwrap().split_once(' ').unwrap();
    assert_eq!(rows, "1001");
    assert_eq!(
        value.parse::<f64>().unwrap(),
        last,
        "fmpy reads the same number"
    );
}
