//! Profiling aid: replays the VehiclePitch inputs recorded in a truck run's results.csv
//! (drive torque, brake; rows held for 1 ms steps) and prints the time per step and a
//! bit-exact checksum of the outputs, so an optimisation can be checked for identical
//! results and measured without the co-simulation around it.
//!
//! `cargo run --release -p vehicle-pitch --example perf_replay -- results.csv [reduced|truck-reduced]`
//! (`reduced`: every element outside the seed paper's kept set removed; `truck-reduced`:
//! the class VI truck's 99.22 % set, which keeps the paper's set but the front tyre's slip,
//! `vehicle_pitch::kernels::TRUCK_REDUCED_KEPT`, and runs its compiled kernel).

use energy::RemovalSet;
use fmu_export::{FmuModel, InstanceContext};
use vehicle_pitch::elements::ELEMENTS;
use vehicle_pitch::{Fmu, Inputs, kernels, outputs};

const KEPT: [&str; 12] = [
    "VehiclePitch\\body\\Mx",
    "VehiclePitch\\axle_front\\Mx",
    "VehiclePitch\\axle_rear\\Mx",
    "VehiclePitch\\body\\Raero",
    "VehiclePitch\\tire_front\\Jwheel",
    "VehiclePitch\\tire_rear\\Jwheel",
    "VehiclePitch\\tire_front\\B_rolling",
    "VehiclePitch\\tire_rear\\B_rolling",
    "VehiclePitch\\tire_front\\B_brake",
    "VehiclePitch\\tire_rear\\B_brake",
    "VehiclePitch\\tire_front\\B_slip",
    "VehiclePitch\\tire_rear\\B_slip",
];

fn main() -> Result<(), String> {
    let args: Vec<String> = std::env::args().collect();
    let path = args
        .get(1)
        .ok_or("usage: perf_replay results.csv [reduced|truck-reduced]")?;
    let text = std::fs::read_to_string(path).map_err(|e| format!("{path}: {e}"))?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().ok_or("empty csv")?.split(',').collect();
    let col = |n: &str| {
        header
            .iter()
            .position(|h| *h == n)
            .ok_or(format!("no column {n}"))
    };
    let (ct, cb) = (col("Drivetrain.drive_torque")?, col("Driver.brake")?);
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap_or(0.0)).collect())
        .collect();
    let mut u = Fmu::instantiate(&InstanceContext {
        instance_name: "replay".into(),
        resource_dir: None,
    })
    .map_err(|e| e.to_string())?;
    match args.get(2).map(String::as_str) {
        Some("reduced") => u.removed = RemovalSet::keeping(&ELEMENTS, &KEPT),
        Some("truck-reduced") => u.removed = kernels::truck_reduced(),
        Some(other) => return Err(format!("unknown set {other} (reduced or truck-reduced)")),
        None => {}
    }
    let input = |row: &[f64]| Inputs {
        drive_torque: row[ct],
        brake: row[cb],
        slope: 0.0,
    };
    u.model.inputs = input(&rows[0]);
    u.exit_initialization(0.0).map_err(|e| e.to_string())?;
    let mut checksum = 0.0f64;
    let start = std::time::Instant::now();
    let mut steps = 0usize;
    for row in &rows[..rows.len() - 1] {
        u.model.inputs = input(row);
        for _ in 0..10 {
            u.advance(1e-3)?;
            steps += 1;
            let o = outputs(&u);
            checksum += o.speed + o.acceleration + o.normal_load[0];
        }
    }
    let elapsed = start.elapsed().as_secs_f64();
    println!(
        "{steps} steps, {:.3} us/step, checksum {checksum:.17e} bits {:016x}, activity {:.17e}",
        elapsed / steps as f64 * 1e6,
        checksum.to_bits(),
        u.sim().expect("initialized").total_activity(),
    );
    Ok(())
}
