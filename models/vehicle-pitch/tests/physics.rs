//! Physics checks of the VehiclePitch unit with known answers: static equilibrium,
//! coast-down, constant-torque acceleration and slip, braking to standstill, load
//! transfer, energy balance, convergence, every single-element removal, the paper's
//! reduced set, and bit-identical continuation after a clone.

use crate::support::*;
use energy::{Integrator, RemovalSet};
use vehicle_pitch::elements::*;
use vehicle_pitch::model::{Inputs, TH, Y, ZR};
use vehicle_pitch::params::{Params, TYRES_FRONT, TYRES_REAR};
use vehicle_pitch::tyre;

const H: f64 = 1e-3;

fn sim(removed: RemovalSet, integrator: Integrator, h: f64, v_start: f64) -> Sim {
    sim_with(Params::default(), removed, integrator, h, v_start)
}

/// Without brake stiction: the smooth dynamics (the stick decisions, taken between
/// steps, move by a step with the step size).
fn smooth() -> Params {
    Params {
        brake_stiction: false,
        ..Params::default()
    }
}

fn sim_with(par: Params, removed: RemovalSet, integrator: Integrator, h: f64, v_start: f64) -> Sim {
    Sim::new(par, removed, integrator, h, v_start, &Inputs::default()).unwrap()
}

/// Accelerate, coast, brake to a stop and hold (20 s).
fn accel_brake(t: f64) -> Inputs {
    if t < 8.0 {
        Inputs {
            drive_torque: 15_000.0,
            brake: 0.0,
            slope: 0.0,
        }
    } else if t < 10.0 {
        Inputs::default()
    } else {
        Inputs {
            drive_torque: 0.0,
            brake: 0.3,
            slope: 0.0,
        }
    }
}

/// Runs `duration` with communication step `dt` and returns the speed trace.
fn run(
    s: &mut Sim,
    duration: f64,
    dt: f64,
    input: impl Fn(f64) -> Inputs,
) -> Result<Vec<f64>, String> {
    let n = (duration / dt).round() as usize;
    let mut trace = Vec::with_capacity(n);
    for k in 0..n {
        s.step(dt, &input(k as f64 * dt))?;
        trace.push(s.out.p[V]);
    }
    Ok(trace)
}

fn paper_reduced_set() -> RemovalSet {
    let mut r = RemovalSet::NONE;
    r.set(BODY_MY, true);
    r.set(BODY_J, true);
    for i in 0..2 {
        r.set(axle(i, AXLE_MY), true);
        r.set(axle(i, AXLE_C_SUSP), true);
        r.set(axle(i, AXLE_B_SUSP), true);
        r.set(tire(i, TIRE_C_TIRE), true);
        r.set(tire(i, TIRE_B_TIRE), true);
        r.set(tire(i, TIRE_B_BEARING), true);
    }
    r
}

fn total_cg_height(p: &Params) -> f64 {
    (p.m_body * p.h_cg + (p.m_axle_front + p.m_axle_rear) * p.r_wheel) / p.total_mass()
}

