//! Driver unit of the class VI truck as an FMI 2.0 co-simulation model: follows the
//! driving cycle's reference speed with throttle and brake (PI with back-calculation
//! anti-windup, no pedal overlap, brake hold at standstill). Control law in
//! [`physics`], parameters in [`params`]; this module is only the FMI glue. The driver
//! has no energy elements, so [`FmuModel::energy`] is `None`.
#![forbid(unsafe_code)]

pub mod elements;
pub mod params;
pub mod physics;

use energy::Integrator;
use fmu_export::{Accessor, Declarations, FmuModel, InstanceContext, ModelError, ModelInfo, Role};
use serde::{Deserialize, Serialize};

use physics::DriverSim;

/// The driver FMU model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Driver {
    /// Controller state.
    pub sim: DriverSim,
    /// The `integrator` parameter as set by the host (checked at exit_initialization).
    integrator_code: i32,
}

/// The type the FMU glue exports.
pub type Fmu = Driver;

#[cfg(feature = "export")]
fmu_export::export_fmu!(Driver);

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
    pub accessor: Accessor<Driver>,
}

// Rows are written `role, name, unit, description, rw|ro <expression on the model>`;
// `rw` declares a setter too. The non-expression syntax keeps rustfmt off the table.
macro_rules! real {
    ($role:ident, $name:literal, $unit:literal, $desc:literal, ro $($path:tt)+) => {
        VarDecl {
            name: $name,
            unit: $unit,
            role: Role::$role,
            description: $desc,
            accessor: Accessor::Real(|m: &Driver| m.$($path)+, None),
        }
    };
    ($role:ident, $name:literal, $unit:literal, $desc:literal, rw $($path:tt)+) => {
        VarDecl {
            name: $name,
            unit: $unit,
            role: Role::$role,
            description: $desc,
            accessor: Accessor::Real(|m: &Driver| m.$($path)+, Some(|m: &mut Driver, v: f64| m.$($path)+ = v)),
        }
    };
}

/// Every variable of the driver, in declaration (value-reference) order per base type.
#[rustfmt::skip]
pub const VARIABLES: &[VarDecl] = &[
    real!(Input, "speed_ref", "m/s", "Reference speed from the driving cycle", rw sim.inputs.speed_ref),
    real!(Input, "speed", "m/s", "Measured vehicle speed", rw sim.inputs.speed),
    real!(Output, "throttle", "", "Throttle command 0..1 (never together with brake)", ro sim.pedals().throttle),
    real!(Output, "brake", "", "Brake command 0..1 (never together with throttle)", ro sim.pedals().brake),
    real!(Output, "power_residual", "W", "Always 0: the driver has no energy elements or ports", ro power_residual()),
    real!(Local, "command", "", "Saturated PI output -1..1 (0 while holding)", ro sim.pedals().command),
    real!(Local, "integral", "m", "PI integral of the speed error", ro sim.integral()),
    real!(TunableParameter, "proportional_band", "m/s", "Speed error giving full pedal from the P term (gain = 1/band)", rw sim.params.proportional_band),
    real!(TunableParameter, "integral_time", "s", "PI reset time", rw sim.params.integral_time),
    real!(TunableParameter, "tracking_time", "s", "Anti-windup back-calculation time constant", rw sim.params.tracking_time),
    real!(TunableParameter, "dead_band", "", "Controller-output band around 0 with neither pedal pressed", rw sim.params.dead_band),
    real!(TunableParameter, "brake_gain", "", "Brake command per unit of negative controller output", rw sim.params.brake_gain),
    real!(TunableParameter, "hold_brake", "", "Brake held at standstill with zero reference", rw sim.params.hold_brake),
    real!(TunableParameter, "hold_speed", "m/s", "Below this speed with zero reference the brake is held", rw sim.params.hold_speed),
    real!(Parameter, "internal_step", "s", "Internal fixed step; the communication step must be a multiple", rw sim.internal_step),
    VarDecl {
        name: "integrator",
        unit: "",
        role: Role::Parameter,
        description: "Internal scheme: 0 = explicit Euler, 1 = RK4",
        accessor: Accessor::Integer(|m: &Driver| m.integrator_code, Some(|m: &mut Driver, v: i32| m.integrator_code = v)),
    },
    VarDecl {
        name: "n_states",
        unit: "",
        role: Role::Output,
        description: "Number of continuous states (the PI integral)",
        accessor: Accessor::Integer(|m: &Driver| m.sim.n_states() as i32, None),
    },
];

/// The declared variable called `name`.
pub fn variable(name: &str) -> Option<&'static VarDecl> {
    VARIABLES.iter().find(|v| v.name == name)
}

impl Driver {
    /// The unit has no elements and no ports, so its power balance is trivially zero.
    fn power_residual(&self) -> f64 {
        0.0
    }
}

impl FmuModel for Driver {
    const INFO: ModelInfo = ModelInfo {
        model_name: "Driver",
        model_identifier: "Driver",
        description: "Class VI truck driver: PI speed follower with anti-windup, no pedal overlap, brake hold at standstill",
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
                // The table is checked by a test: no other combination occurs.
                _ => continue,
            }
            .describe(v.description);
        }
    }

    fn instantiate(_ctx: &InstanceContext) -> Result<Self, ModelError> {
        let sim = DriverSim::default();
        Ok(Driver {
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
        self.sim.initialize().map_err(ModelError::Error)
    }

    fn do_step(&mut self, time: f64, step: f64) -> Result<(), ModelError> {
        self.sim
            .advance(step)
            .map_err(|e| ModelError::Error(format!("Driver at t = {time} s: {e}")))
    }
}
