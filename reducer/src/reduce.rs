//! `proper reduce`: the flow, step by step, and nothing else — scenario (loaded by the
//! caller) -> run -> ranking -> selection (threshold, or the automatic search) ->
//! regeneration -> evaluation (accuracy, states, timing, step search) -> report.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

use crate::error::ReduceError;
use crate::evaluation::step_search::{largest_accurate_step, settings_at_step};
use crate::evaluation::timing::{Side, time_side_by_side};
use crate::evaluation::tune::{Criterion, PairInputs, tune_pair};
use crate::evaluation::{evaluate, stateless_units};
use crate::ranking::{Ranking, Threshold};
use crate::regenerate::{
    RegenerateError, fmu_map, regenerate_units, removed, write_reduced_system,
};
use crate::report::{ReduceReport, write_reduce_report};
use crate::run::{RunSettings, Window, run_for_ranking};
use crate::scenario::Scenario;
use crate::selection::Selection;
use crate::target::Target;

/// How to reduce.
#[derive(Debug, Clone)]
pub struct ReduceOptions {
    /// Cumulative activity threshold (%), unless `auto`; `None` with patterns: only the
    /// patterns' elements go.
    pub threshold: Option<Threshold>,
    /// Element-name patterns to remove as well (`*`, `?`), with or without a threshold.
    pub remove: Vec<String>,
    /// Accuracy targets: with targets, eliminate in activity order while they hold.
    pub targets: Vec<Target>,
    /// Activity window.
    pub window: Option<Window>,
    /// Run settings (stop time, step, overrides).
    pub settings: RunSettings,
    /// Search the largest accurate step of both systems and time them there.
    pub step_search: bool,
    /// Normalised RMS tolerance of the step search (accuracy vs the full model).
    pub step_tolerance: f64,
    /// Timing rounds (side by side, fastest kept).
    pub timing_rounds: usize,
    /// Elements the paper keeps (to list differences in the report).
    pub expected_kept: Vec<String>,
    /// Search each system's cheapest faithful settings with this criterion, write them
    /// into `system.toml` and `full-tuned.toml`, and time them side by side.
    pub tune: Option<Criterion>,
    /// Move each removed resistance's dissipation onto a kept one on the same flow
    /// ([`crate::dissipation`]).
    pub preserve_dissipation: bool,
}

