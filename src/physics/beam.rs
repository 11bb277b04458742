//! A simply supported Euler–Bernoulli girder by modal superposition, seed 000 section 2.2.
//!
//! Downward positive, SI units. A point load `F` at `x_F(t) = x0 + V t`:
//! - `EI w'''' + ρA ẅ = F δ(x − x_F)` (eq 8),
//! - `w(x, t) = Σ_{i=1..n} φ_i(x) q_i(t)` (eq 9),
//! - `ω_i = (iπ/L)² √(EI/ρA)` (eq 10; the OCR lost the square, see [`super::track`]),
//! - `φ_i(x) = sin(iπx/L)` (eq 11),
//! - projected on `φ_i` (eq 12–13), with modal damping added:
//!   `q̈_i + 2ζω_i q̇_i + ω_i² q_i = Q_i / M_i`, `Q_i = φ_i(x_F) F`, `M_i = ρA L / 2`.
//!
//! **A row of spans.** A guideway is `n_spans` identical simply supported spans end to end,
//! span `j` (0-based) from `jL` to `(j + 1)L`: each span has its own modal coordinates and
//! rings on its own (simple supports carry no moment from one span to the next); the load at
//! `x_F` acts on the span it is on, through that span's mode shapes at the local position
//! `x_F − jL` ([`BeamParams::span_at`]). Off the row (`x_F < 0` or `x_F > n_spans L`: the
//! rigid approach and far side) it acts on none.
//!
//! With one mode this is eq (14): `w = φ1 q1` obeys `ẅ = (2 φ1² / m2) F − ω1² w − 2ζω1 ẇ`
//! with `m2 = ρA L`, which is MaglevPlant's internal track (`track_model = 1`) with
//! `phi1 = φ1(x_F)` and `k_t = m2 ω1²`.
//!
//! The load over a communication step is a straight line in time ([`LoadHold`]): held (the
//! zero-order hold FMI masters apply), extrapolated from the previous communication point
//! (removes the hold's lag of `h/2` in a Jacobi master) or interpolated from the previous
//! input (for a Gauss–Seidel master that steps the load's source first).
//!
//! Integration: under a generalized force linear in time every mode is advanced exactly by
//! the damped oscillator's transition matrix plus the ramp's particular solution, so any
//! step and any number of modes (`ω_50 = 2500 ω_1`) is stable, and a fixed load is advanced
//! without integration error. A moving load is split into substeps of at most `h_max`, over
//! each of which the generalized force `φ_i(x_F(t)) F(t)` is taken linear between its values
//! at the substep's ends (second order in the substep).

use super::integrate::substeps;
use super::track::{beam_mode_frequency, beam_mode_shape};
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// Largest number of modes the girder takes.
pub const MAX_MODES: usize = 50;

/// Largest number of spans in a row.
pub const MAX_SPANS: usize = 100;

/// Eq (11) restricted to the span: `φ_i(x)` for `0 ≤ x ≤ L`, 0 off the girder.
#[inline]
pub fn mode_shape_on_span(i: u32, x_m: f64, span_m: f64) -> f64 {
    if (0.0..=span_m).contains(&x_m) {
        beam_mode_shape(i, x_m, span_m)
    } else {
        0.0
    }
}

/// Slope of eq (11): `φ_i'(x) = (iπ/L) cos(iπx/L)` [1/m] on the span, 0 off it.
#[inline]
pub fn mode_slope_on_span(i: u32, x_m: f64, span_m: f64) -> f64 {
    if (0.0..=span_m).contains(&x_m) {
        let k = i as f64 * PI / span_m;
        k * (k * x_m).cos()
    } else {
        0.0
    }
}

/// Eq (11) and its slope for every mode at once: `(φ_i(x), φ_i'(x))` for `i = 1..=n` on the
/// span (zeros off it), from one `sin_cos` and the rotation `e^{i(k+1)θ} = e^{ikθ} e^{iθ}`
/// (`θ = πx/L`; rounding grows like `k ε`, as the rounding of `sin(iπx/L)`'s argument does, tested).
#[inline]
pub fn mode_basis(x_m: f64, span_m: f64, n: usize) -> ([f64; MAX_MODES], [f64; MAX_MODES]) {
    let (mut shape, mut slope) = ([0.0; MAX_MODES], [0.0; MAX_MODES]);
    if (0.0..=span_m).contains(&x_m) {
        let (s1, c1) = (PI * x_m / span_m).sin_cos();
        let (mut s, mut c) = (s1, c1);
        for k in 0..n.min(MAX_MODES) {
            shape[k] = s;
            slope[k] = (k + 1) as f64 * PI / span_m * c;
            (s, c) = (s * c1 + c * s1, c * c1 - s * s1);
        }
    }
    (shape, slope)
}

