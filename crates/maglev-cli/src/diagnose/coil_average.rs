//! The coil's equation averaged over long spans: the coil's resistance where the shooting
//! cannot see it.
//!
//! Eq (3), `u = R i + N S dB/dt`, averaged over a span of length `T` from `t0`:
//!
//! `ū − N S (B(t0 + T) − B(t0)) / T = R ī`,
//!
//! with the current `i` the coil's terminal current (the eddy currents' branch included, as
//! the record logs it). Where a flux loop runs between the logger's samples (the shipped FL
//! below 10 kHz), the shooting holds the model's flux to the Hall reading
//! ([`super::shoot::Data::hold_flux`]): between the samples the voltage is the one that drives
//! the flux to the next reading, so the coil's resistance enters no prediction and is not
//! fitted. The logged voltage is then a sample of a signal faster than the logger, but over a
//! span of many samples its mean is the mean voltage (the loop's fast swing averages out), the
//! flux hardly moves (the set-point's steps aside, which the flux term carries), and the mean
//! current against the mean voltage reads the resistance. No force law, gap sensor or track
//! enters it, and of the library's effects only the resistance changes it: the amplifier's lag
//! and the eddy currents move the voltage and the current within a span, the magnetic circuit's
//! effects (core reluctance, saturation, leakage) the current a flux needs, none the balance of
//! eq (3).

use super::record::Record;
use super::shoot::Model;
use super::signal::{rms_about, sd_of};

/// Length of a span [s]: 100 ms, some 6 periods of the slowest closed-loop motion. Over 20 ms
/// spans the eddy currents' records read the resistance up to 3.2 standard errors high (their
/// branch's current lags the voltage within a span); over 100 ms within 1.2 on the sweeps' 8
/// such records of the shipped FL at 1–2 kHz.
pub const COIL_SPAN: f64 = 0.1;
/// Each part's estimate needs this many spans (a 30 % held-out part of an 18 s record has 54).
pub const COIL_MIN_SPANS: usize = 20;
/// The averaged coil equation names the resistance where the fitting part's estimate and the
/// held-out part's are each at least this many standard errors from the model's, on the same
/// side: on the sweeps' 60 effect-free and other effects' records of the shipped FL at 1–5 kHz
/// the largest was 2.5 (their standard errors are those of the spans' scatter and came out
/// calibrated there: the estimates' spread about 3.3 Ω matched them).
pub const COIL_Z: f64 = 4.0;
/// ... and within this many standard errors of their difference of each other.
pub const COIL_AGREE_SE: f64 = 3.0;

/// The resistance the averaged coil equation reads on one part of the record.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Resistance {
    /// Least squares estimate [Ω] and its standard error (from the spans' scatter about it).
    pub r: f64,
    pub se: f64,
    /// The model's resistance [Ω].
    pub model: f64,
    /// Spans used.
    pub spans: usize,
}

impl Resistance {
    /// Standard errors from the model's resistance.
    pub fn z(&self) -> f64 {
        (self.r - self.model) / self.se
    }
}

/// The averaged coil equation on the diagnosis's fitting and held-out parts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CoilAverage {
    pub fit: Resistance,
    pub hold: Resistance,
    /// Normalized RMS of the held-out spans' balance `ū − N S ΔB/T − R ī` over the standard
    /// deviation of `ū − N S ΔB/T`: with the model's resistance, and with the fitting part's.
    pub nrmse_before: f64,
    pub nrmse_after: f64,
}

impl CoilAverage {
    /// What it reads, in words (for the answer's reason and the report).
    pub fn reading(&self) -> String {
        let (f, h) = (&self.fit, &self.hold);
        format!(
            "R = {:.4} ± {:.4} Ohm on the fitting part ({:+.1} standard errors from the model's {:.4}) and {:.4} ± {:.4} held out, whose balance the fitting part's value predicts at a normalized RMS of {:.3} ({:.3} with the model's)",
            f.r,
            f.se,
            f.z(),
            f.model,
            h.r,
            h.se,
            self.nrmse_after,
            self.nrmse_before
        )
    }

    /// Whether the record names the fitting part's resistance: both parts at least [`COIL_Z`]
    /// standard errors from the model's on the same side, within [`COIL_AGREE_SE`] of each
    /// other, and the held-out balance predicted better with it.
    pub fn names(&self) -> bool {
        let (f, h) = (&self.fit, &self.hold);
        let agree = (f.r - h.r).abs() <= COIL_AGREE_SE * f.se.hypot(h.se);
        f.z().abs() >= COIL_Z && h.z().abs() >= COIL_Z && f.z().signum() == h.z().signum() && agree && self.nrmse_after < self.nrmse_before
    }
}

/// One span's mean current [A] and the mean voltage less the flux's term [V] (eq 3 averaged).
fn span_balance(rec: &Record, m: &Model, k: usize, len: usize) -> (f64, f64) {
    let mean = |x: &[f64]| x[k..k + len].iter().sum::<f64>() / len as f64;
    let flux = m.rig.n_turns * m.rig.s_m2 * (m.true_b(rec.b[k + len]) - m.true_b(rec.b[k])) / (len as f64 * rec.dt);
    (mean(&rec.i), mean(&rec.u) - flux)
}

