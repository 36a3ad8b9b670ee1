//! The `proper` binary end to end: help texts, inspect, validate, simulate, run, plot,
//! every bad-input case with its message and exit code, and the output-folder policy.
//!
//! Tests that need our FMUs look in `$PROPER_FMUS` (set by `cargo xtask test`) or in
//! `target/fmus/`; without them they print why and return.

use std::path::{Path, PathBuf};
use std::process::Output;

use crate::common::{proper, read_csv, stderr};
fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn fmus() -> Option<PathBuf> {
    let dir = std::env::var_os("PROPER_FMUS")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../target/fmus"));
    if dir.join("Rotor.fmu").exists() && dir.join("Dahlquist.fmu").exists() {
        Some(std::fs::canonicalize(dir).unwrap())
    } else {
        skip_or_fail!(
            "skipping: no Rotor.fmu/Dahlquist.fmu in {} (run `cargo xtask fmus` or set PROPER_FMUS)",
            dir.display()
        );
        None
    }
}

macro_rules! need_fmus {
    () => {
        match fmus() {
            Some(d) => d,
            None => return,
        }
    };
}

fn code(o: &Output) -> i32 {
    o.status.code().expect("exit code")
}

fn tmp() -> tempfile::TempDir {
    tempfile::tempdir().unwrap()
}

#[test]
fn help_texts_open_with_examples_and_list_exit_codes() {
    let d = tmp();
    for sub in [
        vec!["--help"],
        vec!["run", "--help"],
        vec!["simulate", "--help"],
        vec!["inspect", "--help"],
        vec!["validate", "--help"],
        vec!["plot", "--help"],
    ] {
        let o = proper(&sub, d.path());
        assert_eq!(code(&o), 0);
        let text = stdout(&o);
        assert!(
            text.starts_with("Example"),
            "{sub:?} help must open with examples:\n{text}"
        );
        assert!(
            text.contains("Exit codes:") && text.contains("bad input or usage"),
            "{sub:?}"
        );
    }
    let o = proper(&["run"], d.path());
    assert_eq!(code(&o), 2, "usage errors exit 2");
}

