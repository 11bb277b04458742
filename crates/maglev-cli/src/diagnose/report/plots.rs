//! The plots of report.md: measured, base and updated on the held-out part, and the base and
//! updated models' residuals against time, gap, frequency and the inputs.

use crate::diagnose::shoot::{Channel, Data, Prediction};
use crate::diagnose::{localize, signal, DiagnoseError, Diagnosis};
use crate::plot::{stacked, Panel, Series, COLORS};
use rayon::prelude::*;
use std::path::Path;

/// Colours of the measured, base and updated traces.
const MEASURED: usize = 0;
const BASE: usize = 1;
const UPDATED: usize = 2;

/// A curve: x and y.
type Curve = (Vec<f64>, Vec<f64>);

/// Every plot, into `dir`.
pub fn plots(diag: &Diagnosis, d: &Data, dir: &Path) -> Result<(), DiagnoseError> {
    type Plot = fn(&Diagnosis, &Data, &Path) -> Result<(), DiagnoseError>;
    let all: [(Plot, &str); 5] = [
        (plot_compare, "compare.png"),
        (plot_residual_time, "residual_time.png"),
        (plot_residual_gap, "residual_gap.png"),
        (plot_residual_spectrum, "residual_spectrum.png"),
        (plot_xcorr, "xcorr.png"),
    ];
    // Each plot is its own file: drawn in parallel.
    all.par_iter().try_for_each(|(plot, name)| plot(diag, d, &dir.join(name)))
}

fn draw(path: &Path, title: &str, xlabel: &str, panels: &[Panel]) -> Result<(), DiagnoseError> {
    stacked(path, title, xlabel, panels).map_err(|e| DiagnoseError::Plot(e.to_string()))
}

/// Display scale and axis label of a channel.
fn ch_scale(c: Channel) -> (f64, &'static str) {
    match c {
        Channel::Gap => (1e3, "gap [mm]"),
        Channel::B => (1.0, "B [T]"),
        Channel::I => (1.0, "i [A]"),
        Channel::A => (1.0, "a_magnet [m/s2]"),
        Channel::Z => (1e3, "z_track [mm]"),
        Channel::V => (1e3, "v_track [mm/s]"),
    }
}

/// A panel of the base model's curve and the updated model's; where no effect was named the
/// updated model is the base model, and its one curve is labelled so.
fn base_and_updated<'a>(diag: &Diagnosis, ylabel: String, base: (&'a [f64], &'a [f64]), updated: (&'a [f64], &'a [f64])) -> Panel<'a> {
    let series = if diag.effects.is_empty() {
        vec![Series { label: "base (no effect named)".into(), x: base.0, y: base.1, color: COLORS[BASE], dashed: false, points: false }]
    } else {
        vec![
            Series { label: "base".into(), x: base.0, y: base.1, color: COLORS[BASE], dashed: false, points: false },
            Series { label: "updated".into(), x: updated.0, y: updated.1, color: COLORS[UPDATED], dashed: false, points: false },
        ]
    };
    Panel { ylabel, series }
}

/// Panels of a base and an updated curve per channel (or input).
fn curve_panels<'a, K>(diag: &Diagnosis, curves: &'a [(K, Curve, Curve)], ylabel: impl Fn(&K) -> String) -> Vec<Panel<'a>> {
    curves.iter().map(|(k, b, u)| base_and_updated(diag, ylabel(k), (&b.0, &b.1), (&u.0, &u.1))).collect()
}

/// The held-out stretch of 0.2 s from the window where the base model is worst: samples
/// `[a, b)`.
fn worst_holdout_stretch(diag: &Diagnosis, dt: f64, n: usize) -> (usize, usize) {
    let bp = &diag.base_pred;
    let k_worst = bp
        .starts
        .iter()
        .zip(&bp.eval.window_rho)
        .filter(|(k, _)| **k >= diag.n_fit)
        .max_by(|a, b| a.1.partial_cmp(b.1).unwrap())
        .map(|(k, _)| *k)
        .unwrap_or(diag.n_fit);
    let half = (0.1 / dt) as usize;
    let a = k_worst.saturating_sub(half).max(diag.n_fit);
    (a, (a + 2 * half).min(n))
}

