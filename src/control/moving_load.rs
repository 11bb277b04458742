//! The girder seen from the moving magnet, and feedback linearization of the gap on it
//! (issue 14: a vehicle crossing a row of simply supported spans).
//!
//! The magnet runs at `x(t) = x0 + V t` over `n_spans` identical simply supported spans of
//! length `L` (as `GuidewayBeam`); on span `j` its local position is `ξ = (x − jL)/L`. The law
//! is told the span's first mode as for a standing load: `m2 = ρA L`, `k_t = m2 ω1²`, `ζ`.
//! Seen from the magnet (down-positive, gap `δ = z_m − w`, SI units):
//!
//! - (ML1) `w = φ q + w_r`: the first mode, `φ = sin(πξ)` (eq 9, 11), and the quasi-static
//!   rest of the modes;
//! - (ML2) `q̈ + 2ζω1 q̇ + ω1² q = φ F/M`, `M = m2/2 = ρA L/2` (eq 12–13), the span at rest
//!   when the magnet reaches it (one magnet; each span rings on its own after it);
//! - (ML3) `w_r = F f_r(ξ)`: modes 2, 3, … are stiff (`ω_i = i² ω1`) and the load on them
//!   changes slowly, so they follow it statically; their compliance at the load point is the
//!   Euler–Bernoulli beam's, `ξ²(1 − ξ)² L³/(3 EI) = π⁴ ξ²(1 − ξ)²/(6 M ω1²)` (eq 10 gives
//!   `EI = 2 M ω1² L³/π⁴`), less the first mode's `sin²(πξ)/(M ω1²)`. At a quarter span it is
//!   12 % of the compliance (70 µm of the 0.56 mm the magnet's weight deflects it there);
//! - (ML4) the shape as the magnet moves: `φ̇ = (πV/L) cos πξ`, `φ̈ = −(πV/L)² sin πξ`;
//! - (ML5) `ẅ = a_free + (φ²/M) F`: the track's acceleration under the magnet, the part the
//!   force gives it this instant and the rest,
//!   `a_free = φ̈ q + 2 φ̇ q̇ − φ (ω1² q + 2ζω1 q̇) + F f_r'' (V/L)²` (the load's own rate
//!   in `w_r` left out);
//! - (ML6) `δ̈ = g − F/m1 − ẅ`, so `F = (g − ν − a_free)/(1/m1 + φ²/M)` gives `δ̈ = ν`
//!   exactly on this model: the force the gap needs, less what the girder's motion does to the
//!   gap, shared between magnet and girder as their masses take it;
//! - (ML7) `ν = c̈ − kp (δ − δ_ref − c) − kd (δ̇ − ċ)`, with `c = 0` except around a support:
//! - (ML8) **the supports.** Where the magnet leaves a deflected span for the next one (at
//!   rest) or for the far side, the track under it turns by the span's end slope: its velocity
//!   jumps by `Δv = (πV/L) q_s` (`q_s` the first mode when the magnet reaches the support;
//!   `w_r` has no slope there). A magnet that follows the gap exactly must take that jump in
//!   its own velocity, which an attractive force cannot give it: with the force at 0 it
//!   decelerates at `g`, and the gap moves by `Δv²/(2g)` (0.9 mm at 40 m/s). The law therefore
//!   lets the magnet take the jump as a ramp of acceleration `a_support` centred on the support
//!   crossing `t_s`, over `T = |Δv|/a_support`: the gap reference moves by the difference between
//!   the track's kink and its average over `T`,
//!   `c = Δv (τ + T/2)²/(2T)` for `−T/2 ≤ τ ≤ 0`, `c = Δv (T/2 − τ)²/(2T)` for `0 < τ ≤ T/2`
//!   (`τ = t − t_s`), at most `Δv T/8 = Δv²/(8 a_support)`. `q_s` is predicted when the magnet
//!   is within `T/2` of the support, by the free first mode (ML2 with the load's mean static
//!   part `φ F/(2 M ω1²)` over the span's last part, where `φ → 0`), and then held.
//!
//! **Why the gap, not seed 000's flat output.** Seed 000 linearizes `y = z_m + (M/m1 φ1²) w`,
//! the momentum-weighted position of magnet and track, in which the force cancels (relative
//! degree 4). On a moving load the modal mass at the magnet `M/φ²` is infinite at every
//! support and changes as the magnet moves, so that output does not exist along a row of
//! spans. The gap itself has relative degree 2 in the force (ML6); the girder's mode is then
//! the zero dynamics, and it is stable: with `δ̈ = ν` the magnet rides on the girder as an
//! added mass and the girder's own damping decays it. Off the spans (`φ = 0`, `w_r = 0`) the
//! law is the PD law of [`super::pd`]; on them it cancels the girder's motion that the
//! first-mode model and the quasi-static rest predict, which PD leaves to its feedback.
//!
//! The model runs open loop on the force estimated from the measured flux (the track's
//! input, as the observer of seed 000 section 4.3 takes it): it needs no track measurement,
//! and a mode it does not know (modes 2, 3, … beyond their static part) is a disturbance the
//! gap feedback (ML7) rejects, not a state it mis-estimates.

