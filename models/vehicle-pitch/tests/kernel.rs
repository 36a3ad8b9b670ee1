//! The compiled kernels (`src/kernels/`, written by `cargo xtask kernels`): each is the
//! one the generator writes for its removal set's layout today, a unit with that set runs
//! it, and it gives the interpreter's results bit for bit through acceleration, coasting
//! and braking to a hold (brake stiction's decisions included; in the reduced set,
//! massless axles and normal loads as constraint forces too).

use crate::support::*;
use energy::kernel::KernelSlot;
use energy::{Integrator, RemovalSet};
use vehicle_pitch::kernels;
use vehicle_pitch::model::Inputs;
use vehicle_pitch::params::Params;

fn unit(removed: RemovalSet, kernel: bool) -> Sim {
    let mut s = Sim::new(
        Params::default(),
        removed,
        Integrator::Rk4,
        1e-3,
        0.0,
        &Inputs::default(),
    )
    .unwrap();
    if !kernel {
        s.u.sim.as_mut().unwrap().layout.kernel = KernelSlot::none();
    }
    s
}

fn inputs(t: f64) -> Inputs {
    let (drive_torque, brake) = if t < 8.0 {
        (15_000.0 * (1.0 + (3.0 * t).sin()) / 2.0, 0.0)
    } else if t < 10.0 {
        (0.0, 0.0)
    } else {
        (0.0, 0.3)
    };
    Inputs {
        drive_torque,
        brake,
        slope: 0.02,
    }
}

#[test]
fn the_compiled_kernels_are_current_and_chosen() {
    for (name, removed, file, origin) in kernels::sets() {
        let s = unit(removed, true);
        let layout = &s.u.sim().unwrap().layout;
        let path = format!("{}/src/kernels/{file}", env!("CARGO_MANIFEST_DIR"));
        if energy::kernel::check_current(layout, name, origin, &path).unwrap() {
            continue; // written (by `cargo xtask kernels`, built without the old ones)
        }
        assert_eq!(layout.kernel.get().map(|k| k.name), Some(name), "{name}");
    }
}

#[test]
fn kernels_and_interpreter_agree_bit_for_bit() {
    for (name, removed, _, _) in kernels::sets() {
        let (mut a, mut b) = (unit(removed, true), unit(removed, false));
        for k in 0..20_000 {
            let u = inputs(k as f64 * 1e-3);
            a.step(1e-3, &u).unwrap();
            b.step(1e-3, &u).unwrap();
            let bits = |s: &Sim| {
                let l = s.u.sim().unwrap();
                (
                    s.out.p.map(f64::to_bits),
                    s.out.normal_load.map(f64::to_bits),
                    l.total_activity().to_bits(),
                    l.balance.residual().to_bits(),
                )
            };
            assert_eq!(
                bits(&a),
                bits(&b),
                "{name}, step {k}: kernel vs interpreter"
            );
        }
        assert!(a.out.p[V].abs() < 0.05, "{name}: it ends held by the brake");
    }
}
