//! Engine unit of the class VI truck as an FMI 2.0 co-simulation model: a T444E-type
//! 7.3 L V8 turbo diesel with crank inertia `Engine\J`, friction `Engine\B`, a Willans
//! torque map and a fuel-injection controller (turbo boost/smoke limit, governor droop,
//! low-idle PI, injection lag). Physics in [`physics`], parameters in [`params`],
//! elements in [`elements`]; this module is only the FMI glue.
#![forbid(unsafe_code)]

pub mod elements;
pub mod params;
pub mod physics;

use energy::{EnergyDomain, Integrator};
use fmu_export::{Accessor, Declarations, FmuModel, InstanceContext, ModelError, ModelInfo, Role};
use model_description::{EnergyAnnotation, PortInput};
use serde::{Deserialize, Serialize};

use elements::{B, ELEMENTS, J};
use physics::EngineSim;

/// The engine FMU model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Engine {
    /// Physics and solver state.
    pub sim: EngineSim,
    /// The `integrator` parameter as set by the host (checked at exit_initialization).
    integrator_code: i32,
}

/// The type the FMU glue exports.
pub type Fmu = Engine;

#[cfg(feature = "export")]
fmu_export::export_fmu!(Engine);

/// One declared variable: the single table from which [`FmuModel::declare`] is built and
/// by which tests look variables up by name.
pub struct VarDecl {
    /// FMI name.
    pub name: &'static str,
    /// Unit ("" = dimensionless or non-Real).
    pub unit: &'static str,
    /// Causality x variability.
    pub role: Role,
    /// Description.
    pub description: &'static str,
    /// Getter and setter.
    pub accessor: Accessor<Engine>,
}

// Rows are written `role, name, unit, description, rw|ro <field path from the model>`;
// `rw` declares a setter too. The non-expression syntax keeps rustfmt off the table.
macro_rules! real {
    ($role:ident, $name:literal, $unit:literal, $desc:literal, ro $($path:tt)+) => {
        VarDecl {
            name: $name,
            unit: $unit,
            role: Role::$role,
            description: $desc,
            accessor: Accessor::Real(|m: &Engine| m.$($path)+, None),
        }
    };
    ($role:ident, $name:literal, $unit:literal, $desc:literal, rw $($path:tt)+) => {
        VarDecl {
            name: $name,
            unit: $unit,
            role: Role::$role,
            description: $desc,
            accessor: Accessor::Real(|m: &Engine| m.$($path)+, Some(|m: &mut Engine, v: f64| m.$($path)+ = v)),
        }
    };
}

