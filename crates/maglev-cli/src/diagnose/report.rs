//! The outputs of `maglev diagnose`: `report.json`, `report.md` with PNG plots, the updated
//! `MaglevPlant.fmu` (re-packaged with the effect switched on and the fitted parameters as
//! start values) and its parameter file. Everything is written to a temporary directory next
//! to DIR and renamed into place at the end, so a failed run leaves nothing half-written.

use super::localize::{Bin, Localization};
use super::shoot::{Channel, Data, Prediction};
use super::{signal, CandidateResult, DiagnoseError, Diagnosis};
use crate::plot::{stacked, Panel, Series, COLORS};
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Where the updated FMU's binary comes from.
pub enum FmuSource {
    /// The release cdylib of the plant (built if missing or `build` is set).
    Build { build: bool },
    /// Do not write an FMU.
    Skip,
}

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

fn normalized(d: &Data, p: &Prediction, c: Channel) -> Vec<f64> {
    let s = d.sigma(c);
    (0..d.rec.len()).map(|k| p.residual(d, c, k) / s).collect()
}

/// Values per channel, by channel name.
type ByChannel = BTreeMap<&'static str, f64>;

fn by_channel(v: &[(Channel, f64)]) -> ByChannel {
    v.iter().map(|(c, x)| (c.name(), *x)).collect()
}

/// report.json. Numbers that are not finite are written as `null` (serde_json's rule).
#[derive(Debug, Serialize)]
pub struct Report<'a> {
    pub tool: &'static str,
    pub version: &'static str,
    pub data: DataInfo,
    pub base: &'a str,
    pub effect: &'a str,
    pub reason: &'a str,
    /// The chosen candidate's parameters (none: empty).
    pub parameters: Parameters,
    pub candidates: Vec<CandidateReport<'a>>,
    pub nrmse_before: f64,
    pub nrmse_after: f64,
    pub nrmse_channel: &'static str,
    pub nrmse_mean_before: f64,
    pub nrmse_mean_after: f64,
    pub nrmse_before_channel: ByChannel,
    pub nrmse_after_channel: ByChannel,
    pub nrmse_definition: &'static str,
    pub rho_before: Rho,
    pub rho_after: Option<Rho>,
    pub base_lag1_autocorrelation: ByChannel,
    /// Per channel, and the input `u`.
    pub noise_sigma: BTreeMap<&'static str, f64>,
    pub decision_rule: DecisionRule,
    pub localization: LocalizationReport<'a>,
    pub method: Method,
    pub timing_s: BTreeMap<&'static str, f64>,
}

#[derive(Debug, Serialize)]
pub struct DataInfo {
    pub file: String,
    pub samples: usize,
    pub sample_period_s: f64,
    pub duration_s: f64,
    pub channels: Vec<&'static str>,
    pub fit_s: [f64; 2],
    pub holdout_s: [f64; 2],
}

/// Fitted parameters by name.
pub type Parameters = BTreeMap<String, ParameterValue>;

#[derive(Debug, Serialize)]
pub struct ParameterValue {
    pub value: f64,
    pub se: f64,
    pub unit: String,
}

fn parameters(v: &[super::candidates::Value]) -> Parameters {
    v.iter().map(|p| (p.name.clone(), ParameterValue { value: p.value, se: p.se, unit: p.unit.clone() })).collect()
}

#[derive(Debug, Serialize)]
pub struct CandidateReport<'a> {
    pub rank: usize,
    pub name: &'static str,
    pub variant: &'static str,
    pub label: String,
    pub heldout_nrmse: f64,
    pub heldout_nrmse_mean: f64,
    pub delta_bic: f64,
    pub bic: f64,
    pub n_params: usize,
    pub rho_fit: f64,
    pub rho_holdout: f64,
    pub white: bool,
    pub lag1_autocorrelation: ByChannel,
    pub parameters: Parameters,
    pub refits: &'static str,
    pub iterations: usize,
    pub seconds: f64,
    pub error: Option<&'a str>,
}

/// Normalized RMS on the fitting and the held-out part.
#[derive(Debug, Serialize)]
pub struct Rho {
    pub fit: f64,
    pub holdout: f64,
}

#[derive(Debug, Serialize)]
pub struct DecisionRule {
    pub none_if_base_rho_at_most: f64,
    pub white_if_lag1_below: f64,
    pub candidate_needs_delta_bic_below: f64,
    pub unexplained_if_best_rho_holdout_above: f64,
    pub rho_tie_factor: f64,
    pub ranking: &'static str,
}