/// Reduces a scenario and writes the reduced FMUs, `system.toml`, `report.md`,
/// `report.json` and figures into `out`.
pub fn reduce(
    scenario: &Scenario,
    options: &ReduceOptions,
    out: &Path,
) -> Result<ReduceReport, ReduceError> {
    // The regenerated FMUs' paths are handed to runs that resolve relative paths against
    // the system file's folder: make them independent of it.
    let out = &std::path::absolute(out).map_err(|e| RegenerateError::Write {
        path: out.into(),
        detail: e.to_string(),
    })?;
    scenario.check_targets(&options.targets)?;
    if options.tune.is_some() {
        scenario
            .require_outputs_of_interest("proper reduce --tune")
            .map_err(crate::scenario::ScenarioError::Invalid)?;
    }
    scenario.check_element_names(&options.expected_kept)?;

    // Run and rank.
    let full = run_for_ranking(scenario, &options.settings, options.window)?;
    let ranking = Ranking::of_run(scenario, &full, options.window)?;

    // Select.
    let (selection, auto_steps) = if options.targets.is_empty() {
        let mut selection = match options.threshold {
            Some(t) => Selection::at_threshold(&ranking, t),
            None => Selection::default(),
        };
        selection
            .add_patterns(&ranking, &options.remove)
            .map_err(|m| ReduceError::from(crate::scenario::ScenarioError::Invalid(m)))?;
        (selection, Vec::new())
    } else {
        crate::auto::search(
            scenario,
            &ranking,
            &options.targets,
            &options.settings,
            &full,
        )?
    };

    // Regenerate.
    let mut units = regenerate_units(scenario, &ranking, &selection.removable, None, out)?;
    let fmus = fmu_map(&units);
    // The internal steps the reduced configurations accept, into every reduced run and
    // the reduced system file.
    let internal_steps = crate::fit::fit_internal_steps(scenario, &options.settings, &fmus)?;

    // Preserve dissipation: the removed resistances' losses onto kept ones on their flow.
    let (transfers, scale_set) = if options.preserve_dissipation {
        let vars = crate::dissipation::power_variables(scenario, &units);
        let powers = crate::run::run(
            scenario,
            &options.settings,
            &vars,
            "full system (element powers)",
        )?;
        crate::dissipation::plan(scenario, &units, &ranking, &powers)
            .map_err(ReduceError::Dissipation)?
    } else {
        (Vec::new(), Vec::new())
    };
    let reduced_base = crate::fit::with_fits(
        &RunSettings {
            set: options
                .settings
                .set
                .iter()
                .cloned()
                .chain(crate::dissipation::as_values(&scale_set))
                .collect(),
            ..options.settings.clone()
        },
        &internal_steps,
    );
    let base_step = options
        .settings
        .step
        .unwrap_or(scenario.spec.experiment.step);
    let note = format!(
        "dissipation preserved (proper reduce --preserve-dissipation): {}",
        transfers
            .iter()
            .map(|t| format!("{} -> {} ({:.3e} J)", t.from, t.to, t.energy_j))
            .collect::<Vec<_>>()
            .join(", ")
    );
    let reduced_system = if scale_set.is_empty() {
        write_reduced_system(scenario, &units, &internal_steps, out)?
    } else {
        crate::regenerate::write_system_file(
            scenario,
            &units,
            &internal_steps,
            Some(crate::regenerate::FileSettings {
                step: base_step,
                set: &scale_set,
                note: &note,
            }),
            &out.join("system.toml"),
        )?
    };

    // Evaluate: accuracy and states at the system file's step, then speed.
    let (evaluation, reduced) = evaluate(scenario, &reduced_base, &fmus, &full)?;
    let dissipation = if options.preserve_dissipation {
        let without_settings = crate::fit::with_fits(&options.settings, &internal_steps);
        let (without, _) = evaluate(scenario, &without_settings, &fmus, &full)?;
        Some(crate::report::DissipationReport {
            transfers,
            without: without.comparison,
        })
    } else {
        None
    };
    let removed = removed(&units);
    let total = ranking.elements.len();
    let simulated = full.final_time - scenario.spec.experiment.start_time;
    let same = RunSettings {
        fmus: BTreeMap::new(),
        ..options.settings.clone()
    };
    let reduced_settings = RunSettings {
        fmus: fmus.clone(),
        ..reduced_base.clone()
    };
    let mut timing = vec![time_side_by_side(
        scenario,
        "same step (the system file's)",
        Side {
            settings: &same,
            step: base_step,
        },
        Side {
            settings: &reduced_settings,
            step: base_step,
        },
        options.timing_rounds,
        simulated,
    )?];
    let mut step_search_note = None;
    let accurate_steps = if options.step_search {
        let stateless_full = stateless_units(&evaluation.states_full);
        let stateless_reduced = stateless_units(&evaluation.states_reduced);
        let none = BTreeMap::new();
        let search = |base, fmus, stateless| {
            largest_accurate_step(
                scenario,
                base,
                fmus,
                stateless,
                &full,
                options.step_tolerance,
                base_step,
            )
        };
        let sf = search(&options.settings, &none, &stateless_full)?;
        match search(&reduced_base, &fmus, &stateless_reduced) {
            Ok(sr) => {
                let a =
                    settings_at_step(scenario, &options.settings, sf.step, &none, &stateless_full);
                let b =
                    settings_at_step(scenario, &reduced_base, sr.step, &fmus, &stateless_reduced);
                timing.push(time_side_by_side(
                    scenario,
                    "each at its own largest accurate step",
                    Side {
                        settings: &a,
                        step: sf.step,
                    },
                    Side {
                        settings: &b,
                        step: sr.step,
                    },
                    options.timing_rounds,
                    simulated,
                )?);
                // The regenerated FMUs suggest the step their reduced dynamics allow.
                units = regenerate_units(
                    scenario,
                    &ranking,
                    &selection.removable,
                    Some(sr.communication_step),
                    out,
                )?;
                Some((sf, sr))
            }
            // A reduction less accurate than the tolerance at the file's own step has no
            // accurate step: reported, the rest of the report stands.
            Err(crate::evaluation::EvaluationError::NoAccurateStep(why)) => {
                step_search_note = Some(format!(
                    "reduced system: {why} (--step-tolerance {:e})",
                    options.step_tolerance
                ));
                None
            }
            Err(e) => return Err(e.into()),
        }
    } else {
        None
    };

    // The cheapest faithful settings of both systems.
    let tuned = match &options.tune {
        Some(criterion) => {
            let stateless_full = stateless_units(&evaluation.states_full);
            let stateless_reduced = stateless_units(&evaluation.states_reduced);
            let pair = tune_pair(
                scenario,
                PairInputs {
                    settings: &options.settings,
                    reduced_settings: &reduced_base,
                    reduced_extra: &scale_set,
                    internal_steps: &internal_steps,
                    fmus: &fmus,
                    units: &units,
                    stateless: (&stateless_full, &stateless_reduced),
                    references: (&full, &reduced),
                    rounds: options.timing_rounds,
                    simulated,
                },
                criterion,
                out,
            )
            .map_err(|e| match e {
                crate::evaluation::tune::TuneError::Evaluation(e) => ReduceError::from(e),
                crate::evaluation::tune::TuneError::Write(e) => ReduceError::from(e),
            })?;
            timing.push(pair.timing.clone());
            Some(pair)
        }
        None => None,
    };

    // Report.
    let removed_set: BTreeSet<&String> = removed.iter().collect();
    let differences_from_expected = options
        .expected_kept
        .iter()
        .filter(|e| removed_set.contains(e))
        .map(|e| {
            (
                e.clone(),
                ranking.get(e).map(|r| r.activity_index).unwrap_or(f64::NAN),
            )
        })
        .collect();
    let expected: BTreeSet<&String> = options.expected_kept.iter().collect();
    let kept_not_expected = if expected.is_empty() {
        Vec::new()
    } else {
        ranking
            .elements
            .iter()
            .filter(|e| !removed_set.contains(&e.element) && !expected.contains(&e.element))
            .map(|e| (e.element.clone(), e.activity_index))
            .collect()
    };
    let report = ReduceReport {
        system: scenario.path.clone(),
        threshold: options
            .threshold
            .filter(|_| options.targets.is_empty())
            .map(Threshold::percent),
        removed_by_pattern: options.remove.clone(),
        display_units: scenario.spec.display_units.clone(),
        internal_steps,
        targets: options.targets.iter().map(|t| t.text.clone()).collect(),
        ranking,
        eliminated: selection.eliminated,
        not_removable: selection.not_removable,
        units,
        elements: (total, total - removed.len()),
        removed,
        evaluation,
        expected_kept: options.expected_kept.clone(),
        differences_from_expected,
        kept_not_expected,
        timing,
        accurate_steps,
        step_search_note,
        reduced_system,
        auto_steps,
        tuned,
        dissipation,
    };
    write_reduce_report(
        &report,
        scenario.outputs_of_interest(),
        &full,
        &reduced,
        out,
    )?;
    Ok(report)
}
