//! The noise model of a channel, estimated from the record itself.
//!
//! Real gap and Hall sensors deliver noise that is not white (the sensor electronics
//! low-pass it), and at a logger slower than the control loop the plant is driven between
//! samples by a voltage the log does not show, which makes the prediction of the flux and the
//! current wander. A channel's noise is therefore modelled as
//!
//! - measurement noise: first order (AR(1) at the sample rate), `n_k = a n_(k−1) + e_k`,
//!   standard deviation `σ` (white when `a = 0`; corner frequency `−ln(a)/(2π Δt)`), plus
//! - a random walk from the start of each prediction window with increment variance `q` per
//!   second (the unlogged part of the input; 0 when the log holds every change of `u`).
//!
//! Both are estimated from third differences `Δ³_L r_k = r_(k+3L) − 3 r_(k+2L) + 3 r_(k+L) − r_k`
//! at spacings `L = 1, 2, …` samples. A third difference removes everything up to a quadratic
//! trend, so what a model gets wrong (smooth over milliseconds) hardly enters, while the
//! noise does:
//!
//! `Var(Δ³_L) = σ² (20 − 30 a^L + 12 a^(2L) − 2 a^(3L)) + 6 q Δt L`,
//!
//! (the AR(1) autocovariance `σ² a^|j|` summed with the weights 1, −3, 3, −1; a random walk's
//! third difference is the second difference of its increments, each of variance `q Δt L`).
//! The variances are estimated robustly (median absolute deviation), so transients do not
//! inflate them, and `(σ², q)` is fitted by least squares for each `a` of a grid.
//!
//! The model then weights the comparison: over the points of a prediction window the
//! residuals' covariance is `C_pq = σ² a^|t_p − t_q|/Δt + q min(t_p, t_q)` (`t` from the
//! window's start, where the initial state is refined), and the residuals are whitened by the
//! inverse of its Cholesky factor (generalized least squares). With white measurement noise
//! and no random walk this is division by `σ`, the comparison of the white-noise model.

use rayon::prelude::*;
use serde::Serialize;

/// The noise of one channel (see the module documentation).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ChannelNoise {
    /// Standard deviation of the measurement noise.
    pub sigma: f64,
    /// Its AR(1) coefficient at the sample rate (0: white).
    pub a: f64,
    /// Random-walk increment variance per second [unit²/s].
    pub q: f64,
}

impl ChannelNoise {
    pub fn white(sigma: f64) -> ChannelNoise {
        ChannelNoise { sigma, a: 0.0, q: 0.0 }
    }

    /// Corner frequency of the measurement noise [Hz] (infinite when white).
    pub fn corner(&self, dt: f64) -> f64 {
        if self.a > 0.0 {
            -self.a.ln() / (2.0 * std::f64::consts::PI * dt)
        } else {
            f64::INFINITY
        }
    }

    /// Covariance of the residuals at two points of a window, `p`, `q` samples after its start.
    pub fn covariance(&self, p: usize, q: usize, dt: f64) -> f64 {
        let lag = p.abs_diff(q) as i32;
        let ar = if self.a > 0.0 {
            self.a.powi(lag)
        } else if lag == 0 {
            1.0
        } else {
            0.0
        };
        self.sigma * self.sigma * ar + self.q * dt * p.min(q) as f64
    }

    /// The whitening matrix of residuals at window points `0, stride, 2 stride, …`
    /// (`points` of them): the inverse of the lower Cholesky factor of their covariance,
    /// row-major, lower triangular. `None` when the covariance is not positive definite.
    pub fn whitening(&self, points: usize, stride: usize, dt: f64) -> Option<Vec<f64>> {
        inverse_row_major(&self.factor(points, stride, dt)?)
    }

    /// The lower Cholesky factor of that covariance (`None` where not positive definite).
    pub fn factor(&self, points: usize, stride: usize, dt: f64) -> Option<nalgebra::DMatrix<f64>> {
        let n = points;
        let c = nalgebra::DMatrix::from_fn(n, n, |i, j| self.covariance(i * stride, j * stride, dt));
        Some(c.cholesky()?.l())
    }
}

/// The inverse of a lower triangular factor, row-major (a whitening matrix).
pub fn inverse_row_major(l: &nalgebra::DMatrix<f64>) -> Option<Vec<f64>> {
    let n = l.nrows();
    let inv = l.solve_lower_triangular(&nalgebra::DMatrix::identity(n, n))?;
    Some((0..n * n).map(|k| inv[(k / n, k % n)]).collect())
}

