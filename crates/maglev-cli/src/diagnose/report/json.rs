//! report.json: the diagnosis as serde structs (the file's keys are their fields).

use crate::diagnose::kinematics::Kinematics;
use crate::diagnose::localize::{Bin, Localization};
use crate::diagnose::shoot::{Channel, Data};
use crate::diagnose::{CandidateResult, Diagnosis};
use serde::Serialize;
use std::collections::BTreeMap;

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
    /// The first effect's parameters (none: empty).
    pub parameters: Parameters,
    /// Every effect named, in order of importance (forward selection), with the values of
    /// their joint fit; `effect` is the first's.
    pub effects: Vec<EffectReport>,
    /// Other effects that explain the record as well as the first effect named (BIC within
    /// `decision_rule.dbic_alternative`, held-out normalized RMS within `rho_tie`): the record
    /// does not tell them apart.
    pub alternatives: Vec<AlternativeReport>,
    /// The forward selection's rounds after the first.
    pub selection: Vec<StepReport<'a>>,
    /// The channels that carried the decision: held-out NRMSE before / after, for those the
    /// updated model improves by more than 10 %.
    pub decided_by_channels: ByChannel,
    /// The optional channels the record lacks.
    pub channels_missing: Vec<&'static str>,
    /// Time ranges [s] left out: windows that stand out where the record has no track force
    /// (a disturbance the record does not contain, not an effect of the plant).
    pub excluded_s: &'a [(f64, f64)],
    /// Time ranges left out after the logged set-point's steps, where the flux is corrected
    /// (the loop's voltage transient is faster than the logger).
    pub excluded_setpoint_steps_s: &'a [(f64, f64)],
    /// The round that added nothing: its candidates, fitted jointly with the effects named.
    pub selection_stopped: Vec<CandidateReport<'a>>,
    /// The changes after the forward selection stopped: an effect replaced or dropped.
    pub revisions: Vec<RevisionReport<'a>>,
    /// Where the selection from the first round's pick stayed above the noise and one from
    /// another first effect was taken instead (null: not).
    pub restart: Option<&'a crate::diagnose::Restart>,
    /// Effects named after the first that another explains alike without the track states.
    pub alike_beside: Vec<crate::diagnose::Alike>,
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
    /// Per channel: the noise model estimated from the record (see `method.residuals`).
    pub noise_model: BTreeMap<&'static str, NoiseModel>,
    pub decision_rule: DecisionRule,
    pub localization: LocalizationReport<'a>,
    /// The localization's kinematics with the updated model's sensors (absent without
    /// `z_track` or `a_magnet`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub kinematics_updated: Option<KinematicsReport>,
    /// The kinematics with the updated model point to an accelerometer gain it does not have
    /// (or a delay of the gap reading not named).
    pub kinematics_point_to_accel_gain: bool,
    /// Where the answer is not `unexplained` and names no accelerometer gain: the kinematics on
    /// the fitting and held-out parts with the model chosen before them, and whether they named
    /// the gain (only where the shooting does not fit it).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub kinematic_gain: Option<KinematicGainReport>,
    /// Where the updated model's gap reading is delayed: the kinematics at that delay against
    /// the base model's.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub kinematic_delay: Option<KinematicDelayReport>,
    /// Where the flux is held to the Hall reading: the averaged coil equation (eq 3 over long
    /// spans) on the fitting and held-out parts with the model chosen.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub coil_average: Option<CoilAverageReport>,
    pub method: Method,
    pub timing_s: BTreeMap<&'static str, f64>,
    /// Window predictions run (each `method` window long): the work, whatever the machine.
    pub window_predictions: usize,
}

