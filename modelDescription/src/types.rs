//! The element and attribute types of the FMI 2.0 schema (`fmi2ModelDescription.xsd`),
//! in the schema's element order so that writing follows the required sequence.

use serde::{Deserialize, Serialize};

use crate::energy::EnergyAnnotation;

/// The root element `fmiModelDescription`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename = "fmiModelDescription")]
pub struct ModelDescription {
    /// Always `"2.0"` for files we accept.
    #[serde(rename = "@fmiVersion")]
    pub fmi_version: String,
    /// Name of the model.
    #[serde(rename = "@modelName")]
    pub model_name: String,
    /// Fingerprint tying the XML to the binary; checked at `fmi2Instantiate`.
    #[serde(rename = "@guid")]
    pub guid: String,
    /// Free text.
    #[serde(
        rename = "@description",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub description: Option<String>,
    /// Author.
    #[serde(rename = "@author", default, skip_serializing_if = "Option::is_none")]
    pub author: Option<String>,
    /// Model version.
    #[serde(rename = "@version", default, skip_serializing_if = "Option::is_none")]
    pub version: Option<String>,
    /// Copyright notice.
    #[serde(
        rename = "@copyright",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub copyright: Option<String>,
    /// License text or SPDX id.
    #[serde(rename = "@license", default, skip_serializing_if = "Option::is_none")]
    pub license: Option<String>,
    /// Tool that wrote the file.
    #[serde(
        rename = "@generationTool",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub generation_tool: Option<String>,
    /// ISO 8601 date and time of generation.
    #[serde(
        rename = "@generationDateAndTime",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub generation_date_and_time: Option<String>,
    /// `flat` (default) or `structured`.
    #[serde(
        rename = "@variableNamingConvention",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub variable_naming_convention: Option<VariableNamingConvention>,
    /// Number of event indicators (model exchange).
    #[serde(
        rename = "@numberOfEventIndicators",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub number_of_event_indicators: Option<u32>,

    /// Model-exchange interface, kept only so that we can say "this FMU is ME only".
    #[serde(
        rename = "ModelExchange",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub model_exchange: Option<ModelExchange>,
    /// Co-simulation interface and capabilities.
    #[serde(
        rename = "CoSimulation",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub co_simulation: Option<CoSimulation>,
    /// Units used by variables.
    #[serde(
        rename = "UnitDefinitions",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub unit_definitions: Option<UnitDefinitions>,
    /// Named simple types.
    #[serde(
        rename = "TypeDefinitions",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub type_definitions: Option<TypeDefinitions>,
    /// Log categories the FMU understands.
    #[serde(
        rename = "LogCategories",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub log_categories: Option<LogCategories>,
    /// Suggested start/stop time, tolerance and step.
    #[serde(
        rename = "DefaultExperiment",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub default_experiment: Option<DefaultExperiment>,
    /// Tool-specific data; `Tool name="proper"` carries the energy annotation.
    #[serde(
        rename = "VendorAnnotations",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub vendor_annotations: Option<VendorAnnotations>,
    /// The variables.
    #[serde(rename = "ModelVariables", default)]
    pub model_variables: ModelVariables,
    /// Outputs, derivatives and initial unknowns with their dependencies.
    #[serde(rename = "ModelStructure", default)]
    pub model_structure: ModelStructure,
}

/// `variableNamingConvention`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum VariableNamingConvention {
    /// Any string.
    Flat,
    /// `a.b[1].c` style.
    Structured,
}

/// `ModelExchange` element (attributes only; we do not import ME).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct ModelExchange {
    /// Identifier (shared library name).
    #[serde(rename = "@modelIdentifier")]
    pub model_identifier: String,
}

