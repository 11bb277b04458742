//! The library of candidate effects. Each is a real change to the plant (parameters of
//! `MaglevPlant.fmu`, off by default) with the parameters the fit adjusts, their bounds and
//! starting values (from equation-error regressions on the fitting part of the record).

use super::model::PlantParams;
use super::record::Record;
use super::signal::median;
use maglev_fmu::physics::force::ForceLaw;
use maglev_fmu::physics::{G, MU0};

/// The effects the workflow can name, in the order the report lists them.
pub const EFFECTS: [&str; 15] = [
    "flux_leakage",
    "core_reluctance",
    "magnetic_saturation",
    "eddy_current",
    "sensor_delay",
    "sensor_bias",
    "coil_resistance",
    "mass_offset",
    "track_flexibility",
    "accel_bias",
    "accel_gain",
    "hall_gain",
    "hall_offset",
    "gap_sensor_gain",
    "amplifier_lag",
];

/// The effects seen only between the coil voltage and the flux (eq 6): where the flux is held
/// to the Hall reading (`shoot::Data::hold_flux`) the record cannot tell them.
pub const VOLTAGE_TO_FLUX: [&str; 2] = ["coil_resistance", "amplifier_lag"];
/// ... and those fitted there towards the Hall noise instead: a held flux carries the
/// reading's noise into every prediction (0.066 m/s² of the acceleration under the shipped FL
/// at 2 kHz, 3 times the accelerometer's), and a parameter that scales the prediction's
/// response to it — the accelerometer's gain, the eddy-current branch where it was driven by
/// the readings' slope — gains by attenuating it (errors in variables: an accelerometer gain
/// of 0.75 named on a coil-resistance record, ΔBIC −1423; −953 on an effect-free one). The
/// eddy branch's current at a sample is now the one the logged voltage drives there
/// (`shoot`), and it is fitted where the flux is held ([`FLUX_NOISE_ATTENUATORS`]); both are
/// still attenuators of the voltage between a slow logger's samples, and refused at a bound of
/// their range ([`refused_at_bound`]).
pub const INPUT_NOISE_ATTENUATORS: [&str; 2] = ["accel_gain", "eddy_current"];
/// Those of them that a noisy flux input biases, not fitted where the flux is held or
/// corrected at a high gain (`diagnose::not_fitted`): the accelerometer's gain (the eddy
/// branch's current at a sample is the logged voltage's, not the flux's).
pub const FLUX_NOISE_ATTENUATORS: [&str; 1] = ["accel_gain"];
/// Whether a candidate is not named where its parameter `param` ends at a bound of its range
/// (`CandidateResult::at_bound`): the attenuators above; the amplifier's lag — at the top of
/// its range (5 ms, three times the longest a rig's amplifier has) it takes the voltage
/// between a slow logger's samples out of the flux's equation, which is what a flux corrected
/// at a high gain asks for, not a lag (the shipped FL at 5 kHz with 1–1.5 kHz sensor noise,
/// corrected at gains 0.83–0.88: 5 ms on three effect-free records); and a track stiffness
/// ([`TRACK_STIFFNESS_RANGE`]) at either end of its range.
pub fn refused_at_bound(c: &Candidate, param: &str) -> bool {
    match c.effect {
        "amplifier_lag" => true,
        "track_flexibility" => c.variant == "stiffness" && param == "k_t",
        e => INPUT_NOISE_ATTENUATORS.contains(&e),
    }
}

