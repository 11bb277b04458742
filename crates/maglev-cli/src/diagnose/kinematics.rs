//! The accelerometer against the magnet's measured position, without any model.
//!
//! The magnet's position is the gap plus the track's displacement at the magnet
//! (`z_m = δ + z_track`, downward positive as everywhere). Its second difference over `L`
//! samples is exactly the triangular sum of its one-sample second differences,
//!
//! `z_m[k+L] − 2 z_m[k] + z_m[k−L] = Σ_{|j|<L} (L − |j|) Δ² z_m[k+j] ≈ Δt² Σ_{|j|<L} (L − |j|) a[k+j]`,
//!
//! so the accelerometer's triangular sum over `±L` samples and the position's curvature over
//! the same span are one quantity measured twice: by the accelerometer, and by the gap and
//! track sensors. Their ratio is the accelerometer's gain over the position sensors' — no
//! force law, coil, voltage or flux enters it, so it tells the sensors' effects apart from
//! every effect of the plant, whatever the logger's rate and the firmware (where the flux is
//! held to a noisy Hall reading, the model's predicted acceleration carries three times the
//! accelerometer's noise; the curvature over 40 ms does not).
//!
//! The sensors' effects are not told apart from each other: the ratio is an accelerometer
//! gain's, a gap-sensor gain's (on the gap's part of the position), and, as most of the
//! ratio's evidence is the magnet's motion after the set-point's steps, where the curvature
//! changes within a span, a delay of the gap reading's too (shifted 1.25 ms earlier, the
//! reading of an accelerometer gain of 1.081 under the shipped FL at 2 kHz gave 1.011; a
//! delay of 0.75 ms at 2 kHz, 1.065 unshifted). It is reported beside the relations
//! (`localize`), where the diagnosis's answer tells which.

use super::record::Record;
use super::shoot::Model;
use super::signal::{rms_about, sd_of};

/// Half-span of the comparison [s]: the curvature of the position over ±40 ms (the gap
/// sensor's noise divided by the span squared is about 1 mm/s², the set-point's steps move
/// the magnet by some 100 mm/s² over it). Over ±20 ms the ratio came out 2–23 % above 1 on
/// the sweeps' records of a gap-sensor delay of 0.6–1.2 ms (the closed loop's fast content,
/// which the delay shifts against the accelerometer, passes a shorter span); over ±40 ms at
/// most 1.107 there, and within 2.3 % of 1 (2.8 standard errors) on 177 effect-free records
/// of every firmware at 1–10 kHz with the track's displacement, every accelerometer gain
/// (102 records, 0.86–1.14) at least 5 % and 9.6 standard errors from 1 and within 2.4 % of
/// its value.
pub const KINEMATICS_SPAN: f64 = 0.04;
/// Points whose residual is beyond this many robust standard deviations (1.4826 MAD) are
/// left out as outliers: a weight's impact is an acceleration too short for a slow logger's
/// samples of the accelerometer, which the positions still see.
pub const KINEMATICS_OUTLIER: f64 = 5.0;
/// Fewer points than this: no comparison.
pub const KINEMATICS_MIN_POINTS: usize = 50;
/// Where the accelerometer's gain is not fitted (the flux held to the Hall reading), a ratio
/// at least this many standard errors ...
pub const POINTS_TO_GAIN_Z: f64 = 6.0;
/// ... and this far (relative) from the model's points to an accelerometer gain in the report
/// (on the sweeps' effect-free records at most 2.8 standard errors and 2.3 %; every
/// accelerometer gain at least 9.6 and 5 %).
pub const POINTS_TO_GAIN_STEP: f64 = 0.04;

/// A fitted accelerometer gain at least [`POINTS_TO_GAIN_Z`] standard errors and this far
/// (relative) from the ratio is one the ratio contradicts ([`Kinematics::contradicts`]): smaller
/// than the pointer's step, as it is judged only where the ratio is not decisive against the
/// base model's gain (the sweeps' effect-free records: at most 2.3 % from 1, the fast PD's within
/// 0.1 % at a standard error of 0.06 %).
pub const CONTRADICTS_STEP: f64 = 0.015;

/// The accelerometer's reading over the curvature of the magnet's measured position.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Kinematics {
    /// The ratio (the accelerometer's gain over the position sensors', the base model's
    /// gap sensor and accelerometer bias inverted).
    pub gain: f64,
    /// Its standard error.
    pub se: f64,
    /// The base model's value of the ratio: its accelerometer gain.
    pub base: f64,
    /// Points compared (every `2 L` samples: independent spans) and those left out as outliers.
    pub points: usize,
    pub outliers: usize,
    /// The half-span [s].
    pub span: f64,
}

