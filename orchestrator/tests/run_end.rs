//! How runs end and what they record on the way: a unit that ends the simulation itself
//! (FMI 2.0 section 4.2.3, fmi2Terminated), an interrupted run, rows streamed to a sink,
//! bond rows at the output interval, and what the master reads each step.

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};

use crate::common::*;
use orchestrator::{RowSink, RunError, RunOptions, RunStatus, Table, VarType};

const STOPPER: &str = r#"
[experiment]
stop_time = 20
step = 0.5
[[units]]
name = "S"
fmu = "stopper@9"
[[units]]
name = "G"
fmu = "gain"
[[connections]]
from = "S.y"
to = "G.u"
"#;

/// FMI 2.0 section 4.2.3: `fmi2DoStep` answering `fmi2Discard` with
/// `fmi2GetBooleanStatus(fmi2Terminated)` true ends the simulation normally; the results go
/// up to `fmi2LastSuccessfulTime`.
#[test]
fn a_unit_that_terminates_ends_the_run_normally_at_its_last_successful_time() {
    for alg in ["gauss-seidel", "jacobi"] {
        let mut sys =
            build(&STOPPER.replace("step = 0.5", &format!("step = 0.5\nalgorithm = \"{alg}\"")))
                .unwrap();
        let r = sys
            .run(RunOptions::default())
            .expect("termination is not a failure");
        assert_eq!(
            r.status,
            RunStatus::Terminated {
                unit: "S".into(),
                time: 9.0
            },
            "{alg}"
        );
        assert_eq!(r.final_time, 9.0, "{alg}");
        assert_eq!(
            *r.time.last().unwrap(),
            9.0,
            "{alg}: last row at the unit's time"
        );
        assert_eq!(*r.series("S.y").unwrap().last().unwrap(), 9.0, "{alg}");
        // 18 full steps of 0.5 s reach 9; the 19th is the one the unit declined.
        assert_eq!(r.steps, 18, "{alg}");
        assert_eq!(
            r.time.iter().filter(|t| **t == 9.0).count(),
            1,
            "{alg}: no duplicate row"
        );
    }
}

#[test]
fn a_terminating_unit_between_steps_records_its_partial_step() {
    // stop at 9.2: the step from 9.0 goes only to 9.2.
    let mut sys = build(&STOPPER.replace("stopper@9", "stopper@9.2")).unwrap();
    let r = sys.run(RunOptions::default()).unwrap();
    assert_eq!(
        r.status,
        RunStatus::Terminated {
            unit: "S".into(),
            time: 9.2
        }
    );
    let t = &r.time;
    assert_eq!(&t[t.len() - 2..], &[9.0, 9.2]);
    assert!((r.series("S.y").unwrap().last().unwrap() - 9.2).abs() < 1e-12);
}

/// A stopper stepping every 20 base steps of 0.01 s beside a clock (y = its time) and a
/// gain fed by the stopper.
const MULTI_RATE_END: &str = r#"
[experiment]
stop_time = 20
step = 0.01
[[units]]
name = "S"
fmu = "stopper@END"
step_multiple = MULTIPLE
[[units]]
name = "C"
fmu = "clock"
[[units]]
name = "G"
fmu = "gain"
[[connections]]
from = "S.y"
to = "G.u"
"#;

