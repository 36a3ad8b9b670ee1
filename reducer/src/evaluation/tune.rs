//! The cheapest faithful settings of a system: the communication step and every unit's
//! internal scheme (a layer unit's `integrator`, `rtol`; each unit's `internal_step`)
//! at which the system still meets the accuracy criterion against a tight reference,
//! and runs fastest. Candidates: the fixed-step schemes at each unit's own internal step
//! (as [`super::step_search`]), and the layer units on the implicit scheme at a ladder
//! of tolerances; for each, the communication step ladder is descended from the largest
//! step and the first step that meets the criterion is the candidate's; the fastest
//! candidate (wall time of one run; the report then times the winners side by side) wins.
//! Every layer unit gets the same scheme and tolerance (a per-unit search would multiply
//! the runs).

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use orchestrator::{RunResult, Value};
use serde::Serialize;

use super::EvaluationError;
use super::step_search::settings_at_step;
use super::timing::{Side, time_side_by_side};
use crate::compare::{Comparison, compare};
use crate::regenerate::{FileSettings, RegenerateError, UnitReduction, write_system_file};
use crate::run::{RunSettings, run};
use crate::scenario::{Scenario, read_description};

/// The accuracy criterion of a tuned setup against its reference.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Criterion {
    /// Largest normalised RMS error of every output of interest (fraction).
    pub nrms: f64,
    /// Largest error of the final value of each cumulative output (fuel), relative to
    /// its final value (fraction).
    pub final_rel: f64,
    /// Outputs whose final value is checked with `final_rel` (fuel mass).
    pub final_outputs: &'static [&'static str],
}

impl Default for Criterion {
    /// NRMS 2 % on each output of interest, fuel within 0.1 % (issue 10).
    fn default() -> Self {
        Criterion {
            nrms: 0.02,
            final_rel: 1e-3,
            final_outputs: &["fuel"],
        }
    }
}

impl Criterion {
    /// Whether `cmp` meets the criterion; the reason if not.
    pub fn check(&self, cmp: &Comparison) -> Result<f64, String> {
        let worst = cmp
            .worst_nrms()
            .ok_or("outputs of interest not comparable (non-finite or missing)")?;
        if worst > self.nrms {
            return Err(format!("worst NRMS {worst:.3e} > {:e}", self.nrms));
        }
        for o in &cmp.outputs {
            if self.final_outputs.iter().any(|f| o.name.contains(f))
                && o.final_rel.abs() > self.final_rel
            {
                return Err(format!(
                    "{} final error {:.3e} > {:e}",
                    o.name, o.final_rel, self.final_rel
                ));
            }
        }
        Ok(worst)
    }
}

/// The communication steps tried (s), largest first.
pub const TUNE_STEPS: [f64; 11] = [
    2e-1, 1e-1, 8e-2, 5e-2, 4e-2, 2.5e-2, 2e-2, 1e-2, 5e-3, 2e-3, 1e-3,
];
/// The implicit scheme's relative tolerances tried, loosest first.
pub const TUNE_RTOL: [f64; 3] = [1e-2, 1e-3, 1e-4];
/// Factor on the internal step of the units left on their fixed-step scheme (the
/// hand-written Engine and Driver) in the coarse candidates.
pub const TUNE_COARSEN: f64 = 10.0;

/// One candidate setup and how it did.
#[derive(Debug, Clone, Serialize)]
pub struct Candidate {
    /// `fixed` (each unit's own fixed-step scheme) or `implicit rtol=…`.
    pub scheme: String,
    /// Communication step (s).
    pub step: f64,
    /// Wall time of the run (s).
    pub wall_s: f64,
    /// `ok (worst NRMS …)` or why it was refused.
    pub outcome: String,
}

/// The cheapest faithful setup of one system.
#[derive(Debug, Clone, Serialize)]
pub struct Tuned {
    /// The scheme of the winner.
    pub scheme: String,
    /// Its communication step (s).
    pub step: f64,
    /// The values it sets (`Unit.var = value`).
    pub set: Vec<(String, f64)>,
    /// Every candidate tried.
    pub tried: Vec<Candidate>,
    /// The winner's comparison with its reference.
    #[serde(skip)]
    pub comparison: Comparison,
    /// The settings to run it with.
    #[serde(skip)]
    pub settings: RunSettings,
    /// The winner's run.
    #[serde(skip)]
    pub result: Option<RunResult>,
}

