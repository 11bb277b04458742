//! Seed 001 control laws for the double-electromagnet module (sign convention of
//! [`crate::physics::dem_module`]: gaps down-positive, magnet forces up-positive, loads down-positive).
//!
//! - [`Decoupling`]: the MIMO feedback-linearizing law, eq (13)–(14) and (22), with the
//!   corrected `K_nm = (L + l)/(2 K l)` (model notes erratum 1). It makes `d1'' = v1`,
//!   `d2'' = v2` exactly (eq 24) when the currents are those commanded.
//! - [`outer_loop`]: the pole-placement loops of eq (18)–(21), `v = R1 r − k11 d − k12 d'`
//!   (`k11 = 2500`, `k12 = 70.7`, `R1 = 2500`: poles −35.35 ± 35.35j), with optional integral
//!   action `+ k_int ∫(r − d) dt` against unmeasured loads (section 4.2, measure 2).
//! - [`Pid`]: the reference controller "designed for a single electromagnet": each magnet on
//!   its own, carrying half the bracket, from its own sensor gap only.
//! - [`current_loop`]: the proportional current loop of the cascade (section 2.2, end).

use crate::physics::dem_module::{current_for_force, DemGeometry};
use crate::physics::G;
use serde::{Deserialize, Serialize};

/// The constants of eq (14), corrected, and of eq (5).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Decoupling {
    pub k: f64,
    pub k_nm: f64,
    pub k_ns: f64,
    pub k_g: f64,
    pub k_vm: f64,
    pub k_vs: f64,
    pub p: f64,
    pub q: f64,
}

impl Decoupling {
    /// Eq (14) constants from the geometry and `K` of eq (6).
    pub fn new(geo: &DemGeometry, k: f64) -> Decoupling {
        let (m, i, big_l, l) = (geo.m(), geo.i_pitch(), geo.l_sensor(), geo.l_magnet());
        Decoupling {
            k,
            // The paper prints (l + L)/(2 K L); the moment balance needs (L + l)/(2 K l).
            k_nm: (big_l + l) / (2.0 * k * l),
            k_ns: (l - big_l) / (2.0 * k * l),
            k_g: m / (2.0 * k),
            k_vm: (i + m * big_l * l) / (4.0 * k * big_l * l),
            k_vs: (i - m * big_l * l) / (4.0 * k * big_l * l),
            p: (big_l + l) / (2.0 * big_l),
            q: (big_l - l) / (2.0 * big_l),
        }
    }

    /// Eq (23): the magnet forces `(F1, F2)` the law asks for, `F = K (…)`, before the
    /// physical limit `F ≥ 0`.
    #[inline]
    pub fn forces(&self, n1: f64, n2: f64, v1: f64, v2: f64) -> (f64, f64) {
        let c = self;
        (
            c.k * (c.k_nm * n1 + c.k_ns * n2 + c.k_g * G - c.k_vm * v1 + c.k_vs * v2),
            c.k * (c.k_nm * n2 + c.k_ns * n1 + c.k_g * G - c.k_vm * v2 + c.k_vs * v1),
        )
    }

    /// Eq (22): the currents `(i1, i2)`, `i1 = (P d1 + Q d2) √(…)`. A negative bracket
    /// (the law would need a magnet to push) gives zero current.
    #[inline]
    pub fn currents(&self, d1: f64, d2: f64, n1: f64, n2: f64, v1: f64, v2: f64) -> (f64, f64) {
        let (f1, f2) = self.forces(n1, n2, v1, v2);
        let (g1, g2) = (self.p * d1 + self.q * d2, self.q * d1 + self.p * d2);
        (current_for_force(self.k, f1, g1), current_for_force(self.k, f2, g2))
    }
}

/// Gains of the outer loops, eq (18)–(21).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct OuterGains {
    pub k11: f64,
    pub k12: f64,
    pub r1: f64,
    /// Integral gain [1/s³] (0: the paper's law).
    pub k_int: f64,
}

impl OuterGains {
    /// Eq (18)–(20): pole placement of `s² + k12 s + k11` for the poles `σ ± jω`:
    /// `k11 = σ² + ω²`, `k12 = −2σ`, and `R1 = k11` for unit steady-state gain.
    pub fn from_poles(sigma: f64, omega: f64) -> OuterGains {
        let k11 = sigma * sigma + omega * omega;
        OuterGains { k11, k12: -2.0 * sigma, r1: k11, k_int: 0.0 }
    }

    /// Closed loop `s³ + k12 s² + k11 s + k_int` (or the quadratic) is Hurwitz.
    pub fn stable(&self) -> bool {
        self.k11 > 0.0 && self.k12 > 0.0 && self.k_int >= 0.0 && self.k12 * self.k11 > self.k_int
    }
}

/// Eq (20)/(21): `v = R1 r − k11 d − k12 d' + k_int z`, `z = ∫(r − d) dt`.
#[inline]
pub fn outer_loop(g: &OuterGains, r: f64, d: f64, d_dot: f64, z: f64) -> f64 {
    g.r1 * r - g.k11 * d - g.k12 * d_dot + g.k_int * z
}

