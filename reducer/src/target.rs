//! Accuracy targets of the automatic search, e.g. `VehiclePitch.speed:rms<0.2mph` or
//! `Engine.fuel_mass:final_rel<0.2%`: a variable, a metric (`rms`, `max`, `nrms`,
//! `final_rel`), a bound with an optional display unit converted to SI here.

use crate::compare::Comparison;

/// One target.
#[derive(Debug, Clone, PartialEq)]
pub struct Target {
    /// As written.
    pub text: String,
    /// `Unit.variable`.
    pub variable: String,
    /// Metric.
    pub metric: Metric,
    /// Bound in SI (or a fraction for relative metrics).
    pub bound: f64,
}

/// Error metric of a target.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Metric {
    /// RMS error.
    Rms,
    /// Max abs error.
    Max,
    /// Normalised RMS error.
    Nrms,
    /// |relative error| of the final value.
    FinalRel,
}

impl Target {
    /// Parses `Unit.variable:metric<bound[unit]`.
    pub fn parse(text: &str) -> Result<Target, String> {
        let err = |why: &str| {
            format!(
                "target '{text}': {why} (expected e.g. 'VehiclePitch.speed:rms<0.2mph' or 'Engine.fuel_mass:final_rel<0.2%')"
            )
        };
        let (variable, rest) = text.rsplit_once(':').ok_or_else(|| err("missing ':'"))?;
        let (metric, bound) = rest.split_once('<').ok_or_else(|| err("missing '<'"))?;
        let metric = match metric.trim() {
            "rms" => Metric::Rms,
            "max" => Metric::Max,
            "nrms" => Metric::Nrms,
            "final_rel" | "rel" => Metric::FinalRel,
            m => return Err(err(&format!("unknown metric '{m}'"))),
        };
        let bound = bound.trim();
        let split = bound
            .find(|c: char| !(c.is_ascii_digit() || matches!(c, '.' | 'e' | 'E' | '-' | '+')))
            .unwrap_or(bound.len());
        let (number, unit) = bound.split_at(split);
        let value: f64 = number
            .parse()
            .map_err(|_| err(&format!("'{number}' is not a number")))?;
        let factor = match unit.trim() {
            "" => 1.0,
            "%" => 0.01,
            "mph" => 0.44704,
            "km/h" | "kph" => 1.0 / 3.6,
            "rpm" => std::f64::consts::TAU / 60.0,
            "g" => 1e-3,
            u => {
                return Err(err(&format!(
                    "unknown unit '{u}' (use SI, %, mph, km/h, rpm or g)"
                )));
            }
        };
        if !(value > 0.0) {
            return Err(err("the bound must be positive"));
        }
        if variable.trim().is_empty() || !variable.contains('.') {
            return Err(err("the variable must be Unit.variable"));
        }
        Ok(Target {
            text: text.to_string(),
            variable: variable.trim().to_string(),
            metric,
            bound: value * factor,
        })
    }

    /// The measured value of the metric, None if the output is missing.
    pub fn measure(&self, cmp: &Comparison) -> Option<f64> {
        let o = cmp.get(&self.variable)?;
        let v = match self.metric {
            Metric::Rms => o.rms,
            Metric::Max => o.max_abs,
            Metric::Nrms => o.nrms,
            Metric::FinalRel => o.final_rel.abs(),
        };
        v.is_finite().then_some(v)
    }

    /// Whether a measured value meets the bound.
    pub fn holds(&self, value: f64) -> bool {
        value < self.bound
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn targets_parse_with_display_units() {
        let t = Target::parse("VehiclePitch.speed:rms<0.2mph").unwrap();
        assert_eq!(t.variable, "VehiclePitch.speed");
        assert_eq!(t.metric, Metric::Rms);
        assert!((t.bound - 0.2 * 0.44704).abs() < 1e-15);
        let t = Target::parse("Engine.fuel_mass:final_rel<0.2%").unwrap();
        assert!((t.bound - 0.002).abs() < 1e-15);
        assert!(
            Target::parse("speed<1")
                .unwrap_err()
                .contains("missing ':'")
        );
        assert!(
            Target::parse("A.b:avg<1")
                .unwrap_err()
                .contains("unknown metric")
        );
        assert!(
            Target::parse("A.b:rms<1furlong")
                .unwrap_err()
                .contains("unknown unit")
        );
        assert!(
            Target::parse("A.b:rms<-1")
                .unwrap_err()
                .contains("positive")
        );
    }
}
