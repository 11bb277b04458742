//! `LevitationController.fmu`: the seed-000 controller sampled at `Ts` with zero-order hold.
//!
//! At each sample instant `k Ts` inside a communication step the controller reads the inputs
//! the master set at the start of the step (delayed by `T_delay`, rounded to samples), updates
//! its observer, evaluates the law and the flux loop and holds the voltage until the next
//! sample. Outputs depend on the controller's state only (no direct feedthrough), so Jacobi
//! and Gauss–Seidel masters need no algebraic loop; with a communication step of `Ts` a Jacobi
//! master adds one sample of computation delay, as a DSP does.
//!
//! With `t_on > 0` levitation is switched on at the first sample at or after `t_on` (time
//! since the first communication point): before it the controller outputs `u = 0` and
//! ignores its inputs, then starts its observer from the measurement it takes. A master that
//! sends zeros on its first step (fmpy.ssp's `simulate_ssp` does) then gets the same result
//! as one that exchanges initial values, provided the plant is not levitating at the start.

use crate::control::feedback_linearization::{z_rigid, Gains, TrackConstants, TrackLaw};
use crate::control::moving_load::{self, Spans, TrackAtMagnet};
use crate::control::observer::{self, Observer};
use crate::control::{flux_loop, pd};
use fmi2_export::{Logger, Model, StepError};
use crate::physics::force::{ForceLaw, InverseLaw};
use crate::physics::track;
use crate::physics::G;
use serde::{Deserialize, Serialize};

// The generated interface: `iface` (GUID, value references `vr`, the variable struct
// `Vars`), the table and its modelDescription.xml.
crate::interface_table!(LevitationController);

/// Largest number of controller samples one communication step may hold (the plant's
/// substep limit has the same purpose): an enormous step is refused at once.
pub const MAX_SAMPLES_PER_STEP: u64 = 20_000_000;

/// What the controller measures at one sample.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Measurement {
    pub gap: f64,
    pub b: f64,
    pub a_magnet: f64,
    pub gap_ref: f64,
    pub z_track: f64,
    pub v_track: f64,
    /// The measured gap's rate: its change since the previous communication point over the
    /// time between them (one sample period with `h = Ts`; 0 on the first step). The inputs
    /// change only at communication points, so a difference over one sample would be twice
    /// the rate and then zero with `h = 2 Ts`.
    pub gap_rate: f64,
}

