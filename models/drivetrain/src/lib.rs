//! Drivetrain unit of the class VI truck as an FMI 2.0 co-simulation model: a TC290-type
//! torque converter (lossy gyrator, turbine inertia, overrun), an AT545-type 4-speed
//! transmission (C–I–C chain around a lossy gear transformer, churning, charging pump)
//! with shift logic (hysteresis, minimum time in gear, 0.6 s ratio/torque blend), a
//! two-piece propshaft and a differential with axle shafts. Both ports take a speed
//! (flow) and return a torque (effort).
//!
//! On the SDK's energy layer: the elements and their laws are in [`model`], parameters
//! in [`params`], the element table in [`elements`]; the layer derives the equations of
//! any removal set. This module is only the declaration.
#![forbid(unsafe_code)]

pub mod coupling;
pub mod elements;
pub mod kernels;
pub mod model;
pub mod params;
pub mod shift;

use energy::{ElementInfo, EnergyDomain, Integrator, Simulation};
use fmu_export::{Declarations, InstanceContext, ModelError, ModelInfo, Unit, UnitModel};
use model_description::{PortInput, PowerPort};

use elements::{ELEMENTS, idx};
use model::node;
pub use model::{Drivetrain, Inputs, PUMP_PORT, WHEEL_PORT};

/// The FMU model: the drivetrain on the energy layer.
pub type Fmu = Unit<Drivetrain>;

/// Default internal step (s): stable with RK4 for the full model with a margin (see the
/// crate README for the measured limits).
pub const DEFAULT_INTERNAL_STEP: f64 = 5.0e-4;

/// The outputs of the unit at its current state (zero before initialization).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Outputs {
    /// Load torque on the engine: coupling (or rigid chain) plus charging pump (N·m).
    pub pump_torque: f64,
    /// Torque delivered to the wheels (N·m).
    pub drive_torque: f64,
    /// Coupling torque on the turbine (N·m; 0 with the coupling removed).
    pub turbine_torque: f64,
    /// Turbine speed (rad/s).
    pub turbine_speed: f64,
    /// Transmission output speed (rad/s).
    pub output_speed: f64,
    /// Blended gear ratio.
    pub gear_ratio: f64,
    /// Blend progress in (0, 1) during a shift, 0 in gear.
    pub shifting: f64,
    /// Energy stored in the inertias and compliances (J).
    pub stored_energy: f64,
    /// Power dissipated by the losses at this instant (W).
    pub dissipation: f64,
}

/// Coupling torque on the turbine (N·m; 0 with the coupling removed).
fn turbine_torque(u: &Fmu, s: &Simulation) -> f64 {
    if u.removed.contains(idx::FLUID_COUPLING) {
        0.0
    } else {
        -s.effort(idx::FLUID_COUPLING, 1)
    }
}

/// The gear (ratio and blend) at the simulation's time.
fn gear(u: &Fmu, s: &Simulation) -> shift::GearNow {
    u.model.shift.gear_at(&u.model.params, s.time)
}

/// The outputs of `u`.
pub fn outputs(u: &Fmu) -> Outputs {
    let Some(s) = u.sim() else {
        return Outputs::default();
    };
    let g = gear(u, s);
    Outputs {
        pump_torque: s.port_effort(PUMP_PORT),
        drive_torque: -s.port_effort(WHEEL_PORT),
        turbine_torque: turbine_torque(u, s),
        turbine_speed: s.velocity(node::TURBINE),
        output_speed: s.velocity(node::T_I2),
        gear_ratio: g.ratio,
        shifting: g.blend,
        stored_energy: s.balance.stored,
        dissipation: s
            .layout
            .plan
            .dissipators
            .iter()
            .map(|&i| s.eval.power[i])
            .sum(),
    }
}

/// A getter of one output: its value from the unit and its simulation (0 before
/// initialization). Each computes only its own value, since the glue reads every output
/// after each step (to refuse a non-finite one).
fn getter(get: fn(&Fmu, &Simulation) -> f64) -> impl Fn(&Fmu) -> f64 {
    move |u: &Fmu| u.sim().map_or(0.0, |s| get(u, s))
}