/// Both tuned setups of a reduction, their errors against the tight reference (the full
/// system at the system file's settings) and their wall times side by side.
#[derive(Debug, Clone, Serialize)]
pub struct TunedPair {
    /// The criterion each met against its own reference.
    pub criterion: Criterion,
    /// The full system's cheapest faithful setup (`full-tuned.toml`).
    pub full: Tuned,
    /// The reduced system's (`system.toml`), against the reduced system at the file's
    /// settings (the reduction's own error is the model's, reported separately).
    pub reduced: Tuned,
    /// The tuned full system against the reference.
    pub full_vs_reference: Comparison,
    /// The tuned reduced system against the reference.
    pub reduced_vs_reference: Comparison,
    /// Wall times side by side (fastest of the rounds, alternating).
    pub timing: super::timing::Timing,
    /// The files written.
    pub files: Vec<PathBuf>,
}

/// Units (by name) whose FMU offers the implicit scheme (declares `rtol`).
pub fn implicit_units(scenario: &Scenario, fmus: &BTreeMap<String, PathBuf>) -> Vec<String> {
    scenario
        .units
        .iter()
        .filter(|u| {
            let description = fmus.get(&u.name).and_then(|p| read_description(p).ok());
            let md = description.as_ref().unwrap_or(&u.description);
            md.variable("rtol").is_some() && md.variable("integrator").is_some()
        })
        .map(|u| u.name.clone())
        .collect()
}

/// Settings at communication step `h` with the layer units in `implicit` on the implicit
/// scheme at `rtol` (first step 1 ms or `h`, steps up to `h`), the other units at their
/// own internal step ([`settings_at_step`]) times `coarsen` (rounded so it divides `h`,
/// at most `h`).
#[allow(clippy::too_many_arguments)]
pub fn implicit_settings(
    scenario: &Scenario,
    base: &RunSettings,
    h: f64,
    fmus: &BTreeMap<String, PathBuf>,
    stateless: &BTreeSet<String>,
    implicit: &[String],
    rtol: f64,
    coarsen: f64,
) -> RunSettings {
    let mut s = settings_at_step(scenario, base, h, fmus, stateless);
    for (name, value) in s.set.iter_mut() {
        if let (Some(unit), Value::Real(internal)) =
            (name.strip_suffix(".internal_step"), value.clone())
            && !implicit.iter().any(|u| u == unit)
            && internal < h
        {
            let coarse = (internal * coarsen).min(h);
            *value = Value::Real(h / (h / coarse - 1e-9).ceil());
        }
    }
    s.set.retain(|(name, _)| {
        !implicit
            .iter()
            .any(|u| name == &format!("{u}.internal_step"))
    });
    for u in implicit {
        s.set.extend([
            (format!("{u}.integrator"), Value::Integer(2)),
            (format!("{u}.rtol"), Value::Real(rtol)),
            (format!("{u}.atol"), Value::Real(rtol * 1e-2)),
            (format!("{u}.internal_step"), Value::Real(h.min(1e-3))),
            (format!("{u}.max_internal_step"), Value::Real(h)),
        ]);
    }
    s
}

