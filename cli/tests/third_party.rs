//! The CLI with a third-party-like FMU written in C (test-fmus' "Wide": inputs of every
//! type echoed to outputs, a `stop_at` at which it ends the simulation itself): FMU
//! termination, Ctrl-C, a full disk, typed and variability-aware inputs, integer output,
//! negative option values, refused runs leaving no folder, inspect and validate.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use crate::common::{proper, stderr};

/// A folder holding wide.fmu.
fn with_wide() -> (tempfile::TempDir, PathBuf) {
    let d = tempfile::tempdir().unwrap();
    let fmu = d.path().join("wide.fmu");
    test_fmus::write_wide(&fmu).unwrap();
    (d, fmu)
}

fn rows(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header = lines
        .next()
        .unwrap()
        .split(',')
        .map(str::to_string)
        .collect();
    (
        header,
        lines
            .map(|l| l.split(',').map(str::to_string).collect())
            .collect(),
    )
}

fn num(s: &str) -> f64 {
    s.parse().unwrap_or_else(|_| panic!("not a number: {s}"))
}

fn column(header: &[String], name: &str) -> usize {
    header
        .iter()
        .position(|h| h == name)
        .unwrap_or_else(|| panic!("no column {name} in {header:?}"))
}

fn summary(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
}

const SYSTEM: &str = r#"
[experiment]
stop_time = 20
step = 0.5
[[units]]
name = "A"
fmu = "wide.fmu"
[[units]]
name = "B"
fmu = "wide.fmu"
parameters = { stop_at = 9.0 }
[[connections]]
from = "A.y"
to = "B.u"
[record]
variables = ["A.t", "B.t", "B.n"]
"#;

/// FMI 2.0 section 4.2.3: fmi2Discard from fmi2DoStep with fmi2Terminated true ends the
/// simulation normally at fmi2LastSuccessfulTime.
#[test]
fn an_fmu_that_terminates_ends_simulate_normally_with_its_last_row() {
    let (d, _) = with_wide();
    let o = proper(
        &[
            "simulate",
            "wide.fmu",
            "--stop-time",
            "20",
            "--step",
            "0.5",
            "--output-interval",
            "0.5",
            "--start",
            "stop_at=9",
            "--record",
            "t",
            "--record",
            "n",
            "--out",
            "r.csv",
        ],
        d.path(),
    );
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("the FMU ended the simulation at t = 9 s"),
        "{}",
        stderr(&o)
    );
    let (h, r) = rows(&d.path().join("r.csv"));
    let last = r.last().unwrap();
    assert_eq!(num(&last[0]), 9.0);
    assert_eq!(num(&last[column(&h, "t")]), 9.0);
    // Integer outputs are written as integers: 18 steps of 0.5 s.
    assert_eq!(last[column(&h, "n")], "18");
}

#[test]
fn an_fmu_that_terminates_ends_run_with_status_terminated() {
    let (d, _) = with_wide();
    std::fs::write(d.path().join("system.toml"), SYSTEM).unwrap();
    let o = proper(&["run", "system.toml", "--out", "out"], d.path());
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let s = summary(&d.path().join("out"));
    assert_eq!(s["status"], "terminated");
    assert_eq!(s["terminated_by"], "B");
    assert_eq!(s["terminated_at_s"], 9.0);
    assert_eq!(s["final_time_s"], 9.0);
    let (h, r) = rows(&d.path().join("out/results.csv"));
    assert_eq!(num(&r.last().unwrap()[0]), 9.0);
    assert_eq!(num(&r.last().unwrap()[column(&h, "B.t")]), 9.0);
    assert_eq!(r.last().unwrap()[column(&h, "B.n")], "18");
}

/// Ctrl-C (SIGINT) or SIGTERM stops at the next step, keeps the results so far, says so
/// and exits 130.
#[test]
fn an_interrupted_run_keeps_its_results_and_exits_130() {
    for signal in ["-INT", "-TERM"] {
        let (d, _) = with_wide();
        std::fs::write(
            d.path().join("system.toml"),
            SYSTEM
                .replace("stop_time = 20", "stop_time = 1e9")
                .replace("step = 0.5", "step = 1e-3\noutput_interval = 1.0")
                .replace("parameters = { stop_at = 9.0 }", ""),
        )
        .unwrap();
        let child = Command::new(env!("CARGO_BIN_EXE_proper"))
            .args(["run", "system.toml", "--out", "out"])
            .current_dir(d.path())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        std::thread::sleep(std::time::Duration::from_millis(1500));
        let killed = Command::new("kill")
            .args([signal, &child.id().to_string()])
            .status()
            .unwrap();
        assert!(killed.success());
        let o = child.wait_with_output().unwrap();
        assert_eq!(o.status.code(), Some(130), "{signal}: {}", stderr(&o));
        assert!(stderr(&o).contains("interrupted at t = "), "{}", stderr(&o));
        let s = summary(&d.path().join("out"));
        assert_eq!(s["status"], "interrupted", "{signal}");
        let t = s["final_time_s"].as_f64().unwrap();
        assert!(t > 0.0 && t < 1e9);
        let (_, r) = rows(&d.path().join("out/results.csv"));
        assert!(r.len() > 1, "rows up to the interrupt are kept");
        let last: f64 = r.last().unwrap()[0].parse().unwrap();
        assert!(
            (last - t).abs() < 1e-9 * t,
            "the last completed step is the last row: {last} vs {t}"
        );
    }
}