/// Every variable of the engine, in declaration (value-reference) order per base type.
#[rustfmt::skip]
pub const VARIABLES: &[VarDecl] = &[
    real!(Input, "throttle", "", "Driver demand 0..1 (clamped)", rw sim.inputs.throttle),
    real!(Input, "load_torque", "N.m", "Load torque of the torque-converter pump at the crankshaft", rw sim.inputs.load_torque),
    real!(Output, "speed", "rad/s", "Crankshaft speed", ro sim.state()[physics::OMEGA]),
    real!(Output, "torque", "N.m", "Brake torque: indicated minus friction (equals the load in steady state)", ro sim.current().brake_torque),
    real!(Output, "fuel_mass", "kg", "Fuel mass used since the start", ro sim.state()[physics::FUEL_MASS]),
    real!(Output, "fuel_rate", "kg/s", "Fuel mass flow", ro sim.current().fuel_rate),
    real!(Output, "power_residual", "W", "Indicated power in minus port power out minus element powers (last internal step)", ro sim.power_residual()),
    real!(Local, "J.P", "W", "Power of Engine\\J: rate of crank kinetic energy", ro sim.meter(J).power),
    real!(Local, "J.activity", "J", "Activity of Engine\\J: integral of |P|", ro sim.meter(J).activity),
    real!(Local, "B.P", "W", "Power of Engine\\B: friction and accessory dissipation", ro sim.meter(B).power),
    real!(Local, "B.activity", "J", "Activity of Engine\\B: integral of |P|", ro sim.meter(B).activity),
    real!(Local, "boost", "Pa", "Boost pressure (gauge)", ro sim.state()[physics::BOOST]),
    real!(Local, "fuel_per_stroke", "kg", "Delivered fuel per injection (after the injection lag)", ro sim.state()[physics::FUEL]),
    real!(Local, "fuel_command", "kg", "Fuel per injection commanded by the controller", ro sim.current().fuel_command),
    real!(Local, "fuel_smoke_limit", "kg", "Smoke-limited fuel per injection at the present boost", ro sim.current().fuel_smoke_limit),
    real!(Local, "indicated_torque", "N.m", "Indicated (fuel-derived) torque", ro sim.current().indicated_torque),
    real!(Local, "friction_torque", "N.m", "Friction plus accessory torque of Engine\\B", ro sim.current().friction_torque),
    real!(Local, "indicated_power", "W", "Indicated power entering the crank (the unit's source)", ro sim.current().indicated_power),
    real!(Local, "idle_integral", "N.m", "Idle-governor integral state", ro sim.state()[physics::IDLE]),
    real!(Parameter, "J", "kg.m2", "Crank, flexplate, damper and converter-pump inertia (S12/S13 + parameters.md 4; C)", rw sim.params.j),
    real!(Parameter, "B_T0", "N.m", "Motoring friction, constant term (S12 analog, C)", rw sim.params.friction_t0),
    real!(Parameter, "B_c1", "N.m.s/rad", "Motoring friction, linear term (0.015 N.m/rpm; C)", rw sim.params.friction_c1),
    real!(Parameter, "B_c2", "kg.m2", "Motoring friction, quadratic term in N.m.s2/rad2 (6e-6 N.m/rpm2; C)", rw sim.params.friction_c2),
    real!(Parameter, "T_acc", "N.m", "Accessory drag, part of Engine\\B (C)", rw sim.params.accessory_torque),
    real!(Parameter, "B_omega_s", "rad/s", "Smoothing speed of friction through zero", rw sim.params.friction_smoothing_speed),
    real!(Parameter, "eta_i", "", "Indicated efficiency of the Willans line (C)", rw sim.params.indicated_efficiency),
    real!(Parameter, "AFR_min", "", "Smoke limit: minimum air/fuel ratio (C)", rw sim.params.afr_min),
    real!(Parameter, "p_boost_max", "Pa", "Maximum (wastegate) boost, gauge (C)", rw sim.params.boost_max),
    real!(Parameter, "tau_turbo", "s", "Turbo spool time constant (C)", rw sim.params.tau_turbo),
    real!(Parameter, "fuel_rate_wastegate", "kg/s", "Fuel rate at which the steady boost reaches p_boost_max (C)", rw sim.params.fuel_rate_wastegate),
    real!(Parameter, "injection_lag_cycles", "", "Injection/torque-build lag in engine cycles (C)", rw sim.params.injection_lag_cycles),
    real!(Parameter, "injection_lag_max", "s", "Cap on the injection lag near standstill", rw sim.params.injection_lag_max),
    real!(Parameter, "fuel_cut_speed", "rad/s", "Speed above high idle where fuel is cut to zero (2900 rpm)", rw sim.params.fuel_cut_speed),
    real!(Parameter, "omega_idle", "rad/s", "Low-idle set point (700 rpm)", rw sim.params.omega_idle),
    real!(Parameter, "idle_kp", "N.m.s/rad", "Idle governor proportional gain", rw sim.params.idle_kp),
    real!(Parameter, "idle_ki", "N.m/rad", "Idle governor integral gain", rw sim.params.idle_ki),
    real!(Parameter, "idle_band", "rad/s", "Idle integrator active below omega_idle + idle_band", rw sim.params.idle_band),
    real!(Parameter, "idle_torque_max", "N.m", "Idle governor authority (indicated torque)", rw sim.params.idle_torque_max),
    real!(Parameter, "omega_start", "rad/s", "Crank speed at the start (controller starts in steady state)", rw sim.params.omega_start),
    real!(Parameter, "internal_step", "s", "Internal fixed step; the communication step must be a multiple", rw sim.internal_step),
    VarDecl {
        name: "integrator",
        unit: "",
        role: Role::Parameter,
        description: "Internal scheme: 0 = explicit Euler, 1 = RK4",
        accessor: Accessor::Integer(|m: &Engine| m.integrator_code, Some(|m: &mut Engine, v: i32| m.integrator_code = v)),
    },
    VarDecl {
        name: "n_states",
        unit: "",
        role: Role::Output,
        description: "Number of continuous states of the configuration",
        accessor: Accessor::Integer(|m: &Engine| m.sim.n_states() as i32, None),
    },
    VarDecl {
        name: "J.removed",
        unit: "",
        role: Role::Parameter,
        description: "Remove Engine\\J (rejected: the crankshaft port needs the inertia)",
        accessor: Accessor::Boolean(|m: &Engine| m.sim.removed.contains(J), Some(|m: &mut Engine, v: bool| m.sim.removed.set(J, v))),
    },
    VarDecl {
        name: "B.removed",
        unit: "",
        role: Role::Parameter,
        description: "Remove Engine\\B: zero friction and accessory torque",
        accessor: Accessor::Boolean(|m: &Engine| m.sim.removed.contains(B), Some(|m: &mut Engine, v: bool| m.sim.removed.set(B, v))),
    },
];

