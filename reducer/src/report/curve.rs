//! Accuracy as a function of the threshold (the paper: "no attempt has been made to
//! quantify accuracy as a function of activity"): for the full model, every model the
//! automatic search tried and the reduction written, the threshold it corresponds to
//! (the cumulative activity index of what it keeps), the elements it keeps, its worst
//! normalised RMS error and its speed-up; as a table in `report.md` and as
//! `accuracy-vs-threshold.png`.

use std::path::Path;

use plotters::prelude::*;
use serde::Serialize;

use super::ReportError;
use super::markdown::fmt_num;
use crate::auto::AutoStep;
use crate::evaluation::Evaluation;
use crate::evaluation::timing::Timing;
use crate::ranking::Ranking;

/// The figure's file name in the output folder.
pub const FIGURE: &str = "accuracy-vs-threshold.png";

/// One model on the curve.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AccuracyPoint {
    /// `full`, `search` (a model the automatic search tried) or `reduced` (the one
    /// written).
    pub model: String,
    /// Cumulative activity index (%) of the elements it keeps.
    pub threshold_percent: f64,
    /// Elements it keeps.
    pub elements_kept: usize,
    /// Worst normalised RMS error of the outputs of interest against the full model
    /// (None: not run, or not comparable).
    pub worst_nrms: Option<f64>,
    /// Full wall time / its wall time: side by side for the reduction, one run each for
    /// the search's models (an indication).
    pub speedup: Option<f64>,
}

/// The points: the full model, each model of the search (`steps`, timed against
/// `reference_wall_s`), and the reduction (`removed`, its `evaluation`, its timing at the
/// file's step).
pub fn points(
    ranking: &Ranking,
    steps: &[AutoStep],
    reference_wall_s: Option<f64>,
    removed: &[String],
    evaluation: &Evaluation,
    timing: Option<&Timing>,
) -> Vec<AccuracyPoint> {
    let total = ranking.elements.len();
    let mut out = vec![AccuracyPoint {
        model: "full".into(),
        threshold_percent: 100.0,
        elements_kept: total,
        worst_nrms: Some(0.0),
        speedup: Some(1.0),
    }];
    for s in steps
        .iter()
        .filter(|s| s.worst_nrms.is_some() || s.wall_s.is_some())
    {
        out.push(AccuracyPoint {
            model: "search".into(),
            threshold_percent: s.kept_percent,
            elements_kept: s.elements_kept,
            worst_nrms: s.worst_nrms,
            speedup: match (reference_wall_s, s.wall_s) {
                (Some(full), Some(w)) if w > 0.0 => Some(full / w),
                _ => None,
            },
        });
    }
    let gone: f64 = removed
        .iter()
        .filter_map(|e| ranking.get(e))
        .map(|e| e.activity_index)
        .sum();
    out.push(AccuracyPoint {
        model: "reduced".into(),
        threshold_percent: (100.0 - gone).clamp(0.0, 100.0),
        elements_kept: total - removed.len(),
        worst_nrms: evaluation.comparison.worst_nrms(),
        speedup: timing.map(|t| t.speedup),
    });
    out
}

/// The table of `report.md`.
pub fn markdown(points: &[AccuracyPoint]) -> String {
    let mut md = format!(
        "\n## Accuracy against threshold\n\n![accuracy against threshold]({FIGURE})\n\n| model | threshold (% of activity kept) | elements kept | worst NRMS | speed-up |\n|---|---|---|---|---|\n"
    );
    let opt = |v: Option<f64>, f: &dyn Fn(f64) -> String| v.map_or("-".into(), f);
    for p in points {
        md.push_str(&format!(
            "| {} | {:.4} | {} | {} | {} |\n",
            p.model,
            p.threshold_percent,
            p.elements_kept,
            opt(p.worst_nrms, &fmt_num),
            opt(p.speedup, &|s| format!("{s:.2}x")),
        ));
    }
    md
}

fn plot_err(path: &Path, e: impl std::fmt::Display) -> ReportError {
    ReportError::Figure {
        path: path.into(),
        detail: format!("drawing the figure: {e}"),
    }
}

/// Three panels against the threshold: elements kept, worst NRMS (log scale), speed-up;
/// the search's models as dots, the full model and the reduction marked.
pub fn figure(points: &[AccuracyPoint], path: &Path) -> Result<(), ReportError> {
    let root = BitMapBackend::new(path, (1000, 900)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| plot_err(path, e))?;
    let root = root
        .titled(
            "Accuracy against threshold (% of the activity kept)",
            ("sans-serif", 22),
        )
        .map_err(|e| plot_err(path, e))?;
    let panels = root.split_evenly((3, 1));
    let lo = points
        .iter()
        .map(|p| p.threshold_percent)
        .fold(100.0f64, f64::min);
    let span = (100.0 - lo).max(1e-3);
    let x = (lo - 0.05 * span)..(100.0 + 0.05 * span);
    type Get = fn(&AccuracyPoint) -> Option<f64>;
    let series: [(&str, Get, bool); 3] = [
        ("elements kept", |p| Some(p.elements_kept as f64), false),
        ("worst NRMS", |p| p.worst_nrms.filter(|v| *v > 0.0), true),
        ("speed-up (x)", |p| p.speedup, false),
    ];
    for ((label, get, log), panel) in series.into_iter().zip(panels.iter()) {
        let values: Vec<(f64, f64, &str)> = points
            .iter()
            .filter_map(|p| {
                get(p)
                    .filter(|v| v.is_finite())
                    .map(|v| (p.threshold_percent, v, p.model.as_str()))
            })
            .collect();
        let (mut vlo, mut vhi) = values
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
                (a.min(v.1), b.max(v.1))
            });
        if !(vhi > vlo) {
            (vlo, vhi) = if vlo.is_finite() {
                (vlo * 0.5, vlo * 1.5 + 1e-9)
            } else {
                (1e-3, 1.0)
            };
        }
        let mut builder = ChartBuilder::on(panel);
        builder
            .margin(10)
            .x_label_area_size(35)
            .y_label_area_size(70);
        let dot = |(t, v, model): &(f64, f64, &str)| {
            let colour = match *model {
                "full" => BLACK,
                "reduced" => RED,
                _ => BLUE,
            };
            Circle::new(
                (*t, *v),
                if *model == "search" { 4 } else { 6 },
                colour.filled(),
            )
        };
        if log {
            let mut chart = builder
                .build_cartesian_2d(x.clone(), (vlo / 2.0..vhi * 2.0).log_scale())
                .map_err(|e| plot_err(path, e))?;
            chart
                .configure_mesh()
                .y_desc(label)
                .x_desc("threshold (%)")
                .y_label_formatter(&|v| format!("{v:.0e}"))
                .draw()
                .map_err(|e| plot_err(path, e))?;
            chart
                .draw_series(values.iter().map(dot))
                .map_err(|e| plot_err(path, e))?;
        } else {
            let pad = 0.1 * (vhi - vlo);
            let mut chart = builder
                .build_cartesian_2d(x.clone(), (vlo - pad)..(vhi + pad))
                .map_err(|e| plot_err(path, e))?;
            chart
                .configure_mesh()
                .y_desc(label)
                .x_desc("threshold (%)")
                .draw()
                .map_err(|e| plot_err(path, e))?;
            chart
                .draw_series(values.iter().map(dot))
                .map_err(|e| plot_err(path, e))?;
        }
    }
    root.present().map_err(|e| plot_err(path, e))?;
    Ok(())
}
