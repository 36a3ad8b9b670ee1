//! The compiled kernel (`src/kernel.rs`, written by `cargo xtask kernels`): it is the one
//! the generator writes for today's full layout, the full drivetrain runs it, and it gives
//! the interpreter's results bit for bit through a launch with shifts (modulated rows).

mod common;
use common::*;
use drivetrain::Fmu;
use drivetrain::params::RPM;
use energy::Integrator;
use energy::kernel::KernelSlot;

const ORIGIN: &str = "The drivetrain with nothing removed (its default parameters).";

fn launch(kernel: bool) -> Vec<[u64; 4]> {
    let mut s: Fmu = sim(&[], Integrator::Rk4, drivetrain::DEFAULT_INTERNAL_STEP);
    s.model.inputs.engine_speed = 2600.0 * RPM;
    s.model.inputs.throttle = 1.0;
    s.initialize(0.0).unwrap();
    if !kernel {
        s.sim.as_mut().unwrap().layout.kernel = KernelSlot::none();
    }
    let mut w = 0.0;
    let mut trace = Vec::new();
    for _ in 0..15_000 {
        s.model.inputs.wheel_speed = w;
        s.advance(COMM_STEP).unwrap();
        let o = out(&s);
        w += COMM_STEP * (o.drive_torque - road_torque(w)) / vehicle_inertia();
        let l = layer(&s);
        trace.push([
            o.pump_torque.to_bits(),
            o.drive_torque.to_bits(),
            l.total_activity().to_bits(),
            l.balance.residual().to_bits(),
        ]);
    }
    assert!(s.model.shift.gear >= 2, "the launch must shift");
    trace
}

#[test]
fn the_compiled_kernel_is_current_and_chosen() {
    let mut s = sim(&[], Integrator::Rk4, drivetrain::DEFAULT_INTERNAL_STEP);
    s.initialize(0.0).unwrap();
    let layout = &layer(&s).layout;
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/src/kernel.rs");
    if energy::kernel::check_current(layout, "FULL", ORIGIN, path).unwrap() {
        return; // written (by `cargo xtask kernels`, built without the old one)
    }
    assert_eq!(
        layout.kernel.get().map(|k| k.name),
        Some("FULL"),
        "the full drivetrain runs its kernel"
    );
    // A removal set has another pattern: interpreted.
    let mut r = sim(&[drivetrain::elements::idx::T_C1], Integrator::Rk4, 5e-4);
    r.initialize(0.0).unwrap();
    assert!(layer(&r).layout.kernel.get().is_none());
}

#[test]
fn kernel_and_interpreter_agree_bit_for_bit_through_shifts() {
    let compiled = launch(true);
    let interpreted = launch(false);
    assert_eq!(compiled.len(), interpreted.len());
    if let Some(k) = (0..compiled.len()).find(|&k| compiled[k] != interpreted[k]) {
        panic!(
            "step {k}: kernel {:?} vs interpreter {:?} (pump torque, drive torque, activity, residual bits)",
            compiled[k], interpreted[k]
        );
    }
}
