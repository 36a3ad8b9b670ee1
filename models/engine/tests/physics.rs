//! Standalone physics checks of the engine unit with known answers: steady states on
//! curve A, BSFC and idle fuel of the Willans line, energy balance, solver convergence,
//! structural removal, state save/restore.

use energy::Integrator;
use engine::elements::{B, J};
use engine::params::{EngineParams, RAD_S_PER_RPM};
use engine::physics::{BOOST, EngineSim, FUEL, FUEL_MASS, OMEGA};

fn rpm(sim: &EngineSim) -> f64 {
    sim.state()[OMEGA] / RAD_S_PER_RPM
}

fn engine_at(start_rpm: f64, throttle: f64, load: f64) -> EngineSim {
    let mut sim = EngineSim::new(EngineParams {
        omega_start: start_rpm * RAD_S_PER_RPM,
        ..EngineParams::default()
    });
    sim.inputs.throttle = throttle;
    sim.inputs.load_torque = load;
    sim.initialize().expect("default engine initializes");
    sim
}

/// Steps `sim` for `duration` with communication step `dt`, calling `drive` before each
/// step to set the inputs (time since start, the engine).
fn run(sim: &mut EngineSim, duration: f64, dt: f64, mut drive: impl FnMut(f64, &mut EngineSim)) {
    let n = (duration / dt).round() as usize;
    for k in 0..n {
        drive(k as f64 * dt, sim);
        sim.advance(dt).expect("step succeeds");
    }
}

/// A torque-converter-like load on the crank at stall: T = (n / K)², K = 75 rpm/√(N·m).
fn stall_load(sim: &EngineSim) -> f64 {
    (rpm(sim).max(0.0) / 75.0).powi(2)
}

#[test]
fn full_throttle_holds_1500_rpm_against_the_curve_a_torque() {
    // Started in steady state at the peak-torque point with a constant 732 N·m load.
    let mut sim = engine_at(1500.0, 1.0, 732.0);
    run(&mut sim, 10.0, 1e-2, |_, _| {});
    assert!(
        (rpm(&sim) - 1500.0).abs() < 0.5,
        "speed drifted to {} rpm",
        rpm(&sim)
    );
    assert!(
        (sim.current().brake_torque - 732.0).abs() < 0.5,
        "brake torque {}",
        sim.current().brake_torque
    );
}

#[test]
fn full_throttle_on_a_dyno_settles_at_1500_rpm_from_below() {
    // Speed-stiff dynamometer load that equals curve A's 732 N·m at 1500 rpm; starting at
    // 1300 rpm, the engine must find the crossing (turbo lag included).
    let target = 1500.0 * RAD_S_PER_RPM;
    let mut sim = engine_at(1300.0, 1.0, 600.0);
    run(&mut sim, 20.0, 1e-2, |_, s| {
        s.inputs.load_torque = 732.0 + 20.0 * (s.state()[OMEGA] - target)
    });
    assert!(
        (rpm(&sim) - 1500.0).abs() < 1.0,
        "settled at {} rpm",
        rpm(&sim)
    );
    assert!(
        (sim.current().brake_torque - 732.0).abs() < 1.0,
        "brake torque {}",
        sim.current().brake_torque
    );
    // Boost saturates at the wastegate and the smoke limit is not active in steady state.
    assert!(
        (sim.state()[BOOST] - 1.35e5).abs() < 1e2,
        "boost {}",
        sim.state()[BOOST]
    );
    assert!(sim.current().fuel_smoke_limit > sim.state()[FUEL] * 1.2);
}

#[test]
fn bsfc_at_peak_torque_is_in_the_willans_range() {
    let mut sim = engine_at(1500.0, 1.0, 732.0);
    run(&mut sim, 2.0, 1e-2, |_, _| {});
    let ev = sim.current();
    let brake_power = ev.brake_torque * sim.state()[OMEGA];
    let bsfc = ev.fuel_rate / brake_power * 3.6e9; // g/kWh
    println!(
        "BSFC at 732 N.m / 1500 rpm: {bsfc:.2} g/kWh, fuel per injection {:.2} mg",
        sim.state()[FUEL] * 1e6
    );
    assert!((210.0..235.0).contains(&bsfc), "BSFC {bsfc} g/kWh");
    // parameters.md §3: about 70 mg per injection at peak torque.
    assert!(
        (65e-6..75e-6).contains(&sim.state()[FUEL]),
        "fuel per injection {}",
        sim.state()[FUEL]
    );
}

