//! Physics of the drivetrain checked by physics: torque-converter stall, steady-state
//! efficiencies, energy balance, shift sequence, integrator convergence, state copies.

use crate::common::*;
use drivetrain::Fmu;
use drivetrain::elements::idx;
use drivetrain::params::{Params, RPM};
use energy::Integrator;

const H_RK4: f64 = 2e-4;

#[test]
fn stall_pump_torque_follows_capacity_factor_and_turbine_torque_the_stall_ratio() {
    let s = hold(
        sim(&[], Integrator::Rk4, H_RK4),
        1990.0 * RPM,
        0.0,
        1.0,
        2.0,
    )
    .unwrap();
    let p = Params::default();
    let expected_pump = (1990.0f64 / 75.0).powi(2); // (n/K0)², 704.0 N·m
    let coupling_pump = out(&s).pump_torque - p.t_charging;
    assert!(
        out(&s).turbine_speed.abs() < 1e-3,
        "turbine held by the wheel: {}",
        out(&s).turbine_speed
    );
    assert!(
        (coupling_pump - expected_pump).abs() < 0.5,
        "pump {coupling_pump} vs {expected_pump}"
    );
    assert!((expected_pump - 704.0).abs() < 0.1);
    assert!(
        (out(&s).turbine_torque / coupling_pump - 1.72).abs() < 1e-3,
        "TR {}",
        out(&s).turbine_torque / coupling_pump
    );
    // At standstill the (smoothed Coulomb) losses vanish: the static drive torque is the
    // turbine torque through 1st gear and the axle.
    let static_drive = out(&s).turbine_torque * 3.45 * 4.44;
    assert!(
        (out(&s).drive_torque - static_drive).abs() < 0.005 * static_drive,
        "{} vs {static_drive}",
        out(&s).drive_torque
    );
}

/// Steady state at constant engine and wheel speed in `gear`; returns the sim.
fn steady(gear: i32, engine_rpm: f64, speed_ratio: f64, throttle: f64) -> Fmu {
    let mut s = sim(&[], Integrator::Rk4, H_RK4);
    s.model.params.initial_gear = gear;
    let r = s.model.params.gear_ratios[(gear - 1) as usize] * s.model.params.axle_ratio;
    let we = engine_rpm * RPM;
    hold(s, we, speed_ratio * we / r, throttle, 4.0).unwrap()
}

#[test]
fn steady_state_transmission_efficiency_matches_the_vecto_loss_rule() {
    for (gear, f_t, factor, band) in [(1, 0.04, 1.0, (0.88, 0.93)), (4, 0.01, 0.5, (0.94, 0.98))] {
        let s = steady(gear, 2000.0, 0.8, if gear == 1 { 1.0 } else { 0.0 });
        assert_eq!(s.model.shift.gear, gear);
        let p = &s.model.params;
        let w_t = out(&s).turbine_speed;
        let t_t = out(&s).turbine_torque;
        let m = |i: usize| layer(&s).meters[i].power;
        let p_in = t_t * w_t;
        let eta = 1.0 - (m(idx::GEAR) + m(idx::T_CHURNING)) / p_in;
        // Analytic: C1 carries T_t, churning takes T_d·g·(1 + n/1000) at I1, the gear loses f_T of the rest.
        let churn =
            p.churning_t_d * factor * (1.0 + w_t / (1000.0 * RPM)) * (w_t / p.omega_smooth).tanh();
        let eta_expected = (1.0 - f_t) * (t_t - churn) / t_t;
        assert!(
            (eta - eta_expected).abs() < 1e-4,
            "gear {gear}: {eta} vs {eta_expected}"
        );
        assert!(
            eta > band.0 && eta < band.1,
            "gear {gear}: efficiency {eta} outside {band:?}"
        );
        // Differential: 0.965 torque efficiency and the churning drag.
        let p_diff_in = p_in - m(idx::GEAR) - m(idx::T_CHURNING);
        let eta_diff = 1.0 - (m(idx::DIFFERENTIAL) + m(idx::D_CHURNING)) / p_diff_in;
        assert!(
            eta_diff > 0.93 && eta_diff < 0.965,
            "gear {gear}: differential efficiency {eta_diff}"
        );
        // Steady power balance: pump power = drive power + losses (storage rates ~ 0).
        let p_pump = out(&s).pump_torque * s.model.inputs.engine_speed;
        let p_drive = out(&s).drive_torque * s.model.inputs.wheel_speed;
        assert!(
            (p_pump - p_drive - out(&s).dissipation).abs() < 1e-6 * p_pump,
            "{p_pump} {p_drive} {}",
            out(&s).dissipation
        );
        println!(
            "gear {gear}: turbine {t_t:.1} N·m, transmission efficiency {eta:.4}, differential {eta_diff:.4}"
        );
    }
}

