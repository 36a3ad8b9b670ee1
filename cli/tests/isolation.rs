//! Per-unit process isolation as a user meets it: a third-party FMU (test-fmus' "Faulty")
//! that segfaults, aborts, calls exit() or hangs in fmi2DoStep at t = 0.5 s, in a system
//! with other units. Isolated (`isolation = "process"` or `--isolate`): exit 1, the error
//! names the unit, time, call and signal or timeout with the FMU's last log line, the
//! results up to the fault are written, summary.json says "failed", nothing is left in
//! TMPDIR. Not isolated: proper dies with the FMU (documented in docs/system-file.md).
//! The truck runs isolated with the in-process results bit for bit.

use std::os::unix::process::{CommandExt, ExitStatusExt};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::Duration;

struct Case {
    dir: tempfile::TempDir,
    tmp: PathBuf,
}

impl Case {
    /// A folder with the Faulty and Wide FMUs, an input table and a system file in which
    /// Faulty does `fault` at t = 0.5 s; `isolation` is added to Faulty's entry.
    fn new(fault: &str, isolation: &str) -> Case {
        let dir = tempfile::tempdir().unwrap();
        test_fmus::write_fault_chain(dir.path()).unwrap();
        std::fs::write(
            dir.path().join("system.toml"),
            test_fmus::fault_chain_system(fault, isolation),
        )
        .unwrap();
        let tmp = dir.path().join("tmp");
        std::fs::create_dir(&tmp).unwrap();
        Case { dir, tmp }
    }

    fn command(&self, args: &[&str]) -> Command {
        let mut c = Command::new(env!("CARGO_BIN_EXE_proper"));
        c.args(args)
            .current_dir(self.dir.path())
            .env("TMPDIR", &self.tmp);
        c
    }

    fn run(&self, args: &[&str]) -> Output {
        self.command(args).output().unwrap()
    }

    fn tmp_left(&self) -> Vec<PathBuf> {
        std::fs::read_dir(&self.tmp)
            .unwrap()
            .map(|e| e.unwrap().path())
            .collect()
    }

    /// The rows of a results CSV (after its header).
    fn rows(&self, file: &str) -> Vec<Vec<f64>> {
        let text = std::fs::read_to_string(self.dir.path().join(file)).unwrap();
        text.lines()
            .skip(1)
            .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
            .collect()
    }