#[derive(Debug, Serialize)]
pub struct LocalizationReport<'a> {
    pub summary: &'a [String],
    pub dominant_channel: &'static str,
    pub channel_rho: ByChannel,
    /// The ten worst stretches.
    pub time_windows: Vec<TimeWindow>,
    pub fraction_of_windows_above: f64,
    pub window_rho_threshold: f64,
    pub gap_bins_m: Vec<BinReport>,
    #[serde(rename = "flux_bins_T")]
    pub flux_bins_t: Vec<BinReport>,
    #[serde(rename = "load_bins_N")]
    pub load_bins_n: Vec<BinReport>,
    pub f_track: Vec<FTrackReport<'a>>,
    pub spectrum_note: &'static str,
    pub frequency_band_hz: FrequencyBand,
    pub bands: Vec<ChannelBands>,
    pub lag_note: &'static str,
    pub lag: Vec<Lag<'a>>,
    pub relations: Vec<RelationReport<'a>>,
}

#[derive(Debug, Serialize)]
pub struct TimeWindow {
    pub from_s: f64,
    pub to_s: f64,
    pub peak_rho: f64,
    pub mean_rho: f64,
}

#[derive(Debug, Serialize)]
pub struct BinReport {
    pub from: f64,
    pub to: f64,
    pub samples: usize,
    pub rho: ByChannel,
    pub mean: ByChannel,
}

fn bins(b: &[Bin]) -> Vec<BinReport> {
    b.iter().map(|b| BinReport { from: b.lo, to: b.hi, samples: b.count, rho: by_channel(&b.rho), mean: by_channel(&b.mean) }).collect()
}

#[derive(Debug, Serialize)]
pub struct FTrackReport<'a> {
    pub when: &'a str,
    pub samples: usize,
    pub rho: ByChannel,
}

#[derive(Debug, Serialize)]
pub struct FrequencyBand {
    pub from: f64,
    pub to: f64,
    pub excess_over_white: f64,
    pub channel: &'static str,
}

#[derive(Debug, Serialize)]
pub struct ChannelBands {
    pub channel: &'static str,
    pub bands: Vec<BandReport>,
}

#[derive(Debug, Serialize)]
pub struct BandReport {
    pub from_hz: f64,
    pub to_hz: f64,
    pub excess_over_white: f64,
}

#[derive(Debug, Serialize)]
pub struct Lag<'a> {
    pub input: &'a str,
    pub channel: &'static str,
    pub lag_s: f64,
    pub correlation: f64,
}

#[derive(Debug, Serialize)]
pub struct RelationReport<'a> {
    pub name: &'static str,
    pub equation: &'static str,
    pub rho: f64,
    pub mean: f64,
    pub correlation_with_gap: f64,
    /// (gap bin centre [m], mean error [σ]).
    pub mean_by_gap_m: &'a [(f64, f64)],
}

#[derive(Debug, Serialize)]
pub struct Method {
    pub comparison: &'static str,
    pub residuals: &'static str,
    pub fitting: &'static str,
    pub bic: &'static str,
    pub whiteness: &'static str,
    pub window_samples: usize,
    pub residual_stride_samples: usize,
    pub fit_window_spacing_samples: usize,
    pub holdout_fraction: f64,
}

fn candidate_report(rank: usize, c: &CandidateResult) -> CandidateReport<'_> {
    CandidateReport {
        rank,
        name: c.effect,
        variant: c.variant,
        label: c.label(),
        heldout_nrmse: c.nrmse_holdout,
        heldout_nrmse_mean: c.nrmse_mean_holdout,
        delta_bic: c.delta_bic,
        bic: c.bic,
        n_params: c.n_params,
        rho_fit: c.rho_fit,
        rho_holdout: c.rho_holdout,
        white: c.white(),
        lag1_autocorrelation: by_channel(&c.lag1),
        parameters: parameters(&c.params),
        refits: c.refits,
        iterations: c.iterations,
        seconds: c.seconds,
        error: c.error.as_deref(),
    }
}

