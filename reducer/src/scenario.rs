//! The first step of every verb: a system file and what the reducer needs to know about
//! its units (each FMU's description, the energy elements), loaded once and handed down
//! to every later step; and the checks of names a user gives against it.

use std::io::Read;
use std::path::{Path, PathBuf};

use model_description::{EnergyAnnotation, EnergyElement, ModelDescription, Removal};
use orchestrator::SystemSpec;

/// Why a scenario could not be loaded, or a name given for it is wrong.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    /// The system file could not be read or is invalid.
    #[error("{0}")]
    Load(#[from] orchestrator::LoadError),
    /// A file (an FMU's description, the system's folder) could not be read.
    #[error("{}: {detail}", .path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// What went wrong.
        detail: String,
    },
    /// A name or declaration that does not fit the scenario.
    #[error("{0}")]
    Invalid(String),
}

/// A system file and what the reducer needs to know about its units.
#[derive(Debug, Clone)]
pub struct Scenario {
    /// The system file.
    pub path: PathBuf,
    /// Its parsed contents.
    pub spec: SystemSpec,
    /// Folder relative paths are taken from.
    pub base_dir: PathBuf,
    /// Each unit's FMU description, by unit name (in system order).
    pub units: Vec<UnitInfo>,
    /// Elements declared in the system file (`[[elements]]`), by unit index: their
    /// activity is integrated from sampled effort and flow.
    pub declared: Vec<(usize, EnergyElement)>,
}

/// One unit of a scenario.
#[derive(Debug, Clone)]
pub struct UnitInfo {
    /// Instance name.
    pub name: String,
    /// FMU path (absolute).
    pub fmu: PathBuf,
    /// Its description.
    pub description: ModelDescription,
}

impl UnitInfo {
    /// The energy annotation, if any.
    pub fn energy(&self) -> Option<&EnergyAnnotation> {
        self.description.energy()
    }
}

impl Scenario {
    /// Reads a system file and the descriptions of its FMUs.
    pub fn load(path: &Path) -> Result<Scenario, ScenarioError> {
        let spec = SystemSpec::read(path).map_err(orchestrator::LoadError::from)?;
        let base_dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
        let base_dir = std::fs::canonicalize(if base_dir.as_os_str().is_empty() {
            Path::new(".")
        } else {
            &base_dir
        })
        .map_err(|e| ScenarioError::Read {
            path: base_dir.clone(),
            detail: e.to_string(),
        })?;
        let mut units = Vec::new();
        for u in &spec.units {
            let fmu = base_dir.join(&u.fmu);
            let description = read_description(&fmu)?;
            units.push(UnitInfo {
                name: u.name.clone(),
                fmu,
                description,
            });
        }
        let mut declared = Vec::new();
        for e in &spec.elements {
            let at = format!("{}: [[elements]] '{}'", path.display(), e.name);
            let index = units.iter().position(|u| u.name == e.unit).ok_or_else(|| {
                ScenarioError::Invalid(format!("{at}: unknown unit '{}'", e.unit))
            })?;
            for var in [&e.effort, &e.flow] {
                if units[index].description.variable(var).is_none() {
                    return Err(ScenarioError::Invalid(format!(
                        "{at}: unit '{}' has no variable '{var}'",
                        e.unit
                    )));
                }
            }
            declared.push((
                index,
                EnergyElement {
                    name: e.name.clone(),
                    kind: e.kind,
                    domain: e.domain,
                    power: None,
                    activity: None,
                    effort: Some(e.effort.clone()),
                    flow: Some(e.flow.clone()),
                    removal: Removal::NotRemovable,
                    remove_parameter: None,
                    parameters: None,
                    boundary_port: None,
                },
            ));
        }
        Ok(Scenario {
            path: path.to_path_buf(),
            spec,
            base_dir,
            units,
            declared,
        })
    }

