//! The master on in-memory units: bonds, energy, convergence, algorithms, init, failures.

use crate::common::*;
use orchestrator::{RunError, RunOptions};

fn last(r: &orchestrator::RunResult, name: &str) -> f64 {
    *r.series(name)
        .unwrap_or_else(|| panic!("no series {name}"))
        .last()
        .unwrap()
}

#[test]
fn bond_conserves_energy_and_books_the_residual() {
    for alg in ["gauss-seidel", "jacobi"] {
        let mut sys = build(&two_inertias(alg, 1e-3, 1.0)).unwrap();
        let r = sys.run(RunOptions::default()).unwrap();
        assert_eq!(r.steps, 1000);
        let e0 = r.series("A.energy").unwrap()[0] + r.series("B.energy").unwrap()[0];
        let e1 = last(&r, "A.energy") + last(&r, "B.energy");
        assert!((e0 - 0.5).abs() < 1e-15);
        let bond = r.bond("shaft").unwrap();
        // The bond transferred energy into B equal to B's energy gain, and out of A equal to A's loss.
        let gain_b = last(&r, "B.energy");
        let loss_a = 0.5 - last(&r, "A.energy");
        eprintln!(
            "{alg}: E0 = {e0}, E1 = {e1}, drift = {:.3e}, residual = {:.3e}, into B {:.6} (gain {gain_b:.6}), into A {:.6} (loss {loss_a:.6})",
            e1 - e0,
            bond.residual_energy,
            bond.energy_transferred,
            bond.energy_into_a
        );
        // Total energy conserved at h = 1e-3 over 2.25 periods: to 0.5 % of the initial energy
        // with Gauss-Seidel (measured 0.35 %), 6 % with Jacobi (measured 5.6 %).
        let tol = if alg == "jacobi" { 0.06 } else { 0.005 };
        assert!((e1 - e0).abs() < tol * e0, "{alg}: drift {}", e1 - e0);
        // What the coupling created is what the bookkeeping says (trapezoid error << residual):
        // within 1 % of the drift.
        assert!(
            (bond.residual_energy - (e1 - e0)).abs() < 0.01 * (e1 - e0).abs() + 1e-7,
            "{alg}: residual {} vs drift {}",
            bond.residual_energy,
            e1 - e0
        );
        assert!((bond.energy_transferred - gain_b).abs() < 1e-4, "{alg}");
        assert!((-bond.energy_into_a - loss_a).abs() < 1e-4, "{alg}");
        assert!(bond.activity > 0.4);
        // Per-step bond table: residual power = power_a + power_b, energy cumulative.
        let pa = r.series("shaft.power_a").unwrap();
        let pb = r.series("shaft.power_b").unwrap();
        let res = r.series("shaft.residual_power").unwrap();
        assert_eq!(pa.len(), 1001);
        for i in 0..pa.len() {
            assert!((pa[i] + pb[i] - res[i]).abs() < 1e-12);
        }
        assert!(
            (r.series("shaft.energy").unwrap().last().unwrap() - bond.energy_transferred).abs()
                < 1e-15
        );
    }
}

#[test]
fn converges_first_order_to_the_monolithic_solution() {
    for alg in ["gauss-seidel", "jacobi"] {
        let mut errors = Vec::new();
        for h in [4e-3, 2e-3, 1e-3, 5e-4] {
            let mut sys = build(&two_inertias(alg, h, 0.5)).unwrap();
            let r = sys.run(RunOptions::default()).unwrap();
            let t = r.time.clone();
            let w1 = r.series("A.speed").unwrap();
            let err = t
                .iter()
                .zip(w1)
                .map(|(t, w)| (w - two_inertias_exact(*t).0).abs())
                .fold(0.0, f64::max);
            errors.push(err);
        }
        let ratios: Vec<f64> = errors.windows(2).map(|w| w[0] / w[1]).collect();
        eprintln!("{alg}: max errors {errors:?}, ratios {ratios:?}");
        assert!(
            errors[3] < 0.02,
            "{alg}: error at h = 5e-4 is {}",
            errors[3]
        );
        for q in ratios {
            assert!((1.7..2.3).contains(&q), "{alg}: not first order, ratio {q}");
        }
    }
}

const CHAIN: &str = r#"
[experiment]
stop_time = 0.5
step = 0.1
algorithm = "ALG"
[[units]]
name = "Clk"
fmu = "clock"
[[units]]
name = "B"
fmu = "gain"
[[units]]
name = "C"
fmu = "gain"
[[connections]]
from = "Clk.y"
to = "B.u"
[[connections]]
from = "B.y"
to = "C.u"
"#;

