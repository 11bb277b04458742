//! The comparison method: multiple shooting with initial states estimated per window.
//!
//! The rig is open-loop unstable and its controller is unknown, so the logged voltage cannot
//! be replayed over the whole record. Instead the record is cut into short windows (20 ms by
//! default). In each window the model is simulated from an initial state with the logged
//! voltage `u` and track force `F_track` held per sample (as the logger holds them), using the
//! plant's own right-hand side ([`RigParams::rhs`], classical RK4, one step per sample), and
//! its outputs are compared with the measured channels `gap, B, i, a_magnet, z_track,
//! v_track` (those present), each divided by its noise σ.
//!
//! The initial state of a window is a nuisance parameter: it starts from the measured gap,
//! flux and track states (local quadratic fits over the window's first 2 ms, velocities from
//! their slopes) and is then refined by Gauss–Newton over the window's own
//! data, with the measured values as a weak prior (the sensitivities come from finite
//! differences of the simulation). This is multiple shooting with the shooting nodes set by
//! the data; it needs no copy of the controller, since the controller's only effect on the
//! plant is the voltage that was logged. What is left after the initial state is refined is
//! the model's prediction error over the window, which is white noise of unit variance when
//! the model is right.
//!
//! From a logger slower than a fast control loop the voltage between the logged samples is
//! not known, and the flux it drives wanders from any such prediction; there (the rule is
//! `diagnose`'s) each window's flux is corrected towards the Hall reading at every logged
//! sample ([`flux_gain`]), and what is compared are the readings against the flux predicted
//! from the sample before.

use super::noise::{self, ChannelNoise};
use super::record::Record;
use super::signal::median;
use maglev_fmu::physics::integrate::rk4_step_forced;
use maglev_fmu::physics::rig::{Contact, RigInputs, RigParams, B, NX, V_M, W, W2, W2_DOT, W_DOT, Z_M};
use maglev_fmu::physics::sensor::{Accelerometer, GapSensor, HallSensor};
use maglev_fmu::physics::track::Track;
use rayon::prelude::*;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;

/// A measured channel the model predicts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Channel {
    Gap,
    B,
    I,
    A,
    Z,
    V,
}

pub const ALL_CHANNELS: [Channel; 6] = [Channel::Gap, Channel::B, Channel::I, Channel::A, Channel::Z, Channel::V];

impl Channel {
    pub fn name(self) -> &'static str {
        match self {
            Channel::Gap => "gap",
            Channel::B => "B",
            Channel::I => "i",
            Channel::A => "a_magnet",
            Channel::Z => "z_track",
            Channel::V => "v_track",
        }
    }
    pub fn unit(self) -> &'static str {
        match self {
            Channel::Gap | Channel::Z => "m",
            Channel::B => "T",
            Channel::I => "A",
            Channel::A => "m/s2",
            Channel::V => "m/s",
        }
    }
    /// Floor of the noise estimate (a noise-free channel would otherwise divide by zero).
    pub fn sigma_floor(self) -> f64 {
        match self {
            Channel::Gap | Channel::Z => 1e-8,
            Channel::B => 1e-6,
            Channel::I => 1e-5,
            Channel::A => 1e-4,
            Channel::V => 1e-6,
        }
    }
    fn index(self) -> usize {
        self as usize
    }
}

/// The model the comparison simulates: the plant's physics (with its amplifier lag
/// `rig.amp_tau`) and its sensors: the gap sensor, the Hall sensor and the accelerometer.
/// The predicted `gap`, `B` and `a_magnet` are the sensors' readings of the simulated true
/// values; a window's measured initial state inverts them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Model {
    pub rig: RigParams,
    pub sensor: GapSensor,
    pub hall: HallSensor,
    pub accel: Accelerometer,
}

impl Model {
    /// The physics with ideal Hall sensor and accelerometer.
    pub fn new(rig: RigParams, sensor: GapSensor) -> Model {
        Model { rig, sensor, hall: HallSensor::default(), accel: Accelerometer::default() }
    }

    /// The true gap [m] from a gap reading (before the delay: `(gap_meas − b_g) / k_g`).
    #[inline]
    pub fn true_gap(&self, gap_meas: f64) -> f64 {
        (gap_meas - self.sensor.bias) / self.sensor.gain
    }

    /// The true flux density [T] from a Hall reading: `(B_meas − B_off) / k_H`.
    #[inline]
    pub fn true_b(&self, b_meas: f64) -> f64 {
        (b_meas - self.hall.offset) / self.hall.gain
    }

    /// The true acceleration [m/s²] from an accelerometer reading: `(a_meas − b_a) / k_a`.
    #[inline]
    pub fn true_a(&self, a_meas: f64) -> f64 {
        (a_meas - self.accel.bias) / self.accel.gain
    }
}

/// The voltage at the coil at every sample of the record when the model has an amplifier
/// lag (`None` without): the logged `u` through `τ_a u_c' = u − u_c` from the record's start
/// (`u_c = u` there), by the exact recursion for the input between samples as the comparison
/// takes it (held, or linear between samples: [`Setup::u_linear`]). Computed once per model
/// evaluation (O(n)); no extra state is refined per window.
pub fn coil_voltage(m: &Model, rec: &Record, u_linear: bool) -> Option<Vec<f64>> {
    let tau = m.rig.amp_tau;
    if tau <= 0.0 {
        return None;
    }
    let n = rec.len();
    let mut uc = Vec::with_capacity(n);
    let mut x = rec.u[0];
    // Every step is one sample period: its decay factor once.
    let decay = (-rec.dt / tau).exp();
    for k in 0..n {
        uc.push(x);
        if k + 1 < n {
            let slope = if u_linear { (rec.u[k + 1] - rec.u[k]) / rec.dt } else { 0.0 };
            x = lag_with(x, rec.u[k], slope, tau, rec.dt, decay);
        }
    }
    Some(uc)
}

/// Exact response of `τ u_c' = u − u_c` after a time `s` with `u(s) = u0 + slope s`:
/// `u_c(s) = u(s) − τ slope + (u_c0 − u0 + τ slope) e^(−s/τ)`.
#[inline]
fn lag_at(uc0: f64, u0: f64, slope: f64, tau: f64, s: f64) -> f64 {
    lag_with(uc0, u0, slope, tau, s, (-s / tau).exp())
}

/// [`lag_at`] with its decay factor `e^(−s/τ)` given.
#[inline]
fn lag_with(uc0: f64, u0: f64, slope: f64, tau: f64, s: f64, decay: f64) -> f64 {
    u0 + slope * s - tau * slope + (uc0 - u0 + tau * slope) * decay
}

/// The gain of the flux correction of a window prediction from a logger slower than the
/// control loop: the voltage between logged samples is not in the log, so the flux it drives
/// wanders from any prediction like a random walk (increment variance `q` per second, the
/// Hall channel's [`ChannelNoise::q`]), measured by the Hall sensor with noise `σ`. At each
/// logged sample the prediction's flux moves towards the reading by the steady-state Kalman
/// gain of that random walk, `K = P⁻ / (P⁻ + σ²)` with `P⁻ = (Q + √(Q² + 4 Q σ²)) / 2`,
/// `Q = q Δt` (the innovations, the readings against the flux predicted from the sample
/// before, are what the residuals compare). 0 where no random walk is fitted.
pub fn flux_gain(hall: &ChannelNoise, dt: f64) -> f64 {
    let (q, r) = (hall.q * dt, hall.sigma * hall.sigma);
    if !(q > 0.0 && r > 0.0) {
        return 0.0;
    }
    let p = 0.5 * (q + (q * q + 4.0 * q * r).sqrt());
    p / (p + r)
}

/// Sample-to-sample variability of a series from its second differences (white noise's have
/// variance 6 σ²), robust (median absolute deviation): reported for the logged voltage, whose
/// high-frequency content is partly control activity, not noise.
pub fn noise_sigma(y: &[f64]) -> f64 {
    if y.len() < 3 {
        return 0.0;
    }
    let mut d: Vec<f64> = y.windows(3).map(|w| (w[2] - 2.0 * w[1] + w[0]).abs()).collect();
    let mid = d.len() / 2;
    let (_, m, _) = d.select_nth_unstable_by(mid, |a, b| a.partial_cmp(b).unwrap());
    *m / 0.674_489_75 / 6f64.sqrt()
}

/// A record prepared for the comparison: channels present, their noise models, the sample
/// period and the window layout for it.
#[derive(Clone)]
pub struct Data<'a> {
    pub rec: &'a Record,
    pub channels: Vec<Channel>,
    /// The noise model of each channel present (index by [`Channel`]).
    pub noise: [ChannelNoise; 6],
    /// Standard deviation of each channel's measurement noise (`noise[c].sigma`).
    pub sigma: [f64; 6],
    /// The whitening matrix of each channel for [`Data::setup`]'s window points (row-major,
    /// lower triangular; `None`: white, divide by `σ`).
    whiten: [Option<Vec<f64>>; 6],
    /// The accelerometer gain of the model whose residuals gave the noise models
    /// ([`Data::set_noise_from`]): the accelerometer's random walk is that model's error of
    /// the predicted acceleration, read through that gain ([`Data::accel_factor`]).
    pub walk_gain: f64,
    /// The residuals' walk is in the prediction, the logged input's error
    /// ([`super::walk_in_input`] positive): a model's accelerometer gain scales the
    /// accelerometer's ([`Data::accel_factor`]).
    pub input_walk: bool,
    inv_sigma: [f64; 6],
    meas: [Option<&'a [f64]>; 6],
    pub sigma_u: f64,
    /// The window layout for this record's sample period.
    pub setup: Setup,
    /// Sample ranges `[from, to)` left out of every comparison (windows overlapping them are
    /// not used): where a disturbance the record does not log acts ([`Data::exclude_unlogged`]).
    pub excluded: Vec<(usize, usize)>,
    /// Sample ranges left out likewise after the steps of the logged set-point where the flux
    /// is corrected ([`Data::exclude_setpoint_steps`]).
    pub transients: Vec<(usize, usize)>,
    /// Gain of the flux correction at each logged sample ([`flux_gain`]; 0: the window is a
    /// pure prediction from its initial state, as at a logger at the control rate).
    pub flux_gain: f64,
    /// The flux held to the Hall reading ([`Data::hold_flux`]): the model's flux density is
    /// the reading at every logged sample and linear between them, an input like the voltage.
    pub flux_held: bool,
    /// Window predictions run on this record so far, by this data and its clones: the
    /// diagnosis's work in a unit the machine does not change.
    pub predictions: Arc<AtomicUsize>,
}