/// Which track states the law gets on an elastic track without track sensors (parameter
/// `observer`). Both run the five-state observer of the one-mode track model (seed 000
/// section 4.3 with a bias state); they differ in what the law takes from it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
enum TrackEstimate {
    /// The observer's track states, poles at `−omega_obs`: the one-mode model shapes the
    /// estimate at every frequency.
    Model,
    /// Kinematics: the observer (poles at `−omega_anchor`, below the track's first mode) for
    /// the magnet's absolute motion, then `w = z_m − δ`, `w' = v_m − δ'` by the definition of
    /// the gap: above `omega_anchor` every mode of the real track is in it (docs/bridges.md).
    Kinematic,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
enum Law {
    FeedbackLinearization,
    Pd,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
struct Config {
    law: Law,
    force: ForceLaw,
    /// `None`: rigid-track law (dynamic extension), or the moving load.
    track: Option<TrackConstants>,
    /// `track_model = 3`: the row of spans under the moving magnet (its law, ML6).
    moving: Option<Spans>,
    /// The same, compiled for the sample path (eq 40, 41, erratum 5).
    track_law: Option<TrackLaw>,
    /// Eq (47) with its constant computed once.
    inverse: InverseLaw,
    /// `2 R/(μ0 N)` of eq (51) [V/(T m)].
    resistive_gain: f64,
    zeta: f64,
    measured_track: bool,
    estimate: TrackEstimate,
    m1: f64,
    ts: f64,
    delay_samples: usize,
    u_max: f64,
    f_max: f64,
    omega_obs: f64,
    gap_land: f64,
    /// Samples before this index are skipped (levitation off, `t_on`).
    first_sample: u64,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct LevitationController {
    cfg: Option<Config>,
    run: Run,
}

/// What the controller changes while it runs (the configuration stays fixed after
/// initialization, so the sample path borrows it).
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
struct Run {
    obs: Option<Observer>,
    /// Rigid-track dynamic extension: force command and its rate.
    f_c: f64,
    f_c_dot: f64,
    /// Ring buffer of measurements for the loop delay.
    delay: Vec<Measurement>,
    /// Measurements pushed into the delay line (samples taken while on).
    delay_pushed: u64,
    samples_taken: u64,
    /// Time of sample 0 (the first communication point).
    t0: Option<f64>,
    /// The measured gap at the previous communication point and the step that followed it
    /// (the gap rate).
    gap_prev: Option<(f64, f64)>,
    /// `track_model = 3`: the model of the span under the magnet.
    girder: Option<moving_load::Girder>,
}

impl LevitationController {
    fn config(v: &Vars) -> Result<Config, String> {
        let force = ForceLaw::from_code(v.force_model, v.S, v.k_eq16, v.k_eq19, v.k1, v.k2)?;
        let track = match v.track_model {
            0 => None,
            1 | 2 => {
                if !(v.m2 > 0.0 && v.k_t > 0.0 && v.phi1 != 0.0) {
                    return Err(format!("elastic-track law needs m2 > 0, k_t > 0, phi1 != 0 (got {}, {}, {})", v.m2, v.k_t, v.phi1));
                }
                Some(TrackConstants { m1: v.m1, modal_mass: track::modal_mass(v.m2, v.phi1), omega: (v.k_t / v.m2).sqrt() })
            }
            3 => None,
            c => return Err(format!("track_model = {c}: expected 0, 1, 2 or 3")),
        };
        let moving = match v.track_model {
            3 => Some(Spans::new(v.L, v.n_spans, v.x0, v.V, v.m2, v.k_t, v.zeta_t, v.a_support)?),
            _ => None,
        };
        let law = match v.mode {
            0 => Law::FeedbackLinearization,
            1 => Law::Pd,
            m => return Err(format!("mode = {m}: expected 0 (feedback linearization) or 1 (PD)")),
        };
        let estimate = match v.observer {
            0 => TrackEstimate::Model,
            1 => TrackEstimate::Kinematic,
            o => return Err(format!("observer = {o}: expected 0 (model-based) or 1 (kinematic)")),
        };
        if !(v.m1 > 0.0 && v.N > 0.0 && v.S > 0.0) {
            return Err("need m1 > 0, N > 0, S > 0".into());
        }
        let gains = Gains { a1: v.a1, a2: v.a2, a3: v.a3, a4: v.a4 };
        if law == Law::FeedbackLinearization && !gains.hurwitz() {
            return Err(format!(
                "gains a1..a4 = {}, {}, {}, {} fail the Routh conditions (all > 0, a4 a3 > a2, a4 a3 a2 > a2^2 + a4^2 a1): the loop would be unstable",
                v.a1, v.a2, v.a3, v.a4
            ));
        }
        let delay_samples = (v.T_delay / v.Ts).round() as usize;
        // First sample at or after t_on (a sample within 1e-9 Ts of t_on counts as at it).
        let first_sample = (v.t_on / v.Ts - 1e-9).ceil().max(0.0);
        if first_sample > 1e15 {
            return Err(format!("t_on = {} s is more than 1e15 samples of Ts = {} s", v.t_on, v.Ts));
        }
        let first_sample = first_sample as u64;
        Ok(Config {
            law,
            force,
            track,
            moving,
            track_law: track.map(|t| t.compile()),
            inverse: force.inverse(),
            resistive_gain: flux_loop::resistive_gain(v.R, v.N),
            zeta: v.zeta_t,
            measured_track: v.track_states == 1,
            estimate,
            m1: v.m1,
            ts: v.Ts,
            delay_samples,
            u_max: v.u_max,
            f_max: v.F_max,
            // The kinematic estimate's observer only anchors the magnet's absolute motion.
            omega_obs: if track.is_some() && v.track_states == 0 && estimate == TrackEstimate::Kinematic { v.omega_anchor } else { v.omega_obs },
            gap_land: v.gap_land,
            first_sample,
        })
    }

