//! The 26 energy elements of the VehiclePitch unit, named exactly as in
//! `shared/spec/class6-truck.md`, in a fixed order (the index is the element's id in
//! [`energy::RemovalSet`] and in the activity meters).

use energy::{ElementKind as K, ElementSpec, EnergyDomain as D, Removal as R};

const fn el(
    name: &'static str,
    var: &'static str,
    kind: K,
    domain: D,
    removal: R,
    parameters: &'static [&'static str],
    boundary_port: Option<&'static str>,
) -> ElementSpec {
    ElementSpec {
        name,
        var,
        kind,
        domain,
        removal,
        parameters,
        boundary_port,
    }
}

/// Body mass in x (longitudinal).
pub const BODY_MX: usize = 0;
/// Body mass in y (vertical).
pub const BODY_MY: usize = 1;
/// Body pitch inertia.
pub const BODY_J: usize = 2;
/// Aerodynamic drag.
pub const BODY_RAERO: usize = 3;
/// First index of the front axle's four elements (Mx, My, C_susp, B_susp); rear = +4.
pub const AXLE_FRONT: usize = 4;
/// First index of the rear axle's elements.
pub const AXLE_REAR: usize = 8;
/// Offsets inside an axle block.
pub const AXLE_MX: usize = 0;
/// Axle mass in y.
pub const AXLE_MY: usize = 1;
/// Suspension spring.
pub const AXLE_C_SUSP: usize = 2;
/// Suspension damper.
pub const AXLE_B_SUSP: usize = 3;
/// First index of the front tyre/wheel's seven elements; rear = +7.
pub const TIRE_FRONT: usize = 12;
/// First index of the rear tyre/wheel's elements.
pub const TIRE_REAR: usize = 19;
/// Offsets inside a tyre block: brake.
pub const TIRE_B_BRAKE: usize = 0;
/// Longitudinal slip dissipation.
pub const TIRE_B_SLIP: usize = 1;
/// Rolling resistance.
pub const TIRE_B_ROLLING: usize = 2;
/// Wheel spin inertia.
pub const TIRE_JWHEEL: usize = 3;
/// Tyre vertical spring.
pub const TIRE_C_TIRE: usize = 4;
/// Tyre vertical damper.
pub const TIRE_B_TIRE: usize = 5;
/// Hub bearing loss.
pub const TIRE_B_BEARING: usize = 6;

/// Index of the element of axle `i` (0 front, 1 rear) at `offset`.
pub const fn axle(i: usize, offset: usize) -> usize {
    AXLE_FRONT + 4 * i + offset
}
/// Index of the element of tyre `i` (0 front, 1 rear) at `offset`.
pub const fn tire(i: usize, offset: usize) -> usize {
    TIRE_FRONT + 7 * i + offset
}

/// Number of elements.
pub const N_ELEMENTS: usize = 26;

