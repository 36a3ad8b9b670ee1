//! The user-level operations behind `proper activity` and `proper reduce`: they run the
//! pipeline and write the report folder.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use orchestrator::RunResult;
use serde::Serialize;

use crate::compare::Comparison;
use crate::pipeline::{
    self, Evaluation, ReduceError, RunSettings, Scenario, StableStep, UnitReduction, Window,
};
use crate::ranking::{Ranking, Threshold};
use crate::report::{self, write_atomically};
use crate::target::Target;

/// Ranking of one scenario.
#[derive(Debug, Clone, Serialize)]
pub struct ScenarioRanking {
    /// Scenario name.
    pub scenario: String,
    /// System file.
    pub system: PathBuf,
    /// Window, if any.
    pub window: Option<Window>,
    /// The ranking.
    pub ranking: Ranking,
}

/// Per-element view over several scenarios.
#[derive(Debug, Clone, Serialize)]
pub struct CombinedElement {
    /// Element.
    pub element: String,
    /// Unit.
    pub unit: String,
    /// Activity index per scenario (%), in scenario order.
    pub activity_index: Vec<f64>,
    /// Kept at the threshold per scenario.
    pub kept: Vec<bool>,
    /// Kept in the combined reduction (kept if any scenario keeps it).
    pub kept_combined: bool,
}

/// The result of `proper activity`.
#[derive(Debug, Clone, Serialize)]
pub struct ActivityReport {
    /// One ranking per scenario.
    pub scenarios: Vec<ScenarioRanking>,
    /// Threshold used for the combined view (%).
    pub threshold: f64,
    /// Combined view (empty for one scenario).
    pub combined: Vec<CombinedElement>,
    /// Elements kept by some scenarios and eliminated by others.
    pub disagreements: Vec<String>,
}

/// Ranks every scenario; with several, combines them at `threshold`.
pub fn activity(
    systems: &[PathBuf],
    settings: &RunSettings,
    window: Option<Window>,
    threshold: Threshold,
) -> Result<ActivityReport, ReduceError> {
    let mut scenarios = Vec::new();
    for path in systems {
        let sc = Scenario::load(path)?;
        let (ranking, _) = pipeline::rank(&sc, settings, window)?;
        scenarios.push(ScenarioRanking {
            scenario: sc.name(),
            system: path.clone(),
            window,
            ranking,
        });
    }
    let (combined, disagreements) = combine(&scenarios, threshold);
    Ok(ActivityReport {
        scenarios,
        threshold: threshold.percent(),
        combined,
        disagreements,
    })
}

fn combine(
    scenarios: &[ScenarioRanking],
    threshold: Threshold,
) -> (Vec<CombinedElement>, Vec<String>) {
    if scenarios.len() < 2 {
        return (Vec::new(), Vec::new());
    }
    let mut names: BTreeMap<(String, String), ()> = BTreeMap::new();
    for s in scenarios {
        for e in &s.ranking.elements {
            names.insert((e.unit.clone(), e.element.clone()), ());
        }
    }
    let mut out = Vec::new();
    let mut disagreements = Vec::new();
    for (unit, element) in names.into_keys() {
        let mut index = Vec::new();
        let mut kept = Vec::new();
        for s in scenarios {
            let k = s.ranking.kept_count(threshold);
            let pos = s
                .ranking
                .elements
                .iter()
                .position(|e| e.element == element && e.unit == unit);
            index.push(
                pos.map(|p| s.ranking.elements[p].activity_index)
                    .unwrap_or(0.0),
            );
            kept.push(pos.is_some_and(|p| p < k));
        }
        let any = kept.iter().any(|k| *k);
        if any && !kept.iter().all(|k| *k) {
            disagreements.push(element.clone());
        }
        out.push(CombinedElement {
            element,
            unit,
            activity_index: index,
            kept,
            kept_combined: any,
        });
    }
    out.sort_by(|a, b| {
        let ma = a.activity_index.iter().copied().fold(0.0, f64::max);
        let mb = b.activity_index.iter().copied().fold(0.0, f64::max);
        mb.total_cmp(&ma).then_with(|| a.element.cmp(&b.element))
    });
    (out, disagreements)
}