impl Kinematics {
    /// How many standard errors the ratio is from the base model's.
    pub fn z(&self) -> f64 {
        (self.gain - self.base) / self.se
    }

    /// Decisive for an accelerometer gain other than the model's ([`POINTS_TO_GAIN_Z`],
    /// [`POINTS_TO_GAIN_STEP`]).
    pub fn decisive(&self) -> bool {
        self.decisive_against(self.base)
    }

    /// ... other than `gain` (another model's).
    pub fn decisive_against(&self, gain: f64) -> bool {
        self.beyond(gain, POINTS_TO_GAIN_STEP)
    }

    /// Whether the ratio contradicts a fitted gain ([`CONTRADICTS_STEP`]).
    pub fn contradicts(&self, gain: f64) -> bool {
        self.beyond(gain, CONTRADICTS_STEP)
    }

    /// At least [`POINTS_TO_GAIN_Z`] standard errors and `step` (relative) from `gain`.
    fn beyond(&self, gain: f64, step: f64) -> bool {
        ((self.gain - gain) / self.se).abs() >= POINTS_TO_GAIN_Z && (self.gain / gain - 1.0).abs() >= step
    }
}

/// A held-out part's ratio confirms the fitting part's ([`KinematicGain::names`]) at least
/// this many standard errors from the model's gain, on the same side ...
pub const HOLD_Z: f64 = 4.0;
/// ... and within this many standard errors of their difference of the fitting part's.
pub const AGREE_SE: f64 = 3.0;
/// The held-out part's comparison needs this many points (its 30 % of an 11 s record at 5 kHz
/// has 42; [`KINEMATICS_MIN_POINTS`] for the whole record or the fitting part).
pub const HOLD_MIN_POINTS: usize = 25;

/// The kinematics on the diagnosis's fitting and held-out parts: the ratio fitted on the
/// fitting part and tested on the held-out part names the accelerometer's gain the way the
/// shooting names an effect of the plant (its line predicts the held-out part's curvature from
/// the accelerometer better than the model's gain does) — where the shooting cannot: the flux
/// held to the Hall reading (its prediction of the acceleration carries the Hall noise, and a
/// gain that fits the accelerometer worsens it; the gain is not fitted there), or a slow logger
/// whose unlogged voltage a fitted gain attenuates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KinematicGain {
    /// The ratio on the fitting part (the value named) and on the held-out part.
    pub fit: Kinematics,
    pub hold: Kinematics,
    /// Normalized RMS of the held-out part's curvature less its prediction from the
    /// accelerometer (the held-out points its own fit keeps, over their standard deviation):
    /// with the model's gain (the intercept that fits the fitting part with it), and with the
    /// fitting part's line.
    pub nrmse_before: f64,
    pub nrmse_after: f64,
}

impl KinematicGain {
    /// Whether the record names the fitting part's ratio as the accelerometer's gain: decisive
    /// there against the model's gain ([`Kinematics::decisive`]), the held-out part's at least
    /// [`HOLD_Z`] standard errors from the model's on the same side and within [`AGREE_SE`] of
    /// the fitting part's, and the held-out curvature predicted better.
    pub fn names(&self) -> bool {
        let (f, h) = (&self.fit, &self.hold);
        let agree = (f.gain - h.gain).abs() <= AGREE_SE * f.se.hypot(h.se);
        f.decisive() && h.z().abs() >= HOLD_Z && h.z().signum() == f.z().signum() && agree && self.nrmse_after < self.nrmse_before
    }
}

/// [`KinematicGain`] of the model `m` on a record whose first `n_fit` samples are fitted (`None`
/// where either part has too few points: [`KINEMATICS_MIN_POINTS`], [`HOLD_MIN_POINTS`]).
pub fn kinematic_gain(rec: &Record, m: &Model, n_fit: usize) -> Option<KinematicGain> {
    let (fit_points, hold_points) = (points(rec, m, 0, n_fit)?, points(rec, m, n_fit, rec.len())?);
    let (fit_line, hold_line) = (robust_line(&fit_points, KINEMATICS_MIN_POINTS)?, robust_line(&hold_points, HOLD_MIN_POINTS)?);
    // The model's gain, with the intercept that fits the fitting part with it.
    let b0 = 1.0 / m.accel.gain;
    let c0 = kept(&fit_points, &fit_line.keep).map(|(d, w)| d - b0 * w).sum::<f64>() / fit_line.kept() as f64;
    let (held, keep) = (&hold_points, &hold_line.keep);
    let sd = sd_of(kept(held, keep));
    Some(KinematicGain {
        fit: fit_line.kinematics(m, rec, fit_points.len()),
        hold: hold_line.kinematics(m, rec, hold_points.len()),
        nrmse_before: rms_about(kept(held, keep), (c0, b0)) / sd,
        nrmse_after: rms_about(kept(held, keep), (fit_line.c, fit_line.b)) / sd,
    })
}