fn localization_report(loc: &Localization) -> LocalizationReport<'_> {
    let dom = loc.dominant.name();
    LocalizationReport {
        summary: &loc.summary,
        dominant_channel: dom,
        channel_rho: by_channel(&loc.channel_rho),
        time_windows: loc
            .segments
            .iter()
            .take(10)
            .map(|s| TimeWindow { from_s: s.t0, to_s: s.t1, peak_rho: s.peak_rho, mean_rho: s.mean_rho })
            .collect(),
        fraction_of_windows_above: loc.frac_windows_above,
        window_rho_threshold: super::localize::WINDOW_RHO_HIGH,
        gap_bins_m: bins(&loc.gap_bins),
        flux_bins_t: bins(&loc.flux_bins),
        load_bins_n: bins(&loc.load_bins),
        f_track: loc.f_track_split.iter().map(|(l, b)| FTrackReport { when: l, samples: b.count, rho: by_channel(&b.rho) }).collect(),
        spectrum_note: "periodogram averaged over the prediction windows (Hann, mean removed): resolution about 1/(window length)",
        frequency_band_hz: FrequencyBand { from: loc.band.lo, to: loc.band.hi, excess_over_white: loc.band.excess, channel: dom },
        bands: loc
            .bands
            .iter()
            .map(|(c, b)| ChannelBands {
                channel: c.name(),
                bands: b.iter().map(|b| BandReport { from_hz: b.lo, to_hz: b.hi, excess_over_white: b.excess }).collect(),
            })
            .collect(),
        lag_note:
            "cross-correlation of the dominant channel's residual with each input, both high-passed (window-length moving average removed)",
        lag: loc.xcorr.iter().map(|(n, _, l, c)| Lag { input: n, channel: dom, lag_s: *l, correlation: *c }).collect(),
        relations: loc
            .relations
            .iter()
            .map(|r| RelationReport {
                name: r.name,
                equation: r.equation,
                rho: r.rho,
                mean: r.mean,
                correlation_with_gap: r.corr_gap,
                mean_by_gap_m: &r.by_gap,
            })
            .collect(),
    }
}

fn method(o: &super::Options) -> Method {
    Method {
        comparison: "multiple shooting: 20 ms windows, initial state from the measured gap, flux and track (local quadratic fits, velocities from slopes) refined per window by Gauss-Newton (finite-difference sensitivities; more than one iteration only where one leaves the window above 1.5 times the noise) with the measurements as a weak prior; the model simulated with the logged u and F_track held per sample (RK4, one step per sample, the plant's own right-hand side)",
        residuals: "each channel divided by its noise sigma, estimated from second differences (median absolute deviation)",
        fitting: "Levenberg-Marquardt with forward-difference Jacobians on windows every 40 ms of the fitting part; standard errors from (J^T J)^-1 s^2",
        bic: "n ln(RSS/n) + k ln n over the data residuals of the fitting windows, k = the candidate's parameters plus the initial-state entries refined in every window; delta_bic relative to the base model",
        whiteness: "lag-1 autocorrelation of the held-out residuals between consecutive points (1 ms) of a window",
        window_samples: o.setup.len,
        residual_stride_samples: o.setup.stride,
        fit_window_spacing_samples: o.fit_spacing,
        holdout_fraction: o.holdout,
    }
}

/// report.json's contents.
pub fn report<'a>(diag: &'a Diagnosis, d: &Data, base_label: &'a str) -> Report<'a> {
    let rec = d.rec;
    let dt = rec.dt;
    let mut noise_sigma = by_channel(&diag.noise);
    noise_sigma.insert("u", diag.sigma_u);
    Report {
        tool: "maglev diagnose",
        version: env!("CARGO_PKG_VERSION"),
        data: DataInfo {
            file: rec.source.display().to_string(),
            samples: rec.len(),
            sample_period_s: dt,
            duration_s: rec.duration(),
            channels: d.channels.iter().map(|c| c.name()).collect(),
            fit_s: [0.0, diag.n_fit as f64 * dt],
            holdout_s: [diag.n_fit as f64 * dt, diag.n as f64 * dt],
        },
        base: base_label,
        effect: &diag.effect,
        reason: &diag.reason,
        parameters: diag.chosen.map_or_else(Parameters::new, |i| parameters(&diag.candidates[i].params)),
        candidates: diag.candidates.iter().enumerate().map(|(k, c)| candidate_report(k + 1, c)).collect(),
        nrmse_before: diag.nrmse_before,
        nrmse_after: diag.nrmse_after,
        nrmse_channel: diag.nrmse_channel.name(),
        nrmse_mean_before: diag.nrmse_mean_before,
        nrmse_mean_after: diag.nrmse_mean_after,
        nrmse_before_channel: by_channel(&diag.nrmse_before_channel),
        nrmse_after_channel: by_channel(&diag.nrmse_after_channel),
        nrmse_definition: "per channel RMS(prediction - measurement) / std(measurement) over the held-out part (predictions by multiple shooting over 20 ms windows); nrmse_before/after is that of nrmse_channel, the channel where the base model's residuals are largest (chosen by the localization before any fit); nrmse_mean_* averages over the channels present",
        rho_before: Rho { fit: diag.base_rho_fit, holdout: diag.base_rho_holdout },
        rho_after: diag.chosen.map(|i| Rho { fit: diag.candidates[i].rho_fit, holdout: diag.candidates[i].rho_holdout }),
        base_lag1_autocorrelation: by_channel(&diag.base_lag1),
        noise_sigma,
        decision_rule: DecisionRule {
            none_if_base_rho_at_most: super::RHO_NONE,
            white_if_lag1_below: super::WHITE_MAX_LAG1,
            candidate_needs_delta_bic_below: super::DBIC_MIN,
            unexplained_if_best_rho_holdout_above: super::RHO_UNEXPLAINED,
            rho_tie_factor: super::RHO_TIE,
            ranking: "by rho_holdout, the held-out normalized RMS (prediction error in units of the noise, all channels)",
        },
        localization: localization_report(&diag.localization),
        method: method(&diag.options),
        timing_s: diag.seconds.iter().copied().collect(),
    }
}

