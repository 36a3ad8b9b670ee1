//! Activity of every element over a 20 s accelerate / coast / brake-to-stop run of the
//! full model, sorted (what the reducer ranks). `cargo run --release -p vehicle-pitch --example activity`

use energy::{Integrator, RemovalSet};
use vehicle_pitch::elements::ELEMENTS;
use vehicle_pitch::params::Params;
use vehicle_pitch::physics::{Inputs, Sim};

fn main() {
    let mut sim = Sim::new(
        Params::default(),
        RemovalSet::NONE,
        Integrator::Euler,
        1e-3,
        0.0,
        &Inputs::default(),
    )
    .expect("valid");
    for k in 0..20_000 {
        let t = k as f64 * 1e-3;
        let input = if t < 8.0 {
            Inputs {
                drive_torque: 15_000.0,
                ..Inputs::default()
            }
        } else if t < 10.0 {
            Inputs::default()
        } else {
            Inputs {
                brake: 0.3,
                ..Inputs::default()
            }
        };
        sim.step(1e-3, &input).expect("runs");
    }
    let total = sim.total_activity();
    let mut rows: Vec<(usize, f64)> = sim.meters.iter().map(|m| m.activity).enumerate().collect();
    rows.sort_by(|a, b| b.1.total_cmp(&a.1));
    let mut cumulative = 0.0;
    println!(
        "{:36} {:>12} {:>8} {:>8}",
        "element", "activity J", "AI %", "cum %"
    );
    for (k, a) in rows {
        cumulative += a;
        println!(
            "{:36} {:12.4e} {:8.4} {:8.4}",
            ELEMENTS[k].name,
            a,
            100.0 * a / total,
            100.0 * cumulative / total
        );
    }
    println!(
        "total {total:.4e} J, port energy {:.4e} J, integral |residual| {:.3e} J",
        sim.port_energy, sim.residual_energy
    );
}