impl<'a> Data<'a> {
    /// The record with the default window layout for its sample period, and each channel's
    /// noise estimated from the measurement itself (third differences: a first estimate,
    /// before any model; [`Data::set_noise`] replaces it by one from the model's residuals).
    pub fn new(rec: &'a Record) -> Data<'a> {
        Data::with_setup(rec, Setup::for_dt(rec.dt))
    }

    pub fn with_setup(rec: &'a Record, setup: Setup) -> Data<'a> {
        let meas = measured(rec);
        let mut noise = [ChannelNoise::white(1.0); 6];
        let channels = channels_of(rec);
        let estimates: Vec<ChannelNoise> = channels
            .par_iter()
            .map(|c| {
                let y = meas[c.index()].expect("present");
                noise::estimate(&[y], rec.dt, c.sigma_floor()).unwrap_or(ChannelNoise::white(c.sigma_floor()))
            })
            .collect();
        for (c, n) in channels.iter().zip(estimates) {
            noise[c.index()] = n;
        }
        Data::with_noise(rec, setup, noise)
    }

    /// The record with these noise models (no estimate).
    pub fn with_noise(rec: &'a Record, setup: Setup, noise: [ChannelNoise; 6]) -> Data<'a> {
        let mut d = Data {
            rec,
            channels: channels_of(rec),
            noise,
            sigma: [0.0; 6],
            whiten: Default::default(),
            walk_gain: 1.0,
            input_walk: false,
            inv_sigma: [0.0; 6],
            meas: measured(rec),
            sigma_u: noise_sigma(&rec.u),
            setup,
            excluded: Vec::new(),
            transients: Vec::new(),
            flux_gain: 0.0,
            flux_held: false,
            predictions: Arc::default(),
        };
        d.set_noise(noise);
        d
    }

    /// Window starts from `from` to `to` every `spacing` ([`windows`]), without those that
    /// overlap an excluded range.
    pub fn windows(&self, from: usize, to: usize, spacing: usize) -> Vec<usize> {
        let mut v = windows(from, to, &self.setup, spacing);
        v.retain(|&k| self.excluded.iter().chain(&self.transients).all(|&(a, b)| k + self.setup.len <= a || k >= b));
        v
    }

    /// Where the record does not log the track force, a weight dropped on the track (or any
    /// force the record does not contain) shows as windows whose residuals stand out from the
    /// rest: normalized RMS above [`OUTLIER_RHO`] and above [`OUTLIER_FACTOR`] times the
    /// median window's. Those windows are excluded (a plant effect acts throughout the record,
    /// so it raises the median with them); returns the ranges excluded.
    pub fn exclude_unlogged(&mut self, p: &Prediction) -> Vec<(usize, usize)> {
        if self.rec.f_track_applied().is_some() {
            return Vec::new();
        }
        let rho: Vec<f64> = p.eval.window_rho.iter().copied().filter(|r| r.is_finite()).collect();
        if rho.len() < 10 {
            return Vec::new();
        }
        let median = median(rho);
        let limit = OUTLIER_RHO.max(OUTLIER_FACTOR * median);
        let mut out: Vec<(usize, usize)> = Vec::new();
        for (&k, &r) in p.starts.iter().zip(&p.eval.window_rho) {
            if r > limit || !r.is_finite() {
                // Windows between two that stand out, up to [`OUTLIER_BRIDGE`] apart, are within
                // the same disturbance (its transient spans them even where they alone stay
                // below the limit; a weight dropped on the track stays there).
                push_range(&mut out, (k, k + self.setup.len), self.bridge());
            }
        }
        self.excluded = out.clone();
        out
    }

    /// A disturbance that stays (the weight's gravity after its impact) leaves the windows
    /// after it above the level before ([`SUSTAINED_FACTOR`] over [`SUSTAIN_SPAN`], in the
    /// prediction `p`'s windows): the first such range of `out` is extended to the end of the
    /// record (and those after it dropped).
    pub fn extend_sustained(&self, p: &Prediction, out: &mut Vec<(usize, usize)>) {
        let span = (SUSTAIN_SPAN / self.rec.dt).round() as usize;
        let level = |from: usize, to: usize, least: usize| -> Option<f64> {
            let v: Vec<f64> = p
                .starts
                .iter()
                .zip(&p.eval.window_rho)
                .filter(|&(&k, r)| k >= from && k + self.setup.len <= to && r.is_finite())
                .map(|(_, &r)| r)
                .collect();
            (!v.is_empty() && v.len() >= least).then(|| median(v))
        };
        let n = self.rec.len();
        if let Some(k) = out.iter().position(|&(a, b)| {
            // The level before from five windows at least; after, what the record has left.
            let before = level(a.saturating_sub(span), a, 5);
            let after = level(b + self.bridge(), (b + self.bridge() + span).min(n), 1);
            matches!((before, after), (Some(x), Some(y)) if y > SUSTAINED_FACTOR * x)
        }) {
            out.truncate(k + 1);
            out[k].1 = n;
        }
    }

    /// A disturbance that lasts at least [`LASTING_SPAN`] within the held-out part (from
    /// `n_fit` on) is extended to the end of the record (and the ranges after it dropped):
    /// where the record does not log the track force, the aftermath of a weight that lands on
    /// the track is as unlogged as its impact (its load and mass stay on the track), and a track
    /// candidate that the fitting part does not ask for takes it up on the held-out part (a
    /// stiffer track named on effect-free records without the track channels: held-out ρ 1.13–1.45
    /// with the base model, 0.95–1.25 with a stiffness the fitting part changed by ΔBIC −10 to
    /// −60). The fitting part's ranges are judged by their level after them alone
    /// ([`Data::extend_sustained`]).
    pub fn extend_lasting(&self, n_fit: usize, out: &mut Vec<(usize, usize)>) {
        let least = (LASTING_SPAN / self.rec.dt).round() as usize;
        if let Some(k) = out.iter().position(|&(a, b)| a >= n_fit && b - a >= least) {
            out.truncate(k + 1);
            out[k].1 = self.rec.len();
        }
    }

    /// Excluded ranges closer than this [samples] are one ([`OUTLIER_BRIDGE`]).
    pub fn bridge(&self) -> usize {
        (OUTLIER_BRIDGE / self.rec.dt).round() as usize
    }

    /// Takes the Hall reading as the model's flux density, at every logged sample and linear
    /// between them (the voltage in the coil equation is the one that drives that flux): where
    /// a flux loop running between the logger's samples holds the flux, the logged voltage
    /// does not carry it from one sample to the next, the flux is an input of the comparison
    /// and the Hall channel is no longer compared.
    pub fn hold_flux(&mut self) {
        self.flux_held = true;
        self.channels.retain(|&c| c != Channel::B);
    }

    /// Where the flux is corrected (a logger slower than the control loop, and a voltage
    /// between its samples that moves the flux by more than the Hall sensor resolves), a step
    /// of the logged set-point drives the loop's voltage through a transient within a few
    /// logger samples, which the log does not hold and the line between two samples does not
    /// follow: under the fast PD at 1 kHz the windows at the steps came out at 5–9 times the
    /// noise, the rest at 1, and effect-free records `unexplained` (1.17 on the fitting part).
    /// The windows overlapping the [`STEP_TRANSIENT`] after each step of at least
    /// [`SETPOINT_STEP`] between two samples are left out ([`Data::transients`]).
    pub fn exclude_setpoint_steps(&mut self) {
        let len = (STEP_TRANSIENT / self.rec.dt).round() as usize;
        let g = &self.rec.gap_ref;
        let n = g.len();
        let mut out: Vec<(usize, usize)> = Vec::new();
        for k in 1..n {
            if (g[k] - g[k - 1]).abs() >= SETPOINT_STEP {
                push_range(&mut out, (k, (k + len).min(n)), 0);
            }
        }
        self.transients = out;
    }

    /// Use these noise models from now on (the whitening of every comparison).
    pub fn set_noise(&mut self, noise: [ChannelNoise; 6]) {
        self.noise = noise;
        for c in self.channels.clone() {
            let n = &mut self.noise[c.index()];
            n.sigma = n.sigma.max(c.sigma_floor());
            let n = *n;
            self.sigma[c.index()] = n.sigma;
            self.inv_sigma[c.index()] = 1.0 / n.sigma;
            self.whiten[c.index()] =
                if n.a == 0.0 && n.q == 0.0 { None } else { n.whitening(self.setup.points(), self.setup.stride, self.rec.dt) };
        }
    }

    /// The noise models from the residuals of the prediction `p` ([`noise_from_residuals`]),
    /// with the accelerometer gain of its model.
    pub fn set_noise_from(&mut self, p: &Prediction) {
        self.set_noise(super::noise_from_residuals(self, p));
        self.walk_gain = p.accel_gain;
    }

    /// Does a model's accelerometer gain scale the accelerometer's walk here (the walk in the
    /// prediction, [`Data::input_walk`], and an accelerometer walk at all)? Not without the
    /// track states: the accelerometer's walk then holds the track estimate's error as well,
    /// which no gain scales (scaled there, gains came out 2–22 % too far from 1 the other way).
    pub fn accel_walk_scales(&self) -> bool {
        self.input_walk && !needs_track_estimate(self) && self.meas[Channel::A.index()].is_some() && self.noise[Channel::A.index()].q > 0.0
    }

    /// The lower Cholesky factor of the accelerometer's residual covariance over a window's
    /// points for a model of accelerometer gain `gain`, where the walk scales with the gain
    /// ([`Data::accel_walk_scales`]; `None` elsewhere): the walk is then the error of the
    /// predicted acceleration that the logged voltage's error leaves, which the model reads
    /// through its gain, so its variance is the noise model's times `(gain / walk_gain)²`. A
    /// candidate gain is judged with the error it carries (errors in variables: with the walk
    /// held, a gain below the truth carries less of the input's error and fits better).
    fn accel_factor(&self, gain: f64) -> Option<nalgebra::DMatrix<f64>> {
        if !self.accel_walk_scales() {
            return None;
        }
        let n = self.noise[Channel::A.index()];
        ChannelNoise { q: n.q * (gain / self.walk_gain).powi(2), ..n }.factor(self.setup.points(), self.setup.stride, self.rec.dt)
    }

    pub fn meas(&self, c: Channel) -> &'a [f64] {
        self.meas[c.index()].expect("channel present")
    }

    pub fn sigma(&self, c: Channel) -> f64 {
        self.sigma[c.index()]
    }
}

/// The measured series of each channel (index by [`Channel`]; `None` where not logged).
fn measured(rec: &Record) -> [Option<&[f64]>; 6] {
    [Some(&rec.gap[..]), Some(&rec.b[..]), Some(&rec.i[..]), rec.a_magnet.as_deref(), rec.z_track.as_deref(), rec.v_track.as_deref()]
}

/// The channels a record logs, in [`ALL_CHANNELS`] order.
pub fn channels_of(rec: &Record) -> Vec<Channel> {
    let meas = measured(rec);
    ALL_CHANNELS.into_iter().filter(|c| meas[c.index()].is_some()).collect()
}

/// Window layout, in samples of one record.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Setup {
    /// Window length [samples].
    pub len: usize,
    /// Residual points every `stride` samples (0, stride, …, len).
    pub stride: usize,
    /// RK4 steps per sample.
    pub substeps: usize,
    /// Samples of the local fits that give a window's measured initial state.
    pub fit_q: usize,
    /// The voltage between logged samples: `false` held (the logger holds it, as at the
    /// control rate), `true` linear between them (a logger slower than the control loop
    /// logs a sample of a faster signal).
    pub u_linear: bool,
}

/// Window length, residual spacing and local-fit span [s], whatever the sample rate.
pub const WINDOW: f64 = 0.02;
pub const RESIDUAL_SPACING: f64 = 1e-3;
pub const LOCAL_FIT: f64 = 2e-3;
/// Whether a logger of sample period `dt` [s] is slower than the rig's control loop (10 kHz):
/// its logged voltage is then one sample of a faster signal.
pub fn slower_than_the_loop(dt: f64) -> bool {
    dt > 1.5e-4
}

/// The largest RK4 step [s] of a prediction (a sample is split into equal substeps).
pub const MAX_STEP: f64 = 1e-4;

impl Default for Setup {
    fn default() -> Setup {
        Setup::for_dt(1e-4)
    }
}

impl Setup {
    /// The layout for sample period `dt`: windows of [`WINDOW`], points every
    /// [`RESIDUAL_SPACING`] (at least every sample), RK4 steps of at most [`MAX_STEP`].
    pub fn for_dt(dt: f64) -> Setup {
        let samples = |t: f64| (t / dt).round().max(1.0) as usize;
        let stride = samples(RESIDUAL_SPACING);
        let len = (samples(WINDOW) / stride).max(4) * stride;
        Setup {
            len,
            stride,
            substeps: (dt / MAX_STEP - 1e-6).ceil().max(1.0) as usize,
            fit_q: samples(LOCAL_FIT).max(4),
            u_linear: dt > 1.5 * MAX_STEP,
        }
    }