/// Issue 27: a multi-rate unit that ends the simulation (FMI 2.0 section 4.2.3) during
/// its long step is ahead of the others; the last row was labelled with its time but
/// held the others' values from the start of its step (truck + Reference Stair at
/// step_multiple 200: the 9.0 s row a copy of the 8.8 s row). The others now step on to
/// the time it ended at (or the last base step before it), and the last row holds every
/// unit's values at the row's time.
#[test]
fn a_multi_rate_unit_that_ends_the_run_lets_the_others_reach_its_time() {
    // (end, step_multiple, time of the last row): 8.9 in the step 8.8 -> 9.0; 8.5 in
    // 8 -> 9; 8.905 between base steps: the rows end at 8.9, where every unit is.
    for (end, multiple, last) in [(8.9, 20, 8.9), (8.5, 100, 8.5), (8.905, 20, 8.9)] {
        for alg in ["gauss-seidel", "jacobi"] {
            let text = MULTI_RATE_END
                .replace("END", &end.to_string())
                .replace("MULTIPLE", &multiple.to_string())
                .replace(
                    "step = 0.01",
                    &format!("step = 0.01\nalgorithm = \"{alg}\""),
                );
            let mut sys = build(&text).unwrap();
            let r = sys
                .run(RunOptions::default())
                .expect("an end, not a failure");
            let case = format!("{alg}, stopper@{end}, step_multiple = {multiple}");
            let RunStatus::Terminated { unit, time } = &r.status else {
                panic!("{case}: status {:?}", r.status)
            };
            assert_eq!(unit, "S", "{case}");
            assert!((time - last).abs() < 1e-9, "{case}: ended at {time}");
            let t = *r.time.last().unwrap();
            assert!((t - last).abs() < 1e-9, "{case}: last row at {t}");
            assert!(
                (r.final_time - last).abs() < 1e-9,
                "{case}: {}",
                r.final_time
            );
            let clock = *r.series("C.y").unwrap().last().unwrap();
            assert!(
                (clock - t).abs() < 1e-9,
                "{case}: the clock's value in the row at {t} is {clock}"
            );
            let s = *r.series("S.y").unwrap().last().unwrap();
            assert!((s - end).abs() < 1e-12, "{case}: the stopper ended at {s}");
            let g = *r.series("G.y").unwrap().last().unwrap();
            assert!((g - end).abs() < 1e-12, "{case}: the gain saw {g}");
            assert_eq!(
                r.time.iter().filter(|x| (**x - t).abs() < 1e-9).count(),
                1,
                "{case}: one last row"
            );
        }
    }
}

#[test]
fn an_interrupted_run_keeps_what_was_computed() {
    let mut sys = build(
        &STOPPER
            .replace("stopper@9", "stopper@1e9")
            .replace("stop_time = 20", "stop_time = 1e6"),
    )
    .unwrap();
    let flag = Arc::new(AtomicBool::new(false));
    let set = Arc::clone(&flag);
    // Asked to stop from another thread, as a signal handler would.
    let asker = std::thread::spawn(move || {
        std::thread::sleep(std::time::Duration::from_millis(30));
        set.store(true, Ordering::Relaxed);
    });
    let r = sys
        .run(RunOptions {
            interrupt: Some(flag),
            stop_time: Some(1e6),
            step: Some(1e-3),
            output_interval: Some(1.0),
            ..Default::default()
        })
        .unwrap();
    asker.join().unwrap();
    let RunStatus::Interrupted { time } = r.status else {
        panic!("status {:?}", r.status)
    };
    assert!(time > 0.0 && time < 1e6, "stopped when asked: t = {time}");
    assert_eq!(r.final_time, time);
    assert_eq!(
        *r.time.last().unwrap(),
        time,
        "the last completed step is recorded"
    );
    assert!((r.series("S.y").unwrap().last().unwrap() - time).abs() < 1e-9);
}

type Rows = Arc<Mutex<Vec<(Table, f64, Vec<f64>)>>>;
type Headers = Arc<Mutex<Vec<(Table, Vec<String>, Vec<VarType>)>>>;

/// Collects what a sink receives.
#[derive(Default, Clone)]
struct Collect {
    rows: Rows,
    headers: Headers,
    fail_after: Option<usize>,
    seen: Arc<AtomicUsize>,
}

impl RowSink for Collect {
    fn begin(
        &mut self,
        table: Table,
        names: &[String],
        _units: &[String],
        types: &[VarType],
    ) -> Result<(), String> {
        self.headers
            .lock()
            .unwrap()
            .push((table, names.to_vec(), types.to_vec()));
        Ok(())
    }
    fn row(&mut self, table: Table, time: f64, values: &[f64]) -> Result<(), String> {
        let n = self.seen.fetch_add(1, Ordering::Relaxed);
        if self.fail_after.is_some_and(|k| n >= k) {
            return Err("cannot write results.csv: No space left on device (os error 28)".into());
        }
        self.rows
            .lock()
            .unwrap()
            .push((table, time, values.to_vec()));
        Ok(())
    }
}