/// `CoSimulation` element: the identifier and every capability flag of FMI 2.0.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct CoSimulation {
    /// Base name of the shared library in `binaries/<platform>/`.
    #[serde(rename = "@modelIdentifier")]
    pub model_identifier: String,
    /// The FMU must be run on its own tool.
    #[serde(
        rename = "@needsExecutionTool",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub needs_execution_tool: Option<bool>,
    /// The communication step size may change from one `fmi2DoStep` to the next.
    #[serde(
        rename = "@canHandleVariableCommunicationStepSize",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub can_handle_variable_communication_step_size: Option<bool>,
    /// `fmi2SetRealInputDerivatives` is supported (inputs are interpolated within a step).
    #[serde(
        rename = "@canInterpolateInputs",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub can_interpolate_inputs: Option<bool>,
    /// Max order of `fmi2GetRealOutputDerivatives`.
    #[serde(
        rename = "@maxOutputDerivativeOrder",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub max_output_derivative_order: Option<u32>,
    /// Asynchronous doStep supported.
    #[serde(
        rename = "@canRunAsynchronuously",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub can_run_asynchronuously: Option<bool>,
    /// Only one instance per process.
    #[serde(
        rename = "@canBeInstantiatedOnlyOncePerProcess",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub can_be_instantiated_only_once_per_process: Option<bool>,
    /// The FMU does not use the host's memory callbacks.
    #[serde(
        rename = "@canNotUseMemoryManagementFunctions",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub can_not_use_memory_management_functions: Option<bool>,
    /// `fmi2Get/SetFMUstate` supported.
    #[serde(
        rename = "@canGetAndSetFMUstate",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub can_get_and_set_fmu_state: Option<bool>,
    /// `fmi2(De)SerializeFMUstate` supported.
    #[serde(
        rename = "@canSerializeFMUstate",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub can_serialize_fmu_state: Option<bool>,
    /// `fmi2GetDirectionalDerivative` supported.
    #[serde(
        rename = "@providesDirectionalDerivative",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub provides_directional_derivative: Option<bool>,
    /// Source files (ignored).
    #[serde(
        rename = "SourceFiles",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub source_files: Option<SourceFiles>,
}

/// `SourceFiles` (list of `File name=...`).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct SourceFiles {
    /// Files.
    #[serde(rename = "File", default)]
    pub files: Vec<SourceFile>,
}

/// One `File` of `SourceFiles`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct SourceFile {
    /// Path relative to `sources/`.
    #[serde(rename = "@name")]
    pub name: String,
}

/// `UnitDefinitions`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct UnitDefinitions {
    /// Units.
    #[serde(rename = "Unit", default)]
    pub units: Vec<Unit>,
}

/// One `Unit`: a name, its SI base-unit exponents, and display units.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Unit {
    /// Unit name as used by variables (`rad/s`, `N.m`).
    #[serde(rename = "@name")]
    pub name: String,
    /// Exponents of the SI base units, factor and offset.
    #[serde(rename = "BaseUnit", default, skip_serializing_if = "Option::is_none")]
    pub base_unit: Option<BaseUnit>,
    /// Display units (e.g. `rpm` for `rad/s`).
    #[serde(rename = "DisplayUnit", default, skip_serializing_if = "Vec::is_empty")]
    pub display_units: Vec<DisplayUnit>,
}

/// `BaseUnit`: value_in_SI = factor * value + offset, SI unit = kg^kg m^m s^s A^A K^K mol^mol cd^cd rad^rad.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct BaseUnit {
    /// Exponent of kg.
    #[serde(rename = "@kg", default, skip_serializing_if = "is_zero_i32")]
    pub kg: i32,
    /// Exponent of m.
    #[serde(rename = "@m", default, skip_serializing_if = "is_zero_i32")]
    pub m: i32,
    /// Exponent of s.
    #[serde(rename = "@s", default, skip_serializing_if = "is_zero_i32")]
    pub s: i32,
    /// Exponent of A.
    #[serde(rename = "@A", default, skip_serializing_if = "is_zero_i32")]
    pub a: i32,
    /// Exponent of K.
    #[serde(rename = "@K", default, skip_serializing_if = "is_zero_i32")]
    pub k: i32,
    /// Exponent of mol.
    #[serde(rename = "@mol", default, skip_serializing_if = "is_zero_i32")]
    pub mol: i32,
    /// Exponent of cd.
    #[serde(rename = "@cd", default, skip_serializing_if = "is_zero_i32")]
    pub cd: i32,
    /// Exponent of rad.
    #[serde(rename = "@rad", default, skip_serializing_if = "is_zero_i32")]
    pub rad: i32,
    /// Factor to SI.
    #[serde(rename = "@factor", default, skip_serializing_if = "Option::is_none")]
    pub factor: Option<f64>,
    /// Offset to SI.
    #[serde(rename = "@offset", default, skip_serializing_if = "Option::is_none")]
    pub offset: Option<f64>,
}

