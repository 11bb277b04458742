//! Records of the rig in which an effect is hidden: the project's own plant and controller
//! (the `MaglevPlant` and `LevitationController` models, driven directly as the built-in
//! master drives their FMUs, communication step 0.1 ms), closed loop, with the data README's
//! excitation and sensor noise, a base model plus one effect with random parameters of
//! plausible size, seeded.
//!
//! The rig's controller is the paper's feedback-linearization law (or a slow PD) designed for
//! the *true* plant as far as its parameters can express it (mass with payload, force law,
//! coil resistance, track stiffness): a rig engineer's controller works on the rig. The effects
//! it cannot express (the sensors' biases, gains, offsets and delay, an amplifier lag, core
//! reluctance, saturation, eddy currents, a second track mode) are simply there. The controller reads the noisy sensors; the logger
//! writes the same noisy readings, and the voltage with its own noise.

use super::model::PlantParams;
use super::record::Record;
use super::rng::Rng;
use super::DiagnoseError;
use crate::scenarios::weight_drop_force;
use fmi2_export::{Logger, Model};
use maglev_fmu::models::levitation_controller::{LevitationController, Vars as CVars};
use maglev_fmu::models::maglev_plant::MaglevPlant;
use std::collections::BTreeMap;
use std::path::PathBuf;

/// Sensor noise of the data README (one standard deviation).
pub const NOISE: Noise = Noise { gap: 3e-6, b: 5e-4, i: 5e-3, a: 0.02, u: 0.05, z: 3e-6, v: 5e-4 };

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Noise {
    pub gap: f64,
    pub b: f64,
    pub i: f64,
    pub a: f64,
    pub u: f64,
    pub z: f64,
    pub v: f64,
}

/// The rig's controller (its firmware: unknown to the diagnosis, which sees only the
/// logged voltage).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Controller {
    /// Seed 000 feedback linearization, the paper's gains, the rig's own settings: flux loop
    /// a_u = 500 V/T, the model-based track observer at 300 rad/s.
    Fl,
    /// Conventional PD, slow tuning (kp = 2500, kd = 70.7).
    Pd,
    /// The PD of the seed-000 comparison, kp = 4e4, kd = 283 through the flux loop (a fast
    /// PD: its voltage carries the gap noise at high frequency).
    PdFast,
    /// Feedback linearization with this project's shipped settings (flux loop a_u = 2000 V/T,
    /// the kinematic track estimate): another FL firmware.
    FlShipped,
}

impl Controller {
    pub const ALL: [Controller; 4] = [Controller::Fl, Controller::Pd, Controller::PdFast, Controller::FlShipped];

    pub fn name(self) -> &'static str {
        match self {
            Controller::Fl => "fl",
            Controller::Pd => "pd",
            Controller::PdFast => "pd-fast",
            Controller::FlShipped => "fl-shipped",
        }
    }

    pub fn from_name(s: &str) -> Option<Controller> {
        Controller::ALL.into_iter().find(|c| c.name() == s)
    }
}

/// What the rig's logger writes: its rate and the channels it has.
#[derive(Debug, Clone, PartialEq)]
pub struct DataLogger {
    /// Samples per second; the control runs at 10 kHz, so the rate divides 10 kHz (1, 2,
    /// 2.5, 5, 10 kHz): the logged `u` is the value applied at the logged instant.
    pub rate: f64,
    /// Optional channels left out (`F_track`, `a_magnet`, `z_track`, `v_track`).
    pub drop: Vec<String>,
}

impl Default for DataLogger {
    fn default() -> DataLogger {
        DataLogger { rate: 1e4, drop: Vec::new() }
    }
}