fn fmt_val(v: f64, unit: &str) -> String {
    match unit {
        "m" => format!("{:.4} mm", v * 1e3),
        "s" => format!("{:.3} ms", v * 1e3),
        "" => format!("{v}"),
        u => format!("{v:.5} {u}"),
    }
}

fn fmt_se(v: f64, unit: &str) -> String {
    if !v.is_finite() {
        return "-".into();
    }
    match unit {
        "m" => format!("{:.2e} mm", v * 1e3),
        "s" => format!("{:.2e} ms", v * 1e3),
        "" => "-".into(),
        u => format!("{v:.2e} {u}"),
    }
}

/// report.md.
pub fn markdown(diag: &Diagnosis, d: &Data, base_label: &str, fmu_written: bool) -> String {
    let rec = d.rec;
    let dt = rec.dt;
    let loc = &diag.localization;
    let mut s = String::new();
    s.push_str(&format!("# Diagnosis of `{}`\n\n", rec.source.display()));
    s.push_str(&format!("Base model: **{base_label}**. Answer: **`{}`**.\n\n{}.\n\n", diag.effect, diag.reason));
    if let Some(i) = diag.chosen {
        let c = &diag.candidates[i];
        s.push_str(&format!(
            "The updated model is the base model with **{}** switched on:\n\n| parameter | value | standard error |\n|---|---|---|\n",
            c.label()
        ));
        for p in &c.params {
            s.push_str(&format!("| `{}` | {} | {} |\n", p.name, fmt_val(p.value, &p.unit), fmt_se(p.se, &p.unit)));
        }
        s.push('\n');
    }
    s.push_str(&format!(
        "On the held-out part ({:.2}-{:.2} s, never used for fitting) the NRMSE of `{}`, the channel where the base model disagrees most, goes from **{:.4}** (base) to **{:.4}** (updated); averaged over all channels from {:.4} to {:.4}; the residuals from {:.2} to {:.2} times the noise.\n\n",
        diag.n_fit as f64 * dt,
        diag.n as f64 * dt,
        diag.nrmse_channel.name(),
        diag.nrmse_before,
        diag.nrmse_after,
        diag.nrmse_mean_before,
        diag.nrmse_mean_after,
        diag.base_rho_holdout,
        diag.rho_holdout_after()
    ));
    s.push_str("| channel | noise σ | NRMSE before | NRMSE after |\n|---|---|---|---|\n");
    for (k, (c, sg)) in diag.noise.iter().enumerate() {
        s.push_str(&format!(
            "| {} | {:.3e} {} | {:.4} | {:.4} |\n",
            c.name(),
            sg,
            c.unit(),
            diag.nrmse_before_channel[k].1,
            diag.nrmse_after_channel[k].1
        ));
    }
    s.push_str(&format!("| u (input; its sample-to-sample content, noise and control activity) | {:.3e} V | | |\n\n", diag.sigma_u));
    s.push_str("NRMSE: per channel RMS(prediction − measurement) / std(measurement) over the held-out part. A channel the effect does not touch stays at its noise floor (σ / std) before and after, so the headline is the channel where the disagreement sits. Noise σ is estimated from the record's second differences.\n\n");
    s.push_str("![measured, base and updated on the held-out part](compare.png)\n\n");
    s.push_str("## How the model was compared with the record\n\n");
    s.push_str(&format!(
        "The rig is open-loop unstable and its controller is not known, so the logged voltage cannot be replayed over the record. The record is cut into {:.0} ms windows; in each the model is simulated from the measured state (gap, flux, track displacement and velocity; velocities from local fits) with the logged voltage and track force, and compared with every measured channel in units of its noise. The initial state of each window is refined by Gauss–Newton over the window's own data, with the measured values as a weak prior (multiple shooting with measured initial states); what remains is the model's prediction error. Fitting uses windows every {:.0} ms of the first {:.0} % of the record; the last {:.0} % is held out.\n\n",
        diag.options.setup.len as f64 * dt * 1e3,
        diag.options.fit_spacing as f64 * dt * 1e3,
        100.0 * (1.0 - diag.options.holdout),
        100.0 * diag.options.holdout
    ));
    s.push_str("## Where the base model disagrees\n\n");
    for line in &loc.summary {
        s.push_str(&format!("- {line}\n"));
    }
    s.push_str("\n![residual against time](residual_time.png)\n\n![residual against gap](residual_gap.png)\n\n![residual spectrum](residual_spectrum.png)\n\n![residual-input cross-correlation](xcorr.png)\n\n");
    s.push_str("Equation errors of the individual relations (measured channels only, base model; in units of their noise, 1 = consistent):\n\n| relation | equation | RMS [σ] | mean [σ] | corr. with gap |\n|---|---|---|---|---|\n");
    for r in &loc.relations {
        s.push_str(&format!("| {} | {} | {:.2} | {:+.2} | {:+.2} |\n", r.name, r.equation, r.rho, r.mean, r.corr_gap));
    }
    s.push_str("\n## Candidates\n\nEach candidate is fitted on the fitting part (Levenberg–Marquardt) and ranked by ρ held out, the normalized RMS of its held-out residuals over all channels (1 = noise); ΔBIC is against the base model on the fitting part (negative: better); the held-out NRMSE is of `");
    s.push_str(&format!("{}` and averaged over the channels; whiteness is the lag-1 autocorrelation of the held-out residuals (below {} in every channel).\n\n| rank | candidate | ρ held out | ΔBIC | ρ fit | NRMSE held out | mean NRMSE | white | parameters |\n|---|---|---|---|---|---|---|---|---|\n", diag.nrmse_channel.name(), super::WHITE_MAX_LAG1));
    s.push_str(&format!(
        "| - | base model | {:.3} | 0 | {:.3} | {:.4} | {:.4} | {} | |\n",
        diag.base_rho_holdout,
        diag.base_rho_fit,
        diag.nrmse_before,
        diag.nrmse_mean_before,
        if diag.base_lag1.iter().all(|x| x.1.abs() < super::WHITE_MAX_LAG1) { "yes" } else { "no" }
    ));
    for (k, c) in diag.candidates.iter().enumerate() {
        let ps: Vec<String> =
            c.params.iter().filter(|p| !p.unit.is_empty()).map(|p| format!("{} = {}", p.name, fmt_val(p.value, &p.unit))).collect();
        s.push_str(&format!(
            "| {} | {}{} | {:.3} | {:.0} | {:.3} | {:.4} | {:.4} | {} | {} |\n",
            k + 1,
            c.label(),
            if Some(k) == diag.chosen { " **(chosen)**" } else { "" },
            c.rho_holdout,
            c.delta_bic,
            c.rho_fit,
            c.nrmse_holdout,
            c.nrmse_mean_holdout,
            if c.white() { "yes" } else { "no" },
            ps.join(", ")
        ));
    }
    s.push_str(&format!(
        "\nDecision rule: `none` when the base model's ρ is at most {} on both parts and its residuals are white; otherwise the candidate with the lowest held-out ρ among those with ΔBIC < {} (within a factor {} of the best ρ, the lowest BIC), unless it leaves ρ above {} on the held-out part: then `unexplained`.\n\n",
        super::RHO_NONE,
        super::DBIC_MIN,
        super::RHO_TIE,
        super::RHO_UNEXPLAINED
    ));
    s.push_str("## Files\n\n- `report.json`: everything above, machine-readable.\n- `params.toml`: the updated model's MaglevPlant parameters (`maglev diagnose --base params.toml` reads it).\n");
    if fmu_written {
        s.push_str("- `MaglevPlant.fmu`: the plant FMU re-packaged with these parameters as start values.\n");
    }
    s.push_str("- `compare.png`, `residual_time.png`, `residual_gap.png`, `residual_spectrum.png`, `xcorr.png`: the plots.\n\n");
    let t: Vec<String> = diag.seconds.iter().map(|(k, v)| format!("{k} {v:.1} s")).collect();
    s.push_str(&format!("Run time: {}.\n", t.join(", ")));
    s
}

