//! Profiling aid: replays the drivetrain inputs recorded in a truck run's results.csv
//! (engine speed, wheel speed, throttle; rows held for 1 ms steps) and prints the time
//! per step and a bit-exact checksum of the outputs, so an optimisation can be checked
//! for identical results and measured without the co-simulation around it.
//!
//! `cargo run --release -p drivetrain --example perf_replay -- results.csv [reduced]`
//! (`reduced`: the class VI truck's 99.22 % set, which for the drivetrain is the seed
//! paper's, `drivetrain::kernels::TRUCK_REDUCED_KEPT`).

use drivetrain::{Fmu, kernels, outputs};
use fmu_export::{FmuModel, InstanceContext};

fn main() -> Result<(), String> {
    let args: Vec<String> = std::env::args().collect();
    let path = args
        .get(1)
        .ok_or("usage: perf_replay results.csv [reduced]")?;
    let text = std::fs::read_to_string(path).map_err(|e| format!("{path}: {e}"))?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().ok_or("empty csv")?.split(',').collect();
    let col = |n: &str| {
        header
            .iter()
            .position(|h| *h == n)
            .ok_or(format!("no column {n}"))
    };
    let (ce, cw, ct) = (
        col("Engine.speed")?,
        col("VehiclePitch.wheel_speed")?,
        col("Driver.throttle")?,
    );
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap_or(0.0)).collect())
        .collect();
    let ctx = InstanceContext {
        instance_name: "replay".into(),
        resource_dir: None,
    };
    let mut u = Fmu::instantiate(&ctx).map_err(|e| e.to_string())?;
    if args.get(2).map(String::as_str) == Some("reduced") {
        u.removed = kernels::truck_reduced();
    }
    let set = |u: &mut Fmu, row: &[f64]| {
        u.model.inputs.engine_speed = row[ce];
        u.model.inputs.wheel_speed = row[cw];
        u.model.inputs.throttle = row[ct];
    };
    set(&mut u, &rows[0]);
    u.exit_initialization(0.0).map_err(|e| e.to_string())?;
    let mut checksum = 0.0f64;
    let start = std::time::Instant::now();
    let mut steps = 0usize;
    let mut t = 0.0;
    for row in &rows[..rows.len() - 1] {
        set(&mut u, row);
        for _ in 0..10 {
            u.do_step(t, 1e-3).map_err(|e| e.to_string())?;
            t += 1e-3;
            steps += 1;
            let o = outputs(&u);
            checksum += o.pump_torque + o.drive_torque;
        }
    }
    let elapsed = start.elapsed().as_secs_f64();
    let sim = u.sim().expect("initialized");
    println!(
        "{steps} steps, {:.3} us/step, checksum {checksum:.17e} bits {:016x}, activity {:.17e}, shifts {}",
        elapsed / steps as f64 * 1e6,
        checksum.to_bits(),
        sim.total_activity(),
        u.model.shift.count
    );
    Ok(())
}