/// Writes `ranking.csv`, `ranking.json` and `activity.png` (per scenario when several).
pub fn write_activity(report: &ActivityReport, out: &Path) -> Result<Vec<PathBuf>, ReduceError> {
    let mut files = Vec::new();
    let several = report.scenarios.len() > 1;
    for s in &report.scenarios {
        let prefix = if several {
            format!("{}-", s.scenario)
        } else {
            String::new()
        };
        let csv = out.join(format!("{prefix}ranking.csv"));
        write_atomically(&csv, report::ranking_csv(&s.ranking).as_bytes())?;
        let fig = out.join(format!("{prefix}activity.png"));
        report::activity_figure(&s.ranking, Some(report.threshold), &fig)?;
        files.extend([csv, fig]);
    }
    let json = out.join("ranking.json");
    write_atomically(
        &json,
        serde_json::to_string_pretty(report)
            .unwrap_or_default()
            .as_bytes(),
    )?;
    files.push(json);
    Ok(files)
}

/// How to reduce.
#[derive(Debug, Clone)]
pub struct ReduceOptions {
    /// Cumulative activity threshold (%), unless `auto`.
    pub threshold: Threshold,
    /// Accuracy targets: with targets, eliminate in activity order while they hold.
    pub targets: Vec<Target>,
    /// Activity window.
    pub window: Option<Window>,
    /// Run settings (stop time, step, overrides).
    pub settings: RunSettings,
    /// Search the largest stable step of both systems and time them there.
    pub stable_step_search: bool,
    /// Normalised RMS tolerance of the stable-step search.
    pub stable_step_tolerance: f64,
    /// Timing rounds (side by side, fastest kept).
    pub timing_rounds: usize,
    /// Elements the paper keeps (to list differences in the report).
    pub expected_kept: Vec<String>,
}

/// Timing of full vs reduced.
#[derive(Debug, Clone, Serialize)]
pub struct Timing {
    /// What was compared.
    pub setup: String,
    /// Internal/communication step of the full system (s).
    pub full_step: f64,
    /// Same for the reduced system (s).
    pub reduced_step: f64,
    /// Wall time of the full system (s), fastest of the rounds.
    pub full_s: f64,
    /// Wall time of the reduced system (s).
    pub reduced_s: f64,
    /// full / reduced.
    pub speedup: f64,
    /// Simulated time / wall time of the full system.
    pub full_real_time_factor: f64,
    /// Same for the reduced system.
    pub reduced_real_time_factor: f64,
}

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
    pub measured: Vec<(String, f64)>,
    /// Why it was not accepted (target broken or ill-posed).
    pub note: String,
}

/// The result of `proper reduce`.
#[derive(Debug, Clone, Serialize)]
pub struct ReduceReport {
    /// System file.
    pub system: PathBuf,
    /// Threshold (%), or None for an automatic search.
    pub threshold: Option<f64>,
    /// Targets of an automatic search.
    pub targets: Vec<String>,
    /// The ranking of the full system.
    pub ranking: Ranking,
    /// Elements eliminated by the selection (removable or not).
    pub eliminated: Vec<String>,
    /// Elements the selection would remove but the units cannot (no switch).
    pub not_removable: Vec<String>,
    /// Per unit regeneration.
    pub units: Vec<UnitReduction>,
    /// Elements removed in the end.
    pub removed: Vec<String>,
    /// Element counts (full, reduced).
    pub elements: (usize, usize),
    /// Comparison and state counts.
    pub evaluation: Evaluation,
    /// Expected-kept elements that we eliminate, with their activity index (%).
    pub differences_from_expected: Vec<(String, f64)>,
    /// Timings.
    pub timing: Vec<Timing>,
    /// Stable steps found (full, reduced).
    pub stable_steps: Option<(StableStep, StableStep)>,
    /// The reduced system file.
    pub reduced_system: PathBuf,
    /// Automatic search history.
    pub auto_steps: Vec<AutoStep>,
}

fn measure_targets(targets: &[Target], cmp: &Comparison) -> (bool, Vec<(String, f64)>) {
    let mut ok = true;
    let mut measured = Vec::new();
    for t in targets {
        match t.measure(cmp) {
            Some(v) => {
                ok &= t.holds(v);
                measured.push((t.text.clone(), v));
            }
            None => {
                ok = false;
                measured.push((t.text.clone(), f64::NAN));
            }
        }
    }
    (ok, measured)
}

