//! Activity from sampled effort and flow, for elements of third-party units that do not
//! integrate their own activity: |e f| is integrated between samples with the interval
//! split at zero crossings of the power (exact for piecewise-linear power).

/// Integral of |e(t) f(t)| over the samples.
pub fn activity(time: &[f64], effort: &[f64], flow: &[f64]) -> f64 {
    let n = time.len().min(effort.len()).min(flow.len());
    (1..n)
        .map(|i| {
            energy::abs_trapezoid(
                effort[i - 1] * flow[i - 1],
                effort[i] * flow[i],
                time[i] - time[i - 1],
            )
        })
        .sum()
}

/// Activity between `t0` and `t1` from a recorded cumulative activity series (linear
/// interpolation at the window ends).
pub fn window(time: &[f64], cumulative: &[f64], t0: f64, t1: f64) -> f64 {
    let at = |t: f64| energy::interp1(time, cumulative, t);
    at(t1) - at(t0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sine_power_activity_is_counted_with_sign_changes() {
        // e = sin t, f = 1: integral of |sin| over [0, 2 pi] = 4 (net energy 0).
        let n = 20001;
        let time: Vec<f64> = (0..n)
            .map(|i| i as f64 * std::f64::consts::TAU / (n - 1) as f64)
            .collect();
        let effort: Vec<f64> = time.iter().map(|t| t.sin()).collect();
        let flow = vec![1.0; n];
        assert!((activity(&time, &effort, &flow) - 4.0).abs() < 1e-6);
    }

    #[test]
    fn window_excludes_the_start() {
        let time = [0.0, 1.0, 2.0, 3.0];
        let cumulative = [0.0, 10.0, 11.0, 12.0];
        assert!((window(&time, &cumulative, 1.0, 3.0) - 2.0).abs() < 1e-12);
        assert!((window(&time, &cumulative, 0.5, 1.5) - 5.5).abs() < 1e-12);
    }
}
