//! The last step: what a reduction found, as data ([`ReduceReport`], also written as
//! `report.json`) and as files — `ranking.csv`, `activity.png`, `full-vs-reduced.png`
//! ([`figures`]), `accuracy-vs-threshold.png` ([`curve`]) and `report.md` ([`markdown`]). Displayed units (mph, rpm) appear only
//! here; everything upstream is SI.

pub mod curve;
pub mod figures;
pub mod markdown;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use orchestrator::RunResult;
use orchestrator::output_dir::{OutputError, write_bytes};
use serde::Serialize;

use crate::auto::AutoStep;
use crate::evaluation::Evaluation;
use crate::evaluation::step_search::AccurateStep;
use crate::evaluation::timing::Timing;
use crate::evaluation::tune::TunedPair;
use crate::ranking::Ranking;
use crate::regenerate::UnitReduction;

/// Why a report file could not be written.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// A file could not be written.
    #[error(transparent)]
    Output(#[from] OutputError),
    /// A figure could not be drawn.
    #[error("{}: {detail}", .path.display())]
    Figure {
        /// The figure file.
        path: PathBuf,
        /// What went wrong.
        detail: String,
    },
}

/// The result of `proper reduce`.
#[derive(Debug, Clone, Serialize)]
pub struct ReduceReport {
    /// System file.
    pub system: PathBuf,
    /// Threshold (%), or None for an automatic search or a removal by patterns only.
    pub threshold: Option<f64>,
    /// `--remove` patterns (their elements go as well as the threshold's).
    pub removed_by_pattern: Vec<String>,
    /// The system file's display units (variable -> unit) for tables and figures.
    pub display_units: BTreeMap<String, String>,
    /// Internal steps changed so that the reduced units initialize.
    pub internal_steps: Vec<crate::fit::StepFit>,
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
    /// The reference list of kept elements (`--expect-kept`; empty when none given).
    pub expected_kept: Vec<String>,
    /// Expected-kept elements that we eliminate, with their activity index (%).
    pub differences_from_expected: Vec<(String, f64)>,
    /// Elements we keep that the expected list does not (the reference removes them),
    /// with their activity index (%); empty when no list was given.
    pub kept_not_expected: Vec<(String, f64)>,
    /// Timings.
    pub timing: Vec<Timing>,
    /// Largest accurate steps found (full, reduced).
    pub accurate_steps: Option<(AccurateStep, AccurateStep)>,
    /// Why the accurate-step search found no step for the reduced system, if it did not.
    pub step_search_note: Option<String>,
    /// The reduced system file.
    pub reduced_system: PathBuf,
    /// Automatic search history.
    pub auto_steps: Vec<AutoStep>,
    /// The cheapest faithful settings of both systems (`--tune`).
    pub tuned: Option<TunedPair>,
    /// The dissipation transfers and the accuracy without them
    /// (`--preserve-dissipation`).
    pub dissipation: Option<DissipationReport>,
    /// Removed elements that carry load or that the scenario never exercised
    /// ([`crate::loaded`]); with `kept`, kept by `--keep-loaded`.
    pub loaded: Vec<crate::loaded::LoadedElement>,
    /// Accuracy against threshold: the full model, each model the automatic search
    /// tried, the reduction ([`curve`]).
    pub accuracy_curve: Vec<curve::AccuracyPoint>,
}

/// What `--preserve-dissipation` did: each transfer, and the comparison of the reduced
/// system without them (the main evaluation is with them).
#[derive(Debug, Clone, Serialize)]
pub struct DissipationReport {
    /// The transfers.
    pub transfers: Vec<crate::dissipation::Transfer>,
    /// The reduced system without the transfers, against the full one.
    pub without: crate::compare::Comparison,
}