    pub fn points(&self) -> usize {
        self.len / self.stride + 1
    }
}

/// A window stands out (an unlogged disturbance) above this normalized RMS ...
pub const OUTLIER_RHO: f64 = 4.0;
/// ... and above this many times the median window's.
pub const OUTLIER_FACTOR: f64 = 4.0;
/// Windows that stand out this close [s] belong to one disturbance: excluded together.
pub const OUTLIER_BRIDGE: f64 = 0.1;
/// A disturbance stays where the median normalized RMS of the windows over this span [s]
/// after it (from [`OUTLIER_BRIDGE`] on) is above [`SUSTAINED_FACTOR`] times that of the span
/// before it.
pub const SUSTAIN_SPAN: f64 = 0.5;
/// The shortest disturbance [s] in the held-out part taken to last ([`Data::extend_lasting`]):
/// five windows (a weight's impact stood out over 0.12–0.52 s, a set-point step's transient over
/// one or two windows).
pub const LASTING_SPAN: f64 = 0.1;
pub const SUSTAINED_FACTOR: f64 = 1.5;

/// Window start indices: from `from` to `to` (exclusive end of the last window) every `spacing`.
pub fn windows(from: usize, to: usize, setup: &Setup, spacing: usize) -> Vec<usize> {
    let mut v = Vec::new();
    let mut k = from;
    while k + setup.len < to {
        v.push(k);
        k += spacing;
    }
    v
}

/// Adds the sample range `[a, b)` to `out` (ranges in the order of their starts), merged with
/// the last one where it starts within `bridge` samples of that one's end.
pub fn push_range(out: &mut Vec<(usize, usize)>, (a, b): (usize, usize), bridge: usize) {
    match out.last_mut() {
        Some(last) if a <= last.1 + bridge => last.1 = last.1.max(b),
        _ => out.push((a, b)),
    }
}

/// A change of the logged set-point between two samples of at least this [m] is a step
/// ([`Data::exclude_setpoint_steps`]; a ramp of 10 mm/s logged at 1 kHz changes it by 10 µm per
/// sample, and is not one) ...
pub const SETPOINT_STEP: f64 = 2e-5;
/// ... and the transient after it that is left out [s] (the fast PD's voltage settles within
/// some 10 ms of a step; 30 ms left effect-free 1 kHz records at 1.00 on the fitting part).
pub const STEP_TRANSIENT: f64 = 0.03;

/// Weak prior on the initial state around the measured values: σ per state entry. The
/// second track mode's share of the measured track motion is not measured: wide prior.
const PRIOR_SIGMA: [f64; NX] = [2e-5, 5e-3, 2e-5, 5e-3, 2e-3, 1e-3, 0.3];
/// Finite-difference steps of the initial-state sensitivities.
const X0_STEP: [f64; NX] = [1e-6, 1e-4, 1e-6, 1e-4, 1e-5, 1e-6, 1e-4];

/// Simulated outputs of one window at every sample: true gap, B, i, a_magnet, z_track, v_track.
struct Traj {
    y: Vec<[f64; 6]>,
    gap_rate0: f64,
    ok: bool,
    /// Outputs at every sample (a prediction); else the current and the acceleration only at
    /// the residual points (every `stride`-th sample), NaN between.
    every_sample: bool,
}

impl Traj {
    fn new(setup: &Setup, every_sample: bool) -> Traj {
        Traj { y: Vec::with_capacity(setup.len + 1), gap_rate0: 0.0, ok: true, every_sample }
    }
}

/// `uc`: the coil voltage of [`coil_voltage`] (with an amplifier lag).
#[allow(clippy::too_many_arguments)]
fn simulate(m: &Model, d: &Data, k0: usize, setup: &Setup, x0: &[f64; NX], uc: Option<&[f64]>, out: &mut Traj) {
    let rec = d.rec;
    let rig = &m.rig;
    // The same relations with their constants computed once (reciprocals for divisions).
    let kernel = rig.compile();
    d.predictions.fetch_add(1, Ordering::Relaxed);
    let dt = rec.dt / setup.substeps as f64;
    let mut x = *x0;
    out.y.clear();
    out.ok = true;
    out.gap_rate0 = x0[V_M] - x0[W_DOT] - x0[W2_DOT];
    let external = rig.track == Track::External;
    for k in k0..=k0 + setup.len {
        let mut inp = RigInputs { u: uc.map_or(rec.u[k], |v| v[k]), f_track: rec.f_track_at(k), ..Default::default() };
        if external {
            // A record with track_model = 2: the track follows the measured z_track, v_track.
            if let (Some(z), Some(v)) = (rec.z_track.as_ref(), rec.v_track.as_ref()) {
                x[W] = z[k];
                x[W_DOT] = v[k];
            }
        }
        // The coil voltage at the sample, the logged command (or the amplifier's output): the
        // eddy branch of the current at the sample is the one it drives, also where the flux
        // is held (its slope between the readings is the Hall noise's at a slow logger).
        let u_sample = inp.u;
        if d.flux_held && rec.b[k].is_finite() {
            // The flux held to the reading ([`Data::hold_flux`]), and the voltage that drives
            // it to the next one (the coil equation is linear in the voltage).
            x[B] = m.hall.true_flux(rec.b[k]);
            if let Some(&b1) = rec.b.get(k + 1).filter(|b| b.is_finite()) {
                let slope = (m.hall.true_flux(b1) - x[B]) / rec.dt;
                let i_m = rig.current(&x);
                let (r0, r1) = (rig.flux_rate(0.0, i_m), rig.flux_rate(1.0, i_m));
                inp.u = (slope - r0) / (r1 - r0);
            }
        }
        let (current, a_magnet) = if out.every_sample || (k - k0).is_multiple_of(setup.stride) {
            let o = kernel.outputs(&x, &RigInputs { u: u_sample, ..inp }, u_sample, Contact::Free);
            (o.current, o.a_magnet)
        } else {
            (f64::NAN, f64::NAN)
        };
        out.y.push([rig.gap(&x), x[B], current, a_magnet, rig.track_displacement(&x), rig.track_velocity(&x)]);
        if k == k0 + setup.len {
            break;
        }
        if d.flux_gain > 0.0 && rec.b[k].is_finite() {
            // The flux corrected towards the Hall reading ([`flux_gain`]).
            x[B] += d.flux_gain * (m.hall.true_flux(rec.b[k]) - x[B]);
        }
        let (du, df) = if setup.u_linear { (rec.u[k + 1] - rec.u[k], rec.f_track_at(k + 1) - rec.f_track_at(k)) } else { (0.0, 0.0) };
        for s in 0..setup.substeps {
            if setup.u_linear {
                // The inputs at the substep's middle, linear between the logged samples (the
                // voltage of a held flux is the one that drives it, above).
                let f = (s as f64 + 0.5) / setup.substeps as f64;
                if !d.flux_held {
                    inp.u = rec.u[k] + du * f;
                }
                inp.f_track = rec.f_track_at(k) + df * f;
            }
            let v = match uc.filter(|_| !d.flux_held) {
                // Amplifier lag: the coil voltage at the RK4 stage times, by the lag's exact
                // response from the sample's coil voltage (the command held or linear).
                Some(uc) => {
                    let slope = du / rec.dt;
                    let t0 = s as f64 * dt;
                    [t0, t0 + 0.5 * dt, t0 + dt].map(|t| lag_at(uc[k], rec.u[k], slope, rig.amp_tau, t))
                }
                None => [inp.u; 3],
            };
            kernel.step_free(&mut x, &inp, v, dt);
        }
        if !x.iter().all(|v| v.is_finite()) || rig.gap(&x) < rig.gap_min {
            // The prediction ran into the track (or blew up): hold the last valid outputs for
            // the rest of the window, a large but finite disagreement.
            let mut last = *out.y.last().expect("one row");
            if !last[2].is_finite() {
                // Between residual points: the current and acceleration of the last point.
                let point = out.y.iter().rev().find(|r| r[2].is_finite()).copied().unwrap_or(last);
                (last[2], last[3]) = (point[2], point[3]);
            }
            while out.y.len() < setup.len + 1 {
                out.y.push(last);
            }
            return;
        }
    }
}

/// Model output of channel `c` at sample `j` of the window: the sensors' readings (the gap
/// delayed by linear interpolation, before the window by the initial gap rate; the flux
/// through the Hall sensor, the acceleration through the accelerometer).
#[inline]
fn output(m: &Model, t: &Traj, c: Channel, j: usize, dt: f64) -> f64 {
    match c {
        Channel::Gap => {}
        Channel::B => return m.hall.reading(t.y[j][c.index()]),
        Channel::A => return m.accel.reading(t.y[j][c.index()]),
        _ => return t.y[j][c.index()],
    }
    let delayed = if m.sensor.delay > 0.0 {
        let p = j as f64 - m.sensor.delay / dt;
        if p <= 0.0 {
            t.y[0][0] + p * dt * t.gap_rate0
        } else {
            let k = p.floor() as usize;
            let f = p - k as f64;
            if k + 1 < t.y.len() {
                t.y[k][0] * (1.0 - f) + t.y[k + 1][0] * f
            } else {
                t.y[t.y.len() - 1][0]
            }
        }
    } else {
        t.y[j][0]
    };
    m.sensor.reading(delayed)
}

/// Residuals at the window's points, whitened by each channel's noise model, interleaved
/// point by point (`[p0 c0, p0 c1, …, p1 c0, …]`).
fn residuals_into(m: &Model, d: &Data, pre: &Pre, k0: usize, setup: &Setup, t: &Traj, r: &mut Vec<f64>) {
    r.clear();
    let (np, nch) = (setup.points(), d.channels.len());
    if !t.ok {
        r.resize(np * nch, 1e3);
        return;
    }
    for p in 0..np {
        let j = p * setup.stride;
        for &c in &d.channels {
            let y = output(m, t, c, j, d.rec.dt);
            r.push((y - d.meas(c)[k0 + j]) * d.inv_sigma[c.index()]);
        }
    }
    // Coloured noise: the whitening matrix on each channel's column (r holds raw/σ so far).
    for (ci, &c) in d.channels.iter().enumerate() {
        let own = if c == Channel::A { pre.accel_whiten.as_ref() } else { None };
        if let Some(w) = own.or(d.whiten[c.index()].as_ref()) {
            // In place from the last point down (point p needs the raw values of 0..=p only).
            let sigma = d.sigma[c.index()];
            for p in (0..np).rev() {
                let row = &w[p * np..p * np + p + 1];
                r[p * nch + ci] = sigma * row.iter().enumerate().map(|(q, wq)| wq * r[q * nch + ci]).sum::<f64>();
            }
        }
    }
}

/// Quadratic least-squares fit of `y[k0..=k0+q]`: value and slope (per sample) at `k0 + at`.
fn local_fit(y: &[f64], k0: usize, q: usize, at: f64) -> (f64, f64) {
    // Centred abscissa s = k − k0 − q/2 for conditioning.
    let c = q as f64 / 2.0;
    let (mut s0, mut s1, mut s2, mut s3, mut s4) = (0.0, 0.0, 0.0, 0.0, 0.0);
    let (mut t0, mut t1, mut t2) = (0.0, 0.0, 0.0);
    for j in 0..=q {
        let s = j as f64 - c;
        let v = y[k0 + j];
        let s_2 = s * s;
        s0 += 1.0;
        s1 += s;
        s2 += s_2;
        s3 += s_2 * s;
        s4 += s_2 * s_2;
        t0 += v;
        t1 += v * s;
        t2 += v * s_2;
    }
    let a = nalgebra::Matrix3::new(s0, s1, s2, s1, s2, s3, s2, s3, s4);
    let b = nalgebra::Vector3::new(t0, t1, t2);
    let coef = a.lu().solve(&b).unwrap_or_else(|| nalgebra::Vector3::new(t0 / s0, 0.0, 0.0));
    let s = at - c;
    (coef[0] + coef[1] * s + coef[2] * s * s, coef[1] + 2.0 * coef[2] * s)
}

/// The track's modal states (displacement and velocity of the first mode, then of the second
/// mode where the model has one) estimated without track sensors: the track model driven by
/// the force from the measured flux and gap and the logged track force (the track is stable and
/// loaded only by the magnet and `F_track`, so this runs open loop over the whole record, from
/// the static deflection under the first sample's force).
pub fn track_estimate(m: &Model, d: &Data) -> Vec<TrackState> {
    let rec = d.rec;
    let rig = &m.rig;
    let n = rec.len();
    let mut out = Vec::with_capacity(n);
    let force = |k: usize| rig.force.force(m.true_b(rec.b[k]), m.true_gap(rec.gap[k]).max(1e-6)) + rec.f_track_at(k);
    let f0 = force(0);
    let mut s = [rig.track.static_deflection(f0), 0.0, rig.mode2.map_or(0.0, |m2| m2.static_deflection(f0)), 0.0];
    let mut f = f0;
    for k in 0..n {
        out.push(s);
        // The force linear between the samples (held, it would lag by half a sample).
        let f_next = if k + 1 < n { force(k + 1) } else { f };
        rk4_step_forced(&mut s, rec.dt, [f, 0.5 * (f + f_next), f_next], |s, f| {
            let a2 = rig.mode2.map_or(0.0, |m2| m2.acceleration(s[2], s[3], f));
            [s[1], rig.track.acceleration(s[0], s[1], f), s[3], a2]
        });
        f = f_next;
    }
    out
}

/// The spread of the track estimate [m] from the noise of the readings that drive it: the
/// stationary standard deviation of the track displacement (both modes) driven by the force
/// error `∂F/∂B·e_B + ∂F/∂δ·e_δ` of the flux and gap readings' noise (each AR(1) at its
/// estimated σ and corner, held over a sample; the sensitivities RMS over the record), from the
/// discrete Lyapunov equation `P = A P Aᵀ + Q` of the sampled system (solved by doubling).
/// Coloured noise puts more of its power near the track mode: about 8 µm on the rig with
/// white noise at 10 kHz, 28 µm low-passed at 300 Hz.
fn track_estimate_spread(m: &Model, d: &Data) -> f64 {
    use nalgebra::{DMatrix, Matrix6};
    let rec = d.rec;
    let rig = &m.rig;
    let dt = rec.dt;
    // RMS force sensitivities to the flux and gap readings over the record.
    let (mut sb, mut sg, mut cnt) = (0.0, 0.0, 0.0_f64);
    for k in (0..rec.len()).step_by(50) {
        let (b, g) = (m.true_b(rec.b[k]), m.true_gap(rec.gap[k]).max(1e-6));
        let (hb, hg) = (1e-5, 1e-8);
        let fb = (rig.force.force(b + hb, g) - rig.force.force(b - hb, g)) / (2.0 * hb) / m.hall.gain;
        let fg = (rig.force.force(b, g + hg) - rig.force.force(b, (g - hg).max(1e-7))) / (2.0 * hg) / m.sensor.gain;
        sb += fb * fb;
        sg += fg * fg;
        cnt += 1.0;
    }
    let (fb, fg) = ((sb / cnt.max(1.0)).sqrt(), (sg / cnt.max(1.0)).sqrt());
    // Continuous modal dynamics [w1, v1, w2, v2] driven by a force, sampled with the force held.
    let mut ac = DMatrix::<f64>::zeros(5, 5);
    let mut mode = |i: usize, mass: f64, omega: f64, zeta: f64| {
        ac[(i, i + 1)] = 1.0;
        ac[(i + 1, i)] = -omega * omega;
        ac[(i + 1, i + 1)] = -2.0 * zeta * omega;
        ac[(i + 1, 4)] = 1.0 / mass;
    };
    if let Track::OneMode { modal_mass, omega, zeta } = rig.track {
        mode(0, modal_mass, omega, zeta);
    }
    if let Some(m2) = rig.mode2 {
        mode(2, m2.modal_mass, m2.omega, m2.zeta);
    }
    let ad = (ac * dt).exp();
    let (nb, ng) = (d.noise[Channel::B.index()], d.noise[Channel::Gap.index()]);
    let (ab, ag) = (nb.a.clamp(0.0, 0.9999), ng.a.clamp(0.0, 0.9999));
    let mut a = Matrix6::<f64>::zeros();
    for i in 0..4 {
        for j in 0..4 {
            a[(i, j)] = ad[(i, j)];
        }
        a[(i, 4)] = ad[(i, 4)] * fb;
        a[(i, 5)] = ad[(i, 4)] * fg;
    }
    a[(4, 4)] = ab;
    a[(5, 5)] = ag;
    let mut q = Matrix6::<f64>::zeros();
    q[(4, 4)] = (1.0 - ab * ab) * nb.sigma * nb.sigma;
    q[(5, 5)] = (1.0 - ag * ag) * ng.sigma * ng.sigma;
    // P = Σ Aᵏ Q Aᵏᵀ by doubling: 2⁴⁰ samples, far beyond the modes' decay.
    let mut p = q;
    for _ in 0..40 {
        p += a * p * a.transpose();
        a *= a;
        if !p.iter().all(|v| v.is_finite()) {
            return f64::INFINITY;
        }
    }
    (p[(0, 0)] + 2.0 * p[(0, 2)] + p[(2, 2)]).max(0.0).sqrt()
}

/// Displacement and velocity of the first track mode, then of the second [m, m/s].
pub type TrackState = [f64; 4];

/// The smallest prior σ of a track mode's displacement where it comes from
/// [`track_estimate`] (no track channels); the prior is the estimate's spread from the noise
/// of the readings that drive it ([`track_estimate_spread`]) where that is larger. The
/// velocity's σ is this times the mode's angular frequency.
pub const TRACK_ESTIMATE_SIGMA: f64 = 1e-6;

/// The measured initial state of a window (before refinement).
fn initial_guess(m: &Model, d: &Data, k0: usize, track: Option<&[TrackState]>) -> [f64; NX] {
    let rec = d.rec;
    let rig = &m.rig;
    let q = d.setup.fit_q;
    let dt = rec.dt;
    let shift = m.sensor.delay / dt;
    let (g, gs) = local_fit(&rec.gap, k0, q, shift);
    // The sensors inverted: true gap and flux from their readings.
    let gap = m.true_gap(g);
    let gap_rate = gs / dt / m.sensor.gain;
    let b = m.true_b(local_fit(&rec.b, k0, q, 0.0).0);
    let mut x = [0.0; NX];
    let measured = match (rec.z_track.as_ref(), rec.v_track.as_ref()) {
        (Some(z), Some(v)) => Some((local_fit(z, k0, q, 0.0).0, local_fit(v, k0, q, 0.0).0)),
        (Some(z), None) => {
            let (z0, zs) = local_fit(z, k0, q, 0.0);
            Some((z0, zs / dt))
        }
        _ => None,
    };
    match (measured, track) {
        (Some((w, wd)), _) => {
            if let Some(m2) = rig.mode2 {
                // Split the measured track motion between the modes in proportion to their
                // static compliance (the refinement sorts out the dynamics).
                let c1 = rig.track.static_deflection(1.0);
                let c2 = m2.static_deflection(1.0);
                let share2 = c2 / (c1 + c2);
                x[W2] = w * share2;
                x[W2_DOT] = wd * share2;
                x[W] = w - x[W2];
                x[W_DOT] = wd - x[W2_DOT];
            } else {
                x[W] = w;
                x[W_DOT] = wd;
            }
        }
        (None, Some(t)) => [x[W], x[W_DOT], x[W2], x[W2_DOT]] = t[k0],
        (None, None) => {}
    }
    if rig.track == Track::Rigid {
        x[W] = 0.0;
        x[W_DOT] = 0.0;
    }
    if rig.mode2.is_none() {
        x[W2] = 0.0;
        x[W2_DOT] = 0.0;
    }
    x[Z_M] = gap + x[W] + x[W2];
    x[V_M] = gap_rate + x[W_DOT] + x[W2_DOT];
    x[B] = b;
    x
}

/// The initial-state entries refined per window.
fn free_states(rig: &RigParams) -> Vec<usize> {
    let mut s = vec![Z_M, V_M, B];
    if matches!(rig.track, Track::OneMode { .. }) {
        s.extend([W, W_DOT]);
    }
    if rig.mode2.is_some() {
        s.extend([W2, W2_DOT]);
    }
    s
}

/// The initial-state entries of a window as parameters (for the BIC): one for each entry
/// refined, less for the track's where they are tied to the track estimate (no track
/// channels): an entry with prior weight `1/σ²` counts `1 − [H⁻¹]ᵢᵢ/σ²` (`H = SᵀS + P`, the
/// Gauss–Newton matrix: the effective number of parameters, the trace of the hat matrix),
/// near 0 where the track model determines it and the window's data add little, near 1
/// where the data decide. `h`: the Cholesky factor of `H` at the refined state.
fn effective_states(h: Option<&nalgebra::Cholesky<f64, nalgebra::Dyn>>, free: &[usize], sigma: &[f64; NX], d: &Data) -> f64 {
    let h_inv = h.filter(|_| track_tied(d)).map(|c| c.inverse());
    free.iter()
        .enumerate()
        .map(|(col, s)| match &h_inv {
            Some(hi) if [W, W_DOT, W2, W2_DOT].contains(s) => (1.0 - hi[(col, col)] / (sigma[*s] * sigma[*s])).clamp(0.0, 1.0),
            _ => 1.0,
        })
        .sum()
}

/// Are the windows' track states tied to the track estimate? Without track channels, from a
/// logger at the control rate. From a slower logger the voltage between the logged samples
/// is not known and each window's free track state takes up part of what that leaves (tied,
/// effect-free slow-PD records at 1 kHz were 1.12 times the noise, and a second track mode
/// took it up: a track effect named on records without one); there the track states stay
/// free per window, and a track effect is not found without the track channels.
pub fn track_tied(d: &Data) -> bool {
    needs_track_estimate(d) && !noise::random_walk_possible(d.rec.dt)
}

/// One window: residuals at its points after the initial state is refined, the prior terms,
/// and the refined initial state.
pub struct WindowFit {
    pub r: Vec<f64>,
    pub prior: Vec<f64>,
    pub x0: [f64; NX],
    /// The initial-state entries it refined, as parameters ([`effective_states`]).
    pub edf: f64,
}

/// Gauss–Newton iterations of the initial-state refinement (more only where one step leaves
/// a window far from the noise: strongly nonlinear stretches such as an impact).
const GN_MAX: usize = 4;
/// ... from a state refined before with a nearby model.
const GN_MAX_WARM: usize = 2;
/// Another iteration only while the window's normalized RMS is above this ...
const GN_AGAIN_RHO: f64 = 1.5;
/// ... and stops when a step lowers the cost by less than this fraction.
const GN_GAIN_MIN: f64 = 0.01;

/// The prior σ of the initial-state entries: with measured track states and a second mode
/// the split of the measured track motion between the modes is unknown, both modes get the
/// wide prior (their sum is measured); without track channels (at the control rate, see
/// [`track_tied`]) each mode's state is the track estimate's, within its spread.
fn prior_sigma(rig: &RigParams, d: &Data, pre: &Pre) -> [f64; NX] {
    let mut sigma = PRIOR_SIGMA;
    if track_tied(d) {
        // The track states come from the track model driven by the measured force: the
        // windows are tied to it (a free track state per 20 ms window would take up what a
        // wrong track model does to the gap, a 16 Hz mode being slower than a window).
        let sw = pre.track_spread.max(TRACK_ESTIMATE_SIGMA);
        if let Track::OneMode { omega, .. } = rig.track {
            sigma[W] = sw;
            sigma[W_DOT] = sw * omega;
        }
        if let Some(m2) = rig.mode2 {
            sigma[W2] = sw;
            sigma[W2_DOT] = sw * m2.omega;
        }
    } else if rig.mode2.is_some() {
        sigma[W] = PRIOR_SIGMA[W2];
        sigma[W_DOT] = PRIOR_SIGMA[W2_DOT];
    }
    sigma
}

/// Finite-difference sensitivities of a window's residuals `r0` (at `x`) to the free
/// initial-state entries.
#[allow(clippy::too_many_arguments)]
fn sensitivity(
    m: &Model,
    d: &Data,
    k0: usize,
    setup: &Setup,
    x: &[f64; NX],
    free: &[usize],
    r0: &[f64],
    pre: &Pre,
    traj: &mut Traj,
) -> nalgebra::DMatrix<f64> {
    let n = r0.len();
    let mut sens = nalgebra::DMatrix::<f64>::zeros(n, free.len());
    let mut rs = Vec::with_capacity(n);
    for (col, &s) in free.iter().enumerate() {
        let mut xp = *x;
        xp[s] += X0_STEP[s];
        simulate(m, d, k0, setup, &xp, pre.uc.as_deref(), traj);
        residuals_into(m, d, pre, k0, setup, traj, &mut rs);
        for i in 0..n {
            sens[(i, col)] = (rs[i] - r0[i]) / X0_STEP[s];
        }
    }
    sens
}

/// Broyden's update of sensitivities `s` (at `x`) after the step `delta` (free entries) from
/// residuals `r0` to `r1`: exact along the step, unchanged across it (in units of
/// [`X0_STEP`]).
fn broyden(
    mut s: nalgebra::DMatrix<f64>,
    delta: &nalgebra::DVector<f64>,
    r0: &[f64],
    r1: &[f64],
    free: &[usize],
) -> nalgebra::DMatrix<f64> {
    // w = D⁻² δ, D = diag(X0_STEP).
    let w: Vec<f64> = free.iter().enumerate().map(|(c, &k)| delta[c] / (X0_STEP[k] * X0_STEP[k])).collect();
    let dd: f64 = w.iter().zip(delta.iter()).map(|(a, b)| a * b).sum();
    if !(dd > 0.0) {
        return s;
    }
    for i in 0..s.nrows() {
        let pred: f64 = (0..free.len()).map(|c| s[(i, c)] * delta[c]).sum();
        let miss = (r1[i] - r0[i]) - pred;
        for c in 0..free.len() {
            s[(i, c)] += miss * w[c] / dd;
        }
    }
    s
}

/// [`fit_window`], with the sensitivities for [`Frozen`] at the refined state: the last
/// Gauss–Newton step's (where that step was rejected, or converged: they stand for those at
/// the state one small step on), else those updated along the last step ([`broyden`]); `None`
/// only where no step was solved. From the measured state, the sensitivities are computed at
/// the first iteration and updated along each step for the next. The refinement starts
/// from `start` when given (a window refined before with a nearby model: one or two
/// iterations then suffice), else from the measured state; the prior is centred on the
/// measured state either way.
fn fit_window_full(
    m: &Model,
    d: &Data,
    k0: usize,
    setup: &Setup,
    pre: &Pre,
    start: Option<[f64; NX]>,
) -> (WindowFit, [f64; NX], Option<nalgebra::DMatrix<f64>>) {
    let x0g = initial_guess(m, d, k0, pre.track());
    let free = free_states(&m.rig);
    let mut traj = Traj::new(setup, false);
    let mut r0 = Vec::new();
    let mut rs = Vec::new();
    let sigma = prior_sigma(&m.rig, d, pre);
    let prior_cost = |x: &[f64; NX]| free.iter().map(|&s| ((x[s] - x0g[s]) / sigma[s]).powi(2)).sum::<f64>();
    let mut x = x0g;
    simulate(m, d, k0, setup, &x, pre.uc.as_deref(), &mut traj);
    residuals_into(m, d, pre, k0, setup, &traj, &mut r0);
    let n = r0.len();
    let mut cost = r0.iter().map(|r| r * r).sum::<f64>();
    if let Some(xs) = start {
        // From the earlier refined state where it fits better than the measured one.
        simulate(m, d, k0, setup, &xs, pre.uc.as_deref(), &mut traj);
        residuals_into(m, d, pre, k0, setup, &traj, &mut rs);
        let cs = rs.iter().map(|r| r * r).sum::<f64>();
        if cs + prior_cost(&xs) < cost {
            x = xs;
            cost = cs;
            std::mem::swap(&mut r0, &mut rs);
        }
    }
    let mut last_sens = None;
    let mut h_last = None;
    let iterations = if start.is_some() { GN_MAX_WARM } else { GN_MAX };
    let mut next: Option<nalgebra::DMatrix<f64>> = None;
    for it in 0..iterations {
        let sens = match next.take() {
            Some(s) => s,
            None => sensitivity(m, d, k0, setup, &x, &free, &r0, pre, &mut traj),
        };
        // Minimize |r0 + S δ|² + Σ ((x + δ − x0g)/σ)².
        let mut h = sens.tr_mul(&sens);
        let mut g = sens.tr_mul(&nalgebra::DVector::from_column_slice(&r0));
        for (col, &s) in free.iter().enumerate() {
            let w = 1.0 / (sigma[s] * sigma[s]);
            h[(col, col)] += w;
            g[col] += w * (x[s] - x0g[s]);
        }
        let Some(chol) = h.cholesky() else { break };
        let delta = -chol.solve(&g);
        h_last = Some(chol);
        let mut xn = x;
        for (col, &s) in free.iter().enumerate() {
            xn[s] += delta[col];
        }
        simulate(m, d, k0, setup, &xn, pre.uc.as_deref(), &mut traj);
        residuals_into(m, d, pre, k0, setup, &traj, &mut rs);
        let cn = rs.iter().map(|r| r * r).sum::<f64>();
        if !(cn + prior_cost(&xn) < cost + prior_cost(&x)) {
            last_sens = Some(sens);
            break;
        }
        let gain = (cost - cn) / cost.max(1e-300);
        x = xn;
        if gain < GN_GAIN_MIN {
            // Converged: the step taken was small, and its sensitivities stand for those at
            // the new state (they differ to first order in the step; the frozen correction
            // to second order).
            std::mem::swap(&mut r0, &mut rs);
            last_sens = Some(sens);
            break;
        }
        let done = it + 1 == iterations || (cn / n as f64).sqrt() < GN_AGAIN_RHO;
        // The sensitivities at the new state, the last ones updated along the step (Broyden's
        // update, exact along it; not five more predictions): for the frozen linearization
        // when done, else, from the measured state, for the next iteration (quasi-Newton;
        // from a warm start the iterations are few and each is computed).
        if done || start.is_none() {
            let updated = broyden(sens, &delta, &r0, &rs, &free);
            if done {
                last_sens = Some(updated);
            } else {
                next = Some(updated);
            }
        }
        std::mem::swap(&mut r0, &mut rs);
        cost = cn;
        if done {
            break;
        }
    }
    let prior = free.iter().map(|&s| (x[s] - x0g[s]) / sigma[s]).collect();
    let edf = effective_states(h_last.as_ref(), &free, &sigma, d);
    (WindowFit { r: r0, prior, x0: x, edf }, x0g, last_sens)
}

/// The windows of a set, refined once with a reference model: each window's refined initial
/// state and guess, and the linear solve of its Gauss–Newton step at that state. Evaluating
/// another model then costs one simulation per window ([`evaluate_frozen`]): from the
/// reference's refined state, with one Gauss–Newton correction on the reference's
/// sensitivities (the window's initial state eliminated to first order: variable projection
/// with a frozen Jacobian). Models close to the reference (the fits of a candidate's
/// parameters) are compared at a twenty-fifth of the cost of refining every window anew.
pub struct Frozen {
    pub starts: Vec<usize>,
    free: Vec<usize>,
    sigma: [f64; NX],
    windows: Vec<FrozenWindow>,
    /// The reference model's gap and Hall sensors (its reading of the measured state).
    sensor: GapSensor,
    hall: HallSensor,
    /// The reference model's track estimate (without track channels).
    track: Option<Arc<Vec<TrackState>>>,
    /// The reference model's accelerometer gain (the whitening of its sensitivities).
    accel_gain: f64,
}

#[derive(Clone)]
struct FrozenWindow {
    x0: [f64; NX],
    /// Sensitivities `S` (residuals × free entries).
    sens: nalgebra::DMatrix<f64>,
    /// Cholesky factor of `SᵀS + P` (P: the prior's weights).
    chol: Option<nalgebra::Cholesky<f64, nalgebra::Dyn>>,
    /// Its initial-state entries as parameters ([`effective_states`]).
    edf: f64,
}

impl FrozenWindow {
    /// Refine the window with `m` (from `start`, else the measured state) and keep the
    /// linearization at the refined state.
    fn refine(m: &Model, d: &Data, k0: usize, setup: &Setup, pre: &Pre, start: Option<[f64; NX]>) -> FrozenWindow {
        let (f, _, sens) = fit_window_full(m, d, k0, setup, pre, start);
        FrozenWindow::with(m, d, k0, setup, pre, f.x0, &f.r, sens)
    }

