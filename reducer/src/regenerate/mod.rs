//! The fifth step: the selection becomes a reduced system. Each unit losing elements is
//! regenerated ([`fmu`]: same binary, slimmer description, removal baked into
//! `resources/`), an ill-posed set is shrunk greedily with the unit's reasons kept, and
//! `system.toml` is written beside the regenerated FMUs so the reduced system runs from
//! its own folder. Units on the SDK's energy layer carry their structure in the
//! description: their sets are checked and shrunk statically
//! (`energy::annotation::check_removal`), and the FMU is regenerated once; other units
//! are shrunk by trial regenerations.

pub mod fmu;

use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::path::{Path, PathBuf};

use serde::Serialize;

pub use fmu::{RegenerateError, Regenerated, regenerate_fmu};

use crate::ranking::{RankedElement, Ranking};
use crate::scenario::{Scenario, ScenarioError, read_description};

impl From<ScenarioError> for RegenerateError {
    fn from(e: ScenarioError) -> Self {
        match e {
            ScenarioError::Read { path, detail } => RegenerateError::Read { path, detail },
            other => RegenerateError::Read {
                path: PathBuf::new(),
                detail: other.to_string(),
            },
        }
    }
}

/// Per unit: what was asked to be removed, what was removed, what was refused and why.
#[derive(Debug, Clone, Serialize)]
pub struct UnitReduction {
    /// Unit name.
    pub unit: String,
    /// Elements the selection asked to remove.
    pub requested: Vec<String>,
    /// Elements removed in the regenerated FMU.
    pub removed: Vec<String>,
    /// Elements kept although selected, with the unit's reason.
    pub refused: Vec<(String, String)>,
    /// Path of the regenerated FMU (None when nothing could be removed).
    pub fmu: Option<PathBuf>,
}

/// Regenerates every unit that loses elements into `out_dir/fmus/<unit>.fmu`, with the
/// default communication step `step` if given; an ill-posed set is shrunk greedily
/// (elements added in increasing activity, each kept only if the unit still accepts the
/// set), and every refusal is reported with the unit's message.
pub fn regenerate_units(
    scenario: &Scenario,
    ranking: &Ranking,
    selected: &BTreeSet<String>,
    step: Option<f64>,
    out_dir: &Path,
) -> Result<Vec<UnitReduction>, RegenerateError> {
    let mut result = Vec::new();
    for unit in &scenario.units {
        // Least active first, so the greedy fallback keeps the most valuable removals.
        let mut requested: Vec<&RankedElement> = ranking
            .elements
            .iter()
            .filter(|e| e.unit == unit.name && selected.contains(&e.element))
            .collect();
        requested.sort_by(|a, b| {
            a.activity_j
                .total_cmp(&b.activity_j)
                .then_with(|| a.element.cmp(&b.element))
        });
        if requested.is_empty() {
            continue;
        }
        let mut names: Vec<String> = requested.iter().map(|e| e.element.clone()).collect();
        let out = out_dir.join("fmus").join(format!("{}.fmu", unit.name));
        let mut refused = Vec::new();
        // The static check on the description's structure: shrink greedily without
        // touching the FMU (the least active first, each kept if the set stays well posed).
        if let Some(annotation) = unit.description.energy()
            && annotation.structure.is_some()
            && energy::annotation::check_removal(annotation, &names).is_err()
        {
            let mut accepted: Vec<String> = Vec::new();
            for name in &names {
                let mut trial = accepted.clone();
                trial.push(name.clone());
                match energy::annotation::check_removal(annotation, &trial) {
                    Ok(_) => accepted = trial,
                    Err(e) => refused.push((name.clone(), e.to_string())),
                }
            }
            names = accepted;
            if names.is_empty() {
                result.push(UnitReduction {
                    unit: unit.name.clone(),
                    requested: requested.iter().map(|e| e.element.clone()).collect(),
                    removed: Vec::new(),
                    refused,
                    fmu: None,
                });
                continue;
            }
        }
        let requested_names: Vec<String> = requested.iter().map(|e| e.element.clone()).collect();
        let removed = match regenerate_fmu(&unit.fmu, &names, step, &out) {
            Ok(r) => r.removed,
            Err(RegenerateError::IllPosed { message, .. }) => {
                let mut accepted: Vec<String> = Vec::new();
                let scratch = tempfile::tempdir().map_err(|e| RegenerateError::Write {
                    path: out_dir.into(),
                    detail: e.to_string(),
                })?;
                for name in &names {
                    let mut trial = accepted.clone();
                    trial.push(name.clone());
                    match regenerate_fmu(&unit.fmu, &trial, None, &scratch.path().join("trial.fmu"))
                    {
                        Ok(_) => accepted = trial,
                        Err(RegenerateError::IllPosed { message: m, .. }) => {
                            refused.push((name.clone(), m))
                        }
                        Err(e) => return Err(e),
                    }
                }
                if refused.is_empty() {
                    refused.push(("(set)".into(), message));
                }
                if accepted.is_empty() {
                    result.push(UnitReduction {
                        unit: unit.name.clone(),
                        requested: requested_names,
                        removed: Vec::new(),
                        refused,
                        fmu: None,
                    });
                    continue;
                }
                regenerate_fmu(&unit.fmu, &accepted, step, &out)?.removed
            }
            Err(e) => return Err(e),
        };
        result.push(UnitReduction {
            unit: unit.name.clone(),
            requested: requested_names,
            removed,
            refused,
            fmu: Some(out),
        });
    }
    Ok(result)
}