/// How the report shows `variable` of SI unit `si`: the system file's display unit for
/// it when one is declared and known (`orchestrator::units`), else the SI unit.
pub fn display_unit<'a>(
    variable: &str,
    si: &'a str,
    display_units: &'a BTreeMap<String, String>,
) -> (&'a str, f64) {
    match display_units.get(variable) {
        Some(d) => match orchestrator::units::conversion(si, d) {
            Some((factor, 0.0)) => (d.as_str(), factor),
            _ => (si, 1.0),
        },
        None => (si, 1.0),
    }
}

/// A speed-up as shown: `2.43x`; below 1 it says the reduced system is slower, and
/// when it needs a smaller step than the full one, that this is why.
pub fn speedup_text(t: &Timing) -> String {
    if t.speedup >= 1.0 {
        return format!("{:.2}x", t.speedup);
    }
    let why = if t.reduced_step < t.full_step {
        format!(
            ", at a smaller step ({:e} s vs {:e} s)",
            t.reduced_step, t.full_step
        )
    } else {
        String::new()
    };
    format!(
        "{:.2}x: slower, the reduced system takes {:.2} times as long as the full one{why}",
        t.speedup,
        1.0 / t.speedup
    )
}

/// The ranking as CSV.
pub fn ranking_csv(r: &Ranking) -> String {
    let mut s = String::from(
        "rank,element,unit,kind,domain,activity_J,activity_index_pct,cumulative_pct,sampled,removable\n",
    );
    for e in &r.elements {
        s.push_str(&format!(
            "{},\"{}\",{},{},{},{:e},{},{},{},{}\n",
            e.rank,
            e.element,
            e.unit,
            e.kind,
            e.domain,
            e.activity_j,
            e.activity_index,
            e.cumulative,
            e.sampled,
            e.removable
        ));
    }
    s
}

/// Pretty JSON of a report value.
pub fn json(value: &impl Serialize) -> Vec<u8> {
    serde_json::to_string_pretty(value)
        .unwrap_or_default()
        .into_bytes()
}

/// Writes `ranking.csv`, `activity.png`, `full-vs-reduced.png`, `report.json` and
/// `report.md` of a reduction into `out`.
pub fn write_reduce_report(
    r: &ReduceReport,
    outputs_of_interest: &[String],
    full: &RunResult,
    reduced: &RunResult,
    out: &Path,
) -> Result<(), ReportError> {
    write_bytes(&out.join("ranking.csv"), ranking_csv(&r.ranking).as_bytes())?;
    figures::activity_figure(&r.ranking, r.threshold, &out.join("activity.png"))?;
    figures::overlay_figure(
        outputs_of_interest,
        &[("full", full), ("reduced", reduced)],
        &r.display_units,
        "Full (black) vs reduced (red)",
        &out.join("full-vs-reduced.png"),
    )?;
    curve::figure(&r.accuracy_curve, &out.join(curve::FIGURE))?;
    write_bytes(&out.join("report.json"), &json(r))?;
    write_bytes(
        &out.join("report.md"),
        markdown::reduce_report(r).as_bytes(),
    )?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn timing(speedup: f64, full_step: f64, reduced_step: f64) -> Timing {
        Timing {
            setup: "same step".into(),
            full_step,
            reduced_step,
            full_s: speedup,
            reduced_s: 1.0,
            speedup,
            full_real_time_factor: 1.0,
            reduced_real_time_factor: 1.0,
        }
    }

    #[test]
    fn a_reduction_slower_than_the_full_model_says_so() {
        // Regression (issue 11): 0.53x was reported like any other speed-up.
        assert_eq!(speedup_text(&timing(2.43, 1e-3, 1e-3)), "2.43x");
        assert_eq!(
            speedup_text(&timing(0.53, 1e-3, 1e-3)),
            "0.53x: slower, the reduced system takes 1.89 times as long as the full one"
        );
        assert!(
            speedup_text(&timing(0.53, 0.1, 0.05))
                .ends_with("at a smaller step (5e-2 s vs 1e-1 s)")
        );
    }
}