use crate::physics::beam::Oscillator;
use crate::physics::G;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// The row of spans and the magnet's motion along it, as the controller is told them.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Spans {
    /// Span length L [m].
    pub span: f64,
    pub n_spans: usize,
    /// Magnet position at t = 0 [m] and speed [m/s]: `x = x0 + V t`.
    pub x0: f64,
    pub speed: f64,
    /// Modal mass of the first mode `M = m2/2` [kg], its frequency ω1 [rad/s], damping ratio.
    pub modal_mass: f64,
    pub omega: f64,
    pub zeta: f64,
    /// (ML8): the magnet's acceleration allotted to a support crossing [m/s²] (0: none).
    pub a_support: f64,
}

impl Spans {
    /// From the controller's told first mode: `m2 = ρA L` [kg], `k_t = m2 ω1²` [N/m].
    #[allow(clippy::too_many_arguments)]
    pub fn new(span: f64, n_spans: i32, x0: f64, speed: f64, m2: f64, k_t: f64, zeta: f64, a_support: f64) -> Result<Spans, String> {
        if !(span > 0.0 && span.is_finite() && m2 > 0.0 && k_t > 0.0 && (0.0..1.0).contains(&zeta) && x0.is_finite() && speed.is_finite()) {
            return Err(format!(
                "the moving-load law (track_model = 3) needs L > 0, m2 > 0, k_t > 0, 0 <= zeta_t < 1, finite x0 and V (got L = {span}, m2 = {m2}, k_t = {k_t}, zeta_t = {zeta}, x0 = {x0}, V = {speed})"
            ));
        }
        if !(a_support >= 0.0 && a_support.is_finite()) {
            return Err(format!("a_support = {a_support} must be >= 0"));
        }
        let n_spans =
            usize::try_from(n_spans).ok().filter(|n| (1..=100).contains(n)).ok_or(format!("n_spans = {n_spans} must be 1 to 100"))?;
        Ok(Spans { span, n_spans, x0, speed, modal_mass: 0.5 * m2, omega: (k_t / m2).sqrt(), zeta, a_support })
    }

    /// The magnet's position [m] at time `t` [s].
    #[inline]
    pub fn position(&self, t: f64) -> f64 {
        self.x0 + self.speed * t
    }

    /// The span under `x` (0-based) and the local position ξ on it, `None` off the row; a
    /// point on an inner support belongs to the span after it (as in `GuidewayBeam`).
    #[inline]
    pub fn span_at(&self, x: f64) -> Option<(usize, f64)> {
        let row = self.n_spans as f64 * self.span;
        if !(0.0..=row).contains(&x) {
            return None;
        }
        let j = ((x / self.span).floor() as usize).min(self.n_spans - 1);
        Some((j, (x - j as f64 * self.span) / self.span))
    }

    /// (ML4): `(φ, φ̇, φ̈)` at ξ.
    #[inline]
    pub fn shape(&self, xi: f64) -> (f64, f64, f64) {
        let k = PI * self.speed / self.span;
        let (s, c) = (PI * xi).sin_cos();
        (s, k * c, -k * k * s)
    }