    /// From a window a prediction refined (its sensitivities when the refinement kept them).
    fn of_fit(m: &Model, d: &Data, k0: usize, setup: &Setup, pre: &Pre, f: &PredictedWindow) -> FrozenWindow {
        FrozenWindow::with(m, d, k0, setup, pre, f.x0, &f.r, f.sens.clone())
    }

    #[allow(clippy::too_many_arguments)]
    fn with(
        m: &Model,
        d: &Data,
        k0: usize,
        setup: &Setup,
        pre: &Pre,
        x0: [f64; NX],
        r: &[f64],
        sens: Option<nalgebra::DMatrix<f64>>,
    ) -> FrozenWindow {
        let free = free_states(&m.rig);
        let sigma = prior_sigma(&m.rig, d, pre);
        let sens = sens.unwrap_or_else(|| {
            let mut traj = Traj::new(setup, false);
            sensitivity(m, d, k0, setup, &x0, &free, r, pre, &mut traj)
        });
        let chol = normal_factor(&sens, &free, &sigma);
        let edf = effective_states(chol.as_ref(), &free, &sigma, d);
        FrozenWindow { x0, sens, chol, edf }
    }
}

impl Frozen {
    /// Refine every window of `starts` with `m` (as [`evaluate`] does) and keep what the
    /// linearized evaluation needs.
    pub fn new(m: &Model, d: &Data, starts: &[usize], setup: &Setup) -> Frozen {
        let pre = prepare(m, d, setup);
        let windows = starts.par_iter().map(|&k0| FrozenWindow::refine(m, d, k0, setup, &pre, None)).collect();
        Frozen::of(m, d, &pre, starts.to_vec(), windows)
    }