/// `Var(Δ³_L)` of the model for spacing `lag` samples (see the module documentation).
pub fn third_difference_variance(n: &ChannelNoise, lag: usize, dt: f64) -> f64 {
    let al = n.a.powi(lag as i32);
    n.sigma * n.sigma * (20.0 - 30.0 * al + 12.0 * al * al - 2.0 * al * al * al) + 6.0 * n.q * dt * lag as f64
}

/// Robust variance: `(1.4826 MAD)²` (the variance of a normal sample), with the median of the
/// values taken as its centre. The values must be finite. The order statistics are selected
/// on integer keys of the same order as `f64::total_cmp` (the same elements, faster).
pub(crate) fn robust_variance(v: &[f64]) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    let mid = v.len() / 2;
    let mut keys: Vec<i64> = v.iter().map(|x| total_order_key(*x)).collect();
    let med = from_total_order_key(*keys.select_nth_unstable(mid).1);
    // |x − med| ≥ 0: a non-negative float's bits order it.
    let mut dev: Vec<u64> = v.iter().map(|x| (x - med).abs().to_bits()).collect();
    let mad = f64::from_bits(*dev.select_nth_unstable(mid).1);
    (1.482_602_2 * mad).powi(2)
}

/// An integer whose order is `f64::total_cmp`'s (its own transform of the bits).
#[inline]
fn total_order_key(x: f64) -> i64 {
    let b = x.to_bits() as i64;
    b ^ (((b >> 63) as u64) >> 1) as i64
}

/// The float of [`total_order_key`] (the transform is its own inverse).
#[inline]
fn from_total_order_key(k: i64) -> f64 {
    f64::from_bits((k ^ (((k >> 63) as u64) >> 1) as i64) as u64)
}

/// Spacings of the third differences: up to about 2 ms, at least 1 … 4 samples.
pub fn lags(dt: f64) -> Vec<usize> {
    let max = ((2e-3 / dt).round() as usize).max(4);
    (1..=max).collect()
}

/// A logger at the control rate (10 kHz) holds every change of the voltage: no random walk
/// is fitted there (it would compete with strongly low-passed measurement noise).
pub fn random_walk_possible(dt: f64) -> bool {
    super::shoot::slower_than_the_loop(dt)
}

/// Estimate the noise of a channel from `segments` of a series (each contiguous: a whole
/// measured channel, or the residuals of one prediction window) sampled every `dt`.
/// `None` when there are too few differences.
pub fn estimate(segments: &[&[f64]], dt: f64, floor: f64) -> Option<ChannelNoise> {
    let lags = lags(dt);
    let v3: Option<Vec<f64>> = lags
        .par_iter()
        .map(|&l| {
            let mut d: Vec<f64> = Vec::with_capacity(segments.iter().map(|s| s.len()).sum());
            for s in segments {
                if s.len() > 3 * l {
                    let n = s.len() - 3 * l;
                    let (s0, s1, s2, s3) = (&s[..n], &s[l..l + n], &s[2 * l..2 * l + n], &s[3 * l..]);
                    d.extend(s0.iter().zip(s1).zip(s2).zip(s3).map(|(((x0, x1), x2), x3)| x3 - 3.0 * x2 + 3.0 * x1 - x0));
                }
            }
            // NaN where a sample is missing.
            d.retain(|x| x.is_finite());
            (d.len() >= 50).then(|| robust_variance(&d))
        })
        .collect();
    Some(fit(&lags, &v3?, dt, floor, random_walk_possible(dt)))
}

/// Least-squares fit of `(σ², a, q)` to the third-difference variances (relative errors), `a`
/// on a grid, `σ², q ≥ 0` for each. Where that leaves no measurement noise at all (`σ² = 0`:
/// the variances grow with the spacing faster than a random walk's, as those of a signal do
/// that is smooth over a sample but not over `3L` samples, such as a limit cycle of 90 Hz
/// logged at 2 kHz), white noise beside such a signal ([`white_beside_smooth_signal`]) where
/// that fits the variances better.
fn fit(lags: &[usize], v3: &[f64], dt: f64, floor: f64, with_walk: bool) -> ChannelNoise {
    let (s2, err, n) = fit_noise(lags, v3, dt, floor, with_walk);
    if s2 > 0.0 {
        return n;
    }
    match white_beside_smooth_signal(lags, v3, floor) {
        Some((e, w)) if e < err => w,
        _ => n,
    }
}

