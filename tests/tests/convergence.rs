//! Observed order of convergence of each truck unit's internal integrator, measured
//! inside the coupled truck (all four FMUs through the orchestrator, communication step
//! 1 ms): one unit at a time runs Euler or RK4 at internal steps h, h/2, h/4 while the
//! others stay at RK4 2.5e-4 s; the error is the largest difference of the vehicle and
//! engine speeds from the same system with that unit at a much smaller RK4 step. Within a
//! communication step the inputs are held, so the coupling error is the same in every
//! run and cancels: what is left is the unit's own integration error.
//!
//! Measured on main (2026-12-15), error ratio per halving, before the first shift (0-9 s)
//! and across the first two shifts (0-20 s):
//! - Euler, every unit: 2.0 (first order) in both windows;
//! - RK4, VehiclePitch: 21-29 (fourth order; 16 in the limit; 17-19 on 2026-12-24);
//! - RK4, Drivetrain: ratios 2.2-7.3, observed order 1.6 (0-20 s) to 2.3 (0-9 s) — the torque converter's capacity and torque-ratio curves
//!   are piecewise linear tables (parameters.md §4), so the right-hand side has kinks
//!   where the speed ratio crosses a table point: each crossing leaves a local error of
//!   O(h^2) and limits the global order to about 2;
//! - RK4, Engine: ratios 1.4-7.4, observed order 1.7-2.4, at errors below 3e-7 — the idle governor's conditional
//!   integration (anti-windup) switches its integrator on and off, a discontinuous
//!   right-hand side, and the min/max fuel selection has kinks; the order is 1-2.
//!
//! Before the shift-event fix in the drivetrain's shift logic the error stopped shrinking
//! after the 1->2 shift (a shift started on the internal-step grid, an O(h) timing error);
//! the 0-20 s window pins that.

use std::path::Path;

use orchestrator::{RunOptions, RunResult, System, Value};

const UNITS: [&str; 3] = ["Engine", "Drivetrain", "VehiclePitch"];
const EULER: i64 = 0;
const RK4: i64 = 1;

/// The truck to `stop` with `unit` on `integrator` at `h`, the others RK4 2.5e-4 s.
fn run(stop: f64, unit: &str, integrator: i64, h: f64) -> RunResult {
    for u in ["Engine", "Drivetrain", "VehiclePitch", "Driver"] {
        crate::common::fmu(u);
    }
    let mut set = Vec::new();
    for u in UNITS {
        let (code, step) = if u == unit {
            (integrator, h)
        } else {
            (RK4, 2.5e-4)
        };
        set.push((format!("{u}.integrator"), Value::Integer(code)));
        set.push((format!("{u}.internal_step"), Value::Real(step)));
    }
    System::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../systems/class6-truck/system.toml"))
        .unwrap()
        .run(RunOptions {
            stop_time: Some(stop),
            step: Some(1e-3),
            output_interval: Some(1e-3),
            set,
            ..RunOptions::default()
        })
        .unwrap_or_else(|e| panic!("{unit} integrator {integrator} h {h:e}: {e}"))
}

/// Largest difference up to `stop` (s) of the vehicle speed (m/s) plus that of the
/// engine speed (rad/s) scaled by 0.01 (so both count about equally).
fn error(a: &RunResult, b: &RunResult, stop: f64) -> f64 {
    let rows = a.time.iter().take_while(|&&t| t <= stop + 1e-9).count();
    let max_diff = |name: &str| {
        a.series(name).unwrap()[..rows]
            .iter()
            .zip(b.series(name).unwrap())
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max)
    };
    max_diff("VehiclePitch.speed") + 0.01 * max_diff("Engine.speed")
}

/// Errors at h, h/2, h/4 and the two error ratios for each window from 0 to one of
/// `stops`. One set of runs to the last stop serves every window: the samples before a
/// run's end do not depend on when it ends.
fn measure(unit: &str, integrator: i64, h: f64, stops: &[f64]) -> Vec<([f64; 3], [f64; 2])> {
    let last = stops.iter().copied().fold(0.0, f64::max);
    let reference = run(last, unit, RK4, 1.5625e-5_f64.min(h / 16.0));
    let runs = [h, h / 2.0, h / 4.0].map(|step| run(last, unit, integrator, step));
    stops
        .iter()
        .map(|&stop| {
            let e = [0, 1, 2].map(|k| error(&runs[k], &reference, stop));
            let ratios = [e[0] / e[1], e[1] / e[2]];
            eprintln!(
                "{unit} integrator {integrator} h {h:e} 0-{stop} s: errors {e:?} ratios {ratios:.2?}"
            );
            (e, ratios)
        })
        .collect()
}

/// Observed order over h -> h/4, asserted in `band`; every halving must also shrink the
/// error.
fn assert_order(what: &str, e: [f64; 3], ratios: [f64; 2], band: (f64, f64)) {
    let order = (e[0] / e[2]).log2() / 2.0;
    assert!(
        order >= band.0 && order <= band.1 && ratios.iter().all(|r| *r > 1.0),
        "{what}: observed order {order:.2} outside {band:?} (errors {e:?}, ratios {ratios:.2?})"
    );
}

#[test]
fn euler_is_first_order_in_every_unit_before_and_across_shifts() {
    for (unit, h) in [
        ("Engine", 2.5e-4),
        ("Drivetrain", 1.5625e-5),
        ("VehiclePitch", 2.5e-4),
    ] {
        let stops = [9.0, 20.0];
        for (stop, (e, ratios)) in stops.into_iter().zip(measure(unit, EULER, h, &stops)) {
            // First order: the error halves with the step (ratio 2.00-2.01 measured).
            assert_order(&format!("{unit} Euler 0-{stop} s"), e, ratios, (0.9, 1.15));
        }
    }
}

#[test]
fn rk4_is_fourth_order_on_smooth_units_and_converges_in_every_unit() {
    let (e, ratios) = measure("VehiclePitch", RK4, 1e-3, &[20.0])[0];
    // Fourth order: 16 per halving in the limit; 17-19 measured at these steps (2026-12-24).
    assert_order("VehiclePitch RK4", e, ratios, (3.5, 5.0));
    for (unit, h) in [("Drivetrain", 5e-4), ("Engine", 1e-3)] {
        let stops = [9.0, 20.0];
        for (stop, (e, ratios)) in stops.into_iter().zip(measure(unit, RK4, h, &stops)) {
            // Kinks and switches in the laws (see the module docs) limit the order:
            // 1.6-2.2 measured. The error must shrink at every halving and be small.
            assert_order(&format!("{unit} RK4 0-{stop} s"), e, ratios, (1.2, 5.0));
            assert!(e[0] < 1e-6, "{unit} RK4 error {:e} at h = {h:e}", e[0]);
        }
    }
}