/// The element table.
pub const ELEMENTS: [ElementSpec; N_ELEMENTS] = [
    el(
        "VehiclePitch\\body\\Mx",
        "body.Mx",
        K::Inertia,
        D::Translational,
        R::Massless,
        &[],
        None,
    ),
    el(
        "VehiclePitch\\body\\My",
        "body.My",
        K::Inertia,
        D::Translational,
        R::Massless,
        &[],
        None,
    ),
    el(
        "VehiclePitch\\body\\J",
        "body.J",
        K::Inertia,
        D::Rotational,
        R::Massless,
        &["J_body"],
        None,
    ),
    el(
        "VehiclePitch\\body\\Raero",
        "body.Raero",
        K::Resistance,
        D::Translational,
        R::ZeroEffort,
        &["CdA", "rho_air"],
        None,
    ),
    el(
        "VehiclePitch\\axle_front\\Mx",
        "axle_front.Mx",
        K::Inertia,
        D::Translational,
        R::Massless,
        &[],
        None,
    ),
    el(
        "VehiclePitch\\axle_front\\My",
        "axle_front.My",
        K::Inertia,
        D::Translational,
        R::Massless,
        &[],
        None,
    ),
    el(
        "VehiclePitch\\axle_front\\C_susp",
        "axle_front.C_susp",
        K::Compliance,
        D::Translational,
        R::Rigid,
        &["k_susp_front"],
        None,
    ),
    el(
        "VehiclePitch\\axle_front\\B_susp",
        "axle_front.B_susp",
        K::Resistance,
        D::Translational,
        R::ZeroEffort,
        &["c_susp_front"],
        None,
    ),
    el(
        "VehiclePitch\\axle_rear\\Mx",
        "axle_rear.Mx",
        K::Inertia,
        D::Translational,
        R::Massless,
        &[],
        None,
    ),
    el(
        "VehiclePitch\\axle_rear\\My",
        "axle_rear.My",
        K::Inertia,
        D::Translational,
        R::Massless,
        &[],
        None,
    ),
    el(
        "VehiclePitch\\axle_rear\\C_susp",
        "axle_rear.C_susp",
        K::Compliance,
        D::Translational,
        R::Rigid,
        &["k_susp_rear"],
        None,
    ),
    el(
        "VehiclePitch\\axle_rear\\B_susp",
        "axle_rear.B_susp",
        K::Resistance,
        D::Translational,
        R::ZeroEffort,
        &["c_susp_rear"],
        None,
    ),
    el(
        "VehiclePitch\\tire_front\\B_brake",
        "tire_front.B_brake",
        K::Resistance,
        D::Rotational,
        R::ZeroEffort,
        &["T_brake_max_front"],
        None,
    ),
    el(
        "VehiclePitch\\tire_front\\B_slip",
        "tire_front.B_slip",
        K::Resistance,
        D::Translational,
        R::ZeroFlow,
        &[],
        None,
    ),
    el(
        "VehiclePitch\\tire_front\\B_rolling",
        "tire_front.B_rolling",
        K::Resistance,
        D::Rotational,
        R::ZeroEffort,
        &[],
        None,
    ),
    el(
        "VehiclePitch\\tire_front\\Jwheel",
        "tire_front.Jwheel",
        K::Inertia,
        D::Rotational,
        R::Massless,
        &["J_wheel_front"],
        None,
    ),
    el(
        "VehiclePitch\\tire_front\\C_tire",
        "tire_front.C_tire",
        K::Compliance,
        D::Translational,
        R::Rigid,
        &[],
        None,
    ),
    el(
        "VehiclePitch\\tire_front\\B_tire",
        "tire_front.B_tire",
        K::Resistance,
        D::Translational,
        R::ZeroEffort,
        &[],
        None,
    ),
    el(
        "VehiclePitch\\tire_front\\B_bearing",
        "tire_front.B_bearing",
        K::Resistance,
        D::Rotational,
        R::ZeroEffort,
        &[],
        None,
    ),
    el(
        "VehiclePitch\\tire_rear\\B_brake",
        "tire_rear.B_brake",
        K::Resistance,
        D::Rotational,
        R::ZeroEffort,
        &["T_brake_max_rear"],
        None,
    ),
    el(
        "VehiclePitch\\tire_rear\\B_slip",
        "tire_rear.B_slip",
        K::Resistance,
        D::Translational,
        R::ZeroFlow,
        &[],
        None,
    ),
    el(
        "VehiclePitch\\tire_rear\\B_rolling",
        "tire_rear.B_rolling",
        K::Resistance,
        D::Rotational,
        R::ZeroEffort,
        &[],
        None,
    ),
    el(
        "VehiclePitch\\tire_rear\\Jwheel",
        "tire_rear.Jwheel",
        K::Inertia,
        D::Rotational,
        R::Massless,
        &["J_wheel_rear"],
        None,
    ),
    el(
        "VehiclePitch\\tire_rear\\C_tire",
        "tire_rear.C_tire",
        K::Compliance,
        D::Translational,
        R::Rigid,
        &[],
        None,
    ),
    el(
        "VehiclePitch\\tire_rear\\B_tire",
        "tire_rear.B_tire",
        K::Resistance,
        D::Translational,
        R::ZeroEffort,
        &[],
        None,
    ),
    el(
        "VehiclePitch\\tire_rear\\B_bearing",
        "tire_rear.B_bearing",
        K::Resistance,
        D::Rotational,
        R::ZeroEffort,
        &[],
        None,
    ),
];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_and_indices_agree() {
        assert_eq!(
            ELEMENTS[axle(1, AXLE_C_SUSP)].name,
            "VehiclePitch\\axle_rear\\C_susp"
        );
        assert_eq!(
            ELEMENTS[tire(0, TIRE_JWHEEL)].name,
            "VehiclePitch\\tire_front\\Jwheel"
        );
        assert_eq!(
            ELEMENTS[tire(1, TIRE_B_BEARING)].name,
            "VehiclePitch\\tire_rear\\B_bearing"
        );
        for e in ELEMENTS {
            let tail = e
                .name
                .strip_prefix("VehiclePitch\\")
                .unwrap()
                .replace('\\', ".");
            assert_eq!(tail, e.var);
        }
    }
}