#[test]
fn no_load_full_throttle_settles_at_high_idle() {
    let mut sim = engine_at(700.0, 1.0, 0.0);
    let mut peak: f64 = 0.0;
    let mut late_peak: f64 = 0.0;
    run(&mut sim, 10.0, 1e-2, |t, s| {
        peak = peak.max(rpm(s));
        if t > 5.0 {
            late_peak = late_peak.max(rpm(s));
        }
    });
    println!(
        "no-load WOT: settled {:.3} rpm, transient peak {peak:.1} rpm",
        rpm(&sim)
    );
    assert!(
        (rpm(&sim) - 2850.0).abs() < 2.0,
        "settled at {} rpm",
        rpm(&sim)
    );
    assert!(
        late_peak < 2852.0,
        "above high idle after settling: {late_peak} rpm"
    );
    // The free-revving flare overshoots by less than the droop-to-fuel-cut margin.
    assert!(peak < 2950.0, "transient peak {peak} rpm");
}

#[test]
fn zero_throttle_zero_load_idles_at_700_rpm_on_0_33_g_per_s() {
    let mut sim = engine_at(1500.0, 0.0, 0.0);
    let mut lowest = f64::INFINITY;
    run(&mut sim, 15.0, 1e-2, |_, s| lowest = lowest.min(rpm(s)));
    let fuel_rate = sim.current().fuel_rate;
    println!(
        "idle: {:.3} rpm, fuel {:.4} g/s, undershoot to {lowest:.1} rpm",
        rpm(&sim),
        fuel_rate * 1e3
    );
    assert!(
        (rpm(&sim) - 700.0).abs() < 1.0,
        "idle speed {} rpm",
        rpm(&sim)
    );
    assert!(
        lowest > 600.0,
        "idle governor let the engine sag to {lowest} rpm"
    );
    assert!(
        (fuel_rate - 0.33e-3).abs() < 0.2 * 0.33e-3,
        "idle fuel {fuel_rate} kg/s"
    );
}

#[test]
fn idle_governor_holds_700_rpm_against_a_stalled_torque_converter() {
    let mut sim = engine_at(700.0, 0.0, 0.0);
    let mut lowest = f64::INFINITY;
    run(&mut sim, 10.0, 1e-3, |_, s| {
        s.inputs.load_torque = stall_load(s);
        lowest = lowest.min(rpm(s));
    });
    assert!(
        (rpm(&sim) - 700.0).abs() < 1.0,
        "idle speed {} rpm",
        rpm(&sim)
    );
    assert!(lowest > 550.0, "sagged to {lowest} rpm");
}

#[test]
fn stall_speed_against_the_torque_converter_is_near_1990_rpm() {
    // parameters.md §4: K0 = 75 gives stall ≈ 1990 rpm at ≈ 700 N·m on curve A.
    let mut sim = engine_at(700.0, 1.0, 0.0);
    run(&mut sim, 8.0, 1e-3, |_, s| {
        s.inputs.load_torque = stall_load(s)
    });
    assert!(
        (rpm(&sim) - 1990.0).abs() < 15.0,
        "stall speed {} rpm",
        rpm(&sim)
    );
}

/// Throttle and load varying in a way that exercises every controller branch: idle, tip-in
/// with turbo lag, full load, governor droop, tip-out to idle.
fn varied_run(sim: &mut EngineSim, dt: f64) {
    run(sim, 30.0, dt, |t, s| {
        s.inputs.throttle = match t {
            t if t < 2.0 => 0.0,
            t if t < 8.0 => 1.0,
            t if t < 12.0 => 0.3 + 0.2 * (3.0 * t).sin(),
            t if t < 16.0 => 1.0,
            _ => 0.0,
        };
        let tc = stall_load(s);
        s.inputs.load_torque = if (12.0..16.0).contains(&t) {
            0.2 * tc
        } else {
            tc + 50.0 * (7.0 * t).sin()
        };
    });
}

#[test]
fn energy_balance_residual_is_below_half_a_percent_of_activity() {
    for method in [Integrator::Euler, Integrator::Rk4] {
        let mut residual = 0.0;
        let mut sim = engine_at(700.0, 0.0, 0.0);
        sim.integrator = method;
        sim.initialize().unwrap();
        let dt = 1e-3;
        let n = (30.0 / dt) as usize;
        for k in 0..n {
            let t = k as f64 * dt;
            sim.inputs.throttle = if (2.0..8.0).contains(&t) || (12.0..16.0).contains(&t) {
                1.0
            } else {
                0.2 * (t).sin().max(0.0)
            };
            sim.inputs.load_torque = stall_load(&sim) + 50.0 * (7.0 * t).sin();
            sim.advance(dt).unwrap();
            residual += sim.power_residual().abs() * dt;
        }
        let activity = sim.meter(J).activity + sim.meter(B).activity;
        let ratio = residual / activity;
        println!(
            "{method:?}: integral |residual| = {residual:.3e} J, activity = {activity:.4e} J, ratio {ratio:.3e}"
        );
        assert!(activity > 1e5, "activity {activity}");
        assert!(ratio < 5e-3, "{method:?}: residual ratio {ratio}");
    }
}

