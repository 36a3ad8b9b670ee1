//! Prints the numbers quoted in the README (run with `-- --ignored --nocapture`).
#![allow(clippy::needless_range_loop)]
mod common;
use common::*;
use drivetrain::elements::{ELEMENTS, PAPER_REDUCED_SET};
use energy::Integrator;

#[test]
#[ignore]
fn report() {
    let mut s = sim(&[], Integrator::Rk4, 2e-4);
    s.inputs.engine_speed = 1990.0 * drivetrain::params::RPM;
    s.initialize(0.0).unwrap();
    println!("n_states {}", s.n_states());
    for integ in [Integrator::Euler, Integrator::Rk4] {
        let mut p = sim(&[], integ, 1e-6);
        p.initialize(0.0).unwrap();
        let st = p.stable_step().unwrap();
        println!("{integ:?} stable {:e} {}", st.step, st.describe());
    }
    let t0 = std::time::Instant::now();
    let run = wot_run(sim(&[], Integrator::Rk4, 2e-4), 2600.0, 30.0).unwrap();
    println!("wall {:?}", t0.elapsed());
    let mut last = 0;
    for (i, g) in run.gear.iter().enumerate() {
        if *g != last {
            println!(
                "t {:.3} gear {} v {:.2} m/s",
                run.t[i],
                g,
                run.wheel_speed[i] * RADIUS
            );
            last = *g;
        }
    }
    for i in (0..run.t.len()).step_by(2000) {
        println!(
            "t {:.1} w {:.2} drive {:.1} pump {:.1}",
            run.t[i], run.wheel_speed[i], run.drive_torque[i], run.pump_torque[i]
        );
    }
    let s = run.final_sim.unwrap();
    println!(
        "E_in {:.1} E_out {:.1} diss {:.1} stored {:.1} resid_act {:e} activity {:.1}",
        s.energy_in,
        s.energy_out,
        s.energy_dissipated,
        s.out.stored_energy,
        s.residual_activity,
        s.total_activity()
    );
    for (i, m) in s.meters.iter().enumerate() {
        println!("{:40} {:12.1}", ELEMENTS[i].name, m.activity);
    }
    let t0 = std::time::Instant::now();
    match wot_run(sim(&PAPER_REDUCED_SET, Integrator::Rk4, 2e-4), 2600.0, 30.0) {
        Ok(run) => {
            println!(
                "paper wall {:?} n_states {}",
                t0.elapsed(),
                run.final_sim.as_ref().unwrap().n_states()
            );
            let mut last = 0;
            for (i, g) in run.gear.iter().enumerate() {
                if *g != last {
                    println!(
                        "t {:.3} gear {} v {:.2} m/s",
                        run.t[i],
                        g,
                        run.wheel_speed[i] * RADIUS
                    );
                    last = *g;
                }
            }
        }
        Err(e) => println!("paper: {e}"),
    }
    for i in 0..ELEMENTS.len() {
        let t0 = std::time::Instant::now();
        match wot_run(sim(&[i], Integrator::Rk4, 2e-4), 2600.0, 5.0) {
            Ok(run) => println!(
                "{:40} ok n={} v={:.2} wall {:?}",
                ELEMENTS[i].name,
                run.final_sim.unwrap().n_states(),
                run.wheel_speed.last().unwrap(),
                t0.elapsed()
            ),
            Err(e) => println!("{:40} ERR {e}", ELEMENTS[i].name),
        }
    }
}
