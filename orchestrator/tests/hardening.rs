//! Issue 13, the master's side: system files and tables a reliability probe found
//! accepted, hanging or aborting. Each test is named after what it pins.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use crate::common::*;
use orchestrator::spec::Interpolation;
use orchestrator::{RowSink, RunError, RunOptions, RunStatus, Table, TableUnit, VarType};

const TWO_UNITS: &str = r#"
[experiment]
stop_time = 1.0
step = 1e-3
[[units]]
name = "A"
fmu = "inertia"
[[units]]
name = "B"
fmu = "spring"
[[bonds]]
name = "shaft"
a = "A.shaft"
b = "B.shaft"
"#;

fn setup_problem(e: RunError) -> String {
    match e {
        RunError::Setup(e) => e.to_string(),
        other => panic!("expected a setup error, got {other}"),
    }
}

/// `min_step = 1.5e-3` (or 2.5e-3) with `quantum = 1e-3` spun at 100 % CPU: the step was
/// rounded to 2 quanta, rejected as "longer than min_step", halved back to 1.5e-3, rounded
/// up again... Bounds that are not whole quanta are refused at load time.
#[test]
fn variable_step_bounds_between_quanta_are_refused_instead_of_hanging() {
    for (min, max) in [(1.5e-3, 1e-2), (2.5e-3, 1e-2), (1e-3, 1.05e-2)] {
        let toml = format!(
            "{TWO_UNITS}[experiment.variable_step]\nmin_step = {min:e}\nmax_step = {max:e}\nquantum = 1e-3\n"
        );
        let m = problems(&toml);
        assert!(
            m.contains("is not a whole multiple of quantum = 1e-3"),
            "{min} {max}: {m}"
        );
    }
    let m = problems(&format!(
        "{TWO_UNITS}[experiment.variable_step]\nmin_step = 1.5e-3\nmax_step = 1e-2\nquantum = 1e-3\n"
    ));
    assert!(
        m.contains(
            "min_step = 1.5e-3 is not a whole multiple of quantum = 1e-3 (use 1e-3 or 2e-3)"
        ),
        "{m}"
    );
}

/// With whole-quanta bounds and a residual tolerance that rejects nearly every step, the
/// loop still advances to the stop time (each retry is shorter, down to the minimum).
#[test]
fn the_variable_step_loop_always_reaches_the_stop_time() {
    let toml = format!(
        "{TWO_UNITS}[experiment.variable_step]\nmin_step = 2e-3\nmax_step = 1e-2\nquantum = 1e-3\nrtol = 1e-15\natol = 1e-300\n"
    )
    .replace("stop_time = 1.0", "stop_time = 0.2")
    .replace("[[units]]\nname = \"A\"\nfmu = \"inertia\"", "[[units]]\nname = \"A\"\nfmu = \"inertia\"\nstart = { speed = 1.0 }");
    let mut system = build(&toml).unwrap();
    let started = Instant::now();
    let result = system.run(RunOptions::default()).unwrap();
    assert!(
        started.elapsed() < Duration::from_secs(20),
        "{:?}",
        started.elapsed()
    );
    let time = result.series("time").unwrap();
    assert!(
        (time.last().unwrap() - 0.2).abs() < 1e-12,
        "{:?}",
        time.last()
    );
}

/// `step = 1e-12` aborted ("memory allocation of 4000000000016 bytes failed"), and so did
/// `--stop-time 1e7` and `--step 1e-9 --stop-time 100`: the recorder preallocated by step
/// count. A run kept in memory that would not fit is refused with the numbers before it
/// starts; a streamed one (rows to a sink, as `proper run` does) needs no memory by its
/// length and runs until it is stopped.
#[test]
fn runs_are_never_sized_up_front_by_their_step_count() {
    let mut system = build(TWO_UNITS).unwrap();
    for options in [
        RunOptions {
            step: Some(1e-12),
            ..Default::default()
        },
        RunOptions {
            stop_time: Some(1e7),
            ..Default::default()
        },
        RunOptions {
            step: Some(1e-9),
            stop_time: Some(100.0),
            ..Default::default()
        },
    ] {
        let m = setup_problem(system.run(options).unwrap_err());
        assert!(
            m.contains("steps of") && m.contains("in memory") && m.contains("more than the limit"),
            "{m}"
        );
    }
}

/// Counts rows and asks the run to stop after `limit` of them.
struct StopAfter {
    rows: u64,
    limit: u64,
    stop: Arc<AtomicBool>,
}

impl RowSink for StopAfter {
    fn begin(&mut self, _: Table, _: &[String], _: &[String], _: &[VarType]) -> Result<(), String> {
        Ok(())
    }
    fn row(&mut self, table: Table, _: f64, _: &[f64]) -> Result<(), String> {
        if table == Table::Results {
            self.rows += 1;
            if self.rows >= self.limit {
                self.stop.store(true, Ordering::Relaxed);
            }
        }
        Ok(())
    }
}

#[test]
fn a_streamed_run_of_10_to_the_12_steps_starts_at_once_and_stops_when_asked() {
    let mut system = build(TWO_UNITS).unwrap();
    let stop = Arc::new(AtomicBool::new(false));
    let started = Instant::now();
    let result = system
        .run(RunOptions {
            step: Some(1e-12),
            sink: Some(Box::new(StopAfter {
                rows: 0,
                limit: 1000,
                stop: Arc::clone(&stop),
            })),
            interrupt: Some(Arc::clone(&stop)),
            ..Default::default()
        })
        .unwrap();
    assert!(
        matches!(result.status, RunStatus::Interrupted { .. }),
        "{:?}",
        result.status
    );
    assert!(result.steps < 10_000, "{}", result.steps);
    assert!(
        started.elapsed() < Duration::from_secs(10),
        "{:?}",
        started.elapsed()
    );
}

