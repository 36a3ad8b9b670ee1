//! The step search: the largest communication step of a ladder at which a system still
//! runs and its outputs of interest stay within a normalised-RMS tolerance of the full
//! model at its own step, with each unit's internal step kept at what its own dynamics
//! need.

use std::collections::{BTreeMap, BTreeSet};
use std::path::PathBuf;

use orchestrator::{RunResult, Value};
use serde::Serialize;

use super::EvaluationError;
use crate::compare::compare;
use crate::run::{RunSettings, run};
use crate::scenario::{Scenario, read_description};

/// Settings for communication step `h`: each unit with an `internal_step` parameter keeps
/// its own default internal step when `h` is at least that (rounded down so it divides
/// `h`), and steps once per communication step otherwise. So a large `h` saves master and
/// call overhead without forcing a stiff unit past its own stable step. Units in
/// `stateless` (no continuous states: nothing to integrate) step once per `h`.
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

/// The candidate communication steps of the step search (s).
pub const STEP_LADDER: [f64; 14] = [
    1e-5, 2e-5, 5e-5, 1e-4, 2e-4, 5e-4, 1e-3, 2e-3, 5e-3, 1e-2, 2e-2, 5e-2, 1e-1, 2e-1,
];

/// Result of the step search of one system.
#[derive(Debug, Clone, Serialize)]
pub struct AccurateStep {
    /// Largest internal step of the ladder that ran and stayed accurate (s).
    pub step: f64,
    /// Communication step used with it (s).
    pub communication_step: f64,
    /// Steps tried, with the outcome (`ok`, or why not).
    pub tried: Vec<(f64, String)>,
}

/// Finds the largest ladder step at which the system runs without failure or NaN and its
/// outputs of interest stay within `tolerance` normalised RMS of `reference`. That is an
/// accuracy criterion, not a stability test: a step at which the system runs stably but
/// drifts beyond the tolerance is refused (the reduced truck ran at 0.1 s and was
/// refused on NRMS 7.5e-2). The ladder is descended from the largest step; the first
/// success ends the search. It does not go below `floor` (the system file's step): a
/// system that runs there but misses the tolerance has a reduction error of its own,
/// which smaller steps do not remove (and they would take longest).
pub fn largest_accurate_step(
    scenario: &Scenario,
    base: &RunSettings,
    fmus: &BTreeMap<String, PathBuf>,
    stateless: &BTreeSet<String>,
    reference: &RunResult,
    tolerance: f64,
    floor: f64,
) -> Result<AccurateStep, EvaluationError> {
    let mut best = None;
    let mut tried = Vec::new();
    // From the largest step down: unstable large steps fail fast and cost few steps, and
    // the first success is the answer, so the expensive tiny steps are rarely run.
    for &h in STEP_LADDER.iter().rev() {
        let settings = settings_at_step(scenario, base, h, fmus, stateless);
        let outcome = match run(scenario, &settings, &[], &format!("step search at {h:e} s")) {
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
            Err(e @ crate::run::SimulationError::Interrupted { .. }) => return Err(e.into()),
            Err(e) => format!("failed: {}", one_line(&e.to_string())),
        };
        let ran = !outcome.starts_with("failed");
        let stop = best.is_some() || (ran && h <= floor * (1.0 + 1e-9));
        tried.push((h, outcome));
        if stop {
            break;
        }
    }
    let (step, communication_step) = best.ok_or_else(|| {
        let tried: Vec<String> = tried.iter().map(|(h, o)| format!("{h:e} s: {o}")).collect();
        EvaluationError::NoAccurateStep(format!(
            "{}: no step of the ladder down to the system file's {floor:e} s ran within the tolerance: {}",
            scenario.path.display(),
            tried.join("; ")
        ))
    })?;
    Ok(AccurateStep {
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