/// A write error (here a file size limit, as a full disk would be) names the file, and
/// summary.json still says what happened.
#[test]
fn a_full_disk_names_the_file_and_the_summary_says_so() {
    let (d, _) = with_wide();
    std::fs::write(
        d.path().join("system.toml"),
        SYSTEM
            .replace("stop_time = 20", "stop_time = 1000")
            .replace("step = 0.5", "step = 1e-3")
            .replace("parameters = { stop_at = 9.0 }", ""),
    )
    .unwrap();
    // 1 MiB per file at most; writing past it fails with EFBIG (SIGXFSZ ignored).
    let o = Command::new("sh")
        .args([
            "-c",
            &format!(
                "ulimit -f 1024; trap '' XFSZ; exec '{}' run system.toml --out out",
                env!("CARGO_BIN_EXE_proper")
            ),
        ])
        .current_dir(d.path())
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("cannot write out/results.csv"),
        "{}",
        stderr(&o)
    );
    let s = summary(&d.path().join("out"));
    assert_eq!(s["status"], "failed");
    assert!(s["error"].as_str().unwrap().contains("out/results.csv"));
    // What was computed is kept, cut at its last whole row (issue 27 item 18; it was
    // lost before), and the summary says where it ends.
    let (_, r) = rows(&d.path().join("out/results.csv"));
    let last = num(&r.last().unwrap()[0]);
    assert!(last > 0.0 && last < 1000.0, "{last}");
    assert_eq!(s["results_until_s"].as_f64(), Some(last));
    assert!(
        r.iter().all(|row| row.len() == r[0].len()),
        "no half-written row"
    );
}

/// Inputs as fmpy reads them: each column as its input's type; discrete, Integer and
/// Boolean inputs hold their value, continuous ones are linear (or --interpolation step).
#[test]
fn simulate_reads_typed_inputs_and_honours_their_variability() {
    let (d, _) = with_wide();
    std::fs::write(
        d.path().join("in.csv"),
        "time,u,ud,ui,ub\n0,0,0,0,false\n1,1,1,5,true\n2,1,1,5,1\n",
    )
    .unwrap();
    let sim = |extra: &[&str], out: &str| {
        let mut args = vec![
            "simulate",
            "wide.fmu",
            "--input",
            "in.csv",
            "--stop-time",
            "2",
            "--step",
            "0.25",
            "--output-interval",
            "0.25",
            "--record",
            "y",
            "--record",
            "yd",
            "--record",
            "yi",
            "--record",
            "yb",
            "--out",
            out,
        ];
        args.extend_from_slice(extra);
        let o = proper(&args, d.path());
        assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
        rows(&d.path().join(out))
    };
    let (h, r) = sim(&[], "linear.csv");
    // Row at t = 0.75 holds the outputs of the step from 0.5: the inputs at t = 0.5.
    let at = |r: &[Vec<String>], t: f64| r.iter().find(|x| num(&x[0]) == t).unwrap().clone();
    let row = at(&r, 0.75);
    assert_eq!(num(&row[column(&h, "y")]), 0.5, "continuous Real: linear");
    assert_eq!(
        num(&row[column(&h, "yd")]),
        0.0,
        "discrete Real: held (fmpy gives 0)"
    );
    assert_eq!(
        row[column(&h, "yi")],
        "0",
        "Integer: held, written as an integer"
    );
    assert_eq!(row[column(&h, "yb")], "0", "Boolean: held");
    let row = at(&r, 1.25);
    assert_eq!(row[column(&h, "yi")], "5");
    assert_eq!(row[column(&h, "yb")], "1");
    let (h, r) = sim(&["--interpolation", "step"], "step.csv");
    assert_eq!(
        num(&at(&r, 0.75)[column(&h, "y")]),
        0.0,
        "--interpolation step holds Real too"
    );
    // --start-time: the run starts there.
    let o = proper(
        &[
            "simulate",
            "wide.fmu",
            "--start-time",
            "1",
            "--stop-time",
            "2",
            "--record",
            "t",
            "--out",
            "late.csv",
        ],
        d.path(),
    );
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let (_, r) = rows(&d.path().join("late.csv"));
    assert_eq!(num(&r[0][0]), 1.0);
    // A value that does not fit the input's type names the CSV column and line.
    std::fs::write(d.path().join("bad.csv"), "time,ui\n0,0\n1,2.5\n").unwrap();
    let o = proper(
        &[
            "simulate",
            "wide.fmu",
            "--input",
            "bad.csv",
            "--out",
            "bad-out.csv",
        ],
        d.path(),
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains(
            "--input bad.csv: line 3, column 'ui': '2.5' is not an integer (the column is Integer)"
        ),
        "{}",
        stderr(&o)
    );
}