/// The range of the track's stiffness fitted (`track_flexibility`, stiffness), as factors of
/// the base model's: a guideway's stiffness is known from a static deflection test to tens of
/// percent (the records' are 0.65–0.85 and 1.2–1.5 times the base's, `synth`). Under a flux
/// held to the Hall reading without the track states the fit ran to 3.1–3.6 times on
/// effect-free records (a stiffer track passes less of the held flux's noise, through the
/// force, into the predicted gap) and on track records at 1 kHz whatever their truth; there
/// it now ends at the bound and is refused.
pub const TRACK_STIFFNESS_RANGE: (f64, f64) = (0.4, 2.5);
/// The attenuators' parameters that attenuate by coming out below the base model's value: the
/// accelerometer's gain scales the predicted acceleration and the error any noisy input puts
/// in it. A value above the base's carries more of that error, not less: no noisy input
/// favours it.
pub const ATTENUATE_BELOW_THE_BASE: [&str; 1] = ["accel_gain"];
/// A delay of the gap reading: it shifts the reading in time and changes nothing of the model's
/// response to the voltage, the flux or the force, so it cannot take up the misfit of the
/// voltage between a slow logger's samples that every window shares, and the windows between
/// the fitting windows count for it wherever the held-out part is within the noise
/// (`Between::counts_for`; on the sweeps' 416 effect-free records, every firmware at 1-10 kHz,
/// it never came out below -166 in ΔBIC and -88 in Δ between at once). Not the gap sensor's
/// bias and gain: they change the gap a reading stands for, and with it the model's force
/// (a bias is told from a core reluctance only by the force law), and can take up a force's
/// misfit (a gap-sensor gain of 1.0003, ΔBIC −984, beside an eddy current under the fast PD
/// at 2 kHz).
pub const READING_DELAY: [&str; 1] = ["gap_sensor_delay"];

/// A fitted parameter (internal coordinates; see `Candidate::physical`).
#[derive(Debug, Clone)]
pub struct Param {
    pub name: &'static str,
    pub lo: f64,
    pub hi: f64,
    /// Finite-difference step.
    pub step: f64,
    /// The smallest value the record can tell from zero, and why (a fit below it names no
    /// effect); `None`: any value.
    pub resolvable: Option<(f64, &'static str)>,
}

/// A physical parameter value of the updated FMU with its standard error.
#[derive(Debug, Clone, PartialEq)]
pub struct Value {
    pub name: String,
    pub value: f64,
    pub se: f64,
    pub unit: String,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    Eq21,
    Eq19,
    Eq16,
    Saturation,
    Eddy,
    TrackMode2,
    /// The fitted parameters are MaglevPlant parameters of the same names, set directly;
    /// their units, in order.
    Direct(&'static [&'static str]),
}

#[derive(Debug, Clone)]
pub struct Candidate {
    pub effect: &'static str,
    pub variant: &'static str,
    pub kind: Kind,
    pub params: Vec<Param>,
    /// Starting points; the fit runs from the `lm_runs` with the lowest cost and keeps the best.
    pub starts: Vec<Vec<f64>>,
    pub lm_runs: usize,
    /// Base parameters the effect replaces or refits (for the report).
    pub refits: &'static str,
}

impl Candidate {
    /// Does the effect change the track model (and so, without track channels, the track
    /// estimate every window starts from)?
    pub fn moves_track(&self) -> bool {
        self.effect == "track_flexibility"
    }

    /// The plant with this effect at parameters `theta`.
    pub fn apply(&self, base: &PlantParams, theta: &[f64]) -> PlantParams {
        let mut p = base.clone();
        let mut set = |k: &str, v: f64| p.set(k, v).expect("known parameter");
        match self.kind {
            Kind::Eq21 => {
                set("force_model", 3.0);
                set("k1", theta[0]);
                set("k2", theta[1]);
            }
            Kind::Eq19 => {
                set("force_model", 2.0);
                set("k_eq19", theta[0]);
            }
            Kind::Eq16 => {
                set("force_model", 1.0);
                set("k_eq16", theta[0]);
            }
            Kind::Saturation => set("B_sat", if theta[0] > 0.0 { 1.0 / theta[0].sqrt() } else { 0.0 }),
            Kind::Eddy => set("R_eddy", if theta[0] > 0.0 { 1.0 / theta[0] } else { 0.0 }),
            Kind::Direct(_) => {
                for (q, t) in self.params.iter().zip(theta) {
                    set(q.name, *t);
                }
            }
            Kind::TrackMode2 => {
                set("f_mode2", theta[0]);
                set("m_mode2", theta[1]);
                set("zeta_mode2", theta[2]);
                if theta.len() > 3 {
                    set("k_t", theta[3]);
                }
            }
        }
        p
    }