/// compare.png: measured, base and updated on the held-out stretch where the base is worst.
fn plot_compare(diag: &Diagnosis, d: &Data, path: &Path) -> Result<(), DiagnoseError> {
    let rec = d.rec;
    let (a, b) = worst_holdout_stretch(diag, rec.dt, rec.len());
    let (bp, up) = (&diag.base_pred, diag.updated_pred());
    let scaled = |y: &[f64], sc: f64| -> Vec<f64> { y[a..b].iter().map(|v| v * sc).collect() };
    let traces: Vec<(Vec<f64>, Vec<f64>, Vec<f64>, &str)> = d
        .channels
        .iter()
        .map(|&c| {
            let (sc, label) = ch_scale(c);
            (scaled(d.meas(c), sc), scaled(&bp.y[c as usize], sc), scaled(&up.y[c as usize], sc), label)
        })
        .collect();
    let tt = &rec.time[a..b];
    let panels: Vec<Panel> = traces
        .iter()
        .map(|(m, yb, yu, label)| Panel {
            ylabel: label.to_string(),
            series: vec![
                Series { label: "measured".into(), x: tt, y: m, color: COLORS[MEASURED], dashed: false, points: false },
                Series { label: "base".into(), x: tt, y: yb, color: COLORS[BASE], dashed: true, points: false },
                Series { label: "updated".into(), x: tt, y: yu, color: COLORS[UPDATED], dashed: false, points: false },
            ]
            .into_iter()
            .filter(|s| !(diag.effects.is_empty() && s.label == "updated"))
            .collect(),
        })
        .collect();
    let title = if diag.effects.is_empty() {
        format!("Held out: measured and base ({}); NRMSE of {} {:.4}", diag.effect, diag.nrmse_channel.name(), diag.nrmse_before)
    } else {
        format!(
            "Held out: measured, base and updated ({}); NRMSE of {} {:.4} -> {:.4}",
            diag.effect,
            diag.nrmse_channel.name(),
            diag.nrmse_before,
            diag.nrmse_after
        )
    };
    draw(path, &title, "time [s]", &panels)
}

/// residual_time.png: the gap and its set-point, the window RMS of both models, and the
/// dominant channel's residual.
fn plot_residual_time(diag: &Diagnosis, d: &Data, path: &Path) -> Result<(), DiagnoseError> {
    let rec = d.rec;
    let dt = rec.dt;
    let time = &rec.time;
    let (bp, up) = (&diag.base_pred, diag.updated_pred());
    let gap_mm: Vec<f64> = rec.gap.iter().map(|v| v * 1e3).collect();
    let ref_mm: Vec<f64> = rec.gap_ref.iter().map(|v| v * 1e3).collect();
    let centres = |p: &Prediction| -> Vec<f64> { p.starts.iter().map(|k| (*k as f64 + diag.setup.len as f64 / 2.0) * dt).collect() };
    let (wt, wu) = (centres(bp), centres(up));
    let dom = diag.localization.dominant;
    let (rb, ru) = (bp.normalized(d, dom), up.normalized(d, dom));
    let split = vec![diag.n_fit as f64 * dt; 2];
    let split_y = vec![0.0, bp.eval.window_rho.iter().fold(1.0f64, |m, v| m.max(*v))];
    let mut windows = base_and_updated(diag, "window RMS [noise sigma]".into(), (&wt, &bp.eval.window_rho), (&wu, &up.eval.window_rho));
    windows.series.push(Series {
        label: "start of held-out part".into(),
        x: &split,
        y: &split_y,
        color: COLORS[4],
        dashed: true,
        points: false,
    });
    let panels = vec![
        Panel {
            ylabel: "gap [mm]".into(),
            series: vec![
                Series { label: "measured gap".into(), x: time, y: &gap_mm, color: COLORS[MEASURED], dashed: false, points: false },
                Series { label: "set-point".into(), x: time, y: &ref_mm, color: COLORS[3], dashed: true, points: false },
            ],
        },
        windows,
        base_and_updated(diag, format!("{} residual [sigma]", dom.name()), (time, &rb), (time, &ru)),
    ];
    draw(path, "Residual against time", "time [s]", &panels)
}

/// RMS of channel c's residual (units of its noise) per gap bin of `edges` (bins of fewer than
/// 100 samples left out): (bin centre [mm], RMS).
fn rms_by_gap(d: &Data, p: &Prediction, c: Channel, edges: &[f64]) -> Curve {
    let gap = &d.rec.gap;
    let r = p.normalized(d, c);
    // Sum of squares and count per bin, in one pass (the edges are sorted).
    let bins = edges.len().saturating_sub(1);
    let (mut ss, mut n) = (vec![0.0; bins], vec![0usize; bins]);
    for (g, v) in gap.iter().zip(&r) {
        if !v.is_finite() {
            continue;
        }
        let b = edges.partition_point(|e| e <= g);
        if b >= 1 && b <= bins {
            ss[b - 1] += v * v;
            n[b - 1] += 1;
        }
    }
    let (mut x, mut y) = (Vec::new(), Vec::new());
    for (k, w) in edges.windows(2).enumerate() {
        if n[k] >= 100 {
            x.push(0.5 * (w[0] + w[1]) * 1e3);
            y.push((ss[k] / n[k] as f64).sqrt());
        }
    }
    (x, y)
}

