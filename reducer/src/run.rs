//! The second step: simulate a scenario with the orchestrator, recording its outputs of
//! interest and whatever the next step needs (activity variables for a window, effort
//! and flow of elements integrated from samples), optionally with regenerated FMUs in
//! place of some units.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use orchestrator::{FmuLoader, RunOptions, RunResult, RunStatus, System, Value};
use serde::Serialize;

use crate::scenario::{Scenario, ScenarioError, read_description};

/// Why a simulation could not be run or failed.
#[derive(Debug, thiserror::Error)]
pub enum SimulationError {
    /// The system could not be built (a unit's FMU, names, connections).
    #[error("{0}")]
    Load(#[from] orchestrator::LoadError),
    /// A run failed.
    #[error("{what}: {source}")]
    Failed {
        /// Which run (full, reduced, ...).
        what: String,
        /// The run error.
        source: Box<orchestrator::RunError>,
    },
    /// A replacement FMU's description could not be read.
    #[error(transparent)]
    Description(#[from] ScenarioError),
    /// A replacement for a unit the system does not have.
    #[error("{0}")]
    Invalid(String),
    /// The run was interrupted ([`RunSettings::interrupt`], Ctrl-C): it stopped after
    /// the step in progress (or before it started).
    #[error("{what}: interrupted at t = {time} s")]
    Interrupted {
        /// Which run.
        what: String,
        /// The time it reached (s).
        time: f64,
    },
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
    /// Set (by a Ctrl-C handler) to stop: the run in progress ends after its current
    /// step with [`SimulationError::Interrupted`], and no later run starts.
    pub interrupt: Option<Arc<AtomicBool>>,
}

impl RunSettings {
    /// Whether the interrupt flag is set: a search loop stops trying candidates.
    pub fn interrupted(&self) -> bool {
        self.interrupt
            .as_ref()
            .is_some_and(|i| i.load(Ordering::Relaxed))
    }
}

/// Runs a scenario recording the outputs of interest plus `extra` patterns.
pub fn run(
    scenario: &Scenario,
    settings: &RunSettings,
    extra: &[String],
    what: &str,
) -> Result<RunResult, SimulationError> {
    if settings.interrupted() {
        return Err(SimulationError::Interrupted {
            what: what.to_string(),
            time: scenario.spec.experiment.start_time,
        });
    }
    let mut spec = scenario.spec.clone();
    let mut record: Vec<String> = scenario.outputs_of_interest().to_vec();
    record.extend(extra.iter().cloned());
    spec.record.variables = Some(record);
    spec.record.bond_powers = false;
    let mut set = settings.set.clone();
    for (unit, path) in &settings.fmus {
        let u = spec.unit_mut(unit).ok_or_else(|| {
            SimulationError::Invalid(format!("{what}: no unit '{unit}' to replace"))
        })?;
        // Relative to the working folder, as given: not to the system file's folder.
        u.fmu = std::path::absolute(path).map_err(|e| ScenarioError::Read {
            path: path.clone(),
            detail: e.to_string(),
        })?;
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
    let result = system
        .run(RunOptions {
            stop_time: settings.stop_time,
            step: settings.step,
            output_interval: settings.output_interval,
            set,
            interrupt: settings.interrupt.clone(),
            ..RunOptions::default()
        })
        .map_err(|source| match &source {
            // A unit that failed because the interrupt ended it (an isolated unit that
            // did not answer in time) is the interrupt's doing.
            orchestrator::RunError::Failed { partial, .. } if settings.interrupted() => {
                SimulationError::Interrupted {
                    what: what.to_string(),
                    time: partial.final_time,
                }
            }
            _ => SimulationError::Failed {
                what: what.to_string(),
                source: Box::new(source),
            },
        })?;
    match result.status {
        // A partial run is no answer to rank, fit or compare with.
        RunStatus::Interrupted { time } => Err(SimulationError::Interrupted {
            what: what.to_string(),
            time,
        }),
        _ => Ok(result),
    }
}

/// Runs the full system recording what ranking its elements needs: with a window, every
/// element's cumulative activity variable; for elements declared by effort and flow
/// only, those two.
pub fn run_for_ranking(
    scenario: &Scenario,
    settings: &RunSettings,
    window: Option<Window>,
) -> Result<RunResult, SimulationError> {
    let extra = ranking_variables(scenario, window);
    run(scenario, settings, &extra, "full system")
}

/// What ranking the elements needs recorded besides the outputs of interest: with a
/// window, every element's cumulative activity variable; for elements declared by effort
/// and flow only, those two.
pub fn ranking_variables(scenario: &Scenario, window: Option<Window>) -> Vec<String> {
    let elements = scenario.elements();
    let mut extra: Vec<String> = match window {
        Some(_) => elements
            .iter()
            .filter_map(|(u, e)| e.activity.as_ref().map(|a| format!("{}.{a}", u.name)))
            .collect(),
        None => Vec::new(),
    };
    for (u, e) in &elements {
        if e.activity.is_none() {
            extra.extend(
                [&e.effort, &e.flow]
                    .into_iter()
                    .flatten()
                    .map(|v| format!("{}.{v}", u.name)),
            );
        }
    }
    extra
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