#[test]
fn rows_stream_to_a_sink_and_are_not_kept_in_memory() {
    let mut sys = build(&two_inertias("gauss-seidel", 1e-3, 1.0)).unwrap();
    let sink = Collect::default();
    let r = sys
        .run(RunOptions {
            sink: Some(Box::new(sink.clone())),
            output_interval: Some(0.1),
            ..Default::default()
        })
        .unwrap();
    assert!(r.time.is_empty() && r.columns.iter().all(Vec::is_empty));
    assert!(r.bond_time.is_empty());
    let rows = sink.rows.lock().unwrap();
    let results: Vec<f64> = rows
        .iter()
        .filter(|(t, ..)| *t == Table::Results)
        .map(|(_, time, _)| *time)
        .collect();
    assert_eq!(results.len(), 11, "{results:?}");
    assert!((results[10] - 1.0).abs() < 1e-12);
    let headers = sink.headers.lock().unwrap();
    assert_eq!(headers[0].0, Table::Results);
    assert!(headers[0].1.contains(&"A.speed".to_string()));
    assert_eq!(headers[1].0, Table::Bonds);
    assert_eq!(headers[1].1[0], "shaft.power_a");
}

#[test]
fn a_sink_that_cannot_write_stops_the_run_with_its_message() {
    let mut sys = build(&two_inertias("gauss-seidel", 1e-3, 1.0)).unwrap();
    let sink = Collect {
        fail_after: Some(5),
        ..Default::default()
    };
    match sys.run(RunOptions {
        sink: Some(Box::new(sink)),
        ..Default::default()
    }) {
        Err(RunError::Output { message, partial }) => {
            assert!(
                message.contains("results.csv") && message.contains("No space"),
                "{message}"
            );
            assert!(
                partial.final_time < 0.01,
                "stopped at once: {}",
                partial.final_time
            );
        }
        other => panic!(
            "expected an output error, got {:?}",
            other.map(|r| r.status)
        ),
    }
}

#[test]
fn bond_rows_follow_the_output_interval_and_keep_the_energy() {
    let mut sys = build(&two_inertias("gauss-seidel", 1e-3, 1.0)).unwrap();
    let sparse = sys
        .run(RunOptions {
            output_interval: Some(0.1),
            ..Default::default()
        })
        .unwrap();
    let mut sys = build(&two_inertias("gauss-seidel", 1e-3, 1.0)).unwrap();
    let dense = sys
        .run(RunOptions {
            output_interval: Some(0.1),
            bonds_every_step: true,
            ..Default::default()
        })
        .unwrap();
    // 1000 steps: 11 rows at the interval, 1001 with every step.
    assert_eq!(sparse.bond_time.len(), 11);
    assert_eq!(dense.bond_time.len(), 1001);
    assert_eq!(sparse.bond_time, sparse.time);
    // Energies are cumulative: the sparse rows are the dense rows at those times.
    let (es, ed) = (
        sparse.series("shaft.energy").unwrap(),
        dense.series("shaft.energy").unwrap(),
    );
    for (k, e) in es.iter().enumerate() {
        assert!((e - ed[100 * k]).abs() < 1e-12, "row {k}");
    }
    // A sparse power is the mean of the dense ones over its interval.
    let (ps, pd) = (
        sparse.series("shaft.power_b").unwrap(),
        dense.series("shaft.power_b").unwrap(),
    );
    let mean: f64 = pd[501..=600].iter().sum::<f64>() / 100.0;
    assert!(
        (ps[6] - mean).abs() < 1e-9 * mean.abs().max(1.0),
        "{} vs {mean}",
        ps[6]
    );
}

#[test]
fn a_bond_whose_residual_exceeds_the_energy_moved_warns() {
    // Side b claims power leaves B where it enters: both sides then take energy.
    let text = two_inertias("gauss-seidel", 1e-3, 1.0).replace(
        "b = \"B.shaft\"",
        "b = { unit = \"B\", effort = \"torque\", flow = \"speed_in\", input = \"flow\", power_into_unit = false }",
    );
    let mut sys = build(&text).unwrap();
    let r = sys.run(RunOptions::default()).unwrap();
    let bond = r.bond("shaft").unwrap();
    assert!(bond.residual_energy.abs() > bond.energy_transferred.abs());
    let w = r
        .warnings
        .iter()
        .find(|w| w.contains("bond 'shaft'"))
        .unwrap_or_else(|| panic!("no warning in {:?}", r.warnings));
    assert!(
        w.contains("exceeds the energy moved") && w.contains("power_into_unit"),
        "{w}"
    );
    // The correct sign does not warn.
    let mut sys = build(&two_inertias("gauss-seidel", 1e-3, 1.0)).unwrap();
    let r = sys.run(RunOptions::default()).unwrap();
    assert!(
        !r.warnings.iter().any(|w| w.contains("exceeds")),
        "{:?}",
        r.warnings
    );
}

