//! The safe side of the SDK: what a model implements. A model declares its variables
//! once ([`FmuModel::declare`]); value references, get/set and the XML all come from
//! that declaration. The model never sees a raw pointer.

use std::path::PathBuf;

use model_description::{EnergyAnnotation, Initial};
use serde::{Serialize, de::DeserializeOwned};

/// Static facts about a model, written into `modelDescription.xml`.
#[derive(Debug, Clone, Copy)]
pub struct ModelInfo {
    /// `modelName`.
    pub model_name: &'static str,
    /// `modelIdentifier`: the shared library's base name (must be the crate's lib name).
    pub model_identifier: &'static str,
    /// `description`.
    pub description: &'static str,
    /// `author`.
    pub author: &'static str,
    /// `version`.
    pub version: &'static str,
    /// `DefaultExperiment` start time (s).
    pub start_time: f64,
    /// `DefaultExperiment` stop time (s).
    pub stop_time: f64,
    /// `DefaultExperiment` communication step (s).
    pub step_size: f64,
}

/// What a model learns at `fmi2Instantiate`.
#[derive(Debug, Clone)]
pub struct InstanceContext {
    /// Instance name given by the host.
    pub instance_name: String,
    /// The FMU's `resources/` folder, decoded from the `file://` URI (None if the host
    /// passed none or a non-file URI).
    pub resource_dir: Option<PathBuf>,
}

/// Why a model could not do what was asked. The glue maps these to FMI status codes
/// and logs the message.
#[derive(Debug, Clone, PartialEq)]
pub enum ModelError {
    /// The step was not done; the host may retry with a smaller step (`fmi2Discard`).
    Discard(String),
    /// This instance cannot continue (`fmi2Error`).
    Error(String),
}

impl ModelError {
    /// The message.
    pub fn message(&self) -> &str {
        match self {
            ModelError::Discard(m) | ModelError::Error(m) => m,
        }
    }
}

impl std::fmt::Display for ModelError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.message())
    }
}

/// A physical model exported as an FMI 2.0 Co-Simulation FMU.
///
/// Lifecycle (driven by the glue): [`FmuModel::instantiate`] -> the host sets
/// parameters and start values -> [`FmuModel::exit_initialization`] (derive whatever
/// depends on parameters, check the configuration) -> [`FmuModel::do_step`] repeatedly.
/// `Clone` gives FMU-state get/set; serde gives state serialization.
pub trait FmuModel: Clone + Send + Serialize + DeserializeOwned + 'static {
    /// Name, identifier, description and default experiment.
    const INFO: ModelInfo;

    /// Declares every variable, in value-reference order. Called once per instance and
    /// once by the packager; must not depend on parameter values.
    fn declare(vars: &mut Declarations<Self>);

    /// Energy elements and power ports of this unit (the `proper` annotation).
    fn energy() -> Option<EnergyAnnotation> {
        None
    }

    /// A new instance with default parameters. Start values in the XML are read from
    /// `instantiate` of a default context, so defaults live in one place.
    fn instantiate(ctx: &InstanceContext) -> Result<Self, ModelError>;

    /// Called at `fmi2ExitInitializationMode`, after the host set parameters and start
    /// values: compute derived quantities, reject ill-posed configurations.
    fn exit_initialization(&mut self, start_time: f64) -> Result<(), ModelError> {
        let _ = start_time;
        Ok(())
    }

    /// Advances the model from `time` to `time + step`. Must not allocate.
    fn do_step(&mut self, time: f64, step: f64) -> Result<(), ModelError>;
}

/// Causality x variability of a declared variable, in the combinations we export.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    /// `causality="parameter" variability="fixed"`: set before initialization ends.
    Parameter,
    /// `causality="parameter" variability="tunable"`: may change between steps.
    TunableParameter,
    /// `causality="input"`, continuous (Real) or discrete (Integer/Boolean).
    Input,
    /// `causality="output"`.
    Output,
    /// `causality="local"`: readable, not settable.
    Local,
}

/// Getter and setter of one variable, as plain function pointers so that get/set in
/// the hot path is an index and an indirect call, nothing more.
#[derive(Clone, Copy)]
pub enum Accessor<M> {
    /// A Real.
    Real(fn(&M) -> f64, Option<fn(&mut M, f64)>),
    /// An Integer.
    Integer(fn(&M) -> i32, Option<fn(&mut M, i32)>),
    /// A Boolean.
    Boolean(fn(&M) -> bool, Option<fn(&mut M, bool)>),
    /// A String (parameters only).
    String(fn(&M) -> String, Option<fn(&mut M, String)>),
}

/// One declared variable.
pub struct Variable<M> {
    /// Name (flat naming convention; dots are for readability).
    pub name: &'static str,
    /// Description.
    pub description: &'static str,
    /// Unit name (`rad/s`, `N.m`, `kg`), for Reals.
    pub unit: Option<&'static str>,
    /// Role (causality x variability).
    pub role: Role,
    /// Overrides the default `initial`.
    pub initial: Option<Initial>,
    /// Lower limit.
    pub min: Option<f64>,
    /// Upper limit.
    pub max: Option<f64>,
    /// Nominal value.
    pub nominal: Option<f64>,
    /// How to read and write it.
    pub accessor: Accessor<M>,
}