    fn measure(v: &Vars) -> Measurement {
        Measurement { gap: v.gap, b: v.B, a_magnet: v.a_magnet, gap_ref: v.gap_ref, z_track: v.z_track, v_track: v.v_track, gap_rate: 0.0 }
    }

    fn make_observer(cfg: &Config) -> Result<Observer, String> {
        match (cfg.track, cfg.measured_track) {
            (Some(t), false) => Observer::magnet_and_track(cfg.omega_obs, t.modal_mass, t.omega, cfg.zeta),
            _ => Ok(Observer::magnet(cfg.omega_obs)),
        }
    }

    /// Measurement of the observer: the gap (elastic model) or the magnet position.
    fn observer_output(cfg: &Config, m: &Measurement) -> f64 {
        match (cfg.track, cfg.measured_track) {
            (Some(_), false) => m.gap,
            (Some(_), true) => m.gap + m.z_track,
            (None, _) => m.gap,
        }
    }

    /// Track displacement and velocity the law uses.
    fn track_states(cfg: &Config, obs: &Observer, m: &Measurement) -> (f64, f64) {
        match (cfg.track, cfg.measured_track) {
            (Some(_), false) if cfg.estimate == TrackEstimate::Kinematic => {
                track::kinematic_states(obs.x[observer::Z_M], obs.x[observer::V_M], m.gap, m.gap_rate)
            }
            (Some(_), false) => (obs.x[observer::W], obs.x[observer::W_DOT]),
            (Some(_), true) => (m.z_track, m.v_track),
            (None, _) => (0.0, 0.0),
        }
    }

    /// The load the magnet puts on the track, as the observer's track model sees it: the
    /// estimated magnetic force F̂ while the magnet levitates; on the landing skids (measured
    /// gap within 10 um of `gap_land`) at least the magnet's weight, because the skids carry
    /// what the field does not. Without this a lift from the skids starts the observer's
    /// track 3.6 mm off on the rig (F̂ = 0 there) and lets it fly up while the flux builds.
    fn track_load(cfg: &Config, m: &Measurement, f_hat: f64) -> f64 {
        if m.gap >= cfg.gap_land - 1e-5 {
            f_hat.max(cfg.m1 * G)
        } else {
            f_hat
        }
    }

    /// Outputs while levitation is off (before `t_on`).
    fn write_off(v: &mut Vars) {
        v.u = 0.0;
        v.B_des = 0.0;
        v.F_des = 0.0;
        v.z_track_est = 0.0;
        v.v_track_est = 0.0;
        v.gap_rate_est = 0.0;
        v.a_bias_est = 0.0;
    }
}

impl Run {
    /// Start the observer and the force integrator from a first measurement.
    fn start(&mut self, cfg: &Config, m: &Measurement, t: f64) -> Result<(), String> {
        let mut obs = LevitationController::make_observer(cfg)?;
        let f_hat = cfg.force.force(m.b, m.gap.max(1e-6));
        let load = LevitationController::track_load(cfg, m, f_hat);
        self.girder = cfg.moving.map(|s| moving_load::Girder::new(s, cfg.ts, t, load));
        let w = match (cfg.track, cfg.measured_track, self.girder.as_mut()) {
            (_, _, Some(g)) => g.track(t, load).w,
            (Some(t), false, _) => load / (t.modal_mass * t.omega * t.omega),
            (Some(_), true, _) => m.z_track,
            (None, _, _) => 0.0,
        };
        obs.x = [m.gap + w, 0.0, w, if cfg.measured_track { m.v_track } else { 0.0 }, 0.0];
        self.obs = Some(obs);
        self.f_c = f_hat;
        self.f_c_dot = 0.0;
        Ok(())
    }

