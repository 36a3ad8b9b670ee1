//! A system file written as an SSP 1.0 package: every unit a component with its FMU in
//! `resources/`, every table a TableSource component playing its CSV (made by the
//! caller's [`TableFmuMaker`]), connectors with their types and units (`ssc:Unit` with
//! SI base exponents), connections (a scale or offset as `ssc:LinearTransformation`; a
//! bond as its two connections, flow one way and effort the other), each unit's
//! parameter and start values as a parameter set (`resources/<unit>.ssv`), the default
//! experiment, and what SSP has no words for in `proper`'s annotations
//! ([`crate::annotation`]). The bytes depend on the system alone (sorted entries, fixed
//! timestamps, no dates in the XML).

use std::collections::{BTreeMap, BTreeSet};
use std::io::{Read, Write};
use std::path::Path;

use model_description::{Causality, ModelDescription, PortInput, ScalarVariable, VariableKind};
use percent_encoding::{AsciiSet, NON_ALPHANUMERIC, utf8_percent_encode};

use crate::annotation::{
    BondMember, Carries, ProperExperiment, ProperSystem, ProperTable, ProperUnit,
};
use crate::ssd::{
    self, Binding, Component, Connection, Connector, ConnectorType, DefaultExperiment, Kind,
    Parameter, ParameterSet, ParameterValue, Ssd, System, UnitDefinition,
};
use crate::{SSD_FILE, SspError};
use orchestrator::spec::{
    BondSideSpec, BondSpec, Isolation, PortInputSpec, SystemSpec, TableSpec, TomlValue,
};

/// Makes the FMU (its `.fmu` bytes) that plays one table of the system: the `[[tables]]`
/// entry and its CSV file's path. `proper` makes TableSource FMUs (`models/table-source`).
pub type TableFmuMaker<'a> = dyn Fn(&TableSpec, &Path) -> Result<Vec<u8>, String> + 'a;

/// Characters of a component name written as they are in a `resources/` URI.
const URI_NAME: &AsciiSet = &NON_ALPHANUMERIC.remove(b'-').remove(b'_').remove(b'.');

/// The `resources/` file of a component or parameter set (percent-encoded in URIs).
pub(super) fn resource_uri(name: &str, extension: &str) -> String {
    format!(
        "resources/{}.{extension}",
        utf8_percent_encode(name, URI_NAME)
    )
}

/// A unit or table with its FMU's description.
pub(super) struct Part<'a> {
    pub name: &'a str,
    pub description: ModelDescription,
}

/// Finds `Element.variable` among the parts.
pub(super) fn find<'p, 'a>(
    parts: &'p [Part<'a>],
    full: &str,
    what: &str,
) -> Result<(usize, &'p ScalarVariable), String> {
    let (element, var) = full
        .split_once('.')
        .ok_or_else(|| format!("{what}: '{full}' is not of the form Unit.variable"))?;
    let i = parts
        .iter()
        .position(|p| p.name == element)
        .ok_or_else(|| {
            format!(
                "{what}: no unit or table '{element}'{}",
                orchestrator::names::did_you_mean(&orchestrator::names::nearest(
                    element,
                    parts.iter().map(|p| p.name)
                ))
            )
        })?;
    let v = parts[i].description.variable(var).ok_or_else(|| {
        format!(
            "{what}: '{element}' has no variable '{var}'{}",
            orchestrator::names::did_you_mean(&orchestrator::names::nearest(
                var,
                parts[i]
                    .description
                    .model_variables
                    .variables
                    .iter()
                    .map(|v| v.name.as_str())
            ))
        )
    })?;
    Ok((i, v))
}

/// One side of a bond: unit, effort and flow variable, which of the two it takes in.
struct Side {
    part: usize,
    effort: String,
    flow: String,
    input: PortInput,
}