    fn of(m: &Model, d: &Data, pre: &Pre, starts: Vec<usize>, windows: Vec<FrozenWindow>) -> Frozen {
        Frozen {
            starts,
            free: free_states(&m.rig),
            sigma: prior_sigma(&m.rig, d, pre),
            windows,
            sensor: m.sensor,
            hall: m.hall,
            track: pre.track.clone(),
            accel_gain: m.accel.gain,
        }
    }

    /// The same windows refined anew with `m`, each from its refined state here (moved by the
    /// difference of the two models' sensor readings of the measured state): a model near
    /// this one needs one or two Gauss–Newton iterations per window instead of up to
    /// [`GN_MAX`] from the measured state.
    pub fn warm(&self, m: &Model, d: &Data, setup: &Setup) -> Frozen {
        let pre = prepare(m, d, setup);
        let windows = self
            .starts
            .par_iter()
            .zip(&self.windows)
            .map(|(&k0, w)| FrozenWindow::refine(m, d, k0, setup, &pre, Some(self.moved_start(m, d, k0, w.x0, &pre))))
            .collect();
        Frozen::of(m, d, &pre, self.starts.clone(), windows)
    }

    /// A window's refined state `x0` here, moved for `m`: by the difference of the two
    /// models' measured initial states, which differ where the sensors read the data
    /// differently and, without track channels, by the difference of their track estimates
    /// (zero for the same sensors and track).
    fn moved_start(&self, m: &Model, d: &Data, k0: usize, x0: [f64; NX], pre: &Pre) -> [f64; NX] {
        let mut x = x0;
        let sensors_differ = (m.sensor.bias, m.sensor.gain, m.hall) != (self.sensor.bias, self.sensor.gain, self.hall);
        if sensors_differ || pre.track.is_some() {
            // The reference's sensors with `m`'s delay: the delay is left to the correction.
            let reference = Model { sensor: GapSensor { delay: m.sensor.delay, ..self.sensor }, hall: self.hall, ..*m };
            let x_ref = initial_guess(&reference, d, k0, self.track.as_deref().map(Vec::as_slice));
            let x0g = initial_guess(m, d, k0, pre.track());
            for s in free_states(&m.rig) {
                x[s] += x0g[s] - x_ref[s];
            }
        }
        x
    }