/// The plots.
pub fn plots(diag: &Diagnosis, d: &Data, dir: &Path) -> Result<(), DiagnoseError> {
    let rec = d.rec;
    let dt = rec.dt;
    let n = rec.len();
    let time = &rec.time;
    let (bp, up) = (&diag.base_pred, &diag.updated_pred);
    let colors = (COLORS[0], COLORS[1], COLORS[2]);
    // 1. Measured, base and updated on the held-out stretch where the base is worst.
    let loc = &diag.localization;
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
    let b = (a + 2 * half).min(n);
    let mut keep: Vec<(Vec<f64>, Vec<f64>, Vec<f64>, &str)> = Vec::new();
    for &c in &d.channels {
        let (sc, label) = ch_scale(c);
        let m: Vec<f64> = d.meas(c)[a..b].iter().map(|v| v * sc).collect();
        let yb: Vec<f64> = bp.y[c as usize][a..b].iter().map(|v| v * sc).collect();
        let yu: Vec<f64> = up.y[c as usize][a..b].iter().map(|v| v * sc).collect();
        keep.push((m, yb, yu, label));
    }
    let tt = &time[a..b];
    let panels: Vec<Panel> = keep
        .iter()
        .map(|(m, yb, yu, label)| Panel {
            ylabel: label.to_string(),
            series: vec![
                Series { label: "measured".into(), x: tt, y: m, color: colors.0, dashed: false, points: false },
                Series { label: "base".into(), x: tt, y: yb, color: colors.1, dashed: true, points: false },
                Series { label: "updated".into(), x: tt, y: yu, color: colors.2, dashed: false, points: false },
            ],
        })
        .collect();
    stacked(
        &dir.join("compare.png"),
        &format!(
            "Held out: measured, base and updated ({}); NRMSE of {} {:.4} -> {:.4}",
            diag.effect,
            diag.nrmse_channel.name(),
            diag.nrmse_before,
            diag.nrmse_after
        ),
        "time [s]",
        &panels,
    )
    .map_err(DiagnoseError::Plot)?;
    // 2. Residual against time.
    let gap_mm: Vec<f64> = rec.gap.iter().map(|v| v * 1e3).collect();
    let ref_mm: Vec<f64> = rec.gap_ref.iter().map(|v| v * 1e3).collect();
    let wt: Vec<f64> = bp.starts.iter().map(|k| (*k as f64 + diag.options.setup.len as f64 / 2.0) * dt).collect();
    let wu: Vec<f64> = up.starts.iter().map(|k| (*k as f64 + diag.options.setup.len as f64 / 2.0) * dt).collect();
    let dom = loc.dominant;
    let rb = normalized(d, bp, dom);
    let ru = normalized(d, up, dom);
    let split = vec![diag.n_fit as f64 * dt; 2];
    let split_y = vec![0.0, bp.eval.window_rho.iter().fold(1.0f64, |m, v| m.max(*v))];
    let panels = vec![
        Panel {
            ylabel: "gap [mm]".into(),
            series: vec![
                Series { label: "measured gap".into(), x: time, y: &gap_mm, color: colors.0, dashed: false, points: false },
                Series { label: "set-point".into(), x: time, y: &ref_mm, color: COLORS[3], dashed: true, points: false },
            ],
        },
        Panel {
            ylabel: "window RMS [noise sigma]".into(),
            series: vec![
                Series { label: "base".into(), x: &wt, y: &bp.eval.window_rho, color: colors.1, dashed: false, points: false },
                Series { label: "updated".into(), x: &wu, y: &up.eval.window_rho, color: colors.2, dashed: false, points: false },
                Series { label: "start of held-out part".into(), x: &split, y: &split_y, color: COLORS[4], dashed: true, points: false },
            ],
        },
        Panel {
            ylabel: format!("{} residual [sigma]", dom.name()),
            series: vec![
                Series { label: "base".into(), x: time, y: &rb, color: colors.1, dashed: false, points: false },
                Series { label: "updated".into(), x: time, y: &ru, color: colors.2, dashed: false, points: false },
            ],
        },
    ];
    stacked(&dir.join("residual_time.png"), "Residual against time", "time [s]", &panels).map_err(DiagnoseError::Plot)?;
    // 3. Residual against gap (RMS per 0.25 mm bin).
    let gmin = (rec.gap.iter().fold(f64::INFINITY, |a, b| a.min(*b)) * 4000.0).floor() / 4000.0;
    let gmax = rec.gap.iter().fold(f64::NEG_INFINITY, |a, b| a.max(*b));
    let edges: Vec<f64> = (0..).map(|k| gmin + k as f64 * 2.5e-4).take_while(|e| *e <= gmax + 2.5e-4).collect();
    let profile = |p: &Prediction, c: Channel| -> (Vec<f64>, Vec<f64>) {
        let r = normalized(d, p, c);
        let (mut x, mut y) = (Vec::new(), Vec::new());
        for w in edges.windows(2) {
            let sel: Vec<f64> = (0..n).filter(|&k| rec.gap[k] >= w[0] && rec.gap[k] < w[1] && r[k].is_finite()).map(|k| r[k]).collect();
            if sel.len() >= 100 {
                x.push(0.5 * (w[0] + w[1]) * 1e3);
                y.push((sel.iter().map(|v| v * v).sum::<f64>() / sel.len() as f64).sqrt());
            }
        }
        (x, y)
    };
    let prof: Vec<(Channel, (Vec<f64>, Vec<f64>), (Vec<f64>, Vec<f64>))> =
        d.channels.iter().map(|&c| (c, profile(bp, c), profile(up, c))).collect();
    let panels: Vec<Panel> = prof
        .iter()
        .map(|(c, pb, pu)| Panel {
            ylabel: format!("{} RMS [sigma]", c.name()),
            series: vec![
                Series { label: "base".into(), x: &pb.0, y: &pb.1, color: colors.1, dashed: false, points: false },
                Series { label: "updated".into(), x: &pu.0, y: &pu.1, color: colors.2, dashed: false, points: false },
            ],
        })
        .collect();
    stacked(&dir.join("residual_gap.png"), "Residual against measured gap (RMS per 0.25 mm bin, 1 = noise)", "gap [mm]", &panels)
        .map_err(DiagnoseError::Plot)?;
    // 4. Residual spectrum.
    let white = 2.0 * dt;
    let spec = |p: &Prediction, c: Channel| -> (Vec<f64>, Vec<f64>) {
        let (f, psd) = signal::segment_psd(&normalized(d, p, c), &p.starts, diag.options.setup.len, dt);
        let keep: Vec<usize> = (1..f.len()).filter(|&k| f[k] <= 1500.0).collect();
        (keep.iter().map(|&k| f[k]).collect(), keep.iter().map(|&k| (psd[k] / white).max(1e-6).log10()).collect())
    };
    let sp: Vec<(Channel, (Vec<f64>, Vec<f64>), (Vec<f64>, Vec<f64>))> =
        d.channels.iter().map(|&c| (c, spec(bp, c), spec(up, c))).collect();
    let panels: Vec<Panel> = sp
        .iter()
        .map(|(c, pb, pu)| Panel {
            ylabel: format!("{} log10 PSD/white", c.name()),
            series: vec![
                Series { label: "base".into(), x: &pb.0, y: &pb.1, color: colors.1, dashed: false, points: false },
                Series { label: "updated".into(), x: &pu.0, y: &pu.1, color: colors.2, dashed: false, points: false },
            ],
        })
        .collect();
    stacked(
        &dir.join("residual_spectrum.png"),
        "Residual spectrum (periodogram of the 20 ms windows; 0 = white noise of the channel's sigma)",
        "frequency [Hz]",
        &panels,
    )
    .map_err(DiagnoseError::Plot)?;
    // 5. Cross-correlation with the inputs.
    let maxlag = (0.02 / dt).round() as usize;
    let step = ((0.0005 / dt).round() as usize).max(1);
    let mut inputs: Vec<(&str, &[f64])> = vec![("u", &rec.u)];
    if let Some(ft) = rec.f_track.as_ref() {
        if ft.iter().any(|f| *f != 0.0) {
            inputs.push(("F_track", ft));
        }
    }
    let xc: Vec<(&str, (Vec<f64>, Vec<f64>), (Vec<f64>, Vec<f64>))> = inputs
        .iter()
        .map(|(name, x)| {
            let xh = signal::high_pass(x, diag.options.setup.len);
            let f = |r: &[f64]| {
                let c = signal::xcorr(&signal::high_pass(r, diag.options.setup.len), &xh, maxlag, step);
                (c.iter().map(|(l, _)| *l as f64 * dt * 1e3).collect::<Vec<f64>>(), c.iter().map(|(_, v)| *v).collect::<Vec<f64>>())
            };
            (*name, f(&rb), f(&ru))
        })
        .collect();
    let panels: Vec<Panel> = xc
        .iter()
        .map(|(name, pb, pu)| Panel {
            ylabel: format!("corr({} residual, {name})", dom.name()),
            series: vec![
                Series { label: "base".into(), x: &pb.0, y: &pb.1, color: colors.1, dashed: false, points: false },
                Series { label: "updated".into(), x: &pu.0, y: &pu.1, color: colors.2, dashed: false, points: false },
            ],
        })
        .collect();
    stacked(
        &dir.join("xcorr.png"),
        "Residual-input cross-correlation, both high-passed over 20 ms (positive lag: residual after input)",
        "lag [ms]",
        &panels,
    )
    .map_err(DiagnoseError::Plot)?;
    Ok(())
}