/// One channel's noise model: first-order measurement noise and the random walk of the
/// unlogged input.
#[derive(Debug, Serialize)]
pub struct NoiseModel {
    pub sigma: f64,
    /// AR(1) coefficient at the sample rate (0: white).
    pub ar1: f64,
    /// Corner frequency of the measurement noise [Hz] (null: white).
    pub corner_hz: f64,
    /// Random-walk increment variance per second [unit^2/s].
    pub random_walk: f64,
    /// a_magnet only: the accelerometer gain of the model whose residuals gave the random walk,
    /// and whether the walk is taken as the logged input's error (in the prediction, measured
    /// on the Hall and current channels: method.walk_in_input > 0, with the base model's fit rho
    /// at most 1.3 and the track states logged), which a model of gain k then carries as the
    /// walk times (k / that gain)^2.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub random_walk_at_accel_gain: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub random_walk_scales_with_accel_gain: Option<bool>,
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

fn parameters(v: &[crate::diagnose::candidates::Value]) -> Parameters {
    v.iter().map(|p| (p.name.clone(), ParameterValue { value: p.value, se: p.se, unit: p.unit.clone() })).collect()
}

#[derive(Debug, Serialize)]
pub struct EffectReport {
    pub name: &'static str,
    pub variant: &'static str,
    pub label: String,
    pub parameters: Parameters,
}

#[derive(Debug, Serialize)]
pub struct AlternativeReport {
    pub name: &'static str,
    pub variant: &'static str,
    pub label: String,
    /// Its BIC less the first effect's (negative: lower; the simpler was preferred).
    pub bic_above_named: f64,
    pub rho_holdout: f64,
    pub parameters: Parameters,
    /// What would tell the two apart, where known.
    pub why: Option<&'static str>,
}

#[derive(Debug, Serialize)]
pub struct RevisionReport<'a> {
    /// The effect taken out.
    pub removed: &'a str,
    /// The effect put in its place (null: dropped).
    pub replaced_by: Option<&'a str>,
    /// ΔBIC of the revised model against the one before.
    pub delta_bic: f64,
    pub rho_holdout_before: f64,
    pub rho_holdout_after: f64,
}

#[derive(Debug, Serialize)]
pub struct StepReport<'a> {
    /// The effect added in this round.
    pub added: String,
    /// Held-out normalized RMS of the model before it.
    pub rho_holdout_before: f64,
    pub rho_holdout_after: f64,
    /// ΔBIC of the joint fit against the model before it.
    pub delta_bic: f64,
    /// The round's candidates, each fitted jointly with the effects chosen before.
    pub candidates: Vec<CandidateReport<'a>>,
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
    /// Whitened squares on the windows between the fitting windows, less the model before
    /// it (`decision_rule.between_windows`; null where only screened).
    pub delta_ss_between: f64,
    pub white: bool,
    pub lag1_autocorrelation: ByChannel,
    pub parameters: Parameters,
    pub refits: &'static str,
    pub iterations: usize,
    pub seconds: f64,
    /// Fitted in full (true) or screened only: then rho and delta_bic are those of every third
    /// fitting and held-out window.
    pub refined: bool,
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
    /// ... unless a candidate has delta_bic below this and a held-out rho below
    /// `within_noise_rho_factor` times the base's (then also what a candidate needs).
    pub within_noise_delta_bic_below: f64,
    pub within_noise_rho_factor: f64,
    pub white_if_lag1_below: f64,
    pub candidate_needs_delta_bic_below: f64,
    pub unexplained_if_best_rho_holdout_above: f64,
    pub rho_tie_factor: f64,
    /// Another effect within this of the named one's BIC (and `rho_tie_factor` of its
    /// held-out rho) is listed in `alternatives`.
    pub dbic_alternative: f64,
    /// Where the held-out part is within the noise, also enough: delta_bic below
    /// `between_delta_bic_below`, `delta_ss_between` below `between_delta_ss_below` and a
    /// held-out rho at most `between_rho_factor` times the base's — where `between_counts`
    /// (`method.unlogged_flux` at most `between_if_unlogged_flux_at_most`); elsewhere for an
    /// accelerometer gain above the base's (`between_accel_gain_above`; null where the
    /// accelerometer's walk scales with the gain, `method.walk_in_input` > 0) and for a delay of
    /// the gap reading (`between_always_for`, the parameters it counts for everywhere) only.
    pub between_delta_bic_below: f64,
    pub between_delta_ss_below: f64,
    pub between_rho_factor: f64,
    pub between_if_unlogged_flux_at_most: f64,
    pub between_counts: bool,
    pub between_accel_gain_above: Option<f64>,
    pub between_always_for: &'static [&'static str],
    pub between_windows: &'static str,
    /// Within the noise or above it, also enough for an accelerometer gain: delta_bic below
    /// `candidate_needs_delta_bic_below`, a held-out rho at most `between_rho_factor` times
    /// the base's, and the kinematics (`localization.kinematics`, with the candidate's model)
    /// at least `kinematics_z_at_least` standard errors and `kinematics_step_at_least`
    /// (relative) from the base's gain, the fitted gain within `kinematics_agree_se` of their
    /// standard errors or `kinematics_agree` of their ratio.
    pub kinematics_z_at_least: f64,
    pub kinematics_step_at_least: f64,
    pub kinematics_agree_se: f64,
    pub kinematics_agree: f64,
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
    /// The accelerometer against the curvature of the magnet's measured position (absent
    /// without `z_track` or `a_magnet`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub kinematics: Option<KinematicsReport>,
}