#[test]
fn jacobi_delays_each_link_by_one_step_gauss_seidel_does_not() {
    let mut gs = build(&CHAIN.replace("ALG", "gauss-seidel")).unwrap();
    assert_eq!(gs.stepping_order(), vec!["Clk", "B", "C"]);
    let r = gs.run(RunOptions::default()).unwrap();
    let (t, b, c) = (
        r.series("time").unwrap(),
        r.series("B.y").unwrap(),
        r.series("C.y").unwrap(),
    );
    for i in 0..t.len() {
        assert!(
            (b[i] - t[i]).abs() < 1e-12 && (c[i] - t[i]).abs() < 1e-12,
            "GS row {i}: t {} B {} C {}",
            t[i],
            b[i],
            c[i]
        );
    }
    let mut j = build(&CHAIN.replace("ALG", "jacobi")).unwrap();
    let r = j.run(RunOptions::default()).unwrap();
    let (t, b, c) = (
        r.series("time").unwrap(),
        r.series("B.y").unwrap(),
        r.series("C.y").unwrap(),
    );
    assert_eq!(t.len(), 6);
    for i in 1..t.len() {
        let expect_b = t[i] - 0.1;
        let expect_c = (t[i] - 0.2).max(0.0);
        assert!(
            (b[i] - expect_b).abs() < 1e-12,
            "Jacobi B row {i}: {} vs {expect_b}",
            b[i]
        );
        assert!(
            (c[i] - expect_c).abs() < 1e-12,
            "Jacobi C row {i}: {} vs {expect_c}",
            c[i]
        );
    }
}

#[test]
fn threaded_jacobi_matches_serial_jacobi() {
    let serial = build(&two_inertias("jacobi", 1e-3, 0.2))
        .unwrap()
        .run(RunOptions::default())
        .unwrap();
    let text = two_inertias("jacobi", 1e-3, 0.2).replace(
        "algorithm = \"jacobi\"",
        "algorithm = \"jacobi\"\nthreads = 2",
    );
    let threaded = build(&text).unwrap().run(RunOptions::default()).unwrap();
    assert_eq!(serial.columns, threaded.columns);
}

#[test]
fn initialization_propagates_to_a_fixed_point_and_reports_loops() {
    // Loop A.y = 0.5 B.y + 1, B.y = A.y: settles at 2 (contraction).
    let settle = r#"
[experiment]
stop_time = 0.1
step = 0.1
[[units]]
name = "A"
fmu = "gain"
parameters = { k = 0.5, c = 1.0 }
[[units]]
name = "B"
fmu = "gain"
[[connections]]
from = "A.y"
to = "B.u"
[[connections]]
from = "B.y"
to = "A.u"
"#;
    let r = build(settle).unwrap().run(RunOptions::default()).unwrap();
    assert!(
        (r.series("B.y").unwrap()[0] - 2.0).abs() < 1e-9,
        "{:?}",
        r.series("B.y")
    );
    // k = 1, c = 1: y grows by one each pass, no fixed point.
    let diverge = settle.replace("k = 0.5", "k = 1.0");
    match build(&diverge).unwrap().run(RunOptions::default()) {
        Err(RunError::InitLoop(msg)) => {
            assert!(msg.contains("algebraic loop through units A, B"), "{msg}");
            assert!(
                msg.contains("connection A.y -> B.u") && msg.contains("connection B.y -> A.u"),
                "{msg}"
            );
        }
        other => panic!(
            "expected an init loop error, got {:?}",
            other.map(|r| r.steps)
        ),
    }
}

#[test]
fn a_failing_unit_stops_the_run_with_unit_time_and_log() {
    let text = r#"
[experiment]
stop_time = 1.0
step = 0.1
[[units]]
name = "Clk"
fmu = "clock"
[[units]]
name = "Bad"
fmu = "failing@0.3"
[[connections]]
from = "Clk.y"
to = "Bad.u"
"#;
    match build(text).unwrap().run(RunOptions::default()) {
        Err(RunError::Failed { failure, partial }) => {
            let msg = failure.to_string();
            assert_eq!(failure.unit, "Bad");
            assert!((failure.time - 0.3).abs() < 1e-12);
            assert!(
                msg.starts_with("unit 'Bad' failed at t = 0.30000000000000004 s in doStep")
                    || msg.starts_with("unit 'Bad' failed at t = 0.3 s in doStep"),
                "{msg}"
            );
            assert!(msg.contains("solver diverged at t = 0.3"), "{msg}");
            // Rows at 0, 0.1, 0.2, 0.3 were completed and kept.
            assert_eq!(partial.time.len(), 4, "{:?}", partial.time);
            assert!((partial.final_time - 0.3).abs() < 1e-12);
            assert!((partial.series("Bad.y").unwrap()[3] - 0.3).abs() < 1e-12);
        }
        other => panic!("expected a failure, got {:?}", other.map(|r| r.steps)),
    }
}