/// Every element removed, unit by unit.
pub fn removed(reductions: &[UnitReduction]) -> Vec<String> {
    reductions
        .iter()
        .flat_map(|r| r.removed.iter().cloned())
        .collect()
}

/// Maps regenerated units to their FMU paths.
pub fn fmu_map(reductions: &[UnitReduction]) -> BTreeMap<String, PathBuf> {
    reductions
        .iter()
        .filter_map(|r| r.fmu.clone().map(|p| (r.unit.clone(), p)))
        .collect()
}

/// Writes `out_dir/system.toml`: the original system with regenerated units pointing at
/// `fmus/<unit>.fmu` and every other path relative to `out_dir` (so the file runs from
/// there, and the folder can be moved together with what it refers to).
pub fn write_reduced_system(
    scenario: &Scenario,
    reductions: &[UnitReduction],
    internal_steps: &[crate::fit::StepFit],
    out_dir: &Path,
) -> Result<PathBuf, RegenerateError> {
    write_system_file(
        scenario,
        reductions,
        internal_steps,
        None,
        &out_dir.join("system.toml"),
    )
}

/// Settings a written system file carries beyond the original's: the communication step
/// and values per unit (`Unit.var`, into the unit's `parameters`).
#[derive(Debug, Clone, Copy)]
pub struct FileSettings<'a> {
    /// Communication step (s).
    pub step: f64,
    /// `Unit.var = value` (`integrator` as an integer).
    pub set: &'a [(String, f64)],
    /// What the header says about them.
    pub note: &'a str,
}