#[test]
fn static_equilibrium_loads_deflections_and_pitch_settle() {
    let p = Params::default();
    let mut s = sim(RemovalSet::NONE, Integrator::Euler, H, 0.0);
    let rest = Inputs::default();
    assert!(s.set_vertical_position(Y, 0.03, &rest));
    assert!(s.set_vertical_position(TH, 0.01, &rest));
    assert!(s.set_vertical_position(ZR, -0.01, &rest));
    run(&mut s, 10.0, H, |_| rest).unwrap();
    let mg = p.total_mass() * p.g;
    let o = s.out;
    println!(
        "static loads {:?} N, susp deflection {:?} m, tyre deflection {:?} m, pitch {:e}",
        o.normal_load, o.susp_deflection, o.tire_deflection, o.q[TH]
    );
    assert!((o.normal_load[0] + o.normal_load[1] - mg).abs() < 1e-6 * mg);
    assert!((o.normal_load[0] / mg - p.front_load_fraction).abs() < 1e-6);
    // Sprung weight on each spring, unsprung weight on top of it on the tyres.
    let sprung_front = (p.front_load_fraction * p.total_mass() - p.m_axle_front) * p.g;
    let sprung_rear = ((1.0 - p.front_load_fraction) * p.total_mass() - p.m_axle_rear) * p.g;
    assert!((sprung_front + sprung_rear - p.m_body * p.g).abs() < 1e-9 * mg);
    assert!(
        (o.susp_deflection[0] - sprung_front / p.k_susp_front).abs() < 1e-6,
        "{}",
        o.susp_deflection[0]
    );
    assert!((o.susp_deflection[1] - sprung_rear / p.k_susp_rear).abs() < 1e-6);
    assert!((o.tire_deflection[0] - o.normal_load[0] / (TYRES_FRONT * p.k_tire)).abs() < 1e-7);
    assert!((o.tire_deflection[1] - o.normal_load[1] / (TYRES_REAR * p.k_tire)).abs() < 1e-7);
    assert!(
        o.q[TH].abs() < 1e-7 && o.q[Y].abs() < 1e-7,
        "pitch {} heave {}",
        o.q[TH],
        o.q[Y]
    );
    assert!(o.p[V].abs() < 1e-4, "the truck must not roll: {}", o.p[V]);
}

#[test]
fn coast_down_deceleration_is_aero_plus_rolling_over_effective_mass() {
    let p = Params::default();
    let mut s = sim(RemovalSet::NONE, Integrator::Rk4, H, 25.0);
    run(&mut s, 3.0, H, |_| Inputs::default()).unwrap();
    let v = s.out.p[V];
    let mg = p.total_mass() * p.g;
    let aero = 0.5 * p.rho_air * p.cda * v * v;
    let rolling = p.crr * mg;
    let omega = [s.out.p[WF], s.out.p[WR]];
    let bearing = (TYRES_FRONT
        * (p.t_bearing * (omega[0] / p.omega_eps).tanh() + p.c_bearing * omega[0])
        + TYRES_REAR * (p.t_bearing * (omega[1] / p.omega_eps).tanh() + p.c_bearing * omega[1]))
        / p.r_wheel;
    let m_eff = p.total_mass() + (p.j_wheel_front + p.j_wheel_rear) / (p.r_wheel * p.r_wheel);
    let expected = -(aero + rolling + bearing) / m_eff;
    println!(
        "coast-down at {v:.3} m/s: a = {:.5} m/s2, expected {expected:.5}",
        s.out.acceleration
    );
    assert!(
        (s.out.acceleration / expected - 1.0).abs() < 0.01,
        "{} vs {expected}",
        s.out.acceleration
    );
}

/// The grade is cached between evaluations (its sine and cosine): each change, up, down
/// and back to flat within one run, acts at once with the gravity and rolling load of
/// the new grade.
#[test]
fn a_changing_grade_acts_at_once_on_a_coasting_truck() {
    let p = Params::default();
    let mut s = sim(RemovalSet::NONE, Integrator::Rk4, H, 25.0);
    let m_eff = p.total_mass() + (p.j_wheel_front + p.j_wheel_rear) / (p.r_wheel * p.r_wheel);
    let mut t = 0.0;
    for slope in [0.0, 0.03, -0.03, 0.0] {
        let grade = Inputs {
            slope,
            ..Inputs::default()
        };
        // Two seconds settle the pitch and the tyre forces after the change.
        run(&mut s, 2.0, H, |_| grade).unwrap();
        t += 2.0;
        let v = s.out.p[V];
        let mg = p.total_mass() * p.g;
        let aero = 0.5 * p.rho_air * p.cda * v * v;
        let rolling = p.crr * mg * slope.cos();
        let omega = [s.out.p[WF], s.out.p[WR]];
        let bearing = (TYRES_FRONT
            * (p.t_bearing * (omega[0] / p.omega_eps).tanh() + p.c_bearing * omega[0])
            + TYRES_REAR
                * (p.t_bearing * (omega[1] / p.omega_eps).tanh() + p.c_bearing * omega[1]))
            / p.r_wheel;
        let expected = -(aero + rolling + bearing + mg * slope.sin()) / m_eff;
        assert!(
            (s.out.acceleration - expected).abs() < 0.01 * expected.abs().max(0.3),
            "t = {t} s, grade {slope}: a = {} m/s2, expected {expected}",
            s.out.acceleration
        );
    }
}