#[test]
fn multi_rate_units_step_at_their_multiple() {
    let text = r#"
[experiment]
stop_time = 1.0
step = 0.1
[[units]]
name = "Clk"
fmu = "clock"
[[units]]
name = "Slow"
fmu = "clock"
step_multiple = 5
"#;
    let r = build(text).unwrap().run(RunOptions::default()).unwrap();
    let slow = r.series("Slow.y").unwrap();
    let fast = r.series("Clk.y").unwrap();
    assert_eq!(
        r.unit_stats.iter().map(|s| s.steps).collect::<Vec<_>>(),
        vec![10, 2]
    );
    assert!(
        (slow[3] - 0.5).abs() < 1e-12
            && (slow[5] - 0.5).abs() < 1e-12
            && (slow[6] - 1.0).abs() < 1e-12,
        "{slow:?}"
    );
    assert!((fast[3] - 0.3).abs() < 1e-12);
}

#[test]
fn variable_step_follows_the_energy_residual() {
    let text = two_inertias("gauss-seidel", 1e-3, 1.0).replace(
        "algorithm = \"gauss-seidel\"",
        "algorithm = \"gauss-seidel\"\n[experiment.variable_step]\nmin_step = 1e-5\nmax_step = 1e-2\nrtol = 1e-2\natol = 1e-7\nrollback = ROLL",
    );
    let fixed = build(&two_inertias("gauss-seidel", 1e-3, 1.0))
        .unwrap()
        .run(RunOptions::default())
        .unwrap();
    for rollback in ["false", "true"] {
        let r = build(&text.replace("ROLL", rollback))
            .unwrap()
            .run(RunOptions::default())
            .unwrap();
        let (lo, hi) = r.step_range;
        let bond = r.bond("shaft").unwrap();
        eprintln!(
            "rollback {rollback}: {} steps, {} rejected, h in [{lo:.2e}, {hi:.2e}], residual {:.3e} J (fixed 1e-3: {} steps, {:.3e} J)",
            r.steps,
            r.rejected_steps,
            bond.residual_energy,
            fixed.steps,
            fixed.bond("shaft").unwrap().residual_energy
        );
        assert!((r.final_time - 1.0).abs() < 1e-12);
        assert!(lo >= 1e-5 * (1.0 - 1e-12) && hi <= 1e-2 * (1.0 + 1e-12));
        assert!(hi > 1.5 * lo, "the step must adapt");
        assert!(bond.max_abs_residual_power.is_finite());
        if rollback == "true" {
            assert!(r.rejected_steps > 0 || bond.residual_energy.abs() < 0.01);
        } else {
            assert_eq!(r.rejected_steps, 0);
        }
        let e1 = last(&r, "A.energy") + last(&r, "B.energy");
        assert!((e1 - 0.5).abs() < 0.01, "energy drift {}", e1 - 0.5);
    }
}

#[test]
fn overrides_final_values_and_rerun() {
    let mut sys = build(&two_inertias("gauss-seidel", 1e-3, 0.1)).unwrap();
    sys.set_value("B.k", orchestrator::Value::Real(400.0))
        .unwrap();
    let r = sys
        .run(RunOptions {
            stop_time: Some(0.2),
            ..Default::default()
        })
        .unwrap();
    assert_eq!(r.final_value("B.k"), Some(400.0));
    assert!(r.final_value("B.theta").unwrap().abs() > 0.0);
    assert!((r.final_time - 0.2).abs() < 1e-12);
    let e = sys
        .set_value("B.kk", orchestrator::Value::Real(1.0))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("unit 'B' has no variable 'kk' (did you mean 'k'?)"),
        "{e}"
    );
    let e = sys
        .set_value("B.k", orchestrator::Value::Boolean(true))
        .unwrap_err()
        .to_string();
    assert!(e.contains("B.k is Real but the value true is not"), "{e}");
    // RunOptions::set holds for one run only.
    let once = sys
        .run(RunOptions {
            stop_time: Some(0.2),
            set: vec![("B.k".into(), orchestrator::Value::Real(100.0))],
            ..Default::default()
        })
        .unwrap();
    assert_eq!(once.final_value("B.k"), Some(100.0));
    // Runs again after reset: the same result.
    let again = sys
        .run(RunOptions {
            stop_time: Some(0.2),
            ..Default::default()
        })
        .unwrap();
    assert_eq!(again.final_value("B.k"), Some(400.0));
}