/// A temporary directory beside `out`, renamed to `out` by [`commit`].
pub fn staging_dir(out: &Path) -> Result<PathBuf, DiagnoseError> {
    let parent = out.parent().filter(|p| !p.as_os_str().is_empty()).map(Path::to_path_buf).unwrap_or_else(|| PathBuf::from("."));
    std::fs::create_dir_all(&parent).map_err(DiagnoseError::io(&parent))?;
    let name = out.file_name().map(|n| n.to_string_lossy().to_string()).unwrap_or_else(|| "diagnosis".into());
    let tmp = parent.join(format!(".{name}.partial-{}", std::process::id()));
    if tmp.exists() {
        std::fs::remove_dir_all(&tmp).map_err(DiagnoseError::io(&tmp))?;
    }
    std::fs::create_dir(&tmp).map_err(DiagnoseError::io(&tmp))?;
    Ok(tmp)
}

/// Move the finished staging directory to `out` (replacing an earlier result).
pub fn commit(tmp: &Path, out: &Path) -> Result<(), DiagnoseError> {
    if out.exists() {
        let old = tmp.with_file_name(format!("{}.old", tmp.file_name().unwrap().to_string_lossy()));
        std::fs::rename(out, &old).map_err(|error| DiagnoseError::Replace { path: out.to_path_buf(), error })?;
        std::fs::rename(tmp, out).map_err(DiagnoseError::io(out))?;
        let _ = std::fs::remove_dir_all(&old);
    } else {
        std::fs::rename(tmp, out).map_err(DiagnoseError::io(out))?;
    }
    Ok(())
}