#[test]
fn constant_drive_torque_acceleration_slip_and_load_transfer() {
    let p = Params::default();
    let torque = 10_000.0;
    let mut s = sim(RemovalSet::NONE, Integrator::Rk4, H, 0.0);
    run(&mut s, 4.0, H, |_| Inputs {
        drive_torque: torque,
        brake: 0.0,
        slope: 0.0,
    })
    .unwrap();
    let o = s.out;
    let v = o.p[V];
    let mg = p.total_mass() * p.g;
    let aero = 0.5 * p.rho_air * p.cda * v * v;
    let bearing = (TYRES_FRONT * (p.t_bearing + p.c_bearing * o.p[WF])
        + TYRES_REAR * (p.t_bearing + p.c_bearing * o.p[WR]))
        / p.r_wheel;
    let m_eff = p.total_mass() + (p.j_wheel_front + p.j_wheel_rear) / (p.r_wheel * p.r_wheel);
    let expected = (torque / p.r_wheel - aero - p.crr * mg - bearing) / m_eff;
    // Slip of the driven axle: the Magic Formula inverse of the traction force, and
    // close to the linear estimate F_x / C_kappa at this small slip.
    let slip = (p.r_wheel * o.p[WR] - v) / v;
    let fz = o.normal_load[1] / TYRES_REAR;
    let (mut lo, mut hi) = (0.0, 0.1);
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if TYRES_REAR * tyre::longitudinal_force(&p.pacejka, mid, fz) < o.traction[1] {
            lo = mid
        } else {
            hi = mid
        }
    }
    let slip_mf = 0.5 * (lo + hi);
    let c_kappa = TYRES_REAR * tyre::slip_stiffness(&p.pacejka, fz);
    let slip_linear = o.traction[1] / c_kappa;
    // Load transfer m a h / L (h of the whole truck).
    let transfer = o.normal_load[1] - (1.0 - p.front_load_fraction) * mg;
    let transfer_expected = p.total_mass() * o.acceleration * total_cg_height(&p) / p.wheelbase;
    println!(
        "T = {torque} N.m at {v:.3} m/s: a = {:.4} (expected {expected:.4}), slip {slip:.5} (MF inverse {slip_mf:.5}, F_x/C_k {slip_linear:.5}), rear load +{transfer:.0} N (m a h/L {transfer_expected:.0} N), pitch {:.5} rad",
        o.acceleration, o.q[TH]
    );
    assert!((o.acceleration / expected - 1.0).abs() < 0.01);
    assert!((slip / slip_mf - 1.0).abs() < 0.01, "{slip} vs {slip_mf}");
    assert!(
        (slip / slip_linear - 1.0).abs() < 0.10,
        "{slip} vs {slip_linear}"
    );
    assert!(
        (transfer / transfer_expected - 1.0).abs() < 0.10,
        "{transfer} vs {transfer_expected}"
    );
    assert!(o.q[TH] > 0.0, "squat under acceleration: nose up");
}