/// Eq (12)–(13): modal mass of a sine mode, `M_i = ∫ ρA φ_i² dx = ρA L / 2` [kg].
#[inline]
pub fn modal_mass(rho_a_kg_per_m: f64, span_m: f64) -> f64 {
    0.5 * rho_a_kg_per_m * span_m
}

/// Eq (13) for a point load: generalized force `Q_i = φ_i(x_F) F` [N].
#[inline]
pub fn generalized_force(i: u32, x_load_m: f64, span_m: f64, force_n: f64) -> f64 {
    mode_shape_on_span(i, x_load_m, span_m) * force_n
}

/// Eq (12) at rest: static modal coordinate `q_i = Q_i / (M_i ω_i²)` [m].
#[inline]
pub fn static_modal_coordinate(q_force_n: f64, modal_mass_kg: f64, omega: f64) -> f64 {
    q_force_n / (modal_mass_kg * omega * omega)
}

/// Curvature of eq (11): `φ_i''(x) = −(iπ/L)² sin(iπx/L)` [1/m²] on the span, 0 off it.
#[inline]
pub fn mode_curvature_on_span(i: u32, x_m: f64, span_m: f64) -> f64 {
    let k = i as f64 * PI / span_m;
    -k * k * mode_shape_on_span(i, x_m, span_m)
}

/// Eq (12) with modal damping solved for the modal acceleration [m/s²]:
/// `q̈_i = Q_i / M_i − ω_i² q_i − 2ζω_i q̇_i`.
#[inline]
pub fn modal_acceleration(q_force_n: f64, modal_mass_kg: f64, omega: f64, zeta: f64, q: f64, qd: f64) -> f64 {
    q_force_n / modal_mass_kg - omega * omega * q - 2.0 * zeta * omega * qd
}

/// Exact transition matrix of `y'' + 2ζω y' + ω² y = 0` over `dt` (`0 ≤ ζ < 1`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Oscillator {
    a: [[f64; 2]; 2],
    /// `1/ω²` [s²] and `2ζ/ω³` [s³] of the ramp's particular solution.
    inv_w2: f64,
    ramp_lag: f64,
    dt: f64,
}

impl Oscillator {
    pub fn new(omega: f64, zeta: f64, dt: f64) -> Oscillator {
        let wd = omega * (1.0 - zeta * zeta).sqrt();
        let e = (-zeta * omega * dt).exp();
        let (s, c) = (wd * dt).sin_cos();
        let r = zeta * omega / wd;
        let w2 = omega * omega;
        Oscillator {
            a: [[e * (c + r * s), e * s / wd], [-e * w2 * s / wd, e * (c - r * s)]],
            inv_w2: 1.0 / w2,
            ramp_lag: 2.0 * zeta / (w2 * omega),
            dt,
        }
    }

    /// Advance `(q, q̇)` over `dt` under the modal force per modal mass `f0 + f1 τ`
    /// (`0 ≤ τ ≤ dt`): the particular solution is `q_p = (f0 + f1 τ)/ω² − 2ζ f1/ω³`,
    /// `q̇_p = f1/ω²`, and the deviation from it oscillates freely.
    #[inline]
    pub fn advance_ramp(&self, q: &mut f64, qd: &mut f64, f0: f64, f1: f64) {
        let a0 = f0 * self.inv_w2 - self.ramp_lag * f1;
        let b = f1 * self.inv_w2;
        let y = *q - a0;
        let yd = *qd - b;
        *q = a0 + b * self.dt + self.a[0][0] * y + self.a[0][1] * yd;
        *qd = b + self.a[1][0] * y + self.a[1][1] * yd;
    }

    /// Advance `(q, q̇)` over `dt` under a constant force whose static position is `q_static`:
    /// the deviation from it oscillates freely.
    #[inline]
    pub fn advance(&self, q: &mut f64, qd: &mut f64, q_static: f64) {
        let y = *q - q_static;
        let yd = *qd;
        *q = q_static + self.a[0][0] * y + self.a[0][1] * yd;
        *qd = self.a[1][0] * y + self.a[1][1] * yd;
    }
}

/// What a girder reuses from step to step while the step length stays the same: every
/// mode's transition matrix over a substep (an `exp` and a `sin_cos` per mode otherwise).
#[derive(Debug, Clone, Default)]
pub struct StepCache {
    /// The girder and substep length the matrices are for.
    key: Option<(BeamParams, f64)>,
    osc: Vec<Oscillator>,
}

