//! Electromagnetic force laws of seed 000 (section 2 and 3) and their inverses.
//!
//! `b` is the air-gap flux density [T], `gap` the air gap [m], the result a force [N].

use super::MU0;
use serde::{Deserialize, Serialize};

/// Eq (2): empirical law without leakage, `F = S B² / μ0`. `s_pole_m2`: pole area [m²].
pub fn force_empirical(b: f64, s_pole_m2: f64) -> f64 {
    s_pole_m2 * b * b / MU0
}

/// Eq (16): `F = k B² / δ²`, k [N m²/T²].
pub fn force_gap_squared(b: f64, gap: f64, k: f64) -> f64 {
    k * b * b / (gap * gap)
}

/// Eq (19): `F = k B² / δ`, k [N m/T²].
pub fn force_gap_inverse(b: f64, gap: f64, k: f64) -> f64 {
    k * b * b / gap
}

/// Eq (21): fitted law `F = k1 B² / (δ + k2)`, k1 [N m/T²], k2 [m].
pub fn force_fitted(b: f64, gap: f64, k1: f64, k2: f64) -> f64 {
    k1 * b * b / (gap + k2)
}

/// Eq (24): θ = [1/k1, k2/k1] of the linear least-squares form (22) → (k1, k2).
pub fn fitted_from_theta(theta0: f64, theta1: f64) -> (f64, f64) {
    (1.0 / theta0, theta1 / theta0)
}

/// Which force law a model uses (the Integer parameter `force_model`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum ForceLaw {
    /// 0: eq (2).
    Empirical { s: f64 },
    /// 1: eq (16).
    GapSquared { k: f64 },
    /// 2: eq (19).
    GapInverse { k: f64 },
    /// 3: eq (21).
    Fitted { k1: f64, k2: f64 },
}

impl ForceLaw {
    /// Build from the `force_model` code and the parameters; `Err` names a bad code.
    pub fn from_code(code: i32, s: f64, k_eq16: f64, k_eq19: f64, k1: f64, k2: f64) -> Result<ForceLaw, String> {
        match code {
            0 => Ok(ForceLaw::Empirical { s }),
            1 => Ok(ForceLaw::GapSquared { k: k_eq16 }),
            2 => Ok(ForceLaw::GapInverse { k: k_eq19 }),
            3 => Ok(ForceLaw::Fitted { k1, k2 }),
            c => Err(format!("force_model = {c}: expected 0 (eq 2), 1 (eq 16), 2 (eq 19) or 3 (eq 21)")),
        }
    }

    /// `F = c(δ) B²`: the coefficient c(δ) [N/T²] shared by every law.
    #[inline]
    pub fn coefficient(&self, gap: f64) -> f64 {
        match *self {
            ForceLaw::Empirical { s } => s / MU0,
            ForceLaw::GapSquared { k } => k / (gap * gap),
            ForceLaw::GapInverse { k } => k / gap,
            ForceLaw::Fitted { k1, k2 } => k1 / (gap + k2),
        }
    }

    /// Force [N] at flux density `b` [T] and gap [m].
    #[inline]
    pub fn force(&self, b: f64, gap: f64) -> f64 {
        match *self {
            ForceLaw::Empirical { s } => force_empirical(b, s),
            ForceLaw::GapSquared { k } => force_gap_squared(b, gap, k),
            ForceLaw::GapInverse { k } => force_gap_inverse(b, gap, k),
            ForceLaw::Fitted { k1, k2 } => force_fitted(b, gap, k1, k2),
        }
    }

    /// Flux density [T] that gives force `f` (>= 0) at `gap`: eq (47) for the fitted law,
    /// `B = sqrt(F (δ + k2) / k1)`.
    #[inline]
    pub fn flux_for_force(&self, f: f64, gap: f64) -> f64 {
        (f.max(0.0) / self.coefficient(gap)).sqrt()
    }

    /// The inverse law with its constant computed once (a controller's sample path).
    pub fn inverse(&self) -> InverseLaw {
        let inv_k = match *self {
            ForceLaw::Empirical { s } => MU0 / s,
            ForceLaw::GapSquared { k } | ForceLaw::GapInverse { k } => 1.0 / k,
            ForceLaw::Fitted { k1, .. } => 1.0 / k1,
        };
        InverseLaw { law: *self, inv_k }
    }
}

/// [`ForceLaw::flux_for_force`] with `1/k` precomputed: `B = sqrt(F/coefficient(δ))` without a
/// division.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct InverseLaw {
    law: ForceLaw,
    inv_k: f64,
}

impl InverseLaw {
    /// Flux density [T] for force `f` [N] (>= 0) at `gap` [m]; eq (47) for the fitted law.
    #[inline]
    pub fn flux_for_force(&self, f: f64, gap: f64) -> f64 {
        let inv_coefficient = match self.law {
            ForceLaw::Empirical { .. } => self.inv_k,
            ForceLaw::GapSquared { .. } => gap * gap * self.inv_k,
            ForceLaw::GapInverse { .. } => gap * self.inv_k,
            ForceLaw::Fitted { k2, .. } => (gap + k2) * self.inv_k,
        };
        (f.max(0.0) * inv_coefficient).sqrt()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn theta_of_eq24_gives_the_papers_k1_k2() {
        let (k1, k2) = fitted_from_theta(0.0501126, 6.803929e-5);
        assert!((k1 - 19.955073).abs() / 19.955073 < 1e-6, "k1 = {k1}");
        assert!((k2 - 0.00135773).abs() / 0.00135773 < 1e-5, "k2 = {k2}");
    }

    #[test]
    fn inverse_law_agrees_with_flux_for_force() {
        for law in [
            ForceLaw::Fitted { k1: 19.955073, k2: 0.00135773 },
            ForceLaw::Empirical { s: 0.0019 },
            ForceLaw::GapSquared { k: 0.079 },
            ForceLaw::GapInverse { k: 15.7 },
        ] {
            let inv = law.inverse();
            for gap in [0.002, 0.005, 0.008, 0.0123] {
                for f in [0.0, 1.0, 72.6, 400.0, -3.0] {
                    let (a, b) = (law.flux_for_force(f, gap), inv.flux_for_force(f, gap));
                    assert!((a - b).abs() <= 1e-15 * a.max(1e-300), "{law:?} at {gap}, {f}: {a} vs {b}");
                }
            }
        }
    }

    #[test]
    fn model_notes_flux_at_5mm() {
        // model-notes: at 5 mm, fitted needs B = 0.1521 T, empirical 0.2191 T (m1 = 7.4 kg).
        let w = 7.4 * crate::physics::G;
        let fit = ForceLaw::Fitted { k1: 19.955073, k2: 0.00135773 };
        let emp = ForceLaw::Empirical { s: 0.0019 };
        assert!((fit.flux_for_force(w, 0.005) - 0.1521).abs() < 5e-5);
        assert!((emp.flux_for_force(w, 0.005) - 0.2191).abs() < 5e-5);
        let b = fit.flux_for_force(w, 0.005);
        assert!((fit.force(b, 0.005) - w).abs() < 1e-9);
    }
}