#[test]
fn braking_to_standstill_stops_and_stays_stopped() {
    for brake in [0.3, 1.0] {
        let mut s = sim(RemovalSet::NONE, Integrator::Euler, H, 20.0);
        let input = |_| Inputs {
            drive_torque: 0.0,
            brake,
            slope: 0.0,
        };
        let mut x_max = f64::NEG_INFINITY;
        let mut min_speed = f64::INFINITY;
        let mut stop_time = None;
        for k in 0..25_000 {
            s.step(H, &input(0.0)).unwrap();
            x_max = x_max.max(s.position());
            min_speed = min_speed.min(s.out.p[V]);
            if stop_time.is_none() && s.out.p[V] < 0.01 {
                stop_time = Some(k as f64 * H);
            }
            assert!(s.state().iter().all(|v| v.is_finite()));
        }
        let x_before = s.position();
        let hold = run(&mut s, 10.0, H, input).unwrap();
        let rock_back = x_max - s.position();
        println!(
            "brake {brake}: stopped (v < 1 cm/s) after {:.2} s at {x_max:.3} m; rock-back on the tyre carcass {:.1} mm (peak reverse speed {min_speed:.3} m/s); creep over the last 10 s {:.1e} m; final v {:.1e} m/s",
            stop_time.unwrap(),
            1e3 * rock_back,
            s.position() - x_before,
            s.out.p[V]
        );
        assert!(hold.iter().all(|v| v.is_finite()));
        // The braking force leaves the carcass (and suspension) deflected; releasing it
        // rocks the truck back. The regularised brake (no static friction) lets the wheel
        // turn back a little under that load, so this is ~0.1 m, not a roll-away.
        assert!(rock_back < 0.15, "rolls back {rock_back} m after stopping");
        assert!(
            (s.position() - x_before).abs() < 1e-4,
            "creep {}",
            s.position() - x_before
        );
        assert!(s.out.p[V].abs() < 1e-6 && s.out.p[WR].abs() < 1e-5);
    }
}

#[test]
fn energy_balance_over_an_accel_brake_run() {
    for integrator in [Integrator::Euler, Integrator::Rk4] {
        let mut s = sim(RemovalSet::NONE, integrator, H, 0.0);
        run(&mut s, 20.0, H, accel_brake).unwrap();
        let share = s.residual_energy() / s.total_activity();
        println!(
            "{integrator:?}: integral |residual| = {:.1} J of total activity {:.4e} J ({:.4} %)",
            s.residual_energy(),
            s.total_activity(),
            100.0 * share
        );
        assert!(share < 0.005, "{share}");
        // Port energy = stored energy at the end + dissipated energy.
        let stored: f64 = s.energies().iter().sum();
        let dissipated: f64 = (0..N_ELEMENTS)
            .filter(|&k| {
                !matches!(
                    ELEMENTS[k].kind,
                    energy::ElementKind::Inertia | energy::ElementKind::Compliance
                )
            })
            .map(|k| s.meters()[k].activity)
            .sum();
        let balance = s.port_energy() + s.gravity_energy() - stored - dissipated;
        assert!(
            balance.abs() < 0.005 * s.port_energy(),
            "{balance} of {}",
            s.port_energy()
        );
    }
}

#[test]
fn euler_converges_to_rk4() {
    let reference = run(
        &mut sim_with(smooth(), RemovalSet::NONE, Integrator::Rk4, 2.5e-4, 0.0),
        20.0,
        1e-3,
        accel_brake,
    )
    .unwrap();
    let err = |integrator, h| {
        let trace = run(
            &mut sim_with(smooth(), RemovalSet::NONE, integrator, h, 0.0),
            20.0,
            1e-3,
            accel_brake,
        )
        .unwrap();
        trace
            .iter()
            .zip(&reference)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max)
    };
    let e1 = err(Integrator::Euler, 1e-3);
    // (The convergence of the smooth dynamics: `sim` of this test has stiction off.)
    let e2 = err(Integrator::Euler, 5e-4);
    let r1 = err(Integrator::Rk4, 1e-3);
    println!(
        "max speed error vs RK4(2.5e-4): Euler 1e-3 {e1:.3e}, Euler 5e-4 {e2:.3e} (ratio {:.2}), RK4 1e-3 {r1:.3e} m/s",
        e1 / e2
    );
    assert!(e1 < 0.05, "{e1}");
    assert!((1.5..2.6).contains(&(e1 / e2)), "first order: {}", e1 / e2);
    assert!(r1 < 1e-3 * e1.max(1e-9) || r1 < 1e-6, "{r1}");
}

