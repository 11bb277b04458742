//! Where the base model disagrees with the record: in time, operating region (gap, flux,
//! load), frequency, lag against the inputs, and which physical relation the measured
//! channels violate (equation errors of eq 5, eq 6, the magnet's force balance and the track
//! equation, each in units of its own noise).

use super::kinematics::{kinematics, Kinematics};
use super::record::Record;
use super::shoot::{Channel, Data, Model, Prediction, Setup};
use super::signal;
use maglev_fmu::physics::track::Track;
use maglev_fmu::physics::G;

#[derive(Debug, Clone)]
pub struct Segment {
    pub t0: f64,
    pub t1: f64,
    pub peak_rho: f64,
    pub mean_rho: f64,
}

#[derive(Debug, Clone)]
pub struct Bin {
    pub lo: f64,
    pub hi: f64,
    pub count: usize,
    /// Normalized RMS and mean of each channel's residual (units of its noise σ).
    pub rho: Vec<(Channel, f64)>,
    pub mean: Vec<(Channel, f64)>,
}

#[derive(Debug, Clone)]
pub struct Band {
    pub lo: f64,
    pub hi: f64,
    /// Mean PSD in the band over the white-noise level of a unit-variance residual.
    pub excess: f64,
}

#[derive(Debug, Clone)]
pub struct Relation {
    pub name: &'static str,
    pub equation: &'static str,
    /// RMS and mean of the equation error in units of its noise.
    pub rho: f64,
    pub mean: f64,
    /// Correlation of the equation error with the measured gap.
    pub corr_gap: f64,
    /// Correlation of the equation error with the relation's own terms (the signatures of
    /// the sensor and amplifier effects: e.g. the force balance's with `a_magnet` for an
    /// accelerometer gain, the coil equation's with `Δu` for an amplifier lag).
    pub corr: Vec<(&'static str, f64)>,
    /// Mean normalized equation error per gap bin (bin centre [m], mean).
    pub by_gap: Vec<(f64, f64)>,
}

#[derive(Debug, Clone)]
pub struct Localization {
    /// Per window of the base prediction: centre time [s], normalized RMS.
    pub window_rho: Vec<(f64, f64)>,
    pub channel_rho: Vec<(Channel, f64)>,
    pub dominant: Channel,
    pub segments: Vec<Segment>,
    pub frac_windows_above: f64,
    pub gap_bins: Vec<Bin>,
    pub flux_bins: Vec<Bin>,
    pub load_bins: Vec<Bin>,
    /// (label, bin) for the track loaded by F_track > 0 and not.
    pub f_track_split: Vec<(String, Bin)>,
    pub bands: Vec<(Channel, Vec<Band>)>,
    /// The band of most excess power of the dominant channel.
    pub band: Band,
    /// Cross-correlation of the dominant channel's residual with the inputs: (input, lags [s] and
    /// correlation, lag of the largest |corr| [s], that corr).
    pub xcorr: Vec<(String, Vec<(f64, f64)>, f64, f64)>,
    pub relations: Vec<Relation>,
    /// The accelerometer against the curvature of the magnet's measured position
    /// ([`kinematics`]; `None` without `z_track` or `a_magnet`).
    pub kinematics: Option<Kinematics>,
    pub summary: Vec<String>,
}

/// Threshold of a window that "disagrees" (normalized RMS).
pub const WINDOW_RHO_HIGH: f64 = 2.0;

/// Frequency bands [Hz] of the residual spectrum (the 20 ms windows resolve about 40 Hz).
const BAND_EDGES: [f64; 6] = [0.0, 100.0, 300.0, 1000.0, 3000.0, 1e9];

/// Where the base model's prediction `p` disagrees with the record (`n_fit`: samples of the
/// fitting part).
pub fn localize(d: &Data, m: &Model, p: &Prediction, setup: &Setup, n_fit: usize) -> Localization {
    let rec = d.rec;
    let dt = rec.dt;
    let r: Vec<(Channel, Vec<f64>)> = d.channels.iter().map(|&c| (c, p.normalized(d, c))).collect();
    let channel_rho = channel_rho(&r);
    let dominant = dominant(&channel_rho);
    let window_rho = window_rho(p, setup, dt);
    let (segments, frac_windows_above) = segments(&window_rho, setup, dt);
    let gap_edges = gap_edges(&rec.gap, GAP_BIN);
    let load = magnet_force(rec, m);
    let residual_dominant = &r.iter().find(|(c, _)| *c == dominant).expect("dominant").1;
    // The independent parts side by side.
    let bins = || {
        (bins_by(&r, &rec.gap, &gap_edges), bins_by(&r, &rec.b, &quantile_edges(&rec.b, 5)), bins_by(&r, &load, &quantile_edges(&load, 5)))
    };
    let ((bands, (gap_bins, flux_bins, load_bins)), (xcorr, relations)) = rayon::join(
        || rayon::join(|| bands(&r, p, setup, dt), bins),
        || rayon::join(|| input_lags(rec, residual_dominant, setup), || relations(d, m, &gap_edges)),
    );
    let band = strongest_band(&bands, dominant);
    let mut loc = Localization {
        window_rho,
        channel_rho,
        dominant,
        segments,
        frac_windows_above,
        gap_bins,
        flux_bins,
        load_bins,
        f_track_split: f_track_split(rec, &r),
        bands,
        band,
        xcorr,
        relations,
        kinematics: kinematics(rec, m),
        summary: Vec::new(),
    };
    loc.summary = summary(&loc, p, setup, dt, n_fit);
    loc
}

/// Normalized RMS of each channel's residual over the samples predicted.
fn channel_rho(r: &[(Channel, Vec<f64>)]) -> Vec<(Channel, f64)> {
    r.iter()
        .map(|(c, v)| {
            let f: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
            (*c, (f.iter().map(|x| x * x).sum::<f64>() / f.len().max(1) as f64).sqrt())
        })
        .collect()
}

/// The channel of the largest normalized RMS.
fn dominant(channel_rho: &[(Channel, f64)]) -> Channel {
    channel_rho.iter().max_by(|a, b| a.1.partial_cmp(&b.1).unwrap()).map(|x| x.0).unwrap_or(Channel::Gap)
}

/// Per prediction window: centre time [s], normalized RMS.
fn window_rho(p: &Prediction, setup: &Setup, dt: f64) -> Vec<(f64, f64)> {
    p.starts.iter().zip(&p.eval.window_rho).map(|(&k0, &rho)| ((k0 as f64 + setup.len as f64 / 2.0) * dt, rho)).collect()
}

/// Time segments of consecutive windows above [`WINDOW_RHO_HIGH`], worst first, and the
/// fraction of windows above it.
fn segments(window_rho: &[(f64, f64)], setup: &Setup, dt: f64) -> (Vec<Segment>, f64) {
    let mut segments = Vec::new();
    let mut cur: Option<Segment> = None;
    let half = setup.len as f64 * dt / 2.0;
    let mut above = 0usize;
    for &(t, rho) in window_rho {
        if rho > WINDOW_RHO_HIGH {
            above += 1;
            cur = Some(match cur.take() {
                Some(mut s) if t - half - s.t1 < 1.5 * setup.len as f64 * dt => {
                    let n_old = ((s.t1 - s.t0) / (2.0 * half)).round().max(1.0);
                    s.mean_rho = (s.mean_rho * n_old + rho) / (n_old + 1.0);
                    s.t1 = t + half;
                    s.peak_rho = s.peak_rho.max(rho);
                    s
                }
                Some(s) => {
                    segments.push(s);
                    Segment { t0: t - half, t1: t + half, peak_rho: rho, mean_rho: rho }
                }
                None => Segment { t0: t - half, t1: t + half, peak_rho: rho, mean_rho: rho },
            });
        }
    }
    if let Some(s) = cur {
        segments.push(s);
    }
    segments.sort_by(|a, b| b.peak_rho.partial_cmp(&a.peak_rho).unwrap());
    (segments, above as f64 / window_rho.len().max(1) as f64)
}

/// Gap bin edges every `width` [m] over the measured range (wider where the range would need
/// more than [`MAX_GAP_BINS`]).
pub fn gap_edges(gap: &[f64], width: f64) -> Vec<f64> {
    let gmin = (gap.iter().fold(f64::INFINITY, |a, b| a.min(*b)) / width).floor() * width;
    let gmax = (gap.iter().fold(f64::NEG_INFINITY, |a, b| a.max(*b)) / width).ceil() * width;
    if !(gmax >= gmin) {
        return Vec::new();
    }
    let width = width.max((gmax - gmin) / MAX_GAP_BINS as f64);
    (0..=MAX_GAP_BINS).map(|k| gmin + k as f64 * width).take_while(|e| *e <= gmax + 1e-12).collect()
}

/// The most gap bins tabulated or plotted.
const MAX_GAP_BINS: usize = 200;

/// The localization's gap bins [m].
const GAP_BIN: f64 = 5e-4;

/// The base model's magnet force at the measured flux and gap [N].
fn magnet_force(rec: &Record, m: &Model) -> Vec<f64> {
    (0..rec.len()).map(|k| m.rig.force.force(m.true_b(rec.b[k]), true_gap(rec, m, k))).collect()
}

/// Residuals while the track is loaded by F_track and while not (empty without F_track).
fn f_track_split(rec: &Record, r: &[(Channel, Vec<f64>)]) -> Vec<(String, Bin)> {
    let Some(ft) = rec.f_track_applied() else { return Vec::new() };
    let key: Vec<f64> = ft.iter().map(|f| if *f != 0.0 { 1.0 } else { 0.0 }).collect();
    [("F_track = 0", -0.5, 0.5), ("F_track > 0 (track loaded)", 0.5, 1.5)]
        .into_iter()
        .filter_map(|(label, lo, hi)| bins_by(r, &key, &[lo, hi]).into_iter().next().map(|b| (label.to_string(), b)))
        .collect()
}

/// Excess power of each channel's residual per band of [`BAND_EDGES`] (over white noise of
/// unit variance).
fn bands(r: &[(Channel, Vec<f64>)], p: &Prediction, setup: &Setup, dt: f64) -> Vec<(Channel, Vec<Band>)> {
    let white = 2.0 * dt;
    r.iter()
        .map(|(c, v)| {
            let (f, psd) = signal::segment_psd(v, &p.starts, setup.len, dt);
            let mut b = Vec::new();
            for w in BAND_EDGES.windows(2) {
                let sel: Vec<f64> = f.iter().zip(&psd).filter(|(ff, _)| **ff >= w[0].max(f[1]) && **ff < w[1]).map(|(_, p)| *p).collect();
                if !sel.is_empty() {
                    b.push(Band { lo: w[0], hi: w[1].min(0.5 / dt), excess: sel.iter().sum::<f64>() / sel.len() as f64 / white });
                }
            }
            (*c, b)
        })
        .collect()
}

/// The band of most excess power of the dominant channel.
fn strongest_band(bands: &[(Channel, Vec<Band>)], dominant: Channel) -> Band {
    bands
        .iter()
        .find(|(c, _)| *c == dominant)
        .and_then(|(_, b)| b.iter().max_by(|x, y| x.excess.partial_cmp(&y.excess).unwrap()).cloned())
        .unwrap_or(Band { lo: 0.0, hi: 0.0, excess: 0.0 })
}

/// Cross-correlation of a residual with an input, both already high-passed: (lag [s],
/// correlation) for lags of ±20 ms every 0.5 ms (positive: residual after input).
pub fn lagged_correlation(residual_hp: &[f64], input_hp: &[f64], dt: f64) -> Vec<(f64, f64)> {
    let maxlag = (0.02 / dt).round() as usize;
    let step = ((0.0005 / dt).round() as usize).max(1);
    signal::xcorr(residual_hp, input_hp, maxlag, step).iter().map(|(l, v)| (*l as f64 * dt, *v)).collect()
}

/// The dominant channel's residual against each input: (input, lags, lag of the largest
/// |correlation| [s], that correlation).
fn input_lags(rec: &Record, residual: &[f64], setup: &Setup) -> Vec<(String, Vec<(f64, f64)>, f64, f64)> {
    // Both high-passed (20 ms moving average removed): the lag of what changes within a window,
    // not the common dependence on the operating point.
    let residual_hp = signal::high_pass(residual, setup.len);
    rec.inputs()
        .into_iter()
        .map(|(name, x)| {
            let lags = lagged_correlation(&residual_hp, &signal::high_pass(x, setup.len), rec.dt);
            let best = lags.iter().copied().max_by(|a, b| a.1.abs().partial_cmp(&b.1.abs()).unwrap()).unwrap_or((0.0, 0.0));
            (name.to_string(), lags, best.0, best.1)
        })
        .collect()
}

/// Normalized RMS and mean of every channel's residual per bin of `key` (bins of fewer than
/// 200 samples left out).
fn bins_by(r: &[(Channel, Vec<f64>)], key: &[f64], edges: &[f64]) -> Vec<Bin> {
    let mut out = Vec::new();
    for w in edges.windows(2) {
        let (lo, hi) = (w[0], w[1]);
        let idx: Vec<usize> = (0..key.len()).filter(|&k| key[k] >= lo && key[k] < hi && r[0].1[k].is_finite()).collect();
        if idx.len() < 200 {
            continue;
        }
        let mut rho = Vec::new();
        let mut mean = Vec::new();
        for (c, v) in r {
            let n = idx.len() as f64;
            rho.push((*c, (idx.iter().map(|&k| v[k] * v[k]).sum::<f64>() / n).sqrt()));
            mean.push((*c, idx.iter().map(|&k| v[k]).sum::<f64>() / n));
        }
        out.push(Bin { lo, hi, count: idx.len(), rho, mean });
    }
    out
}

fn quantile_edges(x: &[f64], nbins: usize) -> Vec<f64> {
    let mut v: Vec<f64> = x.iter().copied().filter(|v| v.is_finite()).collect();
    if v.is_empty() {
        return vec![];
    }
    v.sort_by(|a, b| a.partial_cmp(b).unwrap());
    let mut e: Vec<f64> = (0..=nbins).map(|q| v[((q * (v.len() - 1)) / nbins).min(v.len() - 1)]).collect();
    *e.last_mut().unwrap() += 1e-12 * e.last().unwrap().abs().max(1.0);
    e.dedup();
    e
}

fn pearson(a: &[f64], b: &[f64]) -> f64 {
    let idx: Vec<usize> = (0..a.len().min(b.len())).filter(|&k| a[k].is_finite() && b[k].is_finite()).collect();
    if idx.len() < 3 {
        return 0.0;
    }
    let n = idx.len() as f64;
    let ma = idx.iter().map(|&k| a[k]).sum::<f64>() / n;
    let mb = idx.iter().map(|&k| b[k]).sum::<f64>() / n;
    let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
    for &k in &idx {
        sab += (a[k] - ma) * (b[k] - mb);
        saa += (a[k] - ma).powi(2);
        sbb += (b[k] - mb).powi(2);
    }
    if saa > 0.0 && sbb > 0.0 {
        sab / (saa * sbb).sqrt()
    } else {
        0.0
    }
}

/// Equation errors of the individual relations with the base model, per sample (or per
/// integration interval, placed at its start), in units of their noise.
fn relations(d: &Data, m: &Model, gap_edges: &[f64]) -> Vec<Relation> {
    let mut out = vec![flux_relation(d, m, gap_edges), coil_equation(d, m, gap_edges)];
    out.extend(force_balance(d, m, gap_edges));
    out.extend(track_equation(d, m, gap_edges));
    out
}

/// Samples of an integral relation: over `MW` samples (2 ms at 10 kHz), placed at its start.
const MW: usize = 20;

/// The gap the relations use: the measured one through the base model's gap sensor inverted
/// (bias and gain).
fn true_gap(rec: &Record, m: &Model, k: usize) -> f64 {
    m.true_gap(rec.gap[k]).max(1e-6)
}

/// The flux density the relations use: the Hall reading through the base model's Hall
/// sensor inverted (offset and gain).
fn true_b(rec: &Record, m: &Model, k: usize) -> f64 {
    m.true_b(rec.b[k])
}

/// A relation's error `e` at every sample.
fn per_sample(n: usize, e: impl Fn(usize) -> f64) -> (Vec<f64>, Vec<usize>) {
    ((0..n).map(e).collect(), (0..n).collect())
}

/// A relation's error `e` over consecutive intervals of [`MW`] samples (at their starts).
fn per_interval(n: usize, e: impl Fn(usize) -> f64) -> (Vec<f64>, Vec<usize>) {
    let at: Vec<usize> = (0..).map(|j| j * MW).take_while(|k| k + MW < n).collect();
    (at.iter().map(|&k| e(k)).collect(), at)
}

/// RMS, mean, correlation with the gap and mean per gap bin of a relation's errors `e` at
/// samples `at`.
fn relation(
    rec: &Record,
    name: &'static str,
    equation: &'static str,
    (e, at): (Vec<f64>, Vec<usize>),
    gap_edges: &[f64],
    terms: &[(&'static str, &dyn Fn(usize) -> f64)],
) -> Relation {
    let nn = e.len().max(1) as f64;
    let rho = (e.iter().map(|v| v * v).sum::<f64>() / nn).sqrt();
    let mean = e.iter().sum::<f64>() / nn;
    let gaps: Vec<f64> = at.iter().map(|&k| rec.gap[k]).collect();
    let mut by_gap = Vec::new();
    for w in gap_edges.windows(2) {
        let sel: Vec<f64> = e.iter().zip(&gaps).filter(|(_, g)| **g >= w[0] && **g < w[1]).map(|(v, _)| *v).collect();
        if sel.len() >= 20 {
            by_gap.push((0.5 * (w[0] + w[1]), sel.iter().sum::<f64>() / sel.len() as f64));
        }
    }
    let corr = terms
        .iter()
        .map(|(n, f)| {
            let x: Vec<f64> = at.iter().map(|&k| f(k)).collect();
            (*n, pearson(&e, &x))
        })
        .collect();
    Relation { name, equation, rho, mean, corr_gap: pearson(&e, &gaps), corr, by_gap }
}

/// Eq (5): the current the flux and gap need.
fn flux_relation(d: &Data, m: &Model, gap_edges: &[f64]) -> Relation {
    let rec = d.rec;
    let rig = &m.rig;
    let (sg, sb, si) = (d.sigma(Channel::Gap), d.sigma(Channel::B), d.sigma(Channel::I));
    let e = per_sample(rec.len(), |k| {
        let g = true_gap(rec, m, k);
        let b = true_b(rec, m, k);
        let i_m = rig.magnetizing_current(b, g);
        let di_db = i_m / b.abs().max(1e-6);
        let di_dg = 2.0 * i_m / (2.0 * g + rig.l_core);
        let s = (si * si + (di_db * sb).powi(2) + (di_dg * sg).powi(2)).sqrt();
        (rec.i[k] - i_m) / s
    });
    // A Hall gain or gap-sensor gain leaves an error in proportion to the current; a Hall
    // offset or gap-sensor bias one in proportion to the gap or the flux.
    let b = |k: usize| rec.b[k];
    let i = |k: usize| rec.i[k];
    relation(rec, "flux relation", "eq (5): i = 2 gap B / (mu0 N) (with l_core, B_sat of the base)", e, gap_edges, &[("B", &b), ("i", &i)])
}

/// Eq (6) in integral form over 2 ms: N S ΔB = ∫ (u − R i) dt (terminal current).
fn coil_equation(d: &Data, m: &Model, gap_edges: &[f64]) -> Relation {
    let rec = d.rec;
    let rig = &m.rig;
    let (sb, si, su) = (d.sigma(Channel::B), d.sigma(Channel::I), d.sigma_u);
    let ns = rig.n_turns * rig.s_m2;
    let s = ((ns * sb).powi(2) * 2.0 + (rec.dt * (MW as f64).sqrt()).powi(2) * (su * su + (rig.r_ohm * si).powi(2))).sqrt();
    // The coil voltage: the logged u, through the base model's amplifier lag if it has one.
    let uc = super::shoot::coil_voltage(m, rec, d.setup.u_linear);
    let u = |j: usize| uc.as_ref().map_or(rec.u[j], |v| v[j]);
    let e = per_interval(rec.len(), |k| {
        let int: f64 = (k..k + MW).map(|j| u(j) - rig.r_ohm * rec.i[j]).sum::<f64>() * rec.dt;
        (ns * (true_b(rec, m, k + MW) - true_b(rec, m, k)) - int) / s
    });
    // An amplifier lag leaves an error against the voltage's change over the interval
    // (−τ Δu), a Hall gain one in proportion to the flux change ((k_H − 1) N S ΔB).
    let du = |k: usize| rec.u[k + MW] - rec.u[k];
    let db = |k: usize| rec.b[k + MW] - rec.b[k];
    relation(rec, "coil equation", "eq (6): N S dB/dt = u - R i, integrated over 2 ms", e, gap_edges, &[("du", &du), ("dB", &db)])
}

/// The magnet's force balance against the accelerometer (with a_magnet).
fn force_balance(d: &Data, m: &Model, gap_edges: &[f64]) -> Option<Relation> {
    let rec = d.rec;
    let a = rec.a_magnet.as_ref()?;
    let rig = &m.rig;
    let mt = rig.magnet_mass();
    let (sg, sb, sa) = (d.sigma(Channel::Gap), d.sigma(Channel::B), d.sigma(Channel::A));
    let e = per_sample(rec.len(), |k| {
        let g = true_gap(rec, m, k);
        let b = true_b(rec, m, k);
        let f = rig.force.force(b, g);
        let df_dg = (rig.force.force(b, g + 1e-7) - f) / 1e-7;
        let s = ((mt * sa).powi(2) + (2.0 * f / b.abs().max(1e-6) * sb).powi(2) + (df_dg * sg).powi(2)).sqrt();
        (mt * (G - m.true_a(a[k])) - f) / s
    });
    // An accelerometer bias leaves a constant error (the mean), its gain one in proportion to
    // the acceleration.
    let acc = |k: usize| a[k];
    Some(relation(rec, "force balance", "(m1 + m_payload) (g - a_magnet) = F(B, gap)", e, gap_edges, &[("a_magnet", &acc)]))
}

/// The track equation (one mode) in integral form over 2 ms (with z_track and v_track).
fn track_equation(d: &Data, m: &Model, gap_edges: &[f64]) -> Option<Relation> {
    let rec = d.rec;
    let rig = &m.rig;
    let (Some(z), Some(v), Track::OneMode { modal_mass, omega, zeta }, None) =
        (rec.z_track.as_ref(), rec.v_track.as_ref(), rig.track, rig.mode2)
    else {
        return None;
    };
    let (sb, sz, sv) = (d.sigma(Channel::B), d.sigma(Channel::Z), d.sigma(Channel::V));
    let fk = |j: usize| rig.force.force(true_b(rec, m, j), true_gap(rec, m, j));
    let sf = 2.0 * fk(0) / rec.b[0].abs().max(1e-6) * sb;
    let s = ((modal_mass * sv).powi(2) * 2.0
        + (rec.dt * (MW as f64).sqrt()).powi(2)
            * (sf * sf + (modal_mass * omega * omega * sz).powi(2) + (2.0 * zeta * omega * modal_mass * sv).powi(2)))
    .sqrt();
    let e = per_interval(rec.len(), |k| {
        let int: f64 =
            (k..k + MW).map(|j| fk(j) + rec.f_track_at(j) - modal_mass * (omega * omega * z[j] + 2.0 * zeta * omega * v[j])).sum::<f64>()
                * rec.dt;
        (modal_mass * (v[k + MW] - v[k]) - int) / s
    });
    Some(relation(
        rec,
        "track equation",
        "eq (14): M dv/dt = F + F_track - M (omega1^2 z + 2 zeta omega1 v), integrated over 2 ms",
        e,
        gap_edges,
        &[],
    ))
}

/// The localization in sentences (report.md's bullet list).
fn summary(loc: &Localization, p: &Prediction, setup: &Setup, dt: f64, n_fit: usize) -> Vec<String> {
    let dominant = loc.dominant;
    let dom = dominant.name();
    let mut summary = Vec::new();
    let fit_rho = p.eval.window_rho.iter().zip(&p.starts).filter(|(_, k)| **k < n_fit).map(|(r, _)| r * r).sum::<f64>();
    let nf = p.starts.iter().filter(|k| **k < n_fit).count().max(1) as f64;
    let channel_rho = &loc.channel_rho;
    summary.push(format!(
        "Residuals of the base model are {:.2} times the noise overall ({:.2} on the fitting part); largest in {dom} ({:.2}).",
        (channel_rho.iter().map(|x| x.1 * x.1).sum::<f64>() / channel_rho.len() as f64).sqrt(),
        (fit_rho / nf).sqrt(),
        channel_rho.iter().find(|x| x.0 == dominant).map_or(0.0, |x| x.1)
    ));
    if loc.segments.is_empty() {
        summary.push(format!("Time: no {:.0} ms window exceeds {WINDOW_RHO_HIGH} times the noise.", setup.len as f64 * dt * 1e3));
    } else {
        let list: Vec<String> =
            loc.segments.iter().take(3).map(|s| format!("{:.2}-{:.2} s (peak {:.1})", s.t0, s.t1, s.peak_rho)).collect();
        summary.push(format!(
            "Time: {:.0} % of the windows exceed {WINDOW_RHO_HIGH} times the noise; the worst stretches: {}.",
            100.0 * loc.frac_windows_above,
            list.join(", ")
        ));
    }
    let rho = |b: &Bin| rho_dom(b, dominant);
    let worst = |bins: &[Bin]| bins.iter().max_by(|a, b| rho(a).partial_cmp(&rho(b)).unwrap()).cloned();
    let best = |bins: &[Bin]| bins.iter().min_by(|a, b| rho(a).partial_cmp(&rho(b)).unwrap()).cloned();
    if let (Some(w), Some(b)) = (worst(&loc.gap_bins), best(&loc.gap_bins)) {
        summary.push(format!(
            "Gap: {dom} residual largest at gaps {:.1}-{:.1} mm ({:.2} sigma RMS, mean {:+.2}), smallest at {:.1}-{:.1} mm ({:.2}).",
            w.lo * 1e3,
            w.hi * 1e3,
            rho(&w),
            mean_dom(&w, dominant),
            b.lo * 1e3,
            b.hi * 1e3,
            rho(&b)
        ));
    }
    if let Some(w) = worst(&loc.flux_bins) {
        summary.push(format!("Flux: largest at B = {:.3}-{:.3} T ({:.2} sigma).", w.lo, w.hi, rho(&w)));
    }
    if let Some(w) = worst(&loc.load_bins) {
        summary.push(format!("Load: largest at magnet force {:.1}-{:.1} N ({:.2} sigma).", w.lo, w.hi, rho(&w)));
    }
    for (label, b) in &loc.f_track_split {
        summary.push(format!("{label}: {dom} residual {:.2} sigma RMS.", rho(b)));
    }
    let band = &loc.band;
    summary.push(format!(
        "Frequency: the {dom} residual has most excess power at {:.0}-{:.0} Hz ({:.1} times white noise).",
        band.lo, band.hi, band.excess
    ));
    for (name, _, lag, c) in &loc.xcorr {
        summary.push(format!(
            "Lag: the {dom} residual correlates most with {name} at lag {:+.1} ms (r = {:+.2}; both high-passed over {:.0} ms).",
            lag * 1e3,
            c,
            setup.len as f64 * dt * 1e3
        ));
    }
    for r in &loc.relations {
        let corr: String = r.corr.iter().map(|(n, c)| format!(", with {n} {c:+.2}")).collect();
        summary.push(format!(
            "Relation {}: equation error {:.2} sigma RMS, mean {:+.2} sigma, correlation with the gap {:+.2}{corr}.",
            r.name, r.rho, r.mean, r.corr_gap
        ));
    }
    if let Some(k) = &loc.kinematics {
        summary.push(format!(
            "Kinematics: the accelerometer reads {:.4} ± {:.4} times the curvature of the magnet's measured position (gap + z_track, over ±{:.0} ms, {} spans, {} left out as outliers); the base model's accelerometer gain is {:.3} ({:+.1} standard errors; an accelerometer gain moves the ratio, and so do a gain or a delay of the gap reading).",
            k.gain,
            k.se,
            k.span * 1e3,
            k.points,
            k.outliers,
            k.base,
            k.z()
        ));
    } else if channel_rho.iter().any(|(c, _)| *c == Channel::A) {
        summary.push("Kinematics: not compared (without z_track the magnet's position is not measured).".into());
    }
    summary
}

fn rho_dom(b: &Bin, c: Channel) -> f64 {
    b.rho.iter().find(|x| x.0 == c).map_or(0.0, |x| x.1)
}

fn mean_dom(b: &Bin, c: Channel) -> f64 {
    b.mean.iter().find(|x| x.0 == c).map_or(0.0, |x| x.1)
}