#[test]
fn tables_drive_inputs_with_interpolation() {
    let scratch = tempfile::tempdir().unwrap();
    let dir = scratch.path().to_path_buf();
    std::fs::write(dir.join("cycle.csv"), "time,speed_ref\n0,0\n1,10\n2,10\n").unwrap();
    let text = r#"
[experiment]
stop_time = 2.0
step = 0.25
[[tables]]
name = "cycle"
file = "cycle.csv"
[[units]]
name = "G"
fmu = "gain"
[[connections]]
from = "cycle.speed_ref"
to = "G.u"
scale = 2.0
"#;
    let r = build_in(text, &dir)
        .unwrap()
        .run(RunOptions::default())
        .unwrap();
    let g = r.series("G.y").unwrap();
    // Inputs are held over a step: the row at t = 0.5 shows 2 * table(0.25) = 5.
    assert!((g[2] - 5.0).abs() < 1e-12, "{g:?}");
    assert!((g[8] - 20.0).abs() < 1e-12);
    let step = text.replace(
        "file = \"cycle.csv\"",
        "file = \"cycle.csv\"\ninterpolation = \"step\"",
    );
    let r = build_in(&step, &dir)
        .unwrap()
        .run(RunOptions::default())
        .unwrap();
    assert!((r.series("G.y").unwrap()[3]).abs() < 1e-12);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_quantum_keeps_every_variable_step_a_whole_multiple_over_long_runs() {
    let text = two_inertias("gauss-seidel", 1e-3, 100.0).replace(
        "algorithm = \"gauss-seidel\"",
        "algorithm = \"gauss-seidel\"\noutput_interval = 1.0\n[experiment.variable_step]\nmin_step = 1e-3\nmax_step = 1e-2\nquantum = 1e-3\nrtol = 1e-2\natol = 1e-4",
    ) + "[[units]]\nname = \"M\"\nfmu = \"millis\"\n";
    let text = text.replace(
        "variables = [\"A.*\", \"B.*\"]",
        "variables = [\"A.*\", \"B.*\", \"M.*\"]",
    );
    let r = build(&text)
        .unwrap()
        .run(RunOptions::default())
        .unwrap_or_else(|e| panic!("{e}"));
    assert!((r.final_time - 100.0).abs() < 1e-9, "{}", r.final_time);
    assert!(r.steps > 10_000 && r.steps < 100_000, "{} steps", r.steps);
    let (lo, hi) = r.step_range;
    assert!(
        (lo - 1e-3).abs() < 1e-12 && (hi - 1e-2).abs() < 1e-12,
        "{lo} {hi}"
    );
}

#[test]
fn a_discarded_step_is_redone_smaller_when_states_can_be_restored() {
    let text = two_inertias("gauss-seidel", 1e-3, 1.0).replace(
        "algorithm = \"gauss-seidel\"",
        "algorithm = \"gauss-seidel\"\n[experiment.variable_step]\nmin_step = 1e-4\nmax_step = 1e-2\nrtol = 1e-1\natol = 1e-3",
    ) + "[[units]]\nname = \"P\"\nfmu = \"picky@4e-3\"\n";
    let r = build(&text)
        .unwrap()
        .run(RunOptions::default())
        .unwrap_or_else(|e| panic!("{e}"));
    assert!((r.final_time - 1.0).abs() < 1e-12);
    assert!(r.rejected_steps > 0);
    assert!(
        r.step_range.1 <= 4e-3 * (1.0 + 1e-12),
        "no accepted step is longer than the unit allows: {:?}",
        r.step_range
    );
    // The clock unit saw every accepted step exactly once: its time is the final time.
    assert!((r.final_value("P.y").unwrap() - 1.0).abs() < 1e-12);
    // Without rollback the discard ends the run, naming the unit.
    let no_rb = text.replace("atol = 1e-3", "atol = 1e-3\nrollback = false");
    match build(&no_rb).unwrap().run(RunOptions::default()) {
        Err(orchestrator::RunError::Failed { failure, .. }) => {
            assert_eq!(failure.unit, "P");
            assert_eq!(failure.error.kind, orchestrator::FailureKind::Discard);
        }
        Err(e) => panic!("unexpected error {e}"),
        Ok(_) => panic!("expected the discard to stop the run"),
    }
}

#[test]
fn record_patterns_may_overlap_but_not_match_nothing() {
    // Regression: a pattern whose variables an earlier pattern already chose was reported
    // as "matches no variable" (the reducer records outputs of interest and more).
    let overlapping = two_inertias("gauss-seidel", 1e-3, 0.01).replace(
        r#"variables = ["A.*", "B.*"]"#,
        r#"variables = ["A.*", "A.speed", "B.*"]"#,
    );
    let r = build(&overlapping)
        .unwrap()
        .run(RunOptions::default())
        .unwrap();
    assert_eq!(
        r.names.iter().filter(|n| n.as_str() == "A.speed").count(),
        1,
        "recorded once"
    );
    let typo = two_inertias("gauss-seidel", 1e-3, 0.01).replace(
        r#"variables = ["A.*", "B.*"]"#,
        r#"variables = ["A.*", "A.sped"]"#,
    );
    let message = problems(&typo);
    assert!(
        message.contains("pattern 'A.sped' matches no variable"),
        "{message}"
    );
}