#[test]
fn every_single_element_removal_runs_or_is_rejected_by_name() {
    for (k, element) in ELEMENTS.iter().enumerate() {
        let mut r = RemovalSet::NONE;
        r.set(k, true);
        match Sim::new(
            Params::default(),
            r,
            Integrator::Euler,
            H,
            0.0,
            &Inputs::default(),
        ) {
            Ok(mut s) => {
                let trace = run(&mut s, 20.0, H, accel_brake)
                    .unwrap_or_else(|e| panic!("{}: {e}", element.name));
                let peak = trace.iter().cloned().fold(0.0, f64::max);
                assert!(trace.iter().all(|v| v.is_finite()), "{}", element.name);
                assert_eq!(s.meters()[k].activity, 0.0, "{}", element.name);
                println!(
                    "{:34} runs: {:2} states, peak {peak:.3} m/s, residual share {:.4} %",
                    element.name,
                    s.n_states(),
                    100.0 * s.residual_energy() / s.total_activity()
                );
            }
            Err(m) => {
                println!("{:34} rejected: {m}", element.name);
                assert!(m.contains(element.name), "{m}");
            }
        }
    }
}

#[test]
fn paper_reduced_set_has_no_vertical_states_and_tracks_the_full_speed() {
    let p = Params::default();
    let full = run(
        &mut sim(RemovalSet::NONE, Integrator::Euler, H, 0.0),
        20.0,
        H,
        accel_brake,
    )
    .unwrap();
    let mut reduced = sim(paper_reduced_set(), Integrator::Euler, H, 0.0);
    let n_full = sim(RemovalSet::NONE, Integrator::Euler, H, 0.0).n_states();
    assert_eq!(n_full, 16);
    assert_eq!(
        reduced.n_states(),
        8,
        "x, v, two wheel speeds, two slip states, two brake wheel angles (stiction)"
    );
    // Quasi-static load transfer under the acceleration phase.
    run(&mut reduced, 3.0, H, accel_brake).unwrap();
    let o = reduced.out;
    let mg = p.total_mass() * p.g;
    assert!((o.normal_load[0] + o.normal_load[1] - mg).abs() < 1e-6 * mg);
    let transfer = o.normal_load[1] - (1.0 - p.front_load_fraction) * mg;
    let expected = p.total_mass() * o.acceleration * total_cg_height(&p) / p.wheelbase;
    assert_eq!(o.q[TH], 0.0);
    let rest = run(&mut reduced, 17.0, H, |t| accel_brake(t + 3.0)).unwrap();
    let red: Vec<f64> = std::iter::repeat_n(f64::NAN, 3000).chain(rest).collect();
    let err = full
        .iter()
        .zip(&red)
        .skip(3000)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    let peak = full.iter().cloned().fold(0.0, f64::max);
    println!(
        "reduced: {} states (full {n_full}); rear load +{transfer:.0} N (m a h/L {expected:.0}); max speed error after 3 s {err:.4} m/s of peak {peak:.2} m/s",
        reduced.n_states()
    );
    assert!(
        (transfer / expected - 1.0).abs() < 0.10,
        "{transfer} vs {expected}"
    );
    assert!(err < 0.01 * peak, "{err}");
}