    fn summary(&self, out: &str) -> serde_json::Value {
        let text = std::fs::read_to_string(self.dir.path().join(out).join("summary.json")).unwrap();
        serde_json::from_str(&text).unwrap()
    }
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Runs the case isolated and checks what every fault has in common; the error text.
fn failed_run(case: &Case, args: &[&str]) -> String {
    let o = case.run(args);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(
        e.starts_with(
            "error: unit 'Faulty' failed at t = 0.5 s in doStep: the unit's process (pid "
        ),
        "{e}"
    );
    assert!(e.contains("results up to t = 0.5 s written to out"), "{e}");
    // results.csv: time, Faulty.x, Wide.y up to the last completed step, x = 2 t.
    let rows = case.rows("out/results.csv");
    assert_eq!(rows.len(), 6, "t = 0 .. 0.5");
    for r in &rows {
        assert!((r[1] - 2.0 * r[0]).abs() < 1e-12 && r[2] == r[1], "{r:?}");
    }
    assert!((rows[5][0] - 0.5).abs() < 1e-12);
    let summary = case.summary("out");
    assert_eq!(summary["status"], "failed");
    assert!(
        summary["error"]
            .as_str()
            .unwrap()
            .contains("unit 'Faulty' failed")
    );
    assert_eq!(
        case.tmp_left(),
        Vec::<PathBuf>::new(),
        "nothing left in TMPDIR"
    );
    e
}

#[test]
fn an_isolated_fmu_that_segfaults_fails_the_run_with_exit_1_and_the_results_up_to_it() {
    let case = Case::new("segfault", "isolation = \"process\"");
    let e = failed_run(&case, &["run", "system.toml", "--out", "out"]);
    assert!(
        e.contains("was killed by signal 11 (SIGSEGV, segmentation fault: invalid memory access) in fmi2DoStep")
            && e.contains("the unit's log:\n    logEvents: doStep at t = 0.5: dereferencing a null pointer"),
        "{e}"
    );
}

#[test]
fn an_isolated_fmu_that_aborts_fails_the_run_with_sigabrt() {
    let case = Case::new("abort", "");
    // --isolate does what the system file's key does.
    let e = failed_run(
        &case,
        &["run", "system.toml", "--isolate=Faulty", "--out", "out"],
    );
    assert!(
        e.contains("was killed by signal 6 (SIGABRT")
            && e.contains("logEvents: doStep at t = 0.5: assertion failed, calling abort()"),
        "{e}"
    );
}

#[test]
fn an_isolated_fmu_that_calls_exit_fails_the_run_with_its_exit_status() {
    let case = Case::new("exit", "isolation = \"process\"");
    let e = failed_run(&case, &["run", "system.toml", "--out", "out"]);
    assert!(
        e.contains("exited with status 3 in fmi2DoStep")
            && e.contains("logEvents: doStep at t = 0.5: licence check failed, calling exit(3)"),
        "{e}"
    );
    // -v forwards the isolated FMU's log with the unit's name and the category.
    let o = case.run(&["run", "system.toml", "-v", "--out", "out"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains(
            "[Faulty] logEvents: doStep at t = 0.5: licence check failed, calling exit(3)"
        ),
        "{}",
        stderr(&o)
    );
}

#[test]
fn an_isolated_fmu_that_hangs_is_killed_after_the_step_timeout() {
    let case = Case::new("hang", "isolation = \"process\"\nstep_timeout = 0.5");
    let e = failed_run(&case, &["run", "system.toml", "--out", "out"]);
    assert!(
        e.contains("did not answer within the step timeout of 0.5 s and was killed in fmi2DoStep")
            && e.contains("logEvents: doStep at t = 0.5: waiting for a lock that never comes"),
        "{e}"
    );
    // --step-timeout overrides the file's.
    let e = failed_run(
        &case,
        &[
            "run",
            "system.toml",
            "--step-timeout",
            "0.2",
            "--out",
            "out",
        ],
    );
    assert!(e.contains("the step timeout of 0.2 s"), "{e}");
}

/// Documented behaviour (docs/system-file.md, `proper run --help`): in proper's own
/// process, a crashing FMU ends proper with it.
#[test]
fn the_same_fmus_not_isolated_end_proper_with_them() {
    for (fault, signal, code) in [
        ("segfault", Some(11), None),
        ("abort", Some(6), None),
        ("exit", None, Some(3)),
    ] {
        let case = Case::new(fault, "");
        let o = case.run(&["run", "system.toml", "--out", "out"]);
        assert_eq!(o.status.signal(), signal, "{fault}: {}", stderr(&o));
        assert_eq!(o.status.code(), code, "{fault}");
        // The run never finished: no results.csv, and the summary still says the run
        // is in progress (it was written before the first step).
        let out = case.dir.path().join("out");
        assert!(!out.join("results.csv").exists(), "{fault}");
        let summary = std::fs::read_to_string(out.join("summary.json")).unwrap();
        assert!(
            summary.contains("\"status\": \"running\""),
            "{fault}: {summary}"
        );
    }
}

#[test]
fn isolating_an_unknown_unit_or_a_timeout_without_isolation_is_refused() {
    let case = Case::new("none", "");
    let o = case.run(&["run", "system.toml", "--isolate=Faulti", "--out", "out"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("--isolate=Faulti: unknown unit (did you mean 'Faulty'?)"),
        "{}",
        stderr(&o)
    );
    let o = case.run(&["run", "system.toml", "--step-timeout", "1", "--out", "out"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--step-timeout applies to isolated units"));
    assert!(
        !case.dir.path().join("out").exists(),
        "refused before writing"
    );
    // Every unit isolated; the fault-free run completes.
    let o = case.run(&["run", "system.toml", "--isolate", "--out", "out"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(case.summary("out")["status"], "ok");
    assert_eq!(case.tmp_left(), Vec::<PathBuf>::new());
}

/// Issue 27: `--isolate` before the system file (the order the usage line shows) took the
/// file for a unit name. A unit name now follows `=`, so `--isolate` may stand anywhere;
/// the old `--isolate UNIT` after the file is refused with the spelling to use.
#[test]
fn isolate_before_the_system_file_leaves_the_file_alone() {
    let case = Case::new("none", "");
    // (--step-timeout is refused unless some unit is isolated.)
    let o = case.run(&[
        "run",
        "--isolate",
        "system.toml",
        "--step-timeout",
        "30",
        "--out",
        "all",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(case.summary("all")["status"], "ok");
    let o = case.run(&["run", "--isolate=Faulty", "system.toml", "--out", "one"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = case.run(&[
        "run",
        "--isolate=Faulty,Wide",
        "system.toml",
        "--out",
        "two",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = case.run(&["run", "system.toml", "--isolate", "Faulty", "--out", "old"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("to isolate unit Faulty, write --isolate=Faulty"),
        "{}",
        stderr(&o)
    );
    assert!(
        !case.dir.path().join("old").exists(),
        "refused before writing"
    );
    assert_eq!(case.tmp_left(), Vec::<PathBuf>::new());
}

#[test]
fn simulate_isolate_survives_a_segfault_and_keeps_the_rows_up_to_it() {
    let case = Case::new("none", "");
    let o = case.run(&[
        "simulate",
        "Faulty.fmu",
        "--isolate",
        "--start",
        "fault=segfault",
        "--start",
        "fault_at=0.5",
        "--step",
        "0.1",
        "--output-interval",
        "0.1",
        "--out",
        "faulty.csv",
    ]);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(
        e.contains("unit 'fmu' failed at t = 0.5 s in doStep") && e.contains("SIGSEGV"),
        "{e}"
    );
    let rows = case.rows("faulty.csv");
    assert!((rows.last().unwrap()[0] - 0.5).abs() < 1e-12, "{rows:?}");
    assert_eq!(case.tmp_left(), Vec::<PathBuf>::new());
}

/// Ctrl-C at a terminal reaches the whole foreground process group: the isolated units'
/// hosts are in groups of their own, so the run stops cleanly at the next step.
#[test]
fn ctrl_c_interrupts_a_run_with_isolated_units_cleanly() {
    let case = Case::new("none", "isolation = \"process\"");
    let child = case
        .command(&[
            "run",
            "system.toml",
            "--stop-time",
            "1e6",
            "--step",
            "1e-3",
            "--output-interval",
            "1",
            "--out",
            "out",
        ])
        .process_group(0)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(1500));
    let group = format!("-{}", child.id());
    assert!(
        Command::new("kill")
            .args(["-INT", "--", &group])
            .status()
            .unwrap()
            .success()
    );
    let o = child.wait_with_output().unwrap();
    assert_eq!(o.status.code(), Some(130), "{}", stderr(&o));
    assert_eq!(case.summary("out")["status"], "interrupted");
    assert_eq!(case.tmp_left(), Vec::<PathBuf>::new());
}

/// The child processes of `pid` (every thread's).
fn children(pid: u32) -> Vec<u32> {
    let Ok(tasks) = std::fs::read_dir(format!("/proc/{pid}/task")) else {
        return Vec::new();
    };
    tasks
        .flatten()
        .filter_map(|t| std::fs::read_to_string(t.path().join("children")).ok())
        .flat_map(|c| {
            c.split_whitespace()
                .filter_map(|p| p.parse().ok())
                .collect::<Vec<u32>>()
        })
        .collect()
}

/// Issue 27 item 15: an isolated unit's host that is stopped (SIGSTOP, a debugger)
/// without a step timeout blocked the first Ctrl-C forever. Waiting on a host after an
/// interrupt is bounded: the run stops, is marked interrupted and cleans up.
#[test]
fn ctrl_c_is_not_held_by_a_stopped_isolated_unit() {
    let case = Case::new("none", "isolation = \"process\"");
    let mut child = case
        .command(&[
            "run",
            "system.toml",
            "--stop-time",
            "1e6",
            "--step",
            "1e-3",
            "--output-interval",
            "1",
            "--out",
            "out",
        ])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(1500));
    let hosts = children(child.id());
    assert!(!hosts.is_empty(), "the isolated unit's host runs");
    for h in &hosts {
        assert!(
            Command::new("kill")
                .args(["-STOP", &h.to_string()])
                .status()
                .unwrap()
                .success()
        );
    }
    std::thread::sleep(Duration::from_millis(100));
    assert!(
        Command::new("kill")
            .args(["-INT", &child.id().to_string()])
            .status()
            .unwrap()
            .success()
    );
    let start = std::time::Instant::now();
    while child.try_wait().unwrap().is_none() {
        if start.elapsed() > Duration::from_secs(20) {
            let _ = child.kill();
            for h in &hosts {
                let _ = Command::new("kill")
                    .args(["-KILL", &h.to_string()])
                    .status();
            }
            panic!("the interrupted run still waits for its stopped unit after 20 s");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let o = child.wait_with_output().unwrap();
    assert_eq!(o.status.code(), Some(130), "{}", stderr(&o));
    assert!(
        start.elapsed() < Duration::from_secs(10),
        "{:?}",
        start.elapsed()
    );
    let s = case.summary("out");
    assert_eq!(s["status"], "interrupted", "{s}");
    assert!(
        s["warnings"]
            .to_string()
            .contains("of the interrupt and was killed"),
        "{s}"
    );
    assert_eq!(case.tmp_left(), Vec::<PathBuf>::new());
}

/// Issue 27 item 15: in proper's own process an FMU that hangs in fmi2DoStep holds the
/// first Ctrl-C; the second one must still end the run with every file complete and in
/// place, the summary "interrupted", and nothing left in TMPDIR.
#[test]
fn a_second_ctrl_c_closes_the_files_of_a_run_stuck_in_a_step() {
    let case = Case::new("hang", "");
    let mut child = case
        .command(&["run", "system.toml", "--out", "out"])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(1000));
    let interrupt = || {
        assert!(
            Command::new("kill")
                .args(["-INT", &child.id().to_string()])
                .status()
                .unwrap()
                .success()
        )
    };
    interrupt();
    std::thread::sleep(Duration::from_millis(300));
    interrupt();
    let start = std::time::Instant::now();
    while child.try_wait().unwrap().is_none() {
        if start.elapsed() > Duration::from_secs(20) {
            let _ = child.kill();
            panic!("a second Ctrl-C did not end a run stuck in a step");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let o = child.wait_with_output().unwrap();
    assert_eq!(o.status.code(), Some(130), "{}", stderr(&o));
    let out = case.dir.path().join("out");
    let mut names: Vec<String> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(
        names,
        ["bonds.csv", "results.csv", "summary.json", "units.csv"],
        "every file in place, nothing hidden, the lock gone"
    );
    let s = case.summary("out");
    assert_eq!(s["status"], "interrupted", "{s}");
    let rows = case.rows("out/results.csv");
    let last = rows.last().unwrap()[0];
    assert_eq!(s["final_time_s"].as_f64(), Some(last), "{s}");
    assert!(
        (last - 0.5).abs() < 1e-12,
        "rows up to the stuck step: {last}"
    );
    assert_eq!(case.tmp_left(), Vec::<PathBuf>::new());
}

fn fmus() -> Option<PathBuf> {
    let dir = std::env::var_os("PROPER_FMUS")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../target/fmus"));
    if dir.join("Engine.fmu").exists() {
        Some(std::fs::canonicalize(dir).unwrap())
    } else {
        skip_or_fail!(
            "skipping: no Engine.fmu in {} (run `cargo xtask fmus` or set PROPER_FMUS)",
            dir.display()
        );
        None
    }
}

#[test]
fn the_truck_isolated_gives_the_in_process_results_bit_for_bit() {
    let Some(fmus) = fmus() else { return };
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let d = tempfile::tempdir().unwrap();
    let run = |out: &str, extra: &[&str]| {
        let mut args = vec![
            "run".to_string(),
            "systems/class6-truck/system.toml".into(),
            "--stop-time".into(),
            "20".into(),
        ];
        for unit in ["Engine", "Drivetrain", "VehiclePitch", "Driver"] {
            args.push("--fmu".into());
            args.push(format!("{unit}={}/{unit}.fmu", fmus.display()));
        }
        args.extend(extra.iter().map(|s| s.to_string()));
        args.push("--out".into());
        args.push(d.path().join(out).display().to_string());
        let o = Command::new(env!("CARGO_BIN_EXE_proper"))
            .args(&args)
            .current_dir(&root)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", stderr(&o));
    };
    run("in-process", &[]);
    run("isolated", &["--isolate"]);
    for file in ["results.csv", "bonds.csv"] {
        let a = std::fs::read(d.path().join("in-process").join(file)).unwrap();
        let b = std::fs::read(d.path().join("isolated").join(file)).unwrap();
        assert!(a.len() > 10_000 && a == b, "{file} differs");
    }
    // summary.json gives each layer unit's integrated energy balance (issue 15), the
    // same isolated or not; units without one (Engine, Driver) say null.
    let summary = |out: &str| -> serde_json::Value {
        let text = std::fs::read_to_string(d.path().join(out).join("summary.json")).unwrap();
        serde_json::from_str(&text).unwrap()
    };
    let (a, b) = (summary("in-process"), summary("isolated"));
    for (i, unit) in a["units"].as_array().unwrap().iter().enumerate() {
        let name = unit["name"].as_str().unwrap();
        let energy = &unit["energy"];
        assert_eq!(energy, &b["units"][i]["energy"], "{name}");
        if matches!(name, "Drivetrain" | "VehiclePitch") {
            let residual = energy["residual_j"].as_f64().unwrap();
            let activity = energy["activity_j"].as_f64().unwrap();
            assert!(activity > 1e5, "{name}: activity {activity} J");
            assert!(
                residual.abs() < 2e-4 * activity,
                "{name}: residual {residual} J of {activity} J"
            );
            // To rounding: serde_json's default float parser may be one ulp off.
            let ratio = energy["residual_of_activity"].as_f64().unwrap();
            let expected = residual.abs() / activity;
            assert!(
                (ratio - expected).abs() <= 1e-12 * expected,
                "{name}: residual_of_activity {ratio}, expected {expected}"
            );
        } else {
            assert!(energy.is_null(), "{name}: {energy}");
        }
    }
}