    /// FMU parameter values and standard errors from the internal ones (delta method where
    /// the coordinates differ).
    pub fn physical(&self, theta: &[f64], se: &[f64]) -> Vec<Value> {
        let v = |name: &str, value: f64, se: f64, unit: &str| Value { name: name.into(), value, se, unit: unit.into() };
        match self.kind {
            Kind::Eq21 => vec![v("force_model", 3.0, 0.0, ""), v("k1", theta[0], se[0], "N.m/T2"), v("k2", theta[1], se[1], "m")],
            Kind::Eq19 => vec![v("force_model", 2.0, 0.0, ""), v("k_eq19", theta[0], se[0], "N.m/T2")],
            Kind::Eq16 => vec![v("force_model", 1.0, 0.0, ""), v("k_eq16", theta[0], se[0], "N.m2/T2")],
            Kind::Saturation => {
                let s = theta[0];
                if s > 0.0 {
                    vec![v("B_sat", 1.0 / s.sqrt(), 0.5 * s.powf(-1.5) * se[0], "T")]
                } else {
                    vec![v("B_sat", 0.0, f64::NAN, "T")]
                }
            }
            Kind::Eddy => {
                let g = theta[0];
                if g > 0.0 {
                    vec![v("R_eddy", 1.0 / g, se[0] / (g * g), "Ohm")]
                } else {
                    vec![v("R_eddy", 0.0, f64::NAN, "Ohm")]
                }
            }
            Kind::Direct(units) => {
                self.params.iter().zip(units.iter()).enumerate().map(|(k, (q, u))| v(q.name, theta[k], se[k], u)).collect()
            }
            Kind::TrackMode2 => {
                let mut out =
                    vec![v("f_mode2", theta[0], se[0], "Hz"), v("m_mode2", theta[1], se[1], "kg"), v("zeta_mode2", theta[2], se[2], "1")];
                if theta.len() > 3 {
                    out.push(v("k_t", theta[3], se[3], "N/m"));
                }
                out
            }
        }
    }
}

/// Equation-error estimates used as starting values (fitting part only, samples `[0, n)`).
struct Guesses {
    bias: f64,
    l_core: f64,
    sat_s: f64,
    r: f64,
    eq21: (f64, f64),
    k19: f64,
    k16: f64,
    sensor: SensorGuesses,
}

/// Equation-error estimates of the sensor and amplifier effects, each against the base
/// model's own sensors (the values are the effect's absolute parameters).
struct SensorGuesses {
    accel_bias: f64,
    accel_gain: f64,
    hall_gain: f64,
    hall_offset: f64,
    gap_gain: f64,
    amp_tau: f64,
}

