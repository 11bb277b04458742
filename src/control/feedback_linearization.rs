//! Feedback linearization of the magnet–track system, seed 000 eq (27)–(47), errata fixed.
//!
//! States (model-notes): `x1 = z_m`, `x2 = z_m'`, `x3 = w`, `x4 = w'`. With `c = M/m1`
//! (eq 34 in beam form: `c = m2 / (2 m1 φ1²)`) the output `y = x1 + c x3` has
//! `y'' = g − c ω1² x3`: the magnetic force cancels, the relative degree is 4 and
//! - `z = [x1 + c x3, x2 + c x4, g − c ω1² x3, −c ω1² x4]` (eq 41),
//! - `z4' = −c ω1² (F/M − ω1² x3)`, so `F = M ω1² x3 + m1 v / ω1²` gives `z4' = −v`
//!   (eq 40 with the missing `x3` of erratum 1),
//! - `v = a1 (z1 − ẑ1) + a2 z2 + a3 z3 + a4 z4` (eq 43) gives
//!   `G(s) = 1/(s⁴ + a4 s³ + a3 s² + a2 s + a1)` (eq 44),
//! - `ẑ1 = δ_ref + (1 + c) x3_eq`, `x3_eq = m1 g / (M ω1²)` (erratum 5).
//!
//! Track damping is not part of the law (the paper's model has none; with it the relative
//! degree drops to 3); the rig's ζ = 0.02 is left to the loop's robustness.
//!
//! **Rigid track.** With `ω1 → ∞` the quasi-static track gives `c ω1² x3 → F/m1`, so
//! `z3 → g − F/m1 = δ''` and `z4 → −F'/m1`: the same z-coordinates are gap, gap rate,
//! acceleration and jerk, and `z4' = −v` becomes `F'' = m1 v`. On a rigid track the
//! controller therefore integrates its force command twice (a dynamic extension) and the
//! closed loop keeps the paper's polynomial and poles exactly; at rest `v = 0` forces
//! `δ = δ_ref` with no steady-state error.

use crate::physics::G;
use serde::{Deserialize, Serialize};

/// Gains of eq (43).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Gains {
    pub a1: f64,
    pub a2: f64,
    pub a3: f64,
    pub a4: f64,
}

impl Gains {
    /// The paper's gains (section 5).
    pub const PAPER: Gains = Gains { a1: 5e6, a2: 4e5, a3: 8200.0, a4: 120.0 };

    /// Routh–Hurwitz for `s⁴ + a4 s³ + a3 s² + a2 s + a1` (erratum 3 of eq 45):
    /// all `a_i > 0`, `a4 a3 > a2`, `a4 a3 a2 > a2² + a4² a1`.
    pub fn hurwitz(&self) -> bool {
        let Gains { a1, a2, a3, a4 } = *self;
        a1 > 0.0 && a2 > 0.0 && a3 > 0.0 && a4 > 0.0 && a4 * a3 > a2 && a4 * a3 * a2 > a2 * a2 + a4 * a4 * a1
    }

    /// Closed-loop characteristic polynomial coefficients, highest power first (eq 44).
    pub fn characteristic(&self) -> [f64; 5] {
        [1.0, self.a4, self.a3, self.a2, self.a1]
    }

    /// Eq (43).
    #[inline]
    pub fn v(&self, z: &[f64; 4], z1_ref: f64) -> f64 {
        self.a1 * (z[0] - z1_ref) + self.a2 * z[1] + self.a3 * z[2] + self.a4 * z[3]
    }
}

/// The elastic-track constants the law needs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TrackConstants {
    pub m1: f64,
    /// Modal mass at the magnet M = m2/(2 φ1²) [kg].
    pub modal_mass: f64,
    /// ω1 [rad/s].
    pub omega: f64,
}

impl TrackConstants {
    /// Eq (34): c = M / m1.
    #[inline]
    pub fn c(&self) -> f64 {
        self.modal_mass / self.m1
    }

