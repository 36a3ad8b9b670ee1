//! Structural reduction: every single-element removal runs or is rejected with a message
//! naming the element; the paper's reduced set is kinematic and matches the full model
//! in steady state; ill-posed sets are rejected with what else must go or stay.

use crate::common::*;
use drivetrain::elements::{ELEMENTS, N_ELEMENTS, PAPER_REDUCED_SET, idx};
use drivetrain::params::RPM;
use energy::Integrator;

/// Initializes with the default step; when the configuration needs a smaller stable
/// step, retries with the largest divisor of the communication step below it.
fn initialized(removed: &[usize]) -> Result<drivetrain::Fmu, String> {
    let mut s = sim(removed, Integrator::Rk4, 2e-4);
    s.model.inputs.engine_speed = 2600.0 * RPM;
    match s.initialize(0.0) {
        Ok(()) => Ok(s),
        Err(e) if e.contains("above the stable step") => {
            let mut probe = sim(removed, Integrator::Rk4, 2e-4);
            probe.model.inputs.engine_speed = 2600.0 * RPM;
            probe.model.check_stability = false;
            probe.initialize(0.0)?;
            let stable = probe.model.stable_step(layer(&probe))?.step;
            let h = COMM_STEP / (COMM_STEP / (0.9 * stable)).ceil();
            let mut s = sim(removed, Integrator::Rk4, h);
            s.model.inputs.engine_speed = 2600.0 * RPM;
            s.initialize(0.0).map(|_| s)
        }
        Err(e) => Err(e),
    }
}

/// (states, internal step, final wheel speed, energy-balance error / activity) of a
/// run, or the rejection.
type Outcome = Result<(usize, f64, f64, f64), String>;

#[test]
fn every_single_removal_runs_20_s_or_is_rejected_naming_the_element() {
    let full_states = layer(&initialized(&[]).unwrap()).n_states();
    assert_eq!(full_states, 14, "7 twists + 7 inertia speeds");
    let results: Vec<(usize, Outcome)> = std::thread::scope(|scope| {
        let handles: Vec<_> = (0..2)
            .map(|part| {
                scope.spawn(move || {
                    (0..N_ELEMENTS)
                        .filter(|i| i % 2 == part)
                        .map(|i| {
                            let r = initialized(&[i]).and_then(|s| {
                                let h = s.internal_step;
                                let n = layer(&s).n_states();
                                let run = wot_run(s, 2600.0, 20.0)?;
                                let f = run.final_sim.as_ref().unwrap();
                                let balance = energy_in(f)
                                    - energy_out(f)
                                    - layer(f).balance.dissipated
                                    - out(f).stored_energy;
                                let rel = balance.abs() / layer(f).total_activity();
                                Ok((n, h, *run.wheel_speed.last().unwrap(), rel))
                            });
                            (i, r)
                        })
                        .collect::<Vec<_>>()
                })
            })
            .collect();
        handles
            .into_iter()
            .flat_map(|h| h.join().unwrap())
            .collect()
    });
    let mut rejected = vec![];
    for (i, r) in results {
        let name = ELEMENTS[i].name;
        match r {
            Ok((n, h, w, balance)) => {
                assert!(
                    balance < 0.005,
                    "{name}: energy balance error {balance} of the activity"
                );
                assert!(
                    w.is_finite() && w > 30.0,
                    "{name}: wheel speed {w} after 20 s"
                );
                assert!(
                    n < full_states
                        || !matches!(
                            ELEMENTS[i].kind,
                            energy::ElementKind::Inertia | energy::ElementKind::Compliance
                        )
                );
                println!(
                    "{name:40} runs: n_states {n}, internal step {h:.3e} s, wheel {w:.2} rad/s, balance {balance:.1e}"
                );
            }
            Err(e) => {
                assert!(e.contains(name), "rejection of {name} must name it: {e}");
                rejected.push(name);
                println!("{name:40} rejected: {e}");
            }
        }
    }
    // Exactly the removals that would rigidly put an inertia on a flow input.
    assert_eq!(rejected.len(), 2, "{rejected:?}");
}