fn sensor_guesses(base: &PlantParams, rec: &Record, ks: &[usize]) -> Option<SensorGuesses> {
    let m = base.model().ok()?;
    let rig = &m.rig;
    let (nt, s_pole) = (rig.n_turns, rig.s_m2);
    let mt = rig.magnet_mass();
    let gap = |k: usize| m.true_gap(rec.gap[k]).max(1e-6);
    let flux = |k: usize| m.true_b(rec.b[k]);
    // Eq (5) at the measured gap and flux: the current the model needs, i_m.
    let i_m = |k: usize| rig.magnetizing_current(flux(k), gap(k));
    let ok = |k: usize| rec.i[k].abs() > 1e-3 && flux(k).abs() > 1e-3;
    // Hall gain k_H: B_meas = k_H B, and i ∝ B (eq 5) ⇒ i_m(B_meas) / i = k_H (relative to the
    // base's gain).
    let hall_gain = m.hall.gain * median(ks.iter().filter(|&&k| ok(k)).map(|&k| i_m(k) / rec.i[k]).collect());
    // Hall offset: the flux the measured current needs at the measured gap (eq 5 inverted,
    // linear), read by the base's Hall sensor, against the reading.
    let hall_offset =
        m.hall.offset + median(ks.iter().filter(|&&k| ok(k)).map(|&k| rec.b[k] - m.hall.reading(flux(k) * rec.i[k] / i_m(k))).collect());
    // Gap-sensor gain: gap_meas − b_g = k_g δ with δ from eq (5) given the measured current.
    let l0 = rig.l_core;
    let gap_gain = median(
        ks.iter()
            .filter(|&&k| ok(k))
            .filter_map(|&k| {
                let d_i = (maglev_fmu::physics::MU0 * nt * rec.i[k] / flux(k) - l0) / 2.0;
                (d_i > 1e-4).then(|| (rec.gap[k] - m.sensor.bias) / d_i)
            })
            .collect(),
    );
    // Accelerometer: the true acceleration averages to zero over the fitting part (∫a dt =
    // Δv, bounded), so the bias is the mean reading; the gain is the regression slope of the
    // reading on the force balance's acceleration g − F(B, δ)/m.
    let (accel_bias, accel_gain) = match rec.a_magnet.as_ref() {
        Some(a) => {
            let n = ks.len().max(1) as f64;
            let bias = ks.iter().map(|&k| a[k]).sum::<f64>() / n;
            let am: Vec<f64> = ks.iter().map(|&k| G - rig.force.force(flux(k), gap(k)) / mt).collect();
            let mean_m = am.iter().sum::<f64>() / n;
            let (mut sxy, mut sxx) = (0.0, 0.0);
            for (j, &k) in ks.iter().enumerate() {
                sxy += (am[j] - mean_m) * (a[k] - bias);
                sxx += (am[j] - mean_m).powi(2);
            }
            (bias, if sxx > 0.0 { sxy / sxx } else { m.accel.gain })
        }
        None => (m.accel.bias, m.accel.gain),
    };
    // Amplifier lag: eq (6) with the coil voltage u_c ≈ u − τ u' leaves u − R i − N S B' =
    // τ u' (both derivatives by ±1 ms central differences), least squares through the origin.
    let h = ((1e-3 / rec.dt).round() as usize).max(1);
    let (mut num, mut den) = (0.0, 0.0);
    for &k in ks {
        if k < h || k + h >= rec.len() {
            continue;
        }
        let span = 2.0 * h as f64 * rec.dt;
        let bdot = (flux(k + h) - flux(k - h)) / span;
        let udot = (rec.u[k + h] - rec.u[k - h]) / span;
        num += (rec.u[k] - rig.r_ohm * rec.i[k] - nt * s_pole * bdot) * udot;
        den += udot * udot;
    }
    let amp_tau = if den > 0.0 { rig.amp_tau + num / den } else { rig.amp_tau };
    Some(SensorGuesses { accel_bias, accel_gain, hall_gain, hall_offset, gap_gain, amp_tau })
}