#[derive(Debug, Clone)]
pub struct Options {
    /// An effect of [`super::candidates::EFFECTS`] or `none`.
    pub effect: String,
    pub seed: u64,
    /// Record length [s]; the excitation is scaled to it (12 s: the data README's).
    pub duration: f64,
    /// Base model; `None`: rig-fitted, except flux_leakage on even seeds (rig-empirical).
    pub base: Option<String>,
    pub controller: Controller,
    pub noise: Noise,
    /// Sensor noise low-pass filtered to this corner frequency [Hz] (first order, the same
    /// standard deviations), as real gap and Hall sensors deliver it; `None`: white.
    pub noise_corner: Option<f64>,
    pub logger: DataLogger,
    /// An unmodelled disturbance force on the magnet (amplitude [N], frequency [Hz]), not
    /// logged: an effect outside the library.
    pub disturbance: Option<(f64, f64)>,
    /// Parameters of the hidden effect fixed instead of drawn (`--set k1=19.955073`): they
    /// replace or add to the draw, and are listed among the effect's parameters.
    pub set: Vec<(String, f64)>,
}

impl Default for Options {
    fn default() -> Options {
        Options {
            effect: "none".into(),
            seed: 1,
            duration: 12.0,
            base: None,
            controller: Controller::Fl,
            noise: NOISE,
            noise_corner: None,
            logger: DataLogger::default(),
            disturbance: None,
            set: Vec::new(),
        }
    }
}

/// A generated record and what was hidden in it.
pub struct Synth {
    pub record: Record,
    pub effect: String,
    /// Which form of the effect (track_flexibility: stiffness, damping, mode2; flux_leakage:
    /// the base it departs from).
    pub variant: String,
    pub base_name: String,
    pub base: PlantParams,
    /// The plant that made the record.
    pub truth: PlantParams,
    /// The parameters of the effect that differ from the base.
    pub effect_params: BTreeMap<String, f64>,
    /// Draws it took to get a closed loop that stayed in the operating range.
    pub attempts: usize,
}

/// The gap set-point of the data README, scaled to `duration` (12 s: steps every 1.5 s).
pub fn gap_ref(t: f64, duration: f64) -> f64 {
    const LEVELS: [f64; 8] = [5.0e-3, 4.0e-3, 6.0e-3, 3.5e-3, 7.0e-3, 4.5e-3, 5.5e-3, 5.0e-3];
    let k = ((t / (duration / 8.0)).floor() as usize).min(7);
    LEVELS[k]
}

/// The weight drop of the data README: 0.6 kg from 70 mm at 11.2 s of 12 (scaled).
pub fn f_track(t: f64, duration: f64) -> f64 {
    weight_drop_force(t, duration * 11.2 / 12.0, 0.6, 0.07, 0.005)
}

/// Draw the effect's parameters (changes to `base`); returns (variant, changes).
pub fn draw(effect: &str, base: &PlantParams, base_name: &str, rng: &mut Rng) -> Result<(String, BTreeMap<String, f64>), DiagnoseError> {
    let mut c = BTreeMap::new();
    let variant = match effect {
        "none" => String::new(),
        "flux_leakage" => {
            if base_name == "rig-empirical" {
                c.insert("force_model".into(), 3.0);
                c.insert("k1".into(), 19.955073 * rng.range(0.85, 1.15));
                c.insert("k2".into(), 0.00135773 * rng.range(0.7, 1.3));
                "eq21 vs rig-empirical".into()
            } else {
                c.insert("k1".into(), base.get("k1") * (1.0 + rng.sign() * rng.range(0.1, 0.25)));
                c.insert("k2".into(), base.get("k2") * (1.0 + rng.sign() * rng.range(0.3, 0.6)));
                "eq21 vs rig-fitted".into()
            }
        }
        "core_reluctance" => {
            c.insert("l_core".into(), rng.range(3e-4, 1.2e-3));
            String::new()
        }
        "magnetic_saturation" => {
            c.insert("B_sat".into(), rng.range(0.4, 0.7));
            String::new()
        }
        "eddy_current" => {
            c.insert("R_eddy".into(), rng.range(8.0, 30.0));
            String::new()
        }
        "sensor_delay" => {
            c.insert("gap_sensor_delay".into(), rng.range(6e-4, 1.2e-3));
            String::new()
        }
        "sensor_bias" => {
            c.insert("gap_sensor_bias".into(), rng.sign() * rng.range(1e-4, 3e-4));
            String::new()
        }
        "coil_resistance" => {
            let f = if rng.sign() > 0.0 { rng.range(1.08, 1.3) } else { rng.range(0.8, 0.92) };
            c.insert("R".into(), base.get("R") * f);
            String::new()
        }
        "mass_offset" => {
            c.insert("m_payload".into(), rng.range(0.2, 1.0));
            String::new()
        }
        "track_flexibility" => match rng.next_u64() % 3 {
            0 => {
                let f = if rng.sign() > 0.0 { rng.range(1.2, 1.5) } else { rng.range(0.65, 0.85) };
                c.insert("k_t".into(), base.get("k_t") * f);
                "stiffness".into()
            }
            1 => {
                c.insert("zeta_t".into(), rng.range(0.08, 0.2));
                "damping".into()
            }
            _ => {
                c.insert("f_mode2".into(), rng.range(25.0, 70.0));
                c.insert("m_mode2".into(), rng.range(3.0, 12.0));
                c.insert("zeta_mode2".into(), rng.range(0.01, 0.05));
                "mode2".into()
            }
        },
        "accel_bias" => {
            c.insert("accel_bias".into(), rng.sign() * rng.range(0.1, 0.4));
            String::new()
        }
        "accel_gain" => {
            c.insert("accel_gain".into(), 1.0 + rng.sign() * rng.range(0.05, 0.15));
            String::new()
        }
        "hall_gain" => {
            c.insert("hall_gain".into(), 1.0 + rng.sign() * rng.range(0.03, 0.08));
            String::new()
        }
        "hall_offset" => {
            c.insert("hall_offset".into(), rng.sign() * rng.range(5e-3, 1.5e-2));
            String::new()
        }
        "gap_sensor_gain" => {
            c.insert("gap_sensor_gain".into(), 1.0 + rng.sign() * rng.range(0.03, 0.08));
            String::new()
        }
        "amplifier_lag" => {
            c.insert("amp_tau".into(), rng.range(3e-4, 1.5e-3));
            String::new()
        }
        other => return Err(DiagnoseError::UnknownEffect { effect: other.to_string() }),
    };
    Ok((variant, c))
}