#[test]
fn removed_axle_output_compliance_with_the_axle_inertia_kept_is_rejected() {
    let mut s = sim(&[idx::C_AXLE_OUT], Integrator::Rk4, 2e-4);
    let e = s.initialize(0.0).unwrap_err();
    assert!(
        e.contains("Drivetrain\\Prop_Diff\\C_axle_out")
            && e.contains("Drivetrain\\Prop_Diff\\I_axle"),
        "{e}"
    );
    assert!(
        e.contains("remove Drivetrain\\Prop_Diff\\I_axle too"),
        "{e}"
    );
    // Removing both is fine: the axle node becomes part of the kinematic wheel group.
    let s = initialized(&[idx::C_AXLE_OUT, idx::I_AXLE]).unwrap();
    assert_eq!(layer(&s).n_states(), 12);
}

#[test]
fn removed_fluid_coupling_needs_the_turbine_inertia_removed_and_a_compliance_kept() {
    let mut s = sim(&[idx::FLUID_COUPLING], Integrator::Rk4, 2e-4);
    let e = s.initialize(0.0).unwrap_err();
    assert!(
        e.contains("Drivetrain\\TC\\FluidCoupling") && e.contains("Drivetrain\\TC\\I_turbine"),
        "{e}"
    );
    // Coupling and turbine inertia removed: the pump drives C1 kinematically.
    let s = initialized(&[idx::FLUID_COUPLING, idx::I_TURBINE]).unwrap();
    assert_eq!(layer(&s).n_states(), 13);
    let run = wot_run(s, 2600.0, 2.0).unwrap();
    assert!(run.wheel_speed.last().unwrap().is_finite());
    // Nothing compliant left between the two speed inputs: two speeds on one rigid body.
    let mut all: Vec<usize> = PAPER_REDUCED_SET.to_vec();
    all.push(idx::FLUID_COUPLING);
    let mut s = sim(&all, Integrator::Rk4, 2e-4);
    let e = s.initialize(0.0).unwrap_err();
    assert!(
        e.contains("one rigid body") && e.contains("Drivetrain\\TC\\FluidCoupling"),
        "{e}"
    );
}

#[test]
fn undamped_springs_around_a_massless_node_are_refused_by_the_static_check() {
    // Propshaft centre node massless with both segment dampers removed: only the springs
    // P.C1 and P.C2 hold it, nothing fixes its speed (series springs would need the
    // derivative of their force balance; the layer refuses the set and says what to do).
    let removed = [idx::P_I2, idx::P_B1, idx::P_B2];
    let mut s = sim(&removed, Integrator::Rk4, 2e-4);
    let e = s.initialize(0.0).unwrap_err();
    for name in [
        "Drivetrain\\Prop_Diff\\I2",
        "Drivetrain\\Prop_Diff\\C1",
        "Drivetrain\\Prop_Diff\\C2",
    ] {
        assert!(e.contains(name), "{name} not named: {e}");
    }
    assert!(e.contains("remove one of those compliances"), "{e}");
    // Removing one of the two springs makes the node rigid with its neighbour: it runs.
    let s = initialized(&[idx::P_I2, idx::P_B1, idx::P_B2, idx::P_C2]).unwrap();
    assert_eq!(layer(&s).n_states(), 12, "one inertia and one twist fewer");
    let run = wot_run(s, 2600.0, 6.0).unwrap();
    let s = run.final_sim.unwrap();
    assert_eq!(s.model.shift.gear, 3);
    let balance =
        energy_in(&s) - energy_out(&s) - layer(&s).balance.dissipated - out(&s).stored_energy;
    assert!(
        balance.abs() < 0.005 * layer(&s).total_activity(),
        "{balance}"
    );
}