    /// (ML3): the quasi-static compliance of modes 2, 3, … at the load point, `f_r(ξ)` [m/N]
    /// and its second derivative in ξ [m/N].
    #[inline]
    pub fn residual_compliance(&self, xi: f64) -> (f64, f64) {
        let k = 1.0 / (self.modal_mass * self.omega * self.omega);
        let p4 = PI.powi(4);
        let f = p4 * xi * xi * (1.0 - xi) * (1.0 - xi) / 6.0 - (PI * xi).sin().powi(2);
        let f2 = p4 * (1.0 - 6.0 * xi + 6.0 * xi * xi) / 3.0 - 2.0 * PI * PI * (2.0 * PI * xi).cos();
        (k * f, k * f2)
    }
}

/// The track under the magnet as the model gives it.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct TrackAtMagnet {
    /// Deflection w [m] and its rate ẇ [m/s] (ML1).
    pub w: f64,
    pub w_dot: f64,
    /// `a_free` of (ML5) [m/s²].
    pub a_free: f64,
    /// `φ²/M` of (ML5) [1/kg].
    pub coupling: f64,
    /// (ML8): the gap reference's offset `c` [m] and its rates `ċ` [m/s], `c̈` [m/s²].
    pub c: f64,
    pub c_dot: f64,
    pub c_ddot: f64,
}

/// (ML8): a support crossing at `t_s` [s] with the track's velocity jump `dv` [m/s], taken
/// over `width` [s].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Kink {
    pub t_s: f64,
    pub dv: f64,
    pub width: f64,
}

impl Kink {
    /// (ML8): `(c, ċ, c̈)` at time `t` [s].
    #[inline]
    pub fn offset(&self, t: f64) -> (f64, f64, f64) {
        let (tau, half) = (t - self.t_s, 0.5 * self.width);
        if self.width <= 0.0 || tau.abs() > half {
            return (0.0, 0.0, 0.0);
        }
        let a = self.dv / self.width;
        if tau <= 0.0 {
            let r = tau + half;
            (0.5 * a * r * r, a * r, a)
        } else {
            let r = half - tau;
            (0.5 * a * r * r, -a * r, a)
        }
    }
}

/// The first mode of the span under the magnet (ML2): which span, `q`, `q̇`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Girder {
    spans: Spans,
    osc: Oscillator,
    span: Option<usize>,
    q: f64,
    q_dot: f64,
    /// (ML8): the support crossing being taken.
    kink: Option<Kink>,
}

impl Girder {
    /// The model sampled at `ts` [s], started at time `t` [s] statically deflected under the
    /// load `f` [N] (at rest off the row).
    pub fn new(spans: Spans, ts: f64, t: f64, f: f64) -> Girder {
        let mut g = Girder { spans, osc: Oscillator::new(spans.omega, spans.zeta, ts), span: None, q: 0.0, q_dot: 0.0, kink: None };
        if let Some((j, xi)) = spans.span_at(spans.position(t)) {
            g.span = Some(j);
            g.q = static_modal_coordinate(spans.shape(xi).0, f, spans.modal_mass, spans.omega);
        }
        g
    }

    /// (ML1)–(ML5) at time `t` [s] under the load `f` [N]. A span the magnet has just reached
    /// starts at rest.
    #[inline]
    pub fn track(&mut self, t: f64, f: f64) -> TrackAtMagnet {
        let (c, c_dot, c_ddot) = self.support(t, f);
        let s = &self.spans;
        let Some((j, xi)) = s.span_at(s.position(t)) else {
            self.span = None;
            return TrackAtMagnet { c, c_dot, c_ddot, ..TrackAtMagnet::default() };
        };
        if self.span != Some(j) {
            self.span = Some(j);
            self.q = 0.0;
            self.q_dot = 0.0;
        }
        let (phi, phi_dot, phi_ddot) = s.shape(xi);
        let (f_r, f_r2) = s.residual_compliance(xi);
        let rate = s.speed / s.span;
        let (q, qd, w1) = (self.q, self.q_dot, s.omega);
        // d f_r/dξ by a central difference of (ML3) (used for ẇ only).
        let e = 1e-6;
        let f_r1 = (s.residual_compliance(xi + e).0 - s.residual_compliance(xi - e).0) / (2.0 * e);
        TrackAtMagnet {
            w: phi * q + f * f_r,
            w_dot: phi_dot * q + phi * qd + f * f_r1 * rate,
            a_free: phi_ddot * q + 2.0 * phi_dot * qd - phi * (w1 * w1 * q + 2.0 * s.zeta * w1 * qd) + f * f_r2 * rate * rate,
            coupling: phi * phi / s.modal_mass,
            c,
            c_dot,
            c_ddot,
        }
    }

