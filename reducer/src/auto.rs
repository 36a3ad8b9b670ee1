//! The automatic search (`proper reduce --auto`): removable elements are eliminated in
//! increasing activity, each trial set regenerated and evaluated, while every accuracy
//! target holds; the largest accepted set is the selection. Above [`LINEAR_LIMIT`]
//! candidates the largest accepted prefix of the activity order is found by bisection.
//! It runs over the selection and evaluation steps in a scratch folder; nothing of it is
//! kept but its history.

use std::collections::BTreeSet;

use orchestrator::RunResult;
use serde::Serialize;

use crate::compare::Comparison;
use crate::evaluation::evaluate;
use crate::ranking::Ranking;
use crate::regenerate::{RegenerateError, fmu_map, regenerate_units, removed};
use crate::run::RunSettings;
use crate::scenario::Scenario;
use crate::selection::Selection;
use crate::target::Target;

/// One model of the automatic search.
#[derive(Debug, Clone, Serialize)]
pub struct AutoStep {
    /// Number of elements removed.
    pub removed_count: usize,
    /// The element added to the removal set at this step.
    pub added: String,
    /// Whether every target held.
    pub meets_targets: bool,
    /// Target values measured.
    pub measured: Vec<Measured>,
    /// Why it was not accepted (target broken or ill-posed).
    pub note: String,
    /// The threshold this model corresponds to: the cumulative activity index (%) of
    /// the elements it keeps.
    pub kept_percent: f64,
    /// Elements it keeps (of every element ranked).
    pub elements_kept: usize,
    /// Its worst normalised RMS error on the outputs of interest (None: not run or not
    /// comparable).
    pub worst_nrms: Option<f64>,
    /// Wall time of its run (s), one run: an indication, not a side-by-side timing.
    pub wall_s: Option<f64>,
}

/// The threshold and element count of a model keeping all but `removed`.
fn kept_share(ranking: &Ranking, removed: &[String]) -> (f64, usize) {
    let gone: f64 = removed
        .iter()
        .filter_map(|e| ranking.get(e))
        .map(|e| e.activity_index)
        .sum();
    (
        (100.0 - gone).clamp(0.0, 100.0),
        ranking.elements.len() - removed.len(),
    )
}

/// One target's value in one model of the search.
#[derive(Debug, Clone, Serialize)]
pub struct Measured {
    /// The target as written.
    pub target: String,
    /// The value (SI, or a fraction for relative metrics); NaN when not comparable.
    pub value: f64,
    /// The value and the bound in the target's unit, e.g.
    /// `VehiclePitch.speed rms = 1.4530e-1 mph (bound 0.2 mph)`.
    pub shown: String,
}

fn measure_targets(targets: &[Target], cmp: &Comparison) -> (bool, Vec<Measured>) {
    let mut ok = true;
    let mut measured = Vec::new();
    for t in targets {
        let unit = cmp.get(&t.variable).map(|o| o.unit.as_str()).unwrap_or("");
        let value = t.measure(cmp);
        ok &= value.is_some_and(|v| t.holds(v));
        let value = value.unwrap_or(f64::NAN);
        measured.push(Measured {
            target: t.text.clone(),
            value,
            shown: t.show(value, unit),
        });
    }
    (ok, measured)
}

/// Above this many removable elements the search bisects the activity order instead of
/// trying one more element at a time.
pub const LINEAR_LIMIT: usize = 60;

/// The outcome of one trial removal set.
struct Trial {
    ok: bool,
    measured: Vec<Measured>,
    note: String,
    removed: usize,
    kept_percent: f64,
    elements_kept: usize,
    worst_nrms: Option<f64>,
    wall_s: Option<f64>,
}

/// Fits the internal steps the regenerated `units` accept, runs and measures.
fn try_units(
    scenario: &Scenario,
    ranking: &Ranking,
    units: &[crate::regenerate::UnitReduction],
    targets: &[Target],
    settings: &RunSettings,
    full: &RunResult,
) -> Trial {
    let fmus = fmu_map(units);
    let (kept_percent, elements_kept) = kept_share(ranking, &removed(units));
    let removed = removed(units).len();
    let run = crate::fit::fit_internal_steps(scenario, settings, &fmus).and_then(|fits| {
        evaluate(
            scenario,
            &crate::fit::with_fits(settings, &fits),
            &fmus,
            full,
        )
    });
    match run {
        Ok((ev, run)) => {
            let (ok, measured) = measure_targets(targets, &ev.comparison);
            Trial {
                ok,
                measured,
                note: if ok {
                    String::new()
                } else {
                    "a target is broken".into()
                },
                removed,
                kept_percent,
                elements_kept,
                worst_nrms: ev.comparison.worst_nrms(),
                wall_s: Some(run.wall_time),
            }
        }
        Err(err) => Trial {
            ok: false,
            measured: Vec::new(),
            note: format!(
                "run failed: {}",
                err.to_string().lines().next().unwrap_or("")
            ),
            removed,
            kept_percent,
            elements_kept,
            worst_nrms: None,
            wall_s: None,
        },
    }
}