/// A delay of the gap reading the kinematics confirm ([`DelayShift::confirms`]) brings the
/// curvature's normalized RMS about the accelerometer's line down to at most this fraction of
/// the reference delay's, on the fitting part and on the held-out part.
pub const DELAY_SHRINK: f64 = 0.95;
/// ... and is at least this long [s] beyond the reference: shorter shifts move the ratio of
/// effect-free records by as much (a shift of 0.1 ms lowered both parts' normalized RMS by
/// up to 7 % on the sweep's effect-free records).
pub const DELAY_CONFIRM_MIN: f64 = 3e-4;

/// The kinematics with the gap read at a fitted delay against a reference delay: a delay of the
/// reading moves the position's curvature against the accelerometer's sums in time, which no
/// effect of the plant does (the set-point's steps and a weight's impact change the curvature
/// within a span), so the accelerometer predicts the curvature better with the reading taken
/// back by the right delay than without — on the held-out part with the fitting part's line.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DelayShift {
    /// The reference delay and the fitted one [s].
    pub reference: f64,
    pub delay: f64,
    /// Normalized RMS of the curvature less the accelerometer's line (over the standard
    /// deviation of the curvature at the reference delay): the fitting part about its own line,
    /// at each delay, and the held-out part about the fitting part's.
    pub fit_before: f64,
    pub fit_after: f64,
    pub hold_before: f64,
    pub hold_after: f64,
}

impl DelayShift {
    /// Whether the fitted delay predicts the curvature better on both parts by [`DELAY_SHRINK`].
    pub fn confirms(&self) -> bool {
        self.fit_after <= DELAY_SHRINK * self.fit_before && self.hold_after <= DELAY_SHRINK * self.hold_before
    }
}

/// [`delay_shift`] of the model `m`'s own delay against `reference`, where it is at least
/// [`DELAY_CONFIRM_MIN`] longer (`None` otherwise): what a delay named is judged by.
pub fn delay_kinematics(rec: &Record, m: &Model, reference: f64, n_fit: usize) -> Option<DelayShift> {
    (m.sensor.delay >= reference + DELAY_CONFIRM_MIN).then(|| delay_shift(rec, m, reference, m.sensor.delay, n_fit)).flatten()
}

/// The spans of [`delay_shift`] overlap, one every `L / DELAY_STRIDE` samples: the evidence of
/// a delay is the few spans where the curvature changes fast (the set-point's steps), and the
/// independent spans of [`kinematics`] (every `2 L`) catch each step at one place in a span —
/// on the sweep's effect-free records a delay of 0.3 ms lowered one part's normalized RMS by
/// up to 14 % there, and by at most 8 % with the overlapping spans (10 % on 96 such records).
pub const DELAY_STRIDE: usize = 8;