#[test]
fn powers_and_activities_are_consistent() {
    let mut sim = engine_at(700.0, 0.0, 0.0);
    let dt = 1e-3;
    let omega0 = sim.state()[OMEGA];
    varied_run(&mut sim, dt);
    let omega1 = sim.state()[OMEGA];
    // Friction dissipates, never generates.
    assert!(sim.meter(B).activity > 0.0 && sim.current().p_b >= 0.0);
    // The inertia's activity is at least the net change of its stored energy.
    let net = 0.5 * (omega1 * omega1 - omega0 * omega0);
    assert!(sim.meter(J).activity >= net.abs());
    // Fuel mass is the integral of the fuel rate: at least idle fuel over 30 s.
    assert!(sim.state()[FUEL_MASS] > 30.0 * 0.3e-3);
}

/// Crank speed and fuel 0.3 s into a tip-in against the stalled converter (mid-flare,
/// turbo lag active), with the load sampled at a fixed communication step of 10 ms so
/// only the internal solver varies.
fn tip_in(method: Integrator, internal_step: f64) -> (f64, f64) {
    let mut sim = engine_at(700.0, 0.0, 0.0);
    sim.integrator = method;
    sim.internal_step = internal_step;
    sim.initialize().unwrap();
    run(&mut sim, 0.8, 1e-2, |t, s| {
        s.inputs.throttle = if t >= 0.5 { 1.0 } else { 0.0 };
        s.inputs.load_torque = stall_load(s);
    });
    (sim.state()[OMEGA], sim.state()[FUEL_MASS])
}

#[test]
fn euler_and_rk4_converge_to_the_same_solution() {
    let (omega_ref, fuel_ref) = tip_in(Integrator::Rk4, 1e-2 / 64.0);
    let mut previous = f64::INFINITY;
    for divisions in [1.0, 2.0, 4.0, 8.0, 16.0] {
        let h = 1e-2 / divisions;
        let (omega_e, fuel_e) = tip_in(Integrator::Euler, h);
        let (omega_r, _) = tip_in(Integrator::Rk4, h);
        let err_e = (omega_e - omega_ref).abs();
        let err_r = (omega_r - omega_ref).abs();
        println!(
            "h = {h:.3e}: |Euler - ref| = {err_e:.3e} rad/s, |RK4 - ref| = {err_r:.3e} rad/s, fuel {:.3e} kg",
            (fuel_e - fuel_ref).abs()
        );
        if previous.is_finite() {
            // First order: halving the step halves the error.
            let ratio = previous / err_e;
            assert!(
                (1.6..2.5).contains(&ratio),
                "Euler error ratio {ratio} at h = {h}"
            );
        }
        assert!(
            err_r < 0.1 * err_e,
            "RK4 not clearly more accurate than Euler at h = {h}"
        );
        previous = err_e;
    }
    assert!(
        previous < 0.1,
        "Euler at 0.625 ms still {previous} rad/s off"
    );
}

#[test]
fn large_internal_steps_stay_stable_up_to_the_documented_limits() {
    // README: Euler well damped to 20 ms, RK4 to 100 ms. Stiffest cases without load:
    // governor droop at high idle and the idle governor after the tip-out.
    for (method, h) in [(Integrator::Euler, 2e-2), (Integrator::Rk4, 1e-1)] {
        let mut sim = engine_at(700.0, 1.0, 0.0);
        sim.integrator = method;
        sim.internal_step = h;
        sim.initialize().unwrap();
        let (mut high_dev, mut idle_dev): (f64, f64) = (0.0, 0.0);
        run(&mut sim, 20.0, h, |t, s| {
            s.inputs.throttle = if t < 5.0 { 1.0 } else { 0.0 };
            if (3.0..5.0).contains(&t) {
                high_dev = high_dev.max((rpm(s) - 2850.0).abs());
            }
            if t > 16.0 {
                idle_dev = idle_dev.max((rpm(s) - 700.0).abs());
            }
        });
        assert!(
            high_dev < 2.0,
            "{method:?} at h = {h}: {high_dev} rpm away from high idle"
        );
        assert!(
            idle_dev < 0.2,
            "{method:?} at h = {h}: {idle_dev} rpm away from idle"
        );
    }
    // Beyond the limit Euler diverges, reported as an error, never as NaN outputs.
    let mut sim = engine_at(700.0, 1.0, 0.0);
    sim.internal_step = 0.1;
    sim.initialize().unwrap();
    let mut failed = None;
    for _ in 0..200 {
        if let Err(e) = sim.advance(0.1) {
            failed = Some(e);
            break;
        }
    }
    let e = failed.expect("Euler at 100 ms diverges at high idle");
    assert!(
        e.contains("non-finite") && e.contains("internal_step"),
        "{e}"
    );
}