/// The declared variable called `name`.
pub fn variable(name: &str) -> Option<&'static VarDecl> {
    VARIABLES.iter().find(|v| v.name == name)
}

impl FmuModel for Engine {
    const INFO: ModelInfo = ModelInfo {
        model_name: "Engine",
        model_identifier: "Engine",
        description: "Class VI truck engine: T444E-type 7.3 L V8 turbo diesel with fuel-injection controller",
        author: "proper",
        version: "0.1.0",
        start_time: 0.0,
        stop_time: 100.0,
        step_size: 1e-3,
    };

    fn declare(vars: &mut Declarations<Self>) {
        for v in VARIABLES {
            match (&v.accessor, v.role) {
                (Accessor::Real(get, Some(set)), Role::Parameter) => {
                    vars.parameter(v.name, v.unit, *get, *set)
                }
                (Accessor::Real(get, Some(set)), Role::TunableParameter) => {
                    vars.tunable(v.name, v.unit, *get, *set)
                }
                (Accessor::Real(get, Some(set)), Role::Input) => {
                    vars.input(v.name, v.unit, *get, *set)
                }
                (Accessor::Real(get, None), Role::Output) => vars.output(v.name, v.unit, *get),
                (Accessor::Real(get, None), Role::Local) => vars.local(v.name, v.unit, *get),
                (Accessor::Integer(get, Some(set)), Role::Parameter) => {
                    vars.integer_parameter(v.name, *get, *set)
                }
                (Accessor::Integer(get, None), Role::Output) => vars.integer_output(v.name, *get),
                (Accessor::Boolean(get, Some(set)), Role::Parameter) => {
                    vars.boolean_parameter(v.name, *get, *set)
                }
                // The table is checked by a test: no other combination occurs.
                _ => continue,
            }
            .describe(v.description);
        }
    }

    fn energy() -> Option<EnergyAnnotation> {
        let mut crankshaft = energy::port(
            "crankshaft",
            EnergyDomain::Rotational,
            "load_torque",
            "speed",
            PortInput::Effort,
        );
        crankshaft.power_into_unit = Some(false);
        Some(EnergyAnnotation {
            version: "1".into(),
            states_variable: Some("n_states".into()),
            power_residual_variable: Some("power_residual".into()),
            removed: None,
            elements: ELEMENTS.iter().map(|e| e.annotation()).collect(),
            ports: vec![crankshaft],
        })
    }

    fn instantiate(_ctx: &InstanceContext) -> Result<Self, ModelError> {
        let sim = EngineSim::default();
        Ok(Engine {
            integrator_code: sim.integrator.code(),
            sim,
        })
    }

    fn exit_initialization(&mut self, _start_time: f64) -> Result<(), ModelError> {
        self.sim.integrator = Integrator::from_code(self.integrator_code).ok_or_else(|| {
            ModelError::Error(format!(
                "parameter `integrator` must be 0 (Euler) or 1 (RK4), got {}",
                self.integrator_code
            ))
        })?;
        self.sim.initialize().map_err(|e| ModelError::Error(e.0))
    }

    fn do_step(&mut self, time: f64, step: f64) -> Result<(), ModelError> {
        self.sim
            .advance(step)
            .map_err(|e| ModelError::Error(format!("Engine at t = {time} s: {e}")))
    }
}