/// [`DelayShift`] of the gap read through the model `m` (its bias and gain; its own delay
/// replaced) at `delay` against `reference` [s], on a record whose first `n_fit` samples are
/// fitted (`None` without the channels or with too few points). The points left out as
/// outliers are those at the reference delay, the same at both.
pub fn delay_shift(rec: &Record, m: &Model, reference: f64, delay: f64, n_fit: usize) -> Option<DelayShift> {
    let reach = reference.max(delay);
    let stride = (span_samples(rec) / DELAY_STRIDE).max(1);
    let (fit, hold) = (spans(rec, m, reach, 0, n_fit, Some(stride))?, spans(rec, m, reach, n_fit, rec.len(), Some(stride))?);
    let (fit0, hold0) = (fit.points(reference), hold.points(reference));
    let keep_fit = robust_line(&fit0, KINEMATICS_MIN_POINTS)?.keep;
    let keep_hold = robust_line(&hold0, HOLD_MIN_POINTS)?.keep;
    let (sd_fit, sd_hold) = (sd_of(kept(&fit0, &keep_fit)), sd_of(kept(&hold0, &keep_hold)));
    // Both parts' normalized RMS about the fitting part's line, with the gap read at one delay.
    let nrmse = |fp: &[(f64, f64)], hp: &[(f64, f64)]| -> Option<(f64, f64)> {
        if fp.len() != keep_fit.len() || hp.len() != keep_hold.len() {
            return None;
        }
        let (c, b, _) = line(fp, &keep_fit)?;
        Some((rms_about(kept(fp, &keep_fit), (c, b)) / sd_fit, rms_about(kept(hp, &keep_hold), (c, b)) / sd_hold))
    };
    let (fit_before, hold_before) = nrmse(&fit0, &hold0)?;
    let (fit_after, hold_after) = nrmse(&fit.points(delay), &hold.points(delay))?;
    Some(DelayShift { reference, delay, fit_before, fit_after, hold_before, hold_after })
}

/// The comparison on a record with the gap, the track's displacement and the accelerometer
/// (`None` without `z_track` or `a_magnet`, or with fewer than [`KINEMATICS_MIN_POINTS`]
/// points), the gap read through the model `m`'s gap sensor (its bias and gain inverted, the
/// reading taken back by its delay: the gap at `t` is the reading at `t + τ`, linear between
/// samples) and the acceleration through its accelerometer's bias. The curvature `d` is regressed on the accelerometer's sum `w`
/// (`d = c + w / k`, the noise in the curvature; the accelerometer's noise in `w` is some
/// 0.1 % of its variance), three times with the outliers of the fit before left out.
pub fn kinematics(rec: &Record, m: &Model) -> Option<Kinematics> {
    let points = points(rec, m, 0, rec.len())?;
    let fit = robust_line(&points, KINEMATICS_MIN_POINTS)?;
    Some(fit.kinematics(m, rec, points.len()))
}

/// The curvature of the measured position and the accelerometer's sum `(d, w)` over the spans
/// (every `2 L` samples: independent) that lie within `[from, to)`.
fn points(rec: &Record, m: &Model, from: usize, to: usize) -> Option<Vec<(f64, f64)>> {
    Some(spans(rec, m, m.sensor.delay, from, to, None)?.points(m.sensor.delay))
}

/// The spans of a comparison and the accelerometer's sum over each, the reading taken back by
/// up to `reach` [s] (the last span ends where the reading at that delay is still in the
/// record).
struct Spans<'a> {
    rec: &'a Record,
    m: &'a Model,
    z: &'a [f64],
    l: usize,
    /// Each span's centre sample and the accelerometer's sum `w` over it.
    centres: Vec<(usize, f64)>,
}

fn spans<'a>(rec: &'a Record, m: &'a Model, reach: f64, from: usize, to: usize, stride: Option<usize>) -> Option<Spans<'a>> {
    let (z, a) = (rec.z_track.as_deref()?, rec.a_magnet.as_ref()?);
    let n = rec.len();
    let l = span_samples(rec);
    let dt2 = rec.dt * rec.dt;
    let last = n.saturating_sub(l + (reach / rec.dt).ceil() as usize + 1).min(to.saturating_sub(l));
    let centres = (from + l..last)
        .step_by(stride.unwrap_or(2 * l))
        .map(|k| (k, (k + 1 - l..k + l).map(|j| (l - j.abs_diff(k)) as f64 * (a[j] - m.accel.bias)).sum::<f64>() * dt2))
        .collect();
    Some(Spans { rec, m, z, l, centres })
}

impl Spans<'_> {
    /// `(d, w)` of every span with the gap read `delay` [s] earlier than the accelerometer (the
    /// gap at `t` is the reading at `t + delay`, linear between samples); the points that are not
    /// finite left out.
    fn points(&self, delay: f64) -> Vec<(f64, f64)> {
        let (rec, n, l) = (self.rec, self.rec.len(), self.l);
        let shift = delay / rec.dt;
        let reading = |k: usize| {
            let x = k as f64 + shift;
            let (i, f) = (x.floor() as usize, x - x.floor());
            rec.gap[i] * (1.0 - f) + rec.gap[(i + 1).min(n - 1)] * f
        };
        let pos = |k: usize| self.m.true_gap(reading(k)) + self.z[k];
        self.centres
            .iter()
            .map(|&(k, w)| (pos(k + l) - 2.0 * pos(k) + pos(k - l), w))
            .filter(|(d, w)| d.is_finite() && w.is_finite())
            .collect()
    }
}