impl StepCache {
    fn oscillators(&mut self, p: &BeamParams, dt: f64) -> &[Oscillator] {
        if self.key != Some((*p, dt)) {
            self.osc.clear();
            self.osc.extend((1..=p.n_modes).map(|i| Oscillator::new(p.omega(i), p.zeta, dt)));
            self.key = Some((*p, dt));
        }
        &self.osc
    }
}

/// How the load input is applied over a communication step from `t` to `t + h`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum LoadHold {
    /// 0: `F(t + τ) = F_k`, the input held (zero-order hold). Lags the load by `h/2` when
    /// the master passes the load at the step's start (Jacobi): first order in `h`.
    Hold,
    /// 1: `F(t + τ) = F_k + (F_k − F_{k−1}) τ / h_{k−1}`, extrapolated from the previous
    /// communication point: second order in `h` for a Jacobi master.
    Extrapolate,
    /// 2: `F(t + τ) = F_{k−1} + (F_k − F_{k−1}) τ / h`: the input is the load at the step's
    /// end, as a Gauss–Seidel master that steps the load's source first passes it.
    Interpolate,
}

impl LoadHold {
    pub fn from_code(code: i32) -> Result<LoadHold, String> {
        match code {
            0 => Ok(LoadHold::Hold),
            1 => Ok(LoadHold::Extrapolate),
            2 => Ok(LoadHold::Interpolate),
            c => Err(format!("F_hold = {c}: expected 0 (hold), 1 (extrapolate) or 2 (interpolate)")),
        }
    }
}

/// The girder's parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BeamParams {
    /// Bending stiffness EI [N m²].
    pub ei: f64,
    /// Mass per length ρA [kg/m].
    pub rho_a: f64,
    /// Span L [m].
    pub span: f64,
    pub n_modes: usize,
    /// Spans in the row, each of length `span` (1: a single span).
    pub n_spans: usize,
    /// Modal damping ratio ζ (every mode).
    pub zeta: f64,
    /// Load position at the start [m].
    pub x0: f64,
    /// Load speed V [m/s].
    pub speed: f64,
    /// Largest substep for a moving load [s].
    pub h_max: f64,
    pub hold: LoadHold,
}

/// The girder's outputs at a communication point ([`BeamParams::outputs`]).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct BeamOutputs {
    /// Load position [m].
    pub x_load: f64,
    /// Deflection under the load [m] and its rate and second rate along the load's path.
    pub z_load: f64,
    pub v_load: f64,
    pub a_load: f64,
    /// Midspan deflection [m] and velocity [m/s] of the span under the load (the first
    /// before the row, the last after it).
    pub z_mid: f64,
    pub v_mid: f64,
    /// 1-based index of the span under the load; 0 before the row, `n_spans + 1` after it.
    pub span: i32,
}

/// Modal coordinates, the time since the start and the load history.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct BeamState {
    /// Modal coordinates [m] and their rates, span by span: `q[j n_modes + k]` is mode
    /// `k + 1` of span `j`.
    pub q: Vec<f64>,
    pub qd: Vec<f64>,
    /// Time since the start [s] (the load is at `x0 + V t`).
    pub t: f64,
    /// The load input of the last step (or of initialization) [N].
    pub f_prev: f64,
    /// Length of the last step [s] (0 before the first).
    pub h_prev: f64,
    /// The whole load at the end of the last step [N] (what the accelerations are evaluated
    /// with).
    pub f_end: f64,
}

impl BeamParams {
    pub fn validate(&self) -> Result<(), String> {
        let p = self;
        if !(p.ei > 0.0 && p.rho_a > 0.0 && p.span > 0.0) {
            return Err(format!("need EI > 0, rhoA > 0, L > 0 (got EI = {}, rhoA = {}, L = {})", p.ei, p.rho_a, p.span));
        }
        if !(1..=MAX_MODES).contains(&p.n_modes) {
            return Err(format!("n_modes = {} must be 1 to {MAX_MODES}", p.n_modes));
        }
        if !(1..=MAX_SPANS).contains(&p.n_spans) {
            return Err(format!("n_spans = {} must be 1 to {MAX_SPANS}", p.n_spans));
        }
        if !(0.0..1.0).contains(&p.zeta) {
            return Err(format!("zeta = {} must be in [0, 1) (underdamped modes)", p.zeta));
        }
        if !(p.h_max > 0.0) {
            return Err(format!("h_max = {} must be > 0", p.h_max));
        }
        if !(p.x0.is_finite() && p.speed.is_finite()) {
            return Err(format!("x0 = {} and V = {} must be finite", p.x0, p.speed));
        }
        Ok(())
    }