fn set_ctrl(v: &mut CVars, name: &str, x: f64) {
    use fmi2_export::{VarType, Variables};
    let (vr, info) = CVars::INFO.iter().enumerate().find(|(_, i)| i.name == name).unwrap_or_else(|| panic!("controller has no '{name}'"));
    let ok = match info.ty {
        VarType::Real => v.set_real(vr as u32, x),
        VarType::Integer => v.set_integer(vr as u32, x.round() as i32),
        VarType::Boolean => v.set_boolean(vr as u32, x != 0.0),
        VarType::String => false,
    };
    assert!(ok);
}

/// The rig's control period [s].
const CONTROL_DT: f64 = 1e-4;

/// Control periods per logged sample; an error for a rate that does not divide the control's
/// or a channel that cannot be left out.
fn logger_every(logger: &DataLogger) -> Result<usize, DiagnoseError> {
    let every = (1.0 / (logger.rate * CONTROL_DT)).round() as usize;
    if !(every >= 1 && (every as f64 * CONTROL_DT * logger.rate - 1.0).abs() < 1e-9) {
        return Err(DiagnoseError::LoggerRate(logger.rate));
    }
    if let Some(c) = logger.drop.iter().find(|c| !super::record::OPTIONAL.contains(&c.as_str())) {
        return Err(DiagnoseError::UnknownChannel(c.clone()));
    }
    Ok(every)
}

