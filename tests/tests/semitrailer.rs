//! The tractor semi-trailer's single lane change at 60 mph, both FMUs through the
//! orchestrator: the plausibility checks of issue 9 (speed, final offset, heading and yaw
//! rate, peak lateral acceleration, articulation, the unit's energy balance), the
//! activity ranking of the 169 elements, and the paper's three reductions through the
//! reducer (regenerated FMUs, fewer elements and states, close to the full model).

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use orchestrator::{RunOptions, RunResult, System};

const G: f64 = 9.81;
const MPH: f64 = 0.44704;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn system_path() -> PathBuf {
    root().join("systems/tractor-semitrailer/system.toml")
}

fn full_run() -> &'static RunResult {
    static FULL: OnceLock<RunResult> = OnceLock::new();
    FULL.get_or_init(|| {
        for unit in ["Vehicle", "LaneChangeDriver"] {
            crate::common::fmu(unit);
        }
        System::load(&system_path())
            .unwrap()
            .run(RunOptions::default())
            .unwrap()
    })
}

fn series<'a>(r: &'a RunResult, name: &str) -> &'a [f64] {
    r.series(name)
        .unwrap_or_else(|| panic!("{name} not recorded"))
}

/// (time, value) of the largest magnitude.
fn peak(r: &RunResult, name: &str) -> (f64, f64) {
    let s = series(r, name);
    let (i, v) = s
        .iter()
        .copied()
        .enumerate()
        .fold(
            (0, 0.0f64),
            |a, (i, v)| if v.abs() > a.1.abs() { (i, v) } else { a },
        );
    (r.time[i], v)
}

#[test]
fn the_lane_change_is_plausible_and_the_vehicle_balances_its_power() {
    let r = full_run();
    assert_eq!(r.final_time, 10.0);
    let speed = series(r, "Vehicle.speed");
    let (lo, hi) = speed
        .iter()
        .fold((f64::MAX, f64::MIN), |(l, h), v| (l.min(*v), h.max(*v)));
    assert!(
        (lo / MPH - 60.0).abs() < 1.0 && (hi / MPH - 60.0).abs() < 1.0,
        "speed {:.2}..{:.2} mph",
        lo / MPH,
        hi / MPH
    );
    let y = r.final_value("Vehicle.y").unwrap();
    assert!((y - 3.66).abs() < 0.3, "final lateral position {y:.3} m");
    let yaw = r.final_value("Vehicle.yaw_rate").unwrap().to_degrees();
    assert!(yaw.abs() < 0.5, "final yaw rate {yaw:.3} deg/s");
    let heading = r.final_value("Vehicle.heading").unwrap().to_degrees();
    assert!(heading.abs() < 0.5, "final heading {heading:.3} deg");
    let (t_tractor, ay) = peak(r, "Vehicle.lateral_acceleration");
    assert!(
        (0.15..=0.30).contains(&(ay.abs() / G)),
        "peak tractor lateral acceleration {:.3} g",
        ay.abs() / G
    );
    let (t_trailer, aty) = peak(r, "Vehicle.trailer_lateral_acceleration");
    let (_, yaw_peak) = peak(r, "Vehicle.yaw_rate");
    let (_, trailer_yaw_peak) = peak(r, "Vehicle.trailer_yaw_rate");
    eprintln!(
        "peak lateral acceleration: tractor {:.3} g at {t_tractor:.2} s, trailer {:.3} g at {t_trailer:.2} s \
         (rearward amplification {:.2}); peak yaw rate tractor {:.2} deg/s, trailer {:.2} deg/s; \
         final offset {y:.3} m, yaw rate {yaw:.3} deg/s, heading {heading:.3} deg",
        ay.abs() / G,
        aty.abs() / G,
        aty.abs() / ay.abs(),
        yaw_peak.to_degrees().abs(),
        trailer_yaw_peak.to_degrees().abs()
    );
    // The trailer follows: its peak comes after the tractor's.
    assert!(t_trailer > t_tractor, "{t_trailer} vs {t_tractor}");
    let articulation = r.final_value("Vehicle.articulation").unwrap().to_degrees();
    assert!(
        articulation.abs() < 0.2,
        "final articulation {articulation:.3} deg"
    );
    let (_, articulation_peak) = peak(r, "Vehicle.articulation");
    assert!(articulation_peak.to_degrees().abs() > 0.5);
    // Energy balance of the Vehicle over the run: the integrated residual (stored −
    // stored at start − port and source energy + dissipated) against its activity.
    let residual = r.final_value("Vehicle.energy.residual").unwrap();
    let activity = r.final_value("Vehicle.total_activity").unwrap();
    eprintln!("Vehicle: energy residual {residual:.3e} J of activity {activity:.3e} J");
    assert!(residual.abs() < 5e-3 * activity);
}

