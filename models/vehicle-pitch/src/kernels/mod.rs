//! The removal sets compiled ahead of time ([`energy::kernel`]): nothing removed, and the
//! class VI truck's 99.22 % MORA reduction, which is what the case study's regenerated
//! VehiclePitch FMU runs (`cargo xtask truck`; `tests/tests/truck.rs` checks that the reduction
//! still removes exactly this set). Every other removal set is interpreted, with the same
//! results. The kernels are generated (`cargo xtask kernels`), and `tests/kernel.rs`
//! checks that they are current and identical to the interpreter bit for bit.

use energy::RemovalSet;
use energy::kernel::Kernel;

use crate::elements::ELEMENTS;

#[cfg(not(feature = "interpreted"))]
#[rustfmt::skip]
mod full;
#[cfg(not(feature = "interpreted"))]
#[rustfmt::skip]
mod truck_reduced;

/// The elements the truck's 99.22 % reduction keeps in VehiclePitch (the rest is removed).
pub const TRUCK_REDUCED_KEPT: [&str; 11] = [
    "VehiclePitch\\body\\Mx",
    "VehiclePitch\\body\\Raero",
    "VehiclePitch\\tire_rear\\B_brake",
    "VehiclePitch\\tire_front\\B_brake",
    "VehiclePitch\\axle_rear\\Mx",
    "VehiclePitch\\tire_rear\\B_rolling",
    "VehiclePitch\\axle_front\\Mx",
    "VehiclePitch\\tire_front\\B_rolling",
    "VehiclePitch\\tire_rear\\Jwheel",
    "VehiclePitch\\tire_front\\Jwheel",
    "VehiclePitch\\tire_rear\\B_slip",
];

/// The truck's reduced set: every element outside [`TRUCK_REDUCED_KEPT`].
pub fn truck_reduced() -> RemovalSet {
    RemovalSet::keeping(&ELEMENTS, &TRUCK_REDUCED_KEPT)
}

/// Each compiled set: its kernel's name, the removal set, the file (under `src/kernels/`)
/// and what its header says it was generated from.
pub fn sets() -> [(&'static str, RemovalSet, &'static str, &'static str); 2] {
    [
        (
            "FULL",
            RemovalSet::NONE,
            "full.rs",
            "VehiclePitch with nothing removed (its default parameters).",
        ),
        (
            "TRUCK_REDUCED",
            truck_reduced(),
            "truck_reduced.rs",
            "VehiclePitch as the class VI truck's 99.22 % reduction leaves it (default parameters).",
        ),
    ]
}

/// The compiled kernels the layer chooses from.
#[cfg(not(feature = "interpreted"))]
pub static KERNELS: [&Kernel; 2] = [&full::FULL, &truck_reduced::TRUCK_REDUCED];
/// None: built `interpreted`.
#[cfg(feature = "interpreted")]
pub static KERNELS: [&Kernel; 0] = [];