/// The spans' balances over samples `[from, to)`.
fn balances(rec: &Record, m: &Model, from: usize, to: usize) -> Vec<(f64, f64)> {
    let len = ((COIL_SPAN / rec.dt).round() as usize).max(1);
    (from..).step_by(len).take_while(|&k| k + len < to.min(rec.len())).map(|k| span_balance(rec, m, k, len)).collect()
}

/// The least squares resistance through the origin of the balances (`None` with fewer than
/// [`COIL_MIN_SPANS`] or no current).
fn resistance(p: &[(f64, f64)], model: f64) -> Option<Resistance> {
    if p.len() < COIL_MIN_SPANS {
        return None;
    }
    let sxx: f64 = p.iter().map(|(x, _)| x * x).sum();
    if !(sxx > 0.0) {
        return None;
    }
    let r = p.iter().map(|(x, y)| x * y).sum::<f64>() / sxx;
    let s2 = p.iter().map(|(x, y)| (y - r * x).powi(2)).sum::<f64>() / (p.len() - 1) as f64;
    let se = (s2 / sxx).sqrt();
    (r.is_finite() && se > 0.0).then_some(Resistance { r, se, model, spans: p.len() })
}

/// Normalized RMS of the balances about `R ī` over their standard deviation.
fn nrmse(p: &[(f64, f64)], r: f64) -> f64 {
    let yx = || p.iter().map(|&(x, y)| (y, x));
    rms_about(yx(), (0.0, r)) / sd_of(yx())
}

/// [`CoilAverage`] of the model `m` (its coil and Hall sensor) on a record whose first `n_fit`
/// samples are fitted (`None` where either part has too few spans).
pub fn coil_average(rec: &Record, m: &Model, n_fit: usize) -> Option<CoilAverage> {
    let (fit_p, hold_p) = (balances(rec, m, 0, n_fit), balances(rec, m, n_fit, rec.len()));
    let (fit, hold) = (resistance(&fit_p, m.rig.r_ohm)?, resistance(&hold_p, m.rig.r_ohm)?);
    Some(CoilAverage { fit, hold, nrmse_before: nrmse(&hold_p, m.rig.r_ohm), nrmse_after: nrmse(&hold_p, fit.r) })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::diagnose::model::PlantParams;
    use crate::diagnose::rng::Rng;

    /// A record whose coil obeys eq (3) with resistance `r`: a slow current and flux, and a
    /// voltage that swings ±10 V (the sign at random) from sample to sample about the one eq (3)
    /// needs (a flux loop faster than the logger), plus sensor noise.
    fn coil_record(r: f64, m: &Model) -> Record {
        let (dt, n) = (5e-4, 36_000);
        let mut rng = Rng::new(7);
        let ns = m.rig.n_turns * m.rig.s_m2;
        let b = |t: f64| 0.15 + 0.01 * (2.0 * std::f64::consts::PI * 0.7 * t).sin();
        let db = |t: f64| 0.01 * 2.0 * std::f64::consts::PI * 0.7 * (2.0 * std::f64::consts::PI * 0.7 * t).cos();
        let i = |t: f64| 1.46 + 0.1 * (2.0 * std::f64::consts::PI * 0.3 * t).sin();
        let time: Vec<f64> = (0..n).map(|k| k as f64 * dt).collect();
        // The voltage over each sample period is its mean.
        let u: Vec<f64> =
            time.iter().map(|&t| r * i(t + dt / 2.0) + ns * db(t + dt / 2.0) + 10.0 * rng.sign() + 0.5 * rng.normal()).collect();
        Record {
            source: "coil".into(),
            dt,
            u,
            gap: vec![5e-3; n],
            gap_ref: vec![5e-3; n],
            b: time.iter().map(|&t| b(t) + 1e-3 * rng.normal()).collect(),
            i: time.iter().map(|&t| i(t) + 0.01 * rng.normal()).collect(),
            f_track: None,
            a_magnet: None,
            z_track: None,
            v_track: None,
            time,
        }
    }

    #[test]
    fn the_mean_voltage_against_the_mean_current_is_the_coils_resistance() {
        let m = PlantParams::base("rig-fitted").unwrap().model().unwrap();
        let n_fit = 25_200;
        // A resistance 10 % above the model's is read on both parts and named.
        let rec = coil_record(1.1 * m.rig.r_ohm, &m);
        let c = coil_average(&rec, &m, n_fit).expect("both parts have spans");
        for part in [c.fit, c.hold] {
            assert!((part.r / (1.1 * m.rig.r_ohm) - 1.0).abs() < 4.0 * part.se / part.r, "{part:?}");
            assert!(part.z() > COIL_Z, "{part:?}");
        }
        assert!(c.names(), "{c:?}");
        // The model's own resistance is not named.
        let c = coil_average(&coil_record(m.rig.r_ohm, &m), &m, n_fit).unwrap();
        assert!(!c.names() && c.fit.z().abs() < 3.0 && c.hold.z().abs() < 3.0, "{c:?}");
    }
}