/// Reduces a system and writes the reduced FMUs, `system.toml`, `report.md`,
/// `report.json` and figures into `out`.
pub fn reduce(
    system: &Path,
    options: &ReduceOptions,
    out: &Path,
) -> Result<ReduceReport, ReduceError> {
    let scenario = Scenario::load(system)?;
    for t in &options.targets {
        if !scenario.outputs_of_interest().contains(&t.variable) {
            return Err(ReduceError::Invalid(format!(
                "target '{}': {} is not among the outputs of interest of {} ({})",
                t.text,
                t.variable,
                system.display(),
                scenario.outputs_of_interest().join(", ")
            )));
        }
    }
    let (ranking, full) = pipeline::rank(&scenario, &options.settings, options.window)?;
    let mut auto_steps = Vec::new();
    let (selected, not_removable, eliminated) = if options.targets.is_empty() {
        let (sel, fixed) = pipeline::select(&ranking, options.threshold);
        let elim = ranking
            .eliminated(options.threshold)
            .iter()
            .map(|e| e.element.clone())
            .collect();
        (sel, fixed, elim)
    } else {
        let sel = auto_search(&scenario, &ranking, options, &full, out, &mut auto_steps)?;
        (sel.clone(), Vec::new(), sel.into_iter().collect())
    };

    let mut units = pipeline::regenerate_units(&scenario, &ranking, &selected, None, out)?;
    let reduced_system = pipeline::write_reduced_system(&scenario, &units, out)?;
    let fmus = pipeline::fmu_map(&units);
    let (evaluation, reduced) = pipeline::evaluate(&scenario, &options.settings, &fmus, &full)?;
    let removed: Vec<String> = units
        .iter()
        .flat_map(|u| u.removed.iter().cloned())
        .collect();
    let total = ranking.elements.len();

    let mut timing = Vec::new();
    let base_step = options
        .settings
        .step
        .unwrap_or(scenario.spec.experiment.step);
    let same = pipeline::RunSettings {
        fmus: BTreeMap::new(),
        ..options.settings.clone()
    };
    let reduced_settings = pipeline::RunSettings {
        fmus: fmus.clone(),
        ..options.settings.clone()
    };
    let (tf, tr) = pipeline::time_side_by_side(
        (&scenario, &same),
        (&scenario, &reduced_settings),
        options.timing_rounds,
    )?;
    let simulated = full.final_time - scenario.spec.experiment.start_time;
    timing.push(Timing {
        setup: "same step (the system file's)".into(),
        full_step: base_step,
        reduced_step: base_step,
        full_s: tf,
        reduced_s: tr,
        speedup: tf / tr,
        full_real_time_factor: simulated / tf,
        reduced_real_time_factor: simulated / tr,
    });
    let stable_steps = if options.stable_step_search {
        let stateless_full = pipeline::stateless_units(&evaluation.states_full);
        let stateless_reduced = pipeline::stateless_units(&evaluation.states_reduced);
        let sf = pipeline::largest_stable_step(
            &scenario,
            &options.settings,
            &BTreeMap::new(),
            &stateless_full,
            &full,
            options.stable_step_tolerance,
        )?;
        let sr = pipeline::largest_stable_step(
            &scenario,
            &options.settings,
            &fmus,
            &stateless_reduced,
            &full,
            options.stable_step_tolerance,
        )?;
        let a = pipeline::settings_at_step(
            &scenario,
            &options.settings,
            sf.step,
            &BTreeMap::new(),
            &stateless_full,
        );
        let b = pipeline::settings_at_step(
            &scenario,
            &options.settings,
            sr.step,
            &fmus,
            &stateless_reduced,
        );
        let (tf, tr) =
            pipeline::time_side_by_side((&scenario, &a), (&scenario, &b), options.timing_rounds)?;
        timing.push(Timing {
            setup: "each at its own largest stable step".into(),
            full_step: sf.step,
            reduced_step: sr.step,
            full_s: tf,
            reduced_s: tr,
            speedup: tf / tr,
            full_real_time_factor: simulated / tf,
            reduced_real_time_factor: simulated / tr,
        });
        // The regenerated FMUs suggest the step their reduced dynamics allow.
        units = pipeline::regenerate_units(
            &scenario,
            &ranking,
            &selected,
            Some(sr.communication_step),
            out,
        )?;
        Some((sf, sr))
    } else {
        None
    };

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

    let report = ReduceReport {
        system: system.to_path_buf(),
        threshold: options
            .targets
            .is_empty()
            .then_some(options.threshold.percent()),
        targets: options.targets.iter().map(|t| t.text.clone()).collect(),
        ranking,
        eliminated,
        not_removable,
        units,
        elements: (total, total - removed.len()),
        removed,
        evaluation,
        differences_from_expected,
        timing,
        stable_steps,
        reduced_system,
        auto_steps,
    };
    write_reduce_report(&report, &scenario, &full, &reduced, out)?;
    Ok(report)
}