/// Over many candidates: the largest prefix of the activity order (least active first)
/// that meets the targets, by bisection (about log2 n trial models instead of n; it
/// assumes the error grows with the prefix, and every trial is in the history).
fn bisect(
    scenario: &Scenario,
    ranking: &Ranking,
    candidates: &[String],
    targets: &[Target],
    settings: &RunSettings,
    full: &RunResult,
    scratch: &std::path::Path,
) -> Result<(Selection, Vec<AutoStep>), RegenerateError> {
    let mut steps = Vec::new();
    let (mut lo, mut hi) = (0, candidates.len());
    // After a Ctrl-C every trial would be interrupted: stop trying (the caller's next
    // run reports the interrupt).
    while lo < hi && !settings.interrupted() {
        let mid = (lo + hi).div_ceil(2);
        let set: BTreeSet<String> = candidates[..mid].iter().cloned().collect();
        let units = regenerate_units(scenario, ranking, &set, None, scratch)?;
        let t = try_units(scenario, ranking, &units, targets, settings, full);
        steps.push(AutoStep {
            removed_count: t.removed,
            added: candidates[mid - 1].clone(),
            meets_targets: t.ok,
            measured: t.measured,
            note: format!(
                "the {mid} least active of {} (bisection){}{}",
                candidates.len(),
                if t.note.is_empty() { "" } else { ": " },
                t.note
            ),
            kept_percent: t.kept_percent,
            elements_kept: t.elements_kept,
            worst_nrms: t.worst_nrms,
            wall_s: t.wall_s,
        });
        if t.ok {
            lo = mid;
        } else {
            hi = mid - 1;
        }
    }
    let set: BTreeSet<String> = candidates[..lo].iter().cloned().collect();
    Ok((Selection::of_set(set), steps))
}

/// Eliminates removable elements in increasing activity while every target holds;
/// returns the largest accepted removal set and the history of the search.
pub fn search(
    scenario: &Scenario,
    ranking: &Ranking,
    targets: &[Target],
    settings: &RunSettings,
    full: &RunResult,
) -> Result<(Selection, Vec<AutoStep>), RegenerateError> {
    let scratch = tempfile::tempdir().map_err(|e| RegenerateError::Write {
        path: std::env::temp_dir(),
        detail: e.to_string(),
    })?;
    let candidates: Vec<String> = ranking
        .elements
        .iter()
        .rev()
        .filter(|e| e.removable)
        .map(|e| e.element.clone())
        .collect();
    if candidates.len() > LINEAR_LIMIT {
        return bisect(
            scenario,
            ranking,
            &candidates,
            targets,
            settings,
            full,
            scratch.path(),
        );
    }
    let mut steps = Vec::new();
    let mut accepted: BTreeSet<String> = BTreeSet::new();
    for element in &candidates {
        if settings.interrupted() {
            break;
        }
        let mut trial = accepted.clone();
        trial.insert(element.clone());
        let units = regenerate_units(scenario, ranking, &trial, None, scratch.path())?;
        if !removed(&units).contains(element) {
            let why = units
                .iter()
                .flat_map(|u| u.refused.iter())
                .find(|(n, _)| n == element)
                .map(|(_, m)| m.clone())
                .unwrap_or_default();
            let (kept_percent, elements_kept) = kept_share(ranking, &removed(&units));
            steps.push(AutoStep {
                removed_count: accepted.len(),
                added: element.clone(),
                meets_targets: false,
                measured: Vec::new(),
                note: format!("kept: ill-posed without it ({why})"),
                kept_percent,
                elements_kept,
                worst_nrms: None,
                wall_s: None,
            });
            continue;
        }
        let t = try_units(scenario, ranking, &units, targets, settings, full);
        let ok = t.ok;
        steps.push(AutoStep {
            removed_count: trial.len(),
            added: element.clone(),
            meets_targets: t.ok,
            measured: t.measured,
            note: t.note,
            kept_percent: t.kept_percent,
            elements_kept: t.elements_kept,
            worst_nrms: t.worst_nrms,
            wall_s: t.wall_s,
        });
        if !ok {
            break;
        }
        accepted = trial;
    }
    Ok((Selection::of_set(accepted), steps))
}
