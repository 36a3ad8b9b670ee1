//! The 27 energy elements of the drivetrain, named exactly as in
//! `shared/spec/class6-truck.md`, with the names of their FMI variables.
//!
//! The element index (position in [`ELEMENTS`]) is the index used by
//! [`energy::RemovalSet`] and by the activity meters of the physics.

use energy::{ElementKind, ElementSpec, EnergyDomain, Removal};

/// Number of energy elements of the unit.
pub const N_ELEMENTS: usize = 27;

macro_rules! element_table {
    ($( $idx:ident = $name:literal, $var:literal, $kind:ident, $removal:ident, [$($p:literal),*], $port:expr; )*) => {
        /// Index constants, one per element.
        #[allow(missing_docs)]
        pub mod idx {
            element_table!(@consts 0usize; $($idx)*);
        }
        /// The element table.
        pub const ELEMENTS: [ElementSpec; N_ELEMENTS] = [ $( ElementSpec {
            name: $name,
            var: $var,
            kind: ElementKind::$kind,
            domain: EnergyDomain::Rotational,
            removal: Removal::$removal,
            parameters: &[$($p),*],
            boundary_port: $port,
        }, )* ];
        /// `<var>.P` of every element.
        pub const POWER_VARS: [&str; N_ELEMENTS] = [ $( concat!($var, ".P"), )* ];
        /// `<var>.activity` of every element.
        pub const ACTIVITY_VARS: [&str; N_ELEMENTS] = [ $( concat!($var, ".activity"), )* ];
        /// `<var>.removed` of every element.
        pub const REMOVED_VARS: [&str; N_ELEMENTS] = [ $( concat!($var, ".removed"), )* ];
    };
    (@consts $n:expr; $first:ident $($rest:ident)*) => {
        pub const $first: usize = $n;
        element_table!(@consts $n + 1usize; $($rest)*);
    };
    (@consts $n:expr;) => {};
}

element_table! {
    FLUID_COUPLING = "Drivetrain\\TC\\FluidCoupling", "TC.FluidCoupling", Gyrator, ZeroFlow, ["TC.K0", "TC.TR0"], Some("pump");
    I_TURBINE = "Drivetrain\\TC\\I_turbine", "TC.I_turbine", Inertia, Massless, ["TC.J_turbine"], None;
    GEAR = "Drivetrain\\Transmission\\gear", "Transmission.gear", Transformer, Ideal,
        ["Transmission.f_T_1", "Transmission.f_T_2", "Transmission.f_T_3", "Transmission.f_T_4"], None;
    T_CHARGING = "Drivetrain\\Transmission\\T_charging", "Transmission.T_charging", Resistance, ZeroEffort,
        ["Transmission.T_charging"], Some("pump");
    T_CHURNING = "Drivetrain\\Transmission\\B_churning", "Transmission.B_churning", Resistance, ZeroEffort,
        ["Transmission.T_d", "Transmission.churn_factor_1", "Transmission.churn_factor_2",
         "Transmission.churn_factor_3", "Transmission.churn_factor_4"], None;
    T_I1 = "Drivetrain\\Transmission\\I1", "Transmission.I1", Inertia, Massless, ["Transmission.J_I1"], None;
    T_I2 = "Drivetrain\\Transmission\\I2", "Transmission.I2", Inertia, Massless, ["Transmission.J_I2"], None;
    T_C1 = "Drivetrain\\Transmission\\C1", "Transmission.C1", Compliance, Rigid, ["Transmission.k_C1"], None;
    T_C2 = "Drivetrain\\Transmission\\C2", "Transmission.C2", Compliance, Rigid, ["Transmission.k_C2"], None;
    T_C3 = "Drivetrain\\Transmission\\C3", "Transmission.C3", Compliance, Rigid, ["Transmission.k_C3"], None;
    T_B1 = "Drivetrain\\Transmission\\B1", "Transmission.B1", Resistance, ZeroEffort, ["Transmission.c_B1"], None;
    T_B2 = "Drivetrain\\Transmission\\B2", "Transmission.B2", Resistance, ZeroEffort, ["Transmission.c_B2"], None;
    T_B3 = "Drivetrain\\Transmission\\B3", "Transmission.B3", Resistance, ZeroEffort, ["Transmission.c_B3"], None;
    DIFFERENTIAL = "Drivetrain\\Prop_Diff\\differential", "Prop_Diff.differential", Transformer, Ideal,
        ["Prop_Diff.f_loss"], None;
    D_CHURNING = "Drivetrain\\Prop_Diff\\B_churning", "Prop_Diff.B_churning", Resistance, ZeroEffort,
        ["Prop_Diff.T_churn0", "Prop_Diff.c_churn"], None;
    I_AXLE = "Drivetrain\\Prop_Diff\\I_axle", "Prop_Diff.I_axle", Inertia, Massless, ["Prop_Diff.J_axle"], None;
    P_I1 = "Drivetrain\\Prop_Diff\\I1", "Prop_Diff.I1", Inertia, Massless, ["Prop_Diff.J_I1"], None;
    P_I2 = "Drivetrain\\Prop_Diff\\I2", "Prop_Diff.I2", Inertia, Massless, ["Prop_Diff.J_I2"], None;
    P_I3 = "Drivetrain\\Prop_Diff\\I3", "Prop_Diff.I3", Inertia, Massless, ["Prop_Diff.J_I3"], None;
    P_C1 = "Drivetrain\\Prop_Diff\\C1", "Prop_Diff.C1", Compliance, Rigid, ["Prop_Diff.k_C1"], None;
    P_C2 = "Drivetrain\\Prop_Diff\\C2", "Prop_Diff.C2", Compliance, Rigid, ["Prop_Diff.k_C2"], None;
    C_AXLE_IN = "Drivetrain\\Prop_Diff\\C_axle_in", "Prop_Diff.C_axle_in", Compliance, Rigid, ["Prop_Diff.k_C_axle_in"], None;
    C_AXLE_OUT = "Drivetrain\\Prop_Diff\\C_axle_out", "Prop_Diff.C_axle_out", Compliance, Rigid,
        ["Prop_Diff.k_C_axle_out"], Some("wheel");
    P_B1 = "Drivetrain\\Prop_Diff\\B1", "Prop_Diff.B1", Resistance, ZeroEffort, ["Prop_Diff.c_B1"], None;
    P_B2 = "Drivetrain\\Prop_Diff\\B2", "Prop_Diff.B2", Resistance, ZeroEffort, ["Prop_Diff.c_B2"], None;
    B_AXLE_IN = "Drivetrain\\Prop_Diff\\B_axle_in", "Prop_Diff.B_axle_in", Resistance, ZeroEffort, ["Prop_Diff.c_B_axle_in"], None;
    B_AXLE_OUT = "Drivetrain\\Prop_Diff\\B_axle_out", "Prop_Diff.B_axle_out", Resistance, ZeroEffort,
        ["Prop_Diff.c_B_axle_out"], Some("wheel");
}

