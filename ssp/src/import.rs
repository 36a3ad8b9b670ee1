//! An SSP 1.0 package (or an unpacked folder, or one `.ssd` file) read into a system
//! folder that every verb runs like any other: `system.toml`, the FMUs and the tables'
//! CSV files. Everything the system means is checked against the components' FMUs
//! first, and what does not fit is an error naming the SSP element, its file, line and
//! column: a component whose FMU is missing, a connector the FMU does not have (or of
//! another kind, type or unit), a connection to a connector its component does not
//! declare, a parameter for a variable the FMU does not have, units that cannot be
//! converted. `proper`'s own annotations restore bonds, tables and settings; without
//! them (an SSP from another tool) the components and connections are the system.

use std::collections::BTreeMap;
use std::io::Read;
use std::path::{Component as PathPart, Path, PathBuf};

use model_description::{Causality, ModelDescription, ScalarVariable, VariableKind};
use tempfile::TempDir;

use crate::annotation::{Carries, ProperSystem};
use crate::export::{Part, bond_wires, kind_of};
use crate::ssd::{
    self, Binding, Component, Connection, ConnectorType, Doc, Kind, ParameterValue, Ssd,
    UnitDefinition,
};
use crate::{SSD_FILE, SspError};
use orchestrator::spec::{
    ConnectionSpec, ExperimentSpec, OneOrMany, SystemSpec, TableSpec, TomlValue, UnitSpec,
};

/// The system file an import writes into its folder.
pub const SYSTEM_FILE: &str = "system.toml";

/// How that file starts.
const IMPORT_HEADER: &str = "# Imported by proper from";

/// An SSP read into a system folder.
#[derive(Debug)]
pub struct Imported {
    /// `system.toml` in the folder.
    pub system_file: PathBuf,
    /// What it says.
    pub spec: SystemSpec,
    /// The folder when it is temporary (removed on drop).
    _temp: Option<TempDir>,
}

impl Imported {
    /// The folder (relative paths of the system file are taken from it).
    pub fn dir(&self) -> &Path {
        self.system_file.parent().expect("a file in a folder")
    }
}

/// Where the SSD and the files it refers to are.
enum Source {
    /// An `.ssp` extracted into this (temporary) folder.
    Extracted(TempDir),
    /// An unpacked SSP folder (or the folder of a `.ssd` file) of the user's.
    Folder,
}

fn bad(message: impl Into<String>) -> SspError {
    SspError::Invalid(message.into())
}

/// Reads the SSP at `source` (an `.ssp` archive, an unpacked folder holding
/// `SystemStructure.ssd`, or an `.ssd` file) and writes the system folder: into `into`
/// (replaced if it exists; created in its parent folder first, so a failure leaves it as
/// it was), or a temporary folder removed when the result drops. Nothing is written
/// when the SSP is refused.
pub fn import(source: &Path, into: Option<&Path>) -> Result<Imported, SspError> {
    let scratch_root = match into.and_then(Path::parent) {
        Some(p) if !p.as_os_str().is_empty() => {
            std::fs::create_dir_all(p)
                .map_err(|e| SspError::Write(format!("cannot create {}: {e}", p.display())))?;
            p.to_path_buf()
        }
        Some(_) => PathBuf::from("."),
        None => std::env::temp_dir(),
    };
    let (src, ssd_path, label) = open(source, &scratch_root)?;
    let text = std::fs::read(&ssd_path).map_err(|e| bad(format!("cannot read {label}: {e}")))?;
    let text = String::from_utf8(text)
        .map_err(|e| bad(format!("{label}: not UTF-8 text ({})", e.utf8_error())))?;
    let ssd = ssd::read_ssd(&text, &label)?;
    let doc = Doc {
        text: &text,
        file: label.clone(),
    };
    // The folder the system file goes to: the extraction itself, or a new one beside the
    // user's folder, which is never written to.
    let (work, temp) = match src {
        Source::Extracted(t) => (t.path().to_path_buf(), t),
        Source::Folder => {
            // Named as fmu-import names its extractions, so that a later run removes
            // it if this process is killed before it can.
            let t = tempfile::Builder::new()
                .prefix(&format!("proper-fmu-{}-", std::process::id()))
                .tempdir_in(&scratch_root)
                .map_err(|e| SspError::Write(format!("{}: {e}", scratch_root.display())))?;
            (t.path().to_path_buf(), t)
        }
    };
    let root = ssd_path.parent().expect("a file in a folder").to_path_buf();
    let relative = work == root;
    let spec = system_of(&ssd, &doc, &root, &work, relative)?;
    let toml = spec.to_toml_string().map_err(SspError::Write)?;
    let header = format!(
        "{IMPORT_HEADER} {} (SSP 1.0): {}.\n# Format: docs/system-file.md.\n\n",
        source.display(),
        if relative {
            "the FMUs are in resources/, the tables in tables/"
        } else {
            "the FMUs are those of the SSP folder, the tables in tables/"
        }
    );
    orchestrator::output_dir::write_bytes(&work.join(SYSTEM_FILE), (header + &toml).as_bytes())
        .map_err(|e| SspError::Write(e.to_string()))?;
    match into {
        None => Ok(Imported {
            system_file: work.join(SYSTEM_FILE),
            spec,
            _temp: Some(temp),
        }),
        Some(dir) => {
            // Only an earlier import is replaced, never a folder of the user's.
            let earlier = std::fs::read_to_string(dir.join(SYSTEM_FILE))
                .is_ok_and(|t| t.starts_with(IMPORT_HEADER));
            if dir.exists() && !earlier {
                return Err(SspError::Refused(format!(
                    "{} exists and is not an SSP imported by proper (its {SYSTEM_FILE} does not start with \"{IMPORT_HEADER}\"); move it away",
                    dir.display()
                )));
            }
            let kept = temp.keep();
            if dir.exists() {
                std::fs::remove_dir_all(dir).map_err(|e| {
                    let _ = std::fs::remove_dir_all(&kept);
                    SspError::Write(format!("cannot replace {}: {e}", dir.display()))
                })?;
            }
            std::fs::rename(&kept, dir).map_err(|e| {
                let _ = std::fs::remove_dir_all(&kept);
                SspError::Write(format!("cannot create {}: {e}", dir.display()))
            })?;
            Ok(Imported {
                system_file: dir.join(SYSTEM_FILE),
                spec,
                _temp: None,
            })
        }
    }
}

