//! The reduction pipeline on a system: run it, collect every element's activity from
//! every unit, rank, pick the removal set (MORA threshold or automatic search against
//! accuracy targets), regenerate the affected FMUs, write the reduced system, re-run and
//! compare.

use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::path::{Path, PathBuf};

use model_description::{EnergyAnnotation, ModelDescription, Removal};
use orchestrator::{FmuLoader, RunOptions, RunResult, System, SystemSpec, Value};
use serde::Serialize;

use crate::compare::{Comparison, compare};
use crate::ranking::{ElementActivity, Ranking, Threshold};
use crate::regenerate::{RegenerateError, read_description, regenerate_fmu};

/// Why a reduction step failed.
#[derive(Debug, thiserror::Error)]
pub enum ReduceError {
    /// The system could not be loaded.
    #[error("{0}")]
    Load(#[from] orchestrator::LoadError),
    /// A run failed.
    #[error("{what}: {source}")]
    Run {
        /// Which run (full, reduced, ...).
        what: String,
        /// The run error.
        source: Box<orchestrator::RunError>,
    },
    /// A file could not be read or written.
    #[error("{}: {detail}", .path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// What went wrong.
        detail: String,
    },
    /// Regeneration failed for a reason other than an ill-posed set.
    #[error(transparent)]
    Regenerate(#[from] RegenerateError),
    /// Bad request (threshold, element names, targets, window).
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
    pub declared: Vec<(usize, model_description::EnergyElement)>,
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
    pub fn load(path: &Path) -> Result<Scenario, ReduceError> {
        let spec = SystemSpec::read(path).map_err(orchestrator::LoadError::from)?;
        let base_dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
        let base_dir = std::fs::canonicalize(if base_dir.as_os_str().is_empty() {
            Path::new(".")
        } else {
            &base_dir
        })
        .map_err(|e| ReduceError::Io {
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
            let index = units
                .iter()
                .position(|u| u.name == e.unit)
                .ok_or_else(|| ReduceError::Invalid(format!("{at}: unknown unit '{}'", e.unit)))?;
            for var in [&e.effort, &e.flow] {
                if units[index].description.variable(var).is_none() {
                    return Err(ReduceError::Invalid(format!(
                        "{at}: unit '{}' has no variable '{var}'",
                        e.unit
                    )));
                }
            }
            declared.push((
                index,
                model_description::EnergyElement {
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

    /// Every energy element of every unit.
    pub fn elements(&self) -> Vec<(&UnitInfo, &model_description::EnergyElement)> {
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
}

/// How to run a scenario.
#[derive(Debug, Clone, Default)]
pub struct RunSettings {
    /// Stop time override (s).
    pub stop_time: Option<f64>,
    /// Base communication step override (s).
    pub step: Option<f64>,
    /// Values set before initialization (`Unit.var`).
    pub set: Vec<(String, Value)>,
    /// FMU replacements by unit name.
    pub fmus: BTreeMap<String, PathBuf>,
    /// Output interval override (s).
    pub output_interval: Option<f64>,
}

/// Runs a scenario recording the outputs of interest plus `extra` patterns.
pub fn run(
    scenario: &Scenario,
    settings: &RunSettings,
    extra: &[String],
    what: &str,
) -> Result<RunResult, ReduceError> {
    let mut spec = scenario.spec.clone();
    let mut record: Vec<String> = scenario.outputs_of_interest().to_vec();
    record.extend(extra.iter().cloned());
    spec.record.variables = Some(record);
    spec.record.bond_powers = false;
    let mut set = settings.set.clone();
    for (unit, path) in &settings.fmus {
        let u = spec
            .unit_mut(unit)
            .ok_or_else(|| ReduceError::Invalid(format!("{what}: no unit '{unit}' to replace")))?;
        u.fmu = path.clone();
        // Values for variables a regenerated FMU no longer has (removed elements' own
        // parameters) are dropped: they describe physics that is gone.
        let md = read_description(path)?;
        u.parameters.retain(|name, _| md.variable(name).is_some());
        u.start.retain(|name, _| md.variable(name).is_some());
        set.retain(|(name, _)| match name.split_once('.') {
            Some((un, var)) if un == unit => md.variable(var).is_some(),
            _ => true,
        });
    }
    let mut system = System::build(
        spec,
        &scenario.base_dir,
        &scenario.path.display().to_string(),
        &mut FmuLoader::default(),
    )?;
    system
        .run(RunOptions {
            stop_time: settings.stop_time,
            step: settings.step,
            output_interval: settings.output_interval,
            set,
            ..RunOptions::default()
        })
        .map_err(|source| ReduceError::Run {
            what: what.to_string(),
            source: Box::new(source),
        })
}

/// Record patterns for every element's activity variable (needed for a window).
fn activity_patterns(scenario: &Scenario) -> Vec<String> {
    scenario
        .elements()
        .into_iter()
        .filter_map(|(u, e)| e.activity.as_ref().map(|a| format!("{}.{a}", u.name)))
        .collect()
}

/// An activity window `[t0, t1]` (s).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Window {
    /// Start (s).
    pub t0: f64,
    /// End (s).
    pub t1: f64,
}

impl Window {
    /// Parses `T0:T1`.
    pub fn parse(text: &str) -> Result<Window, String> {
        let (a, b) = text
            .split_once(':')
            .ok_or_else(|| format!("window '{text}': expected T0:T1 in seconds, e.g. 5:100"))?;
        let t0: f64 = a
            .trim()
            .parse()
            .map_err(|_| format!("window '{text}': '{a}' is not a number"))?;
        let t1: f64 = b
            .trim()
            .parse()
            .map_err(|_| format!("window '{text}': '{b}' is not a number"))?;
        if !(t1 > t0) || !t0.is_finite() || !t1.is_finite() {
            return Err(format!("window '{text}': expected T0 < T1"));
        }
        Ok(Window { t0, t1 })
    }
}

/// Activities of every element of every unit after a run. With a window, recorded
/// cumulative activity is differenced at the window ends; elements declared with
/// effort/flow only are integrated from the samples (marked `sampled`).
pub fn activities(
    scenario: &Scenario,
    result: &RunResult,
    window: Option<Window>,
) -> Result<Vec<ElementActivity>, ReduceError> {
    let mut out = Vec::new();
    for (unit, e) in scenario.elements() {
        let removable = e.removal != Removal::NotRemovable && e.remove_parameter.is_some();
        let base = |activity_j: f64, sampled: bool| ElementActivity {
            element: e.name.clone(),
            unit: unit.name.clone(),
            kind: format!("{:?}", e.kind).to_lowercase(),
            domain: format!("{:?}", e.domain).to_lowercase(),
            activity_j,
            sampled,
            removable,
        };
        let value = if let Some(a) = &e.activity {
            let name = format!("{}.{a}", unit.name);
            match window {
                Some(w) => {
                    let series = result
                        .series(&name)
                        .ok_or_else(|| ReduceError::Invalid(format!("{name} was not recorded")))?;
                    crate::sampled::window(&result.time, series, w.t0, w.t1.min(result.final_time))
                }
                None => result
                    .final_value(&name)
                    .ok_or_else(|| ReduceError::Invalid(format!("no value for {name}")))?,
            }
        } else if let (Some(ef), Some(fl)) = (&e.effort, &e.flow) {
            let (en, fname) = (format!("{}.{ef}", unit.name), format!("{}.{fl}", unit.name));
            let (Some(es), Some(fs)) = (result.series(&en), result.series(&fname)) else {
                return Err(ReduceError::Invalid(format!(
                    "{en} and {fname} must be recorded for sampled activity"
                )));
            };
            let (t0, t1) = window
                .map(|w| (w.t0, w.t1))
                .unwrap_or((f64::NEG_INFINITY, f64::INFINITY));
            let idx: Vec<usize> = (0..result.time.len())
                .filter(|&i| result.time[i] >= t0 && result.time[i] <= t1)
                .collect();
            let pick = |s: &[f64]| idx.iter().map(|&i| s[i]).collect::<Vec<_>>();
            out.push(base(
                crate::sampled::activity(&pick(&result.time), &pick(es), &pick(fs)),
                true,
            ));
            continue;
        } else {
            return Err(ReduceError::Invalid(format!(
                "{}: element {} declares neither an activity variable nor effort and flow",
                unit.name, e.name
            )));
        };
        if !value.is_finite() {
            return Err(ReduceError::Invalid(format!(
                "{}: activity of {} is {value}",
                unit.name, e.name
            )));
        }
        out.push(base(value.max(0.0), false));
    }
    if out.is_empty() {
        return Err(ReduceError::Invalid(format!(
            "{}: no unit declares energy elements (no proper energy annotation)",
            scenario.path.display()
        )));
    }
    Ok(out)
}

/// Runs a scenario and ranks its elements.
pub fn rank(
    scenario: &Scenario,
    settings: &RunSettings,
    window: Option<Window>,
) -> Result<(Ranking, RunResult), ReduceError> {
    let extra = if window.is_some() {
        activity_patterns(scenario)
    } else {
        Vec::new()
    };
    let mut extra = extra;
    for (u, e) in scenario.elements() {
        if e.activity.is_none() {
            extra.extend(
                [&e.effort, &e.flow]
                    .into_iter()
                    .flatten()
                    .map(|v| format!("{}.{v}", u.name)),
            );
        }
    }
    let result = run(scenario, settings, &extra, "full system")?;
    let ranking = Ranking::new(activities(scenario, &result, window)?);
    Ok((ranking, result))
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

/// Regenerates every unit that loses elements; an ill-posed set is shrunk greedily
/// (elements added in increasing activity, each kept only if the unit still accepts the
/// set), and every refusal is reported with the unit's message.
pub fn regenerate_units(
    scenario: &Scenario,
    ranking: &Ranking,
    selected: &BTreeSet<String>,
    step: Option<f64>,
    out_dir: &Path,
) -> Result<Vec<UnitReduction>, ReduceError> {
    let mut result = Vec::new();
    for unit in &scenario.units {
        // Least active first, so the greedy fallback keeps the most valuable removals.
        let mut requested: Vec<&crate::ranking::RankedElement> = ranking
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
        let names: Vec<String> = requested.iter().map(|e| e.element.clone()).collect();
        let out = out_dir.join("fmus").join(format!("{}.fmu", unit.name));
        let mut refused = Vec::new();
        let removed = match regenerate_fmu(&unit.fmu, &names, step, &out) {
            Ok(r) => r.removed,
            Err(RegenerateError::IllPosed { message, .. }) => {
                let mut accepted: Vec<String> = Vec::new();
                let scratch = tempfile::tempdir().map_err(|e| ReduceError::Io {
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
                        Err(e) => return Err(e.into()),
                    }
                }
                if refused.is_empty() {
                    refused.push(("(set)".into(), message));
                }
                if accepted.is_empty() {
                    result.push(UnitReduction {
                        unit: unit.name.clone(),
                        requested: names,
                        removed: Vec::new(),
                        refused,
                        fmu: None,
                    });
                    continue;
                }
                regenerate_fmu(&unit.fmu, &accepted, step, &out)?.removed
            }
            Err(e) => return Err(e.into()),
        };
        result.push(UnitReduction {
            unit: unit.name.clone(),
            requested: names,
            removed,
            refused,
            fmu: Some(out),
        });
    }
    Ok(result)
}

/// Writes `out_dir/system.toml`: the original system with regenerated units pointing at
/// `fmus/<unit>.fmu` and every other path made absolute (so the file runs from there).
pub fn write_reduced_system(
    scenario: &Scenario,
    reductions: &[UnitReduction],
    out_dir: &Path,
) -> Result<PathBuf, ReduceError> {
    let io = |path: &Path, e: String| ReduceError::Io {
        path: path.into(),
        detail: e,
    };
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
                    format!("fmus/{name}.fmu")
                }
                None => {
                    let original = u.get("fmu").and_then(|f| f.as_str()).unwrap_or_default();
                    scenario.base_dir.join(original).display().to_string()
                }
            };
            u.insert("fmu".into(), toml::Value::String(path));
        }
    }
    if let Some(toml::Value::Array(tables)) = doc.get_mut("tables") {
        for t in tables.iter_mut().filter_map(|t| t.as_table_mut()) {
            if let Some(file) = t.get("file").and_then(|f| f.as_str()) {
                let abs = scenario.base_dir.join(file).display().to_string();
                t.insert("file".into(), toml::Value::String(abs));
            }
        }
    }
    let removed: Vec<String> = reductions
        .iter()
        .flat_map(|r| r.removed.iter().cloned())
        .collect();
    let body = toml::to_string(&doc).map_err(|e| io(out_dir, e.to_string()))?;
    let header = format!(
        "# Reduced by proper from {}\n# removed ({}): {}\n\n",
        scenario.path.display(),
        removed.len(),
        removed.join(", ")
    );
    std::fs::create_dir_all(out_dir).map_err(|e| io(out_dir, e.to_string()))?;
    let path = out_dir.join("system.toml");
    crate::report::write_atomically(&path, (header + &body).as_bytes())?;
    Ok(path)
}

/// The units without continuous states in a count from [`state_counts`].
pub fn stateless_units(counts: &BTreeMap<String, i64>) -> BTreeSet<String> {
    counts
        .iter()
        .filter(|(_, n)| **n == 0)
        .map(|(u, _)| u.clone())
        .collect()
}

/// Continuous-state counts per unit from a run (the units' `statesVariable`).
pub fn state_counts(scenario: &Scenario, result: &RunResult) -> BTreeMap<String, i64> {
    scenario
        .units
        .iter()
        .filter_map(|u| {
            let var = u.energy()?.states_variable.as_ref()?;
            let value = result.final_value(&format!("{}.{var}", u.name))?;
            Some((u.name.clone(), value as i64))
        })
        .collect()
}

/// Settings for communication step `h`: each unit with an `internal_step` parameter keeps
/// its own default internal step when `h` is at least that (rounded down so it divides
/// `h`), and steps once per communication step otherwise. So a large `h` saves master and
/// call overhead without forcing a stiff unit past its own stable step. Units in
/// `stateless` (no continuous states: nothing to be stable) step once per `h`.
pub fn settings_at_step(
    scenario: &Scenario,
    base: &RunSettings,
    h: f64,
    fmus: &BTreeMap<String, PathBuf>,
    stateless: &BTreeSet<String>,
) -> RunSettings {
    let mut s = base.clone();
    s.step = Some(h);
    s.output_interval = Some(
        base.output_interval
            .unwrap_or(scenario.spec.experiment.output_interval.unwrap_or(h))
            .max(h),
    );
    s.fmus = fmus.clone();
    for u in &scenario.units {
        // The FMU actually used (a regenerated one may suggest another default).
        let description = fmus.get(&u.name).and_then(|p| read_description(p).ok());
        let md = description.as_ref().unwrap_or(&u.description);
        let Some(default) = md
            .variable("internal_step")
            .and_then(|v| v.as_real())
            .and_then(|r| r.start)
        else {
            continue;
        };
        let internal = if h > default && !stateless.contains(&u.name) {
            h / (h / default - 1e-9).ceil()
        } else {
            h
        };
        s.set
            .push((format!("{}.internal_step", u.name), Value::Real(internal)));
    }
    s
}

/// The candidate communication steps of the stable-step search (s).
pub const STEP_LADDER: [f64; 14] = [
    1e-5, 2e-5, 5e-5, 1e-4, 2e-4, 5e-4, 1e-3, 2e-3, 5e-3, 1e-2, 2e-2, 5e-2, 1e-1, 2e-1,
];

/// Result of the stable-step search of one system.
#[derive(Debug, Clone, Serialize)]
pub struct StableStep {
    /// Largest internal step of the ladder that ran and stayed accurate (s).
    pub step: f64,
    /// Communication step used with it (s).
    pub communication_step: f64,
    /// Steps tried, with the outcome (`ok`, or why not).
    pub tried: Vec<(f64, String)>,
}

/// Finds the largest ladder step at which the system runs without failure or NaN and its
/// outputs of interest stay within `tolerance` normalised RMS of `reference`: a
/// stability test (a blow-up, a unit's refusal or a limit cycle fails it), not an accuracy
/// test — accuracy is reported separately. The ladder is descended from the largest step;
/// the first success ends the search.
pub fn largest_stable_step(
    scenario: &Scenario,
    base: &RunSettings,
    fmus: &BTreeMap<String, PathBuf>,
    stateless: &BTreeSet<String>,
    reference: &RunResult,
    tolerance: f64,
) -> Result<StableStep, ReduceError> {
    let mut best = None;
    let mut tried = Vec::new();
    // From the largest step down: unstable large steps fail fast and cost few steps, and
    // the first success is the answer, so the expensive tiny steps are rarely run.
    for &h in STEP_LADDER.iter().rev() {
        let settings = settings_at_step(scenario, base, h, fmus, stateless);
        let outcome = match run(
            scenario,
            &settings,
            &[],
            &format!("stable-step search at {h:e} s"),
        ) {
            Ok(result) => {
                let cmp = compare(scenario.outputs_of_interest(), reference, &result);
                match cmp.worst_nrms() {
                    Some(e) if e <= tolerance => {
                        best = Some((h, settings.step.unwrap_or(h)));
                        format!("ok (worst NRMS {e:.2e})")
                    }
                    Some(e) => format!("normalised RMS error {e:.3e} > {tolerance:e}"),
                    None => "outputs of interest not comparable (non-finite)".to_string(),
                }
            }
            Err(e) => format!("failed: {}", one_line(&e.to_string())),
        };
        let stop = best.is_some();
        tried.push((h, outcome));
        if stop {
            break;
        }
    }
    let (step, communication_step) = best.ok_or_else(|| {
        ReduceError::Invalid(format!(
            "{}: no step of the ladder ran accurately: {tried:?}",
            scenario.path.display()
        ))
    })?;
    Ok(StableStep {
        step,
        communication_step,
        tried,
    })
}

/// A multi-line error (a unit failure with its log lines) as one short line.
fn one_line(s: &str) -> String {
    let joined: Vec<&str> = s
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty() && *l != "the unit's log:")
        .collect();
    let text = joined.join(" | ");
    match text.char_indices().nth(400) {
        Some((i, _)) => format!("{}...", &text[..i]),
        None => text,
    }
}

/// Wall times of two setups measured side by side: `rounds` alternating runs, the
/// fastest of each kept (least disturbed by the rest of the machine).
pub fn time_side_by_side(
    a: (&Scenario, &RunSettings),
    b: (&Scenario, &RunSettings),
    rounds: usize,
) -> Result<(f64, f64), ReduceError> {
    let (mut ta, mut tb) = (f64::INFINITY, f64::INFINITY);
    for _ in 0..rounds.max(1) {
        ta = ta.min(run(a.0, a.1, &[], "timing run")?.wall_time);
        tb = tb.min(run(b.0, b.1, &[], "timing run")?.wall_time);
    }
    Ok((ta, tb))
}

/// The comparison of a reduced system with the full one.
#[derive(Debug, Clone, Serialize)]
pub struct Evaluation {
    /// Output comparison at the same step.
    pub comparison: Comparison,
    /// States per unit, full.
    pub states_full: BTreeMap<String, i64>,
    /// States per unit, reduced.
    pub states_reduced: BTreeMap<String, i64>,
}

/// Runs the reduced system (with `fmus` replacing units) at the scenario's own step and
/// compares it with `full`.
pub fn evaluate(
    scenario: &Scenario,
    settings: &RunSettings,
    fmus: &BTreeMap<String, PathBuf>,
    full: &RunResult,
) -> Result<(Evaluation, RunResult), ReduceError> {
    let mut s = settings.clone();
    s.fmus = fmus.clone();
    let reduced = run(scenario, &s, &[], "reduced system")?;
    let comparison = compare(scenario.outputs_of_interest(), full, &reduced);
    Ok((
        Evaluation {
            comparison,
            states_full: state_counts(scenario, full),
            states_reduced: state_counts(scenario, &reduced),
        },
        reduced,
    ))
}

/// Maps regenerated units to their FMU paths.
pub fn fmu_map(reductions: &[UnitReduction]) -> BTreeMap<String, PathBuf> {
    reductions
        .iter()
        .filter_map(|r| r.fmu.clone().map(|p| (r.unit.clone(), p)))
        .collect()
}

/// Checks that every name is an element of the scenario (for user-given removal lists).
pub fn check_element_names(scenario: &Scenario, names: &[String]) -> Result<(), ReduceError> {
    let all: Vec<String> = scenario
        .elements()
        .iter()
        .map(|(_, e)| e.name.clone())
        .collect();
    for n in names {
        if !all.contains(n) {
            let near = crate::regenerate::nearest(n, all.iter().map(String::as_str));
            let hint = if near.is_empty() {
                String::new()
            } else {
                format!("; did you mean {}?", near.join(" or "))
            };
            return Err(ReduceError::Invalid(format!(
                "unknown energy element '{n}'{hint}"
            )));
        }
    }
    Ok(())
}

/// The elements MORA eliminates at `threshold` that can be removed, and the ones it
/// would eliminate that cannot (no removal switch).
pub fn select(ranking: &Ranking, threshold: Threshold) -> (BTreeSet<String>, Vec<String>) {
    let mut removable = BTreeSet::new();
    let mut fixed = Vec::new();
    for e in ranking.eliminated(threshold) {
        if e.removable {
            removable.insert(e.element.clone());
        } else {
            fixed.push(e.element.clone());
        }
    }
    (removable, fixed)
}
