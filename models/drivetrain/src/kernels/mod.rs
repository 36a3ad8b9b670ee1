//! The removal sets compiled ahead of time ([`energy::kernel`]): nothing removed, and the
//! class VI truck's 99.22 % MORA reduction, which is what the case study's regenerated
//! Drivetrain FMU runs (`cargo xtask truck`; `tests/tests/truck.rs` checks that the reduction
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

/// The elements the truck's 99.22 % reduction keeps in the drivetrain (the rest is removed).
pub const TRUCK_REDUCED_KEPT: [&str; 6] = [
    "Drivetrain\\TC\\FluidCoupling",
    "Drivetrain\\Transmission\\B_churning",
    "Drivetrain\\Prop_Diff\\differential",
    "Drivetrain\\Transmission\\gear",
    "Drivetrain\\Prop_Diff\\B_churning",
    "Drivetrain\\Transmission\\T_charging",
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
            "The drivetrain with nothing removed (its default parameters).",
        ),
        (
            "TRUCK_REDUCED",
            truck_reduced(),
            "truck_reduced.rs",
            "The drivetrain as the class VI truck's 99.22 % reduction leaves it (default parameters).",
        ),
    ]
}

/// The compiled kernels the layer chooses from.
#[cfg(not(feature = "interpreted"))]
pub static KERNELS: [&Kernel; 2] = [&full::FULL, &truck_reduced::TRUCK_REDUCED];
/// None: built `interpreted`.
#[cfg(feature = "interpreted")]
pub static KERNELS: [&Kernel; 0] = [];