    /// One controller sample on the measurement taken at `t` [s since the first communication
    /// point]: observer update, law, flux loop. Writes the outputs.
    fn sample(&mut self, cfg: &Config, m: &Measurement, t: f64, v: &mut Vars) {
        let obs = self.obs.as_mut().expect("started");
        let gap = m.gap.max(1e-6);
        let f_hat = cfg.force.force(m.b, gap);
        let load = LevitationController::track_load(cfg, m, f_hat);
        // The moving load: the track under the magnet from the model (ML1-ML5), for the
        // observer as measured track states are and for the law.
        let moving: Option<TrackAtMagnet> = self.girder.as_mut().map(|g| g.track(t, load));
        let y = match moving {
            Some(tr) => m.gap + tr.w,
            None => LevitationController::observer_output(cfg, m),
        };
        obs.update(y, [m.a_magnet, load], cfg.ts);
        let (x3, x4) = match moving {
            Some(tr) => (tr.w, tr.w_dot),
            None => LevitationController::track_states(cfg, obs, m),
        };
        let x1 = obs.x[observer::Z_M];
        let x2 = obs.x[observer::V_M];
        let gap_rate = x2 - x4;
        let f_des = match cfg.law {
            Law::Pd => pd::force(cfg.m1, v.kp, v.kd, m.gap, gap_rate, m.gap_ref),
            Law::FeedbackLinearization => {
                let gains = Gains { a1: v.a1, a2: v.a2, a3: v.a3, a4: v.a4 };
                match cfg.track_law {
                    _ if moving.is_some() => moving_load::force(cfg.m1, v.kp, v.kd, m.gap, gap_rate, m.gap_ref, moving.as_ref().unwrap()),
                    Some(t) => {
                        let z = t.z(&[x1, x2, x3, x4]);
                        t.force(x3, gains.v(&z, t.z1_ref(m.gap_ref)))
                    }
                    None => {
                        // Rigid track: F'' = m1 v (dynamic extension, see feedback_linearization).
                        let z = z_rigid(m.gap, gap_rate, self.f_c, self.f_c_dot, cfg.m1);
                        let vv = gains.v(&z, m.gap_ref);
                        let acc = cfg.m1 * vv;
                        self.f_c += cfg.ts * self.f_c_dot + 0.5 * cfg.ts * cfg.ts * acc;
                        self.f_c_dot += cfg.ts * acc;
                        // Anti-windup at the force limits.
                        if self.f_c < 0.0 {
                            self.f_c = 0.0;
                            self.f_c_dot = self.f_c_dot.max(0.0);
                        } else if self.f_c > cfg.f_max {
                            self.f_c = cfg.f_max;
                            self.f_c_dot = self.f_c_dot.min(0.0);
                        }
                        self.f_c
                    }
                }
            }
        };
        let f_des = f_des.clamp(0.0, cfg.f_max);
        let b_des = cfg.inverse.flux_for_force(f_des, gap);
        let u = flux_loop::voltage_with(b_des, m.b, gap, cfg.resistive_gain, v.a_u).clamp(-cfg.u_max, cfg.u_max);
        v.u = u;
        v.B_des = b_des;
        v.F_des = f_des;
        v.z_track_est = x3;
        v.v_track_est = x4;
        v.gap_rate_est = gap_rate;
        v.a_bias_est = obs.x[observer::BIAS];
        if let Some(g) = self.girder.as_mut() {
            g.advance(t, load);
        }
    }

    /// The sample at the next instant: off before `t_on`, else start the observer if it is
    /// not running, take the delayed measurement and run the law.
    #[inline]
    fn take_sample(&mut self, cfg: &Config, m_now: &Measurement, v: &mut Vars) -> Result<(), StepError> {
        if self.samples_taken < cfg.first_sample {
            // Off (before t_on): hold u = 0, ignore the inputs.
            LevitationController::write_off(v);
        } else {
            // The time the (delayed) measurement was taken.
            let taken = self.samples_taken.saturating_sub(cfg.delay_samples as u64).max(cfg.first_sample);
            let t = taken as f64 * cfg.ts;
            if self.obs.is_none() {
                self.start(cfg, m_now, t).map_err(StepError::Error)?;
            }
            let m = self.delayed(cfg, *m_now);
            self.sample(cfg, &m, t, v);
        }
        self.samples_taken += 1;
        Ok(())
    }