#[test]
fn removing_friction_runs_with_zero_friction_power() {
    let mut sim = EngineSim::default();
    sim.removed.set(B, true);
    sim.initialize().expect("B removal is well-posed");
    assert_eq!(sim.n_states(), 5);
    varied_run(&mut sim, 1e-3);
    assert!(sim.state().iter().all(|v| v.is_finite()));
    assert_eq!(sim.current().friction_torque, 0.0);
    assert_eq!(sim.meter(B).power, 0.0);
    assert_eq!(sim.meter(B).activity, 0.0);
    // Without friction the idle governor still holds idle (its integral absorbs the
    // feed-forward that no longer has friction to cancel).
    let mut sim = EngineSim::default();
    sim.removed.set(B, true);
    sim.initialize().unwrap();
    run(&mut sim, 10.0, 1e-2, |_, _| {});
    assert!(
        (rpm(&sim) - 700.0).abs() < 1.0,
        "idle without friction {} rpm",
        rpm(&sim)
    );
}

#[test]
fn removing_the_crank_inertia_is_rejected_naming_it() {
    let mut sim = EngineSim::default();
    sim.removed.set(J, true);
    let err = sim
        .initialize()
        .expect_err("massless crank with torque input is ill-posed");
    assert!(err.0.contains("Engine\\J"), "{}", err.0);
    assert!(err.0.contains("crankshaft"), "{}", err.0);
    assert!(
        sim.advance(1e-3).is_err(),
        "an uninitialized engine must not step"
    );
}

#[test]
fn clone_and_serialized_state_continue_bit_identically() {
    let mut sim = engine_at(700.0, 0.0, 0.0);
    run(&mut sim, 4.0, 1e-2, |t, s| {
        s.inputs.throttle = if t > 1.0 { 1.0 } else { 0.0 };
        s.inputs.load_torque = stall_load(s);
    });
    let mut copy = sim.clone();
    let bytes = postcard::to_stdvec(&sim).unwrap();
    let mut restored: EngineSim = postcard::from_bytes(&bytes).unwrap();
    for one in [&mut sim, &mut copy, &mut restored] {
        run(one, 3.0, 1e-2, |t, s| {
            s.inputs.throttle = if t > 1.5 { 0.0 } else { 1.0 };
            s.inputs.load_torque = stall_load(s);
        });
    }
    for other in [&copy, &restored] {
        for (a, b) in sim.state().iter().zip(other.state()) {
            assert_eq!(a.to_bits(), b.to_bits());
        }
        assert_eq!(
            sim.meter(J).activity.to_bits(),
            other.meter(J).activity.to_bits()
        );
        assert_eq!(
            sim.power_residual().to_bits(),
            other.power_residual().to_bits()
        );
    }
}

#[test]
fn bad_parameters_and_steps_are_rejected_with_names() {
    let mut sim = EngineSim::new(EngineParams {
        j: -1.0,
        ..EngineParams::default()
    });
    assert!(sim.initialize().unwrap_err().0.contains("`J`"));
    let mut sim = EngineSim::new(EngineParams {
        fuel_cut_speed: 100.0,
        ..EngineParams::default()
    });
    assert!(sim.initialize().unwrap_err().0.contains("fuel_cut_speed"));
    let mut sim = EngineSim::default();
    sim.inputs.load_torque = f64::INFINITY;
    assert!(sim.initialize().unwrap_err().0.contains("load_torque"));
    let mut sim = EngineSim::default();
    sim.internal_step = 0.0;
    assert!(sim.initialize().unwrap_err().0.contains("internal_step"));
    let mut sim = EngineSim::default();
    sim.initialize().unwrap();
    assert!(
        sim.advance(1.5e-3)
            .unwrap_err()
            .contains("not an integer multiple")
    );
    sim.inputs.load_torque = f64::NAN;
    assert!(sim.advance(1e-3).unwrap_err().contains("load_torque"));
}