fn is_zero_i32(v: &i32) -> bool {
    *v == 0
}

/// `DisplayUnit`: value_display = factor * value_unit + offset.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct DisplayUnit {
    /// Name (e.g. `rpm`).
    #[serde(rename = "@name")]
    pub name: String,
    /// Factor.
    #[serde(rename = "@factor", default, skip_serializing_if = "Option::is_none")]
    pub factor: Option<f64>,
    /// Offset.
    #[serde(rename = "@offset", default, skip_serializing_if = "Option::is_none")]
    pub offset: Option<f64>,
}

/// `TypeDefinitions`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct TypeDefinitions {
    /// Simple types.
    #[serde(rename = "SimpleType", default)]
    pub simple_types: Vec<SimpleType>,
}

/// `SimpleType`: a name and exactly one of Real/Integer/Boolean/String/Enumeration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SimpleType {
    /// Type name, referenced by `declaredType`.
    #[serde(rename = "@name")]
    pub name: String,
    /// Description.
    #[serde(
        rename = "@description",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub description: Option<String>,
    /// The type element.
    #[serde(rename = "$value")]
    pub kind: SimpleTypeKind,
}

/// The type element of a `SimpleType`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum SimpleTypeKind {
    /// Real with quantity/unit/min/max/nominal.
    Real(RealAttributes),
    /// Integer with min/max.
    Integer(IntegerAttributes),
    /// Boolean.
    Boolean(Empty),
    /// String.
    String(Empty),
    /// Enumeration with items.
    Enumeration(EnumerationType),
}

/// An element with no content that we care about.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Empty {}

/// Attributes shared by Real variables and Real simple types.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct RealAttributes {
    /// Physical quantity (e.g. `Torque`).
    #[serde(rename = "@quantity", default, skip_serializing_if = "Option::is_none")]
    pub quantity: Option<String>,
    /// Unit name from `UnitDefinitions`.
    #[serde(rename = "@unit", default, skip_serializing_if = "Option::is_none")]
    pub unit: Option<String>,
    /// Default display unit.
    #[serde(
        rename = "@displayUnit",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub display_unit: Option<String>,
    /// Relative quantity (no offset on unit conversion).
    #[serde(
        rename = "@relativeQuantity",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub relative_quantity: Option<bool>,
    /// Minimum.
    #[serde(rename = "@min", default, skip_serializing_if = "Option::is_none")]
    pub min: Option<f64>,
    /// Maximum.
    #[serde(rename = "@max", default, skip_serializing_if = "Option::is_none")]
    pub max: Option<f64>,
    /// Nominal value (scaling).
    #[serde(rename = "@nominal", default, skip_serializing_if = "Option::is_none")]
    pub nominal: Option<f64>,
    /// Unbounded (for states).
    #[serde(
        rename = "@unbounded",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub unbounded: Option<bool>,
}

/// Attributes of Integer simple types.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct IntegerAttributes {
    /// Quantity.
    #[serde(rename = "@quantity", default, skip_serializing_if = "Option::is_none")]
    pub quantity: Option<String>,
    /// Minimum.
    #[serde(rename = "@min", default, skip_serializing_if = "Option::is_none")]
    pub min: Option<i32>,
    /// Maximum.
    #[serde(rename = "@max", default, skip_serializing_if = "Option::is_none")]
    pub max: Option<i32>,
}

/// Enumeration simple type.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct EnumerationType {
    /// Quantity.
    #[serde(rename = "@quantity", default, skip_serializing_if = "Option::is_none")]
    pub quantity: Option<String>,
    /// Items.
    #[serde(rename = "Item", default)]
    pub items: Vec<EnumerationItem>,
}

/// One enumeration `Item`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct EnumerationItem {
    /// Name.
    #[serde(rename = "@name")]
    pub name: String,
    /// Value.
    #[serde(rename = "@value")]
    pub value: i32,
    /// Description.
    #[serde(
        rename = "@description",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub description: Option<String>,
}