#[test]
fn energy_balance_over_a_wot_run_closes() {
    let run = wot_run(sim(&[], Integrator::Rk4, H_RK4), 2600.0, 20.0).unwrap();
    let s = run.final_sim.unwrap();
    let activity = layer(&s).total_activity();
    // The layer's integrated balance: stored energy from the states against the
    // stage-weighted port and dissipated powers (not zero by construction).
    let residual = layer(&s).balance.residual();
    assert!(
        residual.abs() < 1e-6 * activity,
        "energy balance {residual} J vs activity {activity} J"
    );
    println!("balance {residual:.3e} J, activity {activity:.4e} J");
}

#[test]
fn wot_launch_upshifts_1_2_3_4_without_hunting() {
    let run = wot_run(sim(&[], Integrator::Rk4, H_RK4), 2600.0, 20.0).unwrap();
    let mut seq = vec![run.gear[0]];
    let mut times = vec![];
    for (i, g) in run.gear.iter().enumerate() {
        if g != seq.last().unwrap() {
            seq.push(*g);
            times.push(run.t[i]);
        }
    }
    assert_eq!(seq, vec![1, 2, 3, 4], "gear sequence, shifts at {times:?}");
    // Shift points: output speed at the WOT upshift speeds; vehicle speed 30/46/74 km/h.
    let kmh: Vec<f64> = times
        .iter()
        .map(|t| run.wheel_speed[(t / COMM_STEP).round() as usize - 1] * RADIUS * 3.6)
        .collect();
    for (v, expected) in kmh.iter().zip([30.0, 46.0, 74.0]) {
        assert!(
            (v - expected).abs() < 0.05 * expected,
            "upshift at {v:.1} km/h, expected about {expected}"
        );
    }
    assert!(
        run.gear[0] == 1 && run.drive_torque[100] > 1.0e4,
        "launch in 1st with {} N·m",
        run.drive_torque[100]
    );
    println!("upshifts at {times:?} s, {kmh:.1?} km/h");
}

#[test]
fn light_throttle_shifts_earlier_and_downshift_has_hysteresis() {
    let p = Params::default();
    use drivetrain::shift::Shift;
    let wot = Shift::upshift_speed(&p, 1, 1.0);
    let light = Shift::upshift_speed(&p, 1, 0.1);
    assert!((wot - 690.0 * RPM).abs() < 1e-9);
    assert!((light / wot - 0.55).abs() < 1e-12);
    // Holding 2nd just below the 2->3 point at light throttle: no shift back and forth.
    let mut s = sim(&[], Integrator::Rk4, H_RK4);
    s.model.params.initial_gear = 2;
    let w_out = 0.9 * Shift::upshift_speed(&p, 2, 0.1);
    let s = hold(s, 1500.0 * RPM, w_out / 4.44, 0.1, 5.0).unwrap();
    assert_eq!((s.model.shift.gear, s.model.shift.count), (2, 0));
}

#[test]
fn euler_and_rk4_converge_to_the_same_trajectory() {
    let at = |integrator, h| {
        let run = wot_run(sim(&[], integrator, h), 2600.0, 1.0).unwrap();
        let s = run.final_sim.unwrap();
        (
            *run.wheel_speed.last().unwrap(),
            out(&s).turbine_speed,
            out(&s).drive_torque,
        )
    };
    let reference = at(Integrator::Rk4, 5e-5);
    let err = |v: (f64, f64, f64)| {
        (
            (v.1 - reference.1).abs(),
            (v.2 - reference.2).abs() / reference.2.abs(),
        )
    };
    let rk4 = err(at(Integrator::Rk4, 2e-4));
    let euler_coarse = err(at(Integrator::Euler, 2.5e-5));
    let euler_fine = err(at(Integrator::Euler, 1.25e-5));
    println!(
        "errors (turbine rad/s, drive rel): rk4 2e-4 {rk4:?}, euler 2.5e-5 {euler_coarse:?}, euler 1.25e-5 {euler_fine:?}"
    );
    assert!(rk4.0 < 1e-4 && rk4.1 < 1e-5, "rk4 {rk4:?}");
    assert!(
        euler_fine.0 < euler_coarse.0 * 0.7,
        "Euler turbine-speed error must shrink: {euler_coarse:?} -> {euler_fine:?}"
    );
    assert!(
        euler_fine.0 < 0.05 && euler_fine.1 < 0.01,
        "Euler {euler_fine:?}"
    );
}