    /// Eq (10): `ω_i` [rad/s] of mode `i` (1-based).
    #[inline]
    pub fn omega(&self, i: usize) -> f64 {
        beam_mode_frequency(i as u32, self.span, self.ei, self.rho_a)
    }

    /// Modal mass `M_i` [kg] (the same for every sine mode).
    #[inline]
    pub fn modal_mass(&self) -> f64 {
        modal_mass(self.rho_a, self.span)
    }

    /// Girder mass `m2 = ρA L` [kg].
    pub fn mass(&self) -> f64 {
        self.rho_a * self.span
    }

    /// Load position [m] at time `t` since the start.
    #[inline]
    pub fn load_position(&self, t: f64) -> f64 {
        self.x0 + self.speed * t
    }

    /// Length of the row, `n_spans L` [m].
    pub fn row_length(&self) -> f64 {
        self.n_spans as f64 * self.span
    }

    /// The span under a point `x` of the row and the position on it: `(j, x − jL)` with
    /// `j = ⌊x/L⌋` (0-based; a point on an inner support belongs to the span after it, where
    /// every mode shape is 0 there as on the span before), `None` off the row.
    #[inline]
    pub fn span_at(&self, x: f64) -> Option<(usize, f64)> {
        if !(0.0..=self.row_length()).contains(&x) {
            return None;
        }
        if self.n_spans == 1 {
            return Some((0, x));
        }
        let j = ((x / self.span).floor() as usize).min(self.n_spans - 1);
        Some((j, x - j as f64 * self.span))
    }

    /// Eq (11) and its slope at a point of the row: the span under it and the basis there
    /// (`(0, zeros)` off the row).
    #[inline]
    fn row_basis(&self, x: f64) -> (Option<usize>, [f64; MAX_MODES], [f64; MAX_MODES]) {
        match self.span_at(x) {
            Some((j, local)) => {
                let (shape, slope) = mode_basis(local, self.span, self.n_modes);
                (Some(j), shape, slope)
            }
            None => (None, [0.0; MAX_MODES], [0.0; MAX_MODES]),
        }
    }

    /// The span whose midspan the outputs report: the one under the load at `x`, the first
    /// before the row, the last after it (0-based).
    fn reported_span(&self, x: f64) -> usize {
        match self.span_at(x) {
            Some((j, _)) => j,
            None if x < 0.0 => 0,
            None => self.n_spans - 1,
        }
    }

    /// 1-based index of the span under the load at `x`: 0 before the row, `n_spans + 1` after.
    pub fn span_index(&self, x: f64) -> i32 {
        match self.span_at(x) {
            Some((j, _)) => j as i32 + 1,
            None if x < 0.0 => 0,
            None => self.n_spans as i32 + 1,
        }
    }

    /// Is the load on the row (on a span) at time `t`?
    pub fn on_span(&self, t: f64) -> bool {
        self.span_at(self.load_position(t)).is_some()
    }

    /// At rest, undeflected, at `t = 0`, with the load input `force_n` and the other load
    /// `f_ext_n` applied from now on.
    pub fn rest(&self, force_n: f64, f_ext_n: f64) -> BeamState {
        BeamState {
            q: vec![0.0; self.n_modes * self.n_spans],
            qd: vec![0.0; self.n_modes * self.n_spans],
            t: 0.0,
            f_prev: force_n,
            h_prev: 0.0,
            f_end: force_n + f_ext_n,
        }
    }

    /// Statically deflected under `force_n + f_ext_n` at the start position `x0` (the span
    /// it is on; the others undeflected), at `t = 0`.
    pub fn static_state(&self, force_n: f64, f_ext_n: f64) -> BeamState {
        let mut s = self.rest(force_n, f_ext_n);
        let m = self.modal_mass();
        if let Some((j, local)) = self.span_at(self.x0) {
            let n = self.n_modes;
            for (k, q) in s.q[j * n..(j + 1) * n].iter_mut().enumerate() {
                let i = k + 1;
                *q = static_modal_coordinate(generalized_force(i as u32, local, self.span, force_n + f_ext_n), m, self.omega(i));
            }
        }
        s
    }

    /// The modal coordinates and rates of the span under `x` with the basis there (`None` off
    /// the row).
    fn at(&self, x: f64) -> Option<(std::ops::Range<usize>, [f64; MAX_MODES], [f64; MAX_MODES])> {
        let (j, shape, slope) = self.row_basis(x);
        j.map(|j| (j * self.n_modes..(j + 1) * self.n_modes, shape, slope))
    }