fn reduce(remove: &[&str], name: &str) -> reducer::ReduceReport {
    full_run();
    let options = reducer::ReduceOptions {
        threshold: None,
        remove: remove.iter().map(|s| s.to_string()).collect(),
        targets: Vec::new(),
        window: None,
        settings: reducer::RunSettings::default(),
        step_search: false,
        step_tolerance: 0.05,
        timing_rounds: 1,
        expected_kept: Vec::new(),
        tune: None,
        preserve_dissipation: false,
        keep_loaded: false,
    };
    let out = root().join("target/test-output").join(name);
    if out.exists() {
        std::fs::remove_dir_all(&out).unwrap();
    }
    std::fs::create_dir_all(&out).unwrap();
    let scenario = reducer::Scenario::load(&system_path()).unwrap();
    reducer::reduce(&scenario, &options, &out).unwrap()
}

#[test]
fn the_ranking_puts_the_trailer_inertias_and_the_longitudinal_tyre_forces_first() {
    let report = reduce(&["Vehicle\\axle*\\Jyy"], "semitrailer-jyy");
    let ranking = &report.ranking;
    assert_eq!(ranking.elements.len(), 169);
    let top: Vec<&str> = ranking.elements[..2]
        .iter()
        .map(|e| e.element.as_str())
        .collect();
    assert_eq!(top, ["Vehicle\\trailer\\Mx", "Vehicle\\trailer\\My"]);
    for e in &ranking.elements[..15] {
        eprintln!("{:>3} {:<40} {:.3} %", e.rank, e.element, e.activity_index);
    }
    // Longitudinal tyre forces (the speed controller and the rolling resistance work
    // through them) fill most of the rest of the head.
    let fx = ranking.elements[..25]
        .iter()
        .filter(|e| e.element.ends_with("\\Fx"))
        .count();
    assert!(fx >= 20, "{fx} Fx elements among the first 25");
    let eighty = ranking
        .elements
        .iter()
        .position(|e| e.cumulative >= 80.0)
        .unwrap()
        + 1;
    eprintln!("80 % of the activity in the first {eighty} elements");
    // Elements whose parameter is zero have no activity: the axles' pitch inertia, the
    // undamped trailer suspensions, the fifth wheel's free yaw.
    for e in &ranking.elements {
        let zero = e.element.ends_with("\\Jyy") && e.element.contains("axle")
            || (e.element.contains("axle4")
                || e.element.contains("axle5")
                || e.element.contains("axle6"))
                && e.element.ends_with("\\B")
            || e.element.ends_with("hitch\\K_yaw");
        // (The axles' pitch direction carries only rounding: its transport term
        // ω_z ω_x (J_xx − J_zz) vanishes with J_xx = J_zz.)
        if zero {
            assert!(
                e.activity_j < 1e-12 * ranking.total_j,
                "{}: {}",
                e.element,
                e.activity_j
            );
        }
    }
    // Removing zero inertias changes nothing.
    assert_eq!(report.elements, (169, 163));
    for o in &report.evaluation.comparison.outputs {
        assert!(o.nrms < 1e-9, "{}: {}", o.name, o.nrms);
    }
}

#[test]
fn the_papers_three_reductions_keep_the_lateral_response() {
    let a = [
        "Vehicle\\axle*\\Jxx",
        "Vehicle\\axle*\\Jyy",
        "Vehicle\\axle*\\Jzz",
    ];
    let b = [&a[..], &["Vehicle\\axle*\\Mz"]].concat();
    let c = [&b[..], &["Vehicle\\axle*\\tire*\\Mz"]].concat();
    let mut previous_states = 0;
    for (name, set, kept) in [("a", &a[..], 151), ("b", &b[..], 145), ("c", &c[..], 123)] {
        let report = reduce(set, &format!("semitrailer-{name}"));
        assert_eq!(report.elements, (169, kept), "({name})");
        // (a) and (b) lose the axles' roll and jounce states; the aligning moments of (c)
        // are resistances (no states).
        let states: i64 = report.evaluation.states_reduced.values().sum();
        let full: i64 = report.evaluation.states_full.values().sum();
        match name {
            "a" => assert_eq!(states, full - 6, "(a)"),
            "b" => assert_eq!(states, previous_states - 6, "(b)"),
            _ => assert_eq!(states, previous_states, "(c)"),
        }
        previous_states = states;
        for o in &report.evaluation.comparison.outputs {
            eprintln!("({name}) {:<38} NRMS {:.2e}", o.name, o.nrms);
            let bound = if name == "c" { 0.05 } else { 0.02 };
            if o.name.ends_with("lateral_acceleration") || o.name.ends_with("yaw_rate") {
                assert!(o.nrms < bound, "({name}) {}: NRMS {}", o.name, o.nrms);
            }
        }
    }
}