#[test]
fn negative_option_values_parse_and_give_the_real_error() {
    let (d, _) = with_wide();
    let o = proper(
        &["simulate", "wide.fmu", "--step", "-1e-3", "--out", "r.csv"],
        d.path(),
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("step must be positive and finite (got -0.001)"),
        "{}",
        stderr(&o)
    );
    // A negative value for a parameter.
    let o = proper(
        &[
            "simulate",
            "wide.fmu",
            "--start",
            "stop_at=-1",
            "--stop-time",
            "1",
            "--out",
            "neg.csv",
        ],
        d.path(),
    );
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
}

/// Regression: a run refused for bad input left an empty --out folder behind.
#[test]
fn a_refused_run_leaves_no_output_folder() {
    let (d, _) = with_wide();
    std::fs::write(d.path().join("system.toml"), SYSTEM).unwrap();
    for args in [
        vec!["run", "system.toml", "--set", "A.nope=1", "--out", "out1"],
        vec!["run", "system.toml", "--stop-time", "-5", "--out", "out2"],
        vec!["run", "system.toml", "--record", "A.zzz", "--out", "out3"],
    ] {
        let o = proper(&args, d.path());
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
        let out = d.path().join(args.last().unwrap());
        assert!(!out.exists(), "{args:?} left {}", out.display());
    }
}

/// Regression: the warning that a table ends before the stop time needed -v.
#[test]
fn a_short_table_warns_without_verbose() {
    let (d, _) = with_wide();
    std::fs::write(d.path().join("t.csv"), "time,x\n0,1\n1,2\n").unwrap();
    std::fs::write(
        d.path().join("system.toml"),
        format!("{SYSTEM}\n[[tables]]\nname = \"T\"\nfile = \"t.csv\"\n[[connections]]\nfrom = \"T.x\"\nto = \"A.u\"\n"),
    )
    .unwrap();
    let o = proper(&["run", "system.toml", "--out", "out"], d.path());
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("table 'T' ends at t = 1 s before the stop time 20 s"),
        "{}",
        stderr(&o)
    );
}

fn bouncing_ball() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../modelDescription/tests/fixtures/BouncingBall-reference-fmi2.xml")
}

/// Regression: `proper validate` rejected the Reference FMU BouncingBall.
#[test]
fn validate_accepts_the_reference_bouncing_ball_with_a_warning() {
    let d = tempfile::tempdir().unwrap();
    let o = proper(&["validate", bouncing_ball().to_str().unwrap()], d.path());
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stdout)
    );
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(
        out.contains(
            "warning: ModelStructure/Derivatives entry for 'der(v)': depends on 'g' (index 6)"
        ),
        "{out}"
    );
}

/// Regression: `inspect` left out units inherited from a declared type.
#[test]
fn inspect_shows_units_from_declared_types() {
    let d = tempfile::tempdir().unwrap();
    let o = proper(&["inspect", bouncing_ball().to_str().unwrap()], d.path());
    assert_eq!(o.status.code(), Some(0));
    let out = String::from_utf8_lossy(&o.stdout);
    let line = |name: &str| {
        out.lines()
            .find(|l| l.split_whitespace().next() == Some(name))
            .unwrap_or_else(|| panic!("no {name} in {out}"))
            .to_string()
    };
    assert!(line("v").contains(" m/s "), "{}", line("v"));
    assert!(line("g").contains(" m/s2 "), "{}", line("g"));
}

/// Regression: duplicate variable names were accepted and simulated.
#[test]
fn duplicate_variable_names_are_refused() {
    let d = tempfile::tempdir().unwrap();
    let xml = std::fs::read_to_string(bouncing_ball()).unwrap().replace(
        "name=\"e\" valueReference=\"6\"",
        "name=\"g\" valueReference=\"6\"",
    );
    std::fs::write(d.path().join("dup.xml"), xml).unwrap();
    let o = proper(&["inspect", "dup.xml"], d.path());
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("variable name \"g\" is used twice (first on line"),
        "{}",
        stderr(&o)
    );
}