/// A unit with one input and ten outputs (`y0 = u`, the others constant) that counts the
/// values the master reads.
struct Wide {
    name: String,
    u: f64,
    reads: Arc<AtomicUsize>,
}

impl orchestrator::Unit for Wide {
    fn name(&self) -> &str {
        &self.name
    }
    fn interface(&self) -> orchestrator::UnitInterface {
        use orchestrator::{Causality, VariableInfo};
        let mut variables = vec![VariableInfo::real(
            "u",
            100,
            Causality::Input,
            "",
            Some(0.0),
        )];
        for i in 0..10 {
            variables.push(VariableInfo::real(
                &format!("y{i}"),
                i,
                Causality::Output,
                "",
                None,
            ));
        }
        orchestrator::UnitInterface {
            variables,
            ..Default::default()
        }
    }
    fn setup_experiment(
        &mut self,
        _: f64,
        _: Option<f64>,
        _: Option<f64>,
    ) -> Result<(), orchestrator::UnitError> {
        Ok(())
    }
    fn enter_initialization(&mut self) -> Result<(), orchestrator::UnitError> {
        Ok(())
    }
    fn exit_initialization(&mut self) -> Result<(), orchestrator::UnitError> {
        Ok(())
    }
    fn set_real(&mut self, _: &[u32], values: &[f64]) -> Result<(), orchestrator::UnitError> {
        if let Some(v) = values.first() {
            self.u = *v;
        }
        Ok(())
    }
    fn get_real(&mut self, vrs: &[u32], out: &mut [f64]) -> Result<(), orchestrator::UnitError> {
        self.reads.fetch_add(vrs.len(), Ordering::Relaxed);
        for (vr, o) in vrs.iter().zip(out) {
            *o = if *vr == 0 { self.u } else { f64::from(*vr) };
        }
        Ok(())
    }
    fn do_step(&mut self, _: f64, _: f64) -> Result<(), orchestrator::UnitError> {
        Ok(())
    }
}

#[test]
fn only_exchanged_outputs_are_read_every_step_recorded_ones_on_recording_steps() {
    let text = r#"
[experiment]
stop_time = 1.0
step = 1e-3
output_interval = 0.1
[[units]]
name = "A"
fmu = "wide"
[[units]]
name = "B"
fmu = "wide"
[[connections]]
from = "A.y0"
to = "B.u"
[record]
variables = ["B.y3"]
"#;
    let reads: Vec<Arc<AtomicUsize>> = (0..2).map(|_| Arc::new(AtomicUsize::new(0))).collect();
    let r2 = reads.clone();
    let mut loader = move |s: &orchestrator::spec::UnitSpec,
                           _: &std::path::Path|
          -> Result<Box<dyn orchestrator::Unit>, orchestrator::UnitError> {
        let i = usize::from(s.name == "B");
        Ok(Box::new(Wide {
            name: s.name.clone(),
            u: 0.0,
            reads: Arc::clone(&r2[i]),
        }))
    };
    let spec = orchestrator::spec::SystemSpec::from_toml_str(text, std::path::Path::new("t.toml"))
        .unwrap();
    let mut sys =
        orchestrator::System::build(spec, std::path::Path::new("."), "t.toml", &mut loader)
            .unwrap();
    for r in &reads {
        r.store(0, Ordering::Relaxed);
    }
    let result = sys.run(RunOptions::default()).unwrap();
    assert_eq!(result.steps, 1000);
    let a = reads[0].load(Ordering::Relaxed);
    let b = reads[1].load(Ordering::Relaxed);
    // The final values read every variable once (10 outputs + the input) after the run.
    let final_reads = 11;
    // A: y0 after every step and at initialization (a few passes); never the nine others.
    assert!(a - final_reads <= 1000 + 10, "A read {a} values");
    // B: nothing exchanged; y3 on the 11 recording rows only.
    assert_eq!(b - final_reads, 11, "B read {b} values");
    assert_eq!(result.series("B.y3").unwrap(), &[3.0; 11]);
}
