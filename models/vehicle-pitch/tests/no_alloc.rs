//! The layer's step allocates nothing, with every scheme: a counting global allocator
//! (this test binary only, no libtest) sees zero allocations over many steps of the
//! VehiclePitch unit, full and reduced (normal loads as constraint forces), on Euler, RK4
//! and the implicit scheme (Jacobians, rejected steps, brake-stiction events and
//! restarts included) — after a warm-up step.

use fmu_export::{FmuModel, InstanceContext};
use vehicle_pitch::Fmu;
use vehicle_pitch::elements::*;

#[path = "../../../tests/support/count_alloc.rs"]
mod count_alloc;

#[global_allocator]
static GLOBAL: count_alloc::Counting = count_alloc::Counting;

fn reduced() -> energy::RemovalSet {
    let mut r = energy::RemovalSet::NONE;
    for e in [
        BODY_MY,
        BODY_J,
        axle(0, AXLE_MY),
        axle(0, AXLE_C_SUSP),
        axle(0, AXLE_B_SUSP),
        axle(1, AXLE_MY),
        axle(1, AXLE_C_SUSP),
        axle(1, AXLE_B_SUSP),
        tire(0, TIRE_B_SLIP),
        tire(0, TIRE_C_TIRE),
        tire(0, TIRE_B_TIRE),
        tire(1, TIRE_C_TIRE),
        tire(1, TIRE_B_TIRE),
    ] {
        r.set(e, true);
    }
    r
}

fn main() {
    let mut failures = Vec::new();
    for (what, removed) in [("full", energy::RemovalSet::NONE), ("reduced", reduced())] {
        for (code, h) in [(0, 1e-3), (1, 1e-3), (2, 2e-2)] {
            let mut u = Fmu::instantiate(&InstanceContext {
                instance_name: "no-alloc".into(),
                resource_dir: None,
            })
            .unwrap();
            u.removed = removed;
            u.integrator_code = code;
            u.tolerances.max_step = h;
            u.exit_initialization(0.0).unwrap();
            // Warm-up: the first step of a scheme may size nothing, but be safe.
            u.model.inputs.brake = 0.5;
            u.do_step(0.0, h).unwrap();
            let before = count_alloc::allocations();
            let n = (30.0 / h) as usize;
            for k in 1..n {
                let t = k as f64 * h;
                // Brake held (stuck), released with drive, then braked to a stop.
                let (drive, brake) = if t < 2.0 {
                    (2000.0, 0.5)
                } else if t < 12.0 {
                    (12_000.0, 0.0)
                } else {
                    (0.0, 0.4)
                };
                u.model.inputs.drive_torque = drive;
                u.model.inputs.brake = brake;
                u.do_step(t, h).unwrap();
            }
            let count = count_alloc::allocations() - before;
            let sim = u.sim().unwrap();
            println!(
                "{what} integrator {code}: {count} allocations in {n} steps (implicit: {} accepted, {} rejected, {} Jacobians)",
                sim.implicit.accepted, sim.implicit.rejected, sim.implicit.jacobians
            );
            if count != 0 {
                failures.push(format!("{what} integrator {code}: {count} allocations"));
            }
        }
    }
    if !failures.is_empty() {
        eprintln!("the step allocated: {failures:?}");
        std::process::exit(1);
    }
    println!("1 passed, 0 failed");
}