/// Write every output into `out` (atomically, see the module doc).
pub fn write_all(diag: &Diagnosis, d: &Data, base_label: &str, out: &Path, fmu: FmuSource) -> Result<Vec<PathBuf>, DiagnoseError> {
    let tmp = staging_dir(out)?;
    let write = |name: &str, text: String| std::fs::write(tmp.join(name), text).map_err(DiagnoseError::io(tmp.join(name)));
    let r = (|| -> Result<bool, DiagnoseError> {
        let j = report(diag, d, base_label);
        write("report.json", serde_json::to_string_pretty(&j).map_err(DiagnoseError::Json)? + "\n")?;
        let comment = format!(
            "MaglevPlant parameters written by maglev diagnose\ndata: {}\nbase: {base_label}\neffect: {}",
            d.rec.source.display(),
            diag.effect
        );
        write("params.toml", diag.updated.to_toml(&comment))?;
        plots(diag, d, &tmp)?;
        let wrote_fmu = match fmu {
            FmuSource::Skip => false,
            FmuSource::Build { build } => {
                let spec = maglev_fmu::models::ALL.iter().find(|s| s.model_identifier == "MaglevPlant").expect("MaglevPlant spec");
                let so = crate::package::cdylib_path(spec);
                if build || !so.exists() {
                    crate::package::build_cdylibs(&[spec]).map_err(DiagnoseError::Package)?;
                }
                crate::package::write_fmu(spec, &so, &tmp.join("MaglevPlant.fmu"), &diag.updated.start_overrides())
                    .map_err(DiagnoseError::Package)?;
                true
            }
        };
        write("report.md", markdown(diag, d, base_label, wrote_fmu))?;
        Ok(wrote_fmu)
    })();
    match r {
        Ok(_) => {
            commit(&tmp, out)?;
            let mut files: Vec<PathBuf> =
                std::fs::read_dir(out).map_err(DiagnoseError::io(out))?.filter_map(|e| e.ok().map(|e| e.path())).collect();
            files.sort();
            Ok(files)
        }
        Err(e) => {
            let _ = std::fs::remove_dir_all(&tmp);
            Err(e)
        }
    }
}