/// Run the rig closed loop and log it.
pub fn closed_loop(truth: &PlantParams, opts: &Options, rng: &mut Rng) -> Result<Record, DiagnoseError> {
    let (controller, duration, noise, disturbance) = (opts.controller, opts.duration, &opts.noise, opts.disturbance);
    let log = Logger::silent();
    let dt = CONTROL_DT;
    let every = logger_every(&opts.logger)?;
    let mut pv = truth.vars()?;
    pv.gap0 = 5e-3;
    pv.start_in_equilibrium = true;
    let mut plant = MaglevPlant::new(&pv);
    let mut cv = CVars::default();
    // The controller is designed for the true plant where its parameters can express it.
    set_ctrl(&mut cv, "m1", truth.get("m1") + truth.get("m_payload"));
    for k in ["m2", "N", "R", "S", "k1", "k2", "k_eq16", "k_eq19", "k_t", "zeta_t", "phi1", "force_model", "track_model"] {
        set_ctrl(&mut cv, k, truth.get(k));
    }
    // The rig's own controller (unknown to the workflow) is not our FMU's current tuning: it
    // keeps a flux loop of a_u = 500 V/T and the model-based track observer of seed 000
    // section 4.3 with poles at 300 rad/s, the settings the acceptance matrix was built with
    // (fine on the rig's 20000 N/m track).
    if controller != Controller::FlShipped {
        set_ctrl(&mut cv, "a_u", 500.0);
        set_ctrl(&mut cv, "observer", 0.0);
        set_ctrl(&mut cv, "omega_obs", 300.0);
    }
    match controller {
        Controller::Pd => {
            set_ctrl(&mut cv, "mode", 1.0);
            set_ctrl(&mut cv, "kp", 2500.0);
            set_ctrl(&mut cv, "kd", 70.7);
        }
        Controller::PdFast => {
            set_ctrl(&mut cv, "mode", 1.0);
            set_ctrl(&mut cv, "kp", 40000.0);
            set_ctrl(&mut cv, "kd", 283.0);
        }
        Controller::Fl | Controller::FlShipped => {}
    }
    let mut ctrl = LevitationController::new(&cv);
    let n = (duration / dt).round() as usize;
    let n_log = n.div_ceil(every);
    let has = |c: &str| !opts.logger.drop.iter().any(|d| d == c);
    let optional = |c: &str| if has(c) { Some(Vec::with_capacity(n_log)) } else { None };
    let mut rec = Record {
        source: PathBuf::from("synth"),
        dt: dt * every as f64,
        time: Vec::with_capacity(n_log),
        gap_ref: Vec::with_capacity(n_log),
        u: Vec::with_capacity(n_log),
        gap: Vec::with_capacity(n_log),
        b: Vec::with_capacity(n_log),
        i: Vec::with_capacity(n_log),
        f_track: optional("F_track"),
        a_magnet: optional("a_magnet"),
        z_track: optional("z_track"),
        v_track: optional("v_track"),
    };
    // Coloured sensor noise: each sensor's white noise through a first-order low-pass at the
    // control rate, n_k = c n_(k-1) + sqrt(1 - c^2) e_k (the same standard deviation).
    let c = opts.noise_corner.map_or(0.0, |fc| (-2.0 * std::f64::consts::PI * fc * dt).exp());
    let mut coloured = [0.0f64; 6];
    let mut draw_noise = |rng: &mut Rng, k: usize| -> f64 {
        let e = rng.normal();
        if opts.noise_corner.is_none() {
            return e;
        }
        coloured[k] = c * coloured[k] + (1.0 - c * c).sqrt() * e;
        coloured[k]
    };
    let stim = |t: f64, pv: &mut maglev_fmu::models::maglev_plant::Vars, cv: &mut CVars| {
        cv.gap_ref = gap_ref(t, duration);
        pv.F_track = f_track(t, duration);
        pv.F_magnet = disturbance.map_or(0.0, |(a, f)| a * (2.0 * std::f64::consts::PI * f * t).sin());
    };
    // Initialization (as the master: stimulus, exchange, exit initialization).
    stim(0.0, &mut pv, &mut cv);
    let init = |part| move |message| DiagnoseError::Initialize { part, message };
    plant.initialize(&mut pv, &log).map_err(init("plant"))?;
    cv.gap = pv.gap;
    cv.B = pv.B;
    cv.a_magnet = pv.a_magnet;
    cv.z_track = pv.z_track;
    cv.v_track = pv.v_track;
    ctrl.initialize(&mut cv, &log).map_err(init("controller"))?;
    pv.u = cv.u;
    plant.initialize(&mut pv, &log).map_err(init("plant"))?;
    for k in 0..n {
        let t = k as f64 * dt;
        stim(t, &mut pv, &mut cv);
        pv.u = cv.u;
        plant.update_outputs(&mut pv);
        if pv.contact != 0 || !(pv.gap_true > 0.6e-3 && pv.gap_true < 7.95e-3) {
            return Err(DiagnoseError::OperatingRange { t, gap: pv.gap_true, contact: pv.contact });
        }
        // One reading per sensor: the controller and the logger see the same noisy value.
        let gap = pv.gap + noise.gap * draw_noise(rng, 0);
        let b = pv.B + noise.b * draw_noise(rng, 1);
        let i = pv.i + noise.i * draw_noise(rng, 2);
        let a = pv.a_magnet + noise.a * draw_noise(rng, 3);
        let z = pv.z_track + noise.z * draw_noise(rng, 4);
        let v = pv.v_track + noise.v * draw_noise(rng, 5);
        let u_log = pv.u + noise.u * rng.normal();
        cv.gap = gap;
        cv.B = b;
        cv.a_magnet = a;
        cv.z_track = z;
        cv.v_track = v;
        if k % every == 0 {
            rec.time.push(t);
            rec.gap_ref.push(cv.gap_ref);
            rec.u.push(u_log);
            rec.gap.push(gap);
            rec.b.push(b);
            rec.i.push(i);
            for (col, x) in [(&mut rec.f_track, pv.F_track), (&mut rec.a_magnet, a), (&mut rec.z_track, z), (&mut rec.v_track, v)] {
                if let Some(col) = col.as_mut() {
                    col.push(x);
                }
            }
        }
        let step = |part| move |e| DiagnoseError::Step { part, t, message: format!("{e:?}") };
        plant.do_step(&mut pv, t, dt, &log).map_err(step("plant"))?;
        ctrl.do_step(&mut cv, t, dt, &log).map_err(step("controller"))?;
    }
    Ok(rec)
}