impl UnitModel for Drivetrain {
    const INFO: ModelInfo = ModelInfo {
        model_name: "Drivetrain",
        model_identifier: "Drivetrain",
        description: "Class VI truck drivetrain: TC290-type torque converter, AT545-type 4-speed transmission with \
                      shift logic, two-piece propshaft, differential and axle shafts; structural reduction by \
                      <element>.removed",
        author: "proper",
        version: "0.2.0",
        start_time: 0.0,
        stop_time: 100.0,
        step_size: 1e-3,
    };
    const INTEGRATOR: Integrator = Integrator::Rk4;
    const INTERNAL_STEP: f64 = DEFAULT_INTERNAL_STEP;

    fn elements() -> Vec<ElementInfo> {
        ELEMENTS.iter().map(ElementInfo::from).collect()
    }

    fn ports() -> Vec<PowerPort> {
        let mut pump = energy::port(
            "pump",
            EnergyDomain::Rotational,
            "pump_torque",
            "engine_speed",
            PortInput::Flow,
        );
        pump.power_into_unit = Some(true);
        let mut wheel = energy::port(
            "wheel",
            EnergyDomain::Rotational,
            "drive_torque",
            "wheel_speed",
            PortInput::Flow,
        );
        wheel.power_into_unit = Some(false);
        vec![pump, wheel]
    }