/// The paper's reduced set (`shared/spec/class6-truck.md`): every drivetrain inertia,
/// compliance and shaft damper removed; the fluid coupling, gear, charging pump, both
/// churning losses and the differential kept.
pub const PAPER_REDUCED_SET: [usize; 21] = [
    idx::I_TURBINE,
    idx::T_I1,
    idx::T_I2,
    idx::T_C1,
    idx::T_C2,
    idx::T_C3,
    idx::T_B1,
    idx::T_B2,
    idx::T_B3,
    idx::I_AXLE,
    idx::P_I1,
    idx::P_I2,
    idx::P_I3,
    idx::P_C1,
    idx::P_C2,
    idx::C_AXLE_IN,
    idx::C_AXLE_OUT,
    idx::P_B1,
    idx::P_B2,
    idx::B_AXLE_IN,
    idx::B_AXLE_OUT,
];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table_is_consistent() {
        assert_eq!(
            ELEMENTS[idx::B_AXLE_OUT].name,
            "Drivetrain\\Prop_Diff\\B_axle_out"
        );
        assert_eq!(POWER_VARS[idx::T_B1], "Transmission.B1.P");
        assert_eq!(
            REMOVED_VARS[idx::FLUID_COUPLING],
            "TC.FluidCoupling.removed"
        );
        for (i, e) in ELEMENTS.iter().enumerate() {
            assert_eq!(POWER_VARS[i], e.power_var());
            assert_eq!(ACTIVITY_VARS[i], e.activity_var());
            assert_eq!(REMOVED_VARS[i], e.removed_var());
            assert!(
                ELEMENTS[..i].iter().all(|o| o.name != e.name),
                "duplicate {}",
                e.name
            );
        }
        assert_eq!(
            ELEMENTS
                .iter()
                .filter(|e| e.name.contains("\\TC\\"))
                .count(),
            2
        );
        assert_eq!(
            ELEMENTS
                .iter()
                .filter(|e| e.name.contains("\\Transmission\\"))
                .count(),
            11
        );
        assert_eq!(
            ELEMENTS
                .iter()
                .filter(|e| e.name.contains("\\Prop_Diff\\"))
                .count(),
            14
        );
    }
}
