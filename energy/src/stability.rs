//! Stability of an explicit internal step for a unit's configuration: the eigenvalues of
//! the finite-difference Jacobian of its state derivative at a state, and the largest
//! step whose amplification stays within the scheme's stability region. Run at
//! initialization, so an internal step that would blow up is refused with the mode that
//! limits it instead of producing NaN later.

use crate::Integrator;
use crate::model::EnergyModel;
use crate::solve::Want;
use crate::step::Simulation;

/// What limits the internal step of a configuration.
#[derive(Debug, Clone, PartialEq)]
pub struct StableStep {
    /// Largest stable internal step (s); infinite without a limiting mode.
    pub step: f64,
    /// Real part of the limiting eigenvalue (1/s).
    pub re: f64,
    /// Imaginary part of the limiting eigenvalue (rad/s).
    pub im: f64,
}

impl StableStep {
    /// No limit.
    pub const NONE: StableStep = StableStep {
        step: f64::INFINITY,
        re: 0.0,
        im: 0.0,
    };

    /// The tighter of two limits.
    pub fn min(self, other: StableStep) -> StableStep {
        if other.step < self.step { other } else { self }
    }

    /// `limiting eigenvalue a +bi 1/s`.
    pub fn describe(&self) -> String {
        format!("limiting eigenvalue {:.4e} {:+.4e}i 1/s", self.re, self.im)
    }
}

/// |R(hλ)| of the scheme's stability function (Euler 1 + z; RK4 1 + z + z²/2 + z³/6 + z⁴/24).
pub fn amplification(integrator: Integrator, h: f64, re: f64, im: f64) -> f64 {
    let (zr, zi) = (h * re, h * im);
    match integrator {
        Integrator::Euler => (1.0 + zr).hypot(zi),
        // L-stable: no stability limit for a decaying mode.
        Integrator::Implicit => {
            if zr <= 0.0 {
                0.0
            } else {
                f64::INFINITY
            }
        }
        Integrator::Rk4 => {
            let (mut pr, mut pi) = (1.0, 0.0);
            let (mut tr, mut ti) = (1.0, 0.0);
            for k in 1..=4 {
                let nr = (tr * zr - ti * zi) / k as f64;
                let ni = (tr * zi + ti * zr) / k as f64;
                tr = nr;
                ti = ni;
                pr += tr;
                pi += ti;
            }
            pr.hypot(pi)
        }
    }
}

/// Largest h with |R(h·λ)| <= 1 along the ray from 0 (the stable region is connected to
/// the origin along it); infinite for a physically growing or negligible mode.
pub fn max_stable_step(integrator: Integrator, re: f64, im: f64) -> f64 {
    max_step_with_growth(integrator, re, im, 0.0)
}

/// Largest h with |R(h·λ)| <= 1 + growth·h: a numerical growth of at most `growth` per
/// second is tolerated (a lightly damped mode under Euler).
pub fn max_step_with_growth(integrator: Integrator, re: f64, im: f64, growth: f64) -> f64 {
    let mag = re.hypot(im);
    if mag < 1e-9 || re > 0.0 || integrator == Integrator::Implicit {
        return f64::INFINITY;
    }
    let ok = |h: f64| amplification(integrator, h, re, im) <= 1.0 + 1e-12 + growth * h;
    if !ok(1e-3 / mag) {
        return 0.0;
    }
    let (mut lo, mut hi) = (0.0, 4.0 / mag);
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if ok(mid) { lo = mid } else { hi = mid }
    }
    lo
}

impl Simulation {
    /// The largest stable internal step of the current scheme for `model` at the state
    /// `x` (the current one if None), from the eigenvalues of the finite-difference
    /// Jacobian of the state derivative. A bounded Schur iteration: never hangs.
    pub fn stable_step<M: EnergyModel + ?Sized>(
        &self,
        model: &M,
        x: Option<&[f64]>,
    ) -> Result<StableStep, String> {
        self.stable_step_with_growth(model, x, 0.0)
    }

    /// Eigenvalues (re, im) of the finite-difference Jacobian of the state derivative at
    /// the state `x` (the current one if None).
    pub fn linearised_modes<M: EnergyModel + ?Sized>(
        &self,
        model: &M,
        x: Option<&[f64]>,
    ) -> Result<Vec<(f64, f64)>, String> {
        let n = self.n_states();
        if n == 0 {
            return Ok(Vec::new());
        }
        let mut probe = self.clone();
        probe.eval.probing = true;
        let x0: Vec<f64> = x.map_or_else(|| self.x.clone(), <[f64]>::to_vec);
        let t = self.time;
        let want = Want {
            powers: false,
            storage: false,
            constraint_forces: false,
        };
        let own = self.layout.massive.len() + self.layout.compliance_states.len();
        let mut derivative = |x: &[f64]| -> Result<Vec<f64>, String> {
            probe
                .eval
                .kinematics(&mut probe.layout, model, t, &x[own..])
                .map_err(|e| e.to_string())?;
            probe
                .eval
                .evaluate(&probe.layout, model, t, x, want)
                .map_err(|e| e.to_string())?;
            Ok(probe.eval.dx.clone())
        };
        let f0 = derivative(&x0)?;
        let mut jac = nalgebra::DMatrix::<f64>::zeros(n, n);
        for col in 0..n {
            let mut x1 = x0.clone();
            let d = 1e-6 * (1.0 + x0[col].abs());
            x1[col] += d;
            let f1 = derivative(&x1)?;
            for row in 0..n {
                jac[(row, col)] = (f1[row] - f0[row]) / d;
            }
        }
        if jac.iter().any(|v| !v.is_finite()) {
            return Err("the linearised equations are not finite at this state".into());
        }
        let schur = jac
            .try_schur(1e-14, 100_000)
            .ok_or("the eigenvalues of the linearised equations did not converge")?;
        Ok(schur
            .complex_eigenvalues()
            .iter()
            .map(|c| (c.re, c.im))
            .collect())
    }

    /// [`Simulation::stable_step`] tolerating a numerical growth of `growth` per second.
    pub fn stable_step_with_growth<M: EnergyModel + ?Sized>(
        &self,
        model: &M,
        x: Option<&[f64]>,
        growth: f64,
    ) -> Result<StableStep, String> {
        let modes = self.linearised_modes(model, x)?;
        let mut best = StableStep::NONE;
        for (re, im) in modes {
            let h = max_step_with_growth(self.integrator, re, im, growth);
            if h < best.step {
                best = StableStep { step: h, re, im };
            }
        }
        Ok(best)
    }

    /// The state vector for full-model velocities `v` (independent massive ones kept;
    /// compliance displacements and own states as now).
    pub fn state_from_velocities(&self, v: &[f64]) -> Vec<f64> {
        let mut x = self.x.clone();
        for (k, &j) in self.layout.massive.iter().enumerate() {
            x[k] = v[self.layout.independent[j]];
        }
        x
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rk4_limit_on_the_imaginary_axis_is_2_83_and_euler_on_the_real_is_2() {
        let h = max_stable_step(Integrator::Rk4, 0.0, 1.0);
        assert!((h - 2.8284).abs() < 1e-3, "{h}");
        let h = max_stable_step(Integrator::Euler, -1.0, 0.0);
        assert!((h - 2.0).abs() < 1e-9, "{h}");
        assert_eq!(max_stable_step(Integrator::Euler, 0.0, 1.0), 0.0);
        assert!(max_stable_step(Integrator::Rk4, 1.0, 0.0).is_infinite());
    }
}