#[derive(Debug, Serialize)]
pub struct KinematicsReport {
    pub note: &'static str,
    /// The accelerometer's reading over the curvature, and its standard error.
    pub gain: f64,
    pub se: f64,
    /// The base model's accelerometer gain, and how many standard errors `gain` is from it.
    pub base: f64,
    pub z: f64,
    pub spans: usize,
    pub outliers: usize,
    pub half_span_s: f64,
}

#[derive(Debug, Serialize)]
pub struct KinematicGainReport {
    pub note: &'static str,
    pub fit: KinematicsReport,
    pub holdout: KinematicsReport,
    /// Normalized RMS of the held-out curvature less its prediction from the accelerometer,
    /// with the model's gain and with the fitting part's line.
    pub nrmse_holdout_before: f64,
    pub nrmse_holdout_after: f64,
    pub names_accel_gain: bool,
    pub hold_z_at_least: f64,
    pub agree_se: f64,
}

#[derive(Debug, Serialize)]
pub struct KinematicDelayReport {
    pub note: &'static str,
    pub delay_s: f64,
    pub reference_s: f64,
    pub nrmse_fit_before: f64,
    pub nrmse_fit_after: f64,
    pub nrmse_holdout_before: f64,
    pub nrmse_holdout_after: f64,
    /// Both at most `shrink_at_most` times the reference's.
    pub confirms: bool,
    pub shrink_at_most: f64,
}

/// The resistance the averaged coil equation reads on one part of the record.
#[derive(Debug, Serialize)]
pub struct ResistanceReport {
    pub r_ohm: f64,
    pub se_ohm: f64,
    /// The model's resistance, and how many standard errors `r_ohm` is from it.
    pub model_ohm: f64,
    pub z: f64,
    pub spans: usize,
}

#[derive(Debug, Serialize)]
pub struct CoilAverageReport {
    pub note: &'static str,
    pub span_s: f64,
    pub fit: ResistanceReport,
    pub holdout: ResistanceReport,
    pub nrmse_holdout_before: f64,
    pub nrmse_holdout_after: f64,
    pub z_at_least: f64,
    pub agree_se: f64,
    /// Whether the answer names the coil's resistance from it.
    pub names_coil_resistance: bool,
}

