//! Pure-longitudinal Magic Formula of one tyre (PAC2002 form, parameters.md §8).

use std::cell::Cell;

use crate::params::Pacejka;

/// The last [`force_and_stiffness`] of each tyre with its arguments' bits: the slip law
/// and the slip relaxation read the same (κ, F_z) in one evaluation, and the Magic
/// Formula is the unit's costliest law. A cache, not state: it compares equal to any
/// other, is not saved, and gives exactly what a new evaluation would (one parameter
/// set per unit: cleared when the parameters are prepared).
#[derive(Debug, Clone, Default)]
pub struct Memo([Cell<(u64, u64, f64, f64)>; 2]);

impl PartialEq for Memo {
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

impl Memo {
    /// [`force_and_stiffness`] of tyre `i` (0 front, 1 rear).
    #[inline]
    pub fn force_and_stiffness(&self, i: usize, p: &Pacejka, kappa: f64, fz: f64) -> (f64, f64) {
        // One cell per tyre: a lookup copies one entry, not both.
        let last = &self.0[i];
        let key = (kappa.to_bits(), fz.to_bits());
        let (k0, k1, f, k) = last.get();
        if (k0, k1) == key {
            return (f, k);
        }
        let (f, k) = force_and_stiffness(p, kappa, fz);
        last.set((key.0, key.1, f, k));
        (f, k)
    }

    /// Forgets every evaluation (the parameters changed).
    pub fn clear(&self) {
        // (0, 0) is κ = 0 at no load, whose answer (0, 0) is the stored one.
        for last in &self.0 {
            last.set((0, 0, 0.0, 0.0));
        }
    }
}

/// Longitudinal force (N, positive = traction) of one tyre at longitudinal slip
/// `kappa` (-) and normal load `fz` (N). Zero for `fz <= 0`; finite for any finite
/// input. The slip stiffness is evaluated per unit load, so nothing divides by `fz`.
pub fn longitudinal_force(p: &Pacejka, kappa: f64, fz: f64) -> f64 {
    force_and_stiffness(p, kappa, fz).0
}

/// Slip stiffness K_x = dF_x/dκ at κ = 0 (N per unit slip) of one tyre at load `fz`.
pub fn slip_stiffness(p: &Pacejka, fz: f64) -> f64 {
    force_and_stiffness(p, 0.0, fz).1
}

/// Longitudinal force (N) at slip `kappa` and the slip stiffness at zero slip (N), in
/// one evaluation of the load dependence.
pub fn force_and_stiffness(p: &Pacejka, kappa: f64, fz: f64) -> (f64, f64) {
    if fz <= 0.0 || !kappa.is_finite() {
        return (0.0, 0.0);
    }
    let fz0 = p.fz0 * p.lfzo;
    // The coefficients are fitted for dfz in about [-0.5, 1]; clamp so that a wild
    // load cannot produce a negative friction or stiffness.
    let dfz = ((fz - fz0) / fz0).clamp(-1.0, 1.5);
    let mu = (p.pdx1 + p.pdx2 * dfz).max(0.05);
    let c = p.pcx1;
    let d = mu * fz;
    let kx_per_fz = ((p.pkx1 + p.pkx2 * dfz) * (p.pkx3 * dfz).exp()).max(0.1);
    if kappa == 0.0 {
        return (0.0, kx_per_fz * fz);
    }
    let b = kx_per_fz / (c * mu);
    // sgn(kappa) of the PEX4 asymmetry, smoothed (PEX4 is ~3e-6 anyway).
    let e = ((p.pex1 + p.pex2 * dfz + p.pex3 * dfz * dfz) * (1.0 - p.pex4 * (kappa / 0.01).tanh()))
        .min(1.0);
    let bk = b * kappa;
    (
        d * (c * (bk - e * (bk - bk.atan())).atan()).sin(),
        kx_per_fz * fz,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slope_at_zero_is_the_slip_stiffness_and_force_is_odd() {
        let p = Pacejka::default();
        let fz = 20_000.0;
        let k = 1e-6;
        let slope = longitudinal_force(&p, k, fz) / k;
        assert!(
            (slope / slip_stiffness(&p, fz) - 1.0).abs() < 1e-4,
            "{slope}"
        );
        let f = longitudinal_force(&p, 0.1, fz);
        assert!((f + longitudinal_force(&p, -0.1, fz)).abs() < 1e-3 * f);
        assert_eq!(longitudinal_force(&p, 0.0, fz), 0.0);
        assert_eq!(longitudinal_force(&p, 0.3, -5.0), 0.0);
    }

    #[test]
    fn peak_friction_matches_the_documented_set_1_values() {
        // parameters.md §8 gives peak μ ≈ 0.90/0.84/0.78 at 0.5/0.75/1.0 F_z0 with
        // LFZO = 1 (the unscaled set).
        let p = Pacejka {
            lfzo: 1.0,
            ..Pacejka::default()
        };
        for (share, mu_doc) in [(0.5, 0.90), (0.75, 0.84), (1.0, 0.78)] {
            let fz = share * p.fz0;
            let peak = (1..300)
                .map(|i| longitudinal_force(&p, i as f64 * 0.002, fz))
                .fold(0.0, f64::max);
            assert!(
                (peak / fz - mu_doc).abs() < 0.015,
                "share {share}: {}",
                peak / fz
            );
        }
    }
}