/// Searches the cheapest setup of a system (`fmus` replacing units) that meets
/// `criterion` against `reference`.
pub fn cheapest_faithful(
    scenario: &Scenario,
    base: &RunSettings,
    fmus: &BTreeMap<String, PathBuf>,
    stateless: &BTreeSet<String>,
    reference: &RunResult,
    criterion: &Criterion,
) -> Result<Tuned, EvaluationError> {
    let implicit = implicit_units(scenario, fmus);
    // (name, implicit rtol, factor on the other units' internal steps)
    let mut schemes: Vec<(String, Option<f64>, f64)> = vec![("fixed".into(), None, 1.0)];
    if !implicit.is_empty() {
        for &r in &TUNE_RTOL {
            schemes.push((format!("implicit rtol={r:e}"), Some(r), 1.0));
        }
        for &r in &TUNE_RTOL[..2] {
            schemes.push((
                format!("implicit rtol={r:e}, other units' internal step x{TUNE_COARSEN}"),
                Some(r),
                TUNE_COARSEN,
            ));
        }
    }
    let mut tried = Vec::new();
    let mut best: Option<(f64, usize, RunSettings, Comparison, RunResult)> = None;
    for (name, rtol, coarsen) in &schemes {
        for &h in &TUNE_STEPS {
            let settings = match rtol {
                None => settings_at_step(scenario, base, h, fmus, stateless),
                Some(r) => {
                    implicit_settings(scenario, base, h, fmus, stateless, &implicit, *r, *coarsen)
                }
            };
            let (outcome, ok) = match run(scenario, &settings, &[], &format!("tuning at {h:e} s")) {
                Ok(result) => {
                    let cmp = compare(scenario.outputs_of_interest(), reference, &result);
                    match criterion.check(&cmp) {
                        Ok(worst) => {
                            let wall = result.wall_time;
                            if best.as_ref().is_none_or(|b| wall < b.0) {
                                best = Some((wall, tried.len(), settings.clone(), cmp, result));
                            }
                            (format!("ok (worst NRMS {worst:.2e})"), Some(wall))
                        }
                        Err(why) => (why, Some(result.wall_time)),
                    }
                }
                Err(e @ crate::run::SimulationError::Interrupted { .. }) => return Err(e.into()),
                Err(e) => (format!("failed: {}", first_line(&e.to_string())), None),
            };
            let accepted = outcome.starts_with("ok");
            tried.push(Candidate {
                scheme: name.clone(),
                step: h,
                wall_s: ok.unwrap_or(f64::NAN),
                outcome,
            });
            // The largest accurate step of this scheme is found: smaller ones cost more.
            if accepted {
                break;
            }
        }
    }
    let Some((_, at, settings, comparison, result)) = best else {
        return Err(EvaluationError::NoAccurateStep(format!(
            "{}: no setup met the accuracy criterion: {:?}",
            scenario.path.display(),
            tried
                .iter()
                .map(|c| format!("{} at {:e} s: {}", c.scheme, c.step, c.outcome))
                .collect::<Vec<_>>()
        )));
    };
    let set = settings
        .set
        .iter()
        .filter(|(n, _)| !base.set.iter().any(|(b, _)| b == n))
        .filter_map(|(n, v)| match v {
            Value::Real(x) => Some((n.clone(), *x)),
            Value::Integer(i) => Some((n.clone(), *i as f64)),
            _ => None,
        })
        .collect();
    Ok(Tuned {
        scheme: tried[at].scheme.clone(),
        step: tried[at].step,
        set,
        tried,
        comparison,
        settings,
        result: Some(result),
    })
}

fn first_line(s: &str) -> String {
    let line = s.lines().next().unwrap_or_default();
    match line.char_indices().nth(300) {
        Some((i, _)) => format!("{}...", &line[..i]),
        None => line.to_string(),
    }
}

/// What [`tune_pair`] needs besides the scenario.
#[derive(Debug, Clone, Copy)]
pub struct PairInputs<'a> {
    /// Base run settings of the full system.
    pub settings: &'a RunSettings,
    /// Base run settings of the reduced system (with the dissipation scales, if any).
    pub reduced_settings: &'a RunSettings,
    /// Values the reduced system file carries beyond its tuned settings (dissipation
    /// scales).
    pub reduced_extra: &'a [(String, f64)],
    /// Internal steps fitted to the regenerated units (under the tuned settings).
    pub internal_steps: &'a [crate::fit::StepFit],
    /// Regenerated FMUs of the reduced system.
    pub fmus: &'a BTreeMap<String, PathBuf>,
    /// The reduction (for the reduced system file).
    pub units: &'a [UnitReduction],
    /// Stateless units of the full and of the reduced system.
    pub stateless: (&'a BTreeSet<String>, &'a BTreeSet<String>),
    /// The full and the reduced system at the system file's settings.
    pub references: (&'a RunResult, &'a RunResult),
    /// Timing rounds.
    pub rounds: usize,
    /// Simulated time (s).
    pub simulated: f64,
}