fn resistance_report(r: crate::diagnose::coil_average::Resistance) -> ResistanceReport {
    ResistanceReport { r_ohm: r.r, se_ohm: r.se, model_ohm: r.model, z: r.z(), spans: r.spans }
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
    /// Correlation of the equation error with the relation's own terms (name: correlation).
    pub correlation_with: std::collections::BTreeMap<&'static str, f64>,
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
    /// How far the voltage between the logged samples can move the flux over a window, in
    /// units of the Hall sensor's noise (0 at the control rate).
    pub unlogged_flux: f64,
    /// Where the base model's residuals' walk is, on the Hall and current channels (before any
    /// flux correction): the multiple of the walk in Cov(third differences of the prediction,
    /// of the residual) — about 1 in the prediction (the logged voltage's error: a slow logger's
    /// sample of a voltage rough at the loop's rate), 0 or less in the measurement. Above 0 a
    /// model's accelerometer gain scales the accelerometer's walk (null: neither walks).
    pub walk_in_input: Option<f64>,
    /// The gain of the flux correction towards the Hall reading at each sample (0: none;
    /// made where `unlogged_flux` is above `unlogged_flux_min`).
    pub flux_correction_gain: f64,
    /// The candidate on whose residuals the correction was judged where the base model's were
    /// not within its conditions (its misfit was the walk) and the first pass answered
    /// `unexplained` (null: judged on the base model's).
    pub flux_correction_judged_on: Option<String>,
    /// The candidate whose residuals the noise models were estimated from, where not the base
    /// model's (a first pass under the base model's was `unexplained` and that candidate
    /// removed at least `renoise_share` of its held-out misfit).
    pub noise_judged_on: Option<String>,
    pub renoise_share: f64,
    /// The Hall reading taken as the model's flux (an input; the Hall channel not compared)
    /// where the gain would be above `flux_gain_max`.
    pub flux_held: bool,
    /// The library effects not looked for because the record cannot show them (where the
    /// flux is held, or corrected with a gain above `noisy_flux_gain`).
    pub not_fitted: Vec<&'static str>,
    pub noisy_flux_gain: f64,
    pub unlogged_flux_min: f64,
    /// The correction is made where the base model's Hall residuals wander by at most this
    /// many times what the unlogged voltage can drive.
    pub unlogged_walk_max: f64,
    /// ... and at least this many times (far less: a flux loop between the samples holds the
    /// flux), and where the Hall noise model's corner is above one per window.
    pub unlogged_walk_min: f64,
    /// ... and where the gain is at most this.
    pub flux_gain_max: f64,
    pub flux_correction: &'static str,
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
        delta_ss_between: c.delta_ss_between,
        white: c.white(),
        lag1_autocorrelation: by_channel(&c.lag1),
        parameters: parameters(&c.params),
        refits: c.refits,
        iterations: c.iterations,
        seconds: c.seconds,
        refined: c.refined,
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
        window_rho_threshold: crate::diagnose::localize::WINDOW_RHO_HIGH,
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
                correlation_with: r.corr.iter().copied().collect(),
                mean_by_gap_m: &r.by_gap,
            })
            .collect(),
        kinematics: loc.kinematics.map(kinematics_report),
    }
}

fn kinematics_report(k: Kinematics) -> KinematicsReport {
    KinematicsReport {
        note: "second difference of the magnet's measured position (gap through the model's gap sensor, taken back by its delay, plus z_track) over ±half_span_s against the accelerometer's triangular sum over the same span (the same quantity, no model); least squares with an intercept, spans 2 half-spans apart, outliers beyond 5 robust standard deviations left out; an accelerometer gain moves the ratio, and so do a gain or a delay of the gap reading",
        gain: k.gain,
        se: k.se,
        base: k.base,
        z: k.z(),
        spans: k.points,
        outliers: k.outliers,
        half_span_s: k.span,
    }
}