/// The SSD's location: extracts an archive, finds the SSD of a folder.
fn open(source: &Path, scratch_root: &Path) -> Result<(Source, PathBuf, String), SspError> {
    let meta = std::fs::metadata(source)
        .map_err(|e| bad(format!("cannot read {}: {e}", source.display())))?;
    if meta.is_dir() {
        let ssd = source.join(SSD_FILE);
        if !ssd.is_file() {
            return Err(bad(format!(
                "{}: no {SSD_FILE} in this folder (an unpacked SSP has it at its root)",
                source.display()
            )));
        }
        return Ok((Source::Folder, ssd.clone(), ssd.display().to_string()));
    }
    if source.extension().is_some_and(|e| e == "ssd") {
        return Ok((
            Source::Folder,
            source.to_path_buf(),
            source.display().to_string(),
        ));
    }
    let options = fmu_import::OpenOptions::default().temp_root(scratch_root);
    let dir = fmu_import::extract_archive(source, &options).map_err(|e| match e {
        fmu_import::ImportError::NotAZip { detail, .. } => bad(format!(
            "{} is not an SSP: expected a zip archive holding {SSD_FILE} (or a folder, or an .ssd file): {detail}",
            source.display()
        )),
        fmu_import::ImportError::NoSpace { .. } => SspError::Write(e.to_string()),
        other => bad(other.to_string()),
    })?;
    let ssd = dir.path().join(SSD_FILE);
    if !ssd.is_file() {
        let mut entries: Vec<String> = std::fs::read_dir(dir.path())
            .map(|d| {
                d.flatten()
                    .map(|e| e.file_name().to_string_lossy().into_owned())
                    .collect()
            })
            .unwrap_or_default();
        entries.sort();
        return Err(bad(format!(
            "{}: no {SSD_FILE} at the root of the archive (found: {}); SSP 1.0 section 6 names the default system structure {SSD_FILE}",
            source.display(),
            if entries.is_empty() {
                "nothing".to_string()
            } else {
                entries.join(", ")
            }
        )));
    }
    let label = format!("{}: {SSD_FILE}", source.display());
    Ok((Source::Extracted(dir), ssd, label))
}

/// A relative URI of the SSD (`resources/Engine.fmu`) as a path below `root`; absolute
/// URIs, other schemes and `..` are refused (section 5.3.1: packaged sources are
/// relative URIs).
fn resolve(root: &Path, uri: &str) -> Result<PathBuf, String> {
    let decoded = percent_encoding::percent_decode_str(uri)
        .decode_utf8()
        .map_err(|_| format!("'{uri}' is not UTF-8 after percent-decoding"))?;
    let scheme = decoded
        .split_once(':')
        .is_some_and(|(s, _)| !s.contains('/') && !s.is_empty());
    let path = Path::new(decoded.as_ref());
    if scheme
        || path.is_absolute()
        || path
            .components()
            .any(|c| !matches!(c, PathPart::Normal(_) | PathPart::CurDir))
    {
        return Err(format!(
            "'{uri}' is not a relative path inside the SSP (proper reads sources packaged with the SSD, as `resources/<file>`)"
        ));
    }
    Ok(root.join(path))
}