#[test]
fn reduced_full_speed_error_from_start() {
    let full = run(
        &mut sim(RemovalSet::NONE, Integrator::Euler, H, 0.0),
        20.0,
        H,
        accel_brake,
    )
    .unwrap();
    let red = run(
        &mut sim(paper_reduced_set(), Integrator::Euler, H, 0.0),
        20.0,
        H,
        accel_brake,
    )
    .unwrap();
    let err = full
        .iter()
        .zip(&red)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    let rms = (full
        .iter()
        .zip(&red)
        .map(|(a, b)| (a - b).powi(2))
        .sum::<f64>()
        / full.len() as f64)
        .sqrt();
    let at = full
        .iter()
        .zip(&red)
        .position(|(a, b)| (a - b).abs() == err)
        .unwrap_or(0);
    println!(
        "reduced vs full over 20 s: max |dv| {err:.4} m/s at {:.3} s, rms {rms:.4} m/s",
        at as f64 * H
    );
    // Brake stiction ends each one's stop abruptly (a wheel below 0.05 rad/s sticks): the
    // two reach standstill ~30 ms apart, and the largest difference (0.21 m/s, at 14.78 s)
    // is the last speed of the later one; the RMS stays small.
    assert!(err < 0.25, "{err}");
    assert!(rms < 0.05, "{rms}");
}

#[test]
fn clone_then_continue_is_bit_identical() {
    let mut a = sim(RemovalSet::NONE, Integrator::Rk4, H, 0.0);
    run(&mut a, 9.0, H, accel_brake).unwrap();
    let mut b = a.clone();
    run(&mut a, 3.0, H, |t| accel_brake(t + 9.0)).unwrap();
    run(&mut b, 3.0, H, |t| accel_brake(t + 9.0)).unwrap();
    assert!(a.u == b.u, "the copy diverged");
    let bits = |s: &Sim| s.state().iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&a), bits(&b));
}

#[test]
fn stable_internal_steps() {
    // The 20 s accel/brake run at increasing internal steps (communication every 10 ms):
    // "stable" = finite and within 50 % of the fine RK4 speed trace (no blow-up),
    // "accurate" = within 2 % of the peak speed everywhere.
    let reference = run(
        &mut sim(RemovalSet::NONE, Integrator::Rk4, 2.5e-4, 0.0),
        20.0,
        1e-2,
        accel_brake,
    )
    .unwrap();
    let peak = reference.iter().cloned().fold(0.0, f64::max);
    for removed in [RemovalSet::NONE, paper_reduced_set()] {
        for integrator in [Integrator::Euler, Integrator::Rk4] {
            let (mut stable, mut accurate) = (Vec::new(), Vec::new());
            for h in [1e-3, 1.25e-3, 2e-3, 2.5e-3, 3.125e-3, 5e-3, 1e-2] {
                let Ok(trace) = run(
                    &mut sim(removed, integrator, h, 0.0),
                    20.0,
                    1e-2,
                    accel_brake,
                ) else {
                    continue;
                };
                let err = trace
                    .iter()
                    .zip(&reference)
                    .map(|(a, b)| {
                        if a.is_finite() {
                            (a - b).abs()
                        } else {
                            f64::INFINITY
                        }
                    })
                    .fold(0.0, f64::max);
                if err < 0.5 * peak {
                    stable.push(h);
                }
                if err < 0.02 * peak {
                    accurate.push(h);
                }
            }
            println!(
                "{} {integrator:?}: stable at {stable:?}, accurate (2 %) at {accurate:?}",
                if removed.is_empty() {
                    "full"
                } else {
                    "reduced"
                }
            );
            assert!(accurate.contains(&1e-3));
        }
    }
}

#[test]
fn creep_under_brake_without_stiction_is_bounded_by_the_regularisation() {
    // Idle creep torque of the torque converter at the wheels (~2.3 kN.m) against a full
    // brake: the regularised Coulomb brake alone yields a creep of ω = T / (Σ T_max / ω_ε).
    let p = smooth();
    let torque = 2300.0;
    let mut s = sim_with(p, RemovalSet::NONE, Integrator::Euler, H, 0.0);
    run(&mut s, 5.0, H, |_| Inputs {
        drive_torque: torque,
        brake: 1.0,
        slope: 0.0,
    })
    .unwrap();
    let creep = s.out.p[V];
    let expected = p.r_wheel * torque * p.omega_eps / (p.t_brake_max_front + p.t_brake_max_rear);
    println!(
        "creep under full brake with {torque} N.m drive, stiction off: {:.2} mm/s (regularisation estimate {:.2} mm/s)",
        1e3 * creep,
        1e3 * expected
    );
    assert!(
        (creep / expected - 1.0).abs() < 0.1,
        "{creep} vs {expected}"
    );
}

