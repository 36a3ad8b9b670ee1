//! Real-time factor of the unit alone: 100 s of accelerate / coast / brake at the
//! default internal step, full model and the paper's reduced set, Euler and RK4.
//! `cargo run --release -p vehicle-pitch --example realtime`

use std::time::Instant;

use energy::{Integrator, RemovalSet};
use vehicle_pitch::elements::*;
use vehicle_pitch::params::Params;
use vehicle_pitch::physics::{Inputs, Sim};

fn main() {
    let mut reduced = RemovalSet::NONE;
    for k in [BODY_MY, BODY_J] {
        reduced.set(k, true);
    }
    for i in 0..2 {
        for k in [
            axle(i, AXLE_MY),
            axle(i, AXLE_C_SUSP),
            axle(i, AXLE_B_SUSP),
            tire(i, TIRE_C_TIRE),
            tire(i, TIRE_B_TIRE),
            tire(i, TIRE_B_BEARING),
        ] {
            reduced.set(k, true);
        }
    }
    for (label, removed) in [("full", RemovalSet::NONE), ("reduced", reduced)] {
        for integrator in [Integrator::Euler, Integrator::Rk4] {
            let mut sim = Sim::new(
                Params::default(),
                removed,
                integrator,
                1e-3,
                0.0,
                &Inputs::default(),
            )
            .expect("valid");
            let start = Instant::now();
            for k in 0..100_000 {
                let t = (k % 25_000) as f64 * 1e-3;
                let input = if t < 10.0 {
                    Inputs {
                        drive_torque: 15_000.0,
                        ..Inputs::default()
                    }
                } else if t < 12.0 {
                    Inputs::default()
                } else {
                    Inputs {
                        brake: 0.3,
                        ..Inputs::default()
                    }
                };
                sim.step(1e-3, &input).expect("runs");
            }
            let wall = start.elapsed().as_secs_f64();
            println!(
                "{label:8} {integrator:?}: {} states, 100 s in {wall:.3} s wall = {:.0}x real time",
                sim.n_states(),
                100.0 / wall
            );
        }
    }
}