/// Eliminates removable elements in increasing activity while every target holds;
/// returns the largest accepted removal set.
fn auto_search(
    scenario: &Scenario,
    ranking: &Ranking,
    options: &ReduceOptions,
    full: &RunResult,
    out: &Path,
    steps: &mut Vec<AutoStep>,
) -> Result<BTreeSet<String>, ReduceError> {
    let scratch = tempfile::tempdir().map_err(|e| ReduceError::Io {
        path: out.into(),
        detail: e.to_string(),
    })?;
    let mut accepted: BTreeSet<String> = BTreeSet::new();
    for e in ranking.elements.iter().rev().filter(|e| e.removable) {
        let mut trial = accepted.clone();
        trial.insert(e.element.clone());
        let units = pipeline::regenerate_units(scenario, ranking, &trial, None, scratch.path())?;
        let realized: BTreeSet<String> = units
            .iter()
            .flat_map(|u| u.removed.iter().cloned())
            .collect();
        if !realized.contains(&e.element) {
            let why = units
                .iter()
                .flat_map(|u| u.refused.iter())
                .find(|(n, _)| n == &e.element)
                .map(|(_, m)| m.clone())
                .unwrap_or_default();
            steps.push(AutoStep {
                removed_count: accepted.len(),
                added: e.element.clone(),
                meets_targets: false,
                measured: Vec::new(),
                note: format!("kept: ill-posed without it ({why})"),
            });
            continue;
        }
        let fmus = pipeline::fmu_map(&units);
        let outcome = pipeline::evaluate(scenario, &options.settings, &fmus, full);
        let (ok, measured, note) = match outcome {
            Ok((ev, _)) => {
                let (ok, m) = measure_targets(&options.targets, &ev.comparison);
                (
                    ok,
                    m,
                    if ok {
                        String::new()
                    } else {
                        "a target is broken".into()
                    },
                )
            }
            Err(err) => (
                false,
                Vec::new(),
                format!(
                    "run failed: {}",
                    err.to_string().lines().next().unwrap_or("")
                ),
            ),
        };
        steps.push(AutoStep {
            removed_count: trial.len(),
            added: e.element.clone(),
            meets_targets: ok,
            measured,
            note,
        });
        if !ok {
            break;
        }
        accepted = trial;
    }
    Ok(accepted)
}

fn fmt_num(x: f64) -> String {
    if x == 0.0 {
        "0".into()
    } else if x.abs() >= 1e4 || x.abs() < 1e-3 {
        format!("{x:.3e}")
    } else {
        format!("{x:.4}")
    }
}

