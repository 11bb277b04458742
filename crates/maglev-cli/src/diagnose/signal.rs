//! Small signal-processing helpers: FFT, Welch power spectral density, cross-correlation.

use rayon::prelude::*;

/// In-place iterative radix-2 FFT of (re, im); the length must be a power of two.
pub fn fft(re: &mut [f64], im: &mut [f64]) {
    let n = re.len();
    assert!(n.is_power_of_two() && im.len() == n);
    let mut j = 0;
    for i in 1..n {
        let mut bit = n >> 1;
        while j & bit != 0 {
            j ^= bit;
            bit >>= 1;
        }
        j |= bit;
        if i < j {
            re.swap(i, j);
            im.swap(i, j);
        }
    }
    let mut len = 2;
    while len <= n {
        let ang = -2.0 * std::f64::consts::PI / len as f64;
        let (wr, wi) = (ang.cos(), ang.sin());
        for start in (0..n).step_by(len) {
            let (mut cr, mut ci) = (1.0, 0.0);
            for k in 0..len / 2 {
                let (a, b) = (start + k, start + k + len / 2);
                let (tr, ti) = (re[b] * cr - im[b] * ci, re[b] * ci + im[b] * cr);
                re[b] = re[a] - tr;
                im[b] = im[a] - ti;
                re[a] += tr;
                im[a] += ti;
                let nr = cr * wr - ci * wi;
                ci = cr * wi + ci * wr;
                cr = nr;
            }
        }
        len <<= 1;
    }
}

/// Hann window of `n` samples and the sum of its squares.
fn hann(n: usize) -> (Vec<f64>, f64) {
    let win: Vec<f64> = (0..n).map(|k| 0.5 - 0.5 * (2.0 * std::f64::consts::PI * k as f64 / n as f64).cos()).collect();
    let u: f64 = win.iter().map(|w| w * w).sum();
    (win, u)
}

/// Periodograms averaged over segments (one-sided, [unit²/Hz]), each with its mean removed, a
/// Hann taper and zero padding to the FFT length `nfft`.
struct Periodogram {
    win: Vec<f64>,
    u: f64,
    dt: f64,
    re: Vec<f64>,
    im: Vec<f64>,
    psd: Vec<f64>,
    count: usize,
}

impl Periodogram {
    fn new(len: usize, nfft: usize, dt: f64) -> Periodogram {
        let (win, u) = hann(len);
        Periodogram { win, u, dt, re: vec![0.0; nfft], im: vec![0.0; nfft], psd: vec![0.0; nfft / 2 + 1], count: 0 }
    }

    fn add(&mut self, seg: &[f64]) {
        let nfft = self.re.len();
        let mean = seg.iter().sum::<f64>() / seg.len() as f64;
        self.re.fill(0.0);
        self.im.fill(0.0);
        for k in 0..seg.len() {
            self.re[k] = (seg[k] - mean) * self.win[k];
        }
        fft(&mut self.re, &mut self.im);
        for k in 0..self.psd.len() {
            let p = (self.re[k] * self.re[k] + self.im[k] * self.im[k]) * self.dt / self.u;
            self.psd[k] += if k == 0 || k == nfft / 2 { p } else { 2.0 * p };
        }
        self.count += 1;
    }

    /// (frequencies [Hz], mean PSD).
    fn finish(mut self) -> (Vec<f64>, Vec<f64>) {
        if self.count > 0 {
            let count = self.count as f64;
            self.psd.iter_mut().for_each(|p| *p /= count);
        }
        let nfft = self.re.len() as f64;
        ((0..self.psd.len()).map(|k| k as f64 / (nfft * self.dt)).collect(), self.psd)
    }
}

/// One-sided Welch PSD of `x` (NaN samples skipped segment-wise) with Hann segments of
/// `nseg` samples (power of two), 50 % overlap. Returns (frequencies [Hz], PSD [unit²/Hz]).
/// White noise of variance σ² has PSD `2 σ² dt`.
pub fn welch(x: &[f64], dt: f64, nseg: usize) -> (Vec<f64>, Vec<f64>) {
    let mut p = Periodogram::new(nseg, nseg, dt);
    let mut start = 0;
    while start + nseg <= x.len() {
        let seg = &x[start..start + nseg];
        if seg.iter().all(|v| v.is_finite()) {
            p.add(seg);
        }
        start += nseg / 2;
    }
    p.finish()
}

/// Averaged periodogram over given segments `[k0, k0 + len)` (the prediction windows): each
/// segment has its mean removed, a Hann taper and zero padding to a power of two. Segments with
/// NaN are skipped. No artefacts from the window boundaries, resolution `1 / (len dt)`.
pub fn segment_psd(x: &[f64], starts: &[usize], len: usize, dt: f64) -> (Vec<f64>, Vec<f64>) {
    let mut p = Periodogram::new(len, len.next_power_of_two(), dt);
    for &k0 in starts {
        if k0 + len > x.len() {
            continue;
        }
        let seg = &x[k0..k0 + len];
        if seg.iter().all(|v| v.is_finite()) {
            p.add(seg);
        }
    }
    p.finish()
}