fn side(parts: &[Part], s: &BondSideSpec, what: &str) -> Result<Side, String> {
    match s {
        BondSideSpec::Port(full) => {
            let (unit, port) = full
                .split_once('.')
                .ok_or_else(|| format!("{what}: '{full}' is not of the form Unit.port"))?;
            let part = parts
                .iter()
                .position(|p| p.name == unit)
                .ok_or_else(|| format!("{what}: no unit '{unit}'"))?;
            let p = parts[part]
                .description
                .energy()
                .and_then(|e| e.ports.iter().find(|p| p.name == port))
                .ok_or_else(|| format!("{what}: unit '{unit}' has no power port '{port}'"))?;
            Ok(Side {
                part,
                effort: p.effort.clone(),
                flow: p.flow.clone(),
                input: p.input,
            })
        }
        BondSideSpec::Explicit(x) => {
            let part = parts
                .iter()
                .position(|p| p.name == x.unit)
                .ok_or_else(|| format!("{what}: no unit '{}'", x.unit))?;
            Ok(Side {
                part,
                effort: x.effort.clone(),
                flow: x.flow.clone(),
                input: match x.input {
                    PortInputSpec::Effort => PortInput::Effort,
                    PortInputSpec::Flow => PortInput::Flow,
                },
            })
        }
    }
}

/// A signal from `(part, variable)` to `(part, variable)`.
pub(super) type Wire = ((usize, String), (usize, String));

/// The two connections a bond stands for (docs/system-file.md, `[[bonds]]`): the flow
/// from the side that takes the effort in to the other side, and the effort back.
pub(super) fn bond_wires(parts: &[Part], b: &BondSpec) -> Result<[(Carries, Wire); 2], String> {
    let what = format!("bond '{}'", b.name);
    let (a, z) = (side(parts, &b.a, &what)?, side(parts, &b.b, &what)?);
    let (supplier, receiver) = match (a.input, z.input) {
        (PortInput::Effort, PortInput::Flow) => (a, z),
        (PortInput::Flow, PortInput::Effort) => (z, a),
        _ => {
            return Err(format!(
                "{what}: exactly one side must supply the flow (take the effort as input)"
            ));
        }
    };
    Ok([
        (
            Carries::Flow,
            (
                (supplier.part, supplier.flow.clone()),
                (receiver.part, receiver.flow.clone()),
            ),
        ),
        (
            Carries::Effort,
            (
                (receiver.part, receiver.effort),
                (supplier.part, supplier.effort),
            ),
        ),
    ])
}

/// The connector kind of a variable's causality (section 5.3.2, `kind`), if it can be one.
pub(super) fn kind_of(v: &ScalarVariable) -> Option<Kind> {
    match v.causality() {
        Causality::Input => Some(Kind::Input),
        Causality::Output => Some(Kind::Output),
        Causality::Parameter => Some(Kind::Parameter),
        Causality::CalculatedParameter => Some(Kind::CalculatedParameter),
        _ => None,
    }
}

fn connector_type(
    md: &ModelDescription,
    v: &ScalarVariable,
    units: &BTreeMap<String, UnitDefinition>,
) -> ConnectorType {
    match &v.kind {
        VariableKind::Real(_) => ConnectorType::Real(
            md.real_unit(&v.name)
                .filter(|u| units.contains_key(*u))
                .map(str::to_string),
        ),
        VariableKind::Integer(_) => ConnectorType::Integer,
        VariableKind::Boolean(_) => ConnectorType::Boolean,
        VariableKind::String(_) => ConnectorType::String,
        VariableKind::Enumeration(_) => ConnectorType::Enumeration,
    }
}