/// The third difference of a signal smooth over `3L` samples is `L³ Δt³` times its third
/// derivative: its variance grows as `L⁶`. `Var(Δ³_L) = 20 σ² + c L⁶` fitted by least squares
/// (relative errors, `c ≥ 0`): the fit's sum of squared relative errors and white noise of
/// that `σ`, `None` where `σ² ≤ 0`. The noise's
/// colour and a random walk are not told from such a signal over a few spacings (an AR(1)
/// coefficient near 1 imitates it too): the noise is taken as white, the largest `σ` the
/// shortest spacing allows, `v₁ / 20`.
fn white_beside_smooth_signal(lags: &[usize], v3: &[f64], floor: f64) -> Option<(f64, ChannelNoise)> {
    if lags.len() < 2 {
        return None;
    }
    let rows: Vec<(f64, f64, f64)> = lags.iter().zip(v3).map(|(&l, &v)| (20.0, (l as f64).powi(6), v)).collect();
    let (s2, _, err) = nonneg_fit(&rows, true);
    (s2 > 0.0).then(|| (err, ChannelNoise::white(s2.sqrt().max(floor))))
}

/// [`fit`] without the smooth signal: the fitted `σ²` (0 where it came out negative), the sum
/// of squared relative errors and the noise.
fn fit_noise(lags: &[usize], v3: &[f64], dt: f64, floor: f64, with_walk: bool) -> (f64, f64, ChannelNoise) {
    let mut best: Option<(f64, f64, ChannelNoise)> = None;
    for g in 0..=196 {
        let a = g as f64 / 200.0;
        // Model v = s x + q y with x = f(a, L), y = 6 dt L.
        let rows: Vec<(f64, f64, f64)> = lags
            .iter()
            .zip(v3)
            .map(|(&l, &v)| {
                let al = a.powi(l as i32);
                (20.0 - 30.0 * al + 12.0 * al * al - 2.0 * al * al * al, 6.0 * dt * l as f64, v)
            })
            .collect();
        let (s2, q, err) = nonneg_fit(&rows, with_walk);
        let n = ChannelNoise { sigma: s2.sqrt().max(floor), a, q };
        if best.as_ref().is_none_or(|(e, ..)| err < *e) {
            best = Some((err, s2, n));
        }
    }
    let (err, s2, n) = best.expect("a grid point");
    (s2, err, n)
}