/// The half-span in samples.
fn span_samples(rec: &Record) -> usize {
    ((KINEMATICS_SPAN / rec.dt).round() as usize).max(2)
}

/// A line `d = c + b w` fitted with the outliers left out.
struct Line {
    c: f64,
    b: f64,
    se_b: f64,
    keep: Vec<bool>,
}

impl Line {
    fn kept(&self) -> usize {
        self.keep.iter().filter(|&&k| k).count()
    }

    fn kinematics(&self, m: &Model, rec: &Record, points: usize) -> Kinematics {
        let kept = self.kept();
        Kinematics {
            gain: 1.0 / self.b,
            se: self.se_b / (self.b * self.b),
            base: m.accel.gain,
            points: kept,
            outliers: points - kept,
            span: span_samples(rec) as f64 * rec.dt,
        }
    }
}

/// The least squares line through `points`, three times with the outliers of the fit before
/// left out ([`KINEMATICS_OUTLIER`]); `None` with fewer than `min` kept or a slope that is
/// not positive.
fn robust_line(points: &[(f64, f64)], min: usize) -> Option<Line> {
    if points.len() < min {
        return None;
    }
    let mut keep = vec![true; points.len()];
    let mut fit = line(points, &keep)?;
    for _ in 0..3 {
        let r: Vec<f64> = points.iter().map(|&(d, w)| d - fit.0 - fit.1 * w).collect();
        let limit = KINEMATICS_OUTLIER * super::noise::robust_variance(&r).sqrt();
        keep = r.iter().map(|x| x.abs() <= limit).collect();
        fit = line(points, &keep)?;
    }
    let (c, b, se_b) = fit;
    let l = Line { c, b, se_b, keep };
    (b > 0.0 && l.kept() >= min).then_some(l)
}

/// The points kept.
fn kept<'a>(points: &'a [(f64, f64)], keep: &'a [bool]) -> impl Iterator<Item = (f64, f64)> + Clone + 'a {
    points.iter().zip(keep).filter(|(_, &k)| k).map(|(p, _)| *p)
}