fn parameter_value(
    unit: &str,
    md: &ModelDescription,
    name: &str,
    value: &TomlValue,
) -> Result<ParameterValue, String> {
    let what = format!("unit '{unit}': value for '{name}'");
    let v = md.variable(name).ok_or_else(|| {
        format!(
            "{what}: the FMU has no variable '{name}'{}",
            orchestrator::names::did_you_mean(&orchestrator::names::nearest(
                name,
                md.model_variables.variables.iter().map(|v| v.name.as_str())
            ))
        )
    })?;
    Ok(match (&v.kind, value) {
        (VariableKind::Real(_), TomlValue::Real(x)) => ParameterValue::Real(*x, None),
        (VariableKind::Real(_), TomlValue::Integer(i)) => ParameterValue::Real(*i as f64, None),
        (VariableKind::Integer(_) | VariableKind::Enumeration(_), TomlValue::Integer(i)) => {
            ParameterValue::Integer(
                i32::try_from(*i)
                    .map_err(|_| format!("{what}: {i} does not fit an FMI Integer (32 bits)"))?,
            )
        }
        (VariableKind::Boolean(_), TomlValue::Boolean(b)) => ParameterValue::Boolean(*b),
        (VariableKind::String(_), TomlValue::String(s)) => ParameterValue::String(s.clone()),
        (kind, value) => {
            let ty = match kind {
                VariableKind::Real(_) => "Real",
                VariableKind::Integer(_) => "Integer",
                VariableKind::Boolean(_) => "Boolean",
                VariableKind::String(_) => "String",
                VariableKind::Enumeration(_) => "Enumeration",
            };
            return Err(format!("{what}: {value:?} does not fit the {ty} variable"));
        }
    })
}

/// Packs a folder (an extracted FMU) as an `.fmu`, deterministically.
fn zip_folder(dir: &Path) -> Result<Vec<u8>, String> {
    let mut files = BTreeMap::new();
    let mut pending = vec![dir.to_path_buf()];
    while let Some(d) = pending.pop() {
        for entry in std::fs::read_dir(&d).map_err(|e| format!("{}: {e}", d.display()))? {
            let path = entry.map_err(|e| format!("{}: {e}", d.display()))?.path();
            if path.is_dir() {
                pending.push(path);
            } else {
                let name = path
                    .strip_prefix(dir)
                    .expect("below dir")
                    .to_string_lossy()
                    .replace('\\', "/");
                let bytes = std::fs::read(&path).map_err(|e| format!("{}: {e}", path.display()))?;
                files.insert(name, bytes);
            }
        }
    }
    zip_entries(&files).map_err(|e| format!("{}: {e}", dir.display()))
}

/// A zip of `entries` (sorted by name, fixed timestamps; `.fmu` entries, already
/// compressed, stored as they are).
pub(super) fn zip_entries(entries: &BTreeMap<String, Vec<u8>>) -> Result<Vec<u8>, String> {
    let mut out = std::io::Cursor::new(Vec::new());
    {
        let mut zip = zip::ZipWriter::new(&mut out);
        let options = zip::write::SimpleFileOptions::default()
            .last_modified_time(zip::DateTime::default())
            .unix_permissions(0o644);
        for (name, bytes) in entries {
            let method = if name.ends_with(".fmu") {
                zip::CompressionMethod::Stored
            } else {
                zip::CompressionMethod::Deflated
            };
            let mode = if name.ends_with(".so") { 0o755 } else { 0o644 };
            zip.start_file(
                name.as_str(),
                options.compression_method(method).unix_permissions(mode),
            )
            .map_err(|e| e.to_string())?;
            zip.write_all(bytes).map_err(|e| e.to_string())?;
        }
        zip.finish().map_err(|e| e.to_string())?;
    }
    Ok(out.into_inner())
}

/// The model description inside `.fmu` bytes.
fn description_in(bytes: &[u8]) -> Result<ModelDescription, String> {
    let mut zip = zip::ZipArchive::new(std::io::Cursor::new(bytes)).map_err(|e| e.to_string())?;
    let mut entry = zip
        .by_name("modelDescription.xml")
        .map_err(|_| "no modelDescription.xml".to_string())?;
    let mut xml = String::new();
    entry.read_to_string(&mut xml).map_err(|e| e.to_string())?;
    ModelDescription::from_xml(&xml).map_err(|e| format!("modelDescription.xml:{e}"))
}