    /// The windows of `starts` refined with `m`: those the prediction `p` (of the same model
    /// and noise) tiled taken from it, the others refined here.
    pub fn from_prediction(m: &Model, d: &Data, starts: &[usize], setup: &Setup, p: &Prediction) -> Frozen {
        let pre = prepare(m, d, setup);
        let windows = starts
            .par_iter()
            .map(|&k0| match p.starts.binary_search(&k0) {
                Ok(i) => FrozenWindow::of_fit(m, d, k0, setup, &pre, &p.fits[i]),
                Err(_) => FrozenWindow::refine(m, d, k0, setup, &pre, None),
            })
            .collect();
        Frozen::of(m, d, &pre, starts.to_vec(), windows)
    }

    /// Every `step`-th window (for screening many starting points).
    pub fn subset(&self, step: usize) -> Frozen {
        let step = step.max(1);
        Frozen {
            starts: self.starts.iter().copied().step_by(step).collect(),
            free: self.free.clone(),
            sigma: self.sigma,
            windows: self.windows.iter().step_by(step).cloned().collect(),
            sensor: self.sensor,
            hall: self.hall,
            track: self.track.clone(),
            accel_gain: self.accel_gain,
        }
    }

    /// Can models of `rig` be evaluated on these windows (the same initial-state entries free)?
    /// Only the rig decides: the sensors (gains, offsets, biases, delay) change the readings
    /// and the measured initial state, not which entries are refined or the residual layout
    /// (that is the channels'), and [`evaluate_frozen`] moves each window's start by the
    /// difference of the two sensors' readings of the measured state.
    pub fn fits(&self, rig: &RigParams) -> bool {
        free_states(rig) == self.free
    }
}

/// Evaluate `m` on frozen windows (see [`Frozen`]); the same bookkeeping as [`evaluate`]. The
/// measured initial state (the prior's centre; with other gap or Hall sensors than the
/// reference's, the start moved by the difference of the readings) is `m`'s own: it depends on the sensors' gains, biases and offsets and the gap
/// sensor's delay and, without track channels, on the track model.
pub fn evaluate_frozen(m: &Model, d: &Data, f: &Frozen, setup: &Setup) -> Eval {
    let pre = prepare(m, d, setup);
    // Another accelerometer gain than the reference's weighs the accelerometer's residuals
    // otherwise ([`Data::accel_factor`]): its rows of the sensitivities are whitened anew,
    // `W_m L_ref` on the reference's whitened rows (the model's factor from `prepare` where
    // its gain is not the noise model's).
    let rewhiten = if m.accel.gain == f.accel_gain {
        None
    } else {
        let lm = pre.accel_factor.clone().or_else(|| d.accel_factor(m.accel.gain));
        match (lm, d.accel_factor(f.accel_gain)) {
            (Some(lm), Some(lr)) => lm.solve_lower_triangular(&lr),
            _ => None,
        }
    };
    let ia = d.channels.iter().position(|&c| c == Channel::A);
    let fits: Vec<WindowFit> = f
        .starts
        .par_iter()
        .zip(&f.windows)
        .map_init(
            || Traj::new(setup, false),
            |traj, (&k0, w)| {
                let x0g = initial_guess(m, d, k0, pre.track());
                let mut r = Vec::with_capacity(setup.points() * d.channels.len());
                // A model whose gap sensor (bias, gain) or Hall sensor reads the data differently
                // starts from the reference's refined state moved by the difference of the two
                // readings of the measured state (zero for the same sensors). The delay is left to
                // the correction: shifting the start by the delayed reading's τ·rate as well moved
                // a fitted delay 25 % off on a generated record (0.51 ms for 0.68 ms, 0.64 without).
                let mut x = f.moved_start(m, d, k0, w.x0, &pre);
                simulate(m, d, k0, setup, &x, pre.uc.as_deref(), traj);
                residuals_into(m, d, &pre, k0, setup, traj, &mut r);
                let resens = match (&rewhiten, ia) {
                    (Some(t), Some(ci)) => Some(rewhiten_rows(&w.sens, t, ci, d.channels.len(), &f.free, &f.sigma)),
                    _ => None,
                };
                let (sens, chol) = match &resens {
                    Some((s, c)) => (s, c.as_ref()),
                    None => (&w.sens, w.chol.as_ref()),
                };
                if let Some(chol) = chol {
                    let mut g = sens.tr_mul(&nalgebra::DVector::from_column_slice(&r));
                    for (col, &s) in f.free.iter().enumerate() {
                        g[col] += (x[s] - x0g[s]) / (f.sigma[s] * f.sigma[s]);
                    }
                    let delta = -chol.solve(&g);
                    let dr = sens * &delta;
                    for (ri, di) in r.iter_mut().zip(dr.iter()) {
                        *ri += di;
                    }
                    for (col, &s) in f.free.iter().enumerate() {
                        x[s] += delta[col];
                    }
                }
                let prior = f.free.iter().map(|&s| (x[s] - x0g[s]) / f.sigma[s]).collect();
                WindowFit { r, prior, x0: x, edf: w.edf }
            },
        )
        .collect();
    Eval::of(&fits, &d.channels)
}

/// Sensitivities whose rows of channel `ci` (of `nch`, interleaved point by point) are
/// transformed by `t` (points × points), and the Cholesky factor of `SᵀS + P` anew.
fn rewhiten_rows(
    sens: &nalgebra::DMatrix<f64>,
    t: &nalgebra::DMatrix<f64>,
    ci: usize,
    nch: usize,
    free: &[usize],
    sigma: &[f64; NX],
) -> (nalgebra::DMatrix<f64>, Option<nalgebra::Cholesky<f64, nalgebra::Dyn>>) {
    let np = t.nrows();
    let mut s = sens.clone();
    for col in 0..s.ncols() {
        for p in 0..np {
            let v: f64 = (0..=p).map(|q| t[(p, q)] * sens[(q * nch + ci, col)]).sum();
            s[(p * nch + ci, col)] = v;
        }
    }
    let chol = normal_factor(&s, free, sigma);
    (s, chol)
}

/// The Cholesky factor of a window's Gauss–Newton matrix `SᵀS + P` (`P`: the prior's weights
/// on the free initial-state entries).
fn normal_factor(sens: &nalgebra::DMatrix<f64>, free: &[usize], sigma: &[f64; NX]) -> Option<nalgebra::Cholesky<f64, nalgebra::Dyn>> {
    let mut h = sens.tr_mul(sens);
    for (col, &k) in free.iter().enumerate() {
        h[(col, col)] += 1.0 / (sigma[k] * sigma[k]);
    }
    h.cholesky()
}

/// Residuals of a set of windows (the fitting objective and its bookkeeping).
#[derive(Default)]
pub struct Eval {
    /// Every window's data residuals then its prior terms (the least-squares vector).
    pub vector: Vec<f64>,
    /// Sum of squares and count of the data residuals per channel (index by [`Channel`]).
    pub ss: [f64; 6],
    pub count: [usize; 6],
    /// Normalized RMS of each window's data residuals.
    pub window_rho: Vec<f64>,
    pub n_data: usize,
    /// Initial-state entries refined over all windows (nuisance parameters, for the BIC; tied
    /// track states count in part, [`effective_states`]).
    pub n_states: f64,
}

impl Eval {
    /// Normalized RMS over all data residuals (1 = the noise).
    pub fn rho(&self) -> f64 {
        (self.ss.iter().sum::<f64>() / self.n_data.max(1) as f64).sqrt()
    }
    pub fn rho_channel(&self, c: Channel) -> f64 {
        (self.ss[c.index()] / self.count[c.index()].max(1) as f64).sqrt()
    }
    /// Sum of squares of the whole least-squares vector.
    pub fn cost(&self) -> f64 {
        self.vector.iter().map(|r| r * r).sum()
    }
}

fn needs_track_estimate(d: &Data) -> bool {
    d.rec.z_track.is_none()
}

/// What a model's windows share, computed once per evaluation over the whole record: the
/// track estimate (without track channels) and the coil voltage (with an amplifier lag).
struct Pre {
    track: Option<Arc<Vec<TrackState>>>,
    /// [`track_estimate_spread`] where the windows are tied to the track estimate, else 0.
    track_spread: f64,
    uc: Option<Vec<f64>>,
    /// The accelerometer's residual covariance factor for this model's gain where it differs
    /// from the noise model's ([`Data::accel_factor`]), and its whitening.
    accel_factor: Option<nalgebra::DMatrix<f64>>,
    accel_whiten: Option<Vec<f64>>,
}

fn prepare(m: &Model, d: &Data, setup: &Setup) -> Pre {
    let track = needs_track_estimate(d).then(|| Arc::new(track_estimate(m, d)));
    let track_spread = match &track {
        Some(_) if track_tied(d) => track_estimate_spread(m, d),
        _ => 0.0,
    };
    let accel_factor = if m.accel.gain == d.walk_gain { None } else { d.accel_factor(m.accel.gain) };
    let accel_whiten = accel_factor.as_ref().and_then(noise::inverse_row_major);
    Pre { track, track_spread, uc: coil_voltage(m, d.rec, setup.u_linear), accel_factor, accel_whiten }
}

impl Pre {
    fn track(&self) -> Option<&[TrackState]> {
        self.track.as_deref().map(Vec::as_slice)
    }
}

/// Evaluate the model over windows starting at `starts`.
pub fn evaluate(m: &Model, d: &Data, starts: &[usize], setup: &Setup) -> Eval {
    let pre = prepare(m, d, setup);
    let fits: Vec<WindowFit> = starts.par_iter().map(|&k0| fit_window_full(m, d, k0, setup, &pre, None).0).collect();
    Eval::of(&fits, &d.channels)
}

impl Eval {
    /// The bookkeeping of these windows' fits.
    fn of(fits: &[WindowFit], channels: &[Channel]) -> Eval {
        let mut e = Eval { window_rho: Vec::with_capacity(fits.len()), ..Eval::default() };
        e.vector.reserve(fits.iter().map(|f| f.r.len() + f.prior.len()).sum());
        for f in fits {
            e.add_window(f, channels);
        }
        e
    }