    /// Eq (9): deflection [m] at `x` on the row (0 off it).
    pub fn deflection(&self, s: &BeamState, x: f64) -> f64 {
        self.at(x).map_or(0.0, |(r, shape, _)| s.q[r].iter().zip(&shape).map(|(q, phi)| phi * q).sum())
    }

    /// Local velocity `∂w/∂t` [m/s] at `x`.
    pub fn velocity(&self, s: &BeamState, x: f64) -> f64 {
        self.at(x).map_or(0.0, |(r, shape, _)| s.qd[r].iter().zip(&shape).map(|(qd, phi)| phi * qd).sum())
    }

    /// Slope `∂w/∂x` at `x`.
    pub fn slope(&self, s: &BeamState, x: f64) -> f64 {
        self.at(x).map_or(0.0, |(r, _, slope)| s.q[r].iter().zip(&slope).map(|(q, d)| d * q).sum())
    }

    /// Rate of the deflection under the moving load, `d/dt w(x_F(t), t) = w_t + V w_x` [m/s].
    pub fn load_point_rate(&self, s: &BeamState) -> f64 {
        let x = self.load_position(s.t);
        self.velocity(s, x) + self.speed * self.slope(s, x)
    }

    /// Second rate of the deflection under the moving load,
    /// `d²/dt² w(x_F(t), t) = w_tt + 2V w_xt + V² w_xx` [m/s²], with the modal accelerations
    /// under the load at the end of the last step (so it depends on the state only).
    pub fn load_point_acceleration(&self, s: &BeamState) -> f64 {
        let x = self.load_position(s.t);
        let (m, v) = (self.modal_mass(), self.speed);
        let Some((r, shape, slope)) = self.at(x) else { return 0.0 };
        let (q, qd) = (&s.q[r.clone()], &s.qd[r]);
        (0..self.n_modes)
            .map(|k| {
                let curvature = -((k + 1) as f64 * PI / self.span).powi(2) * shape[k];
                let qdd = modal_acceleration(shape[k] * s.f_end, m, self.omega(k + 1), self.zeta, q[k], qd[k]);
                shape[k] * qdd + 2.0 * v * slope[k] * qd[k] + v * v * curvature * q[k]
            })
            .sum()
    }

    /// Every output at once, each basis evaluated once: load position, deflection, rate and
    /// second rate under the load, midspan deflection and velocity (what
    /// [`Self::deflection`], [`Self::load_point_rate`], [`Self::velocity`] and
    /// [`Self::load_point_acceleration`] give).
    pub fn outputs(&self, s: &BeamState) -> BeamOutputs {
        let x = self.load_position(s.t);
        let (m, v) = (self.modal_mass(), self.speed);
        let (_, shape, slope) = self.row_basis(x);
        let (mid, _) = mode_basis(0.5 * self.span, self.span, self.n_modes);
        let root = (self.ei / self.rho_a).sqrt();
        let mut o = BeamOutputs { x_load: x, span: self.span_index(x), ..Default::default() };
        let (mut w_t, mut w_x) = (0.0, 0.0);
        // The span under the load (zero shapes off the row) and the one whose midspan is reported.
        let off = self.reported_span(x) * self.n_modes;
        for k in 0..self.n_modes {
            let (q, qd) = (s.q[off + k], s.qd[off + k]);
            let kk = (k + 1) as f64 * PI / self.span;
            let omega = kk * kk * root; // eq (10)
            o.z_load += shape[k] * q;
            w_t += shape[k] * qd;
            w_x += slope[k] * q;
            o.z_mid += mid[k] * q;
            o.v_mid += mid[k] * qd;
            let qdd = modal_acceleration(shape[k] * s.f_end, m, omega, self.zeta, q, qd);
            o.a_load += shape[k] * qdd + 2.0 * v * slope[k] * qd + v * v * (-kk * kk * shape[k]) * q;
        }
        o.v_load = w_t + v * w_x;
        o
    }

    /// The load over the coming step as `(F at its start, dF/dt)` for the input `force_n`.
    pub fn load_line(&self, s: &BeamState, force_n: f64, h: f64) -> (f64, f64) {
        match self.hold {
            LoadHold::Hold => (force_n, 0.0),
            LoadHold::Extrapolate if s.h_prev > 0.0 => (force_n, (force_n - s.f_prev) / s.h_prev),
            LoadHold::Extrapolate => (force_n, 0.0),
            LoadHold::Interpolate => (s.f_prev, (force_n - s.f_prev) / h),
        }
    }

    /// Advance over a communication step `h` [s] with the load input `force_n`, applied as
    /// [`Self::hold`] says, plus a load `f_ext_n` held over the step (both at the load point).
    pub fn step(&self, s: &mut BeamState, force_n: f64, f_ext_n: f64, h: f64) -> Result<(), String> {
        self.step_cached(s, force_n, f_ext_n, h, &mut StepCache::default())
    }