/// residual_gap.png: residual RMS per 0.25 mm gap bin, per channel.
fn plot_residual_gap(diag: &Diagnosis, d: &Data, path: &Path) -> Result<(), DiagnoseError> {
    let edges = localize::gap_edges(&d.rec.gap, 2.5e-4);
    let curves: Vec<(Channel, Curve, Curve)> = d
        .channels
        .par_iter()
        .map(|&c| {
            let (b, u) = rayon::join(|| rms_by_gap(d, &diag.base_pred, c, &edges), || rms_by_gap(d, diag.updated_pred(), c, &edges));
            (c, b, u)
        })
        .collect();
    let panels = curve_panels(diag, &curves, |c| format!("{} RMS [sigma]", c.name()));
    draw(path, "Residual against measured gap (RMS per 0.25 mm bin, 1 = noise)", "gap [mm]", &panels)
}

/// Periodograms averaged for the plot: at most this many windows, evenly spread over the
/// record (more change the curve by less than a line's width).
const SPECTRUM_WINDOWS: usize = 4096;

/// Periodogram of channel c's residual over the prediction windows up to 1.5 kHz (at most
/// [`SPECTRUM_WINDOWS`] of them): (frequency [Hz], log10 of the PSD over that of white noise of
/// the channel's sigma).
fn spectrum(d: &Data, p: &Prediction, c: Channel, len: usize) -> Curve {
    let dt = d.rec.dt;
    let white = 2.0 * dt;
    let every = p.starts.len().div_ceil(SPECTRUM_WINDOWS).max(1);
    let starts: Vec<usize> = p.starts.iter().copied().step_by(every).collect();
    let (f, psd) = signal::segment_psd(&p.normalized(d, c), &starts, len, dt);
    let keep: Vec<usize> = (1..f.len()).filter(|&k| f[k] <= 1500.0).collect();
    (keep.iter().map(|&k| f[k]).collect(), keep.iter().map(|&k| (psd[k] / white).max(1e-6).log10()).collect())
}

/// residual_spectrum.png: the residual spectrum per channel.
fn plot_residual_spectrum(diag: &Diagnosis, d: &Data, path: &Path) -> Result<(), DiagnoseError> {
    let len = diag.setup.len;
    // Each channel's periodograms side by side (a long record has many windows).
    let curves: Vec<(Channel, Curve, Curve)> = d
        .channels
        .par_iter()
        .map(|&c| {
            let (b, u) = rayon::join(|| spectrum(d, &diag.base_pred, c, len), || spectrum(d, diag.updated_pred(), c, len));
            (c, b, u)
        })
        .collect();
    let panels = curve_panels(diag, &curves, |c| format!("{} log10 PSD/white", c.name()));
    draw(path, "Residual spectrum (periodogram of the 20 ms windows; 0 = white noise of the channel's sigma)", "frequency [Hz]", &panels)
}

/// xcorr.png: the dominant channel's residual against each input, both high-passed.
fn plot_xcorr(diag: &Diagnosis, d: &Data, path: &Path) -> Result<(), DiagnoseError> {
    let rec = d.rec;
    let len = diag.setup.len;
    let dom = diag.localization.dominant;
    let (rb, ru) = (diag.base_pred.normalized(d, dom), diag.updated_pred().normalized(d, dom));
    // (lag [ms], correlation).
    let curve = |r_hp: &[f64], xh: &[f64]| -> Curve {
        localize::lagged_correlation(r_hp, xh, rec.dt).into_iter().map(|(l, v)| (l * 1e3, v)).unzip()
    };
    let (rb, ru) = rayon::join(|| signal::high_pass(&rb, len), || signal::high_pass(&ru, len));
    let curves: Vec<(&str, Curve, Curve)> = rec
        .inputs()
        .into_par_iter()
        .map(|(name, x)| {
            let xh = signal::high_pass(x, len);
            let (b, u) = rayon::join(|| curve(&rb, &xh), || curve(&ru, &xh));
            (name, b, u)
        })
        .collect();
    let panels = curve_panels(diag, &curves, |name| format!("corr({} residual, {name})", dom.name()));
    draw(path, "Residual-input cross-correlation, both high-passed over 20 ms (positive lag: residual after input)", "lag [ms]", &panels)
}