/// What the import knows of one component.
struct Element<'s> {
    component: &'s Component,
    fmu: PathBuf,
    description: ModelDescription,
    table: bool,
}

fn at(doc: &Doc, offset: usize) -> String {
    doc.at(offset)
}

/// Conversion of a value in unit `from` into unit `to` (section 5.5: SI = factor * value
/// + offset), as (factor, offset); None when either is unknown or their dimensions differ.
fn conversion(from: &UnitDefinition, to: &UnitDefinition) -> Option<(f64, f64)> {
    (from.exponents == to.exponents).then(|| {
        (
            from.factor / to.factor,
            (from.offset - to.offset) / to.factor,
        )
    })
}

/// The definitions a unit name may have: the SSD's, the parameter set's, then the FMUs'.
struct Units<'a> {
    lists: Vec<&'a [UnitDefinition]>,
    fmu: Vec<UnitDefinition>,
}

impl Units<'_> {
    fn get(&self, name: &str) -> Option<&UnitDefinition> {
        self.lists
            .iter()
            .flat_map(|l| l.iter())
            .chain(&self.fmu)
            .find(|u| u.name == name)
    }

    fn convert(&self, from: &str, to: &str) -> Option<(f64, f64)> {
        conversion(self.get(from)?, self.get(to)?)
    }
}