/// `x` minus its centred moving average over `n` samples (a high-pass that keeps what changes
/// within `n` samples).
pub fn high_pass(x: &[f64], n: usize) -> Vec<f64> {
    let h = n / 2;
    let mut c = vec![0.0; x.len() + 1];
    for (k, v) in x.iter().enumerate() {
        c[k + 1] = c[k] + if v.is_finite() { *v } else { 0.0 };
    }
    (0..x.len())
        .map(|k| {
            let (a, b) = (k.saturating_sub(h), (k + h + 1).min(x.len()));
            x[k] - (c[b] - c[a]) / (b - a) as f64
        })
        .collect()
}

/// Normalized cross-correlation `corr(x[k], y[k − lag])` for lags `-max..=max` step `step`
/// (samples); NaN samples are skipped. Positive lag: x follows y.
pub fn xcorr(x: &[f64], y: &[f64], max: usize, step: usize) -> Vec<(isize, f64)> {
    let n = x.len().min(y.len());
    // Centred once; a pair with a NaN on either side is skipped (its entries zero here and
    // its pair left out of the sums of squares by the masks).
    let centred = |v: &[f64]| -> (Vec<f64>, Vec<f64>) {
        let m = mean_finite(&v[..n]);
        v[..n].iter().map(|v| if v.is_finite() { (v - m, 1.0) } else { (0.0, 0.0) }).unzip()
    };
    let ((a, ma), (b, mb)) = rayon::join(|| centred(x), || centred(y));
    let max = max as isize;
    let lags: Vec<isize> = (-max..=max).step_by(step.max(1)).collect();
    // Blocks of samples, each with every lag (the block's data read once, from cache, for all
    // lags), side by side; their partial sums added in block order (the same result whatever
    // the threads did).
    const BLOCK: usize = 4096;
    let blocks: Vec<Vec<[f64; 3]>> = (0..n.div_ceil(BLOCK))
        .into_par_iter()
        .map(|bi| {
            let (k0, k1) = (bi * BLOCK, ((bi + 1) * BLOCK).min(n));
            lags.iter()
                .map(|&lag| {
                    // Pairs (k, k − lag) with k in the block and k − lag in the record.
                    let lo = (k0 as isize).max(lag).max(0) as usize;
                    let hi = (k1 as isize).min(n as isize + lag).max(lo as isize) as usize;
                    let j0 = (lo as isize - lag) as usize;
                    let len = hi - lo;
                    let (xa, xm) = (&a[lo..hi], &ma[lo..hi]);
                    let (yb, ym) = (&b[j0..j0 + len], &mb[j0..j0 + len]);
                    // Four partial sums (independent chains).
                    let (mut sxy, mut sxx, mut syy) = ([0.0; 4], [0.0; 4], [0.0; 4]);
                    let chunks = len / 4;
                    for c in 0..chunks {
                        for l in 0..4 {
                            let k = 4 * c + l;
                            sxy[l] += xa[k] * yb[k];
                            sxx[l] += xa[k] * xa[k] * ym[k];
                            syy[l] += yb[k] * yb[k] * xm[k];
                        }
                    }
                    for k in 4 * chunks..len {
                        sxy[0] += xa[k] * yb[k];
                        sxx[0] += xa[k] * xa[k] * ym[k];
                        syy[0] += yb[k] * yb[k] * xm[k];
                    }
                    let sum = |s: [f64; 4]| (s[0] + s[1]) + (s[2] + s[3]);
                    [sum(sxy), sum(sxx), sum(syy)]
                })
                .collect()
        })
        .collect();
    lags.iter()
        .enumerate()
        .map(|(li, &lag)| {
            let (mut sxy, mut sxx, mut syy) = (0.0, 0.0, 0.0);
            for blk in &blocks {
                sxy += blk[li][0];
                sxx += blk[li][1];
                syy += blk[li][2];
            }
            (lag, if sxx > 0.0 && syy > 0.0 { sxy / (sxx * syy).sqrt() } else { 0.0 })
        })
        .collect()
}

/// The median of the finite values (the upper one of an even count; 0 when there are none).
pub fn median(mut v: Vec<f64>) -> f64 {
    v.retain(|x| x.is_finite());
    if v.is_empty() {
        return 0.0;
    }
    let m = v.len() / 2;
    *v.select_nth_unstable_by(m, |a, b| a.total_cmp(b)).1
}

pub fn mean_finite(x: &[f64]) -> f64 {
    let (mut s, mut n) = (0.0, 0usize);
    for v in x.iter().filter(|v| v.is_finite()) {
        s += v;
        n += 1;
    }
    if n == 0 {
        0.0
    } else {
        s / n as f64
    }
}