    /// Push the current measurement into the delay line and return the delayed one.
    fn delayed(&mut self, cfg: &Config, m: Measurement) -> Measurement {
        if cfg.delay_samples == 0 {
            self.delay_pushed += 1;
            return m;
        }
        let cap = cfg.delay_samples + 1;
        let k = self.delay_pushed as usize;
        self.delay_pushed += 1;
        if self.delay.len() < cap {
            self.delay.push(m);
        } else {
            self.delay[k % cap] = m;
        }
        if k < cfg.delay_samples {
            self.delay[0]
        } else {
            self.delay[(k - cfg.delay_samples) % cap]
        }
    }
}

impl Model for LevitationController {
    type Vars = Vars;
    fn new(_v: &Vars) -> Self {
        LevitationController { cfg: None, run: Run::default() }
    }

    fn initialize(&mut self, v: &mut Vars, _log: &Logger) -> Result<(), String> {
        let cfg = Self::config(v).map_err(|e| format!("LevitationController parameters: {e}"))?;
        if cfg.delay_samples > 100_000 {
            return Err(format!("T_delay/Ts = {} samples is more than 100000", cfg.delay_samples));
        }
        self.cfg = Some(cfg);
        self.run = Run { delay: Vec::with_capacity(cfg.delay_samples + 1), ..Run::default() };
        if cfg.first_sample > 0 {
            // Levitation off until t_on: no voltage, nothing estimated yet.
            Self::write_off(v);
            return Ok(());
        }
        // Outputs before the first sample: the law evaluated on the current inputs, without
        // committing the observer (so that the first sample starts from the same point).
        let m = Self::measure(v);
        let mut probe = self.run.clone();
        probe.start(&cfg, &m, 0.0)?;
        probe.sample(&cfg, &m, 0.0, v);
        Ok(())
    }

    fn do_step(&mut self, v: &mut Vars, t: f64, h: f64, _log: &Logger) -> Result<(), StepError> {
        // Borrowed: the configuration is fixed after initialization.
        let Some(cfg) = self.cfg.as_ref() else {
            return Err(StepError::Error("not initialized".into()));
        };
        let run = &mut self.run;
        let t0 = *run.t0.get_or_insert(t);
        let end = t + h - 1e-9 * cfg.ts;
        // The next sample instant falls in [t, t + h).
        let due = |run: &Run| t0 + run.samples_taken as f64 * cfg.ts < end;
        let mut m_now = Self::measure(v);
        // The time since the previous communication point is that step's size, as the master
        // gave it (not a difference of two communication points, which rounding would make
        // depend on how a master counts its time).
        if let Some((g, h_prev)) = run.gap_prev {
            m_now.gap_rate = (m_now.gap - g) / h_prev;
        }
        run.gap_prev = Some((m_now.gap, h));
        if h <= cfg.ts {
            // At most one sample instant in [t, t + h): the usual step of one Ts.
            if due(run) {
                run.take_sample(cfg, &m_now, v)?;
            }
            return Ok(());
        }
        // In f64, so that an enormous step (1e300 s) cannot overflow the count and then run
        // forever: refused before any work, like the plant's substep limit.
        let samples = (h / cfg.ts).ceil();
        if !(samples <= MAX_SAMPLES_PER_STEP as f64) {
            return Err(StepError::Error(format!(
                "communication step {h} s holds {samples:e} samples of Ts = {} s (limit {MAX_SAMPLES_PER_STEP}); use a shorter step",
                cfg.ts
            )));
        }
        for _ in 0..samples as u64 + 2 {
            if !due(run) {
                break;
            }
            run.take_sample(cfg, &m_now, v)?;
        }
        Ok(())
    }
}