/// Why tuning failed.
#[derive(Debug, thiserror::Error)]
pub enum TuneError {
    /// A run or the search failed.
    #[error(transparent)]
    Evaluation(#[from] EvaluationError),
    /// A system file could not be written.
    #[error(transparent)]
    Write(#[from] RegenerateError),
}

impl From<crate::run::SimulationError> for TuneError {
    fn from(e: crate::run::SimulationError) -> Self {
        TuneError::Evaluation(e.into())
    }
}

/// Tunes the full and the reduced system separately, times the winners side by side,
/// and writes `out/full-tuned.toml` and `out/system.toml` with their settings.
pub fn tune_pair(
    scenario: &Scenario,
    input: PairInputs<'_>,
    criterion: &Criterion,
    out: &Path,
) -> Result<TunedPair, TuneError> {
    let none = BTreeMap::new();
    let (full_ref, reduced_ref) = input.references;
    let full = cheapest_faithful(
        scenario,
        input.settings,
        &none,
        input.stateless.0,
        full_ref,
        criterion,
    )?;
    let reduced = cheapest_faithful(
        scenario,
        input.reduced_settings,
        input.fmus,
        input.stateless.1,
        reduced_ref,
        criterion,
    )?;
    let reduced_vs_reference = reduced
        .result
        .as_ref()
        .map(|r| compare(scenario.outputs_of_interest(), full_ref, r))
        .unwrap_or_default();
    let timing = time_side_by_side(
        scenario,
        "each at its cheapest faithful settings",
        Side {
            settings: &full.settings,
            step: full.step,
        },
        Side {
            settings: &reduced.settings,
            step: reduced.step,
        },
        input.rounds,
        input.simulated,
    )?;
    let note = |t: &Tuned| {
        format!(
            "cheapest faithful settings found by proper ({}, step {:e} s; criterion: NRMS <= {} on every output of interest, fuel within {} relative)",
            t.scheme, t.step, criterion.nrms, criterion.final_rel
        )
    };
    let (nf, nr) = (note(&full), note(&reduced));
    let mut files = vec![write_system_file(
        scenario,
        &[],
        &[],
        Some(FileSettings {
            step: full.step,
            set: &full.set,
            note: &nf,
        }),
        &out.join("full-tuned.toml"),
    )?];
    if !input.units.is_empty() {
        let set: Vec<(String, f64)> = reduced
            .set
            .iter()
            .chain(input.reduced_extra)
            .cloned()
            .collect();
        files.push(write_system_file(
            scenario,
            input.units,
            input.internal_steps,
            Some(FileSettings {
                step: reduced.step,
                set: &set,
                note: &nr,
            }),
            &out.join("system.toml"),
        )?);
    }
    Ok(TunedPair {
        criterion: *criterion,
        full_vs_reference: full.comparison.clone(),
        full,
        reduced,
        reduced_vs_reference,
        timing,
        files,
    })
}

/// The result of `proper tune`: the system's cheapest faithful setup against the system at
/// its file's settings.
#[derive(Debug, Clone, Serialize)]
pub struct TuneReport {
    /// System file.
    pub system: PathBuf,
    /// The criterion.
    pub criterion: Criterion,
    /// The winner and the search.
    pub tuned: Tuned,
    /// The winner against the reference.
    pub comparison: Comparison,
    /// The reference (the file's settings) and the winner side by side.
    pub timing: super::timing::Timing,
    /// `DIR/full-tuned.toml`.
    pub file: PathBuf,
}

/// `proper tune`: runs the system at its file's settings as the reference, searches its
/// cheapest faithful setup, times both side by side and writes `out/full-tuned.toml` and
/// `out/tune.json`.
pub fn tune(
    scenario: &Scenario,
    settings: &RunSettings,
    criterion: &Criterion,
    rounds: usize,
    out: &Path,
) -> Result<TuneReport, TuneError> {
    scenario
        .require_outputs_of_interest("proper tune")
        .map_err(EvaluationError::NothingToCompare)?;
    let reference = run(scenario, settings, &[], "reference run")?;
    let counts = super::state_counts(scenario, &reference);
    let stateless = super::stateless_units(&counts);
    let none = BTreeMap::new();
    let tuned = cheapest_faithful(scenario, settings, &none, &stateless, &reference, criterion)?;
    let simulated = reference.final_time - scenario.spec.experiment.start_time;
    let timing = time_side_by_side(
        scenario,
        "the system file's settings vs the cheapest faithful ones",
        Side {
            settings,
            step: settings.step.unwrap_or(scenario.spec.experiment.step),
        },
        Side {
            settings: &tuned.settings,
            step: tuned.step,
        },
        rounds,
        simulated,
    )?;
    let note = format!(
        "cheapest faithful settings found by proper tune ({}, step {:e} s; criterion: NRMS <= {} on every output of interest, fuel within {} relative of the system at its own settings)",
        tuned.scheme, tuned.step, criterion.nrms, criterion.final_rel
    );
    let file = write_system_file(
        scenario,
        &[],
        &[],
        Some(FileSettings {
            step: tuned.step,
            set: &tuned.set,
            note: &note,
        }),
        &out.join("full-tuned.toml"),
    )?;
    let report = TuneReport {
        system: scenario.path.clone(),
        criterion: *criterion,
        comparison: tuned.comparison.clone(),
        tuned,
        timing,
        file,
    };
    let json = serde_json::to_string_pretty(&report).unwrap_or_default();
    orchestrator::output_dir::write_bytes(&out.join("tune.json"), json.as_bytes())
        .map_err(RegenerateError::from)?;
    Ok(report)
}
