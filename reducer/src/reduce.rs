//! `proper reduce`: the flow, step by step, and nothing else — scenario (loaded by the
//! caller) -> run -> ranking -> selection (threshold, or the automatic search; the
//! load-bearing check) -> regeneration -> evaluation (accuracy, states) -> speed (timing,
//! step search, tuning) -> report. Each step is a function taking what the steps before
//! it produced ([`Full`], [`Chosen`], [`Reduced`], [`Evaluated`], [`Speed`]); only the
//! scenario, the options and the output folder ([`Flow`]) are common to all.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use orchestrator::RunResult;

use crate::auto::AutoStep;
use crate::dissipation::Transfer;
use crate::error::ReduceError;
use crate::evaluation::step_search::{AccurateStep, largest_accurate_step, settings_at_step};
use crate::evaluation::timing::{Side, Timing, time_side_by_side};
use crate::evaluation::tune::{Criterion, PairInputs, TunedPair, tune_pair};
use crate::evaluation::{Evaluation, EvaluationError, evaluate, stateless_units};
use crate::fit::StepFit;
use crate::loaded::LoadedElement;
use crate::ranking::{Ranking, Threshold};
use crate::regenerate::{
    RegenerateError, UnitReduction, fmu_map, regenerate_units, removed, write_reduced_system,
};
use crate::report::{DissipationReport, ReduceReport, write_reduce_report};
use crate::run::{RunSettings, Window};
use crate::scenario::{Scenario, ScenarioError};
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
    /// Keep the selected elements that carry load or that the scenario never exercised
    /// ([`crate::loaded`]) instead of only warning about them.
    pub keep_loaded: bool,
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
    let out = std::path::absolute(out).map_err(|e| RegenerateError::Write {
        path: out.into(),
        detail: e.to_string(),
    })?;
    scenario.check_targets(&options.targets)?;
    scenario.check_element_names(&options.expected_kept)?;
    if options.tune.is_some() {
        scenario
            .require_outputs_of_interest("proper reduce --tune")
            .map_err(ScenarioError::Invalid)?;
    }
    let flow = Flow {
        scenario,
        options,
        out: &out,
    };
    let full = flow.run_and_rank()?;
    let chosen = flow.select(&full)?;
    let reduced = flow.regenerate(&full, &chosen)?;
    let evaluated = flow.evaluate(&full, &reduced)?;
    let speed = flow.speed(&full, &chosen, &reduced, &evaluated)?;
    flow.report(full, chosen, reduced, evaluated, speed)
}

/// What every step shares: the scenario, the options, the (absolute) output folder.
struct Flow<'a> {
    scenario: &'a Scenario,
    options: &'a ReduceOptions,
    out: &'a Path,
}

/// The full system's run and its ranking.
struct Full {
    run: RunResult,
    ranking: Ranking,
}

/// The selection, the automatic search's history, and the load-bearing elements found
/// among the selected ones.
struct Chosen {
    selection: Selection,
    auto_steps: Vec<AutoStep>,
    /// Wall time of a plain full run (the automatic search's speed-up reference).
    reference_wall_s: Option<f64>,
    loaded: Vec<LoadedElement>,
}

/// The reduced system: regenerated units, the internal steps they accept, the settings
/// of its runs, the dissipation transfers, its system file.
struct Reduced {
    units: Vec<UnitReduction>,
    fmus: BTreeMap<String, PathBuf>,
    internal_steps: Vec<StepFit>,
    /// Run settings of the reduced system (fitted steps, dissipation scales).
    base: RunSettings,
    transfers: Vec<Transfer>,
    scale_set: Vec<(String, f64)>,
    system_file: PathBuf,
}

/// The reduced system against the full one at the system file's step.
struct Evaluated {
    evaluation: Evaluation,
    run: RunResult,
    dissipation: Option<DissipationReport>,
}

/// Wall times, accurate steps, tuned settings; the units regenerated with the step they
/// suggest when the step search found one.
struct Speed {
    timing: Vec<Timing>,
    accurate_steps: Option<(AccurateStep, AccurateStep)>,
    step_search_note: Option<String>,
    tuned: Option<TunedPair>,
    units: Option<Vec<UnitReduction>>,
}