/// Least squares of `v = s x + c y` over the rows `(x, y, v)` in relative errors (weights
/// `1/v²`), `s, c ≥ 0` (`c` held at 0 unless `with_y`, or where the two columns are not
/// independent): `(s, c, the sum of squared relative errors)`.
fn nonneg_fit(rows: &[(f64, f64, f64)], with_y: bool) -> (f64, f64, f64) {
    let (mut sxx, mut sxy, mut syy, mut sxv, mut syv) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for &(x, y, v) in rows {
        let w = 1.0 / (v * v).max(1e-300);
        sxx += w * x * x;
        sxy += w * x * y;
        syy += w * y * y;
        sxv += w * x * v;
        syv += w * y * v;
    }
    let det = sxx * syy - sxy * sxy;
    let (mut s, mut c) =
        if with_y && det.abs() > 1e-300 { ((sxv * syy - syv * sxy) / det, (syv * sxx - sxv * sxy) / det) } else { (sxv / sxx, 0.0) };
    if c < 0.0 {
        c = 0.0;
        s = sxv / sxx;
    }
    if s < 0.0 {
        s = 0.0;
        c = if with_y { (syv / syy).max(0.0) } else { 0.0 };
    }
    let err = rows.iter().map(|&(x, y, v)| ((s * x + c * y - v) / v.max(1e-300)).powi(2)).sum();
    (s, c, err)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::diagnose::rng::Rng;

    fn ar1(n: usize, sigma: f64, a: f64, rng: &mut Rng) -> Vec<f64> {
        let mut x = 0.0;
        (0..n)
            .map(|_| {
                x = a * x + (1.0 - a * a).sqrt() * sigma * rng.normal();
                x
            })
            .collect()
    }

    /// White and low-passed noise of known σ, on top of a smooth signal that second
    /// differences would also see: σ and the corner come back.
    #[test]
    fn recovers_sigma_and_corner_of_white_and_coloured_noise() {
        let dt = 1e-4;
        let mut rng = Rng::new(7);
        for (a, sigma) in [(0.0, 3e-6), ((-2.0 * std::f64::consts::PI * 1000.0 * dt).exp(), 3e-6), (0.9, 5e-4)] {
            let noise = ar1(100_000, sigma, a, &mut rng);
            let y: Vec<f64> = noise.iter().enumerate().map(|(k, n)| 5e-3 + 1e-3 * (60.0 * k as f64 * dt).sin() + n).collect();
            let est = estimate(&[&y], dt, 0.0).unwrap();
            assert!((est.sigma / sigma - 1.0).abs() < 0.05, "a = {a}: sigma {} vs {sigma}", est.sigma);
            assert!((est.a - a).abs() < 0.05, "a = {a}: estimated {}", est.a);
            assert!(est.q * 0.02 < 0.05 * sigma * sigma, "a = {a}: random walk {} per s", est.q);
        }
    }

    /// The order statistics on integer keys are those of `f64::total_cmp` (signed values,
    /// both zeros, subnormals), and the robust variance is the definition's by sorting.
    #[test]
    fn robust_variance_is_the_sorted_definition() {
        let mut rng = Rng::new(11);
        let mut v: Vec<f64> = (0..1001).map(|k| rng.normal() * 10f64.powi(k % 7 - 3)).collect();
        v.extend([0.0, -0.0, 5e-324, -5e-324, f64::MAX, -f64::MAX]);
        for x in &v {
            assert_eq!(from_total_order_key(total_order_key(*x)).to_bits(), x.to_bits());
        }
        let mut sorted = v.clone();
        sorted.sort_by(|a, b| a.total_cmp(b));
        let mut keys: Vec<i64> = v.iter().map(|x| total_order_key(*x)).collect();
        keys.sort();
        assert!(keys.iter().zip(&sorted).all(|(k, x)| from_total_order_key(*k).to_bits() == x.to_bits()));
        let mid = v.len() / 2;
        let med = sorted[mid];
        let mut dev: Vec<f64> = v.iter().map(|x| (x - med).abs()).collect();
        dev.sort_by(|a, b| a.total_cmp(b));
        assert_eq!(robust_variance(&v), (1.482_602_2 * dev[mid]).powi(2));
    }

    /// A random walk (the unlogged part of an input) is told from the measurement noise.
    #[test]
    fn recovers_a_random_walk_beside_white_noise() {
        let dt = 5e-4;
        let mut rng = Rng::new(3);
        let q: f64 = 4e-4; // T²/s
        let mut w = 0.0;
        let y: Vec<f64> = (0..40_000)
            .map(|_| {
                w += (q * dt).sqrt() * rng.normal();
                w + 5e-4 * rng.normal()
            })
            .collect();
        let est = estimate(&[&y], dt, 0.0).unwrap();
        assert!((est.sigma / 5e-4 - 1.0).abs() < 0.1, "sigma {}", est.sigma);
        assert!((est.q / q - 1.0).abs() < 0.3, "q {} vs {q}", est.q);
    }

    /// Beside a signal that the third differences do not remove (a limit cycle of 90 Hz and
    /// a 37 Hz swing logged at 2 kHz, which white noise and a random walk fitted alone
    /// explain with no measurement noise at all), the white noise's σ comes back within the
    /// bias of the robust variance on such a mixture (the sinusoid's third differences are not
    /// normal).
    #[test]
    fn white_noise_beside_a_limit_cycle() {
        let dt = 5e-4;
        let mut rng = Rng::new(5);
        let sigma = 5e-4;
        let tau = 2.0 * std::f64::consts::PI;
        let y: Vec<f64> = (0..36_000)
            .map(|k| {
                let t = k as f64 * dt;
                0.09 * (tau * 90.0 * t).sin() + 0.05 * (tau * 37.0 * t + 1.0).sin() + sigma * rng.normal()
            })
            .collect();
        let lags = lags(dt);
        let v3: Vec<f64> = lags
            .iter()
            .map(|&l| {
                robust_variance(
                    &(0..y.len() - 3 * l).map(|k| y[k + 3 * l] - 3.0 * y[k + 2 * l] + 3.0 * y[k + l] - y[k]).collect::<Vec<_>>(),
                )
            })
            .collect();
        assert_eq!(fit_noise(&lags, &v3, dt, 0.0, true).0, 0.0, "white noise and a walk alone leave no measurement noise");
        let est = estimate(&[&y], dt, 0.0).unwrap();
        assert!((est.sigma / sigma - 1.0).abs() < 0.2, "sigma {} vs {sigma}", est.sigma);
        assert_eq!((est.a, est.q), (0.0, 0.0));
    }

    /// The whitening matrix makes the modelled covariance the identity.
    #[test]
    fn whitening_inverts_the_covariance() {
        let n = ChannelNoise { sigma: 2.0, a: 0.6, q: 50.0 };
        let (points, stride, dt) = (6, 3, 1e-3);
        let w = n.whitening(points, stride, dt).unwrap();
        let wm = nalgebra::DMatrix::from_row_slice(points, points, &w);
        let c = nalgebra::DMatrix::from_fn(points, points, |i, j| n.covariance(i * stride, j * stride, dt));
        let id = &wm * c * wm.transpose();
        assert!((id - nalgebra::DMatrix::<f64>::identity(points, points)).abs().max() < 1e-9);
        let white = ChannelNoise::white(2.0).whitening(3, 10, dt).unwrap();
        assert_eq!(white, vec![0.5, 0.0, 0.0, 0.0, 0.5, 0.0, 0.0, 0.0, 0.5]);
    }
}