/// Issue 10: after stopping, the truck rolled back ~0.1 m (the brakes had no static
/// friction). With stiction a braked truck at rest under the idle creep torque, or on a
/// 2 % grade, stays put: under 1 mm in the 10 s after the load is taken up (the first
/// second: the elastic deflection of the tyres' carcass and the stuck brakes' wind-up,
/// 1.5 mm on the grade), in the full and in the reduced model.
#[test]
fn a_braked_truck_at_rest_stays_put_for_ten_seconds() {
    for (removed, what) in [(RemovalSet::NONE, "full"), (paper_reduced_set(), "reduced")] {
        for (torque, slope) in [(2300.0, 0.0), (0.0, 0.02), (2300.0, -0.02)] {
            for integrator in [Integrator::Euler, Integrator::Rk4] {
                let mut s = sim(removed, integrator, H, 0.0);
                let inputs = Inputs {
                    drive_torque: torque,
                    brake: 0.5,
                    slope,
                };
                let position = |s: &Sim| s.u.sim().unwrap().own(vehicle_pitch::model::POSITION);
                run(&mut s, 1.0, H, |_| inputs).unwrap();
                let settled = position(&s);
                run(&mut s, 10.0, H, |_| inputs).unwrap();
                let moved = position(&s) - settled;
                assert!(
                    moved.abs() < 1e-3,
                    "{what} {integrator:?}, drive {torque} N.m, grade {slope}: moved {:.3} mm",
                    1e3 * moved
                );
            }
        }
        // Without stiction the same truck creeps (what the issue saw).
        let mut s = sim_with(smooth(), removed, Integrator::Rk4, H, 0.0);
        let creep = Inputs {
            drive_torque: 2300.0,
            brake: 0.5,
            slope: 0.0,
        };
        run(&mut s, 1.0, H, |_| creep).unwrap();
        let settled = s.u.sim().unwrap().own(vehicle_pitch::model::POSITION);
        run(&mut s, 10.0, H, |_| creep).unwrap();
        let moved = s.u.sim().unwrap().own(vehicle_pitch::model::POSITION) - settled;
        assert!(moved > 5e-3, "{what} without stiction moved only {moved} m");
    }
}

/// Eigenvalues of the finite-difference Jacobian of the equations at a state, and the
/// explicit-Euler stability limit min over λ of −2 Re λ / |λ|².
fn modes(s: &Sim, _inp: &Inputs) -> (Vec<(f64, f64)>, f64) {
    let mut ev = s.modes();
    ev.sort_by(|a, b| a.0.hypot(a.1).total_cmp(&b.0.hypot(b.1)));
    let h = ev
        .iter()
        .filter(|(re, im)| re.hypot(*im) > 1e-6)
        .map(|(re, im)| -2.0 * re / (re * re + im * im))
        .fold(f64::INFINITY, f64::min);
    (ev, h)
}

#[test]
fn linearised_modes_and_the_euler_limit() {
    for (label, v0, inp) in [
        ("20 m/s coasting", 20.0, Inputs::default()),
        (
            "20 m/s braking 0.3",
            20.0,
            Inputs {
                brake: 0.3,
                ..Inputs::default()
            },
        ),
        (
            "standstill, full brake",
            0.0,
            Inputs {
                brake: 1.0,
                ..Inputs::default()
            },
        ),
    ] {
        for removed in [RemovalSet::NONE, paper_reduced_set()] {
            let mut s = sim(removed, Integrator::Euler, H, v0);
            if v0 > 0.0 {
                run(&mut s, 0.5, H, |_| inp).unwrap();
            }
            let (ev, h) = modes(&s, &inp);
            let text: Vec<String> = ev
                .iter()
                .filter(|(_, im)| *im >= 0.0)
                .map(|(re, im)| format!("{re:.1}{:+.1}i", im))
                .collect();
            println!(
                "{label}, {} states: Euler limit {h:.2e} s; eigenvalues {}",
                s.n_states(),
                text.join(" ")
            );
            assert!(
                ev.iter().all(|(re, _)| *re < 1e-6),
                "unstable mode at {label}: {ev:?}"
            );
            assert!(
                h > 1e-3,
                "{label}: the default step is beyond the Euler limit {h}"
            );
        }
    }
}