    /// (ML8) at time `t` [s] under the load `f` [N]: start taking the next support when the
    /// magnet is within half the window of it, hold it until the window has passed.
    fn support(&mut self, t: f64, f: f64) -> (f64, f64, f64) {
        if let Some(k) = self.kink {
            if t <= k.t_s + 0.5 * k.width {
                return k.offset(t);
            }
            self.kink = None;
        }
        let s = self.spans;
        let (Some(j), true) = (self.span, s.speed > 0.0 && s.a_support > 0.0) else {
            return (0.0, 0.0, 0.0);
        };
        let Some((here, xi)) = s.span_at(s.position(t)) else {
            return (0.0, 0.0, 0.0);
        };
        if here != j {
            // The model has not yet started this span (its first sample resets it).
            return (0.0, 0.0, 0.0);
        }
        let t_s = ((j + 1) as f64 * s.span - s.x0) / s.speed;
        let ahead = t_s - t;
        if !(ahead > 0.0) {
            return (0.0, 0.0, 0.0);
        }
        // The first mode at the support: free from now, about the load's mean static part.
        let q_mean = 0.5 * static_modal_coordinate(s.shape(xi).0, f, s.modal_mass, s.omega);
        let (mut q, mut qd) = (self.q, self.q_dot);
        Oscillator::new(s.omega, s.zeta, ahead).advance(&mut q, &mut qd, q_mean);
        let dv = std::f64::consts::PI * s.speed / s.span * q;
        let width = dv.abs() / s.a_support;
        if ahead > 0.5 * width {
            return (0.0, 0.0, 0.0);
        }
        let k = Kink { t_s, dv, width };
        self.kink = Some(k);
        k.offset(t)
    }

    /// Advance (ML2) over one sample from time `t` [s] under the load `f` [N], held.
    #[inline]
    pub fn advance(&mut self, t: f64, f: f64) {
        let s = &self.spans;
        if let Some((j, xi)) = s.span_at(s.position(t)) {
            if self.span == Some(j) {
                let q_static = static_modal_coordinate(s.shape(xi).0, f, s.modal_mass, s.omega);
                self.osc.advance(&mut self.q, &mut self.q_dot, q_static);
            }
        }
    }

    /// First-mode coordinate `q` [m] and rate [m/s] (for tests).
    pub fn modal_state(&self) -> (f64, f64) {
        (self.q, self.q_dot)
    }
}

/// Eq (12) at rest for the magnet's force: `q = φ F/(M ω1²)` [m].
#[inline]
fn static_modal_coordinate(phi: f64, f: f64, modal_mass: f64, omega: f64) -> f64 {
    phi * f / (modal_mass * omega * omega)
}