fn guesses(base: &PlantParams, rec: &Record, n: usize) -> Guesses {
    let nt = base.get("N");
    let s_pole = base.get("S");
    let b0 = base.get("gap_sensor_bias");
    let l0 = base.get("l_core");
    let mt = base.get("m1") + base.get("m_payload");
    let step = (n / 20000).max(1);
    let ks: Vec<usize> = (10..n.saturating_sub(10)).step_by(step).collect();
    // Eq (5): gap implied by the measured current, δ_i = (μ0 N i / B − l_core) / 2.
    let gap_i = |k: usize| (MU0 * nt * rec.i[k] / rec.b[k] - l0) / 2.0;
    let bias = median(ks.iter().map(|&k| rec.gap[k] - gap_i(k)).collect());
    let l_core = median(ks.iter().map(|&k| MU0 * nt * rec.i[k] / rec.b[k] - 2.0 * (rec.gap[k] - b0)).collect()).max(0.0);
    // Saturation: i / i_lin − 1 ≈ s B² (least squares through the origin).
    let (mut num, mut den) = (0.0, 0.0);
    for &k in &ks {
        let lin = rec.b[k] * (2.0 * (rec.gap[k] - b0) + l0) / (MU0 * nt);
        let b2 = rec.b[k] * rec.b[k];
        num += (rec.i[k] / lin - 1.0) * b2;
        den += b2 * b2;
    }
    let sat_s = (num / den.max(1e-300)).max(0.0);
    // Eq (6): u − N S B' = R i (B' by a ±1 ms central difference), least squares.
    let m = 10;
    let (mut num, mut den) = (0.0, 0.0);
    for &k in &ks {
        if k < m || k + m >= rec.len() {
            continue;
        }
        let bdot = (rec.b[k + m] - rec.b[k - m]) / (2.0 * m as f64 * rec.dt);
        num += (rec.u[k] - nt * s_pole * bdot) * rec.i[k];
        den += rec.i[k] * rec.i[k];
    }
    let r = if den > 0.0 { num / den } else { base.get("R") };
    // Force balance: F = m (g − a) (a from the accelerometer, else the weight), then eq (22).
    let force = |k: usize| mt * (G - rec.a_magnet.as_ref().map_or(0.0, |a| a[k]));
    let (mut sxx, mut sx, mut s1, mut sxy, mut sy) = (0.0, 0.0, 0.0, 0.0, 0.0);
    let (mut k19, mut k16) = (Vec::new(), Vec::new());
    for &k in &ks {
        let d = rec.gap[k] - b0;
        let f = force(k);
        if !(f > 1.0 && d > 1e-4) {
            continue;
        }
        let y = rec.b[k] * rec.b[k] / f;
        sxx += d * d;
        sx += d;
        s1 += 1.0;
        sxy += d * y;
        sy += y;
        k19.push(f * d / (rec.b[k] * rec.b[k]));
        k16.push(f * d * d / (rec.b[k] * rec.b[k]));
    }
    let det = sxx * s1 - sx * sx;
    let (t0, t1) = if det.abs() > 0.0 { ((sxy * s1 - sx * sy) / det, (sxx * sy - sx * sxy) / det) } else { (0.0, 0.0) };
    let eq21 = if t0 > 0.0 {
        maglev_fmu::physics::force::fitted_from_theta(t0, t1)
    } else {
        match ForceLaw::from_code(
            base.get("force_model") as i32,
            s_pole,
            base.get("k_eq16"),
            base.get("k_eq19"),
            base.get("k1"),
            base.get("k2"),
        ) {
            Ok(ForceLaw::Fitted { k1, k2 }) => (k1, k2),
            _ => (19.955073, 0.00135773),
        }
    };
    let sensor = sensor_guesses(base, rec, &ks).unwrap_or(SensorGuesses {
        accel_bias: base.get("accel_bias"),
        accel_gain: base.get("accel_gain"),
        hall_gain: base.get("hall_gain"),
        hall_offset: base.get("hall_offset"),
        gap_gain: base.get("gap_sensor_gain"),
        amp_tau: base.get("amp_tau"),
    });
    Guesses { bias, l_core, sat_s, r, eq21, k19: median(k19), k16: median(k16), sensor }
}