/// Least squares `d = c + b w` over the points kept: `(c, b, se of b)`.
fn line(points: &[(f64, f64)], keep: &[bool]) -> Option<(f64, f64, f64)> {
    let sel = || kept(points, keep);
    let n = sel().count();
    if n < 3 {
        return None;
    }
    let (md, mw) = sel().fold((0.0, 0.0), |(a, b), (d, w)| (a + d, b + w));
    let (md, mw) = (md / n as f64, mw / n as f64);
    let (sww, swd) = sel().fold((0.0, 0.0), |(a, b), (d, w)| (a + (w - mw) * (w - mw), b + (w - mw) * (d - md)));
    if sww <= 0.0 {
        return None;
    }
    let b = swd / sww;
    let c = md - b * mw;
    let s2 = sel().map(|(d, w)| (d - c - b * w).powi(2)).sum::<f64>() / (n - 2) as f64;
    Some((c, b, (s2 / sww).sqrt()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::diagnose::model::PlantParams;

    /// A record of a magnet moving as a sum of sines under a track that moves too, its
    /// accelerometer reading `k` times the magnet's exact acceleration and its gap sensor the gap
    /// of `delay` [s] earlier, with noise on every reading.
    fn sines(k: f64, delay: f64) -> Record {
        let (dt, n) = (5e-4, 40_000);
        let mut rng = crate::diagnose::rng::Rng::new(7);
        let motion = [(2e-4, 3.0), (1e-4, 7.5), (5e-5, 13.0)];
        let position = |t: f64| {
            let (mut zm, mut am) = (0.0, 0.0);
            for (amp, f) in motion {
                let w = 2.0 * std::f64::consts::PI * f;
                zm += amp * (w * t).sin();
                am -= amp * w * w * (w * t).sin();
            }
            // The track follows the magnet's force in part and moves on its own besides (the gap
            // is the magnet's position less the track's).
            let zt = 0.3 * zm + 3e-5 * (2.0 * std::f64::consts::PI * 11.0 * t).cos();
            (zm, am, zt)
        };
        let (mut gap, mut z, mut a) = (Vec::with_capacity(n), Vec::with_capacity(n), Vec::with_capacity(n));
        for j in 0..n {
            let t = j as f64 * dt;
            let (_, am, zt) = position(t);
            let (zm_then, _, zt_then) = position(t - delay);
            gap.push(5e-3 + zm_then - zt_then + 1e-6 * rng.normal());
            z.push(zt + 1e-6 * rng.normal());
            a.push(k * am + 0.02 * rng.normal());
        }
        let time: Vec<f64> = (0..n).map(|j| j as f64 * dt).collect();
        let zeros = vec![0.0; n];
        Record {
            source: "sines".into(),
            dt,
            time,
            gap_ref: zeros.clone(),
            u: zeros.clone(),
            gap,
            b: zeros.clone(),
            i: zeros.clone(),
            f_track: None,
            a_magnet: Some(a),
            z_track: Some(z),
            v_track: None,
        }
    }

    /// The ratio of an accelerometer reading `k` times the motion comes out at `k` within a few
    /// standard errors (the gap alone, without the track's displacement, would not give it).
    #[test]
    fn the_ratio_of_an_accelerometer_reading_more_than_the_motion_is_its_gain() {
        let k = 1.07;
        let mut rec = sines(k, 0.0);
        let n = rec.len();
        let m = PlantParams::base("rig-fitted").unwrap().model().unwrap();
        let kin = kinematics(&rec, &m).expect("the channels are there");
        assert!((kin.gain - k).abs() < 4.0 * kin.se, "{kin:?}");
        assert!(kin.se < 0.01 && kin.se > 1e-4, "{kin:?}");
        assert_eq!(kin.base, 1.0);
        assert!(kin.z() > 5.0, "{kin:?}");
        // Fitted on the first 70 % and held out on the rest, the gain is named there; the
        // held-out curvature is predicted better by its line than by the model's gain.
        let kg = kinematic_gain(&rec, &m, 28_000).expect("both parts have points");
        assert!(kg.names(), "{kg:?}");
        assert!((kg.fit.gain - k).abs() < 4.0 * kg.fit.se && (kg.hold.gain - k).abs() < 4.0 * kg.hold.se, "{kg:?}");
        assert!(kg.nrmse_after < kg.nrmse_before, "{kg:?}");
        // A model with the gain already: nothing to name.
        let mut with_gain = PlantParams::base("rig-fitted").unwrap();
        with_gain.set("accel_gain", k).unwrap();
        let kg = kinematic_gain(&rec, &with_gain.model().unwrap(), 28_000).expect("both parts have points");
        assert!(!kg.names(), "{kg:?}");
        // The gap alone is not the magnet's position: with the track held still the ratio is off.
        rec.z_track = Some(vec![0.0; n]);
        let still = kinematics(&rec, &m).expect("the channels are there");
        assert!((still.gain - k).abs() > 10.0 * kin.se, "{still:?}");
        // Without the track's displacement there is no comparison.
        rec.z_track = None;
        assert!(kinematics(&rec, &m).is_none());
    }

    /// A gap reading 0.8 ms late: the accelerometer predicts the curvature better at that delay
    /// than without it on both parts (confirmed), and on a record without a delay a fitted 0.8 ms
    /// is not confirmed; a shift too short to be told from the kinematics' own scatter is not
    /// judged.
    #[test]
    fn a_delay_of_the_gap_reading_is_confirmed_by_the_kinematics_and_a_spurious_one_is_not() {
        let m = PlantParams::base("rig-fitted").unwrap().model().unwrap();
        let late = sines(1.0, 8e-4);
        let n_fit = 28_000;
        let at = |rec: &Record, d: f64| delay_shift(rec, &m, 0.0, d, n_fit).expect("both parts have points");
        let k = at(&late, 8e-4);
        assert!(k.confirms(), "{k:?}");
        assert!(k.hold_after < 0.5 * k.hold_before && k.fit_after < 0.5 * k.fit_before, "{k:?}");
        // The wrong delay (twice the true one, or half) predicts worse than the true one.
        for d in [4e-4, 1.6e-3] {
            let off = at(&late, d);
            assert!(off.hold_after > k.hold_after && off.fit_after > k.fit_after, "{d}: {off:?} against {k:?}");
        }
        let on_time = sines(1.0, 0.0);
        let k = at(&on_time, 8e-4);
        assert!(!k.confirms(), "{k:?}");
        assert!(k.hold_after > k.hold_before, "{k:?}");
        assert!((at(&on_time, 0.0).hold_after / at(&on_time, 0.0).hold_before - 1.0).abs() < 1e-12);
    }
}
