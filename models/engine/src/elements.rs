//! The energy elements of the engine unit, named as in `shared/spec/class6-truck.md`.

use energy::{ElementKind, ElementSpec, EnergyDomain, Removal};

/// Index of `Engine\J` in [`ELEMENTS`].
pub const J: usize = 0;
/// Index of `Engine\B` in [`ELEMENTS`].
pub const B: usize = 1;

/// Crank-train inertia and lumped friction. The fuel (chemical) power that enters as
/// indicated work is a source, not an element of the 55.
pub const ELEMENTS: [ElementSpec; 2] = [
    ElementSpec {
        name: "Engine\\J",
        var: "J",
        kind: ElementKind::Inertia,
        domain: EnergyDomain::Rotational,
        removal: Removal::Massless,
        parameters: &["J"],
        // The crank speed is the port's flow: removing the inertia changes what the
        // neighbour (torque-converter pump) sees.
        boundary_port: Some("crankshaft"),
    },
    ElementSpec {
        name: "Engine\\B",
        var: "B",
        kind: ElementKind::Resistance,
        domain: EnergyDomain::Rotational,
        removal: Removal::ZeroEffort,
        parameters: &["B_T0", "B_c1", "B_c2", "T_acc", "B_omega_s"],
        boundary_port: None,
    },
];