fn system_of(
    ssd: &Ssd,
    doc: &Doc,
    root: &Path,
    work: &Path,
    relative: bool,
) -> Result<SystemSpec, SspError> {
    let proper = ssd.system.proper.clone().unwrap_or_default();
    let system = &ssd.system;
    let mut names = std::collections::HashSet::new();
    let mut elements: Vec<Element> = Vec::new();
    for c in &system.components {
        let here = at(doc, c.offset);
        if !names.insert(c.name.as_str()) {
            return Err(bad(format!(
                "{here}: component name '{}' is used twice (section 5.3.1: names are unique within the system)",
                c.name
            )));
        }
        let fmu = resolve(root, &c.source)
            .map_err(|e| bad(format!("{here}: component '{}': source {e}", c.name)))?;
        if !fmu.exists() {
            return Err(bad(format!(
                "{here}: component '{}': its FMU {} is not in the SSP",
                c.name, c.source
            )));
        }
        let description = fmu_import::read_model_description(&fmu)
            .map_err(|e| bad(format!("{here}: component '{}': {e}", c.name)))?;
        if description.co_simulation.is_none() {
            return Err(bad(format!(
                "{here}: component '{}': {} is not an FMU for Co-Simulation",
                c.name, c.source
            )));
        }
        elements.push(Element {
            component: c,
            fmu,
            description,
            table: proper.tables.iter().any(|t| t.name == c.name),
        });
    }
    let fmu_units: Vec<UnitDefinition> = elements
        .iter()
        .flat_map(|e| e.description.unit_definitions.iter().flat_map(|d| &d.units))
        .filter_map(UnitDefinition::from_fmi)
        .collect();
    let units = Units {
        lists: vec![&ssd.units],
        fmu: fmu_units,
    };
    for e in &elements {
        check_connectors(doc, e)?;
    }

    // Tables: their CSV out of the TableSource FMU, into tables/ of the work folder.
    let mut tables = Vec::new();
    for t in &proper.tables {
        let e = elements
            .iter()
            .find(|e| e.component.name == t.name)
            .ok_or_else(|| {
                bad(format!(
                    "{}: the proper annotation lists table '{}', but no component has that name",
                    doc.file, t.name
                ))
            })?;
        let here = at(doc, e.component.offset);
        if e.description.model_identifier() != Some("TableSource") {
            return Err(bad(format!(
                "{here}: component '{}' is a table in the proper annotation, but its FMU is {} (not a TableSource)",
                t.name, e.description.model_name
            )));
        }
        let csv = table_csv(&e.fmu).map_err(|m| bad(format!("{here}: table '{}': {m}", t.name)))?;
        let file_name = Path::new(&t.file).file_name().map_or_else(
            || format!("{}.csv", t.name),
            |f| f.to_string_lossy().into_owned(),
        );
        let relative_file = Path::new("tables").join(&t.name).join(file_name);
        let target = work.join(&relative_file);
        std::fs::create_dir_all(target.parent().expect("in tables/"))
            .and_then(|_| std::fs::write(&target, csv))
            .map_err(|e| SspError::Write(format!("{}: {e}", target.display())))?;
        tables.push(TableSpec {
            name: t.name.clone(),
            file: relative_file,
            interpolation: t.interpolation,
        });
    }

    let parts: Vec<Part> = elements
        .iter()
        .map(|e| Part {
            name: &e.component.name,
            description: e.description.clone(),
        })
        .collect();
    let connections = connections_of(doc, system.connections.as_slice(), &elements, &units)?;
    check_bonds(doc, &proper, &parts, &system.connections, &elements)?;

    // Units with their parameter values.
    let mut specs = Vec::new();
    let mut values: BTreeMap<&str, BTreeMap<String, TomlValue>> = BTreeMap::new();
    for e in elements.iter().filter(|e| !e.table) {
        for b in &e.component.bindings {
            bind(doc, root, b, &elements, Some(e), &units, &mut values)?;
        }
    }
    for b in &system.bindings {
        bind(doc, root, b, &elements, None, &units, &mut values)?;
    }
    for e in elements.iter().filter(|e| !e.table) {
        let name = &e.component.name;
        let settings = proper.units.iter().find(|u| &u.name == name);
        let mut parameters = values.remove(name.as_str()).unwrap_or_default();
        let mut start = BTreeMap::new();
        for s in settings.map(|u| u.start.as_slice()).unwrap_or(&[]) {
            if let Some(v) = parameters.remove(s) {
                start.insert(s.clone(), v);
            }
        }
        let fmu = if relative {
            e.fmu.strip_prefix(work).unwrap_or(&e.fmu).to_path_buf()
        } else {
            std::path::absolute(&e.fmu).unwrap_or_else(|_| e.fmu.clone())
        };
        specs.push(UnitSpec {
            name: name.clone(),
            fmu,
            step_multiple: settings.map_or(1, |u| u.step_multiple),
            parameters,
            start,
            isolation: settings.map(|u| u.isolation).unwrap_or_default(),
            step_timeout: settings.and_then(|u| u.step_timeout),
        });
    }
    for u in &proper.units {
        if !specs.iter().any(|s| s.name == u.name) {
            return Err(bad(format!(
                "{}: the proper annotation has settings for unit '{}', which is no component of the system",
                doc.file, u.name
            )));
        }
    }
    if let Some((component, _)) = values.into_iter().next() {
        return Err(bad(format!(
            "{}: parameter values for '{component}', which is a table (a TableSource has no parameters to bind)",
            doc.file
        )));
    }

    let defaults = ExperimentSpec::default();
    let de = ssd.default_experiment.clone().unwrap_or_default();
    let experiment = match de.proper {
        Some(x) => ExperimentSpec {
            start_time: de.start_time.unwrap_or(defaults.start_time),
            stop_time: de.stop_time.unwrap_or(defaults.stop_time),
            step: x.step,
            algorithm: x.algorithm,
            threads: x.threads,
            order: x.order,
            output_interval: x.output_interval,
            tolerance: x.tolerance,
            variable_step: x.variable_step,
        },
        None => ExperimentSpec {
            start_time: de.start_time.unwrap_or(defaults.start_time),
            stop_time: de.stop_time.unwrap_or(defaults.stop_time),
            ..defaults
        },
    };
    Ok(SystemSpec {
        experiment,
        units: specs,
        tables,
        connections,
        bonds: proper.bonds,
        record: proper.record,
        outputs_of_interest: orchestrator::spec::OutputsOfInterest {
            variables: proper.outputs_of_interest,
        },
        elements: proper.elements,
        display_units: proper.display_units,
    })
}

/// `resources/table.csv` of a TableSource FMU (archive or folder).
fn table_csv(fmu: &Path) -> Result<Vec<u8>, String> {
    const ENTRY: &str = "resources/table.csv";
    if fmu.is_dir() {
        return std::fs::read(fmu.join(ENTRY)).map_err(|e| format!("{ENTRY}: {e}"));
    }
    let file = std::fs::File::open(fmu).map_err(|e| e.to_string())?;
    let mut zip = zip::ZipArchive::new(file).map_err(|e| e.to_string())?;
    let entry = zip
        .by_name(ENTRY)
        .map_err(|_| format!("its FMU has no {ENTRY}"))?;
    let mut bytes = Vec::new();
    entry
        .take(tables::MAX_TABLE_BYTES + 1)
        .read_to_end(&mut bytes)
        .map_err(|e| format!("{ENTRY}: {e}"))?;
    if bytes.len() as u64 > tables::MAX_TABLE_BYTES {
        return Err(format!(
            "{ENTRY} is larger than the limit of {} bytes",
            tables::MAX_TABLE_BYTES
        ));
    }
    Ok(bytes)
}

