//! Figures of recorded series (PNG or SVG by the file extension), one panel per variable,
//! sharing the time axis.

use std::path::Path;

use plotters::prelude::*;

/// Draws `series` (name, values) against `time` into `path`.
pub fn plot(path: &Path, time: &[f64], series: &[(String, Vec<f64>)]) -> Result<(), String> {
    if series.is_empty() {
        return Err("nothing to plot: name at least one variable".into());
    }
    if time.len() < 2 {
        return Err("nothing to plot: fewer than two rows".into());
    }
    let height = 220 * series.len() as u32 + 40;
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase();
    match ext.as_str() {
        "svg" => draw(
            SVGBackend::new(path, (900, height)).into_drawing_area(),
            time,
            series,
        ),
        "png" => draw(
            BitMapBackend::new(path, (900, height)).into_drawing_area(),
            time,
            series,
        ),
        _ => Err(format!(
            "{}: the figure must end in .png or .svg",
            path.display()
        )),
    }
}

fn draw<DB: DrawingBackend>(
    root: DrawingArea<DB, plotters::coord::Shift>,
    time: &[f64],
    series: &[(String, Vec<f64>)],
) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| format!("drawing failed: {e}");
    root.fill(&WHITE).map_err(err)?;
    let panels = root.split_evenly((series.len(), 1));
    let (t0, t1) = (time[0], *time.last().expect("two rows"));
    for (panel, (name, values)) in panels.iter().zip(series) {
        let finite: Vec<f64> = values.iter().copied().filter(|v| v.is_finite()).collect();
        let (mut lo, mut hi) = finite
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
                (a.min(v), b.max(v))
            });
        if !lo.is_finite() {
            (lo, hi) = (0.0, 1.0);
        }
        if hi - lo < 1e-12 * (1.0 + hi.abs()) {
            lo -= 0.5;
            hi += 0.5;
        }
        let pad = 0.05 * (hi - lo);
        let mut chart = ChartBuilder::on(panel)
            .caption(name, ("sans-serif", 16))
            .margin(8)
            .margin_right(28)
            .x_label_area_size(28)
            .y_label_area_size(60)
            .build_cartesian_2d(t0..t1, (lo - pad)..(hi + pad))
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc("time (s)")
            .draw()
            .map_err(err)?;
        chart
            .draw_series(LineSeries::new(
                time.iter()
                    .zip(values)
                    .filter(|(_, v)| v.is_finite())
                    .map(|(t, v)| (*t, *v)),
                &BLUE,
            ))
            .map_err(err)?;
    }
    root.present().map_err(err)
}