    /// Eq (41): z from x = [z_m, z_m', w, w'].
    #[inline]
    pub fn z(&self, x: &[f64; 4]) -> [f64; 4] {
        let c = self.c();
        let w2 = self.omega * self.omega;
        [x[0] + c * x[2], x[1] + c * x[3], G - c * w2 * x[2], -c * w2 * x[3]]
    }

    /// Erratum 5: x3_eq = m1 g / (M ω1²) and ẑ1 = δ_ref + (1 + c) x3_eq.
    #[inline]
    pub fn z1_ref(&self, gap_ref: f64) -> f64 {
        let x3_eq = self.m1 * G / (self.modal_mass * self.omega * self.omega);
        gap_ref + (1.0 + self.c()) * x3_eq
    }

    /// Eq (40) corrected: F = M ω1² x3 + m1 v / ω1².
    #[inline]
    pub fn force(&self, x3: f64, v: f64) -> f64 {
        let w2 = self.omega * self.omega;
        self.modal_mass * w2 * x3 + self.m1 * v / w2
    }
}

/// Rigid-track z-coordinates from gap, gap rate and the force command and its rate.
/// [`TrackConstants`] with every parameter-derived product computed once for the sample path:
/// `c` (eq 34), `c ω1²` (eq 41), `ẑ1 − δ_ref = (1 + c) x3_eq` (erratum 5), `M ω1²` and
/// `m1/ω1²` (eq 40). Same relations, multiplications instead of the divisions.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TrackLaw {
    c: f64,
    c_w2: f64,
    z1_offset: f64,
    m_w2: f64,
    m1_over_w2: f64,
}

impl TrackConstants {
    pub fn compile(&self) -> TrackLaw {
        let w2 = self.omega * self.omega;
        TrackLaw { c: self.c(), c_w2: self.c() * w2, z1_offset: self.z1_ref(0.0), m_w2: self.modal_mass * w2, m1_over_w2: self.m1 / w2 }
    }
}

impl TrackLaw {
    /// Eq (41): [`TrackConstants::z`].
    #[inline]
    pub fn z(&self, x: &[f64; 4]) -> [f64; 4] {
        [x[0] + self.c * x[2], x[1] + self.c * x[3], G - self.c_w2 * x[2], -self.c_w2 * x[3]]
    }

    /// Erratum 5: [`TrackConstants::z1_ref`].
    #[inline]
    pub fn z1_ref(&self, gap_ref: f64) -> f64 {
        gap_ref + self.z1_offset
    }

    /// Eq (40): [`TrackConstants::force`].
    #[inline]
    pub fn force(&self, x3: f64, v: f64) -> f64 {
        self.m_w2 * x3 + self.m1_over_w2 * v
    }
}