fn type_name(v: &ScalarVariable) -> &'static str {
    match v.kind {
        VariableKind::Real(_) => "Real",
        VariableKind::Integer(_) => "Integer",
        VariableKind::Boolean(_) => "Boolean",
        VariableKind::String(_) => "String",
        VariableKind::Enumeration(_) => "Enumeration",
    }
}

fn nearest_variable(md: &ModelDescription, name: &str) -> String {
    orchestrator::names::did_you_mean(&orchestrator::names::nearest(
        name,
        md.model_variables.variables.iter().map(|v| v.name.as_str()),
    ))
}

/// Every connector names a variable of the FMU, of the same kind (causality), type and
/// unit (section 5.3.2).
fn check_connectors(doc: &Doc, e: &Element) -> Result<(), SspError> {
    let md = &e.description;
    for k in &e.component.connectors {
        let here = at(doc, k.offset);
        let what = format!(
            "{here}: connector '{}' of component '{}'",
            k.name, e.component.name
        );
        let v = md.variable(&k.name).ok_or_else(|| {
            bad(format!(
                "{what}: its FMU ({}) has no variable '{}'{}",
                e.component.source,
                k.name,
                nearest_variable(md, &k.name)
            ))
        })?;
        if k.kind == Kind::Inout {
            return Err(bad(format!(
                "{what}: kind \"inout\" is for signal dictionaries only (section 5.3.2)"
            )));
        }
        if kind_of(v) != Some(k.kind) {
            return Err(bad(format!(
                "{what}: kind \"{}\" but the variable's causality is {:?} (section 5.3.2: the kind must match the causality)",
                k.kind.as_str(),
                v.causality()
            )));
        }
        let fits = matches!(
            (&k.ty, &v.kind),
            (None, _)
                | (Some(ConnectorType::Real(_)), VariableKind::Real(_))
                | (Some(ConnectorType::Integer), VariableKind::Integer(_))
                | (Some(ConnectorType::Boolean), VariableKind::Boolean(_))
                | (Some(ConnectorType::String), VariableKind::String(_))
                | (
                    Some(ConnectorType::Enumeration),
                    VariableKind::Enumeration(_)
                )
        );
        if !fits {
            return Err(bad(format!(
                "{what}: its type is {:?} but the variable is {}",
                k.ty.as_ref().expect("typed"),
                type_name(v)
            )));
        }
        if let (Some(ConnectorType::Real(Some(unit))), Some(declared)) =
            (&k.ty, md.real_unit(&v.name))
            && unit != declared
        {
            return Err(bad(format!(
                "{what}: unit '{unit}' but the FMU declares '{declared}' for it"
            )));
        }
    }
    Ok(())
}

/// A connector's unit: its own, or its variable's.
fn unit_of(e: &Element, connector: &str) -> Option<String> {
    let k = e
        .component
        .connectors
        .iter()
        .find(|k| k.name == connector)?;
    match &k.ty {
        Some(ConnectorType::Real(Some(u))) => Some(u.clone()),
        _ => e.description.real_unit(connector).map(str::to_string),
    }
    .filter(|u| !u.is_empty())
}