#[test]
fn two_adjacent_massless_nodes_are_solved_together() {
    // Turbine and input gearing massless: the coupling, C1/B1 and C2/B2 hold them.
    let s = initialized(&[idx::I_TURBINE, idx::T_I1]).unwrap();
    assert_eq!(layer(&s).layout.massless.len(), 2);
    let run = wot_run(s, 2600.0, 3.0).unwrap();
    let s = run.final_sim.unwrap();
    assert!(out(&s).drive_torque.is_finite() && s.model.shift.gear >= 2);
    let balance =
        energy_in(&s) - energy_out(&s) - layer(&s).balance.dissipated - out(&s).stored_energy;
    assert!(
        balance.abs() < 0.005 * layer(&s).total_activity(),
        "{balance}"
    );
}

#[test]
fn paper_reduced_set_is_kinematic_and_matches_the_full_model_in_steady_state() {
    let reduced = initialized(&PAPER_REDUCED_SET).unwrap();
    assert_eq!(layer(&reduced).n_states(), 0);
    assert!(
        reduced
            .model
            .stable_step(layer(&reduced))
            .unwrap()
            .step
            .is_infinite()
    );
    for (gear, throttle) in [(1, 1.0), (3, 0.5), (4, 0.0)] {
        let we = 2000.0 * RPM;
        let make = |removed: &[usize], h: f64| {
            let mut s = sim(removed, Integrator::Rk4, h);
            s.model.params.initial_gear = gear;
            let ww = 0.8 * we
                / (s.model.params.gear_ratios[gear as usize - 1] * s.model.params.axle_ratio);
            hold(s, we, ww, throttle, 3.0).unwrap()
        };
        let full = make(&[], 2e-4);
        let red = make(&PAPER_REDUCED_SET, 2e-4);
        let red_coarse = make(&PAPER_REDUCED_SET, 1e-3);
        let rel = |a: f64, b: f64| (a - b).abs() / b.abs();
        // In a steady state the removed storage elements and shaft dampers carry no
        // power, so full and reduced agree to rounding (1.3e-14 measured): 1e-12 leaves
        // room for rounding only, not for a physics difference.
        assert!(
            rel(out(&red).drive_torque, out(&full).drive_torque) < 1e-12,
            "gear {gear}: {} vs {}",
            out(&red).drive_torque,
            out(&full).drive_torque
        );
        assert!(
            rel(out(&red).pump_torque, out(&full).pump_torque) < 1e-12,
            "gear {gear}"
        );
        // Kinematic turbine speed.
        assert!(rel(out(&red).turbine_speed, 0.8 * we) < 1e-9);
        // No states: step-independent.
        assert_eq!(
            out(&red).drive_torque.to_bits(),
            out(&red_coarse).drive_torque.to_bits()
        );
        println!(
            "gear {gear}: drive torque full {:.2} reduced {:.2} N·m ({:.3e} relative)",
            out(&full).drive_torque,
            out(&red).drive_torque,
            rel(out(&red).drive_torque, out(&full).drive_torque)
        );
        println!(
            "gear {gear}: pump torque ({:.3e} relative)",
            rel(out(&red).pump_torque, out(&full).pump_torque)
        );
    }
    // The reduced model launches and upshifts like the full one.
    let run = wot_run(reduced, 2600.0, 20.0).unwrap();
    let mut seq = vec![run.gear[0]];
    for g in &run.gear {
        if g != seq.last().unwrap() {
            seq.push(*g);
        }
    }
    assert_eq!(seq, vec![1, 2, 3, 4]);
    let s = run.final_sim.unwrap();
    let balance = energy_in(&s) - energy_out(&s) - layer(&s).balance.dissipated;
    assert!(
        balance.abs() < 0.005 * layer(&s).total_activity(),
        "{balance}"
    );
    for &i in &PAPER_REDUCED_SET {
        assert_eq!(
            layer(&s).meters[i].activity,
            0.0,
            "{} removed but active",
            ELEMENTS[i].name
        );
    }
}

