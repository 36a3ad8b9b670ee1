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

macro_rules! real {
    ($name:literal, $unit:literal, $role:ident, $desc:literal, |$m:ident| $get:expr) => {
        VarDecl {
            name: $name,
            unit: $unit,
            role: Role::$role,
            description: $desc,
            accessor: Accessor::Real(|$m: &Engine| $get, None),
        }
    };
    ($name:literal, $unit:literal, $role:ident, $desc:literal, |$m:ident| $get:expr, |$s:ident, $v:ident| $set:expr) => {
        VarDecl {
            name: $name,
            unit: $unit,
            role: Role::$role,
            description: $desc,
            accessor: Accessor::Real(|$m: &Engine| $get, Some(|$s: &mut Engine, $v: f64| $set)),
        }
    };
}

/// Every variable of the engine, in declaration (value-reference) order per base type.
pub const VARIABLES: &[VarDecl] = &[
    real!(
        "throttle",
        "",
        Input,
        "Driver demand 0..1 (clamped)",
        |m| m.sim.inputs.throttle,
        |m, v| m.sim.inputs.throttle = v
    ),
    real!(
        "load_torque",
        "N.m",
        Input,
        "Load torque of the torque-converter pump at the crankshaft",
        |m| m.sim.inputs.load_torque,
        |m, v| m.sim.inputs.load_torque = v
    ),
    real!("speed", "rad/s", Output, "Crankshaft speed", |m| m
        .sim
        .state()[physics::OMEGA]),
    real!(
        "torque",
        "N.m",
        Output,
        "Brake torque: indicated minus friction (equals the load in steady state)",
        |m| m.sim.current().brake_torque
    ),
    real!(
        "fuel_mass",
        "kg",
        Output,
        "Fuel mass used since the start",
        |m| m.sim.state()[physics::FUEL_MASS]
    ),
    real!("fuel_rate", "kg/s", Output, "Fuel mass flow", |m| m
        .sim
        .current()
        .fuel_rate),
    real!(
        "power_residual",
        "W",
        Output,
        "Indicated power in minus port power out minus element powers (last internal step)",
        |m| m.sim.power_residual()
    ),
    real!(
        "J.P",
        "W",
        Local,
        "Power of Engine\\J: rate of crank kinetic energy",
        |m| m.sim.meter(J).power
    ),
    real!(
        "J.activity",
        "J",
        Local,
        "Activity of Engine\\J: integral of |P|",
        |m| m.sim.meter(J).activity
    ),
    real!(
        "B.P",
        "W",
        Local,
        "Power of Engine\\B: friction and accessory dissipation",
        |m| m.sim.meter(B).power
    ),
    real!(
        "B.activity",
        "J",
        Local,
        "Activity of Engine\\B: integral of |P|",
        |m| m.sim.meter(B).activity
    ),
    real!("boost", "Pa", Local, "Boost pressure (gauge)", |m| m
        .sim
        .state()[physics::BOOST]),
    real!(
        "fuel_per_stroke",
        "kg",
        Local,
        "Delivered fuel per injection (after the injection lag)",
        |m| m.sim.state()[physics::FUEL]
    ),
    real!(
        "fuel_command",
        "kg",
        Local,
        "Fuel per injection commanded by the controller",
        |m| m.sim.current().fuel_command
    ),
    real!(
        "fuel_smoke_limit",
        "kg",
        Local,
        "Smoke-limited fuel per injection at the present boost",
        |m| m.sim.current().fuel_smoke_limit
    ),
    real!(
        "indicated_torque",
        "N.m",
        Local,
        "Indicated (fuel-derived) torque",
        |m| m.sim.current().indicated_torque
    ),
    real!(
        "friction_torque",
        "N.m",
        Local,
        "Friction plus accessory torque of Engine\\B",
        |m| m.sim.current().friction_torque
    ),
    real!(
        "indicated_power",
        "W",
        Local,
        "Indicated power entering the crank (the unit's source)",
        |m| m.sim.current().indicated_power
    ),
    real!(
        "idle_integral",
        "N.m",
        Local,
        "Idle-governor integral state",
        |m| m.sim.state()[physics::IDLE]
    ),
    real!(
        "J",
        "kg.m2",
        Parameter,
        "Crank, flywheel and damper inertia (S12/S13, C)",
        |m| m.sim.params.j,
        |m, v| m.sim.params.j = v
    ),
    real!(
        "B_T0",
        "N.m",
        Parameter,
        "Motoring friction, constant term (S12 analog, C)",
        |m| m.sim.params.friction_t0,
        |m, v| m.sim.params.friction_t0 = v
    ),
    real!(
        "B_c1",
        "N.m.s/rad",
        Parameter,
        "Motoring friction, linear term (0.015 N.m/rpm)",
        |m| m.sim.params.friction_c1,
        |m, v| m.sim.params.friction_c1 = v
    ),
    real!(
        "B_c2",
        "kg.m2",
        Parameter,
        "Motoring friction, quadratic term in N.m.s2/rad2 (6e-6 N.m/rpm2)",
        |m| m.sim.params.friction_c2,
        |m, v| m.sim.params.friction_c2 = v
    ),
    real!(
        "T_acc",
        "N.m",
        Parameter,
        "Accessory drag, part of Engine\\B (C)",
        |m| m.sim.params.accessory_torque,
        |m, v| m.sim.params.accessory_torque = v
    ),
    real!(
        "B_omega_s",
        "rad/s",
        Parameter,
        "Smoothing speed of friction through zero",
        |m| m.sim.params.friction_smoothing_speed,
        |m, v| m.sim.params.friction_smoothing_speed = v
    ),
    real!(
        "eta_i",
        "",
        Parameter,
        "Indicated efficiency of the Willans line (C)",
        |m| m.sim.params.indicated_efficiency,
        |m, v| m.sim.params.indicated_efficiency = v
    ),
    real!(
        "AFR_min",
        "",
        Parameter,
        "Smoke limit: minimum air/fuel ratio (C)",
        |m| m.sim.params.afr_min,
        |m, v| m.sim.params.afr_min = v
    ),
    real!(
        "p_boost_max",
        "Pa",
        Parameter,
        "Maximum (wastegate) boost, gauge (C)",
        |m| m.sim.params.boost_max,
        |m, v| m.sim.params.boost_max = v
    ),
    real!(
        "tau_turbo",
        "s",
        Parameter,
        "Turbo spool time constant (C)",
        |m| m.sim.params.tau_turbo,
        |m, v| m.sim.params.tau_turbo = v
    ),
    real!(
        "fuel_rate_wastegate",
        "kg/s",
        Parameter,
        "Fuel rate at which steady boost reaches p_boost_max (C)",
        |m| m.sim.params.fuel_rate_wastegate,
        |m, v| m.sim.params.fuel_rate_wastegate = v
    ),
    real!(
        "injection_lag_cycles",
        "",
        Parameter,
        "Injection/torque-build lag in engine cycles (C)",
        |m| m.sim.params.injection_lag_cycles,
        |m, v| m.sim.params.injection_lag_cycles = v
    ),
    real!(
        "injection_lag_max",
        "s",
        Parameter,
        "Cap on the injection lag near standstill",
        |m| m.sim.params.injection_lag_max,
        |m, v| m.sim.params.injection_lag_max = v
    ),
    real!(
        "fuel_cut_speed",
        "rad/s",
        Parameter,
        "Speed above high idle where fuel is cut to zero (2900 rpm)",
        |m| m.sim.params.fuel_cut_speed,
        |m, v| m.sim.params.fuel_cut_speed = v
    ),
    real!(
        "omega_idle",
        "rad/s",
        Parameter,
        "Low-idle set point (700 rpm)",
        |m| m.sim.params.omega_idle,
        |m, v| m.sim.params.omega_idle = v
    ),
    real!(
        "idle_kp",
        "N.m.s/rad",
        Parameter,
        "Idle governor proportional gain",
        |m| m.sim.params.idle_kp,
        |m, v| m.sim.params.idle_kp = v
    ),
    real!(
        "idle_ki",
        "N.m/rad",
        Parameter,
        "Idle governor integral gain",
        |m| m.sim.params.idle_ki,
        |m, v| m.sim.params.idle_ki = v
    ),
    real!(
        "idle_band",
        "rad/s",
        Parameter,
        "Idle integrator active below omega_idle + idle_band",
        |m| m.sim.params.idle_band,
        |m, v| m.sim.params.idle_band = v
    ),
    real!(
        "idle_torque_max",
        "N.m",
        Parameter,
        "Idle governor authority (indicated torque)",
        |m| m.sim.params.idle_torque_max,
        |m, v| m.sim.params.idle_torque_max = v
    ),
    real!(
        "omega_start",
        "rad/s",
        Parameter,
        "Crank speed at the start (controller starts in steady state)",
        |m| m.sim.params.omega_start,
        |m, v| m.sim.params.omega_start = v
    ),
    real!(
        "internal_step",
        "s",
        Parameter,
        "Internal fixed step; the communication step must be a multiple",
        |m| m.sim.internal_step,
        |m, v| m.sim.internal_step = v
    ),
    VarDecl {
        name: "integrator",
        unit: "",
        role: Role::Parameter,
        description: "Internal scheme: 0 = explicit Euler, 1 = RK4",
        accessor: Accessor::Integer(
            |m: &Engine| m.integrator_code,
            Some(|m: &mut Engine, v: i32| m.integrator_code = v),
        ),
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
        accessor: Accessor::Boolean(
            |m: &Engine| m.sim.removed.contains(J),
            Some(|m: &mut Engine, v: bool| m.sim.removed.set(J, v)),
        ),
    },
    VarDecl {
        name: "B.removed",
        unit: "",
        role: Role::Parameter,
        description: "Remove Engine\\B: zero friction and accessory torque",
        accessor: Accessor::Boolean(
            |m: &Engine| m.sim.removed.contains(B),
            Some(|m: &mut Engine, v: bool| m.sim.removed.set(B, v)),
        ),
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