impl Flow<'_> {
    fn base_step(&self) -> f64 {
        self.options
            .settings
            .step
            .unwrap_or(self.scenario.spec.experiment.step)
    }

    /// Runs the full system (recording what the ranking and the load-bearing check read)
    /// and ranks its elements.
    fn run_and_rank(&self) -> Result<Full, ReduceError> {
        let mut extra = crate::run::ranking_variables(self.scenario, self.options.window);
        extra.extend(crate::loaded::recorded(self.scenario));
        let run = crate::run::run(self.scenario, &self.options.settings, &extra, "full system")?;
        let ranking = Ranking::of_run(self.scenario, &run, self.options.window)?;
        Ok(Full { run, ranking })
    }

    /// The threshold and patterns, or the automatic search; then the selected elements
    /// that carry load, kept with `keep_loaded`.
    fn select(&self, full: &Full) -> Result<Chosen, ReduceError> {
        let o = self.options;
        let (mut selection, auto_steps, reference_wall_s) = if o.targets.is_empty() {
            let mut selection = match o.threshold {
                Some(t) => Selection::at_threshold(&full.ranking, t),
                None => Selection::default(),
            };
            selection
                .add_patterns(&full.ranking, &o.remove)
                .map_err(|m| ReduceError::from(ScenarioError::Invalid(m)))?;
            (selection, Vec::new(), None)
        } else {
            let (selection, steps) = crate::auto::search(
                self.scenario,
                &full.ranking,
                &o.targets,
                &o.settings,
                &full.run,
            )?;
            // The search's runs record the outputs of interest only: so does this one.
            let reference = crate::run::run(
                self.scenario,
                &o.settings,
                &[],
                "full system (speed-up reference)",
            )?;
            (selection, steps, Some(reference.wall_time))
        };
        let mut loaded = crate::loaded::check(self.scenario, &full.run, &selection.removable);
        if o.keep_loaded {
            for l in &mut loaded {
                selection.removable.remove(&l.element);
                l.kept = true;
            }
        }
        Ok(Chosen {
            selection,
            auto_steps,
            reference_wall_s,
            loaded,
        })
    }

    /// Regenerates the units, fits their internal steps, plans the dissipation
    /// transfers, writes the reduced system file.
    fn regenerate(&self, full: &Full, chosen: &Chosen) -> Result<Reduced, ReduceError> {
        let (scenario, o) = (self.scenario, self.options);
        let units = regenerate_units(
            scenario,
            &full.ranking,
            &chosen.selection.removable,
            None,
            self.out,
        )?;
        let fmus = fmu_map(&units);
        // The internal steps the reduced configurations accept, into every reduced run and
        // the reduced system file.
        let internal_steps = crate::fit::fit_internal_steps(scenario, &o.settings, &fmus)?;
        // Preserve dissipation: the removed resistances' losses onto kept ones on their flow.
        let (transfers, scale_set) = if o.preserve_dissipation {
            let vars = crate::dissipation::power_variables(scenario, &units);
            let powers =
                crate::run::run(scenario, &o.settings, &vars, "full system (element powers)")?;
            crate::dissipation::plan(scenario, &units, &full.ranking, &powers)
                .map_err(ReduceError::Dissipation)?
        } else {
            (Vec::new(), Vec::new())
        };
        let base = crate::fit::with_fits(
            &RunSettings {
                set: o
                    .settings
                    .set
                    .iter()
                    .cloned()
                    .chain(crate::dissipation::as_values(&scale_set))
                    .collect(),
                ..o.settings.clone()
            },
            &internal_steps,
        );
        let system_file = if scale_set.is_empty() {
            write_reduced_system(scenario, &units, &internal_steps, self.out)?
        } else {
            let note = format!(
                "dissipation preserved (proper reduce --preserve-dissipation): {}",
                transfers
                    .iter()
                    .map(|t| format!("{} -> {} ({:.3e} J)", t.from, t.to, t.energy_j))
                    .collect::<Vec<_>>()
                    .join(", ")
            );
            crate::regenerate::write_system_file(
                scenario,
                &units,
                &internal_steps,
                Some(crate::regenerate::FileSettings {
                    step: self.base_step(),
                    set: &scale_set,
                    note: &note,
                }),
                &self.out.join("system.toml"),
            )?
        };
        Ok(Reduced {
            units,
            fmus,
            internal_steps,
            base,
            transfers,
            scale_set,
            system_file,
        })
    }

    /// Accuracy and states at the system file's step (and without the dissipation
    /// transfers, when there are some).
    fn evaluate(&self, full: &Full, reduced: &Reduced) -> Result<Evaluated, ReduceError> {
        let (evaluation, run) = evaluate(self.scenario, &reduced.base, &reduced.fmus, &full.run)?;
        let dissipation = if self.options.preserve_dissipation {
            let without_settings =
                crate::fit::with_fits(&self.options.settings, &reduced.internal_steps);
            let (without, _) =
                evaluate(self.scenario, &without_settings, &reduced.fmus, &full.run)?;
            Some(DissipationReport {
                transfers: reduced.transfers.clone(),
                without: without.comparison,
            })
        } else {
            None
        };
        Ok(Evaluated {
            evaluation,
            run,
            dissipation,
        })
    }

    /// Both systems timed side by side at the file's step, at each one's largest
    /// accurate step, and at each one's cheapest faithful settings.
    fn speed(
        &self,
        full: &Full,
        chosen: &Chosen,
        reduced: &Reduced,
        evaluated: &Evaluated,
    ) -> Result<Speed, ReduceError> {
        let (scenario, o) = (self.scenario, self.options);
        let base_step = self.base_step();
        let simulated = full.run.final_time - scenario.spec.experiment.start_time;
        let same = RunSettings {
            fmus: BTreeMap::new(),
            ..o.settings.clone()
        };
        let reduced_settings = RunSettings {
            fmus: reduced.fmus.clone(),
            ..reduced.base.clone()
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
            o.timing_rounds,
            simulated,
        )?];
        let ev = &evaluated.evaluation;
        let stateless_full = stateless_units(&ev.states_full);
        let stateless_reduced = stateless_units(&ev.states_reduced);
        let mut step_search_note = None;
        let mut units = None;
        let accurate_steps = if o.step_search {
            let none = BTreeMap::new();
            let search = |base, fmus, stateless| {
                largest_accurate_step(
                    scenario,
                    base,
                    fmus,
                    stateless,
                    &full.run,
                    o.step_tolerance,
                    base_step,
                )
            };
            let sf = search(&o.settings, &none, &stateless_full)?;
            match search(&reduced.base, &reduced.fmus, &stateless_reduced) {
                Ok(sr) => {
                    let a =
                        settings_at_step(scenario, &o.settings, sf.step, &none, &stateless_full);
                    let b = settings_at_step(
                        scenario,
                        &reduced.base,
                        sr.step,
                        &reduced.fmus,
                        &stateless_reduced,
                    );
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
                        o.timing_rounds,
                        simulated,
                    )?);
                    // The regenerated FMUs suggest the step their reduced dynamics allow.
                    units = Some(regenerate_units(
                        scenario,
                        &full.ranking,
                        &chosen.selection.removable,
                        Some(sr.communication_step),
                        self.out,
                    )?);
                    Some((sf, sr))
                }
                // A reduction less accurate than the tolerance at the file's own step has no
                // accurate step: reported, the rest of the report stands.
                Err(EvaluationError::NoAccurateStep(why)) => {
                    step_search_note = Some(format!(
                        "reduced system: {why} (--step-tolerance {:e})",
                        o.step_tolerance
                    ));
                    None
                }
                Err(e) => return Err(e.into()),
            }
        } else {
            None
        };
        // The cheapest faithful settings of both systems.
        let tuned = match &o.tune {
            Some(criterion) => {
                let pair = tune_pair(
                    scenario,
                    PairInputs {
                        settings: &o.settings,
                        reduced_settings: &reduced.base,
                        reduced_extra: &reduced.scale_set,
                        internal_steps: &reduced.internal_steps,
                        fmus: &reduced.fmus,
                        units: units.as_deref().unwrap_or(&reduced.units),
                        stateless: (&stateless_full, &stateless_reduced),
                        references: (&full.run, &evaluated.run),
                        rounds: o.timing_rounds,
                        simulated,
                    },
                    criterion,
                    self.out,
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
        Ok(Speed {
            timing,
            accurate_steps,
            step_search_note,
            tuned,
            units,
        })
    }

    /// The report of everything above, written into the folder.
    fn report(
        &self,
        full: Full,
        chosen: Chosen,
        reduced: Reduced,
        evaluated: Evaluated,
        speed: Speed,
    ) -> Result<ReduceReport, ReduceError> {
        let o = self.options;
        let Full { run, ranking } = full;
        let units = speed.units.unwrap_or(reduced.units);
        let removed = removed(&units);
        let total = ranking.elements.len();
        let removed_set: BTreeSet<&String> = removed.iter().collect();
        let differences_from_expected = o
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
        let expected: BTreeSet<&String> = o.expected_kept.iter().collect();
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
        // An element the units refused to remove is not removed: no warning about it.
        let loaded = chosen
            .loaded
            .into_iter()
            .filter(|l| l.kept || removed_set.contains(&l.element))
            .collect();
        let accuracy_curve = crate::report::curve::points(
            &ranking,
            &chosen.auto_steps,
            chosen.reference_wall_s,
            &removed,
            &evaluated.evaluation,
            speed.timing.first(),
        );
        let report = ReduceReport {
            system: self.scenario.path.clone(),
            threshold: o
                .threshold
                .filter(|_| o.targets.is_empty())
                .map(Threshold::percent),
            removed_by_pattern: o.remove.clone(),
            display_units: self.scenario.spec.display_units.clone(),
            internal_steps: reduced.internal_steps,
            targets: o.targets.iter().map(|t| t.text.clone()).collect(),
            ranking,
            eliminated: chosen.selection.eliminated,
            not_removable: chosen.selection.not_removable,
            units,
            elements: (total, total - removed.len()),
            removed,
            evaluation: evaluated.evaluation,
            expected_kept: o.expected_kept.clone(),
            differences_from_expected,
            kept_not_expected,
            timing: speed.timing,
            accurate_steps: speed.accurate_steps,
            step_search_note: speed.step_search_note,
            reduced_system: reduced.system_file,
            auto_steps: chosen.auto_steps,
            tuned: speed.tuned,
            dissipation: evaluated.dissipation,
            loaded,
            accuracy_curve,
        };
        write_reduce_report(
            &report,
            self.scenario.outputs_of_interest(),
            &run,
            &evaluated.run,
            self.out,
        )?;
        Ok(report)
    }
}