#[test]
fn removals_of_losses_and_efficiencies_remove_exactly_their_dissipation() {
    let we = 2000.0 * RPM;
    let ww = 0.8 * we / (3.45 * 4.44);
    let full = hold(sim(&[], Integrator::Rk4, 2e-4), we, ww, 1.0, 3.0).unwrap();
    for i in [
        idx::GEAR,
        idx::DIFFERENTIAL,
        idx::T_CHURNING,
        idx::D_CHURNING,
        idx::T_CHARGING,
    ] {
        let s = hold(sim(&[i], Integrator::Rk4, 2e-4), we, ww, 1.0, 3.0).unwrap();
        assert_eq!(layer(&s).meters[i].power, 0.0, "{}", ELEMENTS[i].name);
        assert!(
            layer(&full).meters[i].power > 10.0,
            "{} dissipates in the full model",
            ELEMENTS[i].name
        );
        // Same pump torque (coupling at the same speeds); more drive torque, except for
        // the charging pump, which loads the engine instead.
        if i == idx::T_CHARGING {
            assert!(
                (out(&full).pump_torque - out(&s).pump_torque - full.model.params.t_charging).abs()
                    < 0.01
            );
        } else {
            assert!(
                out(&s).drive_torque > out(&full).drive_torque,
                "{}",
                ELEMENTS[i].name
            );
        }
    }
}

#[test]
fn bad_inputs_give_errors_not_nan_or_hangs() {
    let mut s = sim(&[], Integrator::Rk4, 2e-4);
    s.model.inputs.engine_speed = f64::NAN;
    assert!(s.initialize(0.0).unwrap_err().contains("engine_speed"));
    let mut s = sim(&[], Integrator::Rk4, 2e-4);
    s.initialize(0.0).unwrap();
    s.model.inputs.wheel_speed = f64::INFINITY;
    let e = s.advance(COMM_STEP).unwrap_err();
    assert!(e.contains("non-finite") || e.contains("no solution"), "{e}");
    let mut s = sim(&[idx::P_I2], Integrator::Rk4, 5e-5);
    s.initialize(0.0).unwrap();
    s.model.inputs.engine_speed = f64::NAN;
    assert!(s.advance(COMM_STEP).is_err());
    let mut s = sim(&[], Integrator::Rk4, 2e-4);
    s.model.params.k_prop_1 = -1.0;
    assert!(s.initialize(0.0).unwrap_err().contains("Prop_Diff.k_C1"));
    let mut s = sim(&[], Integrator::Rk4, 3e-4);
    s.initialize(0.0).unwrap();
    assert!(
        s.advance(COMM_STEP)
            .unwrap_err()
            .contains("integer multiple")
    );
}

/// Random removal sets of 2..6 elements (fixed seed): each runs a 2 s WOT launch with a
/// closed energy balance, or is rejected with a message naming one of its elements.
#[test]
fn random_multi_element_removals_run_or_are_rejected_by_name() {
    let mut seed: u64 = 0x5eed_d71e;
    let mut next = move || {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (seed >> 33) as usize
    };
    let (mut ran, mut rejected) = (0, 0);
    for _ in 0..30 {
        let k = 2 + next() % 5;
        let mut set: Vec<usize> = Vec::new();
        while set.len() < k {
            let i = next() % N_ELEMENTS;
            if !set.contains(&i) {
                set.push(i);
            }
        }
        let names = names(&set);
        match initialized(&set) {
            Ok(s) => {
                let run = wot_run(s, 2600.0, 2.0).unwrap_or_else(|e| panic!("{names:?}: {e}"));
                let f = run.final_sim.unwrap();
                let balance = energy_in(&f)
                    - energy_out(&f)
                    - layer(&f).balance.dissipated
                    - out(&f).stored_energy;
                assert!(
                    balance.abs() < 0.005 * layer(&f).total_activity(),
                    "{names:?}: balance {balance}"
                );
                assert!(run.wheel_speed.last().unwrap().is_finite());
                ran += 1;
            }
            Err(e) => {
                assert!(names.iter().any(|n| e.contains(n)), "{names:?}: {e}");
                println!("rejected {names:?}: {e}");
                rejected += 1;
            }
        }
    }
    println!("{ran} ran, {rejected} rejected");
    assert!(ran > 10);
}