#[test]
fn extreme_inputs_stay_finite_in_full_reduced_and_massless_wheel_configurations() {
    let mut massless = RemovalSet::NONE;
    massless.set(tire(1, TIRE_JWHEEL), true);
    massless.set(tire(0, TIRE_JWHEEL), true);
    for removed in [RemovalSet::NONE, paper_reduced_set(), massless] {
        for (label, inp, v0) in [
            (
                "wheelspin",
                Inputs {
                    drive_torque: 80_000.0,
                    brake: 0.0,
                    slope: 0.0,
                },
                0.0,
            ),
            (
                "reverse torque",
                Inputs {
                    drive_torque: -20_000.0,
                    brake: 0.0,
                    slope: 0.0,
                },
                0.0,
            ),
            (
                "locked at speed",
                Inputs {
                    drive_torque: 0.0,
                    brake: 1.0,
                    slope: 0.0,
                },
                35.0,
            ),
            (
                "drive against brake",
                Inputs {
                    drive_torque: 30_000.0,
                    brake: 1.0,
                    slope: 0.0,
                },
                0.0,
            ),
            (
                "steep hill, brake",
                Inputs {
                    drive_torque: 0.0,
                    brake: 1.0,
                    slope: 0.3,
                },
                0.0,
            ),
            (
                "rolling back downhill",
                Inputs {
                    drive_torque: 0.0,
                    brake: 0.0,
                    slope: 0.1,
                },
                0.0,
            ),
        ] {
            let mut s = sim(removed, Integrator::Euler, H, v0);
            let trace = run(&mut s, 5.0, H, |_| inp).unwrap_or_else(|e| panic!("{label}: {e}"));
            assert!(
                trace.iter().all(|v| v.is_finite() && v.abs() < 100.0),
                "{label}"
            );
            assert!(
                s.out.normal_load.iter().all(|f| f.is_finite() && *f >= 0.0),
                "{label}"
            );
        }
    }
}

#[test]
fn random_removal_sets_run_or_are_rejected_by_name() {
    // 200 pseudo-random subsets (each element removed with probability 1/3), 5 s of the
    // accel/brake input each: no panic, no NaN, or a rejection naming elements.
    let mut seed: u64 = 0x9E37_79B9_7F4A_7C15;
    let (mut ran, mut rejected, mut too_stiff) = (0, 0, 0);
    for _ in 0..200 {
        let mut r = RemovalSet::NONE;
        for k in 0..N_ELEMENTS {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            if (seed >> 33).is_multiple_of(3) {
                r.set(k, true);
            }
        }
        match Sim::new(
            Params::default(),
            r,
            Integrator::Euler,
            H,
            0.0,
            &Inputs::default(),
        ) {
            Ok(mut s) => {
                let trace = run(&mut s, 5.0, H, |t| accel_brake(t * 4.0))
                    .unwrap_or_else(|e| panic!("{:?}: {e}", r.names(&ELEMENTS)));
                assert!(
                    trace.iter().all(|v| v.is_finite()),
                    "{:?}",
                    r.names(&ELEMENTS)
                );
                ran += 1;
            }
            Err(m) => {
                assert!(m.contains("VehiclePitch\\"), "{m}");
                if m.contains("stability region") {
                    too_stiff += 1;
                } else {
                    rejected += 1;
                }
            }
        }
    }
    println!(
        "random removal sets: {ran} ran, {rejected} rejected as ill-posed, {too_stiff} rejected as too stiff for 1e-3 s Euler"
    );
    assert!(ran > 0);
}