fn write_reduce_report(
    r: &ReduceReport,
    scenario: &Scenario,
    full: &RunResult,
    reduced: &RunResult,
    out: &Path,
) -> Result<(), ReduceError> {
    write_atomically(
        &out.join("ranking.csv"),
        report::ranking_csv(&r.ranking).as_bytes(),
    )?;
    report::activity_figure(&r.ranking, r.threshold, &out.join("activity.png"))?;
    let names = scenario.outputs_of_interest().to_vec();
    report::overlay_figure(
        &names,
        full,
        reduced,
        "Full (black) vs reduced (red)",
        &out.join("full-vs-reduced.png"),
    )?;
    write_atomically(
        &out.join("report.json"),
        serde_json::to_string_pretty(r)
            .unwrap_or_default()
            .as_bytes(),
    )?;

    let mut md = String::new();
    md.push_str(&format!("# Reduction of `{}`\n\n", r.system.display()));
    match r.threshold {
        Some(t) => md.push_str(&format!(
            "MORA threshold: keep {t} % of the total activity ({} J).\n\n",
            fmt_num(r.ranking.total_j)
        )),
        None => md.push_str(&format!(
            "Automatic elimination in activity order with targets: {}.\n\n",
            r.targets.join(", ")
        )),
    }
    md.push_str(&format!(
        "Elements: **{} -> {}** ({} removed). Continuous states: **{} -> {}**.\n\n",
        r.elements.0,
        r.elements.1,
        r.removed.len(),
        r.evaluation.states_full.values().sum::<i64>(),
        r.evaluation.states_reduced.values().sum::<i64>()
    ));
    md.push_str("| unit | states full | states reduced |\n|---|---|---|\n");
    for (u, n) in &r.evaluation.states_full {
        md.push_str(&format!(
            "| {u} | {n} | {} |\n",
            r.evaluation.states_reduced.get(u).copied().unwrap_or(*n)
        ));
    }
    md.push_str("\n## Accuracy (reduced vs full, same step)\n\n| output | unit | RMS | max | NRMS | final full | final reduced | final rel. error |\n|---|---|---|---|---|---|---|---|\n");
    for o in &r.evaluation.comparison.outputs {
        let (shown, f) = report::display_unit(&o.unit);
        md.push_str(&format!(
            "| {} | {shown} | {} | {} | {:.3e} | {} | {} | {:.3} % |\n",
            o.name,
            fmt_num(o.rms * f),
            fmt_num(o.max_abs * f),
            o.nrms,
            fmt_num(o.final_full * f),
            fmt_num(o.final_reduced * f),
            100.0 * o.final_rel
        ));
    }
    for (n, why) in &r.evaluation.comparison.missing {
        md.push_str(&format!("\n- {n}: not compared ({why})"));
    }
    md.push_str("\n\n![full vs reduced](full-vs-reduced.png)\n\n## Speed\n\n| setup | step full (s) | step reduced (s) | wall full (s) | wall reduced (s) | speed-up | real-time factor full | reduced |\n|---|---|---|---|---|---|---|---|\n");
    for t in &r.timing {
        md.push_str(&format!(
            "| {} | {:e} | {:e} | {:.4} | {:.4} | **{:.2}x** | {:.0} | {:.0} |\n",
            t.setup,
            t.full_step,
            t.reduced_step,
            t.full_s,
            t.reduced_s,
            t.speedup,
            t.full_real_time_factor,
            t.reduced_real_time_factor
        ));
    }
    if let Some((sf, sr)) = &r.stable_steps {
        md.push_str("\nStable-step search (largest ladder step that runs and stays within the NRMS tolerance of the full model at its own step):\n\n");
        for (label, s) in [("full", sf), ("reduced", sr)] {
            let tried: Vec<String> = s.tried.iter().map(|(h, o)| format!("{h:e}: {o}")).collect();
            md.push_str(&format!(
                "- {label}: {:e} s (tried {})\n",
                s.step,
                tried.join("; ")
            ));
        }
    }
    md.push_str("\n## Removed elements\n\n");
    for u in &r.units {
        md.push_str(&format!(
            "- **{}**: {}\n",
            u.unit,
            if u.removed.is_empty() {
                "(none)".into()
            } else {
                u.removed.join(", ")
            }
        ));
        for (e, why) in &u.refused {
            md.push_str(&format!("  - kept {e}: {why}\n"));
        }
    }
    if !r.not_removable.is_empty() {
        md.push_str(&format!(
            "\nBelow the threshold but not removable (no removal switch): {}\n",
            r.not_removable.join(", ")
        ));
    }
    if !r.differences_from_expected.is_empty() {
        md.push_str("\n## Differences from the expected kept list\n\nThese elements are kept in the reference (paper) reduction but fall below the threshold in our measured ranking:\n\n| element | activity index (%) |\n|---|---|\n");
        for (e, ai) in &r.differences_from_expected {
            md.push_str(&format!("| {e} | {ai:.4e} |\n"));
        }
    } else if !r.removed.is_empty() {
        md.push_str("\nNo element of the expected kept list was removed.\n");
    }
    if !r.auto_steps.is_empty() {
        md.push_str("\n## Automatic search\n\n| # removed | added | meets targets | measured | note |\n|---|---|---|---|---|\n");
        for s in &r.auto_steps {
            let m: Vec<String> = s
                .measured
                .iter()
                .map(|(t, v)| format!("{t} = {v:.4e}"))
                .collect();
            md.push_str(&format!(
                "| {} | {} | {} | {} | {} |\n",
                s.removed_count,
                s.added,
                s.meets_targets,
                m.join("; "),
                s.note
            ));
        }
    }
    md.push_str("\n## Ranking\n\n![activity](activity.png)\n\n| rank | element | unit | kind | activity (J) | index (%) | cumulative (%) | removed |\n|---|---|---|---|---|---|---|---|\n");
    let removed: BTreeSet<&String> = r.removed.iter().collect();
    for e in &r.ranking.elements {
        md.push_str(&format!(
            "| {} | {} | {} | {} | {} | {:.4e} | {:.4} | {} |\n",
            e.rank,
            e.element,
            e.unit,
            e.kind,
            fmt_num(e.activity_j),
            e.activity_index,
            e.cumulative,
            if removed.contains(&e.element) {
                "yes"
            } else {
                ""
            }
        ));
    }
    md.push_str(&format!(
        "\nReduced system: `{}` (FMUs in `fmus/`).\n",
        r.reduced_system.display()
    ));
    write_atomically(&out.join("report.md"), md.as_bytes())
}
