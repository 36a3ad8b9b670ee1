//! The compiled kernels (`src/kernels/`, written by `cargo xtask kernels`): each is the
//! one the generator writes for its removal set's layout today, a unit with that set runs
//! it, and it gives the interpreter's results bit for bit through a launch with shifts
//! (modulated rows; in the reduced set, rigid links and massless nodes too).

use crate::common::*;
use drivetrain::Fmu;
use drivetrain::kernels;
use drivetrain::params::RPM;
use energy::kernel::KernelSlot;
use energy::{Integrator, RemovalSet};

fn unit(removed: RemovalSet) -> Fmu {
    let mut s = sim(&[], Integrator::Rk4, drivetrain::DEFAULT_INTERNAL_STEP);
    s.removed = removed;
    s
}

fn launch(removed: RemovalSet, kernel: bool) -> Vec<[u64; 4]> {
    let mut s = unit(removed);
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
fn the_compiled_kernels_are_current_and_chosen() {
    for (name, removed, file, origin) in kernels::sets() {
        let mut s = unit(removed);
        s.initialize(0.0).unwrap();
        let layout = &layer(&s).layout;
        let path = format!("{}/src/kernels/{file}", env!("CARGO_MANIFEST_DIR"));
        if energy::kernel::check_current(layout, name, origin, &path).unwrap() {
            continue; // written (by `cargo xtask kernels`, built without the old ones)
        }
        assert_eq!(layout.kernel.get().map(|k| k.name), Some(name), "{name}");
    }
    // Another removal set has another pattern: interpreted.
    let mut r = unit(RemovalSet::of(&[drivetrain::elements::idx::T_C1]));
    r.initialize(0.0).unwrap();
    assert!(layer(&r).layout.kernel.get().is_none());
}

/// The kernels build in the ±1 coefficients of rows not declared modulated: a layout
/// where such a coefficient has another value (another parameter, a restored state from
/// elsewhere) has another pattern and is interpreted, and a modulated row's coefficients
/// may take any value (the gear ratios do at every shift).
#[test]
fn a_built_in_unit_coefficient_that_differs_is_not_run_compiled() {
    let mut s = unit(RemovalSet::NONE);
    s.initialize(0.0).unwrap();
    let layout = layer(&s).layout.clone();
    let kernels = <drivetrain::Drivetrain as energy::EnergyModel>::kernels(&s.model);
    assert!(KernelSlot::choose(&layout, kernels).get().is_some());
    let row_of = |k: usize| layout.row_start.partition_point(|&a| a <= k) - 1;
    let unit_at = (0..layout.coefs.len())
        .find(|&k| layout.coefs[k] == 1.0 && !layout.row_modulated[row_of(k)])
        .expect("an unmodulated unit coefficient");
    let mut changed = layout.clone();
    changed.coefs[unit_at] = 1.5;
    assert!(KernelSlot::choose(&changed, kernels).get().is_none());
    let modulated_at = (0..layout.coefs.len())
        .find(|&k| layout.row_modulated[row_of(k)])
        .expect("a modulated coefficient");
    let mut shifted = layout.clone();
    // Even to a unit value: a modulated row's coefficients are always read.
    shifted.coefs[modulated_at] = if layout.coefs[modulated_at] == 1.0 {
        -1.0
    } else {
        1.0
    };
    assert!(KernelSlot::choose(&shifted, kernels).get().is_some());
}

#[test]
fn a_restored_state_chooses_its_kernel_again_and_continues_identically() {
    let mut s = unit(RemovalSet::NONE);
    s.model.inputs.engine_speed = 1500.0 * RPM;
    s.initialize(0.0).unwrap();
    s.advance(COMM_STEP).unwrap();
    // FMU state serialization uses postcard; the kernel (a function) is not saved.
    let mut restored: Fmu = postcard::from_bytes(&postcard::to_allocvec(&s).unwrap()).unwrap();
    assert!(!layer(&restored).layout.kernel.chosen());
    s.advance(COMM_STEP).unwrap();
    restored.advance(COMM_STEP).unwrap();
    assert_eq!(
        layer(&restored).layout.kernel.get().map(|k| k.name),
        Some("FULL")
    );
    assert_eq!(
        out(&s).pump_torque.to_bits(),
        out(&restored).pump_torque.to_bits()
    );
    assert_eq!(s, restored);
}

#[test]
fn kernels_and_interpreter_agree_bit_for_bit_through_shifts() {
    for (name, removed, _, _) in kernels::sets() {
        let compiled = launch(removed, true);
        let interpreted = launch(removed, false);
        assert_eq!(compiled.len(), interpreted.len());
        if let Some(k) = (0..compiled.len()).find(|&k| compiled[k] != interpreted[k]) {
            panic!(
                "{name}, step {k}: kernel {:?} vs interpreter {:?} (pump torque, drive torque, activity, residual bits)",
                compiled[k], interpreted[k]
            );
        }
    }
}