    #[rustfmt::skip]
    fn declare(v: &mut Declarations<Fmu>) {
        fmu_export::real!(v, Fmu, Input, "engine_speed", "rad/s", "pump (crankshaft) speed", rw model.inputs.engine_speed);
        fmu_export::real!(v, Fmu, Input, "wheel_speed", "rad/s", "driven wheel (axle) speed", rw model.inputs.wheel_speed);
        fmu_export::real!(v, Fmu, Input, "throttle", "", "driver demand 0..1, used by the shift logic", rw model.inputs.throttle).range(0.0, 1.0);
        v.output("pump_torque", "N.m", getter(|_, s| s.port_effort(PUMP_PORT))).describe("load torque on the engine (coupling + charging pump)");
        v.output("drive_torque", "N.m", getter(|_, s| -s.port_effort(WHEEL_PORT))).describe("total torque at the driven axle's wheels");
        v.integer_output("gear", |u: &Fmu| u.model.shift.gear).describe("commanded gear 1..4");
        v.output("shifting", "", getter(|u, s| gear(u, s).blend)).describe("0 in gear, blend progress in (0,1) during a shift");
        v.output("turbine_speed", "rad/s", getter(|_, s| s.velocity(node::TURBINE))).describe("turbine speed");
        v.output("output_speed", "rad/s", getter(|_, s| s.velocity(node::T_I2))).describe("transmission output speed");
        v.local("turbine_torque", "N.m", getter(turbine_torque)).describe("coupling torque on the turbine");
        v.local("gear_ratio", "", getter(|u, s| gear(u, s).ratio)).describe("current (blended) gear ratio");
        v.local("stored_energy", "J", getter(|_, s| s.balance.stored)).describe("kinetic + spring energy in the unit");
        fmu_export::real!(v, Fmu, Parameter, "omega_smooth", "rad/s", "speed scale of the smooth sign of Coulomb-like losses", rw model.params.omega_smooth);
        fmu_export::real!(v, Fmu, Parameter, "TC.K0", "", "capacity factor at stall, in rpm/sqrt(N.m)", rw model.params.tc_k0_rpm);
        fmu_export::real!(v, Fmu, Parameter, "TC.TR0", "", "stall torque ratio", rw model.params.tc_tr0);
        fmu_export::real!(v, Fmu, Parameter, "TC.J_turbine", "kg.m2", "turbine inertia", rw model.params.j_turbine);
        fmu_export::real!(v, Fmu, Parameter, "Transmission.T_d", "N.m", "churning drag: T_d * factor(gear) * (1 + n_in/1000 rpm)", rw model.params.churning_t_d);
        fmu_export::real!(v, Fmu, Parameter, "Transmission.T_charging", "N.m", "charging pump torque at engine speed", rw model.params.t_charging);
        fmu_export::real!(v, Fmu, Parameter, "Transmission.J_I1", "kg.m2", "input gearing inertia (node I1)", rw model.params.j_trans_1);
        fmu_export::real!(v, Fmu, Parameter, "Transmission.J_I2", "kg.m2", "output gearing inertia (node I2)", rw model.params.j_trans_2);
        fmu_export::real!(v, Fmu, Parameter, "Transmission.k_C1", "N.m/rad", "input shaft stiffness (turbine -> I1)", rw model.params.k_trans_1);
        fmu_export::real!(v, Fmu, Parameter, "Transmission.k_C2", "N.m/rad", "gear-set mesh stiffness (I1 -> gear)", rw model.params.k_trans_2);
        fmu_export::real!(v, Fmu, Parameter, "Transmission.k_C3", "N.m/rad", "output shaft stiffness (I2 -> propshaft)", rw model.params.k_trans_3);
        fmu_export::real!(v, Fmu, Parameter, "Transmission.c_B1", "N.m.s/rad", "damping parallel to C1", rw model.params.c_trans_1);
        fmu_export::real!(v, Fmu, Parameter, "Transmission.c_B2", "N.m.s/rad", "damping parallel to C2", rw model.params.c_trans_2);
        fmu_export::real!(v, Fmu, Parameter, "Transmission.c_B3", "N.m.s/rad", "damping parallel to C3", rw model.params.c_trans_3);
        fmu_export::real!(v, Fmu, Parameter, "Prop_Diff.J_I1", "kg.m2", "propshaft node 1 inertia", rw model.params.j_prop_1);
        fmu_export::real!(v, Fmu, Parameter, "Prop_Diff.J_I2", "kg.m2", "propshaft node 2 inertia", rw model.params.j_prop_2);
        fmu_export::real!(v, Fmu, Parameter, "Prop_Diff.J_I3", "kg.m2", "propshaft node 3 (pinion) inertia", rw model.params.j_prop_3);
        fmu_export::real!(v, Fmu, Parameter, "Prop_Diff.J_axle", "kg.m2", "carrier, ring gear and axle shafts inertia", rw model.params.j_axle);
        fmu_export::real!(v, Fmu, Parameter, "Prop_Diff.k_C1", "N.m/rad", "propshaft segment 1 stiffness", rw model.params.k_prop_1);
        fmu_export::real!(v, Fmu, Parameter, "Prop_Diff.k_C2", "N.m/rad", "propshaft segment 2 stiffness", rw model.params.k_prop_2);
        fmu_export::real!(v, Fmu, Parameter, "Prop_Diff.k_C_axle_in", "N.m/rad", "pinion compliance stiffness", rw model.params.k_axle_in);
        fmu_export::real!(v, Fmu, Parameter, "Prop_Diff.k_C_axle_out", "N.m/rad", "axle shafts stiffness", rw model.params.k_axle_out);
        fmu_export::real!(v, Fmu, Parameter, "Prop_Diff.c_B1", "N.m.s/rad", "damping parallel to propshaft segment 1", rw model.params.c_prop_1);
        fmu_export::real!(v, Fmu, Parameter, "Prop_Diff.c_B2", "N.m.s/rad", "damping parallel to propshaft segment 2", rw model.params.c_prop_2);
        fmu_export::real!(v, Fmu, Parameter, "Prop_Diff.c_B_axle_in", "N.m.s/rad", "damping parallel to C_axle_in", rw model.params.c_axle_in);
        fmu_export::real!(v, Fmu, Parameter, "Prop_Diff.c_B_axle_out", "N.m.s/rad", "damping parallel to C_axle_out", rw model.params.c_axle_out);
        fmu_export::real!(v, Fmu, Parameter, "Prop_Diff.ratio", "", "axle ratio, pinion speed / axle speed", rw model.params.axle_ratio);
        fmu_export::real!(v, Fmu, Parameter, "Prop_Diff.f_loss", "", "torque-proportional loss factor (efficiency 1 - f)", rw model.params.diff_loss_factor);
        fmu_export::real!(v, Fmu, Parameter, "Prop_Diff.T_churn0", "N.m", "constant churning drag at the pinion", rw model.params.diff_churning_t0);
        fmu_export::real!(v, Fmu, Parameter, "Prop_Diff.c_churn", "N.m.s/rad", "speed-proportional churning drag at the pinion", rw model.params.diff_churning_c1);
        fmu_export::real!(v, Fmu, Parameter, "Shift.light_factor", "", "light-throttle upshift speeds / WOT upshift speeds", rw model.params.upshift_light_factor);
        fmu_export::real!(v, Fmu, Parameter, "Shift.throttle_light", "", "throttle at and below which the light-throttle points apply", rw model.params.throttle_light);
        fmu_export::real!(v, Fmu, Parameter, "Shift.throttle_full", "", "throttle at and above which the WOT points apply", rw model.params.throttle_full);
        fmu_export::real!(v, Fmu, Parameter, "Shift.down_factor", "", "downshift k->k-1 below this fraction of the (k-1->k) upshift speed", rw model.params.downshift_factor);
        fmu_export::real!(v, Fmu, Parameter, "Shift.duration", "s", "ratio/torque blend duration", rw model.params.shift_duration);
        fmu_export::real!(v, Fmu, Parameter, "Shift.min_time_in_gear", "s", "minimum time in a gear before the next shift", rw model.params.min_time_in_gear);
        for k in 0..4 {
            let n = k + 1;
            v.parameter(format!("Transmission.ratio_{n}"), "", move |u: &Fmu| u.model.params.gear_ratios[k], move |u: &mut Fmu, x| u.model.params.gear_ratios[k] = x)
                .describe(format!("gear ratio of gear {n} (input / output speed)"));
            v.parameter(format!("Transmission.f_T_{n}"), "", move |u: &Fmu| u.model.params.gear_loss_factor[k], move |u: &mut Fmu, x| u.model.params.gear_loss_factor[k] = x)
                .describe(format!("torque-proportional loss factor of gear {n} (efficiency 1 - f)"));
            v.parameter(format!("Transmission.churn_factor_{n}"), "", move |u: &Fmu| u.model.params.churning_gear_factor[k], move |u: &mut Fmu, x| u.model.params.churning_gear_factor[k] = x)
                .describe(format!("churning factor of gear {n}"));
        }
        for (k, name) in ["12", "23", "34"].into_iter().enumerate() {
            v.parameter(format!("Shift.up_{name}"), "rad/s", move |u: &Fmu| u.model.params.upshift_wot[k], move |u: &mut Fmu, x| u.model.params.upshift_wot[k] = x)
                .describe(format!("WOT upshift {}->{} at this transmission output speed", k + 1, k + 2));
        }
        v.integer_parameter("Shift.initial_gear", |u: &Fmu| u.model.params.initial_gear, |u: &mut Fmu, x| u.model.params.initial_gear = x)
            .describe("gear at the start (1..4)");
    }

    fn new(_ctx: &InstanceContext) -> Result<Self, ModelError> {
        Ok(Drivetrain::default())
    }

    fn prepare(&mut self, start_time: f64, _removed: &energy::RemovalSet) -> Result<(), String> {
        Drivetrain::prepare(self, start_time)
    }

    fn initialized(&mut self, sim: &energy::Simulation) -> Result<(), String> {
        if !self.check_stability {
            return Ok(());
        }
        let stable = self.stable_step(sim)?;
        if sim.internal_step > stable.step {
            return Err(format!(
                "internal_step {:e} s is above the stable step {:.3e} s of {:?} for this configuration ({}); \
                 choose internal_step <= {:.3e} s",
                sim.internal_step,
                stable.step,
                sim.integrator,
                stable.describe(),
                stable.step
            ));
        }
        Ok(())
    }
}

#[cfg(feature = "export")]
fmu_export::export_fmu!(Fmu);