fn method(diag: &Diagnosis) -> Method {
    let (o, setup, dt) = (&diag.options, &diag.setup, diag.dt);
    Method {
        comparison: "multiple shooting: 20 ms windows, initial state from the measured gap, flux and track (local quadratic fits, velocities from slopes) refined per window by Gauss-Newton (finite-difference sensitivities; more than one iteration only where one leaves the window above 1.5 times the noise) with the measurements as a weak prior; the model simulated with the logged u and F_track held per sample (RK4, one step per sample, the plant's own right-hand side)",
        residuals: "each channel whitened by its noise model (first-order measurement noise plus, below the control rate, a random walk of the unlogged input), estimated from third differences of the base model's residuals (median absolute deviation); generalized least squares over each window's points",
        fitting: "Levenberg-Marquardt with forward-difference Jacobians on windows every 40 ms of the fitting part; standard errors from (J^T J)^-1 s^2",
        bic: "n ln(RSS/n) + k ln n over the data residuals of the fitting windows, k = the candidate's parameters plus the initial-state entries refined in every window; delta_bic relative to the base model",
        whiteness: "lag-1 autocorrelation of the held-out residuals between consecutive points (1 ms) of a window",
        window_samples: setup.len,
        residual_stride_samples: setup.stride,
        fit_window_spacing_samples: (o.fit_spacing / dt).round() as usize,
        holdout_fraction: o.holdout,
        unlogged_flux: diag.unlogged_flux,
        walk_in_input: diag.walk_in_input,
        flux_correction_gain: diag.flux_gain,
        flux_correction_judged_on: diag.flux_gated_by.clone(),
        noise_judged_on: diag.noise_judged_on.clone(),
        renoise_share: crate::diagnose::RENOISE_SHARE,
        flux_held: diag.flux_held,
        not_fitted: diag.not_fitted(),
        noisy_flux_gain: crate::diagnose::NOISY_FLUX_GAIN,
        unlogged_flux_min: crate::diagnose::UNLOGGED_FLUX_MIN,
        unlogged_walk_max: crate::diagnose::UNLOGGED_WALK_MAX,
        unlogged_walk_min: crate::diagnose::UNLOGGED_WALK_MIN,
        flux_gain_max: crate::diagnose::FLUX_GAIN_MAX,
        flux_correction: "where the logger is slower than the control loop and the voltage between its samples (sigma_u from second differences, through the coil: sigma_u dt / (N S) sqrt(window samples)) can move the flux over a window by more than unlogged_flux_min times the Hall sensor's noise, and the base model's Hall residuals wander as a random walk by at most unlogged_walk_max times what that voltage can drive (more is a model error to be found) and at least unlogged_walk_min times (less: a flux loop between the samples holds the flux), with a Hall noise corner above one per window (a slower 'noise' is a misfit), and the gain is at most flux_gain_max (above it the flux is all but set by each reading and the coil circuit has nothing to be compared with), each window's flux moves towards the Hall reading at every sample by the steady-state Kalman gain of the random walk the base model's Hall residuals show (or, where those wander by more and the record is otherwise unexplained, the best candidate's: flux_correction_judged_on, the record then diagnosed again with the correction); the residuals are then the readings against the flux predicted from the sample before. Where the same conditions hold but the gain is above flux_gain_max, the flux is held instead (flux_held): the Hall reading is the model's flux at every sample and linear between them, the coil voltage the one that drives it, the Hall channel is not compared, and the effects between the voltage and the flux and those a noisy flux input biases are not fitted (not_fitted; the latter also where the correction's gain is above noisy_flux_gain)",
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
        parameters: diag.effects.first().map_or_else(Parameters::new, |e| parameters(&e.params)),
        effects: diag
            .effects
            .iter()
            .map(|e| EffectReport { name: e.effect, variant: e.variant, label: e.label(), parameters: parameters(&e.params) })
            .collect(),
        alternatives: diag
            .alternatives()
            .into_iter()
            .map(|(c, dbic)| AlternativeReport {
                name: c.effect,
                variant: c.variant,
                label: c.label(),
                bic_above_named: dbic,
                rho_holdout: c.rho_holdout,
                parameters: parameters(&c.params),
                why: diag.effects.first().and_then(|e| crate::diagnose::why_alike(e.effect, c.effect)),
            })
            .collect(),
        selection: diag
            .steps
            .iter()
            .map(|s| StepReport {
                added: s.chosen.label(),
                rho_holdout_before: s.rho_before,
                rho_holdout_after: s.chosen.rho_holdout,
                delta_bic: s.chosen.delta_bic,
                candidates: s.ranked.iter().enumerate().map(|(k, c)| candidate_report(k + 1, c)).collect(),
            })
            .collect(),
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
        decided_by_channels: by_channel(&diag.decided_by()),
        channels_missing: crate::diagnose::record::OPTIONAL.iter().copied().filter(|c| !rec.columns().contains(c)).collect(),
        excluded_s: &diag.excluded,
        excluded_setpoint_steps_s: &diag.transients,
        selection_stopped: diag.stopped.iter().enumerate().map(|(k, c)| candidate_report(k + 1, c)).collect(),
        revisions: diag
            .revisions
            .iter()
            .map(|r| RevisionReport {
                removed: &r.out,
                replaced_by: r.into.as_deref(),
                delta_bic: r.delta_bic,
                rho_holdout_before: r.rho_before,
                rho_holdout_after: r.rho_after,
            })
            .collect(),
        restart: diag.restart.as_ref(),
        alike_beside: diag.alike_beside(),
        rho_after: diag.rho_after.map(|(fit, holdout)| Rho { fit, holdout }),
        base_lag1_autocorrelation: by_channel(&diag.base_lag1),
        noise_sigma,
        noise_model: diag
            .noise_models
            .iter()
            .map(|(c, n)| {
                let a = *c == Channel::A;
                (
                    c.name(),
                    NoiseModel {
                        sigma: n.sigma,
                        ar1: n.a,
                        corner_hz: n.corner(dt),
                        random_walk: n.q,
                        random_walk_at_accel_gain: a.then_some(diag.walk_gain),
                        random_walk_scales_with_accel_gain: a.then_some(diag.accel_walk_scales),
                    },
                )
            })
            .collect(),
        decision_rule: DecisionRule {
            none_if_base_rho_at_most: crate::diagnose::RHO_NONE,
            within_noise_delta_bic_below: crate::diagnose::DBIC_STRONG,
            within_noise_rho_factor: crate::diagnose::RHO_SMALL_STEP,
            white_if_lag1_below: crate::diagnose::WHITE_MAX_LAG1,
            candidate_needs_delta_bic_below: crate::diagnose::DBIC_MIN,
            unexplained_if_best_rho_holdout_above: crate::diagnose::RHO_UNEXPLAINED,
            rho_tie_factor: crate::diagnose::RHO_TIE,
            dbic_alternative: crate::diagnose::DBIC_ALTERNATIVE,
            between_delta_bic_below: crate::diagnose::DBIC_BETWEEN,
            between_delta_ss_below: crate::diagnose::DSS_BETWEEN,
            between_rho_factor: crate::diagnose::RHO_NOT_WORSE,
            between_if_unlogged_flux_at_most: crate::diagnose::UNLOGGED_BETWEEN_MAX,
            between_counts: diag.between_counts(),
            between_accel_gain_above: (!diag.accel_walk_scales).then(|| diag.base.get("accel_gain")),
            between_always_for: &crate::diagnose::candidates::READING_DELAY,
            kinematics_z_at_least: crate::diagnose::kinematics::POINTS_TO_GAIN_Z,
            kinematics_step_at_least: crate::diagnose::kinematics::POINTS_TO_GAIN_STEP,
            kinematics_agree_se: crate::diagnose::KINEMATICS_AGREE_SE,
            kinematics_agree: crate::diagnose::KINEMATICS_AGREE,
            between_windows: "the fitting part's windows between the fitting windows (which are spaced two windows apart), never fitted: delta_ss_between is a candidate's whitened sum of squares there less the base model's (or the model before it), each window's initial state refined around the model as on the held-out part",
            ranking: "by rho_holdout, the held-out normalized RMS (prediction error in units of the noise, all channels); only candidates fitted in full (refined) are chosen",
        },
        localization: localization_report(&diag.localization),
        kinematics_updated: diag.kinematics_updated.map(kinematics_report),
        kinematics_point_to_accel_gain: diag.kinematics_point_to_accel_gain().is_some(),
        kinematic_gain: diag.kinematic_gain.map(|k| KinematicGainReport {
            note: "the kinematics on the fitting and held-out parts apart, with the model chosen before them: the fitting part's ratio names the accelerometer's gain where it is decisive against the model's gain (localization's kinematics thresholds), the held-out part's ratio is at least hold_z_at_least standard errors from the model's gain on the same side and within agree_se standard errors of their difference of the fitting part's, and the fitting part's line predicts the held-out curvature better than the model's gain (nrmse_holdout_after < nrmse_holdout_before: the gain's gap shrink); the record is then diagnosed again with the base model's accelerometer at that gain, not fitted, and that answer taken with the gain first where it is not unexplained",
            fit: kinematics_report(k.fit),
            holdout: kinematics_report(k.hold),
            nrmse_holdout_before: k.nrmse_before,
            nrmse_holdout_after: k.nrmse_after,
            names_accel_gain: diag.kinematics_named(),
            hold_z_at_least: crate::diagnose::kinematics::HOLD_Z,
            agree_se: crate::diagnose::kinematics::AGREE_SE,
        }),
        kinematic_delay: diag.delay_shift.map(|k| KinematicDelayReport {
            note: "the curvature of the magnet's measured position (gap read through the updated model's gap sensor, plus z_track) about its least squares line in the accelerometer's triangular sum (localization's kinematics, the spans overlapping), with the gap reading taken back by the updated model's delay and by the base model's: normalized RMS over the curvature's standard deviation, the fitting part about its own line and the held-out part about the fitting part's; a delay of the gap reading is named on this evidence (besides ΔBIC and a held-out rho no worse) where both parts are predicted better by shrink_at_most",
            delay_s: k.delay,
            reference_s: k.reference,
            nrmse_fit_before: k.fit_before,
            nrmse_fit_after: k.fit_after,
            nrmse_holdout_before: k.hold_before,
            nrmse_holdout_after: k.hold_after,
            confirms: k.confirms(),
            shrink_at_most: crate::diagnose::kinematics::DELAY_SHRINK,
        }),
        coil_average: diag.coil_average.map(|c| CoilAverageReport {
            note: "eq (3) averaged over spans of span_s, u_mean - N S (B_end - B_start) / T = R i_mean (the Hall reading through the model's Hall sensor; i the terminal current), its least squares R through the origin on the fitting part and on the held-out part, standard errors from the spans' scatter; the coil's resistance is named from it where both parts are at least z_at_least standard errors from the model's on the same side, within agree_se of each other, and the fitting part's R predicts the held-out spans' balance better (normalized RMS over its standard deviation: the resistance's gap shrink); computed only where the flux is held to the Hall reading, where the shooting does not fit the resistance",
            span_s: crate::diagnose::coil_average::COIL_SPAN,
            fit: resistance_report(c.fit),
            holdout: resistance_report(c.hold),
            nrmse_holdout_before: c.nrmse_before,
            nrmse_holdout_after: c.nrmse_after,
            z_at_least: crate::diagnose::coil_average::COIL_Z,
            agree_se: crate::diagnose::coil_average::COIL_AGREE_SE,
            names_coil_resistance: diag.coil_average_named(),
        }),
        method: method(diag),
        timing_s: diag.seconds.iter().copied().collect(),
        window_predictions: diag.predictions,
    }
}