#[test]
fn euler_at_the_rk4_default_step_is_rejected_with_the_stable_step() {
    let mut s = sim(&[], Integrator::Euler, H_RK4);
    s.model.inputs.engine_speed = 700.0 * RPM;
    let e = s.initialize(0.0).unwrap_err();
    assert!(e.contains("stable step") && e.contains("Euler"), "{e}");
}

#[test]
fn clone_and_serde_continue_bit_identically() {
    let mut s = sim(&[], Integrator::Rk4, H_RK4);
    s.model.inputs.engine_speed = 2600.0 * RPM;
    s.model.inputs.throttle = 1.0;
    s.initialize(0.0).unwrap();
    let mut w = 0.0;
    let advance = |s: &mut Fmu, w: &mut f64, n: usize| {
        for _ in 0..n {
            s.model.inputs.wheel_speed = *w;
            s.advance(COMM_STEP).unwrap();
            *w += COMM_STEP * (out(s).drive_torque - road_torque(*w)) / vehicle_inertia();
        }
    };
    advance(&mut s, &mut w, 2100); // into the 1->2 blend
    assert!(
        s.model.shift.shifting(layer(&s).time),
        "copy taken during a shift"
    );
    let mut copy = s.clone();
    // FMU state serialization uses postcard (exact f64 bits).
    let bytes = postcard::to_allocvec(&s).unwrap();
    let mut restored: Fmu = postcard::from_bytes(&bytes).unwrap();
    let (mut w1, mut w2, mut w3) = (w, w, w);
    advance(&mut s, &mut w1, 500);
    advance(&mut copy, &mut w2, 500);
    advance(&mut restored, &mut w3, 500);
    assert_eq!(s, copy);
    assert_eq!(s, restored);
    assert_eq!(w1.to_bits(), w2.to_bits());
    assert_eq!(w1.to_bits(), w3.to_bits());
}

#[test]
fn coasting_overrun_brakes_with_the_vecto_reference_torque() {
    // 4th gear, turbine 1.5 × pump speed: the wheel drives the engine.
    let mut s = sim(&[], Integrator::Rk4, H_RK4);
    s.model.params.initial_gear = 4;
    let wp = 800.0 * RPM;
    let s = hold(s, wp, 1.5 * wp / 4.44, 0.0, 3.0).unwrap();
    assert_eq!(s.model.shift.gear, 4);
    // T = −M'(SR')·(n_t/1000 rpm)², M'(SR') = M(1/SR')·SR'², interpolated between the
    // VECTO points 1.375 (136 N·m) and 2.2 (529 N·m) at SR' = 1/1.5.
    let (a, b) = (1.0 / 2.2, 1.0 / 1.375);
    let (ma, mb) = (529.0 * a * a, 136.0 * b * b);
    let m = mb + (ma - mb) * (b - 1.0 / 1.5) / (b - a);
    let expected = -m * 1.2f64.powi(2);
    let coupling = out(&s).pump_torque - s.model.params.t_charging;
    assert!(
        (coupling - expected).abs() < 0.01 * expected.abs(),
        "{coupling} vs {expected}"
    );
    assert!(
        (out(&s).turbine_torque - coupling).abs() < 1e-9,
        "TR = 1 in overrun"
    );
    assert!(out(&s).drive_torque < 0.0 && layer(&s).meters[idx::FLUID_COUPLING].power > 0.0);
}

#[test]
fn linearised_stability_limit_is_confirmed_by_simulation() {
    // RK4 limit 8.8e-4 s (propshaft mode): 5e-4 (the default) stays bounded over a WOT
    // launch, 1e-3 (above the limit) diverges; Euler: 2.5e-5 bounded, 5e-5 diverges.
    let outcome = |integrator, h: f64| {
        let mut s = sim(&[], integrator, h);
        s.model.check_stability = false;
        match wot_run(s, 2600.0, 1.0) {
            Ok(run) => run.drive_torque.iter().all(|t| t.abs() < 1e5),
            Err(_) => false,
        }
    };
    assert!(outcome(Integrator::Rk4, 5e-4));
    assert!(!outcome(Integrator::Rk4, 1e-3));
    assert!(outcome(Integrator::Euler, 2.5e-5));
    assert!(!outcome(Integrator::Euler, 5e-5));
}