    /// Display name (file stem of the system file's folder or the file).
    pub fn name(&self) -> String {
        self.path
            .parent()
            .and_then(|p| p.file_name())
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|| self.path.display().to_string())
    }

    /// The outputs of interest of the system file.
    pub fn outputs_of_interest(&self) -> &[String] {
        &self.spec.outputs_of_interest.variables
    }

    /// Refuses a scenario without outputs of interest for `what` (a verb that compares
    /// runs on them), saying once how to declare them, with an output of the system as
    /// the example.
    pub fn require_outputs_of_interest(&self, what: &str) -> Result<(), String> {
        if !self.outputs_of_interest().is_empty() {
            return Ok(());
        }
        let example = self
            .units
            .iter()
            .find_map(|u| {
                u.description
                    .variables_by_causality(model_description::Causality::Output)
                    .first()
                    .map(|v| format!("{}.{}", u.name, v.name))
            })
            .unwrap_or_else(|| "Unit.output".into());
        Err(format!(
            "{}: declares no outputs of interest, and {what} compares runs on them; \
             declare them in the system file:\n  [outputs_of_interest]\n  variables = [\"{example}\"]",
            self.path.display()
        ))
    }

    /// Every energy element of every unit.
    pub fn elements(&self) -> Vec<(&UnitInfo, &EnergyElement)> {
        self.units
            .iter()
            .flat_map(|u| {
                u.energy()
                    .into_iter()
                    .flat_map(move |e| e.elements.iter().map(move |el| (u, el)))
            })
            .chain(self.declared.iter().map(|(i, e)| (&self.units[*i], e)))
            .collect()
    }

    /// Checks that every name is an element of the scenario (for user-given lists).
    pub fn check_element_names(&self, names: &[String]) -> Result<(), ScenarioError> {
        let all: Vec<String> = self
            .elements()
            .iter()
            .map(|(_, e)| e.name.clone())
            .collect();
        for n in names {
            if !all.contains(n) {
                let near = nearest(n, all.iter().map(String::as_str));
                let hint = if near.is_empty() {
                    String::new()
                } else {
                    format!("; did you mean {}?", near.join(" or "))
                };
                return Err(ScenarioError::Invalid(format!(
                    "unknown energy element '{n}'{hint}"
                )));
            }
        }
        Ok(())
    }

    /// Checks that every target names an output of interest, with a bound in a unit
    /// that fits the variable's declared unit.
    pub fn check_targets(&self, targets: &[crate::Target]) -> Result<(), ScenarioError> {
        for t in targets {
            if !self.outputs_of_interest().contains(&t.variable) {
                return Err(ScenarioError::Invalid(format!(
                    "target '{}': {} is not among the outputs of interest of {} ({})",
                    t.text,
                    t.variable,
                    self.path.display(),
                    self.outputs_of_interest().join(", ")
                )));
            }
            t.check_unit(self.variable_unit(&t.variable))
                .map_err(ScenarioError::Invalid)?;
        }
        Ok(())
    }

    /// The declared unit of `Unit.variable` (its own or its declared type's), if any.
    pub fn variable_unit(&self, name: &str) -> Option<&str> {
        let (unit, var) = name.split_once('.')?;
        self.units
            .iter()
            .find(|u| u.name == unit)?
            .description
            .real_unit(var)
            .filter(|u| !u.is_empty())
    }
}

/// Reads only the model description of an FMU archive (or extracted folder).
pub fn read_description(path: &Path) -> Result<ModelDescription, ScenarioError> {
    let read = |detail: String| ScenarioError::Read {
        path: path.into(),
        detail,
    };
    let xml = if path.is_dir() {
        std::fs::read_to_string(path.join("modelDescription.xml"))
            .map_err(|e| read(format!("modelDescription.xml: {e}")))?
    } else {
        let file = std::fs::File::open(path).map_err(|e| read(e.to_string()))?;
        let mut zip =
            zip::ZipArchive::new(file).map_err(|e| read(format!("not an FMU (zip): {e}")))?;
        let mut entry = zip
            .by_name("modelDescription.xml")
            .map_err(|_| read("no modelDescription.xml".into()))?;
        let mut text = String::new();
        entry
            .read_to_string(&mut text)
            .map_err(|e| read(format!("modelDescription.xml: {e}")))?;
        text
    };
    ModelDescription::from_xml(&xml).map_err(|e| read(format!("modelDescription.xml:{e}")))
}

/// Names of `candidates` closest to `name` (edit distance), best first.
pub fn nearest<'a>(name: &str, candidates: impl Iterator<Item = &'a str>) -> Vec<String> {
    // Case-insensitive distance first (a wrong case is the likeliest slip), exact second.
    let lower = name.to_lowercase();
    let mut scored: Vec<((usize, usize), &str)> = candidates
        .map(|c| {
            (
                (levenshtein(&lower, &c.to_lowercase()), levenshtein(name, c)),
                c,
            )
        })
        .collect();
    scored.sort();
    let best = scored.first().map(|s| s.0).unwrap_or((0, 0));
    scored
        .iter()
        .take_while(|s| s.0 == best && s.0.0 <= name.len().max(3) / 2 + 2)
        .take(3)
        .map(|s| s.1.to_string())
        .collect()
}

fn levenshtein(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut row: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut prev = row[0];
        row[0] = i + 1;
        for (j, cb) in b.iter().enumerate() {
            let cur = row[j + 1];
            row[j + 1] = (prev + usize::from(ca != *cb))
                .min(row[j] + 1)
                .min(row[j + 1] + 1);
            prev = cur;
        }
    }
    row[b.len()]
}