/// The signal connections of the system (a bond's two are the bond's), with their
/// transformations and unit conversions as scale and offset.
fn connections_of(
    doc: &Doc,
    connections: &[Connection],
    elements: &[Element],
    units: &Units,
) -> Result<Vec<ConnectionSpec>, SspError> {
    let mut out: Vec<ConnectionSpec> = Vec::new();
    for c in connections {
        let here = at(doc, c.offset);
        let what = format!(
            "{here}: connection {}.{} -> {}.{}",
            c.start_element, c.start_connector, c.end_element, c.end_connector
        );
        let end = |element: &str, connector: &str| -> Result<(usize, Kind), SspError> {
            let i = elements
                .iter()
                .position(|e| e.component.name == element)
                .ok_or_else(|| {
                    bad(format!(
                        "{what}: the system has no element '{element}'{}",
                        orchestrator::names::did_you_mean(&orchestrator::names::nearest(
                            element,
                            elements.iter().map(|e| e.component.name.as_str())
                        ))
                    ))
                })?;
            let e = &elements[i];
            let k = e
                .component
                .connectors
                .iter()
                .find(|k| k.name == connector)
                .ok_or_else(|| {
                    let hint = if e.description.variable(connector).is_some() {
                        format!(
                            " (its FMU has a variable '{connector}': declare it as an <ssd:Connector>)"
                        )
                    } else {
                        orchestrator::names::did_you_mean(&orchestrator::names::nearest(
                            connector,
                            e.component.connectors.iter().map(|k| k.name.as_str()),
                        ))
                    };
                    bad(format!(
                        "{what}: component '{element}' declares no connector '{connector}'{hint}"
                    ))
                })?;
            Ok((i, k.kind))
        };
        let (s, sk) = end(&c.start_element, &c.start_connector)?;
        let (d, dk) = end(&c.end_element, &c.end_connector)?;
        // Start and end say nothing of the direction (section 5.3.4): the output drives.
        let (from, to) = match (sk, dk) {
            (Kind::Output, Kind::Input) => (
                (s, c.start_connector.as_str()),
                (d, c.end_connector.as_str()),
            ),
            (Kind::Input, Kind::Output) => (
                (d, c.end_connector.as_str()),
                (s, c.start_connector.as_str()),
            ),
            (Kind::CalculatedParameter | Kind::Parameter, _)
            | (_, Kind::CalculatedParameter | Kind::Parameter) => {
                return Err(bad(format!(
                    "{what}: parameter connections (calculatedParameter to parameter) are not supported"
                )));
            }
            _ => {
                return Err(bad(format!(
                    "{what}: joins a{} {} and a{} {}; a connection joins an output and an input",
                    if sk == Kind::Input { "n" } else { "" },
                    sk.as_str(),
                    if dk == Kind::Input { "n" } else { "" },
                    dk.as_str()
                )));
            }
        };
        if c.bond.is_some() {
            continue;
        }
        let (mut scale, mut offset) = match c.transformation {
            Some((f, o)) => (Some(f), (o != 0.0).then_some(o)),
            None => (None, None),
        };
        let (from_unit, to_unit) = (
            unit_of(&elements[from.0], from.1),
            unit_of(&elements[to.0], to.1),
        );
        if let (Some(fu), Some(tu)) = (&from_unit, &to_unit)
            && fu != tu
            && !c.suppress_unit_conversion
        {
            // The linear transformation acts on the source value, in its unit; the unit
            // conversion then takes it to the target's unit.
            let (a, b) = units.convert(fu, tu).ok_or_else(|| {
                bad(format!(
                    "{what}: the units differ ('{fu}' to '{tu}') and no ssc:Unit definitions of both with the same base units convert one into the other; define them in <ssd:Units>, or give an <ssc:LinearTransformation> with suppressUnitConversion=\"true\""
                ))
            })?;
            let (f, o) = c.transformation.unwrap_or((1.0, 0.0));
            scale = Some(a * f);
            offset = Some(a * o + b).filter(|x| *x != 0.0);
        } else if from_unit.is_some()
            && to_unit.is_some()
            && from_unit != to_unit
            && scale.is_none()
        {
            // suppressUnitConversion="true" between units that differ: the value passes
            // as it is (SSP 1.0 section 5.3.4), which the system file states as scale 1.
            scale = Some(1.0);
        }
        let from_name = format!("{}.{}", elements[from.0].component.name, from.1);
        let to_name = format!("{}.{}", elements[to.0].component.name, to.1);
        // Consecutive connections from one output with the same transformation are one
        // entry with several inputs, as a system file writes them.
        match out.last_mut() {
            Some(last)
                if last.from == from_name && last.scale == scale && last.offset == offset =>
            {
                let mut items: Vec<String> =
                    last.to.items().into_iter().map(str::to_string).collect();
                items.push(to_name);
                last.to = OneOrMany::Many(items);
            }
            _ => out.push(ConnectionSpec {
                from: from_name,
                to: OneOrMany::One(to_name),
                scale,
                offset,
            }),
        }
    }
    Ok(out)
}