/// The longest amplifier lag [s] that only smooths the voltage between the control loop's
/// updates at a logger slower than the loop: fitted so on effect-free records, 0.05–0.08 ms
/// (the fast PD at 2–5 kHz) and 0.10 ms (the shipped FL at 5 kHz with 500 Hz sensor noise, its
/// flux corrected at gain 0.82: named beside every hidden effect and alone on an effect-free
/// record while half the logger's period, 0.10 ms, was the floor), 0.17–0.22 ms with 1 kHz
/// sensor noise (corrected at gains 0.79–0.84, six records; 0.15 ms until the fifteenth
/// session). The rig's lags are 0.3–1.5 ms (`synth`); at 2 kHz and slower half the
/// logger's period is the floor as before.
pub const SMOOTHING_LAG_MAX: f64 = 2.5e-4;

/// The weakest eddy-current branch named, as a share of the coil's resistance (`R / R_e`): a
/// branch below it slows the flux by less than 1 % (eq 6 with the branch, `1 + R / R_e`), less
/// than the coil's own resistance moves with a few kelvin (0.4 %/K for copper). Fitted so
/// where something else is missing (`R_e` = 20.7 kΩ, 6 300 times the coil's, beside a Hall
/// offset under the shipped FL at 1 kHz, its flux held); the records' eddy currents are
/// 8–30 Ω (`synth`), `R / R_e` 0.11–0.41.
pub const EDDY_SHARE_MIN: f64 = 0.01;