/// The system `spec` (relative paths from `base_dir`) as the bytes of an `.ssp` called
/// `name`; its tables' FMUs come from `tables`.
pub fn export(
    spec: &SystemSpec,
    base_dir: &Path,
    name: &str,
    tables: &TableFmuMaker,
) -> Result<Vec<u8>, SspError> {
    let bad = SspError::Invalid;
    let mut entries: BTreeMap<String, Vec<u8>> = BTreeMap::new();
    let mut parts = Vec::new();
    for u in &spec.units {
        let path = base_dir.join(&u.fmu);
        let description = fmu_import::read_model_description(&path)
            .map_err(|e| bad(format!("unit '{}': {e}", u.name)))?;
        let bytes = if path.is_dir() {
            zip_folder(&path)
        } else {
            std::fs::read(&path).map_err(|e| format!("{}: {e}", path.display()))
        }
        .map_err(|e| bad(format!("unit '{}': {e}", u.name)))?;
        entries.insert(resource_uri_path(&u.name, "fmu"), bytes);
        parts.push(Part {
            name: &u.name,
            description,
        });
    }
    for t in &spec.tables {
        let csv = base_dir.join(&t.file);
        let bytes = tables(t, &csv).map_err(|e| bad(format!("table '{}': {e}", t.name)))?;
        let description =
            description_in(&bytes).map_err(|e| bad(format!("table '{}': its FMU: {e}", t.name)))?;
        entries.insert(resource_uri_path(&t.name, "fmu"), bytes);
        parts.push(Part {
            name: &t.name,
            description,
        });
    }

    // Connections: the signal ones, then each bond's two.
    let mut connections = Vec::new();
    let mut used: BTreeSet<(usize, String)> = BTreeSet::new();
    let mut connect = |from: (usize, String),
                       to: (usize, String),
                       transformation: Option<(f64, f64)>,
                       bond: Option<BondMember>| {
        connections.push(Connection {
            start_element: parts[from.0].name.to_string(),
            start_connector: from.1.clone(),
            end_element: parts[to.0].name.to_string(),
            end_connector: to.1.clone(),
            transformation,
            // proper's scale is the whole conversion (no unit conversion on top).
            suppress_unit_conversion: transformation.is_some(),
            bond,
            offset: 0,
        });
        used.insert(from);
        used.insert(to);
    };
    for c in &spec.connections {
        let transformation = (c.scale.is_some() || c.offset.is_some())
            .then(|| (c.scale.unwrap_or(1.0), c.offset.unwrap_or(0.0)));
        for to in c.to.items() {
            let what = format!("connection {} -> {to}", c.from);
            let (s, sv) = find(&parts, &c.from, &what).map_err(bad)?;
            let (d, dv) = find(&parts, to, &what).map_err(bad)?;
            connect(
                (s, sv.name.clone()),
                (d, dv.name.clone()),
                transformation,
                None,
            );
        }
    }
    for b in &spec.bonds {
        for (carries, (from, to)) in bond_wires(&parts, b).map_err(bad)? {
            connect(
                from,
                to,
                None,
                Some(BondMember {
                    bond: b.name.clone(),
                    carries,
                }),
            );
        }
    }
    for o in &spec.outputs_of_interest.variables {
        let (p, v) = find(&parts, o, "outputs_of_interest").map_err(bad)?;
        if v.causality() == Causality::Output {
            used.insert((p, v.name.clone()));
        }
    }

    // Units: every definition a connector refers to, from the FMUs' UnitDefinitions.
    let mut units: BTreeMap<String, UnitDefinition> = BTreeMap::new();
    for p in &parts {
        for u in p.description.unit_definitions.iter().flat_map(|d| &d.units) {
            if let Some(def) = UnitDefinition::from_fmi(u) {
                units.entry(u.name.clone()).or_insert(def);
            }
        }
    }
    let mut referenced = BTreeSet::new();

    let mut components = Vec::new();
    for (i, p) in parts.iter().enumerate() {
        let md = &p.description;
        let mut connectors = Vec::new();
        for v in &md.model_variables.variables {
            if !used.contains(&(i, v.name.clone())) {
                continue;
            }
            let kind = kind_of(v).ok_or_else(|| {
                bad(format!(
                    "{}.{} is connected but is a {:?} variable (a connector is an input, output or parameter)",
                    p.name,
                    v.name,
                    v.causality()
                ))
            })?;
            let ty = connector_type(md, v, &units);
            if let ConnectorType::Real(Some(u)) = &ty {
                referenced.insert(u.clone());
            }
            connectors.push(Connector {
                name: v.name.clone(),
                kind,
                ty: Some(ty),
                offset: 0,
            });
        }
        components.push(Component {
            name: p.name.to_string(),
            source: resource_uri(p.name, "fmu"),
            connectors,
            bindings: Vec::new(),
            offset: 0,
        });
    }
    units.retain(|name, _| referenced.contains(name));

    // Parameter and start values: one parameter set per unit.
    let mut proper_units = Vec::new();
    for (i, u) in spec.units.iter().enumerate() {
        let md = &parts[i].description;
        let mut values: BTreeMap<&str, &TomlValue> = BTreeMap::new();
        for (k, v) in u.parameters.iter().chain(&u.start) {
            values.insert(k, v);
        }
        if !values.is_empty() {
            let parameters = values
                .iter()
                .map(|(k, v)| {
                    Ok(Parameter {
                        name: k.to_string(),
                        value: parameter_value(&u.name, md, k, v)?,
                        at: String::new(),
                    })
                })
                .collect::<Result<Vec<_>, String>>()
                .map_err(bad)?;
            let set = ParameterSet {
                name: u.name.clone(),
                parameters,
                units: Vec::new(),
            };
            entries.insert(
                resource_uri_path(&u.name, "ssv"),
                ssd::write_ssv(&set).into_bytes(),
            );
            components[i].bindings.push(Binding {
                source: Some(resource_uri(&u.name, "ssv")),
                source_in_component: false,
                prefix: String::new(),
                values: None,
                offset: 0,
            });
        }
        let start: Vec<String> = u.start.keys().cloned().collect();
        if u.step_multiple != 1
            || u.isolation != Isolation::None
            || u.step_timeout.is_some()
            || !start.is_empty()
        {
            proper_units.push(ProperUnit {
                name: u.name.clone(),
                step_multiple: u.step_multiple,
                isolation: u.isolation,
                step_timeout: u.step_timeout,
                start,
            });
        }
    }

    let ex = &spec.experiment;
    let ssd = Ssd {
        name: name.to_string(),
        version: "1.0".into(),
        generation_tool: Some(concat!("proper ", env!("CARGO_PKG_VERSION")).into()),
        system: System {
            name: name.to_string(),
            components,
            connections,
            bindings: Vec::new(),
            proper: Some(ProperSystem {
                units: proper_units,
                tables: spec
                    .tables
                    .iter()
                    .map(|t| ProperTable {
                        name: t.name.clone(),
                        file: t
                            .file
                            .file_name()
                            .map_or_else(|| t.name.clone(), |f| f.to_string_lossy().into_owned()),
                        interpolation: t.interpolation,
                    })
                    .collect(),
                bonds: spec.bonds.clone(),
                record: spec.record.clone(),
                outputs_of_interest: spec.outputs_of_interest.variables.clone(),
                elements: spec.elements.clone(),
                display_units: spec.display_units.clone(),
            }),
        },
        units: units.into_values().collect(),
        default_experiment: Some(DefaultExperiment {
            start_time: Some(ex.start_time),
            stop_time: Some(ex.stop_time),
            proper: Some(ProperExperiment {
                step: ex.step,
                algorithm: ex.algorithm,
                threads: ex.threads,
                order: ex.order.clone(),
                output_interval: ex.output_interval,
                tolerance: ex.tolerance,
                variable_step: ex.variable_step.clone(),
            }),
        }),
    };
    entries.insert(SSD_FILE.into(), ssd::write_ssd(&ssd).into_bytes());
    zip_entries(&entries).map_err(SspError::Write)
}

/// The archive entry of a resource (the URI without percent-encoding).
fn resource_uri_path(name: &str, extension: &str) -> String {
    format!("resources/{name}.{extension}")
}