    /// [`Self::step`] reusing the transition matrices in `cache` while the substep length
    /// stays the same (the FMU keeps one cache per instance).
    pub fn step_cached(&self, s: &mut BeamState, force_n: f64, f_ext_n: f64, h: f64, cache: &mut StepCache) -> Result<(), String> {
        let n = if self.speed == 0.0 { 1 } else { substeps(h, self.h_max)? };
        let dt = h / n as f64;
        let inv_m = 1.0 / self.modal_mass();
        let (f_line, f_rate) = self.load_line(s, force_n, h);
        let f_start = f_line + f_ext_n;
        let osc = cache.oscillators(self, dt);
        let zeros = [0.0; MAX_MODES];
        // Eq (13) per unit modal mass at a substep's start and end: φ_i(x_F) F / M_i, on the
        // span under the load (zero on the others).
        let (mut span_a, mut shape_a, _) = self.row_basis(self.load_position(s.t));
        for j in 0..n {
            let (ta, tb) = (j as f64 * dt, (j + 1) as f64 * dt);
            let (fa, fb) = (f_start + f_rate * ta, f_start + f_rate * tb);
            let (span_b, shape_b) = if self.speed == 0.0 {
                (span_a, shape_a)
            } else {
                let (jb, sb, _) = self.row_basis(self.load_position(s.t + tb));
                (jb, sb)
            };
            for span in 0..self.n_spans {
                // A single span takes the shapes as they are (zeros off it), as before spans.
                let sa = if self.n_spans == 1 || span_a == Some(span) { &shape_a } else { &zeros };
                let sb = if self.n_spans == 1 || span_b == Some(span) { &shape_b } else { &zeros };
                let off = span * self.n_modes;
                for (k, o) in osc.iter().enumerate() {
                    let qa = sa[k] * fa * inv_m;
                    let qb = sb[k] * fb * inv_m;
                    o.advance_ramp(&mut s.q[off + k], &mut s.qd[off + k], qa, (qb - qa) / dt);
                }
            }
            (span_a, shape_a) = (span_b, shape_b);
        }
        s.t += h;
        s.f_prev = force_n;
        s.h_prev = h;
        s.f_end = f_start + f_rate * h;
        if s.q.iter().chain(&s.qd).any(|v| !v.is_finite()) {
            return Err(format!("the girder state became non-finite (F = {force_n} N, h = {h} s)"));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rig_beam(n: usize) -> BeamParams {
        BeamParams {
            ei: 20000.0 / PI.powi(4),
            rho_a: 2.66,
            span: 1.0,
            n_modes: n,
            n_spans: 1,
            zeta: 0.02,
            x0: 0.25,
            speed: 0.0,
            h_max: 1e-5,
            hold: LoadHold::Hold,
        }
    }

    #[test]
    fn oscillator_matches_the_closed_form_and_composes() {
        let (w, z) = (50.0, 0.1);
        let full = Oscillator::new(w, z, 0.02);
        let half = Oscillator::new(w, z, 0.01);
        let (mut q1, mut v1) = (1e-3, 0.0);
        full.advance(&mut q1, &mut v1, 0.0);
        let (mut q2, mut v2) = (1e-3, 0.0);
        half.advance(&mut q2, &mut v2, 0.0);
        half.advance(&mut q2, &mut v2, 0.0);
        assert!((q1 - q2).abs() < 1e-15 && (v1 - v2).abs() < 1e-13);
        let wd = w * (1.0f64 - z * z).sqrt();
        let t = 0.02;
        let exact = 1e-3 * (-z * w * t).exp() * ((wd * t).cos() + z * w / wd * (wd * t).sin());
        assert!((q1 - exact).abs() < 1e-15, "{q1} vs {exact}");
    }

    #[test]
    fn one_mode_at_quarter_span_is_the_rig() {
        let b = rig_beam(1);
        // ω1 = √(k_t/m2) and the modal mass seen at x = L/4 is m2 (eq 14, φ1 = 1/√2).
        assert!((b.omega(1) - (20000.0f64 / 2.66).sqrt()).abs() < 1e-9);
        let phi = mode_shape_on_span(1, 0.25, 1.0);
        assert!((b.modal_mass() / (phi * phi) - 2.66).abs() < 1e-12);
        let s = b.static_state(7.4 * 9.81, 0.0);
        assert!((b.deflection(&s, 0.25) - 7.4 * 9.81 / 20000.0).abs() < 1e-15);
    }

    #[test]
    fn static_deflection_converges_to_the_point_load_formula() {
        // Midspan deflection under a midspan load: F L³ / (48 EI).
        let mut b = rig_beam(50);
        b.x0 = 0.5;
        let f = 100.0;
        let s = b.static_state(f, 0.0);
        let exact = f * b.span.powi(3) / (48.0 * b.ei);
        assert!((b.deflection(&s, 0.5) / exact - 1.0).abs() < 3e-6);
    }

    #[test]
    fn held_load_settles_to_the_static_deflection() {
        let mut b = rig_beam(5);
        b.zeta = 0.3;
        let mut s = b.rest(0.0, 0.0);
        for _ in 0..4000 {
            b.step(&mut s, 30.0, 20.0, 1e-3).unwrap();
        }
        let st = b.static_state(50.0, 0.0);
        assert!((b.deflection(&s, 0.25) - b.deflection(&st, 0.25)).abs() < 1e-9);
    }

    #[test]
    fn ramp_solution_satisfies_the_modal_equation() {
        // Integrate q'' + 2ζω q' + ω² q = f0 + f1 t by fine RK4 and compare with one exact step.
        let (w, z, f0, f1, dt) = (80.0, 0.05, 3.0, -400.0, 0.01);
        let o = Oscillator::new(w, z, dt);
        let (mut q, mut qd) = (1e-3, -0.02);
        o.advance_ramp(&mut q, &mut qd, f0, f1);
        let mut x = [1e-3, -0.02, 0.0];
        for _ in 0..10000 {
            crate::physics::integrate::rk4_step(&mut x, dt / 10000.0, |x| [x[1], f0 + f1 * x[2] - w * w * x[0] - 2.0 * z * w * x[1], 1.0]);
        }
        assert!((q - x[0]).abs() < 1e-12 && (qd - x[1]).abs() < 1e-10, "{q} {qd} vs {x:?}");
    }

    #[test]
    fn mode_basis_is_eq11_and_its_slope() {
        for x in [0.0, 1e-9, 0.013, 0.25, 0.5, 0.77, 1.0 - 1e-12, 1.0, 1.2, -0.1] {
            let (shape, slope) = mode_basis(x, 1.0, MAX_MODES);
            for k in 0..MAX_MODES {
                let i = k as u32 + 1;
                // sin(iπx/L) itself is only known to the rounding of its argument, ~ iπ ε.
                let k_i = i as f64 * PI;
                let tol = 4.0 * k_i * f64::EPSILON;
                assert!(
                    (shape[k] - mode_shape_on_span(i, x, 1.0)).abs() < tol,
                    "phi_{i}({x}): {} vs {}",
                    shape[k],
                    mode_shape_on_span(i, x, 1.0)
                );
                assert!((slope[k] - mode_slope_on_span(i, x, 1.0)).abs() < tol * k_i, "phi_{i}'({x})");
            }
        }
    }

    /// The cached step (transition matrices reused) is the uncached step to the bit, also
    /// when the step length changes (the cache is rebuilt).
    #[test]
    fn cached_step_is_the_plain_step() {
        let mut b = rig_beam(20);
        b.speed = 15.0;
        b.x0 = -0.05;
        b.hold = LoadHold::Extrapolate;
        let (mut s1, mut s2) = (b.rest(0.0, 0.0), b.rest(0.0, 0.0));
        let mut cache = StepCache::default();
        for k in 0..300 {
            let h = if k % 50 < 25 { 1e-4 } else { 2.5e-4 };
            let f = 70.0 + 10.0 * (k as f64 * 0.1).sin();
            b.step(&mut s1, f, 2.0, h).unwrap();
            b.step_cached(&mut s2, f, 2.0, h, &mut cache).unwrap();
            assert_eq!(s1, s2);
        }
        assert!(s1.q[0].abs() > 1e-5, "the load should have deflected the girder");
    }

    #[test]
    fn outputs_at_once_are_the_single_relations() {
        let mut b = rig_beam(12);
        b.speed = 20.0;
        b.x0 = 0.1;
        let mut s = b.rest(0.0, 0.0);
        for k in 0..200 {
            b.step(&mut s, 60.0 + k as f64, 1.0, 1e-4).unwrap();
            let o = b.outputs(&s);
            let x = b.load_position(s.t);
            let want =
                [x, b.deflection(&s, x), b.load_point_rate(&s), b.load_point_acceleration(&s), b.deflection(&s, 0.5), b.velocity(&s, 0.5)];
            let got = [o.x_load, o.z_load, o.v_load, o.a_load, o.z_mid, o.v_mid];
            for (g, w) in got.iter().zip(want) {
                assert!((g - w).abs() <= 1e-12 * w.abs().max(1e-9), "{got:?} vs {want:?}");
            }
        }
    }

    #[test]
    fn span_at_splits_the_row() {
        let mut b = rig_beam(3);
        b.n_spans = 3;
        assert_eq!(b.span_at(-1e-9), None);
        assert_eq!(b.span_at(0.0), Some((0, 0.0)));
        assert_eq!(b.span_at(0.4), Some((0, 0.4)));
        let (j, x) = b.span_at(1.25).unwrap();
        assert!(j == 1 && (x - 0.25).abs() < 1e-15);
        assert_eq!(b.span_at(3.0), Some((2, 1.0)));
        assert_eq!(b.span_at(3.0 + 1e-9), None);
        assert_eq!([b.span_index(-0.1), b.span_index(0.5), b.span_index(2.5), b.span_index(3.5)], [0, 1, 3, 4]);
        b.n_spans = 0;
        assert!(b.validate().unwrap_err().contains("n_spans"));
    }

    /// A load moving slowly over three spans deflects the span it is on as a static point load
    /// does, `F a² b² / (3 EI L)` under the load at `a` from the span's left support
    /// (`b = L − a`), and leaves the spans behind it to ring down on their own.
    #[test]
    fn row_of_spans_carries_the_load_from_span_to_span() {
        let mut b = rig_beam(20);
        b.n_spans = 3;
        b.zeta = 0.3;
        b.speed = 0.5;
        b.x0 = -0.1;
        let f = 50.0;
        let mut s = b.rest(f, 0.0);
        let h = 1e-3;
        let mut checked = [0; 3];
        let mut k = 0;
        while b.load_position(s.t) < 3.1 {
            b.step(&mut s, f, 0.0, h).unwrap();
            k += 1;
            let x = b.load_position(s.t);
            let o = b.outputs(&s);
            if let Some((j, a)) = b.span_at(x) {
                assert_eq!(o.span, j as i32 + 1);
                // Away from the entry transient (0.15 m into each span) the response is quasi-static.
                if (0.15..0.85).contains(&a) && k % 20 == 0 {
                    let exact = f * a * a * (1.0 - a) * (1.0 - a) / (3.0 * b.ei * b.span);
                    assert!((o.z_load / exact - 1.0).abs() < 0.02, "span {j}, a = {a:.3}: {} vs {exact}", o.z_load);
                    checked[j] += 1;
                    // The spans ahead are still undeflected.
                    for later in j + 1..3 {
                        assert!(s.q[later * 20..(later + 1) * 20].iter().all(|q| *q == 0.0));
                    }
                }
            } else {
                assert_eq!(o.z_load, 0.0);
            }
        }
        assert!(checked.iter().all(|c| *c > 10), "{checked:?}");
        // After the row: every span rings down towards zero.
        assert_eq!(b.outputs(&s).span, 4);
        for j in 0..3 {
            let w = b.deflection(&s, j as f64 + 0.5);
            assert!(w.abs() < 1e-3 * f / (48.0 * b.ei), "span {j} midspan still at {w}");
        }
    }

    /// While the load is on the first span of a row, that span is the single span (the same
    /// arithmetic, to the bit) and the second is at rest.
    #[test]
    fn the_first_span_of_a_row_is_the_single_span() {
        let mut b = rig_beam(12);
        b.speed = 20.0;
        b.x0 = -0.1;
        b.hold = LoadHold::Extrapolate;
        let mut row = b;
        row.n_spans = 2;
        let (mut s, mut r) = (b.rest(0.0, 0.0), row.rest(0.0, 0.0));
        for k in 0..500 {
            let f = 60.0 + k as f64;
            b.step(&mut s, f, 1.0, 1e-4).unwrap();
            row.step(&mut r, f, 1.0, 1e-4).unwrap();
        }
        assert!(b.load_position(s.t) > 0.8 && b.load_position(s.t) < 1.0);
        assert_eq!((&r.q[..12], &r.qd[..12]), (&s.q[..], &s.qd[..]));
        assert!(r.q[12..].iter().chain(&r.qd[12..]).all(|q| *q == 0.0));
        assert_eq!(row.outputs(&r), b.outputs(&s));
    }

    #[test]
    fn load_off_the_span_does_nothing() {
        let mut b = rig_beam(3);
        b.x0 = -1.0;
        b.speed = 10.0;
        let mut s = b.rest(0.0, 0.0);
        b.step(&mut s, 1000.0, 10.0, 0.05).unwrap();
        assert!(s.q.iter().all(|q| *q == 0.0));
        assert!(!b.on_span(s.t));
    }
}