/// Every bond of the annotation has its two connections in the SSD, carrying what the
/// bond's ports say (a tool that edited the SSP could have changed them).
fn check_bonds(
    doc: &Doc,
    proper: &ProperSystem,
    parts: &[Part],
    connections: &[Connection],
    elements: &[Element],
) -> Result<(), SspError> {
    for c in connections
        .iter()
        .filter_map(|c| c.bond.as_ref().map(|b| (c, b)))
    {
        if !proper.bonds.iter().any(|b| b.name == c.1.bond) {
            return Err(bad(format!(
                "{}: the connection is annotated as part of bond '{}', which the proper annotation of the system does not list",
                at(doc, c.0.offset),
                c.1.bond
            )));
        }
    }
    for b in &proper.bonds {
        let wires = bond_wires(parts, b).map_err(|e| bad(format!("{}: {e}", doc.file)))?;
        for (carries, ((fp, fv), (tp, tv))) in wires {
            let word = match carries {
                Carries::Flow => "flow",
                Carries::Effort => "effort",
            };
            let (from, to) = (
                format!("{}.{fv}", elements[fp].component.name),
                format!("{}.{tv}", elements[tp].component.name),
            );
            let found: Vec<&Connection> = connections
                .iter()
                .filter(|c| {
                    c.bond
                        .as_ref()
                        .is_some_and(|m| m.bond == b.name && m.carries == carries)
                })
                .collect();
            let matches = |c: &Connection| {
                let s = format!("{}.{}", c.start_element, c.start_connector);
                let e = format!("{}.{}", c.end_element, c.end_connector);
                (s == from && e == to) || (s == to && e == from)
            };
            match found.as_slice() {
                [c] if matches(c) => {}
                [c] => {
                    return Err(bad(format!(
                        "{}: bond '{}': this connection should carry its {word} {from} -> {to}",
                        at(doc, c.offset),
                        b.name
                    )));
                }
                [] => {
                    return Err(bad(format!(
                        "{}: bond '{}' has no {word} connection ({from} -> {to}) in <ssd:Connections>",
                        doc.file, b.name
                    )));
                }
                [_, c, ..] => {
                    return Err(bad(format!(
                        "{}: bond '{}' has a second {word} connection",
                        at(doc, c.offset),
                        b.name
                    )));
                }
            }
        }
    }
    Ok(())
}

/// Applies a parameter binding: of `component`, or of the system (names
/// `Component.variable`) when None. Later bindings override earlier ones, the system's
/// the components' (section 5.3.5).
fn bind<'e>(
    doc: &Doc,
    root: &Path,
    b: &Binding,
    elements: &'e [Element],
    component: Option<&'e Element>,
    units: &Units,
    values: &mut BTreeMap<&'e str, BTreeMap<String, TomlValue>>,
) -> Result<(), SspError> {
    let here = at(doc, b.offset);
    let set = match (&b.source, &b.values) {
        (_, Some(set)) => set.clone(),
        (Some(source), None) => {
            let (text, file) = if b.source_in_component {
                let e = component.ok_or_else(|| {
                    bad(format!(
                        "{here}: sourceBase=\"component\" on a binding of the system (it has no component source)"
                    ))
                })?;
                read_in_fmu(&e.fmu, source)
                    .map_err(|m| bad(format!("{here}: parameter set {source}: {m}")))?
            } else {
                let path = resolve(root, source)
                    .map_err(|m| bad(format!("{here}: parameter set source {m}")))?;
                let text = std::fs::read_to_string(&path)
                    .map_err(|e| bad(format!("{here}: parameter set {source}: {e}")))?;
                (text, source.clone())
            };
            // "x.ssp: resources/a.ssv" beside "x.ssp: SystemStructure.ssd"; a path otherwise.
            let file = match doc.file.strip_suffix(&format!(": {SSD_FILE}")) {
                Some(archive) => format!("{archive}: {file}"),
                None if b.source_in_component => file,
                None => root.join(&file).display().to_string(),
            };
            ssd::read_ssv(&text, &file)?
        }
        (None, None) => unreachable!("refused by the reader"),
    };
    let mut lists = units.lists.clone();
    lists.push(&set.units);
    let units = Units {
        lists,
        fmu: units.fmu.clone(),
    };
    for p in &set.parameters {
        let full = format!("{}{}", b.prefix, p.name);
        let (e, var) = match component {
            Some(e) => (e, full.as_str()),
            None => {
                let (element, var) = full.split_once('.').ok_or_else(|| {
                    bad(format!(
                        "{}: parameter '{full}' of the system's binding is not of the form Component.variable",
                        p.at
                    ))
                })?;
                let e = elements
                    .iter()
                    .find(|e| e.component.name == element)
                    .ok_or_else(|| {
                        bad(format!(
                            "{}: parameter '{full}': the system has no component '{element}'",
                            p.at
                        ))
                    })?;
                (e, var)
            }
        };
        let md = &e.description;
        let what = format!(
            "{}: parameter '{full}' of component '{}'",
            p.at, e.component.name
        );
        // Section 5.3.5 says names that match no variable are ignored; a misspelt name
        // would then silently keep the default, so proper refuses it.
        let v = md.variable(var).ok_or_else(|| {
            bad(format!(
                "{what}: its FMU has no variable '{var}'{}",
                nearest_variable(md, var)
            ))
        })?;
        let settable = matches!(v.causality(), Causality::Parameter | Causality::Input)
            || v.has_start()
                && !matches!(
                    v.causality(),
                    Causality::CalculatedParameter | Causality::Independent
                );
        if !settable {
            return Err(bad(format!(
                "{what}: the variable is a {:?} without a start value and cannot be set before initialization",
                v.causality()
            )));
        }
        let value = match (&p.value, &v.kind) {
            (ParameterValue::Real(x, unit), VariableKind::Real(_)) => {
                let declared = md.real_unit(var).filter(|u| !u.is_empty());
                let x = match (unit, declared) {
                    (Some(u), Some(d)) if u != d => {
                        let (a, c) = units.convert(u, d).ok_or_else(|| {
                            bad(format!(
                                "{what}: the value is in '{u}' but the variable in '{d}', and no ssc:Unit definitions convert one into the other"
                            ))
                        })?;
                        a * x + c
                    }
                    _ => *x,
                };
                TomlValue::Real(x)
            }
            (
                ParameterValue::Integer(i),
                VariableKind::Integer(_) | VariableKind::Enumeration(_),
            ) => TomlValue::Integer(i64::from(*i)),
            (ParameterValue::Boolean(x), VariableKind::Boolean(_)) => TomlValue::Boolean(*x),
            (ParameterValue::String(s), VariableKind::String(_)) => TomlValue::String(s.clone()),
            (value, _) => {
                return Err(bad(format!(
                    "{what}: a {} value for a {} variable",
                    value.type_name(),
                    type_name(v)
                )));
            }
        };
        values
            .entry(e.component.name.as_str())
            .or_default()
            .insert(var.to_string(), value);
    }
    Ok(())
}

