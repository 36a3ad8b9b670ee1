//! Prints the numbers quoted in the README: stable steps, state counts, wall time of a
//! 100 s WOT run (run with `cargo test --release -p drivetrain --test integration -- report:: --ignored --nocapture`).

use crate::common::*;
use drivetrain::elements::{ELEMENTS, PAPER_REDUCED_SET};
use energy::Integrator;

#[test]
#[ignore]
fn report() {
    for (label, set) in [("full", &[][..]), ("paper reduced", &PAPER_REDUCED_SET[..])] {
        for integ in [Integrator::Euler, Integrator::Rk4] {
            let mut p = sim(set, integ, 1e-7);
            p.model.inputs.engine_speed = 700.0 * drivetrain::params::RPM;
            p.initialize(0.0).unwrap();
            let st = p.model.stable_step(layer(&p)).unwrap();
            println!(
                "{label}: n_states {}, {integ:?} stable step {:.3e} s ({})",
                layer(&p).n_states(),
                st.step,
                st.describe()
            );
        }
    }
    for (label, set, h) in [
        ("full RK4 2e-4", &[][..], 2e-4),
        ("full RK4 5e-4", &[][..], 5e-4),
        ("paper reduced 1e-3", &PAPER_REDUCED_SET[..], 1e-3),
    ] {
        let t0 = std::time::Instant::now();
        let run = wot_run(sim(set, Integrator::Rk4, h), 2600.0, 100.0).unwrap();
        let wall = t0.elapsed().as_secs_f64();
        let s = run.final_sim.unwrap();
        println!(
            "{label}: 100 s in {wall:.3} s wall = {:.0}x real time; final wheel {:.3} rad/s, drive {:.2} N·m",
            100.0 / wall,
            run.wheel_speed.last().unwrap(),
            out(&s).drive_torque
        );
        if label.starts_with("full RK4 2e-4") {
            let total = layer(&s).total_activity();
            let mut v: Vec<(f64, &str)> = layer(&s)
                .meters
                .iter()
                .zip(ELEMENTS.iter())
                .map(|(m, e)| (m.activity, e.name))
                .collect();
            v.sort_by(|a, b| b.0.total_cmp(&a.0));
            for (a, n) in v {
                println!("  {n:40} {a:12.1} J  {:7.3} %", 100.0 * a / total);
            }
        }
    }
}