    /// Accumulate one window's residuals (per channel, interleaved as `channels`) and prior terms.
    fn add_window(&mut self, f: &WindowFit, channels: &[Channel]) {
        let nch = channels.len();
        let mut s = 0.0;
        for (i, r) in f.r.iter().enumerate() {
            let c = channels[i % nch];
            self.ss[c.index()] += r * r;
            self.count[c.index()] += 1;
            s += r * r;
        }
        self.n_data += f.r.len();
        self.n_states += f.edf;
        self.window_rho.push((s / f.r.len().max(1) as f64).sqrt());
        self.vector.extend_from_slice(&f.r);
        self.vector.extend_from_slice(&f.prior);
    }
}

/// Predictions at every sample of tiled windows (for NRMSE, plots and localization).
pub struct Prediction {
    /// Per channel (index by [`Channel`]): predicted value at each sample, NaN where no
    /// window covers it.
    pub y: [Vec<f64>; 6],
    pub starts: Vec<usize>,
    /// Each window's refinement (for [`Frozen::from_prediction`]).
    pub fits: Vec<PredictedWindow>,
    pub eval: Eval,
    /// The model's accelerometer gain (for a noise model from these residuals).
    pub accel_gain: f64,
}

/// A window of a prediction: its refined initial state, residuals there and, when the
/// refinement computed them at that state, the sensitivities.
pub struct PredictedWindow {
    x0: [f64; NX],
    r: Vec<f64>,
    sens: Option<nalgebra::DMatrix<f64>>,
}

/// Tile `[from, to)` with windows and predict every sample.
pub fn predict(m: &Model, d: &Data, from: usize, to: usize, setup: &Setup) -> Prediction {
    predict_with(m, d, from, to, setup, 1, None)
}

/// [`predict`] on every `step`-th window of the tiling only (a sample of the record: for
/// the noise model).
pub fn predict_every(m: &Model, d: &Data, from: usize, to: usize, setup: &Setup, step: usize) -> Prediction {
    predict_with(m, d, from, to, setup, step, None)
}

/// [`predict`] with each window refined from its refined state in `earlier`, a prediction of
/// the same model with another noise model (where it has the window): the optimum moves
/// little with the weights, and [`GN_MAX_WARM`] iterations suffice.
pub fn predict_from(m: &Model, d: &Data, from: usize, to: usize, setup: &Setup, earlier: &Prediction) -> Prediction {
    predict_with(m, d, from, to, setup, 1, Some(earlier))
}

/// [`predict`] on `[0, cut)` and on `[cut, len)` apart (each part tiled with its own windows,
/// none across `cut`: the fitting and the held-out part), in one prediction — the predicted
/// channels allocated once, not twice over the record and then joined (a 60 s record at 10 kHz
/// held 29 MB more at the peak that way); each window refined from `earlier`'s state where it
/// has the window.
pub fn predict_parts(m: &Model, d: &Data, cut: usize, setup: &Setup, earlier: Option<&Prediction>) -> Prediction {
    let mut starts = d.windows(0, cut, setup.len);
    starts.extend(d.windows(cut, d.rec.len(), setup.len));
    predict_starts(m, d, starts, setup, earlier)
}

fn predict_with(m: &Model, d: &Data, from: usize, to: usize, setup: &Setup, step: usize, earlier: Option<&Prediction>) -> Prediction {
    let starts: Vec<usize> = d.windows(from, to, setup.len).into_iter().step_by(step.max(1)).collect();
    predict_starts(m, d, starts, setup, earlier)
}

/// The windows at `starts` predicted (in that order).
fn predict_starts(m: &Model, d: &Data, starts: Vec<usize>, setup: &Setup, earlier: Option<&Prediction>) -> Prediction {
    let pre = prepare(m, d, setup);
    let n = d.rec.len();
    let per: Vec<((WindowFit, Option<nalgebra::DMatrix<f64>>), Vec<[f64; 6]>)> = starts
        .par_iter()
        .map(|&k0| {
            let start = earlier.and_then(|p| p.starts.binary_search(&k0).ok().map(|i| p.fits[i].x0));
            let (f, _, sens) = fit_window_full(m, d, k0, setup, &pre, start);
            let mut t = Traj::new(setup, true);
            simulate(m, d, k0, setup, &f.x0, pre.uc.as_deref(), &mut t);
            let mut ys = Vec::with_capacity(setup.len);
            for j in 0..setup.len {
                let mut row = [f64::NAN; 6];
                if t.ok && j < t.y.len() {
                    for c in ALL_CHANNELS {
                        row[c.index()] = output(m, &t, c, j, d.rec.dt);
                    }
                }
                ys.push(row);
            }
            ((f, sens), ys)
        })
        .collect();
    let mut y: [Vec<f64>; 6] = std::array::from_fn(|_| vec![f64::NAN; n]);
    let mut e = Eval::default();
    let mut fits = Vec::with_capacity(per.len());
    for (&k0, ((f, sens), ys)) in starts.iter().zip(per) {
        for (j, row) in ys.iter().enumerate() {
            for c in 0..6 {
                y[c][k0 + j] = row[c];
            }
        }
        e.add_window(&f, &d.channels);
        fits.push(PredictedWindow { x0: f.x0, r: f.r, sens });
    }
    Prediction { y, starts, fits, eval: e, accel_gain: m.accel.gain }
}

impl Prediction {
    /// Let go of each window's residuals and sensitivities (kept: its refined initial state):
    /// what the frozen windows are made from, not needed once they are (a 600 s record at 10
    /// kHz holds some hundreds of MB of them per prediction).
    pub fn shed(&mut self) {
        for f in &mut self.fits {
            f.r = Vec::new();
            f.sens = None;
        }
    }
    /// NRMSE of channel `c` over samples `[from, to)` where predicted:
    /// `RMS(prediction − measurement) / std(measurement)`.
    pub fn nrmse_channel(&self, d: &Data, c: Channel, from: usize, to: usize) -> f64 {
        let y = &self.y[c.index()];
        let m = d.meas(c);
        let (mut n, mut se, mut s1, mut s2) = (0usize, 0.0, 0.0, 0.0);
        for k in from..to {
            if y[k].is_finite() {
                n += 1;
                se += (y[k] - m[k]).powi(2);
                s1 += m[k];
                s2 += m[k] * m[k];
            }
        }
        if n == 0 {
            return f64::NAN;
        }
        let nf = n as f64;
        let var = (s2 / nf - (s1 / nf).powi(2)).max(0.0);
        (se / nf).sqrt() / var.sqrt().max(1e-300)
    }

    /// NRMSE averaged over the channels present.
    pub fn nrmse(&self, d: &Data, from: usize, to: usize) -> f64 {
        let v: Vec<f64> = d.channels.iter().map(|&c| self.nrmse_channel(d, c, from, to)).collect();
        v.iter().sum::<f64>() / v.len() as f64
    }

    /// Residual (prediction − measurement) of channel c at sample k (NaN where not predicted).
    #[inline]
    pub fn residual(&self, d: &Data, c: Channel, k: usize) -> f64 {
        self.y[c.index()][k] - d.meas(c)[k]
    }