/// Standard deviation of the first coordinate of points `(y, x)` (over their count).
pub fn sd_of(points: impl Iterator<Item = (f64, f64)> + Clone) -> f64 {
    let n = points.clone().count() as f64;
    let mean = points.clone().map(|p| p.0).sum::<f64>() / n;
    (points.map(|p| (p.0 - mean).powi(2)).sum::<f64>() / n).sqrt()
}

/// RMS of points `(y, x)` about the line `y = c + b x`.
pub fn rms_about(points: impl Iterator<Item = (f64, f64)> + Clone, (c, b): (f64, f64)) -> f64 {
    let n = points.clone().count() as f64;
    (points.map(|(y, x)| (y - c - b * x).powi(2)).sum::<f64>() / n).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn welch_of_a_sine_peaks_at_its_frequency_and_white_noise_is_flat() {
        let dt = 1e-4;
        let x: Vec<f64> = (0..40000).map(|k| (2.0 * std::f64::consts::PI * 123.0 * k as f64 * dt).sin()).collect();
        let (f, p) = welch(&x, dt, 4096);
        let k = (0..p.len()).max_by(|&a, &b| p[a].partial_cmp(&p[b]).unwrap()).unwrap();
        assert!((f[k] - 123.0).abs() < 3.0, "peak at {}", f[k]);
        // Parseval: the PSD integrates to the variance 1/2.
        let var: f64 = p.iter().sum::<f64>() * (f[1] - f[0]);
        assert!((var - 0.5).abs() < 0.02, "{var}");
        let mut s = 1u64;
        let noise: Vec<f64> = (0..40000)
            .map(|_| {
                s ^= s << 13;
                s ^= s >> 7;
                s ^= s << 17;
                (s as f64 / u64::MAX as f64 - 0.5) * 12f64.sqrt()
            })
            .collect();
        let (_, p) = welch(&noise, dt, 1024);
        let mean = p[10..500].iter().sum::<f64>() / 490.0;
        assert!((mean / (2.0 * dt) - 1.0).abs() < 0.1, "{}", mean / (2.0 * dt));
        // The window periodogram has the same white level.
        let starts: Vec<usize> = (0..199).map(|k| k * 200).collect();
        let (_, p) = segment_psd(&noise, &starts, 200, dt);
        let mean = p[3..120].iter().sum::<f64>() / 117.0;
        assert!((mean / (2.0 * dt) - 1.0).abs() < 0.1, "{}", mean / (2.0 * dt));
    }

    #[test]
    fn xcorr_finds_a_shift() {
        let y: Vec<f64> = (0..2000).map(|k| ((k * 7919) % 1000) as f64).collect();
        let x: Vec<f64> = (0..2000).map(|k| if k >= 5 { y[k - 5] } else { 0.0 }).collect();
        let c = xcorr(&x, &y, 20, 1);
        let best = c.iter().max_by(|a, b| a.1.partial_cmp(&b.1).unwrap()).unwrap();
        assert_eq!(best.0, 5);
    }

    /// The correlation at every lag is the definition's, pair by pair (NaN pairs skipped), on
    /// series with gaps at both ends and inside.
    #[test]
    fn xcorr_is_the_pairwise_definition_with_gaps() {
        // Shorter than a block, and over several blocks with lags across their edges.
        for (n, max, step) in [(1003, 40, 3), (10_007, 300, 7)] {
            let mut x: Vec<f64> = (0..n).map(|k| ((k * 7919) % 1009) as f64 * 1e-3 + (k as f64 * 0.05).sin()).collect();
            let mut y: Vec<f64> = (0..n).map(|k| ((k * 104_729) % 997) as f64 * 1e-3 - (k as f64 * 0.03).cos()).collect();
            for k in [0, 1, 400, 401, 402, n - 1] {
                x[k] = f64::NAN;
            }
            for k in [3, 700, 999, n - 5] {
                y[k] = f64::NAN;
            }
            let (mx, my) = (mean_finite(&x), mean_finite(&y));
            for (lag, r) in xcorr(&x, &y, max, step) {
                let (mut sxy, mut sxx, mut syy) = (0.0, 0.0, 0.0);
                for k in 0..n as isize {
                    let j = k - lag;
                    if j < 0 || j >= n as isize {
                        continue;
                    }
                    let (a, b) = (x[k as usize] - mx, y[j as usize] - my);
                    if a.is_finite() && b.is_finite() {
                        sxy += a * b;
                        sxx += a * a;
                        syy += b * b;
                    }
                }
                let want = sxy / (sxx * syy).sqrt();
                assert!((r - want).abs() < 1e-12, "n {n}, lag {lag}: {r} vs {want}");
            }
        }
    }
}
