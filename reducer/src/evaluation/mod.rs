//! The sixth step: how good and how fast the reduced system is. It is re-simulated with
//! the regenerated FMUs and compared with the full run on the outputs of interest, each
//! unit's continuous states are counted, both systems are timed side by side
//! ([`timing`]), and the largest step at which each stays accurate is searched
//! ([`step_search`]), and the cheapest settings that stay faithful ([`tune`]).

pub mod step_search;
pub mod timing;
pub mod tune;

use std::collections::{BTreeMap, BTreeSet};
use std::path::PathBuf;

use model_description::{Causality, ModelDescription};
use orchestrator::RunResult;
use serde::Serialize;

use crate::compare::{Comparison, compare};
use crate::run::{RunSettings, SimulationError, run};
use crate::scenario::Scenario;

/// Why the evaluation failed.
#[derive(Debug, thiserror::Error)]
pub enum EvaluationError {
    /// A run of the evaluation could not be done or failed.
    #[error(transparent)]
    Simulation(#[from] SimulationError),
    /// No step of the ladder ran accurately.
    #[error("{0}")]
    NoAccurateStep(String),
    /// The scenario has nothing to compare (no outputs of interest).
    #[error("{0}")]
    NothingToCompare(String),
}

/// The comparison of a reduced system with the full one.
#[derive(Debug, Clone, Serialize)]
pub struct Evaluation {
    /// Output comparison at the same step.
    pub comparison: Comparison,
    /// States per unit, full (every unit whose states can be counted).
    pub states_full: BTreeMap<String, i64>,
    /// States per unit, reduced.
    pub states_reduced: BTreeMap<String, i64>,
    /// How each unit's states were counted ([`StateSource::describe`]).
    pub state_sources: BTreeMap<String, String>,
    /// Units whose continuous states cannot be counted (they declare no way to).
    pub states_unknown: Vec<String>,
}

/// Where a unit's number of continuous states comes from, best first.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum StateSource {
    /// The `proper` energy annotation's `statesVariable`: an output the unit sets to
    /// the states of its current configuration (so it follows a reduction).
    Annotation(String),
    /// The number of `<Unknown>`s in `ModelStructure/Derivatives` (FMI 2.0 §2.2.8: the
    /// continuous-state derivatives, required for Model Exchange and optional for
    /// Co-Simulation; a CS FMU that lists them declares its state count).
    Derivatives(usize),
    /// An output named `n_states` (the convention of `proper`'s units without an energy
    /// annotation, e.g. the Driver's PI state).
    Output(String),
}

impl StateSource {
    /// How a unit declares its continuous states, if it does.
    pub fn of(md: &ModelDescription) -> Option<StateSource> {
        if let Some(var) = md.energy().and_then(|e| e.states_variable.clone()) {
            return Some(StateSource::Annotation(var));
        }
        if let Some(list) = &md.model_structure.derivatives {
            return Some(StateSource::Derivatives(list.unknowns.len()));
        }
        md.variable(N_STATES)
            .filter(|v| v.causality() == Causality::Output)
            .map(|_| StateSource::Output(N_STATES.into()))
    }

    /// The count in a run of the unit `unit` (None if the variable has no value).
    pub fn count(&self, unit: &str, result: &RunResult) -> Option<i64> {
        match self {
            StateSource::Derivatives(n) => i64::try_from(*n).ok(),
            StateSource::Annotation(var) | StateSource::Output(var) => result
                .final_value(&format!("{unit}.{var}"))
                .filter(|v| v.is_finite() && *v >= 0.0)
                .map(|v| v.round() as i64),
        }
    }

    /// As shown in the report.
    pub fn describe(&self) -> String {
        match self {
            StateSource::Annotation(var) => format!("energy annotation statesVariable `{var}`"),
            StateSource::Derivatives(_) => "ModelStructure/Derivatives".into(),
            StateSource::Output(var) => format!("output `{var}`"),
        }
    }
}

/// The output a unit without an energy annotation may declare its state count in.
const N_STATES: &str = "n_states";

/// Runs the reduced system (with `fmus` replacing units) at the scenario's own step and
/// compares it with `full`.
pub fn evaluate(
    scenario: &Scenario,
    settings: &RunSettings,
    fmus: &BTreeMap<String, PathBuf>,
    full: &RunResult,
) -> Result<(Evaluation, RunResult), SimulationError> {
    let mut s = settings.clone();
    s.fmus = fmus.clone();
    let reduced = run(scenario, &s, &[], "reduced system")?;
    let comparison = compare(scenario.outputs_of_interest(), full, &reduced);
    let (state_sources, states_unknown) = state_sources(scenario);
    Ok((
        Evaluation {
            comparison,
            states_full: state_counts(scenario, full),
            states_reduced: state_counts(scenario, &reduced),
            state_sources,
            states_unknown,
        },
        reduced,
    ))
}

/// How each unit's states are counted ([`StateSource::describe`]), and the units whose
/// states cannot be counted.
pub fn state_sources(scenario: &Scenario) -> (BTreeMap<String, String>, Vec<String>) {
    let mut sources = BTreeMap::new();
    let mut unknown = Vec::new();
    for u in &scenario.units {
        match StateSource::of(&u.description) {
            Some(source) => {
                sources.insert(u.name.clone(), source.describe());
            }
            None => unknown.push(u.name.clone()),
        }
    }
    (sources, unknown)
}

/// Continuous-state counts per unit from a run: every unit that declares them
/// ([`StateSource`]), whether or not it has energy elements.
pub fn state_counts(scenario: &Scenario, result: &RunResult) -> BTreeMap<String, i64> {
    scenario
        .units
        .iter()
        .filter_map(|u| {
            let n = StateSource::of(&u.description)?.count(&u.name, result)?;
            Some((u.name.clone(), n))
        })
        .collect()
}

/// The units without continuous states in a count from [`state_counts`].
pub fn stateless_units(counts: &BTreeMap<String, i64>) -> BTreeSet<String> {
    counts
        .iter()
        .filter(|(_, n)| **n == 0)
        .map(|(u, _)| u.clone())
        .collect()
}