    /// Residuals of channel c over the whole record in units of its noise σ (NaN where not
    /// predicted).
    pub fn normalized(&self, d: &Data, c: Channel) -> Vec<f64> {
        let s = d.sigma(c);
        (0..d.rec.len()).map(|k| self.residual(d, c, k) / s).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::diagnose::model::PlantParams;

    /// The walk of a channel's residuals is told in the prediction (the model's input carries
    /// an error the plant did not see) from in the measurement (the plant saw content the
    /// input lacks): on a rough signal `x` (AR(1)), a walk `e` restarted at each window and white
    /// measurement noise `n`, `ŷ = x + e, y = x + n` gives about 1 and `ŷ = x, y = x + e + n`
    /// about 0.
    #[test]
    fn a_walk_in_the_prediction_is_told_from_one_in_the_measurement() {
        use crate::diagnose::rng::Rng;
        let (n, dt) = (20_000, 1e-3);
        let mut rec = steady(n);
        rec.dt = dt;
        rec.time = (0..n).map(|k| k as f64 * dt).collect();
        let noise = ChannelNoise { sigma: 0.5, a: 0.0, q: 0.25 / dt };
        let setup = Setup::for_dt(dt);
        let mut rng = Rng::new(5);
        let mut x = vec![0.0; n];
        for k in 1..n {
            x[k] = 0.5 * x[k - 1] + rng.normal() + 3.0 * (2.0 * std::f64::consts::PI * 3.0 * k as f64 * dt).sin();
        }
        let mut e = vec![0.0; n];
        for k in 0..n {
            e[k] = if k % setup.len == 0 { 0.0 } else { e[k - 1] + (noise.q * dt).sqrt() * rng.normal() };
        }
        let meas_noise: Vec<f64> = (0..n).map(|_| noise.sigma * rng.normal()).collect();
        for (in_prediction, expected) in [(true, 1.0), (false, 0.0)] {
            let (pred, meas): (Vec<f64>, Vec<f64>) = (0..n)
                .map(|k| if in_prediction { (x[k] + e[k], x[k] + meas_noise[k]) } else { (x[k], x[k] + e[k] + meas_noise[k]) })
                .unzip();
            rec.b = meas;
            let mut models = [ChannelNoise::white(1.0); 6];
            models[Channel::B.index()] = noise;
            let d = Data::with_noise(&rec, setup, models);
            let mut y: [Vec<f64>; 6] = std::array::from_fn(|_| vec![f64::NAN; n]);
            y[Channel::B.index()] = pred;
            let p = Prediction { y, starts: d.windows(0, n, setup.len), fits: Vec::new(), eval: Eval::default(), accel_gain: 1.0 };
            let f = crate::diagnose::walk_in_prediction(&d, &p, Channel::B).unwrap();
            println!("walk in the prediction {in_prediction}: {f:.3}");
            assert!((f - expected).abs() < 0.1, "walk in the prediction {in_prediction}: {f:.3}");
        }
    }

    /// The flux correction's gain is the steady state of the Kalman filter's Riccati
    /// recursion for a random walk read with white noise, and its innovations are white (a
    /// gain half as large leaves them correlated): on a simulated random walk.
    #[test]
    fn flux_gain_is_the_kalman_filters_steady_state() {
        let dt = 5e-4;
        let hall = ChannelNoise { sigma: 5e-4, a: 0.0, q: 1.6e-4 };
        let k = flux_gain(&hall, dt);
        let (q, r) = (hall.q * dt, hall.sigma * hall.sigma);
        let mut p = r;
        for _ in 0..10_000 {
            let prior = p + q;
            p = prior * r / (prior + r);
        }
        let prior = p + q;
        assert!((k - prior / (prior + r)).abs() < 1e-12, "gain {k}, recursion {}", prior / (prior + r));
        assert_eq!(flux_gain(&ChannelNoise { q: 0.0, ..hall }, dt), 0.0);
        let mut rng = crate::diagnose::rng::Rng::new(5);
        let (mut walk, mut readings) = (0.0, Vec::new());
        for _ in 0..200_000 {
            walk += q.sqrt() * rng.normal();
            readings.push(walk + hall.sigma * rng.normal());
        }
        let lag1 = |gain: f64| {
            let mut x = 0.0;
            let e: Vec<f64> = readings
                .iter()
                .map(|y| {
                    let e = y - x;
                    x += gain * e;
                    e
                })
                .skip(100)
                .collect();
            e.windows(2).map(|w| w[0] * w[1]).sum::<f64>() / e.iter().map(|v| v * v).sum::<f64>()
        };
        assert!(lag1(k).abs() < 0.01, "innovations at the gain: lag-1 autocorrelation {}", lag1(k));
        assert!(lag1(0.5 * k) > 0.05, "at half the gain: {}", lag1(0.5 * k));
    }

    /// Broyden's update of the sensitivities of a linear residual `r = A x` from a wrong
    /// start `S0`: it gives the step's residual change exactly and leaves directions
    /// orthogonal to the step (in units of the difference steps) as they were.
    #[test]
    fn broyden_is_exact_along_the_step_and_unchanged_across() {
        let free = [Z_M, V_M, B];
        let a = nalgebra::DMatrix::from_fn(7, 3, |i, j| ((i * 3 + j) as f64 * 0.7).sin() / X0_STEP[free[j]]);
        let s0 = nalgebra::DMatrix::from_fn(7, 3, |i, j| a[(i, j)] * (1.0 + 0.3 * ((i + 2 * j) as f64).cos()));
        let delta = nalgebra::DVector::from_vec(vec![2e-6, -1e-4, 3e-5]);
        let r0 = vec![0.5; 7];
        let r1: Vec<f64> = (&a * &delta).iter().zip(&r0).map(|(d, r)| r + d).collect();
        let s1 = broyden(s0.clone(), &delta, &r0, &r1, &free);
        let along = &s1 * &delta;
        for i in 0..7 {
            assert!((along[i] - (r1[i] - r0[i])).abs() < 1e-12 * (r1[i] - r0[i]).abs().max(1e-9), "row {i}");
        }
        // v with Σ v_c δ_c / h_c² = 0: unchanged.
        let w: Vec<f64> = free.iter().enumerate().map(|(c, &k)| delta[c] / (X0_STEP[k] * X0_STEP[k])).collect();
        let v = nalgebra::DVector::from_vec(vec![w[1], -w[0], 0.0]);
        let (x0, x1) = (&s0 * &v, &s1 * &v);
        for i in 0..7 {
            assert!((x0[i] - x1[i]).abs() < 1e-9 * x0[i].abs().max(1.0), "row {i}: {} vs {}", x0[i], x1[i]);
        }
    }

    /// A steady record at the rig's operating point without track channels, at 10 kHz.
    fn steady(n: usize) -> Record {
        let dt = 1e-4;
        Record {
            source: "steady.csv".into(),
            dt,
            time: (0..n).map(|k| k as f64 * dt).collect(),
            gap_ref: vec![5e-3; n],
            u: vec![4.8; n],
            gap: vec![5e-3; n],
            b: vec![0.152; n],
            i: vec![1.46; n],
            f_track: None,
            a_magnet: None,
            z_track: None,
            v_track: None,
        }
    }

    /// With the flux held (`Data::hold_flux`) the model's flux is the reading at every sample,
    /// through the Hall sensor's gain and offset (its reading is then the record's), the Hall
    /// channel is not compared, and the logged voltage does not enter: the same prediction of
    /// every other channel with a voltage 40 V off.
    #[test]
    fn a_held_flux_is_the_reading_and_the_logged_voltage_does_not_enter() {
        let mut m = PlantParams::base("rig-fitted").unwrap().model().unwrap();
        m.hall = HallSensor { gain: 1.05, offset: 0.01 };
        let mut rec = steady(2000);
        rec.dt = 5e-4;
        rec.time = (0..rec.time.len()).map(|k| k as f64 * rec.dt).collect();
        // A flux swinging by 5 mT at 7 Hz around the operating point, read through the sensor.
        rec.b = rec.time.iter().map(|t| m.hall.reading(0.152 + 5e-3 * (2.0 * std::f64::consts::PI * 7.0 * t).sin())).collect();
        let setup = Setup::for_dt(rec.dt);
        let predict_held = |rec: &Record| {
            let mut d = Data::with_noise(rec, setup, [ChannelNoise::white(1.0); 6]);
            d.hold_flux();
            assert!(!d.channels.contains(&Channel::B), "the Hall channel is an input");
            predict(&m, &d, 0, rec.len(), &setup)
        };
        let p = predict_held(&rec);
        let mut compared = 0;
        for (k, (&y, &b)) in p.y[Channel::B.index()].iter().zip(&rec.b).enumerate() {
            if y.is_finite() {
                assert!((y - b).abs() < 1e-12, "sample {k}: model reading {y} T, record {b} T");
                compared += 1;
            }
        }
        assert!(compared > rec.len() / 2, "{compared} samples predicted of {}", rec.len());
        let mut off = rec.clone();
        off.u.iter_mut().enumerate().for_each(|(k, u)| *u += if k % 2 == 0 { 40.0 } else { -40.0 });
        let q = predict_held(&off);
        for c in [Channel::Gap, Channel::I] {
            for (k, (a, b)) in p.y[c.index()].iter().zip(&q.y[c.index()]).enumerate() {
                assert!(a == b || (a.is_nan() && b.is_nan()), "{c:?} at sample {k}: {a} with the logged voltage, {b} with it 40 V off");
            }
        }
    }

    /// The track estimate's spread is the stationary σ of a one-mode oscillator driven by the
    /// force error of the flux noise: `σ_w² = S₀ / (4 ζ ω³ m²)` for a white force of two-sided
    /// density `S₀ = σ_F² Δt` (σ_F = ∂F/∂B σ_B, the sample held), and for an AR(1) flux noise
    /// of coefficient `a` the density near the mode times `(1 + a) / (1 − a)` (its value at low
    /// frequency; the mode at 14 Hz is far below the corner).
    #[test]
    fn track_estimate_spread_is_the_oscillators_variance() {
        let m = PlantParams::base("rig-fitted").unwrap().model().unwrap();
        let Track::OneMode { modal_mass, omega, zeta } = m.rig.track else { panic!("rig-fitted has a one-mode track") };
        let rec = steady(1000);
        let setup = Setup::for_dt(rec.dt);
        let (sb, sg) = (5e-4, 1e-9);
        let at = |a: f64| {
            let mut noise = [ChannelNoise::white(1.0); 6];
            noise[Channel::B.index()] = ChannelNoise { sigma: sb, a, q: 0.0 };
            noise[Channel::Gap.index()] = ChannelNoise { sigma: sg, a: 0.0, q: 0.0 };
            let d = Data::with_noise(&rec, setup, noise);
            assert!(track_tied(&d), "a 10 kHz record without track channels is tied");
            (track_estimate_spread(&m, &d), d.sigma(Channel::Gap))
        };
        let (b, g) = (0.152, 5e-3);
        let f_b = (m.rig.force.force(b + 1e-6, g) - m.rig.force.force(b - 1e-6, g)) / 2e-6;
        let f_g = (m.rig.force.force(b, g + 1e-9) - m.rig.force.force(b, g - 1e-9)) / 2e-9;
        let (white, sg_floor) = at(0.0);
        let s0 = ((f_b * sb).powi(2) + (f_g * sg_floor).powi(2)) * rec.dt;
        let expected = (s0 / (4.0 * zeta * omega.powi(3) * modal_mass * modal_mass)).sqrt();
        assert!((white / expected - 1.0).abs() < 0.02, "white: spread {white:e} m, oscillator {expected:e} m");
        // Low-passed at 300 Hz (first order at 10 kHz).
        let a = (-2.0 * std::f64::consts::PI * 300.0 * rec.dt).exp();
        let (coloured, _) = at(a);
        let gain = ((1.0 + a) / (1.0 - a)).sqrt();
        let share = (f_b * sb).powi(2) / ((f_b * sb).powi(2) + (f_g * sg_floor).powi(2));
        let expected = white * (share * gain * gain + (1.0 - share)).sqrt();
        assert!((coloured / expected - 1.0).abs() < 0.03, "coloured: spread {coloured:e} m, expected {expected:e} m");
    }
}