#[test]
fn inspect_and_validate() {
    let f = need_fmus!();
    let d = tmp();
    let o = proper(
        &["inspect", f.join("Rotor.fmu").to_str().unwrap()],
        d.path(),
    );
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    let s = stdout(&o);
    assert!(s.contains("model        Rotor"), "{s}");
    assert!(s.contains("get/set FMU state      yes"), "{s}");
    assert!(s.contains("N.m.s/rad"), "{s}");
    assert!(s.contains("Rotor\\J") && s.contains("inertia"), "{s}");
    assert!(
        s.contains("shaft") && s.contains("effort torque") && s.contains("flow speed"),
        "{s}"
    );
    let o = proper(
        &["validate", f.join("Rotor.fmu").to_str().unwrap()],
        d.path(),
    );
    assert_eq!(code(&o), 0, "{}{}", stdout(&o), stderr(&o));
    // A broken description: problems listed, exit 1.
    let xml =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/bad_port.xml"))
            .unwrap();
    std::fs::write(d.path().join("modelDescription.xml"), xml).unwrap();
    let o = proper(&["validate", "modelDescription.xml"], d.path());
    assert_eq!(code(&o), 1, "{}", stderr(&o));
    assert!(
        stdout(&o).contains("port 'shaft' names flow variable 'sped', which does not exist"),
        "{}",
        stdout(&o)
    );
    std::fs::write(
        d.path().join("broken.xml"),
        "<fmiModelDescription fmiVersion=\"2.0\"\n  modelName=",
    )
    .unwrap();
    let o = proper(&["validate", "broken.xml"], d.path());
    assert_eq!(code(&o), 1);
    assert!(
        stderr(&o).contains("broken.xml: modelDescription.xml line"),
        "{}",
        stderr(&o)
    );
    let o = proper(&["validate", "missing.fmu"], d.path());
    assert_eq!(code(&o), 2);
    assert!(
        stderr(&o).contains("missing.fmu: no such file"),
        "{}",
        stderr(&o)
    );
    std::fs::write(d.path().join("notzip.fmu"), "hello").unwrap();
    let o = proper(&["inspect", "notzip.fmu"], d.path());
    assert_eq!(code(&o), 2);
    assert!(
        stderr(&o).contains("notzip.fmu is not an FMU (zip archive)"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn simulate_matches_the_analytic_solution_and_protects_existing_files() {
    let f = need_fmus!();
    let d = tmp();
    let fmu = f.join("Dahlquist.fmu");
    let o = proper(
        &[
            "simulate",
            fmu.to_str().unwrap(),
            "--stop-time",
            "2",
            "--out",
            "d.csv",
        ],
        d.path(),
    );
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    let (h, rows) = read_csv(&d.path().join("d.csv"));
    assert_eq!(h, vec!["time", "x"]);
    assert_eq!(rows.last().unwrap()[0], 2.0);
    for r in &rows {
        assert!(
            (r[1] - (-r[0]).exp()).abs() < 1e-9,
            "x({}) = {} vs {}",
            r[0],
            r[1],
            (-r[0]).exp()
        );
    }
    let units = std::fs::read_to_string(d.path().join("d.csv.units.csv")).unwrap();
    assert!(units.starts_with("name,unit\ntime,s\nx,"), "{units}");
    // Refuses to replace the file; --force replaces it.
    let o = proper(
        &["simulate", fmu.to_str().unwrap(), "--out", "d.csv"],
        d.path(),
    );
    assert_eq!(code(&o), 2);
    assert!(
        stderr(&o).contains("d.csv: the file exists; pass --force to replace it"),
        "{}",
        stderr(&o)
    );
    let o = proper(
        &[
            "simulate",
            fmu.to_str().unwrap(),
            "--start",
            "k=2",
            "--stop-time",
            "1",
            "--out",
            "d.csv",
            "--force",
        ],
        d.path(),
    );
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    let (_, rows) = read_csv(&d.path().join("d.csv"));
    assert!((rows.last().unwrap()[1] - (-2.0f64).exp()).abs() < 1e-9);
    // Bad --start.
    let o = proper(
        &[
            "simulate",
            fmu.to_str().unwrap(),
            "--start",
            "kk=2",
            "--out",
            "e.csv",
        ],
        d.path(),
    );
    assert_eq!(code(&o), 2);
    assert!(
        stderr(&o).contains("unit 'fmu' has no variable 'kk' (did you mean 'k'?)"),
        "{}",
        stderr(&o)
    );
    let o = proper(
        &[
            "simulate",
            fmu.to_str().unwrap(),
            "--start",
            "k",
            "--out",
            "e.csv",
        ],
        d.path(),
    );
    assert_eq!(code(&o), 2);
    assert!(
        stderr(&o).contains("--start 'k': expected NAME=VALUE"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn simulate_with_an_input_table() {
    let f = need_fmus!();
    let d = tmp();
    std::fs::write(d.path().join("tq.csv"), "time,torque\n0,1\n10,1\n").unwrap();
    let fmu = f.join("Rotor.fmu");
    let o = proper(
        &[
            "simulate",
            fmu.to_str().unwrap(),
            "--input",
            "tq.csv",
            "--start",
            "b=0.5",
            "--start",
            "J=0.5",
            "--record",
            "speed",
            "--out",
            "r.csv",
        ],
        d.path(),
    );
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    let (h, rows) = read_csv(&d.path().join("r.csv"));
    assert_eq!(h, vec!["time", "speed"]);
    for r in &rows {
        let exact = 2.0 * (1.0 - (-r[0]).exp());
        assert!(
            (r[1] - exact).abs() < 1e-6,
            "speed({}) = {} vs {exact}",
            r[0],
            r[1]
        );
    }
    std::fs::write(d.path().join("bad.csv"), "time,torqe\n0,1\n10,1\n").unwrap();
    let o = proper(
        &[
            "simulate",
            fmu.to_str().unwrap(),
            "--input",
            "bad.csv",
            "--out",
            "r2.csv",
        ],
        d.path(),
    );
    assert_eq!(code(&o), 2);
    assert!(
        stderr(&o).contains("--input bad.csv: column 'torqe' is not an input of")
            && stderr(&o).contains("(did you mean 'torque'?) (its inputs: torque)"),
        "{}",
        stderr(&o)
    );
    std::fs::write(d.path().join("nan.csv"), "time,torque\n0,1\n1,x\n").unwrap();
    let o = proper(
        &[
            "simulate",
            fmu.to_str().unwrap(),
            "--input",
            "nan.csv",
            "--out",
            "r3.csv",
        ],
        d.path(),
    );
    assert_eq!(code(&o), 2);
    assert!(
        stderr(&o).contains("line 3, column 'torque': 'x' is not a number"),
        "{}",
        stderr(&o)
    );
}

fn write_system(dir: &Path, fmus: &Path, body: &str) -> PathBuf {
    let text = body.replace("FMUS", fmus.to_str().unwrap());
    let p = dir.join("system.toml");
    std::fs::write(&p, text).unwrap();
    p
}

const ROTOR: &str = r#"
[experiment]
stop_time = 2.0
step = 0.01
[[units]]
name = "Rotor"
fmu = "FMUS/Rotor.fmu"
parameters = { J = 0.5, b = 0.5 }
[[tables]]
name = "drive"
file = "torque.csv"
[[connections]]
from = "drive.torque"
to = "Rotor.torque"
"#;

#[test]
fn run_writes_results_bonds_and_summary_and_respects_the_out_policy() {
    let f = need_fmus!();
    let d = tmp();
    std::fs::write(d.path().join("torque.csv"), "time,torque\n0,1\n10,1\n").unwrap();
    write_system(d.path(), &f, ROTOR);
    let o = proper(
        &[
            "run",
            "system.toml",
            "--out",
            "out",
            "--plot",
            "Rotor.speed",
        ],
        d.path(),
    );
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    let out = d.path().join("out");
    for f in [
        "results.csv",
        "units.csv",
        "bonds.csv",
        "summary.json",
        "Rotor.speed.png",
    ] {
        assert!(out.join(f).exists(), "{f} missing");
    }
    let (h, rows) = read_csv(&out.join("results.csv"));
    assert_eq!(h[0], "time");
    let speed = h.iter().position(|x| x == "Rotor.speed").unwrap();
    let last = rows.last().unwrap();
    assert!((last[speed] - 2.0 * (1.0 - (-2.0f64).exp())).abs() < 1e-6);
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["tool"], "proper");
    assert_eq!(summary["status"], "ok");
    assert_eq!(summary["steps"], 200);
    assert!(summary["units"][0]["do_step_seconds"].as_f64().unwrap() > 0.0);
    // --record replaces the file's [record].
    let o = proper(
        &[
            "run",
            "system.toml",
            "--out",
            "rec",
            "--record",
            "Rotor.*.activity",
            "-q",
        ],
        d.path(),
    );
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    let (h, _) = read_csv(&d.path().join("rec/results.csv"));
    assert_eq!(h, vec!["time", "Rotor.J.activity", "Rotor.B.activity"]);
    // Without unit timing the summary says null.
    let o = proper(
        &[
            "run",
            "system.toml",
            "--out",
            "untimed",
            "--no-unit-timing",
            "-q",
        ],
        d.path(),
    );
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    let untimed: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(d.path().join("untimed/summary.json")).unwrap(),
    )
    .unwrap();
    assert!(untimed["units"][0]["do_step_seconds"].is_null());
    // Running again into the same (ours) folder is fine; --stop-time overrides.
    let o = proper(
        &[
            "run",
            "system.toml",
            "--out",
            "out",
            "--stop-time",
            "1",
            "-q",
        ],
        d.path(),
    );
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    assert!(
        stderr(&o).is_empty(),
        "--quiet prints nothing: {}",
        stderr(&o)
    );
    // A folder with other files is refused unless --force.
    std::fs::create_dir(d.path().join("mine")).unwrap();
    std::fs::write(d.path().join("mine/notes.txt"), "keep me").unwrap();
    let o = proper(&["run", "system.toml", "--out", "mine"], d.path());
    assert_eq!(code(&o), 2);
    assert!(
        stderr(&o).contains("does not look like an earlier proper output"),
        "{}",
        stderr(&o)
    );
    let o = proper(
        &["run", "system.toml", "--out", "mine", "--force"],
        d.path(),
    );
    assert_eq!(code(&o), 0);
    assert_eq!(
        std::fs::read_to_string(d.path().join("mine/notes.txt")).unwrap(),
        "keep me"
    );
    // Plot a saved result.
    let o = proper(
        &[
            "plot",
            "out/results.csv",
            "-y",
            "Rotor.speed",
            "--out",
            "fig.svg",
        ],
        d.path(),
    );
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    assert!(
        std::fs::read_to_string(d.path().join("fig.svg"))
            .unwrap()
            .contains("<svg")
    );
    let o = proper(
        &[
            "plot",
            "out/results.csv",
            "-y",
            "Rotor.sped",
            "--out",
            "fig2.svg",
        ],
        d.path(),
    );
    assert_eq!(code(&o), 2);
    assert!(
        stderr(&o).contains("no column 'Rotor.sped' (did you mean 'Rotor.speed'?)"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn a_unit_failing_mid_run_exits_1_and_keeps_the_results() {
    let f = need_fmus!();
    let d = tmp();
    std::fs::write(d.path().join("torque.csv"), "time,torque\n0,1\n10,1\n").unwrap();
    write_system(d.path(), &f, ROTOR);
    // The last step (1.005 - 1.0) is not a multiple of the internal step: the FMU refuses it.
    let o = proper(
        &[
            "run",
            "system.toml",
            "--out",
            "out",
            "--stop-time",
            "1.005",
            "--set",
            "Rotor.internal_step=0.01",
        ],
        d.path(),
    );
    assert_eq!(code(&o), 1, "{}", stderr(&o));
    let e = stderr(&o);
    assert!(
        e.contains("unit 'Rotor' failed at t = 1 s in doStep"),
        "{e}"
    );
    assert!(
        e.contains("the unit's log:") && e.contains("not an integer multiple of the internal step"),
        "{e}"
    );
    let (_, rows) = read_csv(&d.path().join("out/results.csv"));
    assert_eq!(rows.len(), 101, "rows up to t = 1 s are kept");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.path().join("out/summary.json")).unwrap())
            .unwrap();
    assert_eq!(summary["status"], "failed");
    assert!(
        summary["error"]
            .as_str()
            .unwrap()
            .contains("unit 'Rotor' failed at t = 1 s")
    );
    // Failing at initialization: exit 1 with the FMU's message.
    let o = proper(
        &["run", "system.toml", "--out", "out", "--set", "Rotor.J=-1"],
        d.path(),
    );
    assert_eq!(code(&o), 1);
    assert!(
        stderr(&o).contains("exitInitializationMode") && stderr(&o).contains("J = -1"),
        "{}",
        stderr(&o)
    );
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.path().join("out/summary.json")).unwrap())
            .unwrap();
    assert_eq!(summary["status"], "failed");
    assert!(
        summary["error"]
            .as_str()
            .unwrap()
            .contains("exitInitializationMode")
    );
    assert_eq!(summary["files"][0], "summary.json");
}

#[test]
fn bad_system_files_exit_2_with_a_specific_message() {
    let f = need_fmus!();
    let d = tmp();
    std::fs::write(d.path().join("torque.csv"), "time,torque\n0,1\n10,1\n").unwrap();
    let two = r#"
[experiment]
stop_time = 1.0
step = 0.01
[[units]]
name = "R1"
fmu = "FMUS/Rotor.fmu"
[[units]]
name = "R2"
fmu = "FMUS/Rotor.fmu"
[[units]]
name = "D"
fmu = "FMUS/Dahlquist.fmu"
"#;
    let cases: &[(&str, &str)] = &[
        (
            "[[connections]]\nfrom = \"R3.speed\"\nto = \"R2.torque\"\nscale = 1.0\n",
            "unknown unit 'R3' (did you mean 'R1' or 'R2'?)",
        ),
        (
            "[[connections]]\nfrom = \"R1.sped\"\nto = \"R2.torque\"\nscale = 1.0\n",
            "unit 'R1' has no variable 'sped' (did you mean 'speed' or 'speed0'?)",
        ),
        (
            "[[connections]]\nfrom = \"R1.speed\"\nto = \"R2.speed\"\n",
            "R2.speed is an output, not an input",
        ),
        (
            "[[connections]]\nfrom = \"R1.speed\"\nto = \"R2.torque\"\n",
            "unit mismatch, R1.speed is in 'rad/s' but R2.torque is in 'N.m'; add `scale = <factor>` to convert",
        ),
        (
            "[[connections]]\nfrom = \"R1.n_states\"\nto = \"R2.torque\"\n",
            "type mismatch, R1.n_states is Integer but R2.torque is Real",
        ),
        (
            "[[connections]]\nfrom = \"D.x\"\nto = \"R2.torque\"\n[[connections]]\nfrom = \"R1.port_energy\"\nto = \"R2.torque\"\nscale = 1.0\n",
            "input R2.torque is driven twice: by connection D.x -> R2.torque and by connection R1.port_energy -> R2.torque",
        ),
        (
            "[[bonds]]\nname = \"shaft\"\na = \"R1.shaft\"\nb = \"R2.shaft\"\n",
            "bond 'shaft': exactly one side must supply the flow, but both sides take the effort",
        ),
        (
            "[[bonds]]\nname = \"shaft\"\na = \"R1.shaft\"\nb = \"D.shaft\"\n",
            "unit 'D' has no power port 'shaft' (the unit declares no power ports",
        ),
        (
            "[[tables]]\nname = \"t\"\nfile = \"nope.csv\"\n",
            "table 't' (",
        ),
        ("[oops]\n", "unknown field `oops`"),
    ];
    for (extra, expected) in cases {
        write_system(d.path(), &f, &format!("{two}{extra}"));
        let o = proper(&["run", "system.toml", "--out", "out"], d.path());
        assert_eq!(code(&o), 2, "{extra}: {}", stderr(&o));
        assert!(
            stderr(&o).contains(expected),
            "{extra}\nexpected: {expected}\ngot: {}",
            stderr(&o)
        );
    }
    write_system(d.path(), &f, two);
    for (args, expected) in [
        (
            vec!["--set", "R1.JJ=1"],
            "unit 'R1' has no variable 'JJ' (did you mean 'J'?)",
        ),
        (
            vec!["--set", "R1.J=true"],
            "R1.J is Real but the value true is not",
        ),
        (vec!["--set", "R1.J"], "--set 'R1.J': expected NAME=VALUE"),
        (
            vec!["--fmu", "R9=x.fmu"],
            "--fmu 'R9=x.fmu': unknown unit 'R9'",
        ),
        (vec!["--fmu", "R1=missing.fmu"], "unit 'R1': cannot load"),
        (
            vec!["--plot", "R1.sped"],
            "--plot R1.sped: not a recorded variable (did you mean 'R1.speed' or 'R2.speed'?)",
        ),
        (
            vec!["--step=-1"],
            "step must be positive and finite (got -1)",
        ),
    ] {
        let mut a = vec!["run", "system.toml", "--out", "out"];
        a.extend(args.iter().copied());
        let o = proper(&a, d.path());
        assert_eq!(code(&o), 2, "{args:?}: {}", stderr(&o));
        assert!(
            stderr(&o).contains(expected),
            "{args:?}\nexpected: {expected}\ngot: {}",
            stderr(&o)
        );
    }
    let o = proper(&["run", "nothing.toml", "--out", "out"], d.path());
    assert_eq!(code(&o), 2);
    assert!(
        stderr(&o).contains("cannot read system file nothing.toml"),
        "{}",
        stderr(&o)
    );
}

/// Issue 27: a bond whose two sides took energy the same way (the power sign of one side
/// is probably wrong) was written only to summary.json: `run` prints it too, naming the
/// bond, both sides and their energies.
#[test]
fn a_bond_with_a_wrong_power_sign_is_printed_as_a_warning() {
    let f = need_fmus!();
    if !f.join("Engine.fmu").exists() {
        skip_or_fail!("skipping: no Engine.fmu in {}", f.display());
        return;
    }
    let d = tmp();
    let truck = Path::new(env!("CARGO_MANIFEST_DIR")).join("../systems/class6-truck");
    let text = std::fs::read_to_string(truck.join("system.toml"))
        .unwrap()
        .replace("../../target/fmus", f.to_str().unwrap())
        .replace(
            "\"cycle.csv\"",
            &format!("\"{}\"", truck.join("cycle.csv").display()),
        );
    // The Drivetrain's pump takes the power the Engine gives: declaring it the other way
    // makes both sides give energy.
    let flipped = text.replace(
        "b = \"Drivetrain.pump\"",
        "b = { unit = \"Drivetrain\", effort = \"pump_torque\", flow = \"engine_speed\", input = \"flow\", power_into_unit = false }",
    );
    assert_ne!(flipped, text);
    std::fs::write(d.path().join("system.toml"), &flipped).unwrap();
    let o = proper(
        &["run", "system.toml", "--stop-time", "2", "--out", "out"],
        d.path(),
    );
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    let e = stderr(&o);
    let line = e
        .lines()
        .find(|l| l.starts_with("warning: bond 'crankshaft': residual"))
        .unwrap_or_else(|| panic!("no warning for the crankshaft bond:\n{e}"));
    assert!(
        line.contains("both sides took energy the same way")
            && line.contains("into Engine.crankshaft")
            && line.contains("into Drivetrain")
            && line.contains(" J into "),
        "{line}"
    );
    assert!(!e.contains("bond 'wheel'"), "{e}");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.path().join("out/summary.json")).unwrap())
            .unwrap();
    assert!(
        summary["warnings"].as_array().unwrap().iter().any(|w| w
            .as_str()
            .unwrap()
            .starts_with("bond 'crankshaft': residual")),
        "{summary}"
    );
}