/// (ML6) with (ML7): the force [N] that gives `δ̈ = ν = c̈ − kp (e − c) − kd (ė − ċ)` on the
/// model, `e = δ − δ_ref`.
#[inline]
pub fn force(m1: f64, kp: f64, kd: f64, gap: f64, gap_rate: f64, gap_ref: f64, track: &TrackAtMagnet) -> f64 {
    let nu = track.c_ddot - kp * (gap - gap_ref - track.c) - kd * (gap_rate - track.c_dot);
    (G - nu - track.a_free) / (1.0 / m1 + track.coupling)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spans(speed: f64) -> Spans {
        // The crossing's span: 2 m, 19.6 kg, first mode at the rig's 13.8 Hz.
        Spans::new(2.0, 3, -1.0, speed, 19.6, 19.6 * 20000.0 / 2.66, 0.02, 0.0).unwrap()
    }

    /// (ML3): the first mode plus the residual is the Euler–Bernoulli compliance at the load
    /// point, `ξ²(1 − ξ)² L³/(3 EI)`, and the residual is the sum of modes 2.. of eq (10)–(12).
    #[test]
    fn residual_compliance_completes_the_first_mode() {
        let s = spans(10.0);
        let k1 = s.modal_mass * s.omega * s.omega;
        let ei = 2.0 * k1 * s.span.powi(3) / PI.powi(4);
        for xi in [0.05, 0.25, 0.5, 0.8] {
            let exact = xi * xi * (1.0 - xi) * (1.0 - xi) * s.span.powi(3) / (3.0 * ei);
            let (f_r, _) = s.residual_compliance(xi);
            assert!((f_r + (PI * xi).sin().powi(2) / k1 - exact).abs() < 1e-12 * exact.max(1e-9), "ξ = {xi}");
            let modes: f64 = (2..2000).map(|i| (i as f64 * PI * xi).sin().powi(2) / (k1 * (i as f64).powi(4))).sum();
            assert!((f_r - modes).abs() < 1e-9 * exact, "ξ = {xi}: {f_r} vs {modes}");
        }
        // The second derivative is that of the function (central difference).
        let e = 1e-4;
        for xi in [0.0, 0.3, 0.5, 0.9] {
            let fd = (s.residual_compliance(xi + e).0 - 2.0 * s.residual_compliance(xi).0 + s.residual_compliance(xi - e).0) / (e * e);
            let (_, f2) = s.residual_compliance(xi);
            assert!((fd - f2).abs() < 1e-6 * f2.abs().max(1e-7), "ξ = {xi}: {fd} vs {f2}");
        }
    }

    /// (ML2) under a constant load at a fixed position settles at the static deflection, and
    /// (ML5) is the derivative of (ML1) along a moving run: w, ẇ and ẅ agree with differences.
    #[test]
    fn model_is_consistent_along_a_crossing() {
        let ts = 1e-4;
        let s = spans(20.0);
        let f = 7.4 * G;
        let mut g = Girder::new(s, ts, 0.0, f);
        let t_in = -s.x0 / s.speed;
        let mut prev: Vec<(f64, TrackAtMagnet)> = Vec::new();
        let mut t = 0.0;
        while t < t_in + 0.28 {
            let tr = g.track(t, f);
            prev.push((t, tr));
            g.advance(t, f);
            t += ts;
        }
        // Off the row: nothing.
        assert!(prev.iter().filter(|(tt, _)| *tt < t_in - ts).all(|(_, tr)| *tr == TrackAtMagnet::default()));
        // On span 0: rates agree with differences (away from the support crossings).
        let mut checked = 0;
        for k in 1..prev.len() - 1 {
            let (tt, tr) = prev[k];
            let x = s.position(tt);
            if !(x > 0.05 && x < 1.95 || x > 2.05 && x < 3.95) {
                continue;
            }
            let wd = (prev[k + 1].1.w - prev[k - 1].1.w) / (2.0 * ts);
            let wdd = (prev[k + 1].1.w_dot - prev[k - 1].1.w_dot) / (2.0 * ts);
            assert!((wd - tr.w_dot).abs() < 2e-3 * tr.w_dot.abs().max(1e-3), "x = {x}: ẇ {wd} vs {}", tr.w_dot);
            let a = tr.a_free + tr.coupling * f;
            assert!((wdd - a).abs() < 0.05 * a.abs().max(0.5), "x = {x}: ẅ {wdd} vs {a}");
            checked += 1;
        }
        assert!(checked > 1800, "{checked}");
        // A fixed load at midspan settles at the Euler–Bernoulli static deflection F L³/(48 EI).
        let fixed = Spans { speed: 0.0, x0: 1.0, ..s };
        let mut g = Girder::new(fixed, ts, 0.0, 0.0);
        for k in 0..200_000 {
            g.track(k as f64 * ts, f);
            g.advance(k as f64 * ts, f);
        }
        let w = g.track(20.0, f).w;
        let ei = 2.0 * s.modal_mass * s.omega * s.omega * 8.0 / PI.powi(4);
        assert!((w - f * 8.0 / (48.0 * ei)).abs() < 1e-9, "{w}");
    }

    /// Off the row the law is the PD law.
    #[test]
    fn off_the_spans_the_law_is_pd() {
        let none = TrackAtMagnet::default();
        for (gap, rate) in [(0.005, 0.0), (0.0053, -0.02), (0.0046, 0.1)] {
            let a = force(7.4, 4e4, 283.0, gap, rate, 0.005, &none);
            let b = crate::control::pd::force(7.4, 4e4, 283.0, gap, rate, 0.005);
            assert!((a - b).abs() < 1e-12 * b, "{a} vs {b}");
        }
    }
}