/// `LogCategories`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct LogCategories {
    /// Categories.
    #[serde(rename = "Category", default)]
    pub categories: Vec<Category>,
}

/// One log `Category`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Category {
    /// Name (e.g. `logStatusError`).
    #[serde(rename = "@name")]
    pub name: String,
    /// Description.
    #[serde(
        rename = "@description",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub description: Option<String>,
}

/// `DefaultExperiment`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct DefaultExperiment {
    /// Start time (s).
    #[serde(
        rename = "@startTime",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub start_time: Option<f64>,
    /// Stop time (s).
    #[serde(rename = "@stopTime", default, skip_serializing_if = "Option::is_none")]
    pub stop_time: Option<f64>,
    /// Relative tolerance.
    #[serde(
        rename = "@tolerance",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub tolerance: Option<f64>,
    /// Communication step size (s).
    #[serde(rename = "@stepSize", default, skip_serializing_if = "Option::is_none")]
    pub step_size: Option<f64>,
}

/// `VendorAnnotations`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct VendorAnnotations {
    /// One `Tool` per vendor.
    #[serde(rename = "Tool", default)]
    pub tools: Vec<Tool>,
}

/// One `Tool` of `VendorAnnotations`. Only `proper`'s content is parsed; other tools'
/// content is skipped on reading (and so not written back).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Tool {
    /// Tool name.
    #[serde(rename = "@name")]
    pub name: String,
    /// `proper`'s energy annotation (the schema allows one child element per Tool).
    #[serde(rename = "Energy", default, skip_serializing_if = "Option::is_none")]
    pub energy: Option<EnergyAnnotation>,
}

/// `ModelVariables`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct ModelVariables {
    /// Variables in file order; ModelStructure indices are 1-based into this list.
    #[serde(rename = "ScalarVariable", default)]
    pub variables: Vec<ScalarVariable>,
}

/// `causality`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "camelCase")]
pub enum Causality {
    /// Independent parameter.
    Parameter,
    /// Computed parameter.
    CalculatedParameter,
    /// Input.
    Input,
    /// Output.
    Output,
    /// Local (default).
    Local,
    /// Independent variable (time).
    Independent,
}

/// `variability`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "camelCase")]
pub enum Variability {
    /// Never changes.
    Constant,
    /// Fixed after initialization.
    Fixed,
    /// Changeable between steps (tunable parameter).
    Tunable,
    /// Changes at events only.
    Discrete,
    /// Changes continuously (default).
    Continuous,
}

/// `initial`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "camelCase")]
pub enum Initial {
    /// Start value is the initial value.
    Exact,
    /// Start value is a guess.
    Approx,
    /// Computed at initialization; no start value.
    Calculated,
}

/// `ScalarVariable`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ScalarVariable {
    /// Unique name.
    #[serde(rename = "@name")]
    pub name: String,
    /// Value reference (unique per base type).
    #[serde(rename = "@valueReference")]
    pub value_reference: u32,
    /// Description.
    #[serde(
        rename = "@description",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub description: Option<String>,
    /// Causality (default `local`).
    #[serde(
        rename = "@causality",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub causality: Option<Causality>,
    /// Variability (default `continuous`).
    #[serde(
        rename = "@variability",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub variability: Option<Variability>,
    /// Initial (default depends on causality and variability).
    #[serde(rename = "@initial", default, skip_serializing_if = "Option::is_none")]
    pub initial: Option<Initial>,
    /// May be set several times at one time instant.
    #[serde(
        rename = "@canHandleMultipleSetPerTimeInstant",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub can_handle_multiple_set_per_time_instant: Option<bool>,
    /// The typed element.
    #[serde(rename = "$value")]
    pub kind: VariableKind,
}

/// The typed child of a `ScalarVariable`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum VariableKind {
    /// Real.
    Real(RealVariable),
    /// Integer.
    Integer(IntegerVariable),
    /// Boolean.
    Boolean(BooleanVariable),
    /// String.
    String(StringVariable),
    /// Enumeration.
    Enumeration(EnumerationVariable),
}

