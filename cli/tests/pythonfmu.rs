//! A third-party FMU: built in the test from a small Python slave with pythonfmu (pinned
//! in the test venv) and run inside a system next to our Rotor FMU.
//!
//! pythonfmu binaries call into libpython without linking it; `proper` is not a Python
//! host, so when loading fails on a missing Python symbol it runs itself again with
//! `LD_PRELOAD` set to the libpython of `$PROPER_PYTHON` (or `python3`); an isolated
//! unit's host process preloads it itself, with the same results bit for bit. Both paths
//! and the messages when no Python can be found are tested.
//!
//! Needs `PROPER_PYTHON` (or `PROPER_VENV`) with pythonfmu, and the FMUs; skipped otherwise.

use std::path::{Path, PathBuf};
use std::process::Command;

fn python() -> Option<PathBuf> {
    let p = std::env::var_os("PROPER_PYTHON")
        .map(PathBuf::from)
        .or_else(|| std::env::var_os("PROPER_VENV").map(|v| Path::new(&v).join("bin/python")));
    if p.is_none() {
        skip_or_fail!(
            "skipping the pythonfmu test: set PROPER_PYTHON (or PROPER_VENV) to a python with pythonfmu"
        );
    }
    p
}

fn rotor() -> Option<PathBuf> {
    let dir = std::env::var_os("PROPER_FMUS")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../target/fmus"));
    let f = dir.join("Rotor.fmu");
    if f.exists() {
        Some(std::fs::canonicalize(f).unwrap())
    } else {
        skip_or_fail!(
            "skipping the pythonfmu test: no Rotor.fmu in {} (run `cargo xtask fmus`)",
            dir.display()
        );
        None
    }
}

const SLAVE: &str = r#"
from pythonfmu import Fmi2Causality, Fmi2Slave, Real


class PyGain(Fmi2Slave):
    """y = k * u (updated at the end of each step) and the integral of u."""

    author = "proper tests"
    description = "third-party test slave"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.k = 2.0
        self.u = 0.0
        self.y = 0.0
        self.integral = 0.0
        self.register_variable(Real("k", causality=Fmi2Causality.parameter, variability="tunable"))
        self.register_variable(Real("u", causality=Fmi2Causality.input))
        self.register_variable(Real("y", causality=Fmi2Causality.output))
        self.register_variable(Real("integral", causality=Fmi2Causality.output))

    def do_step(self, current_time, step_size):
        self.integral += self.u * step_size
        self.y = self.k * self.u
        return True
"#;

const SYSTEM: &str = r#"
[experiment]
stop_time = 2.0
step = 0.01
[[units]]
name = "Py"
fmu = "PyGain.fmu"
parameters = { k = 0.5 }
[[units]]
name = "Rotor"
fmu = "ROTOR"
parameters = { J = 0.5, b = 0.5 }
[[tables]]
name = "drive"
file = "u.csv"
[[connections]]
from = "drive.u"
to = "Py.u"
[[connections]]
from = "Py.y"
to = "Rotor.torque"
"#;

#[test]
fn a_pythonfmu_unit_runs_inside_a_system() {
    let (Some(py), Some(rotor)) = (python(), rotor()) else {
        return;
    };
    let d = tempfile::tempdir().unwrap();
    std::fs::write(d.path().join("PyGain.py"), SLAVE).unwrap();
    let o = Command::new(&py)
        .args(["-m", "pythonfmu", "build", "-f", "PyGain.py"])
        .current_dir(d.path())
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "pythonfmu build failed: {}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    std::fs::write(d.path().join("u.csv"), "time,u\n0,2\n10,2\n").unwrap();
    std::fs::write(
        d.path().join("system.toml"),
        SYSTEM.replace("ROTOR", rotor.to_str().unwrap()),
    )
    .unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_proper"))
        .args(["run", "system.toml", "--out", "out"])
        .env("PROPER_PYTHON", &py)
        .env_remove("LD_PRELOAD")
        .env_remove("PROPER_PRELOADED")
        .current_dir(d.path())
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "proper run failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let text = std::fs::read_to_string(d.path().join("out/results.csv")).unwrap();
    let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    let last: Vec<f64> = text
        .lines()
        .last()
        .unwrap()
        .split(',')
        .map(|x| x.parse().unwrap())
        .collect();
    let col = |n: &str| {
        last[header
            .iter()
            .position(|h| *h == n)
            .unwrap_or_else(|| panic!("no {n} in {header:?}"))]
    };
    assert!(
        (col("Py.integral") - 4.0).abs() < 1e-9,
        "integral of u = 2 over 2 s"
    );
    assert!((col("Py.y") - 1.0).abs() < 1e-12, "y = k u = 0.5 * 2");
    // Gauss-Seidel steps Py before the Rotor, so the Rotor sees y = 1 N.m from the first
    // step on: speed = 2 (1 - exp(-t)) with J / b = 1 s.
    let exact = 2.0 * (1.0 - (-2.0f64).exp());
    assert!(
        (col("Rotor.speed") - exact).abs() < 1e-6,
        "speed {} vs {exact}",
        col("Rotor.speed")
    );

    // Isolated, the unit's host process preloads libpython itself: with PROPER_PRELOADED
    // set, proper could not run itself again, so this passes only if it never needs to.
    // The results are those of the in-process run bit for bit.
    let o = Command::new(env!("CARGO_BIN_EXE_proper"))
        .args(["run", "system.toml", "--isolate=Py", "--out", "isolated"])
        .env("PROPER_PYTHON", &py)
        .env("PROPER_PRELOADED", "1")
        .env_remove("LD_PRELOAD")
        .current_dir(d.path())
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "proper run --isolate failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let isolated = std::fs::read_to_string(d.path().join("isolated/results.csv")).unwrap();
    assert_eq!(isolated, text, "isolated and in-process results differ");
    // Without a Python to find libpython, the isolated unit says what to do too.
    let o = Command::new(env!("CARGO_BIN_EXE_proper"))
        .args(["run", "system.toml", "--isolate=Py", "--out", "isolated"])
        .env("PROPER_PYTHON", "/nonexistent/python")
        .env_remove("LD_PRELOAD")
        .current_dir(d.path())
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        e.contains("unit 'Py': cannot load")
            && e.contains("undefined symbol")
            && e.contains("hint: this FMU needs libpython"),
        "{e}"
    );

    // Without a Python to find libpython, the error says what to do.
    let o = Command::new(env!("CARGO_BIN_EXE_proper"))
        .args(["run", "system.toml", "--out", "out"])
        .env("PROPER_PYTHON", "/nonexistent/python")
        .env_remove("LD_PRELOAD")
        .current_dir(d.path())
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        e.contains("undefined symbol")
            && e.contains("hint: this FMU needs libpython")
            && e.contains("LD_PRELOAD=/path/to/libpython3.X.so"),
        "{e}"
    );
}