#[inline]
pub fn z_rigid(gap: f64, gap_rate: f64, f: f64, f_dot: f64, m1: f64) -> [f64; 4] {
    [gap, gap_rate, G - f / m1, -f_dot / m1]
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Largest real part of the roots of `s⁴ + a4 s³ + a3 s² + a2 s + a1`: the eigenvalues
    /// of its companion matrix (an independent check of the Routh conditions).
    fn largest_real_part(g: &Gains) -> f64 {
        let c = nalgebra::Matrix4::new(-g.a4, -g.a3, -g.a2, -g.a1, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0);
        c.complex_eigenvalues().iter().map(|z| z.re).fold(f64::NEG_INFINITY, f64::max)
    }

    /// One case per Routh condition of erratum 3, each failing that condition alone where it
    /// can: (1) a coefficient not positive, (3) `a4 a3 a2 > a2² + a4² a1` alone. Condition (2)
    /// `a4 a3 > a2` cannot fail alone: with positive coefficients `a4 a3 ≤ a2` gives
    /// `a4 a3 a2 ≤ a2² < a2² + a4² a1`, so (3) fails with it. Each verdict is checked against
    /// the roots.
    #[test]
    fn each_routh_condition_is_needed() {
        let p = Gains::PAPER;
        let cond2 = |g: &Gains| g.a4 * g.a3 > g.a2;
        let cond3 = |g: &Gains| g.a4 * g.a3 * g.a2 > g.a2 * g.a2 + g.a4 * g.a4 * g.a1;
        assert!(p.hurwitz() && largest_real_part(&p) < 0.0);
        // (1): a1 < 0 (a root at s > 0); (2) and (3) still hold.
        let g1 = Gains { a1: -1e5, ..p };
        assert!(cond2(&g1) && cond3(&g1) && !g1.hurwitz());
        // (2) with (3): a4 small.
        let g2 = Gains { a4: 10.0, ..p };
        assert!(!cond2(&g2) && !cond3(&g2) && !g2.hurwitz());
        // (3) alone: a1 large (a4² a1 = 2.88e11 > a4 a3 a2 − a2² = 2.336e11).
        let g3 = Gains { a1: 2e7, ..p };
        assert!(cond2(&g3) && !cond3(&g3) && !g3.hurwitz());
        for g in [g1, g2, g3] {
            assert!(largest_real_part(&g) > 0.0, "{g:?}: the roots say stable");
        }
        // Just inside (3): stable by both.
        let g4 = Gains { a1: 1.6e7, ..p };
        assert!(g4.hurwitz() && largest_real_part(&g4) < 0.0);
        // Many random gains: the conditions and the roots agree.
        let mut x = 0x2545_f491_4f6c_dd1d_u64;
        let mut u = || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            (x >> 11) as f64 / (1u64 << 53) as f64
        };
        for _ in 0..2000 {
            let g = Gains {
                a1: p.a1 * 10f64.powf(4.0 * u() - 2.0),
                a2: p.a2 * 10f64.powf(2.0 * u() - 1.0),
                a3: p.a3 * 10f64.powf(2.0 * u() - 1.0),
                a4: p.a4 * 10f64.powf(2.0 * u() - 1.0),
            };
            let re = largest_real_part(&g);
            if re.abs() > 1e-6 * g.a4 {
                assert_eq!(g.hurwitz(), re < 0.0, "{g:?}: largest real part {re}");
            }
        }
    }

    #[test]
    fn equilibrium_force_is_the_weight() {
        let t = TrackConstants { m1: 7.4, modal_mass: 2.66, omega: (20000.0f64 / 2.66).sqrt() };
        let x3 = 7.4 * G / 20000.0;
        let x = [0.005 + x3, 0.0, x3, 0.0];
        let z = t.z(&x);
        assert!(z[2].abs() < 1e-12);
        let v = Gains::PAPER.v(&z, t.z1_ref(0.005));
        assert!(v.abs() < 1e-6, "v = {v}");
        assert!((t.force(x3, v) - 7.4 * G).abs() < 1e-9);
    }

    /// The compiled law is the same relations: equal to rounding on states around the rig's
    /// equilibrium, for soft and stiff tracks.
    #[test]
    fn compiled_track_law_agrees_with_the_constants() {
        for (m1, mm, k) in [(7.4, 2.66, 20000.0), (7.4, 2.66, 1e5), (30.0, 12.0, 3e6)] {
            let t = TrackConstants { m1, modal_mass: mm, omega: (k / mm).sqrt() };
            let l = t.compile();
            let rel = |a: f64, b: f64| (a - b).abs() / b.abs().max(1e-300);
            for (i, x) in [[0.0053, 0.01, 3.6e-4, -0.02], [0.0049, -0.2, 1e-3, 0.3], [0.008, 0.0, 0.0, 0.0]].iter().enumerate() {
                let (a, b) = (t.z(x), l.z(x));
                for j in 0..4 {
                    assert!(rel(a[j], b[j]) < 1e-14 || (a[j] - b[j]).abs() < 1e-15, "z{j} case {i}: {} vs {}", a[j], b[j]);
                }
                assert!(rel(t.z1_ref(x[0]), l.z1_ref(x[0])) < 1e-15);
                let v = 1e4 * (i as f64 - 1.0);
                assert!(rel(t.force(x[2], v), l.force(x[2], v)) < 1e-14);
            }
        }
    }
}