/// `--stop-time inf` said "must be greater than start_time".
#[test]
fn an_infinite_stop_time_is_called_not_finite() {
    let mut system = build(TWO_UNITS).unwrap();
    let m = setup_problem(
        system
            .run(RunOptions {
                stop_time: Some(f64::INFINITY),
                ..Default::default()
            })
            .unwrap_err(),
    );
    assert!(m.contains("stop_time (inf) must be finite"), "{m}");
    assert!(!m.contains("greater than"), "{m}");
    let m = problems(&TWO_UNITS.replace("stop_time = 1.0", "stop_time = nan"));
    assert!(m.contains("stop_time (NaN) must be finite"), "{m}");
}

/// An empty system.toml, one with only `[experiment]`, and a truncated one ran with exit 0
/// and no units.
#[test]
fn a_system_without_units_is_refused() {
    for text in [
        "",
        "[experiment]\nstop_time = 1.0\n",
        "[experiment]\nstop_time = 1.0\n[[tables]]\nname = \"t\"\nfile = \"x.csv\"\n",
    ] {
        let m = problems(text);
        assert!(
            m.contains("a system needs at least one unit"),
            "{text:?}: {m}"
        );
    }
}

/// `tolerance = -1` or `nan` was passed on to fmi2SetupExperiment.
#[test]
fn a_tolerance_that_is_not_a_positive_number_is_refused() {
    for tol in ["-1.0", "nan", "0.0", "inf"] {
        let m =
            problems(&TWO_UNITS.replace("step = 1e-3", &format!("step = 1e-3\ntolerance = {tol}")));
        assert!(
            m.contains("experiment.tolerance must be a finite number > 0"),
            "{tol}: {m}"
        );
    }
}

/// `to = []` was accepted (a connection to nothing).
#[test]
fn a_connection_to_no_input_is_refused() {
    let m = problems(&format!(
        "{TWO_UNITS}[[units]]\nname = \"G\"\nfmu = \"gain\"\n[[connections]]\nfrom = \"G.y\"\nto = []\n"
    ));
    assert!(m.contains("connection from G.y: `to` is empty"), "{m}");
}

/// `step_multiple = 1e9`: the unit never stepped and its energy all became residual.
#[test]
fn a_step_multiple_longer_than_the_run_is_refused() {
    let m = problems(&format!(
        "{TWO_UNITS}[[units]]\nname = \"G\"\nfmu = \"gain\"\nstep_multiple = 1000000000\n"
    ));
    assert!(
        m.contains(
            "unit 'G': step_multiple = 1000000000 makes its step 1e6 s, longer than the run (1e0 s)"
        ),
        "{m}"
    );
    // A multiple that fits the run is fine.
    build(&format!(
        "{TWO_UNITS}[[units]]\nname = \"G\"\nfmu = \"gain\"\nstep_multiple = 1000\n"
    ))
    .unwrap();
}

fn table_error(text: &[u8]) -> String {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("t.csv");
    std::fs::write(&path, text).unwrap();
    TableUnit::read("t", &path, Interpolation::Linear)
        .unwrap_err()
        .to_string()
}

/// A duplicated CSV column name was accepted (one of the two signals silently lost).
#[test]
fn a_table_with_a_duplicated_column_is_refused() {
    let m = table_error(b"time,u,v,u\n0,1,2,3\n1,1,2,3\n");
    assert!(
        m.contains("column 'u' appears twice (columns 2 and 4)"),
        "{m}"
    );
}

/// A 50 MB CSV value was echoed whole onto stderr.
#[test]
fn a_huge_bad_value_is_echoed_cut_short() {
    let mut text = b"time,u\n0,".to_vec();
    text.extend(std::iter::repeat_n(b'x', 50 << 20));
    text.extend(b"\n");
    let m = table_error(&text);
    assert!(m.len() < 400, "{} bytes of message", m.len());
    assert!(
        m.contains("line 2, column 'u'") && m.contains("52428800 bytes in all"),
        "{}",
        &m[..m.len().min(400)]
    );
}

/// A table file of /dev/zero grew to 4 GB in 11 s; a file over the limit is refused before
/// it is read.
#[test]
fn a_table_that_is_a_device_or_too_large_is_refused_at_once() {
    let started = Instant::now();
    let m = TableUnit::read("t", "/dev/zero".as_ref(), Interpolation::Linear)
        .unwrap_err()
        .to_string();
    assert!(m.contains("not a regular file"), "{m}");
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("big.csv");
    let file = std::fs::File::create(&path).unwrap();
    file.set_len(orchestrator::MAX_TABLE_BYTES + 1).unwrap(); // sparse: no disk used
    let m = TableUnit::read("t", &path, Interpolation::Linear)
        .unwrap_err()
        .to_string();
    assert!(m.contains("more than the limit of 268435456 bytes"), "{m}");
    assert!(
        started.elapsed() < Duration::from_secs(2),
        "{:?}",
        started.elapsed()
    );
}