/// A file inside a component's FMU (`sourceBase="component"`), with its label.
fn read_in_fmu(fmu: &Path, uri: &str) -> Result<(String, String), String> {
    let inner = resolve(Path::new(""), uri)?;
    let name = inner.to_string_lossy().replace('\\', "/");
    let text = if fmu.is_dir() {
        std::fs::read_to_string(fmu.join(&inner)).map_err(|e| e.to_string())?
    } else {
        let file = std::fs::File::open(fmu).map_err(|e| e.to_string())?;
        let mut zip = zip::ZipArchive::new(file).map_err(|e| e.to_string())?;
        let mut entry = zip
            .by_name(&name)
            .map_err(|_| format!("the FMU has no entry {name}"))?;
        let mut text = String::new();
        (&mut entry)
            .take(64 << 20)
            .read_to_string(&mut text)
            .map_err(|e| e.to_string())?;
        text
    };
    Ok((text, format!("{} ({name})", fmu.display())))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn unit(name: &str, exponents: [i32; 8], factor: f64, offset: f64) -> UnitDefinition {
        UnitDefinition {
            name: name.into(),
            exponents,
            factor,
            offset,
        }
    }

    /// SSP 1.0 section 5.5: a value in unit u is `factor * value + offset` in SI.
    #[test]
    fn units_convert_through_their_si_factors_and_offsets() {
        let speed = [0, 0, -1, 0, 0, 0, 0, 1];
        let rpm = unit("rpm", speed, std::f64::consts::PI / 30.0, 0.0);
        let rad_s = unit("rad/s", speed, 1.0, 0.0);
        let (a, b) = conversion(&rpm, &rad_s).unwrap();
        assert!((a * 3000.0 + b - 100.0 * std::f64::consts::PI).abs() < 1e-12);
        let kelvin = [0, 0, 0, 0, 1, 0, 0, 0];
        let degc = unit("degC", kelvin, 1.0, 273.15);
        let degf = unit("degF", kelvin, 5.0 / 9.0, 273.15 - 32.0 * 5.0 / 9.0);
        let (a, b) = conversion(&degc, &degf).unwrap();
        assert!((a * 100.0 + b - 212.0).abs() < 1e-9, "{}", a * 100.0 + b);
        assert!(
            conversion(&rpm, &degc).is_none(),
            "other dimensions do not convert"
        );
    }

    /// Packaged sources are relative paths inside the SSP (section 5.3.1); nothing
    /// reaches outside it.
    #[test]
    fn sources_outside_the_package_are_refused() {
        let root = Path::new("/pkg");
        assert_eq!(
            resolve(root, "resources/My%20Unit.fmu").unwrap(),
            Path::new("/pkg/resources/My Unit.fmu")
        );
        for bad in [
            "../x.fmu",
            "resources/../../x.fmu",
            "/etc/x.fmu",
            "file:///x.fmu",
            "http://example.com/x.fmu",
        ] {
            let e = resolve(root, bad).unwrap_err();
            assert!(
                e.contains("is not a relative path inside the SSP"),
                "{bad}: {e}"
            );
        }
    }
}