impl<M> Variable<M> {
    /// Sets the description.
    pub fn describe(&mut self, text: &'static str) -> &mut Self {
        self.description = text;
        self
    }
    /// Sets the limits.
    pub fn range(&mut self, min: f64, max: f64) -> &mut Self {
        self.min = Some(min);
        self.max = Some(max);
        self
    }
    /// Sets the lower limit.
    pub fn min(&mut self, min: f64) -> &mut Self {
        self.min = Some(min);
        self
    }
    /// Sets the nominal value.
    pub fn nominal(&mut self, nominal: f64) -> &mut Self {
        self.nominal = Some(nominal);
        self
    }
    /// Overrides `initial`.
    pub fn initial(&mut self, initial: Initial) -> &mut Self {
        self.initial = Some(initial);
        self
    }
}

/// The declaration list a model fills in [`FmuModel::declare`]. The value reference of
/// a variable is its position among the variables of its base type.
pub struct Declarations<M> {
    pub(crate) vars: Vec<Variable<M>>,
}

impl<M> Default for Declarations<M> {
    fn default() -> Self {
        Self { vars: Vec::new() }
    }
}

impl<M> Declarations<M> {
    /// The variables declared so far, in value-reference order per base type.
    pub fn variables(&self) -> &[Variable<M>] {
        &self.vars
    }

    fn push(
        &mut self,
        name: &'static str,
        unit: Option<&'static str>,
        role: Role,
        accessor: Accessor<M>,
    ) -> &mut Variable<M> {
        self.vars.push(Variable {
            name,
            description: "",
            unit,
            role,
            initial: None,
            min: None,
            max: None,
            nominal: None,
            accessor,
        });
        self.vars.last_mut().expect("just pushed")
    }

    /// A fixed Real parameter.
    pub fn parameter(
        &mut self,
        name: &'static str,
        unit: &'static str,
        get: fn(&M) -> f64,
        set: fn(&mut M, f64),
    ) -> &mut Variable<M> {
        self.push(
            name,
            unit_opt(unit),
            Role::Parameter,
            Accessor::Real(get, Some(set)),
        )
    }
    /// A tunable Real parameter.
    pub fn tunable(
        &mut self,
        name: &'static str,
        unit: &'static str,
        get: fn(&M) -> f64,
        set: fn(&mut M, f64),
    ) -> &mut Variable<M> {
        self.push(
            name,
            unit_opt(unit),
            Role::TunableParameter,
            Accessor::Real(get, Some(set)),
        )
    }
    /// A Real input.
    pub fn input(
        &mut self,
        name: &'static str,
        unit: &'static str,
        get: fn(&M) -> f64,
        set: fn(&mut M, f64),
    ) -> &mut Variable<M> {
        self.push(
            name,
            unit_opt(unit),
            Role::Input,
            Accessor::Real(get, Some(set)),
        )
    }
    /// A Real output.
    pub fn output(
        &mut self,
        name: &'static str,
        unit: &'static str,
        get: fn(&M) -> f64,
    ) -> &mut Variable<M> {
        self.push(
            name,
            unit_opt(unit),
            Role::Output,
            Accessor::Real(get, None),
        )
    }
    /// A Real local (readable, e.g. an element's power or activity, a state).
    pub fn local(
        &mut self,
        name: &'static str,
        unit: &'static str,
        get: fn(&M) -> f64,
    ) -> &mut Variable<M> {
        self.push(name, unit_opt(unit), Role::Local, Accessor::Real(get, None))
    }
    /// A fixed Integer parameter.
    pub fn integer_parameter(
        &mut self,
        name: &'static str,
        get: fn(&M) -> i32,
        set: fn(&mut M, i32),
    ) -> &mut Variable<M> {
        self.push(
            name,
            None,
            Role::Parameter,
            Accessor::Integer(get, Some(set)),
        )
    }
    /// An Integer output.
    pub fn integer_output(&mut self, name: &'static str, get: fn(&M) -> i32) -> &mut Variable<M> {
        self.push(name, None, Role::Output, Accessor::Integer(get, None))
    }
    /// A fixed Boolean parameter (structural switches such as `X.removed`).
    pub fn boolean_parameter(
        &mut self,
        name: &'static str,
        get: fn(&M) -> bool,
        set: fn(&mut M, bool),
    ) -> &mut Variable<M> {
        self.push(
            name,
            None,
            Role::Parameter,
            Accessor::Boolean(get, Some(set)),
        )
    }
    /// A Boolean output.
    pub fn boolean_output(&mut self, name: &'static str, get: fn(&M) -> bool) -> &mut Variable<M> {
        self.push(name, None, Role::Output, Accessor::Boolean(get, None))
    }
    /// A fixed String parameter.
    pub fn string_parameter(
        &mut self,
        name: &'static str,
        get: fn(&M) -> String,
        set: fn(&mut M, String),
    ) -> &mut Variable<M> {
        self.push(
            name,
            None,
            Role::Parameter,
            Accessor::String(get, Some(set)),
        )
    }
}

fn unit_opt(unit: &'static str) -> Option<&'static str> {
    if unit.is_empty() { None } else { Some(unit) }
}