/// The candidates for a record and base model (`n_fit`: samples of the fitting part).
pub fn library(base: &PlantParams, rec: &Record, n_fit: usize) -> Vec<Candidate> {
    let g = guesses(base, rec, n_fit);
    let r0 = base.get("R");
    let m1 = base.get("m1");
    let kt = base.get("k_t");
    let b_max = rec.b.iter().fold(0.0f64, |a, b| a.max(b.abs())).max(1e-3);
    let p = |name: &'static str, lo: f64, hi: f64, step: f64| Param { name, lo, hi, step, resolvable: None };
    let (k1g, k2g) = g.eq21;
    let mut v = vec![
        Candidate {
            effect: "flux_leakage",
            variant: "eq21",
            kind: Kind::Eq21,
            params: vec![p("k1", 0.5, 200.0, 1e-4), p("k2", -4e-4, 1e-2, 1e-8)],
            starts: vec![vec![k1g.clamp(0.5, 200.0), k2g.clamp(-4e-4, 1e-2)], vec![base.get("k1"), base.get("k2")]],
            lm_runs: 1,
            refits: "replaces the force law (force_model = 3, k1, k2)",
        },
        Candidate {
            effect: "flux_leakage",
            variant: "eq19",
            kind: Kind::Eq19,
            params: vec![p("k_eq19", 0.1, 500.0, 1e-4)],
            starts: vec![vec![g.k19.clamp(0.1, 500.0)], vec![base.get("k_eq19")]],
            lm_runs: 1,
            refits: "replaces the force law (force_model = 2, k_eq19)",
        },
        Candidate {
            effect: "flux_leakage",
            variant: "eq16",
            kind: Kind::Eq16,
            params: vec![p("k_eq16", 1e-4, 10.0, 1e-7)],
            starts: vec![vec![g.k16.clamp(1e-4, 10.0)], vec![base.get("k_eq16")]],
            lm_runs: 1,
            refits: "replaces the force law (force_model = 1, k_eq16)",
        },
        Candidate {
            effect: "core_reluctance",
            variant: "",
            kind: Kind::Direct(&["m"]),
            params: vec![p("l_core", 0.0, 5e-3, 1e-7)],
            starts: vec![vec![g.l_core.min(5e-3)], vec![0.0]],
            lm_runs: 1,
            refits: "none (the force law is kept: that is what separates it from sensor_bias)",
        },
        Candidate {
            effect: "magnetic_saturation",
            variant: "",
            kind: Kind::Saturation,
            params: vec![p("1/B_sat^2", 0.0, 0.9 / (b_max * b_max), 1e-3)],
            starts: vec![vec![g.sat_s.min(0.9 / (b_max * b_max))], vec![0.0]],
            lm_runs: 1,
            refits: "none",
        },
        Candidate {
            effect: "eddy_current",
            variant: "",
            kind: Kind::Eddy,
            params: vec![p("1/R_eddy", 0.0, 1.0, 1e-4)],
            starts: vec![vec![0.0], vec![0.05], vec![0.2]],
            lm_runs: 1,
            refits: "none",
        },
        Candidate {
            effect: "sensor_delay",
            variant: "",
            kind: Kind::Direct(&["s"]),
            params: vec![p("gap_sensor_delay", 0.0, 5e-3, 2e-6)],
            starts: vec![vec![0.0], vec![3e-4], vec![1e-3], vec![2.5e-3]],
            lm_runs: 1,
            refits: "none",
        },
        Candidate {
            effect: "sensor_bias",
            variant: "",
            kind: Kind::Direct(&["m"]),
            params: vec![p("gap_sensor_bias", -2e-3, 2e-3, 1e-8)],
            starts: vec![vec![g.bias.clamp(-2e-3, 2e-3)], vec![0.0]],
            lm_runs: 1,
            refits: "none (the force law is kept: that is what separates it from core_reluctance)",
        },
        Candidate {
            effect: "coil_resistance",
            variant: "",
            kind: Kind::Direct(&["Ohm"]),
            params: vec![p("R", 0.3 * r0, 3.0 * r0, 1e-5 * r0)],
            starts: vec![vec![g.r.clamp(0.3 * r0, 3.0 * r0)], vec![r0]],
            lm_runs: 1,
            refits: "replaces R",
        },
        Candidate {
            effect: "mass_offset",
            variant: "",
            kind: Kind::Direct(&["kg"]),
            params: vec![p("m_payload", -0.5 * m1, 2.0 * m1, 1e-5 * m1)],
            starts: vec![vec![base.get("m_payload")], vec![base.get("m_payload") + 0.1 * m1]],
            lm_runs: 1,
            refits: "none",
        },
    ];
    // The sensor and amplifier effects: one parameter each (see docs/diagnosis.md for why
    // the gains and offsets are separate effects).
    let fin = |x: f64, dflt: f64| if x.is_finite() { x } else { dflt };
    let gain_param = |name: &'static str| p(name, 0.5, 2.0, 1e-5);
    let gain_starts = |g: f64, b: f64| vec![vec![fin(g, b).clamp(0.5, 2.0)], vec![b]];
    // One parameter, set directly, with its unit.
    let direct = |effect: &'static str, param: Param, unit: &'static [&'static str], starts: Vec<Vec<f64>>, refits: &'static str| {
        Candidate { effect, variant: "", kind: Kind::Direct(unit), params: vec![param], starts, lm_runs: 1, refits }
    };
    v.extend([
        direct(
            "accel_bias",
            p("accel_bias", -2.0, 2.0, 1e-5),
            &["m/s2"],
            vec![vec![fin(g.sensor.accel_bias, 0.0).clamp(-2.0, 2.0)], vec![base.get("accel_bias")]],
            "none",
        ),
        direct("accel_gain", gain_param("accel_gain"), &["1"], gain_starts(g.sensor.accel_gain, base.get("accel_gain")), "none"),
        direct("hall_gain", gain_param("hall_gain"), &["1"], gain_starts(g.sensor.hall_gain, base.get("hall_gain")), "none"),
        direct(
            "hall_offset",
            p("hall_offset", -0.1, 0.1, 1e-7),
            &["T"],
            vec![vec![fin(g.sensor.hall_offset, 0.0).clamp(-0.1, 0.1)], vec![base.get("hall_offset")]],
            "none",
        ),
        direct(
            "gap_sensor_gain",
            gain_param("gap_sensor_gain"),
            &["1"],
            gain_starts(g.sensor.gap_gain, base.get("gap_sensor_gain")),
            "none (the gap sensor's bias is kept)",
        ),
        direct(
            "amplifier_lag",
            p("amp_tau", 0.0, 5e-3, 1e-6),
            &["s"],
            vec![vec![fin(g.sensor.amp_tau, 0.0).clamp(0.0, 5e-3)], vec![3e-4], vec![1e-3], vec![2.5e-3]],
            "none",
        ),
    ]);
    // A logger slower than the control loop logs the voltage as a sample of a faster signal: a
    // lag shorter than half its sample period only smooths the voltage between samples, which
    // the record does not contain (the fast PD's voltage is fitted so at 2–5 kHz with
    // 0.05–0.08 ms). A longer one is: a 0.54 ms lag at 2 kHz screens at 0.45 ms.
    // And never below [`SMOOTHING_LAG_MAX`] there.
    if super::shoot::slower_than_the_loop(rec.dt) {
        for c in v.iter_mut().filter(|c| c.effect == "amplifier_lag") {
            c.params[0].resolvable = Some((
                (0.5 * rec.dt).max(SMOOTHING_LAG_MAX),
                "shorter than half the logger's sample period (or 0.25 ms): not resolvable from a log slower than the control loop",
            ));
        }
    }
    for c in v.iter_mut().filter(|c| c.effect == "eddy_current") {
        c.params[0].resolvable = Some((
            EDDY_SHARE_MIN / r0,
            "an eddy-current branch below 1 % of the coil's resistance: it slows the flux by less than the coil's resistance moves with a few kelvin",
        ));
    }
    if base.get("track_model") as i32 == 1 {
        v.push(Candidate {
            effect: "track_flexibility",
            variant: "stiffness",
            kind: Kind::Direct(&["N/m", "1"]),
            params: vec![p("k_t", TRACK_STIFFNESS_RANGE.0 * kt, TRACK_STIFFNESS_RANGE.1 * kt, 1e-5 * kt), p("zeta_t", 0.0, 0.5, 1e-5)],
            starts: vec![vec![kt, base.get("zeta_t")], vec![0.8 * kt, 0.05], vec![1.25 * kt, 0.05]],
            lm_runs: 1,
            refits: "replaces k_t and zeta_t",
        });
    }
    if base.get("track_model") as i32 != 2 && base.get("f_mode2") == 0.0 {
        // A second mode adds static compliance; with an elastic first mode its stiffness is
        // refitted too (starts: k_t kept, and k_t lowered to keep the total compliance).
        let elastic = base.get("track_model") as i32 == 1;
        let mut starts = Vec::new();
        for f in [20.0, 28.0, 38.0, 50.0, 65.0, 85.0, 110.0, 150.0] {
            for m in [3.0, 8.0, 20.0] {
                let c2 = 1.0 / (m * (2.0 * std::f64::consts::PI * f).powi(2));
                if elastic {
                    starts.push(vec![f, m, 0.03, kt]);
                    if 1.0 / kt > c2 {
                        starts.push(vec![f, m, 0.03, 1.0 / (1.0 / kt - c2)]);
                    }
                } else {
                    starts.push(vec![f, m, 0.03]);
                }
            }
        }
        starts.push(if elastic { vec![300.0, 100.0, 0.03, kt] } else { vec![300.0, 100.0, 0.03] });
        let mut params = vec![p("f_mode2", 5.0, 400.0, 1e-3), p("m_mode2", 0.2, 200.0, 1e-3), p("zeta_mode2", 1e-3, 0.5, 1e-5)];
        if elastic {
            params.push(p("k_t", 0.2 * kt, 5.0 * kt, 1e-5 * kt));
        }
        v.push(Candidate {
            effect: "track_flexibility",
            variant: "mode2",
            kind: Kind::TrackMode2,
            params,
            starts,
            lm_runs: 2,
            refits: if elastic {
                "adds a second track mode and refits k_t (the static compliance is shared)"
            } else {
                "adds a second track mode"
            },
        });
    }
    v
}
