//! Profiling aid: the Vehicle unit alone at 60 mph straight ahead with a constant drive
//! torque and a sine steer, printing the time per 1 ms communication step and a checksum
//! of the outputs (so an optimisation can be checked for identical results).
//!
//! `cargo run --release -p semitrailer-vehicle --example perf -- [steps] [reduced-a]`
//! (`reduced-a`: the paper's reduction (a), every axle's Jxx, Jyy and Jzz removed).

use fmu_export::{FmuModel, InstanceContext};
use semitrailer_vehicle::{Fmu, outputs};

fn main() -> Result<(), String> {
    let steps: usize = match std::env::args().nth(1) {
        Some(s) => s
            .parse()
            .map_err(|_| format!("steps: `{s}` is not a count"))?,
        None => 5_000,
    };
    let ctx = InstanceContext {
        instance_name: "perf".into(),
        resource_dir: None,
    };
    let mut u = Fmu::instantiate(&ctx).map_err(|e| e.to_string())?;
    if std::env::args().nth(2).as_deref() == Some("reduced-a") {
        for (i, e) in semitrailer_vehicle::elements::table().iter().enumerate() {
            let axle_inertia = e.name.starts_with("Vehicle\\axle")
                && ["\\Jxx", "\\Jyy", "\\Jzz"]
                    .iter()
                    .any(|j| e.name.ends_with(j));
            u.removed.set(i, axle_inertia);
        }
    }
    u.exit_initialization(0.0).map_err(|e| e.to_string())?;
    let h = 1e-3;
    let start = std::time::Instant::now();
    let mut checksum = 0.0;
    for k in 0..steps {
        let t = k as f64 * h;
        u.model.inputs.drive_torque = [1_150.0; 3];
        u.model.inputs.steer = 0.01 * (2.0 * std::f64::consts::PI * 0.3 * t).sin();
        u.do_step(t, h).map_err(|e| e.to_string())?;
        let o = outputs(&u);
        checksum += o.speed + o.lateral_acceleration + o.yaw_rate + o.articulation;
    }
    let per_step = start.elapsed().as_secs_f64() / steps as f64;
    println!(
        "{steps} steps, {:.2} us/step, real-time factor {:.0}, checksum {checksum:.17e}",
        per_step * 1e6,
        h / per_step
    );
    Ok(())
}