/// Generate a record with a hidden effect.
pub fn synth(opts: &Options) -> Result<Synth, DiagnoseError> {
    let mut rng = Rng::new(opts.seed.wrapping_mul(0x2545_F491_4F6C_DD1D) ^ hash(&opts.effect));
    let base_name = opts.base.clone().unwrap_or_else(|| {
        if opts.effect == "flux_leakage" && opts.seed.is_multiple_of(2) {
            "rig-empirical".into()
        } else {
            "rig-fitted".into()
        }
    });
    let base = PlantParams::base(&base_name)?;
    // The logger's settings are no draw's fault.
    logger_every(&opts.logger)?;
    // A draw whose closed loop leaves the operating range (the rig would have been stopped)
    // is replaced by the next draw of the same seeded stream.
    let mut last = None;
    for attempt in 1..=MAX_ATTEMPTS {
        let (variant, mut changes) = draw_all(&opts.effect, &base, &base_name, &mut rng)?;
        changes.extend(opts.set.iter().cloned());
        let mut truth = base.clone();
        for (k, v) in &changes {
            truth.set(k, *v)?;
        }
        truth.physics()?;
        match closed_loop(&truth, opts, &mut rng) {
            Ok(record) => {
                return Ok(Synth {
                    record,
                    effect: opts.effect.clone(),
                    variant,
                    base_name,
                    base,
                    truth,
                    effect_params: changes,
                    attempts: attempt,
                })
            }
            Err(e) => last = Some((e, changes)),
        }
    }
    let (last, changes) = last.expect("at least one draw");
    Err(DiagnoseError::NoStableLoop { draws: MAX_ATTEMPTS, effect: opts.effect.clone(), last: Box::new(last), changes })
}

/// The effects of `effect`, one name or several joined by `+` (e.g.
/// `flux_leakage+sensor_delay`), drawn in turn from the same stream; their changes together.
pub fn draw_all(
    effect: &str,
    base: &PlantParams,
    base_name: &str,
    rng: &mut Rng,
) -> Result<(String, BTreeMap<String, f64>), DiagnoseError> {
    let mut variants = Vec::new();
    let mut changes = BTreeMap::new();
    for e in effect.split('+') {
        let (v, c) = draw(e, base, base_name, rng)?;
        if !v.is_empty() {
            variants.push(v);
        }
        changes.extend(c);
    }
    Ok((variants.join(", "), changes))
}

/// Draws tried before giving up.
pub const MAX_ATTEMPTS: usize = 8;

fn hash(s: &str) -> u64 {
    s.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| (h ^ b as u64).wrapping_mul(0x1000_0000_01b3))
}