/// Writes the scenario's system file to `path` with regenerated units pointing at
/// `fmus/<unit>.fmu` (beside `path`), every other path relative to `path`'s folder
/// ([`relative_to_folder`]), and `settings`
/// applied (over the fitted `internal_steps`).
pub fn write_system_file(
    scenario: &Scenario,
    reductions: &[UnitReduction],
    internal_steps: &[crate::fit::StepFit],
    settings: Option<FileSettings<'_>>,
    path: &Path,
) -> Result<PathBuf, RegenerateError> {
    let out_dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let io = |path: &Path, e: String| RegenerateError::Read {
        path: path.into(),
        detail: e,
    };
    let write = |path: &Path, e: String| RegenerateError::Write {
        path: path.into(),
        detail: e,
    };
    // Paths to what the folder does not hold are written relative to it, so the folder
    // can move with the files it refers to (a copy of the repository, a sibling folder).
    std::fs::create_dir_all(out_dir).map_err(|e| write(out_dir, e.to_string()))?;
    let folder = std::fs::canonicalize(out_dir).map_err(|e| write(out_dir, e.to_string()))?;
    let text =
        std::fs::read_to_string(&scenario.path).map_err(|e| io(&scenario.path, e.to_string()))?;
    let mut doc: toml::Table =
        toml::from_str(&text).map_err(|e| io(&scenario.path, e.to_string()))?;
    let regenerated: HashMap<&str, &Path> = reductions
        .iter()
        .filter_map(|r| r.fmu.as_deref().map(|p| (r.unit.as_str(), p)))
        .collect();
    if let Some(toml::Value::Array(units)) = doc.get_mut("units") {
        for u in units.iter_mut().filter_map(|u| u.as_table_mut()) {
            let name = u
                .get("name")
                .and_then(|n| n.as_str())
                .unwrap_or_default()
                .to_string();
            let path = match regenerated.get(name.as_str()) {
                Some(fmu) => {
                    let md = read_description(fmu)?;
                    for key in ["parameters", "start"] {
                        if let Some(toml::Value::Table(values)) = u.get_mut(key) {
                            values.retain(|var, _| md.variable(var).is_some());
                        }
                    }
                    if let Some(fit) = internal_steps.iter().find(|f| f.unit == name) {
                        let parameters = u
                            .entry("parameters")
                            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
                        if let toml::Value::Table(values) = parameters {
                            values.insert("internal_step".into(), toml::Value::Float(fit.to));
                        }
                    }
                    format!("fmus/{name}.fmu")
                }
                None => {
                    let original = u.get("fmu").and_then(|f| f.as_str()).unwrap_or_default();
                    relative_to_folder(&scenario.base_dir.join(original), &folder)
                }
            };
            u.insert("fmu".into(), toml::Value::String(path));
            for (var, value) in settings
                .iter()
                .flat_map(|s| s.set.iter())
                .filter_map(|(n, v)| {
                    let (unit, var) = n.split_once('.')?;
                    (unit == name).then_some((var, *v))
                })
            {
                let entry = u
                    .entry("parameters")
                    .or_insert_with(|| toml::Value::Table(toml::Table::new()));
                if let toml::Value::Table(values) = entry {
                    let value = if var == "integrator" {
                        toml::Value::Integer(value as i64)
                    } else {
                        toml::Value::Float(value)
                    };
                    values.insert(var.to_string(), value);
                }
            }
        }
    }
    if let Some(s) = settings
        && let Some(toml::Value::Table(experiment)) = doc.get_mut("experiment")
    {
        experiment.insert("step".into(), toml::Value::Float(s.step));
        // The output interval must be a whole multiple of the step: the nearest one (the
        // rows the run at this step recorded), at least one step.
        if let Some(interval) = experiment
            .get("output_interval")
            .and_then(toml::Value::as_float)
        {
            let steps = (interval / s.step).round().max(1.0);
            if (interval - steps * s.step).abs() > 1e-9 * interval {
                experiment.insert("output_interval".into(), toml::Value::Float(steps * s.step));
            }
        }
    }
    if let Some(toml::Value::Array(tables)) = doc.get_mut("tables") {
        for t in tables.iter_mut().filter_map(|t| t.as_table_mut()) {
            if let Some(file) = t.get("file").and_then(|f| f.as_str()) {
                let rel = relative_to_folder(&scenario.base_dir.join(file), &folder);
                t.insert("file".into(), toml::Value::String(rel));
            }
        }
    }
    let removed = removed(reductions);
    let body = toml::to_string(&doc).map_err(|e| write(out_dir, e.to_string()))?;
    let source = relative_to_folder(&scenario.path, &folder);
    let mut header = if reductions.is_empty() {
        format!("# Written by proper from {source}\n")
    } else {
        format!(
            "# Reduced by proper from {source}\n# removed ({}): {}\n",
            removed.len(),
            removed.join(", ")
        )
    };
    if let Some(s) = settings {
        header.push_str(&format!("# {}\n", s.note));
    }
    header.push('\n');
    orchestrator::output_dir::write_bytes(path, (header + &body).as_bytes())?;
    Ok(path.to_path_buf())
}

/// `path` as written in a file of `folder` (canonical): relative to it (`../..` up to the
/// common ancestor, then down), so the file has no absolute path. A path that cannot be
/// resolved (it does not exist) is made relative as given.
pub fn relative_to_folder(path: &Path, folder: &Path) -> String {
    let path = std::fs::canonicalize(path)
        .or_else(|_| std::path::absolute(path))
        .unwrap_or_else(|_| path.to_path_buf());
    let (p, f): (Vec<_>, Vec<_>) = (path.components().collect(), folder.components().collect());
    let common = p.iter().zip(&f).take_while(|(a, b)| a == b).count();
    let mut rel = PathBuf::new();
    for _ in common..f.len() {
        rel.push("..");
    }
    for c in &p[common..] {
        rel.push(c);
    }
    rel.display().to_string()
}

#[cfg(test)]
mod tests {
    use super::relative_to_folder;
    use std::path::Path;

    #[test]
    fn paths_are_written_relative_to_the_folder() {
        let d = tempfile::tempdir().unwrap();
        let root = std::fs::canonicalize(d.path()).unwrap();
        std::fs::create_dir_all(root.join("a/b")).unwrap();
        std::fs::create_dir_all(root.join("runs/r1")).unwrap();
        std::fs::write(root.join("a/b/X.fmu"), b"").unwrap();
        assert_eq!(
            relative_to_folder(&root.join("a/b/X.fmu"), &root.join("runs/r1")),
            "../../a/b/X.fmu"
        );
        assert_eq!(
            relative_to_folder(&root.join("runs/r1/../../a/b/X.fmu"), &root.join("a")),
            "b/X.fmu"
        );
        assert!(!relative_to_folder(&root.join("a/b/X.fmu"), Path::new("/")).starts_with('/'));
    }
}