/// The reference PID of one magnet, designed as if it alone carried mass `m_s` (half the
/// bracket) at its own sensor gap: `F = m_s (g + kp e + kd e') + F_I`, `F_I' = m_s ki e`,
/// `e = d − r` (a gap too large asks for more force), current from the single-magnet force
/// law at the sensor gap, `i = d √(F/K)`. On a single magnet the closed loop is
/// `s³ + kd s² + kp s + ki`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Pid {
    pub m_s: f64,
    pub kp: f64,
    pub ki: f64,
    pub kd: f64,
    pub k: f64,
}

impl Pid {
    /// Gains placing the single-magnet poles at `σ ± jω` and `−a`:
    /// `(s² − 2σ s + σ² + ω²)(s + a)`.
    pub fn gains_for_poles(sigma: f64, omega: f64, a: f64) -> (f64, f64, f64) {
        let (c1, c0) = (-2.0 * sigma, sigma * sigma + omega * omega);
        (c0 + c1 * a, c0 * a, c1 + a) // (kp, ki, kd)
    }

    pub fn stable(&self) -> bool {
        self.kp > 0.0 && self.kd > 0.0 && self.ki >= 0.0 && self.kd * self.kp > self.ki
    }

    /// Force command [N] from the gap error, its rate and the integral state `f_i` [N].
    #[inline]
    pub fn force(&self, d: f64, d_dot: f64, r: f64, f_i: f64) -> f64 {
        self.m_s * (G + self.kp * (d - r) + self.kd * d_dot) + f_i
    }

    /// Rate of the integral state [N/s].
    #[inline]
    pub fn integral_rate(&self, d: f64, r: f64) -> f64 {
        self.m_s * self.ki * (d - r)
    }

    /// The integral state that makes the force command `f0` at zero error and rate
    /// (bumpless start from a levitating steady state).
    pub fn integral_for_force(&self, f0: f64) -> f64 {
        f0 - self.m_s * G
    }

    /// Current [A] for force `f` by the single-magnet law at the sensor gap `d`.
    #[inline]
    pub fn current(&self, f: f64, d: f64) -> f64 {
        current_for_force(self.k, f, d.max(1e-6))
    }

    /// Commanded acceleration of the single-magnet design, `d'' = g − F/m_s`.
    pub fn acceleration(&self, f: f64) -> f64 {
        G - f / self.m_s
    }
}

/// The proportional current loop: `u = k_c (i_cmd − i) + R_ff i_cmd`, clipped to `±u_max`.
/// With the resistance feed-forward `R_ff = R` the loop has no steady-state error; its time
/// constant is `L(δ)/(k_c + R)` with `L = 2K/δ` (eq 7), about 1 ms for `k_c = 80 V/A` at 5 mm.
#[inline]
pub fn current_loop(k_c: f64, r_ff: f64, u_max: f64, i_cmd: f64, i: f64) -> f64 {
    (k_c * (i_cmd - i) + r_ff * i_cmd).clamp(-u_max, u_max)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::physics::dem_module::{force, force_constant};

    #[test]
    fn eq18_gains_from_the_poles() {
        let g = OuterGains::from_poles(-35.35, 35.35);
        assert!((g.k11 - 2500.0).abs() < 1.0, "k11 = {}", g.k11);
        assert!((g.k12 - 70.7).abs() < 1e-12);
        assert_eq!(g.r1, g.k11);
    }

    #[test]
    fn decoupling_inverts_eq3_exactly() {
        let geo = DemGeometry::TABLE1;
        let k = force_constant(663.0, 0.0015);
        let c = Decoupling::new(&geo, k);
        for &(d1, d2, n1, n2, v1, v2) in
            &[(0.005, 0.005, 36.5, 36.5, 0.0, 0.0), (0.0042, 0.0061, 10.0, 60.0, 3.0, -2.0), (0.007, 0.003, 0.0, 0.0, -4.0, 5.0)]
        {
            let (i1, i2) = c.currents(d1, d2, n1, n2, v1, v2);
            let (g1, g2) = geo.magnet_gaps(d1, d2);
            let (a1, a2) = geo.accelerations(force(k, i1, g1), force(k, i2, g2), n1, n2);
            assert!((a1 - v1).abs() < 1e-12 * G.max(v1.abs()) * 10.0, "d1'' = {a1}, v1 = {v1}");
            assert!((a2 - v2).abs() < 1e-12 * G.max(v2.abs()) * 10.0, "d2'' = {a2}, v2 = {v2}");
        }
    }

    #[test]
    fn the_printed_k_nm_breaks_the_decoupling() {
        // With the paper's (l + L)/(2 K L) a load on A would move A: the erratum is real.
        let geo = DemGeometry::TABLE1;
        let k = force_constant(663.0, 0.0015);
        let mut c = Decoupling::new(&geo, k);
        c.k_nm = (geo.l_magnet() + geo.l_sensor()) / (2.0 * k * geo.l_sensor());
        let (i1, i2) = c.currents(0.005, 0.005, 50.0, 0.0, 0.0, 0.0);
        let (a1, _) = geo.accelerations(force(k, i1, 0.005), force(k, i2, 0.005), 50.0, 0.0);
        assert!(a1.abs() > 1.0, "d1'' = {a1}");
    }

    #[test]
    fn pid_gains_for_the_paper_poles() {
        let (kp, ki, kd) = Pid::gains_for_poles(-35.35, 35.35, 10.0);
        assert!((kd - 80.7).abs() < 1e-9);
        assert!((kp - (2499.245 + 707.0)).abs() < 1e-6);
        assert!((ki - 24992.45).abs() < 1e-6);
    }
}