/// `Real` child of a `ScalarVariable`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct RealVariable {
    /// Declared type name.
    #[serde(
        rename = "@declaredType",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub declared_type: Option<String>,
    /// Quantity, unit, limits.
    #[serde(flatten)]
    pub attributes: RealAttributes,
    /// Start value.
    #[serde(rename = "@start", default, skip_serializing_if = "Option::is_none")]
    pub start: Option<f64>,
    /// 1-based index of the state this is the derivative of.
    #[serde(
        rename = "@derivative",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub derivative: Option<u32>,
    /// Can be reinitialized at an event.
    #[serde(rename = "@reinit", default, skip_serializing_if = "Option::is_none")]
    pub reinit: Option<bool>,
}

/// `Integer` child of a `ScalarVariable`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct IntegerVariable {
    /// Declared type name.
    #[serde(
        rename = "@declaredType",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub declared_type: Option<String>,
    /// Quantity.
    #[serde(rename = "@quantity", default, skip_serializing_if = "Option::is_none")]
    pub quantity: Option<String>,
    /// Minimum.
    #[serde(rename = "@min", default, skip_serializing_if = "Option::is_none")]
    pub min: Option<i32>,
    /// Maximum.
    #[serde(rename = "@max", default, skip_serializing_if = "Option::is_none")]
    pub max: Option<i32>,
    /// Start value.
    #[serde(rename = "@start", default, skip_serializing_if = "Option::is_none")]
    pub start: Option<i32>,
}

/// `Boolean` child of a `ScalarVariable`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct BooleanVariable {
    /// Declared type name.
    #[serde(
        rename = "@declaredType",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub declared_type: Option<String>,
    /// Start value.
    #[serde(rename = "@start", default, skip_serializing_if = "Option::is_none")]
    pub start: Option<bool>,
}

/// `String` child of a `ScalarVariable`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct StringVariable {
    /// Declared type name.
    #[serde(
        rename = "@declaredType",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub declared_type: Option<String>,
    /// Start value.
    #[serde(rename = "@start", default, skip_serializing_if = "Option::is_none")]
    pub start: Option<String>,
}

/// `Enumeration` child of a `ScalarVariable`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct EnumerationVariable {
    /// Declared type name (required for enumerations).
    #[serde(rename = "@declaredType")]
    pub declared_type: String,
    /// Quantity.
    #[serde(rename = "@quantity", default, skip_serializing_if = "Option::is_none")]
    pub quantity: Option<String>,
    /// Minimum.
    #[serde(rename = "@min", default, skip_serializing_if = "Option::is_none")]
    pub min: Option<i32>,
    /// Maximum.
    #[serde(rename = "@max", default, skip_serializing_if = "Option::is_none")]
    pub max: Option<i32>,
    /// Start value.
    #[serde(rename = "@start", default, skip_serializing_if = "Option::is_none")]
    pub start: Option<i32>,
}

/// `ModelStructure`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct ModelStructure {
    /// Every variable with causality `output`.
    #[serde(rename = "Outputs", default, skip_serializing_if = "Option::is_none")]
    pub outputs: Option<UnknownList>,
    /// Continuous-state derivatives.
    #[serde(
        rename = "Derivatives",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub derivatives: Option<UnknownList>,
    /// Unknowns at initialization.
    #[serde(
        rename = "InitialUnknowns",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub initial_unknowns: Option<UnknownList>,
}

/// A list of `Unknown` elements.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct UnknownList {
    /// Unknowns.
    #[serde(rename = "Unknown", default)]
    pub unknowns: Vec<Unknown>,
}

/// One `Unknown`: 1-based variable index, and what it depends on.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Unknown {
    /// 1-based index into `ModelVariables`.
    #[serde(rename = "@index")]
    pub index: u32,
    /// Space-separated 1-based indices; `None` = depends on everything.
    #[serde(
        rename = "@dependencies",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub dependencies: Option<String>,
    /// Space-separated kinds (`dependent`, `constant`, `fixed`, `tunable`, `discrete`).
    #[serde(
        rename = "@dependenciesKind",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub dependencies_kind: Option<String>,
}
