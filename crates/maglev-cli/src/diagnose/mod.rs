//! Diagnosis workflow (`maglev diagnose`): compare a measured rig record with a base model,
//! localize the disagreement, name the missing effect from a library of candidates, add it to
//! the model and show the gap shrink on held-out data.
//!
//! 1. **Compare** ([`shoot`]): multiple shooting over 20 ms windows with initial states
//!    estimated per window; residuals of every measured channel in units of its noise σ
//!    (σ estimated from the record's second differences). The last `holdout` fraction of the
//!    record (30 % by default) is never used for fitting.
//! 2. **Localize** ([`localize`]): where the base model's residuals sit in time, gap, flux,
//!    load and frequency, their lag against the inputs, and which physical relation (eq 5,
//!    eq 6, force balance, track equation) the measured channels violate.
//! 3. **Name** ([`candidates`]): screen every candidate effect by Levenberg–Marquardt ([`lm`])
//!    on every third fitting window ([`fit_round`]), fit the leaders in full on the fitting
//!    part; rank by held-out normalized RMS and ΔBIC; check residual whiteness.
//!    Decision: `none` when the base model already predicts the record within its noise and
//!    no candidate is far more decisive; otherwise the best candidate fitted in full if it is
//!    decisively better than the base (ΔBIC) and leaves held-out residuals near the noise;
//!    `unexplained` when no candidate does. Then the forward selection ([`Search::select_more`]) and,
//!    with two effects or more, its revision ([`Search::revise`]: effects that stood in for another
//!    dropped or swapped).
//! 4. **Update**: the base parameters with the effect switched on and its fitted values.

pub mod candidates;
pub mod coil_average;
pub mod error;
pub mod kinematics;
pub mod lm;
pub mod localize;
pub mod model;
pub mod noise;
pub mod record;
pub mod report;
pub mod rng;
pub mod shoot;
pub mod signal;
pub mod synth;

use candidates::{Candidate, Value};
pub use error::DiagnoseError;
use model::{ParamError, PlantParams};
use rayon::prelude::*;
use record::Record;
use shoot::{Channel, Data, Model, Prediction, Setup};
use std::time::Instant;

/// Settings of a diagnosis.
#[derive(Debug, Clone)]
pub struct Options {
    /// Fraction of the record (at its end) held out for validation.
    pub holdout: f64,
    /// Spacing of the fitting windows [s] (the window layout is [`Setup::for_dt`] of the
    /// record's sample period).
    pub fit_spacing: f64,
    /// Show progress bars on stderr.
    pub progress: bool,
}

impl Default for Options {
    fn default() -> Options {
        Options { holdout: 0.3, fit_spacing: 0.04, progress: false }
    }
}

/// A noise model is estimated on every this many windows of the record's tiling (a sample of
/// the record; all windows where the unlogged disturbances are still to be found).
pub const NOISE_SAMPLE_EVERY: usize = 3;

/// Decision thresholds (see [`decide`]).
pub const RHO_NONE: f64 = 1.10;
pub const WHITE_MAX_LAG1: f64 = 0.25;
pub const DBIC_MIN: f64 = -50.0;
pub const RHO_UNEXPLAINED: f64 = 1.30;
/// Candidates whose held-out NRMSE is computed by full prediction (the best fitted in full by held-out
/// normalized RMS; the decision reads only these).
pub const LEADERS_PREDICTED: usize = 3;
/// Candidates within this factor of the best held-out normalized RMS count as equally good;
/// the one with the lowest BIC among them is preferred (parsimony).
pub const RHO_TIE: f64 = 1.02;

/// A candidate of another effect whose BIC is within this of the first effect named, and whose
/// held-out normalized RMS within [`RHO_TIE`] of it, explains the record as well: the record
/// does not tell the two apart, and the report says so.
pub const DBIC_ALTERNATIVE: f64 = 100.0;

/// Effects that explain a record alike, and what would tell them apart (the report's note
/// beside an alternative, [`Diagnosis::alternatives`]).
pub const ALIKE: [(&str, &str, &str); 1] = [(
    "mass_offset",
    "flux_leakage",
    "a payload and a force law weaker by the same factor (k1) give the magnet the same equation of motion; only the track, which carries the payload's weight and not the weaker force's, tells them apart (log z_track and v_track)",
)];

/// A candidate fitted in full whose values are all there.
fn usable(c: &CandidateResult) -> bool {
    c.refined && c.error.is_none() && c.bic.is_finite() && c.rho_holdout.is_finite()
}

/// What tells effects `a` and `b` apart where they explain a record alike ([`ALIKE`]).
pub fn why_alike(a: &str, b: &str) -> Option<&'static str> {
    ALIKE.iter().find(|(x, y, _)| (*x == a && *y == b) || (*x == b && *y == a)).map(|(_, _, why)| *why)
}

/// One fitted candidate.
#[derive(Debug, Clone)]
pub struct CandidateResult {
    pub effect: &'static str,
    pub variant: &'static str,
    pub refits: &'static str,
    pub params: Vec<Value>,
    /// With the effects chosen before (forward selection): their values refitted jointly,
    /// in the order they were chosen.
    pub before: Vec<Vec<Value>>,
    /// The fitted internal coordinates (the head's, then the earlier effects').
    pub theta: Vec<f64>,
    pub fitted: PlantParams,
    pub n_params: usize,
    pub cost_fit: f64,
    pub n_fit: usize,
    pub bic: f64,
    pub delta_bic: f64,
    pub rho_fit: f64,
    pub rho_holdout: f64,
    /// Whitened squares on the fitting part's windows between the fitting windows, less the
    /// reference model's there (never fitted: out of sample).
    pub delta_ss_between: f64,
    /// Held-out NRMSE of the channel where the base model disagrees most (the headline).
    pub nrmse_holdout: f64,
    /// Held-out NRMSE averaged over the channels present.
    pub nrmse_mean_holdout: f64,
    /// Lag-1 autocorrelation of the held-out residuals, per channel present.
    pub lag1: Vec<(Channel, f64)>,
    pub iterations: usize,
    pub error: Option<String>,
    /// Wall time of the fit and its held-out evaluation [s].
    pub seconds: f64,
    /// Fitted in full (every fitting window, refined around the fit): the round's leaders.
    /// The others were screened only: their BIC, ΔBIC and normalized RMS are those of the
    /// screening windows (every third fitting and held-out window; ΔBIC against the model so
    /// far on the same windows).
    pub refined: bool,
    /// The screening's best starting point (the chain's values; empty where not screened).
    pub start: Vec<f64>,
    /// The kinematics of its delay of the gap reading against the base model's, computed once
    /// where asked ([`Between::confirms_delay`]: for the decision, the reason and the revision).
    pub delay_shift: std::sync::OnceLock<Option<kinematics::DelayShift>>,
    /// An effect refused at a bound of its range ([`candidates::refused_at_bound`]: an
    /// attenuator of a noisy input, an amplifier lag) fitted there: which parameter, in words
    /// (it is not named: [`qualifies`]).
    pub at_bound: Option<String>,
}

/// A candidate's name in tables and messages: the effect, and its variant when it has one.
fn label(effect: &str, variant: &str) -> String {
    if variant.is_empty() {
        effect.to_string()
    } else {
        format!("{effect} ({variant})")
    }
}

/// The effects' labels joined by ` + ` (empty when there are none).
fn labels(effects: &[Selected]) -> String {
    effects.iter().map(|e| e.label()).collect::<Vec<_>>().join(" + ")
}

impl CandidateResult {
    pub fn label(&self) -> String {
        label(self.effect, self.variant)
    }
    pub fn white(&self) -> bool {
        self.lag1.iter().all(|(_, r)| r.abs() < WHITE_MAX_LAG1)
    }
}

/// The variant of an accelerometer gain named by the kinematics
/// ([`kinematics::KinematicGain::names`]) rather than by the shooting.
pub const KINEMATICS_VARIANT: &str = "kinematics";
/// The variant of a coil resistance named by the averaged coil equation
/// ([`coil_average::CoilAverage::names`]) rather than by the shooting.
pub const COIL_AVERAGE_VARIANT: &str = "averaged coil equation";

/// The result of a diagnosis.
pub struct Diagnosis {
    /// The answer: an effect name, `none` or `unexplained`.
    pub effect: String,
    pub reason: String,
    pub base: PlantParams,
    pub updated: PlantParams,
    /// The first round's chosen candidate (index into `candidates`), if any.
    pub chosen: Option<usize>,
    /// Every effect named, in order of importance (the order of the forward selection), with
    /// the values of the last joint fit; `effect` is the first's.
    pub effects: Vec<Selected>,
    /// The forward selection's rounds after the first.
    pub steps: Vec<Step>,
    /// The round that added nothing (the selection's stop), its candidates ranked.
    pub stopped: Vec<CandidateResult>,
    /// The changes made after the forward selection stopped ([`Search::revise`]).
    pub revisions: Vec<Revision>,
    /// Where the selection from the first round's pick stayed above the noise and one from
    /// another first effect was taken instead ([`Search::restart`]).
    pub restart: Option<Restart>,
    /// Time ranges [s] left out of the comparison: windows that stand out where the record
    /// does not log the track force (an unlogged disturbance, not an effect of the plant).
    pub excluded: Vec<(f64, f64)>,
    /// Time ranges [s] left out after the set-point's steps ([`shoot::Data::exclude_setpoint_steps`]).
    pub transients: Vec<(f64, f64)>,
    /// Normalized RMS (fit, held out) of the updated model, when an effect was named.
    pub rho_after: Option<(f64, f64)>,
    /// Ranked by held-out normalized RMS (prediction error in units of the noise).
    pub candidates: Vec<CandidateResult>,
    pub noise: Vec<(Channel, f64)>,
    /// The noise model of each channel (estimated from the base model's residuals).
    pub noise_models: Vec<(Channel, noise::ChannelNoise)>,
    /// The accelerometer gain of the model whose residuals gave them ([`Data::walk_gain`]).
    pub walk_gain: f64,
    /// How much of the base model's Hall and current residuals' walk is in the prediction
    /// ([`walk_in_input`]), and whether a model's accelerometer gain therefore scales the
    /// accelerometer's ([`Data::accel_walk_scales`]).
    pub walk_in_input: Option<f64>,
    pub accel_walk_scales: bool,
    pub sigma_u: f64,
    /// The window layout for the record's sample period.
    pub setup: Setup,
    /// The flux correction's gain at each logged sample ([`shoot::flux_gain`]).
    pub flux_gain: f64,
    /// The flux held to the Hall reading ([`Data::hold_flux`]).
    pub flux_held: bool,
    /// [`unlogged_flux`] of the record.
    pub unlogged_flux: f64,
    /// The candidate on whose residuals the flux correction was judged, where not the base
    /// model's ([`regate_flux`]).
    pub flux_gated_by: Option<String>,
    /// The candidate from whose residuals the noise models were estimated, where not the base
    /// model's ([`renoise`]).
    pub noise_judged_on: Option<String>,
    pub n_fit: usize,
    pub n: usize,
    pub dt: f64,
    pub base_rho_fit: f64,
    pub base_rho_holdout: f64,
    pub base_lag1: Vec<(Channel, f64)>,
    pub base_bic: f64,
    /// The channel the headline NRMSE is of: where the base model's residuals are largest
    /// (chosen by the localization, before any candidate is fitted).
    pub nrmse_channel: Channel,
    pub nrmse_before: f64,
    pub nrmse_after: f64,
    /// NRMSE averaged over the channels present.
    pub nrmse_mean_before: f64,
    pub nrmse_mean_after: f64,
    pub nrmse_before_channel: Vec<(Channel, f64)>,
    pub nrmse_after_channel: Vec<(Channel, f64)>,
    pub base_pred: Prediction,
    /// The updated model's prediction; `None` where no effect is named (it is `base_pred`).
    updated_pred: Option<Prediction>,
    pub localization: localize::Localization,
    /// [`kinematics::kinematics`] with the updated model's sensors (its gap sensor's delay,
    /// gain and bias): what the named effects leave of the ratio.
    pub kinematics_updated: Option<kinematics::Kinematics>,
    /// The kinematics on the fitting and held-out parts with the model chosen
    /// ([`kinematics::kinematic_gain`]), where the answer names no accelerometer gain; where
    /// they name one ([`kinematics::KinematicGain::names`]), the record's answer is that of
    /// [`kinematics_first`] (the gain named first, [`KINEMATICS_VARIANT`]), and this is the
    /// first pass's.
    pub kinematic_gain: Option<kinematics::KinematicGain>,
    /// Where the updated model's gap reading is delayed ([`kinematics::DELAY_CONFIRM_MIN`]
    /// beyond the base model's): the kinematics at that delay against the base's
    /// ([`kinematics::delay_shift`]; [`Between::delay_confirm`] names a delay they confirm).
    pub delay_shift: Option<kinematics::DelayShift>,
    /// The averaged coil equation with the model chosen ([`coil_average::coil_average`]; `None`
    /// with too few spans); where it names the resistance
    /// ([`coil_average::CoilAverage::names`]) and the answer does not, so does the answer
    /// ([`coil_average_named`], [`COIL_AVERAGE_VARIANT`]): where the flux is held to the Hall
    /// reading the shooting does not fit the resistance, and where it is corrected towards it
    /// (the shipped FL at 5 kHz with coloured noise) its evidence is weak.
    pub coil_average: Option<coil_average::CoilAverage>,
    pub seconds: Vec<(&'static str, f64)>,
    /// Window predictions run (every pass), each `setup.len` samples: the work done.
    pub predictions: usize,
    pub options: Options,
}

impl Diagnosis {
    /// Whether the windows between the fitting windows counted for the decision
    /// ([`between_counts`]).
    pub fn between_counts(&self) -> bool {
        between_counts(self.unlogged_flux)
    }
    /// Whom the windows between counted for ([`Between`]).
    pub fn between(&self) -> Between<'_> {
        Between { counts: self.between_counts(), base: &self.base, walk_scales: self.accel_walk_scales, rec: None, n_fit: 0 }
    }
    /// The updated model's prediction (the base model's where no effect is named).
    pub fn updated_pred(&self) -> &Prediction {
        self.updated_pred.as_ref().unwrap_or(&self.base_pred)
    }
    /// Held-out residuals in noise units of the updated model (the chosen candidate's; the
    /// base model's when none was chosen).
    pub fn rho_holdout_after(&self) -> f64 {
        self.rho_after.map_or(self.base_rho_holdout, |r| r.1)
    }
    /// The library effects not fitted because the record cannot show them: where the flux is
    /// held, those between the voltage and the flux; where it is held or corrected with a gain
    /// above [`NOISY_FLUX_GAIN`], those a noisy flux input biases.
    pub fn not_fitted(&self) -> Vec<&'static str> {
        not_fitted(self.flux_held, self.flux_gain)
    }
    /// The kinematics with the updated model's sensors where they are decisive against its
    /// accelerometer gain ([`kinematics::Kinematics::decisive`]): the accelerometer gain the
    /// record points to and the diagnosis did not name (or a delay of the gap reading not
    /// named) — where the gain is not fitted ([`Diagnosis::not_fitted`]), or where the fit did
    /// not agree with them or the fitting part did not show it.
    pub fn kinematics_point_to_accel_gain(&self) -> Option<kinematics::Kinematics> {
        self.kinematics_updated.filter(|k| k.decisive())
    }
    /// Whether the kinematics named the accelerometer's gain ([`Diagnosis::kinematic_gain`]).
    pub fn kinematics_named(&self) -> bool {
        self.effects.iter().any(|e| e.variant == KINEMATICS_VARIANT)
    }
    /// ... and nothing else is named: the gap shrink is then the held-out curvature's
    /// ([`kinematics::KinematicGain::nrmse_after`]), not the shooting's.
    pub fn only_kinematics_named(&self) -> bool {
        self.kinematics_named() && self.effects.len() == 1
    }
    /// Whether the averaged coil equation named the coil's resistance
    /// ([`Diagnosis::coil_average`]).
    pub fn coil_average_named(&self) -> bool {
        self.effects.iter().any(|e| e.variant == COIL_AVERAGE_VARIANT)
    }
    /// The channels that carried the decision: those whose held-out NRMSE the updated model
    /// lowers by more than 10 %, with the factor (before / after), largest first; empty when
    /// nothing was named.
    pub fn decided_by(&self) -> Vec<(Channel, f64)> {
        if self.effects.is_empty() {
            return Vec::new();
        }
        let mut v: Vec<(Channel, f64)> = self
            .nrmse_before_channel
            .iter()
            .zip(&self.nrmse_after_channel)
            .map(|(&(c, b), &(_, a))| (c, b / a))
            .filter(|(_, r)| *r > 1.1)
            .collect();
        v.sort_by(|a, b| b.1.partial_cmp(&a.1).unwrap_or(std::cmp::Ordering::Equal));
        v
    }
    /// The first round's candidate (fitted in full) with the lowest held-out normalized RMS.
    pub fn best_held_out(&self) -> Option<&CandidateResult> {
        self.candidates.iter().filter(|c| usable(c)).min_by(|a, b| a.rho_holdout.total_cmp(&b.rho_holdout))
    }
    /// The first effect named as the first round fitted it alone.
    pub fn first_named(&self) -> Option<&CandidateResult> {
        let first = self.effects.first()?;
        self.candidates.iter().find(|c| usable(c) && c.effect == first.effect && c.variant == first.variant)
    }
    /// The first round's candidates of other effects that explain the record as well as the
    /// first effect named ([`DBIC_ALTERNATIVE`], [`RHO_TIE`]), best BIC first; with the BIC's
    /// difference to the named effect's (positive: above it).
    pub fn alternatives(&self) -> Vec<(&CandidateResult, f64)> {
        let Some(named) = self.first_named() else { return Vec::new() };
        let mut v: Vec<(&CandidateResult, f64)> = self
            .candidates
            .iter()
            .filter(|c| usable(c) && c.effect != named.effect && c.rho_holdout <= RHO_TIE * named.rho_holdout)
            .map(|c| (c, c.bic - named.bic))
            .filter(|(_, d)| d.abs() <= DBIC_ALTERNATIVE)
            .collect();
        v.sort_by(|a, b| a.1.total_cmp(&b.1));
        v
    }
    /// The effects named after the first that one not named explains alike where the track
    /// states are not logged ([`ALIKE`]: a flux leakage beside a saturation, where the payload
    /// was hidden). The first effect's are its [`Diagnosis::alternatives`], fitted.
    pub fn alike_beside(&self) -> Vec<Alike> {
        if self.noise.iter().any(|(c, _)| *c == Channel::Z) {
            return Vec::new();
        }
        let named = |e: &str| self.effects.iter().any(|s| s.effect == e);
        let pairs = ALIKE.iter().flat_map(|&(a, b, why)| [(a, b, why), (b, a, why)]);
        self.effects
            .iter()
            .skip(1)
            .flat_map(|e| pairs.clone().filter(move |&(x, _, _)| x == e.effect))
            .filter(|&(_, other, _)| !named(other))
            .map(|(named, alike, why)| Alike { named, alike, why })
            .collect()
    }
    /// The record prepared as the diagnosis compared it: its noise models and excluded ranges
    /// (for the report's plots and tables).
    pub fn data<'a>(&self, rec: &'a Record) -> Data<'a> {
        let mut noise = [noise::ChannelNoise::white(1.0); 6];
        for &(c, n) in &self.noise_models {
            noise[c as usize] = n;
        }
        let mut d = Data::with_noise(rec, self.setup, noise);
        d.walk_gain = self.walk_gain;
        d.input_walk = self.accel_walk_scales;
        d.flux_gain = self.flux_gain;
        if self.flux_held {
            d.hold_flux();
        }
        let samples = |r: &[(f64, f64)]| r.iter().map(|&(a, b)| ((a / self.dt).round() as usize, (b / self.dt).round() as usize)).collect();
        d.excluded = samples(&self.excluded);
        d.transients = samples(&self.transients);
        d
    }
    /// Counts an earlier pass's work in this one's: its predictions and those run on its data
    /// since (`d`, where any were), and its total time as `label`.
    fn count_earlier(&mut self, earlier: &Diagnosis, d: Option<&Data>, label: &'static str) {
        self.predictions += earlier.predictions + d.map_or(0, |d| d.predictions.load(std::sync::atomic::Ordering::Relaxed));
        self.seconds.extend(earlier.seconds.iter().filter(|(k, _)| *k == "total").map(|&(_, v)| (label, v)));
    }
    /// The effects' labels joined by ` + ` (empty when none was named).
    pub fn effects_label(&self) -> String {
        labels(&self.effects)
    }
}

/// An effect the diagnosis names, with its fitted values and standard errors.
#[derive(Debug, Clone)]
pub struct Selected {
    pub effect: &'static str,
    pub variant: &'static str,
    pub params: Vec<Value>,
}

impl Selected {
    fn of(effect: &'static str, variant: &'static str, params: &[Value]) -> Selected {
        Selected { effect, variant, params: params.to_vec() }
    }
    pub fn label(&self) -> String {
        label(self.effect, self.variant)
    }
}

/// A round of the forward selection after the first: the candidates fitted with the effects
/// chosen before (jointly), and the one added.
#[derive(Debug, Clone)]
pub struct Step {
    /// The model this round added to (its effects' labels joined by ` + `).
    pub to: String,
    /// Held-out normalized RMS of the model before this round.
    pub rho_before: f64,
    pub chosen: CandidateResult,
    /// This round's candidates ranked by held-out normalized RMS (the chosen one among them).
    pub ranked: Vec<CandidateResult>,
}

/// A change of the forward selection's answer after it stopped: an effect swapped for one it
/// had left out, or dropped (see [`Search::revise`]).
#[derive(Debug, Clone)]
pub struct Revision {
    /// The effect taken out (or the two, joined by ` + `).
    pub out: String,
    /// The effect put in its place (`None`: dropped).
    pub into: Option<String>,
    /// ΔBIC of the revised model against the one before.
    pub delta_bic: f64,
    pub rho_before: f64,
    pub rho_after: f64,
}

impl Revision {
    pub fn describe(&self) -> String {
        match &self.into {
            Some(c) => format!("{} replaced by {c}", self.out),
            None => format!("{} dropped", self.out),
        }
    }
}

/// The forward selection run again from another first effect ([`Search::restart`]; as
/// report.json has it).
#[derive(Debug, Clone, serde::Serialize)]
pub struct Restart {
    /// The first round's pick, where the greedy selection started.
    pub greedy_first: String,
    /// The effects it named (joined by ` + `) and the held-out ρ they left.
    pub greedy_effects: String,
    pub greedy_rho_holdout: f64,
    /// The first effect the selection taken instead started from.
    #[serde(rename = "restarted_from")]
    pub from: String,
}

/// An effect named after the first that another, not named, explains alike where the track
/// states are not logged ([`Diagnosis::alike_beside`]; as report.json has it).
#[derive(Debug, Clone, Copy, serde::Serialize)]
pub struct Alike {
    /// The effect named.
    pub named: &'static str,
    /// The effect not named that would explain the record alike.
    pub alike: &'static str,
    /// What would tell them apart ([`ALIKE`]).
    pub why: &'static str,
}

impl Restart {
    pub fn describe(&self) -> String {
        format!(
            "the selection from {} left the held-out part at {:.2} times the noise ({}), the one from {} within it",
            self.greedy_first, self.greedy_rho_holdout, self.greedy_effects, self.from
        )
    }
}

/// What the forward selection (and its revision) found after the first round's pick.
pub struct Selection<'c> {
    pub steps: Vec<Step>,
    /// The round that added nothing, its candidates ranked.
    pub stopped: Vec<CandidateResult>,
    pub revisions: Vec<Revision>,
    /// The effects in order of importance, with the values of the last joint fit.
    pub effects: Vec<Selected>,
    /// The last joint fit (the first round's pick where nothing changed it).
    pub last: CandidateResult,
    chosen: Vec<(&'c Candidate, Vec<f64>)>,
}

/// At most this many effects are named.
pub const MAX_EFFECTS: usize = 3;
/// A further effect must bring the held-out normalized RMS below this fraction of the model's
/// before it (besides ΔBIC < [`DBIC_MIN`] against that model).
pub const RHO_STEP: f64 = 0.95;
/// Where the model is already within the noise, a further effect (or a first one) must still
/// lower the held-out normalized RMS by this factor.
pub const RHO_SMALL_STEP: f64 = 0.995;
/// ... and be far more decisive than [`DBIC_MIN`]: below the noise the estimated noise model
/// has absorbed part of any misfit, and small gains of the likelihood are no longer evidence
/// (a lag candidate that only smooths the input of a slow logger gains some hundreds).
pub const DBIC_STRONG: f64 = -1000.0;
/// ... or decisive on the fitting part ([`DBIC_BETWEEN`]) and as decisive out of sample on
/// the fitting part's windows between the fitting windows ([`DSS_BETWEEN`] whitened squares),
/// the held-out part no worse than its own scatter makes it ([`RHO_NOT_WORSE`]; about 0.4 % on
/// 30 000 whitened samples).
pub const DBIC_BETWEEN: f64 = -300.0;
pub const DSS_BETWEEN: f64 = -300.0;
pub const RHO_NOT_WORSE: f64 = 1.002;
/// An accelerometer gain the kinematics confirm ([`Between::kinematics_confirm`]) agrees with
/// their ratio within this many of its standard errors ...
pub const KINEMATICS_AGREE_SE: f64 = 3.0;
/// ... or this fraction of it.
pub const KINEMATICS_AGREE: f64 = 0.03;
/// The windows between count only where the voltage between the logger's samples can move the
/// flux over a window by at most this many times the Hall sensor's noise
/// ([`Diagnosis::unlogged_flux`]) — except for an accelerometer gain above the reference's and
/// a delay of the gap reading ([`Between::counts_for`]).
pub const UNLOGGED_BETWEEN_MAX: f64 = 2.0;

/// Whether the windows between the fitting windows count where the voltage between the logger's
/// samples can move the flux over a window by `unlogged_flux` Hall noise σ
/// ([`UNLOGGED_BETWEEN_MAX`]).
pub fn between_counts(unlogged_flux: f64) -> bool {
    unlogged_flux <= UNLOGGED_BETWEEN_MAX
}

/// Whether the windows between the fitting windows count for a candidate ([`qualifies`]).
#[derive(Debug, Clone, Copy)]
pub struct Between<'a> {
    /// For every candidate ([`between_counts`]).
    pub counts: bool,
    /// The base model (the values an attenuating parameter is judged against).
    pub base: &'a PlantParams,
    /// [`Data::accel_walk_scales`].
    pub walk_scales: bool,
    /// The record, for the kinematics of an accelerometer gain ([`Between::kinematics_confirm`])
    /// and of a delay of the gap reading ([`Between::delay_confirm`]; `None`: not judged) ...
    pub rec: Option<&'a Record>,
    /// ... whose first `n_fit` samples are fitted.
    pub n_fit: usize,
}

impl Between<'_> {
    /// Beyond [`UNLOGGED_BETWEEN_MAX`] the base model misses the voltage between the samples the
    /// same way in every window, and a candidate that takes up part of that misfit does better
    /// between the fitting windows too: a smaller accelerometer gain, whose smaller predicted
    /// acceleration carries less of the voltage's error (errors in variables: on the sweeps'
    /// effect-free records every such gain decisive on both parts of the fitting data was 0.57–0.82).
    /// A parameter that attenuates below the base's value ([`candidates::ATTENUATE_BELOW_THE_BASE`])
    /// but came out above it carries more of that error, not less: the windows between count
    /// for it (the fast PD at 1 kHz: a gain of 1.081 fitted at 1.069, ΔBIC −2500 and Δ between
    /// −2605, the held-out part within 0.2 % of the base's).
    /// Where the accelerometer's walk scales with the gain ([`Data::accel_walk_scales`]) the criterion
    /// carries that error itself and no direction is favoured: not there.
    /// A delay of the gap reading ([`candidates::READING_DELAY`]) shifts the reading in time and
    /// changes nothing of the response to the voltage: the windows between count for it everywhere
    /// (the shipped FL's delays at 1-5 kHz, its flux loop running between the logger's samples:
    /// ΔBIC down to −734 and Δ between down to −930).
    pub fn counts_for(&self, c: &CandidateResult) -> bool {
        let a_reading_delay = !c.params.is_empty() && c.params.iter().all(|p| candidates::READING_DELAY.contains(&p.name.as_str()));
        self.counts
            || a_reading_delay
            || (!self.walk_scales
                && c.params
                    .iter()
                    .any(|p| candidates::ATTENUATE_BELOW_THE_BASE.contains(&p.name.as_str()) && p.value > self.base.get(&p.name)))
    }

    /// An accelerometer gain that the kinematics confirm: with the candidate's model (its gap
    /// sensor, the earlier effects' delay among them) the accelerometer's reading over the
    /// curvature of the magnet's measured position ([`kinematics::kinematics`]) is decisive
    /// against the base model's gain ([`kinematics::POINTS_TO_GAIN_Z`],
    /// [`kinematics::POINTS_TO_GAIN_STEP`]) and the candidate's fitted gain within
    /// [`KINEMATICS_AGREE_SE`] of its standard errors or [`KINEMATICS_AGREE`] of it. The
    /// kinematics hold no force law, coil or voltage: a gain the fit reaches by attenuating a
    /// noisy input (errors in variables) does not agree with them, and one the fitting part
    /// shows only weakly (a slow logger's unlogged voltage in every window) is confirmed by a
    /// measurement the comparison did not use.
    pub fn kinematics_confirm(&self, (gain, k): (f64, kinematics::Kinematics)) -> bool {
        k.decisive_against(self.base.get("accel_gain"))
            && (gain - k.gain).abs() <= (KINEMATICS_AGREE_SE * k.se).max(KINEMATICS_AGREE * k.gain)
    }

    /// An accelerometer gain the kinematics contradict: with the candidate's model their ratio
    /// is not decisive against the base model's gain ([`kinematics::Kinematics::decisive_against`])
    /// and contradicts the fitted one ([`kinematics::Kinematics::contradicts`]) — the
    /// accelerometer reads the measured motion as the base model has it, and the fit reached its
    /// gain by taking up another misfit (a gain of 0.5, at its bound, beside a magnetic
    /// saturation under the shipped FL at 5 kHz with 500 Hz noise, where the ratio was
    /// 1.010 ± 0.008; 1.019 swapped in for a coil resistance beside an eddy current under the
    /// fast PD at 1 kHz, the ratio 1.0002 ± 0.0006). Judged in [`qualifies`] and in the
    /// revision's changes ([`Search::revise`]).
    pub fn kinematics_contradict(&self, (gain, k): (f64, kinematics::Kinematics)) -> bool {
        !k.decisive_against(self.base.get("accel_gain")) && k.contradicts(gain)
    }

    /// A candidate's fitted accelerometer gain and the kinematics with its model (its gap
    /// sensor, the earlier effects' delay among them), for [`Between::kinematics_confirm`] and
    /// [`Between::kinematics_contradict`]: `None` where it fits no gain, the record has no
    /// comparison or is not judged (`rec`). A pass over the whole record.
    pub fn gain_kinematics(&self, c: &CandidateResult) -> Option<(f64, kinematics::Kinematics)> {
        let p = c.params.iter().find(|p| p.name == "accel_gain")?;
        let k = kinematics::kinematics(self.rec?, &c.fitted.model().ok()?)?;
        Some((p.value, k))
    }

    /// A delay of the gap reading that the kinematics confirm: the candidate fits the reading's
    /// delay alone ([`candidates::READING_DELAY`]) and [`Between::confirms_delay`] its model. A
    /// measurement the comparison did not use, where the shooting's evidence is weak (the delay
    /// shows only while the gap moves; the shipped FL's flux loop runs between a slow logger's
    /// samples).
    pub fn delay_confirm(&self, c: &CandidateResult) -> bool {
        matches!(c.params.as_slice(), [p] if candidates::READING_DELAY.contains(&p.name.as_str())) && self.confirms_delay(c)
    }

    /// Whether the kinematics confirm the delay of the gap reading of a candidate's model: at
    /// least [`kinematics::DELAY_CONFIRM_MIN`] longer than the base model's, and the
    /// accelerometer predicting the curvature of the magnet's measured position better at that
    /// delay than at the base's, on the fitting part and on the held-out part
    /// ([`kinematics::DelayShift::confirms`]). The revision keeps such a delay
    /// ([`Search::revise`]: an amplifier lag of 0.41 ms swapped in for a confirmed 0.88 ms delay at
    /// ΔBIC −119 on the outside 2 kHz record, whose hidden delay is 0.7 ms).
    pub fn confirms_delay(&self, c: &CandidateResult) -> bool {
        let Some(rec) = self.rec else { return false };
        let reference = self.base.get("gap_sensor_delay");
        c.delay_shift
            .get_or_init(|| c.fitted.model().ok().and_then(|m| kinematics::delay_kinematics(rec, &m, reference, self.n_fit)))
            .is_some_and(|k| k.confirms())
    }

    /// Where the windows between do not count for every candidate, those they count for
    /// ([`Between::counts_for`]), in words.
    pub fn counted_for(&self) -> &'static str {
        if self.walk_scales {
            BETWEEN_READING_DELAY
        } else {
            BETWEEN_READING_DELAY_AND_ABOVE_THE_BASE
        }
    }
}

/// The candidates the windows between count for everywhere ([`candidates::READING_DELAY`]), in words.
pub const BETWEEN_READING_DELAY: &str = "for a delay of the gap reading";
/// ... and, where the accelerometer's walk does not scale with the gain, for a gain above the base's.
pub const BETWEEN_READING_DELAY_AND_ABOVE_THE_BASE: &str = "for a delay of the gap reading and an accelerometer gain above the base's";

/// The path of [`qualifies`] through the windows between the fitting windows, in words.
pub fn between_rule() -> String {
    format!("ΔBIC < {DBIC_BETWEEN}, Δ between (whitened squares on the windows between the fitting windows) < {DSS_BETWEEN} and a held-out ρ at most {RHO_NOT_WORSE} times")
}
/// The forward selection runs again from at most this many other first effects where it
/// leaves the held-out part above the noise ([`Search::restart`]).
pub const RESTARTS: usize = 2;

/// At most this many revisions ([`Search::revise`]).
pub const MAX_REVISIONS: usize = 3;

/// The windows and reference values of a round against the model so far: the noise model
/// anew from that model's residuals (what the base model missed and the noise model absorbed,
/// the random walk of the unlogged input, is then no longer counted as noise), the fitting
/// and held-out windows refined with it, its BIC there and on the screening windows, and its
/// held-out normalized RMS.
struct Round<'a> {
    d: Data<'a>,
    w: Windows,
    bic: f64,
    screen_bic: f64,
    rho: f64,
}

impl<'a> Round<'a> {
    fn new(m: &Model, d: &Data<'a>, fit_starts: &[usize], n_fit: usize, n_params: usize) -> Round<'a> {
        let setup = d.setup;
        let mut dn = d.clone();
        dn.set_noise_from(&shoot::predict_every(m, d, 0, d.rec.len(), &setup, NOISE_SAMPLE_EVERY));
        let fit = shoot::Frozen::new(m, &dn, fit_starts, &setup);
        let hold = shoot::Frozen::new(m, &dn, &dn.windows(n_fit, dn.rec.len(), setup.len), &setup);
        let between = shoot::Frozen::new(m, &dn, &between_starts(&dn, fit_starts, n_fit), &setup);
        let w = Windows::new(fit, hold, between, m, &dn);
        let e = w.eval(&w.fit, m, &dn);
        let bic = bic(e.ss.iter().sum(), e.n_data, n_params as f64 + e.n_states);
        let screen_bic = w.screen_bic(m, &dn, n_params);
        let rho = w.eval(&w.hold, m, &dn).rho();
        Round { d: dn, w, bic, screen_bic, rho }
    }
}

/// The effects of a fitted chain with their values (the head's first, then the earlier ones').
fn values_of<'c>(chain: &Chain<'c>, theta: &[f64]) -> Vec<(&'c Candidate, Vec<f64>)> {
    let mut off = chain.head.params.len();
    let mut out = vec![(chain.head, theta[..off].to_vec())];
    for (k, _) in &chain.before {
        let n = k.params.len();
        out.push((*k, theta[off..off + n].to_vec()));
        off += n;
    }
    out
}

/// The chosen effects (in order of importance) with the physical values of a chain's fit `r`.
fn selected_of(chosen: &[(&Candidate, Vec<f64>)], chain: &Chain, r: &CandidateResult) -> Vec<Selected> {
    chosen
        .iter()
        .map(|(c, _)| {
            let params = if c.effect == chain.head.effect {
                &r.params
            } else {
                let j = chain.before.iter().position(|(k, _)| k.effect == c.effect).expect("in the chain");
                &r.before[j]
            };
            Selected::of(c.effect, c.variant, params)
        })
        .collect()
}

/// A chain with `head` fitted after the `chosen` effects (the earlier before it, latest
/// first, each at its value).
fn chain_after<'c>(head: &'c Candidate, chosen: &[(&'c Candidate, Vec<f64>)]) -> Chain<'c> {
    Chain { head, before: chosen.iter().rev().map(|(k, t)| (*k, t.clone())).collect() }
}

/// A chain of the chosen effects (the latest chosen as head) and its values in the chain's
/// order.
fn chain_of<'c>(chosen: &[(&'c Candidate, Vec<f64>)]) -> Option<(Chain<'c>, Vec<f64>)> {
    let (head, rest) = chosen.split_last()?;
    let chain = chain_after(head.0, rest);
    let theta = head.1.iter().chain(chain.before.iter().flat_map(|(_, t)| t)).copied().collect();
    Some((chain, theta))
}

/// What the forward selection and its revision work with: the library, the base model, the
/// record and its fitting windows.
struct Search<'c, 'd> {
    lib: &'c [Candidate],
    base: &'c PlantParams,
    d: &'c Data<'d>,
    fit_starts: &'c [usize],
    n_fit: usize,
    /// The headline channel.
    dom: Channel,
    /// Where the windows between the fitting windows count ([`qualifies`]).
    between: Between<'c>,
    progress: bool,
}

impl<'c> Search<'c, '_> {
    /// A round's windows and references against the model of `r`.
    fn round(&self, r: &CandidateResult) -> Option<Round<'c>> {
        let m = model_of(&r.fitted).ok()?;
        Some(Round::new(&m, self.d, self.fit_starts, self.n_fit, r.n_params))
    }

    /// Forward selection from the first round's pick: fit every remaining effect of the
    /// library jointly with the chosen ones on windows refined with the model so far, and add
    /// the best if it is decisively better (ΔBIC < [`DBIC_MIN`] against that model) and
    /// predicts the held-out part better (by [`RHO_STEP`] while the model so far is above
    /// [`RHO_NONE`]; below it by [`RHO_SMALL_STEP`] with ΔBIC < [`DBIC_STRONG`]); stop
    /// otherwise, or at [`MAX_EFFECTS`]. Then, with two effects or more, [`Search::revise`].
    fn select_more(&self, first: &CandidateResult) -> Option<Selection<'c>> {
        let c0 = self.lib.iter().find(|c| c.effect == first.effect && c.variant == first.variant)?;
        let mut sel = Selection {
            steps: Vec::new(),
            stopped: Vec::new(),
            revisions: Vec::new(),
            effects: vec![Selected::of(first.effect, first.variant, &first.params)],
            last: first.clone(),
            chosen: vec![(c0, first.theta.clone())],
        };
        while sel.chosen.len() < MAX_EFFECTS {
            let Some(round) = self.round(&sel.last) else { break };
            let d = &round.d;
            let chains: Vec<Chain> = self
                .lib
                .iter()
                .filter(|c| sel.chosen.iter().all(|(k, _)| k.effect != c.effect))
                .map(|c| chain_after(c, &sel.chosen))
                .collect();
            let pb = progress_bar(chains.len(), self.progress, &format!("effect {}", sel.chosen.len() + 1));
            let (index, mut ranked): (Vec<usize>, Vec<CandidateResult>) = fit_round_indexed(
                &chains,
                self.base,
                d,
                &round.w,
                &|_| (&round.w.screen, &round.w.hold_screen),
                (round.bic, round.screen_bic),
                None,
                &pb,
            )
            .into_iter()
            .unzip();
            pb.finish_and_clear();
            let qualified: Vec<usize> = (0..ranked.len())
                .filter(|&i| qualifies(&ranked[i], round.rho, self.between) && !self.stacks_an_attenuator(&ranked[i], &sel.chosen))
                .collect();
            let Some(pick) = parsimonious(&ranked, &qualified) else {
                sel.stopped = ranked;
                break;
            };
            predict_nrmse(&mut ranked, &[pick], d, self.n_fit, self.dom);
            if predicts_worse(&ranked[pick], sel.last.nrmse_holdout) {
                sel.stopped = ranked;
                break;
            }
            let chain = &chains[index[pick]];
            let r = ranked[pick].clone();
            sel.chosen = values_of(chain, &r.theta).into_iter().rev().collect();
            let to = labels(&sel.effects);
            sel.effects = selected_of(&sel.chosen, chain, &r);
            sel.last = r.clone();
            sel.steps.push(Step { to, rho_before: round.rho, chosen: r, ranked });
        }
        if sel.chosen.len() >= 2 {
            self.revise(&mut sel);
        }
        Some(sel)
    }

    /// The forward selection is greedy: its first effect is the one that alone explains the
    /// record best, and where two effects are hidden that can be a stand-in for both, which the
    /// further ones then patch without reaching the noise (a saturation + payload pair without
    /// the track states: a gap-sensor gain alone at 1.18 times the noise, or with a Hall offset
    /// and a flux leakage at 1.12). Where the selection from the first round's pick (`greedy`)
    /// names effects that leave the held-out part above [`RHO_NONE`] (and not above
    /// [`RHO_UNEXPLAINED`] unless the noise models are already those of a better model's
    /// residuals, `renoised`: an `unexplained` answer has them estimated again from the best
    /// candidate's first, [`renoise`], and that pass restarts), it runs again from each of the
    /// [`RESTARTS`] next candidates of the first round's `results` (ranked by held-out ρ) that
    /// improve on the base model's held-out `base_rho` as a first effect must ([`DBIC_MIN`],
    /// [`RHO_STEP`]), screened or fitted in full (only the round's leaders are fitted in full,
    /// and the stand-in leads). A selection of two effects or more that brings the held-out part
    /// within the noise and [`RHO_STEP`] below the greedy one's (once more for each effect
    /// beyond the greedy one's, as in the forward selection: a restart that named an
    /// accelerometer gain, a second track mode and a sensor bias at 1.049 beside a greedy answer
    /// at 1.108 is not taken), fitted at no bound, is taken instead: the fewest effects, then
    /// the fewest parameters (each of them within the noise), then the lowest held-out ρ.
    /// Returns the first round's index of its first effect and the selection.
    fn restart(
        &self,
        results: &[CandidateResult],
        base_rho: f64,
        pick: usize,
        greedy: &Selection<'c>,
        renoised: bool,
    ) -> Option<(usize, Selection<'c>)> {
        if greedy.last.rho_holdout <= RHO_NONE || (greedy.last.rho_holdout > RHO_UNEXPLAINED && !renoised) {
            return None;
        }
        let first = |c: &CandidateResult| {
            c.error.is_none() && c.at_bound.is_none() && c.delta_bic < DBIC_MIN && c.rho_holdout < RHO_STEP * base_rho
        };
        let others: Vec<usize> = (0..results.len()).filter(|&i| i != pick && first(&results[i])).take(RESTARTS).collect();
        // Each effect beyond the greedy selection's pays its step, as in the forward selection.
        let step = |s: &Selection| RHO_STEP.powi(1 + s.effects.len().saturating_sub(greedy.effects.len()) as i32);
        let better = |s: &Selection| {
            s.effects.len() >= 2
                && s.last.rho_holdout <= RHO_NONE
                && s.last.rho_holdout < step(s) * greedy.last.rho_holdout
                && s.last.at_bound.is_none()
                && s.last.error.is_none()
        };
        others.into_iter().filter_map(|i| Some((i, self.select_more(&results[i])?))).filter(|(_, s)| better(s)).min_by(|(_, a), (_, b)| {
            (a.effects.len(), a.last.n_params)
                .cmp(&(b.effects.len(), b.last.n_params))
                .then(a.last.rho_holdout.total_cmp(&b.last.rho_holdout))
        })
    }

    /// Where the voltage between a slow logger's samples misfits every window alike (the windows
    /// between do not count, [`between_counts`]), an effect that attenuates a noisy input
    /// ([`candidates::INPUT_NOISE_ATTENUATORS`]) takes up part of that misfit in the held-out
    /// windows too. Beside another one already chosen, what it gains there is that misfit's, and
    /// it is not added unless the kinematics confirm it ([`Between::kinematics_confirm`]): under
    /// the rig FL at 1 kHz without the track states an eddy current was named with an
    /// accelerometer gain of 0.83 beside it (held-out ρ 0.95 → 0.91, ΔBIC −2705), and of 0.90 on
    /// another record of the same firmware and logger.
    fn stacks_an_attenuator(&self, c: &CandidateResult, chosen: &[(&Candidate, Vec<f64>)]) -> bool {
        let attenuates = |e: &str| candidates::INPUT_NOISE_ATTENUATORS.contains(&e);
        !self.between.counts
            && attenuates(c.effect)
            && chosen.iter().any(|(k, _)| attenuates(k.effect))
            && !self.between.gain_kinematics(c).is_some_and(|g| self.between.kinematics_confirm(g))
    }

    /// The forward selection adds one effect at a time, and effects that stood in for a
    /// missing one early (a second track mode, or a force law and a core reluctance together,
    /// for a gap-sensor bias) stay once the others join. The revision takes each chosen effect
    /// out, and each pair of them, and refits the rest jointly: without them (a drop) and with
    /// every effect left out in their place (a swap: screened, the leaders fitted in full, as
    /// a round). It makes the best change by BIC where that is decisive (ΔBIC < [`DBIC_MIN`])
    /// at a held-out normalized RMS no higher, or where the change has fewer parameters and a
    /// lower BIC and the held-out normalized RMS stays within [`RHO_TIE`] of the model before;
    /// never into an attenuator of a noisy input fitted at its bound (as [`qualifies`]).
    /// Again until nothing changes (at most [`MAX_REVISIONS`]).
    fn revise(&self, sel: &mut Selection<'c>) {
        let base = self.base;
        for _ in 0..MAX_REVISIONS {
            let Some(round) = self.round(&sel.last) else { return };
            let d = &round.d;
            let w = &round.w;
            let k = sel.chosen.len();
            // What may be taken out: each effect, and each pair.
            let mut outs: Vec<Vec<usize>> = (0..k).map(|i| vec![i]).collect();
            for i in 0..k {
                for j in i + 1..k {
                    outs.push(vec![i, j]);
                }
            }
            let kept = |out: &[usize]| -> Vec<(&'c Candidate, Vec<f64>)> {
                sel.chosen.iter().enumerate().filter(|(j, _)| !out.contains(j)).map(|(_, c)| c.clone()).collect()
            };
            // Drops: the rest refitted from their values (where something is left).
            let drops: Vec<(usize, Option<CandidateResult>)> = (0..outs.len())
                .into_par_iter()
                .filter(|&o| outs[o].len() < k)
                .map(|o| {
                    let fit = || {
                        let (chain, theta) = chain_of(&kept(&outs[o]))?;
                        let s1 = refine_on_screen(&chain, base, d, w, &theta)?;
                        refine_in_full(&chain, base, d, w, round.bic, s1)
                    };
                    (o, fit())
                })
                .collect();
            // Swaps: every effect left out in their place (`swap_out[s]`: what chain `s` takes out).
            let (mut swap_out, mut chains) = (Vec::new(), Vec::new());
            for (o, out) in outs.iter().enumerate() {
                let rest = kept(out);
                for c in self.lib.iter().filter(|c| sel.chosen.iter().all(|(s, _)| s.effect != c.effect)) {
                    swap_out.push(o);
                    chains.push(chain_after(c, &rest));
                }
            }
            // Each swap is screened on windows refined with the effects it keeps (as a round
            // of the forward selection on those with the model so far): windows refined with
            // the effects taken out favour the effects that imitate them.
            let screens: Vec<(shoot::Frozen, shoot::Frozen)> = outs
                .par_iter()
                .map(|out| {
                    let kept = kept(out).iter().fold(base.clone(), |p, (c, t)| c.apply(&p, t));
                    match model_of(&kept) {
                        Ok(m) => (w.screen.warm(&m, d, &d.setup), w.hold_screen.warm(&m, d, &d.setup)),
                        Err(_) => (w.screen.subset(1), w.hold_screen.subset(1)),
                    }
                })
                .collect();
            let pb = progress_bar(chains.len(), self.progress, "revising");
            let screen_of = |i: usize| (&screens[swap_out[i]].0, &screens[swap_out[i]].1);
            let group = |i: usize| swap_out[i];
            let ranked = fit_round_indexed(&chains, base, d, w, &screen_of, (round.bic, round.screen_bic), Some(&group), &pb);
            pb.finish_and_clear();
            // A delay of the gap reading the kinematics confirm is kept.
            let keep_delay = self.between.confirms_delay(&sel.last);
            let accepts = |r: &CandidateResult| {
                let ok = if r.n_params < sel.last.n_params {
                    r.delta_bic < 0.0 && r.rho_holdout <= RHO_TIE * round.rho
                } else {
                    r.delta_bic < DBIC_MIN && r.rho_holdout <= round.rho
                };
                r.refined
                    && r.error.is_none()
                    && r.at_bound.is_none()
                    && ok
                    && !self.between.gain_kinematics(r).is_some_and(|g| self.between.kinematics_contradict(g))
                    && (!keep_delay || self.between.confirms_delay(r))
            };
            // The best change: (what is taken out, the swap's chain or none, its fit).
            let changes = drops
                .into_iter()
                .filter_map(|(o, r)| Some((o, None, r?)))
                .chain(ranked.into_iter().map(|(s, r)| (swap_out[s], Some(s), r)));
            // A swap does not stack an attenuator on another one kept ([`Search::stacks_an_attenuator`]).
            let stacks =
                |o: usize, swap: Option<usize>, r: &CandidateResult| swap.is_some() && self.stacks_an_attenuator(r, &kept(&outs[o]));
            let best = changes
                .filter(|&(o, swap, ref r)| accepts(r) && !stacks(o, swap, r))
                .min_by(|a, b| nan_last(a.2.bic).total_cmp(&nan_last(b.2.bic)));
            let Some((o, swap, mut r)) = best else { return };
            let out = &outs[o];
            let chain = match swap {
                Some(s) => chains[s].clone(),
                None => match chain_of(&kept(out)) {
                    Some((c, _)) => c,
                    None => return,
                },
            };
            // The new effect takes the place of the first taken out (in order of importance),
            // every effect with the values of the joint fit.
            let values = values_of(&chain, &r.theta);
            let value = |c: &Candidate| values.iter().find(|(v, _)| v.effect == c.effect).expect("in the chain").1.clone();
            let mut next: Vec<(&Candidate, Vec<f64>)> = Vec::new();
            for (j, (c, _)) in sel.chosen.iter().enumerate() {
                if !out.contains(&j) {
                    next.push((c, value(c)));
                } else if j == out[0] && swap.is_some() {
                    next.push((chain.head, value(chain.head)));
                }
            }
            candidate_nrmse(&mut r, d, self.n_fit, self.dom);
            sel.revisions.push(Revision {
                out: out.iter().map(|&j| label(sel.chosen[j].0.effect, sel.chosen[j].0.variant)).collect::<Vec<_>>().join(" + "),
                into: swap.map(|_| label(chain.head.effect, chain.head.variant)),
                delta_bic: r.delta_bic,
                rho_before: round.rho,
                rho_after: r.rho_holdout,
            });
            sel.effects = selected_of(&next, &chain, &r);
            sel.chosen = next;
            sel.last = r;
            if sel.chosen.len() < 2 {
                return;
            }
        }
    }
}

/// Whether a candidate (fitted in full, without error) may be named against a reference model
/// with held-out normalized RMS `ref_rho`: decisively better on the fitting part (ΔBIC below
/// [`DBIC_MIN`]) and better on the held-out part (by [`RHO_STEP`]); where the reference is
/// already within the noise, far more decisive ([`DBIC_STRONG`], [`RHO_SMALL_STEP`]: the noise
/// model estimated from its residuals absorbs part of any misfit, and a lag that only smooths
/// a slow logger's input gains some hundreds) — or as above the noise where the held-out part
/// says so as clearly ([`RHO_STEP`]: an accelerometer gain of 1.074 under the shipped FL with
/// ΔBIC −881 lowered the held-out ρ from 1.061 to 0.980) — or, within the noise and where
/// the windows between count for it ([`Between::counts_for`]), decisive on the fitting part
/// and out of sample between the fitting windows alike ([`DBIC_BETWEEN`], [`DSS_BETWEEN`]) at a held-out ρ no worse ([`RHO_NOT_WORSE`]): a
/// sensor delay shows only while the gap moves, and the held-out part's set-point steps are
/// small. The same rule for the first effect and for every further one of the forward
/// selection.
///
/// An effect fitted at a bound of its range ([`CandidateResult::at_bound`],
/// [`candidates::refused_at_bound`]: an amplifier lag at 5 ms and a track's stiffness at
/// either end of its range as well) is not named; an attenuator of a noisy input there: the
/// fit takes up the input's noise (errors in variables) as far as the range lets it (an accelerometer gain of 0.5 under the shipped FL at 5 kHz with 500 Hz noise
/// without the track states, the flux corrected at gain 0.67–0.69, on an effect-free record at
/// ΔBIC −1273 and beside a coil resistance; every accelerometer gain the sweeps named rightly
/// was 0.74–1.16).
fn qualifies(c: &CandidateResult, ref_rho: f64, between: Between) -> bool {
    let above = c.delta_bic < DBIC_MIN && c.rho_holdout < RHO_STEP * ref_rho;
    let strong = c.delta_bic < DBIC_STRONG && c.rho_holdout < RHO_SMALL_STEP * ref_rho;
    let between_path =
        between.counts_for(c) && c.delta_bic < DBIC_BETWEEN && c.delta_ss_between < DSS_BETWEEN && c.rho_holdout < RHO_NOT_WORSE * ref_rho;
    // The kinematics run over the whole record: computed once, only where they are asked
    // (last, where no other path qualifies the candidate; then whether they contradict it).
    let kin = std::cell::OnceCell::new();
    let kin = || *kin.get_or_init(|| between.gain_kinematics(c));
    let not_worse = c.delta_bic < DBIC_MIN && c.rho_holdout < RHO_NOT_WORSE * ref_rho;
    let kinematic = || not_worse && (kin().is_some_and(|g| between.kinematics_confirm(g)) || between.delay_confirm(c));
    let within_noise = ref_rho <= RHO_NONE;
    c.refined
        && c.error.is_none()
        && c.rho_holdout.is_finite()
        && c.at_bound.is_none()
        && if within_noise { above || strong || between_path || kinematic() } else { above || kinematic() }
        && !kin().is_some_and(|g| between.kinematics_contradict(g))
}

/// Among the qualified candidates (indices into `ranked`, best held-out ρ first), the one with
/// the lowest BIC of those within [`RHO_TIE`] of the best held-out ρ (parsimony) — unless one of
/// them with fewer parameters is within [`DBIC_MIN`] of that BIC: a candidate with more
/// parameters must be decisively better than a simpler one that predicts as well (a free force
/// law against a payload, which scales the magnet's equation as a smaller `k1` does).
fn parsimonious(ranked: &[CandidateResult], qualified: &[usize]) -> Option<usize> {
    let &best = qualified.first()?;
    let best_rho = ranked[best].rho_holdout;
    let tied: Vec<usize> = qualified.iter().copied().filter(|&i| ranked[i].rho_holdout <= best_rho * RHO_TIE).collect();
    let by_bic = |&a: &usize, &b: &usize| nan_last(ranked[a].bic).total_cmp(&nan_last(ranked[b].bic));
    let Some(pick) = tied.iter().copied().min_by(by_bic) else { return Some(best) };
    let simpler = tied
        .iter()
        .copied()
        .filter(|&i| ranked[i].n_params < ranked[pick].n_params && ranked[i].bic < ranked[pick].bic - DBIC_MIN)
        .min_by(|a, b| ranked[*a].n_params.cmp(&ranked[*b].n_params).then(by_bic(a, b)));
    Some(simpler.unwrap_or(pick))
}

/// A value to sort by, NaN last (a failed evaluation ranks behind every other).
fn nan_last(x: f64) -> f64 {
    if x.is_nan() {
        f64::INFINITY
    } else {
        x
    }
}

fn bic(cost: f64, n: usize, p: f64) -> f64 {
    let n = n as f64;
    n * (cost / n).max(1e-300).ln() + p * n.ln()
}

/// Lag-1 autocorrelation of each channel's residuals between consecutive points of a window.
pub fn lag1(e: &shoot::Eval, d: &Data, setup: &Setup) -> Vec<(Channel, f64)> {
    let nch = d.channels.len();
    let npts = setup.points();
    let per_window = npts * nch;
    let mut out = Vec::new();
    for (ci, &c) in d.channels.iter().enumerate() {
        let (mut num, mut den) = (0.0, 0.0);
        // The vector holds each window's data residuals followed by its prior terms.
        let mut off = 0;
        while off + per_window <= e.vector.len() {
            let w = &e.vector[off..off + per_window];
            for p in 0..npts {
                let r = w[p * nch + ci];
                den += r * r;
                if p + 1 < npts {
                    num += r * w[(p + 1) * nch + ci];
                }
            }
            off += per_window + prior_len(e, per_window);
        }
        out.push((c, if den > 0.0 { num / den } else { 0.0 }));
    }
    out
}

fn prior_len(e: &shoot::Eval, per_window: usize) -> usize {
    let nw = e.window_rho.len().max(1);
    e.vector.len() / nw - per_window
}

fn model_of(p: &PlantParams) -> Result<Model, ParamError> {
    p.model()
}

fn progress_bar(n: usize, on: bool, msg: &str) -> indicatif::ProgressBar {
    let pb = if on { indicatif::ProgressBar::new(n as u64) } else { indicatif::ProgressBar::hidden() };
    pb.set_style(
        indicatif::ProgressStyle::with_template("{msg:<22} [{bar:30}] {pos}/{len} {elapsed_precise} {wide_msg}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    pb.set_message(msg.to_string());
    pb
}

/// The windows a candidate is fitted and judged on: refined once with the base model, so
/// that a model is evaluated at one simulation per window ([`shoot::Frozen`]).
pub struct Windows {
    pub fit: shoot::Frozen,
    pub hold: shoot::Frozen,
    /// Every [`SCREEN_EVERY`]-th fitting and held-out window (the screening's).
    pub screen: shoot::Frozen,
    pub hold_screen: shoot::Frozen,
    /// The fitting part's windows between the fitting windows, and the reference model's
    /// whitened squares there.
    pub between: shoot::Frozen,
    pub between_ss: f64,
}

/// The screening fits and judges a candidate on every this many windows.
pub const SCREEN_EVERY: usize = 3;

impl Windows {
    fn new(fit: shoot::Frozen, hold: shoot::Frozen, between: shoot::Frozen, m: &Model, d: &Data) -> Windows {
        let between_ss = eval_on(&between, m, d).ss.iter().sum();
        Windows { screen: fit.subset(SCREEN_EVERY), hold_screen: hold.subset(SCREEN_EVERY), fit, hold, between, between_ss }
    }
    fn eval(&self, f: &shoot::Frozen, m: &Model, d: &Data) -> shoot::Eval {
        eval_on(f, m, d)
    }
    /// BIC of a model with `p` parameters on the screening windows.
    fn screen_bic(&self, m: &Model, d: &Data, p: usize) -> f64 {
        let e = eval_on(&self.screen, m, d);
        bic(e.ss.iter().sum(), e.n_data, p as f64 + e.n_states)
    }
}

/// The fitting part's windows that no fitting window overlaps (between them; `fit_starts` in
/// increasing order).
fn between_starts(d: &Data, fit_starts: &[usize], n_fit: usize) -> Vec<usize> {
    let len = d.setup.len;
    let mut v = d.windows(0, n_fit, len);
    // The last fitting window that starts before `b`'s end must end by `b`'s start.
    v.retain(|&b| match fit_starts.partition_point(|&s| s < b + len) {
        0 => true,
        i => fit_starts[i - 1] + len <= b,
    });
    v
}

/// Evaluate on frozen windows; a model that refines other initial-state entries than the
/// windows were frozen with is evaluated in full.
fn eval_on(f: &shoot::Frozen, m: &Model, d: &Data) -> shoot::Eval {
    if f.fits(&m.rig) {
        shoot::evaluate_frozen(m, d, f, &d.setup)
    } else {
        shoot::evaluate(m, d, &f.starts, &d.setup)
    }
}

/// Refreezes of a candidate's windows around its fitted model, at most: a fit that moves the
/// model far from the one the windows were refined with (the frozen correction is first
/// order) is redone on windows refined with the fitted model, until the cost settles.
const REFREEZE_MAX: usize = 4;
/// Refreeze when the fit moved the cost by more than this fraction.
const REFREEZE_CHANGE: f64 = 0.05;

/// A candidate fitted together with the effects chosen before it (forward selection): its
/// own parameters first, then each earlier effect's, all adjusted jointly.
#[derive(Clone)]
pub struct Chain<'c> {
    pub head: &'c Candidate,
    /// The effects chosen before, with their fitted values (starting values here).
    pub before: Vec<(&'c Candidate, Vec<f64>)>,
}

impl Chain<'_> {
    fn label(&self) -> String {
        let mut l = label(self.head.effect, self.head.variant);
        for (c, _) in &self.before {
            l.push_str(&format!(" with {}", label(c.effect, c.variant)));
        }
        l
    }
    /// Lower and upper bounds and finite-difference steps of [`Chain::params`].
    fn bounds(&self) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        let p = self.params();
        (p.iter().map(|p| p.lo).collect(), p.iter().map(|p| p.hi).collect(), p.iter().map(|p| p.step).collect())
    }
    fn params(&self) -> Vec<&candidates::Param> {
        self.head.params.iter().chain(self.before.iter().flat_map(|(c, _)| c.params.iter())).collect()
    }
    /// The plant with every effect of the chain at `theta`.
    fn apply(&self, base: &PlantParams, theta: &[f64]) -> PlantParams {
        let n = self.head.params.len();
        let mut p = self.head.apply(base, &theta[..n]);
        let mut off = n;
        for (c, _) in &self.before {
            let k = c.params.len();
            p = c.apply(&p, &theta[off..off + k]);
            off += k;
        }
        p
    }
    /// The model chosen so far: the base with the earlier effects at their fitted values.
    pub fn before_applied(&self, base: &PlantParams) -> PlantParams {
        self.before.iter().fold(base.clone(), |p, (c, t)| c.apply(&p, t))
    }
    /// Each effect's physical values, the head's first.
    fn physical(&self, theta: &[f64], se: &[f64]) -> Vec<Vec<Value>> {
        let n = self.head.params.len();
        let mut out = vec![self.head.physical(&theta[..n], &se[..n])];
        let mut off = n;
        for (c, _) in &self.before {
            let k = c.params.len();
            out.push(c.physical(&theta[off..off + k], &se[off..off + k]));
            off += k;
        }
        out
    }
}

/// The candidates of a round (each a chain: a head fitted with the effects chosen before it),
/// ranked by held-out normalized RMS. Every candidate is first screened ([`screen_chain`]: its
/// starting points compared and the best fitted on the screening windows, every
/// [`SCREEN_EVERY`]-th, as the model so far refined them); the [`LEADERS_REFINED`] best of
/// those that improve on the model so far there are then fitted in full ([`refine_chain`]).
/// `reference`: BIC of the model so far on the fitting and on the screening windows.
fn fit_round(
    chains: &[Chain],
    base: &PlantParams,
    d: &Data,
    w: &Windows,
    reference: (f64, f64),
    pb: &indicatif::ProgressBar,
) -> Vec<CandidateResult> {
    fit_round_indexed(chains, base, d, w, &|_| (&w.screen, &w.hold_screen), reference, None, pb).into_iter().map(|(_, r)| r).collect()
}

/// [`fit_round`] with each result's index into `chains`; `screens`: each chain's screening
/// windows (fitting, held out). `groups` (a revision, [`Search::revise`]): the screening fits every
/// parameter of a chain (else the head's only), and the best of each group of chains by the
/// screening's ΔBIC is fitted in full too, better than the model so far or not (the
/// screening is rough where a chain changes the model much, and the changes that imitate
/// each other crowd the leaders).
#[allow(clippy::too_many_arguments)]
fn fit_round_indexed<'w>(
    chains: &[Chain],
    base: &PlantParams,
    d: &Data,
    w: &Windows,
    screens: &(dyn Fn(usize) -> (&'w shoot::Frozen, &'w shoot::Frozen) + Sync),
    reference: (f64, f64),
    groups: Option<&(dyn Fn(usize) -> usize + Sync)>,
    pb: &indicatif::ProgressBar,
) -> Vec<(usize, CandidateResult)> {
    let joint = groups.is_some();
    // The candidates side by side (each one's windows in parallel too).
    let mut ranked: Vec<(usize, CandidateResult)> = chains
        .par_iter()
        .enumerate()
        .map(|(i, chain)| {
            pb.set_message(format!("screening {}", chain.label()));
            let r = screen_chain(chain, base, d, screens(i), reference.1, joint);
            pb.inc(1);
            (i, r)
        })
        .collect();
    let by_rho =
        |a: &(usize, CandidateResult), b: &(usize, CandidateResult)| nan_last(a.1.rho_holdout).total_cmp(&nan_last(b.1.rho_holdout));
    ranked.sort_by(by_rho);
    // The screening's values are rough where a candidate moves the model far from the one the
    // windows were refined with (its ρ then too high): the leaders are compared again after
    // the first stage of their full fit, on windows refined around their own values.
    // The screening's held-out ρ is the roughest of its values (those windows are not fitted
    // at all): the best by its ΔBIC join the leaders (an amplifier lag screened at its true
    // value and ΔBIC −3678 ranked tenth by a held-out ρ of 13).
    let eligible: Vec<usize> = (0..ranked.len()).filter(|&k| ranked[k].1.error.is_none() && ranked[k].1.delta_bic < 0.0).collect();
    let mut leaders: Vec<usize> = eligible.iter().copied().take(LEADERS_REFINED).collect();
    let mut by_bic = eligible.clone();
    by_bic.sort_by(|&a, &b| nan_last(ranked[a].1.delta_bic).total_cmp(&nan_last(ranked[b].1.delta_bic)));
    for k in by_bic.into_iter().take(LEADERS_BY_BIC) {
        if !leaders.contains(&k) {
            leaders.push(k);
        }
    }
    if let Some(group) = groups {
        let mut best: std::collections::BTreeMap<usize, usize> = std::collections::BTreeMap::new();
        for k in (0..ranked.len()).filter(|&k| ranked[k].1.error.is_none() && ranked[k].1.delta_bic.is_finite()) {
            let g = group(ranked[k].0);
            if best.get(&g).is_none_or(|&b| ranked[k].1.delta_bic < ranked[b].1.delta_bic) {
                best.insert(g, k);
            }
        }
        for k in best.into_values() {
            if !leaders.contains(&k) {
                leaders.push(k);
            }
        }
    }
    // The leaders on the screening windows refined around their own fits; those that settle
    // far behind the best there are left as screened (with these values).
    pb.set_message("refining the leaders");
    let stage1: Vec<Option<Stage1>> = leaders
        .par_iter()
        .map(|&k| {
            let (i, r) = &ranked[k];
            let from_fit = refine_on_screen(&chains[*i], base, d, w, &r.theta);
            if from_fit.as_ref().is_some_and(|s| s.converged) || r.start.is_empty() || r.start == r.theta {
                return from_fit;
            }
            // Still on its way after the refinements: try the screening's best starting point
            // as well and keep the better.
            let from_start = refine_on_screen(&chains[*i], base, d, w, &r.start);
            match (from_fit, from_start) {
                (Some(a), Some(b)) => Some(if b.rho < a.rho { b } else { a }),
                (a, b) => a.or(b),
            }
        })
        .collect();
    let best1 = stage1.iter().flatten().map(|s| s.rho).fold(f64::INFINITY, f64::min);
    for (&k, s1) in leaders.iter().zip(stage1) {
        let Some(s1) = s1 else { continue };
        let (i, r) = &mut ranked[k];
        *r = if !s1.converged || s1.rho <= REFINE_WITHIN * best1 {
            match refine_in_full(&chains[*i], base, d, w, reference.0, s1) {
                Some(mut full) => {
                    full.seconds += r.seconds;
                    full.start = r.start.clone();
                    full
                }
                None => r.clone(),
            }
        } else {
            screened_at(&chains[*i], base, d, w, reference.1, r, s1)
        };
    }
    ranked.sort_by(by_rho);
    ranked
}

/// Candidates of a round fitted in full after the screening: the best by the screening's
/// held-out normalized RMS.
pub const LEADERS_REFINED: usize = 3;
/// ... and the best this many by the screening's ΔBIC.
pub const LEADERS_BY_BIC: usize = 2;
/// ... and of those, the ones whose normalized RMS after the first stage (on the screening
/// windows refined around their own values) is within this factor of the best's.
pub const REFINE_WITHIN: f64 = 2.0;
/// Levenberg–Marquardt iterations of the screening fit.
const SCREEN_LM_ITER: usize = 6;

/// The screening fit of a chain on the screening windows as the model so far refined them
/// (refined with the candidate's own model where it refines other initial-state entries):
/// its starting points compared and the best ones fitted; judged on the screening windows.
fn screen_chain(
    chain: &Chain,
    base: &PlantParams,
    d: &Data,
    (w_screen, w_hold): (&shoot::Frozen, &shoot::Frozen),
    ref_screen_bic: f64,
    joint: bool,
) -> CandidateResult {
    let t0 = Instant::now();
    let setup = d.setup;
    // Only the head's parameters are fitted here, the effects chosen before kept at their values.
    let nh = chain.head.params.len();
    let (lo, hi, step) = chain.bounds();
    let (lo, hi, step) = (&lo[..nh], &hi[..nh], &step[..nh]);
    let tail: Vec<f64> = chain.before.iter().flat_map(|(_, t)| t.iter().copied()).collect();
    let full = |head: &[f64]| -> Vec<f64> { head.iter().chain(&tail).copied().collect() };
    let clamp = |s: &[f64]| -> Vec<f64> { s.iter().zip(lo.iter().zip(hi)).map(|(v, (l, h))| v.clamp(*l, *h)).collect() };
    let model = |head: &[f64]| model_of(&chain.apply(base, &full(head)));
    let all_starts = &chain.head.starts;
    // A second track mode refines other initial-state entries: windows of its own model.
    let own = |f: &shoot::Frozen, theta: &[f64]| -> Option<shoot::Frozen> {
        match model(theta) {
            Ok(m) if !f.fits(&m.rig) => Some(f.warm(&m, d, &setup)),
            _ => None,
        }
    };
    // Without track channels a track effect moves the track estimate of every window: the
    // screening windows are refined anew with the model judged (the frozen correction uses
    // the sensitivities of the first start's track, wrong for another mode frequency).
    let own_track = shoot::track_tied(d) && chain.head.moves_track();
    let own_track_windows = |f: &shoot::Frozen, m: &Model| (own_track && f.fits(&m.rig)).then(|| f.warm(m, d, &setup));
    let first = clamp(&all_starts[0]);
    let own_screen = own(w_screen, &first);
    let screen = own_screen.as_ref().unwrap_or(w_screen);
    // Many starting points are compared on a third of the screening windows.
    let sparse = (all_starts.len() > MANY_STARTS).then(|| screen.subset(SCREEN_EVERY));
    let compare = sparse.as_ref().unwrap_or(screen);
    let mut starts: Vec<(f64, Vec<f64>)> = all_starts
        .iter()
        .map(|s| {
            let s = clamp(s);
            // Without track channels each start of a track effect has its own track
            // estimate, far from the first start's: refined anew from there.
            let cost =
                model(&s).map_or(f64::INFINITY, |m| eval_on(own_track_windows(compare, &m).as_ref().unwrap_or(compare), &m, d).cost());
            (cost, s)
        })
        .collect();
    starts.sort_by(|a, b| nan_last(a.0).total_cmp(&nan_last(b.0)));
    let tries: Vec<Vec<f64>> = starts.iter().take(chain.head.lm_runs.max(1)).map(|(_, s)| s.clone()).collect();
    // ... and fitted there too (without track channels on windows refined with the best
    // start's model: its track estimate is its own).
    let rewarm = |f: &shoot::Frozen, theta: &[f64]| model(theta).ok().and_then(|m| own_track_windows(f, &m));
    let rewarmed = rewarm(compare, &tries[0]);
    let compare = rewarmed.as_ref().unwrap_or(compare);
    let residual = residual_on(compare, d, &model, &tries[0]);
    let opts = lm::Options { max_iter: SCREEN_LM_ITER, ..lm::Options::default() };
    let best = |a: &lm::Fit, b: &lm::Fit| nan_last(a.cost).total_cmp(&nan_last(b.cost));
    let (fit, theta, se) = if joint {
        // Every parameter of the chain free (a revision: the effects kept were fitted with
        // those taken out).
        let (lo, hi, step) = chain.bounds();
        let model_all = |theta: &[f64]| model_of(&chain.apply(base, theta));
        let residual = residual_on(compare, d, &model_all, &full(&tries[0]));
        let fit = tries.iter().map(|s| lm::minimize(&residual, &full(s), &lo, &hi, &step, &opts)).min_by(best).expect("at least one start");
        let (theta, se) = (fit.theta.clone(), fit.std_errors());
        (fit, theta, se)
    } else {
        let fit = tries.iter().map(|s| lm::minimize(&residual, s, lo, hi, step, &opts)).min_by(best).expect("at least one start");
        let mut se = fit.std_errors();
        se.resize(nh + tail.len(), f64::NAN);
        let theta = full(&fit.theta);
        (fit, theta, se)
    };
    let hold_own = own(w_hold, &theta[..nh]).or_else(|| rewarm(w_hold, &theta[..nh]));
    let screen_own = rewarm(screen, &theta[..nh]);
    let screen = screen_own.as_ref().unwrap_or(screen);
    let mut out = finish_chain(chain, base, d, &fit, theta, se, screen, hold_own.as_ref().unwrap_or(w_hold), ref_screen_bic, false, t0);
    out.start = full(&starts[0].1);
    out
}

/// A chain with more starting points than this compares and fits them on a third of the
/// screening windows.
const MANY_STARTS: usize = 8;

/// A leader after the first stage of its full fit: its values fitted on the screening windows
/// refined around them, those windows, and its normalized RMS there.
struct Stage1 {
    theta: Vec<f64>,
    screen: shoot::Frozen,
    fit: lm::Fit,
    rho: f64,
    /// The last refinement moved the cost by less than [`REFREEZE_CHANGE`] (else the values
    /// are still on their way and say nothing yet).
    converged: bool,
}

/// One fit on windows refined with the model at `theta`: the fit and how far it moved the
/// cost (a fraction of the cost at `theta`).
fn fit_on(chain: &Chain, base: &PlantParams, d: &Data, f: &shoot::Frozen, theta: &[f64]) -> (lm::Fit, f64) {
    let (lo, hi, step) = chain.bounds();
    let model = |theta: &[f64]| model_of(&chain.apply(base, theta));
    let residual = residual_on(f, d, &model, theta);
    let best = lm::minimize(&residual, theta, &lo, &hi, &step, &lm::Options::default());
    let start = residual(theta).iter().map(|r| r * r).sum::<f64>();
    let moved = (start - best.cost).abs() / start.max(1e-300);
    (best, moved)
}

/// The first stage of a screened chain's full fit, from `from` (its screening's values): all its
/// parameters fitted on the screening windows refined around the fit (again while the fit
/// moves the cost by more than [`REFREEZE_CHANGE`], at most [`REFREEZE_MAX`] times).
fn refine_on_screen(chain: &Chain, base: &PlantParams, d: &Data, w: &Windows, from: &[f64]) -> Option<Stage1> {
    let model = |theta: &[f64]| model_of(&chain.apply(base, theta));
    let mut theta = from.to_vec();
    let mut screen = w.screen.warm(&model(&theta).ok()?, d, &d.setup);
    let mut last = None;
    let mut converged = false;
    for _ in 0..REFREEZE_MAX {
        let (fit, moved) = fit_on(chain, base, d, &screen, &theta);
        theta = fit.theta.clone();
        last = Some(fit);
        if moved < REFREEZE_CHANGE {
            converged = true;
            break;
        }
        screen = screen.warm(&model(&theta).ok()?, d, &d.setup);
    }
    let fit = last?;
    let rho = eval_on(&screen, &model(&theta).ok()?, d).rho();
    Some(Stage1 { theta, screen, fit, rho, converged })
}

/// The second stage: every fitting window refined around the first stage's values, the fit
/// there (refined once more if it moved the cost by more than [`REFREEZE_CHANGE`]); judged on
/// every held-out window refined around the result.
fn refine_in_full(chain: &Chain, base: &PlantParams, d: &Data, w: &Windows, ref_bic: f64, s1: Stage1) -> Option<CandidateResult> {
    let t0 = Instant::now();
    let setup = d.setup;
    let model = |theta: &[f64]| model_of(&chain.apply(base, theta));
    let m = model(&s1.theta).ok()?;
    let mut fit_w = w.fit.warm(&m, d, &setup);
    let (mut fit, moved) = fit_on(chain, base, d, &fit_w, &s1.theta);
    if moved >= REFREEZE_CHANGE {
        if let Ok(m) = model(&fit.theta) {
            fit_w = fit_w.warm(&m, d, &setup);
            fit = fit_on(chain, base, d, &fit_w, &fit.theta).0;
        }
    }
    let m = model(&fit.theta).ok()?;
    let hold_w = w.hold.warm(&m, d, &setup);
    let se = fit.std_errors();
    let mut out = finish_chain(chain, base, d, &fit, fit.theta.clone(), se, &fit_w, &hold_w, ref_bic, true, t0);
    let between = w.between.warm(&m, d, &setup);
    out.delta_ss_between = eval_on(&between, &m, d).ss.iter().sum::<f64>() - w.between_ss;
    Some(out)
}

/// A leader left behind after the first stage: screened, with the first stage's values
/// (judged on the screening windows refined around them and every third held-out window).
fn screened_at(
    chain: &Chain,
    base: &PlantParams,
    d: &Data,
    w: &Windows,
    ref_screen_bic: f64,
    screened: &CandidateResult,
    s1: Stage1,
) -> CandidateResult {
    let t0 = Instant::now();
    let Ok(m) = model_of(&chain.apply(base, &s1.theta)) else { return screened.clone() };
    let hold = w.hold_screen.warm(&m, d, &d.setup);
    let se = s1.fit.std_errors();
    let mut out = finish_chain(chain, base, d, &s1.fit, s1.theta.clone(), se, &s1.screen, &hold, ref_screen_bic, false, t0);
    out.seconds += screened.seconds;
    out.start = screened.start.clone();
    out
}

/// The least-squares vector of a model on frozen windows, as a function of a chain's values
/// (a model the parameters make invalid, or whose vector has another length than at
/// `theta0`, gets a large constant vector).
fn residual_on<'a>(
    f: &'a shoot::Frozen,
    d: &'a Data,
    model: &'a (dyn Fn(&[f64]) -> Result<Model, ParamError> + Sync),
    theta0: &[f64],
) -> impl Fn(&[f64]) -> Vec<f64> + Sync + 'a {
    // The vector's length depends on the states refined per window.
    let n_expected = model(theta0).map(|m| eval_on(f, &m, d).vector.len()).unwrap_or(1);
    move |theta: &[f64]| -> Vec<f64> {
        let r = model(theta).map_or_else(|_| vec![1e3; 1], |m| eval_on(f, &m, d).vector);
        if r.len() == n_expected {
            r
        } else {
            vec![1e3; n_expected]
        }
    }
}

/// A chain's result from its fit: values and standard errors, BIC on the fitting windows,
/// normalized RMS and whiteness on the held-out windows.
#[allow(clippy::too_many_arguments)]
fn finish_chain(
    chain: &Chain,
    base: &PlantParams,
    d: &Data,
    fit: &lm::Fit,
    theta: Vec<f64>,
    se: Vec<f64>,
    fit_w: &shoot::Frozen,
    hold_w: &shoot::Frozen,
    ref_bic: f64,
    refined: bool,
    t0: Instant,
) -> CandidateResult {
    let c = chain.head;
    let fitted = chain.apply(base, &theta);
    let p = chain.params().len();
    let mut physical = chain.physical(&theta, &se);
    let own_params = physical.remove(0);
    let mut out = CandidateResult {
        effect: c.effect,
        variant: c.variant,
        refits: c.refits,
        params: own_params,
        before: physical,
        theta,
        fitted: fitted.clone(),
        n_params: p,
        cost_fit: fit.cost,
        n_fit: fit.n,
        bic: f64::INFINITY,
        delta_bic: f64::INFINITY,
        rho_fit: f64::NAN,
        rho_holdout: f64::NAN,
        delta_ss_between: f64::NAN,
        nrmse_holdout: f64::NAN,
        nrmse_mean_holdout: f64::NAN,
        lag1: Vec::new(),
        iterations: fit.iterations,
        error: None,
        seconds: 0.0,
        refined,
        start: Vec::new(),
        delay_shift: std::sync::OnceLock::new(),
        at_bound: None,
    };
    out.at_bound = c.params.iter().zip(&out.theta).filter(|(p, _)| candidates::refused_at_bound(c, p.name)).find_map(|(p, &v)| {
        let tol = BOUND_TOL * (p.hi - p.lo);
        (v <= p.lo + tol || v >= p.hi - tol).then(|| format!("{} = {v:.4} at the bound of its range [{}, {}]", p.name, p.lo, p.hi))
    });
    let unresolvable = c.params.iter().zip(&out.theta).find_map(|(p, &v)| match p.resolvable {
        Some((min, why)) if v < min => Some(format!("{} = {v:.4e} is below {min:.4e}: {why}", p.name)),
        _ => None,
    });
    match model_of(&fitted) {
        Ok(_) if unresolvable.is_some() => out.error = unresolvable,
        Ok(m) => {
            let e_fit = eval_on(fit_w, &m, d);
            out.rho_fit = e_fit.rho();
            // BIC on the data residuals (the prior terms of the window states are nuisance).
            out.bic = bic(e_fit.ss.iter().sum(), e_fit.n_data, p as f64 + e_fit.n_states);
            out.delta_bic = out.bic - ref_bic;
            let e_hold = eval_on(hold_w, &m, d);
            out.rho_holdout = e_hold.rho();
            out.lag1 = lag1(&e_hold, d, &d.setup);
        }
        Err(e) => out.error = Some(e.to_string()),
    }
    out.seconds = t0.elapsed().as_secs_f64();
    out
}

/// The held-out NRMSE by full prediction ([`candidate_nrmse`]) of the [`LEADERS_PREDICTED`]
/// first candidates fitted in full and of those at `also` (indices into `ranked`); the table's
/// others are not predicted.
fn predict_nrmse(ranked: &mut [CandidateResult], also: &[usize], d: &Data, n_fit: usize, dom: Channel) {
    let mut leaders = 0;
    for (k, c) in ranked.iter_mut().enumerate() {
        let leader = c.refined && leaders < LEADERS_PREDICTED;
        leaders += usize::from(c.refined);
        if leader || also.contains(&k) {
            candidate_nrmse(c, d, n_fit, dom);
        }
    }
}

/// The held-out NRMSE of a candidate by full prediction (its window states refined anew):
/// the headline channel's and the mean over channels.
fn candidate_nrmse(c: &mut CandidateResult, d: &Data, n_fit: usize, dom: Channel) {
    if let (Ok(m), None) = (model_of(&c.fitted), &c.error) {
        let pred = shoot::predict(&m, d, n_fit, d.rec.len(), &d.setup);
        c.nrmse_holdout = pred.nrmse_channel(d, dom, n_fit, d.rec.len());
        c.nrmse_mean_holdout = pred.nrmse(d, n_fit, d.rec.len());
    }
}

/// A candidate whose full prediction of the held-out part (its window states refined anew) in
/// the headline channel is more than this factor worse than the model's before it is not named,
/// however its whitened residuals compare: an effect the report would show widening the gap
/// (an effect-free record of the rig FL at 1 kHz without `F_track` named a second track mode of
/// 200 kg at 13.1 Hz, undamped, both at their bounds: held-out ρ 1.10 → 0.97, the accelerometer's
/// held-out NRMSE 0.835 → 1.137; every right answer of the sweeps' 282 records within 1 % of
/// its base's or below).
pub const NRMSE_WORSE: f64 = 1.05;

/// A parameter within this fraction of its range from a bound is at the bound
/// ([`CandidateResult::at_bound`]; the fit holds a parameter the gradient pushes outwards at
/// the bound itself).
pub const BOUND_TOL: f64 = 1e-6;

/// Whether a candidate predicts the held-out part worse than a model whose NRMSE in the
/// headline channel is `before` ([`NRMSE_WORSE`]); not judged where either is not computed.
fn predicts_worse(c: &CandidateResult, before: f64) -> bool {
    c.nrmse_holdout > NRMSE_WORSE * before
}

/// The decision rule on the first round. Returns (answer, index of the chosen candidate,
/// reason, index of the best qualified candidate even where it leaves the record
/// unexplained: the forward selection starts from it).
pub fn decide(
    base_rho_fit: f64,
    base_rho_hold: f64,
    base_white: bool,
    base_nrmse: f64,
    between: Between,
    ranked: &[CandidateResult],
) -> (String, Option<usize>, String, Option<usize>) {
    // Within the noise, an effect must be far more decisive than above it ([`DBIC_STRONG`] and
    // a held-out normalized RMS [`RHO_SMALL_STEP`] lower: the noise model estimated from the
    // base model's residuals absorbs part of any misfit, and a lag that only smooths a slow
    // logger's input gains some hundreds); without such a candidate the answer is `none`,
    // white residuals or not (the whiteness of a coloured noise's whitened residuals is itself
    // an estimate).
    // The far more decisive path is open wherever the held-out part is within the noise (as for
    // a further effect of the forward selection): a 5 % step below the noise is not there to be
    // made (a 0.83 ms sensor delay without the track states and `F_track`, the base model at
    // 1.106 on the fitting part and 0.988 held out: ΔBIC −3003, held out 0.977).
    let within = base_rho_fit <= RHO_NONE && base_rho_hold <= RHO_NONE;
    let hold_within = base_rho_hold <= RHO_NONE;
    let decisive: Vec<usize> = (0..ranked.len()).filter(|&i| qualifies(&ranked[i], base_rho_hold, between)).collect();
    let (qualified, worse): (Vec<usize>, Vec<usize>) = decisive.into_iter().partition(|&i| !predicts_worse(&ranked[i], base_nrmse));
    // What the answer's reason adds where a decisive candidate predicted the held-out part worse.
    let worse_note = worse.first().map_or(String::new(), |&i| {
        format!(
            "; {} was decisive on the whitened residuals (held out {:.3}) but predicts the held-out part worse in the headline channel (NRMSE {:.4}, base {:.4}: more than {NRMSE_WORSE} times)",
            ranked[i].label(),
            ranked[i].rho_holdout,
            ranked[i].nrmse_holdout,
            base_nrmse
        )
    });
    // ... and where the best candidate by the held-out part is at a bound it is refused at.
    let bound_note = ranked.iter().find(|c| usable(c)).and_then(|c| Some((c, c.at_bound.as_ref()?))).map_or(String::new(), |(c, why)| {
        format!(
            "; {} fitted {why} is not named (at its bound the fit takes up what the record does not carry: an input's noise, the voltage between a slow logger's samples, or a held flux's noise in the track it does not log)",
            c.label()
        )
    });
    let worse_note = worse_note + &bound_note;
    if within && qualified.is_empty() {
        let white = if base_white {
            "the residuals are white, and".to_string()
        } else {
            format!("the residuals are not white (lag-1 autocorrelation at least {WHITE_MAX_LAG1} in a channel), but")
        };
        let between =
            if between.counts { format!(", or {}", between_rule()) } else { format!(", or {} {}", between.counted_for(), between_rule()) };
        return (
            "none".into(),
            None,
            format!(
                "the base model predicts the record within its noise: normalized RMS {base_rho_fit:.3} (fit) and {base_rho_hold:.3} (held out), at most {RHO_NONE}, {white} no candidate is decisively better (ΔBIC < {DBIC_STRONG} and held out {RHO_SMALL_STEP} times the base's, or ΔBIC < {DBIC_MIN} and {RHO_STEP} times{between}, or an accelerometer gain or a delay of the gap reading the kinematics confirm with ΔBIC < {DBIC_MIN} and a held-out ρ at most {RHO_NOT_WORSE} times){worse_note}"
            ),
            None,
        );
    }
    let Some(chosen) = parsimonious(ranked, &qualified) else {
        let strong = if hold_within {
            format!(", or, the held-out part within the noise, ΔBIC < {DBIC_STRONG} and by {:.1} %", 100.0 * (1.0 - RHO_SMALL_STEP))
        } else {
            String::new()
        };
        return ("unexplained".into(), None, format!("the base model misses the record (normalized RMS {base_rho_fit:.3} fit, {base_rho_hold:.3} held out) and no candidate improves the fit decisively (ΔBIC < {DBIC_MIN}) and the held-out part (by {:.0} %{strong}){worse_note}", 100.0 * (1.0 - RHO_STEP)), None);
    };
    let c = &ranked[chosen];
    if c.rho_holdout > RHO_UNEXPLAINED {
        return (
            "unexplained".into(),
            None,
            format!(
                "the best candidate, {}, leaves held-out residuals at {:.2} times the noise (more than {RHO_UNEXPLAINED}): the disagreement is real (base {base_rho_hold:.2}) but no single candidate removes it",
                c.label(),
                c.rho_holdout
            ),
            Some(chosen),
        );
    }
    (
        c.effect.to_string(),
        Some(chosen),
        format!(
            "{} predicts the held-out part best: residuals at {:.2} times the noise (base {:.2}), NRMSE {:.4} (base {:.4}), ΔBIC = {:.0} on the fitting windows and {:.0} in whitened squares on the windows between them{}",
            c.label(),
            c.rho_holdout,
            base_rho_hold,
            c.nrmse_holdout,
            base_nrmse,
            c.delta_bic,
            c.delta_ss_between,
            delay_confirmed_note(between, c)
        ),
        Some(chosen),
    )
}

/// Where a candidate is a delay of the gap reading the kinematics confirm
/// ([`Between::delay_confirm`]), the reason says so.
fn delay_confirmed_note(between: Between, c: &CandidateResult) -> &'static str {
    if between.delay_confirm(c) {
        "; the kinematics confirm the delay (the accelerometer predicts the curvature of the measured position better with the gap read that late, on the fitting and the held-out part)"
    } else {
        ""
    }
}

/// Each channel's noise model from a prediction's residuals, window by window (see
/// [`noise`]); the measurement's own estimate where too little is predicted.
pub fn noise_from_residuals(d: &Data, p: &Prediction) -> [noise::ChannelNoise; 6] {
    let mut out = d.noise;
    let len = d.setup.len;
    for &c in &d.channels {
        let res: Vec<Vec<f64>> = p
            .starts
            .iter()
            .map(|&k0| (k0..(k0 + len).min(d.rec.len())).map(|k| p.residual(d, c, k)).filter(|r| r.is_finite()).collect())
            .collect();
        let segments: Vec<&[f64]> = res.iter().map(|r| r.as_slice()).collect();
        if let Some(n) = noise::estimate(&segments, d.rec.dt, 0.0) {
            out[c as usize] = n;
        }
    }
    out
}

/// Where the random walk of channel `c`'s residuals `r = ŷ − y` is: in the prediction (the
/// model's input carries an error the plant did not see, as a slow logger's sample of a voltage
/// that is rough at the loop's rate: `ŷ = x + e`, `y = x + n`) or in the measurement (the plant
/// saw content the logged input lacks: `y = ŷ + e + n`). With third differences `Δ³_L` at the
/// noise model's spacings, `Cov(Δ³ŷ, Δ³r)` is the walk's `w(L) = 6 q Δt L` in the first case
/// and 0 in the second (less where the measurement is rougher still); its least-squares
/// multiple of `w(L)`, 1 or 0 (`None` without a walk).
pub fn walk_in_prediction(d: &Data, p: &shoot::Prediction, c: Channel) -> Option<f64> {
    let n = d.noise[c as usize];
    if n.q <= 0.0 {
        return None;
    }
    let (len, dt) = (d.setup.len, d.rec.dt);
    let (mut num, mut den) = (0.0, 0.0);
    for l in noise::lags(dt) {
        let (mut sum, mut count) = (0.0, 0usize);
        for &k0 in &p.starts {
            let end = (k0 + len).min(d.rec.len());
            for k in k0..end.saturating_sub(3 * l) {
                let d3 = |y: &[f64]| y[k + 3 * l] - 3.0 * y[k + 2 * l] + 3.0 * y[k + l] - y[k];
                let (a, b) = (d3(&p.y[c as usize]), d3(d.meas(c)));
                if a.is_finite() && b.is_finite() {
                    sum += a * (a - b);
                    count += 1;
                }
            }
        }
        if count >= 50 {
            let w = 6.0 * n.q * dt * l as f64;
            num += sum / count as f64 * w;
            den += w * w;
        }
    }
    (den > 0.0).then(|| num / den)
}

/// [`walk_in_prediction`] on the Hall and current channels (an accelerometer gain touches
/// neither), each bounded to `[−1, 2]` (a walk barely above the noise gives wild ratios), and
/// averaged; `None` where neither walks.
pub fn walk_in_input(d: &Data, p: &shoot::Prediction) -> Option<f64> {
    let f: Vec<f64> = [Channel::B, Channel::I].iter().filter_map(|&c| walk_in_prediction(d, p, c)).map(|f| f.clamp(-1.0, 2.0)).collect();
    (!f.is_empty()).then(|| f.iter().sum::<f64>() / f.len() as f64)
}

/// A window's flux is corrected towards the Hall reading ([`shoot::flux_gain`]) where the
/// voltage between the logged samples can move it over a window by more than this many times
/// the Hall sensor's noise (`√(w T) / σ_B`, `w` of [`unlogged_walk`], `T` the window) ...
pub const UNLOGGED_FLUX_MIN: f64 = 3.0;
/// ... and where the random walk of the base model's Hall residuals is at most this many times
/// `w` (more is a model error, such as an amplifier lag, whose misfit of a rough voltage also
/// wanders: it is to be found, not followed).
pub const UNLOGGED_WALK_MAX: f64 = 3.0;
/// ... and at least this many times `w`: far less, the flux does not follow the voltage
/// between the samples — a flux loop running between them holds it, and the logged voltage's
/// sample-to-sample content is that loop's answer to the Hall noise (the shipped FL at 2.5 and
/// 5 kHz: 0.003, judged on a candidate with a second track mode, whose window states take up
/// the base model's walk; a correction of gain 0.1 then named that mode on effect-free records).
pub const UNLOGGED_WALK_MIN: f64 = 0.01;
/// ... and where the Hall noise model's corner is above `1/T`: a "noise" slower than a window
/// is the base model's misfit, which the correction would follow (the shipped FL at 5 kHz, an
/// effect-free record: σ_B 6.1 mT, AR 0.98, a 16 Hz corner; the correction at gain 0.21 then
/// named a 5 ms amplifier lag and a second track mode).
///
/// ... and where the gain is at most this: above, the flux is all but set by each reading,
/// the logged voltage does not carry it from one sample to the next, and an effect of the coil
/// circuit has nothing to be compared with (the shipped FL below 10 kHz, gain 1.000: an
/// amplifier lag of 5 ms, a smoothing of a logged voltage that is mostly sensor noise
/// through the flux loop, was named on effect-free records). The flux is held to the Hall
/// reading instead ([`Data::hold_flux`]), and those effects are not fitted.
pub const FLUX_GAIN_MAX: f64 = 0.9;

/// The flux is held, too, where the base model's Hall residuals show no walk (less than
/// [`UNLOGGED_WALK_MIN`] times `w`) though the voltage between the samples could move the flux
/// by more than this many times their σ from one sample to the next (`√(w Δt) / σ_B`): a flux
/// loop holds the flux, its excursions decorrelated within a sample (the shipped FL at 1 kHz:
/// white Hall residuals of 2.7 mT, 3.8; the other firmwares at 1 kHz 0.4–2.5, all with a walk).
pub const HELD_DRIVE_MIN: f64 = 3.0;

/// A flux loop that holds the flux keeps its voltage inside the amplifier's range: where at
/// least this share of the logged samples sits at the voltage's extreme (within 0.1 %), the
/// loop is in a limit cycle at its limits, and the flux is not held (an amplifier lag of 0.54
/// ms under the fast PD at 1 kHz: 1.1 % of the samples at ±100 V, its Hall residuals white and
/// no walk — held, the lag was not looked for and the answer was `none`; the shipped FL below
/// 10 kHz: none at its extreme).
pub const VOLTAGE_LIMIT_SHARE: f64 = 0.005;

/// Whether [`VOLTAGE_LIMIT_SHARE`] of the logged voltage sits at its extreme.
fn voltage_at_its_limit(rec: &Record) -> bool {
    let max = rec.u.iter().fold(0.0f64, |m, u| m.max(u.abs()));
    let at = rec.u.iter().filter(|u| u.abs() >= 0.999 * max).count();
    max > 0.0 && at as f64 >= VOLTAGE_LIMIT_SHARE * rec.u.len() as f64
}

/// Where the flux correction's gain is above this, the flux is mostly the reading and the
/// reading's noise enters the predictions as where it is held: the effects that it biases
/// ([`candidates::INPUT_NOISE_ATTENUATORS`]) are not fitted (the shipped FL at 5 kHz with 500 Hz
/// sensor noise, gain 0.82: an accelerometer gain named beside a gap-sensor gain; at 0.70–0.71 on
/// other seeds, an accelerometer gain named on an effect-free record without `F_track` and
/// beside a gap-sensor gain without the track states and `F_track`; the fast PD at 1 kHz,
/// where an accelerometer gain is to be found, 0.54–0.67).
pub const NOISY_FLUX_GAIN: f64 = 0.69;

/// The library effects a record cannot show with its flux held (`held`) or corrected at
/// `gain`: where held, those between the voltage and the flux; where held or corrected above
/// [`NOISY_FLUX_GAIN`], those a noisy flux input biases ([`candidates::FLUX_NOISE_ATTENUATORS`])
/// — not the eddy-current branch: its current at a sample is the one the logged voltage drives there (`shoot`), not the
/// readings' slope (eddy currents under the shipped FL at 1–5 kHz, held or corrected at gains
/// up to 0.81: 32 of 32 named, docs/diagnosis.md).
fn not_fitted(held: bool, gain: f64) -> Vec<&'static str> {
    let mut v: Vec<&'static str> = Vec::new();
    if held {
        v.extend(candidates::VOLTAGE_TO_FLUX);
    }
    if held || gain > NOISY_FLUX_GAIN {
        v.extend(candidates::FLUX_NOISE_ATTENUATORS);
    }
    v
}

/// Whether a record's windows get the flux correction, judged on the Hall noise model `hall`
/// estimated from the residuals of the model `m`.
struct FluxGate {
    /// [`Diagnosis::unlogged_flux`].
    unlogged_flux: f64,
    /// The correction's gain where it is made: the voltage between the logged samples moves
    /// the flux over a window by more than [`UNLOGGED_FLUX_MIN`] times the Hall noise, the
    /// residuals' walk is between [`UNLOGGED_WALK_MIN`] and [`UNLOGGED_WALK_MAX`] times what it
    /// can drive, the Hall noise's corner above one per window, and the gain at most
    /// [`FLUX_GAIN_MAX`].
    gain: Option<f64>,
    /// The flux is held to the Hall reading instead ([`Data::hold_flux`]): the same
    /// conditions, but a gain above [`FLUX_GAIN_MAX`].
    held: bool,
}

fn flux_gate(m: &Model, d: &Data, hall: &noise::ChannelNoise) -> FluxGate {
    let walk = unlogged_walk(m, d);
    let window = d.setup.len as f64 * d.rec.dt;
    if hall.corner(d.rec.dt) * window < 1.0 {
        return slow_hall_gate(d, hall, walk, window);
    }
    let unlogged_flux = (walk * window).sqrt() / hall.sigma;
    let gain = shoot::flux_gain(hall, d.rec.dt);
    let walks = gain > 0.0 && unlogged_flux > UNLOGGED_FLUX_MIN && hall.q <= UNLOGGED_WALK_MAX * walk && hall.q >= UNLOGGED_WALK_MIN * walk;
    let made = walks && gain <= FLUX_GAIN_MAX;
    // No walk at all where the voltage between the samples could move the flux by several
    // times the residuals' spread from one sample to the next: a loop holds the flux, its
    // excursions decorrelated within a sample.
    let drive = (walk * d.rec.dt).sqrt() / hall.sigma;
    let loop_held = hall.q < UNLOGGED_WALK_MIN * walk && drive > HELD_DRIVE_MIN;
    let held = ((walks && !made) || loop_held) && !voltage_at_its_limit(d.rec);
    FluxGate { unlogged_flux, gain: made.then_some(gain), held }
}

/// [`flux_gate`] where the Hall residuals' noise model has its corner below one per window: a
/// "noise" slower than a window is no sensor's, and no correction is made (it would follow the
/// misfit). Where its AR(1) innovations and random walk together wander as the voltage
/// between the samples drives (within [`UNLOGGED_WALK_MIN`] and [`UNLOGGED_WALK_MAX`] times
/// `w`), and that voltage moves the flux over a window by more than [`UNLOGGED_FLUX_MIN`]
/// times the Hall sensor's own noise (the measurement's estimate: the model's σ is the
/// misfit's), it is the flux loop's bounded walk between the logger's samples, and the flux is
/// held (the shipped FL at 5 kHz: σ_B 6–9 mT, AR 0.95–0.98).
fn slow_hall_gate(d: &Data, hall: &noise::ChannelNoise, walk: f64, window: f64) -> FluxGate {
    let dt = d.rec.dt;
    if walk == 0.0 {
        return FluxGate { unlogged_flux: 0.0, gain: None, held: false };
    }
    let q = hall.q + hall.sigma * hall.sigma * (1.0 - hall.a * hall.a) / dt;
    let sensor = noise::estimate(&[&d.rec.b], dt, Channel::B.sigma_floor()).map_or(hall.sigma, |n| n.sigma.min(hall.sigma));
    let unlogged_flux = (walk * window).sqrt() / sensor;
    let held =
        unlogged_flux > UNLOGGED_FLUX_MIN && q <= UNLOGGED_WALK_MAX * walk && q >= UNLOGGED_WALK_MIN * walk && !voltage_at_its_limit(d.rec);
    FluxGate { unlogged_flux, gain: None, held }
}

/// [`flux_gate`] judged on the Hall noise model of `m`'s residuals (every
/// [`NOISE_SAMPLE_EVERY`]th window, under `d`'s noise models).
fn flux_gate_on_residuals(m: &Model, d: &Data) -> FluxGate {
    let p = shoot::predict_every(m, d, 0, d.rec.len(), &d.setup, NOISE_SAMPLE_EVERY);
    flux_gate(m, d, &noise_from_residuals(d, &p)[Channel::B as usize])
}

/// The random walk [T²/s] that the voltage between the logged samples can drive in the flux
/// density: the voltage's part that its neighbours do not predict (`σ_u`, from second
/// differences) over a sample period, through the coil (eq 3: `N S dB/dt = u − R i`), one such
/// increment per sample, `(σ_u Δt / (N S))² / Δt`. 0 at a logger at the control rate (it logs
/// every change).
fn unlogged_walk(m: &Model, d: &Data) -> f64 {
    if !noise::random_walk_possible(d.rec.dt) {
        return 0.0;
    }
    let db = d.sigma_u * d.rec.dt / (m.rig.n_turns * m.rig.s_m2);
    db * db / d.rec.dt
}

/// Run the whole workflow on a record against a base model.
///
/// Where the record does not log the track force and the answer is `unexplained`, the windows
/// that stand out are looked for once more in the residuals of the candidate that fits the
/// fitting part best (an effect of the plant raises every window's residuals with the base
/// model, and can hide the ones an unlogged disturbance spoils); whatever the answer, where
/// windows stood out, the candidate's residuals after them tell whether the disturbance stays
/// (a weight left on the track: [`Data::extend_sustained`], excluded to the record's end: a
/// second track mode otherwise takes up the weight's aftermath). If the ranges change, the
/// diagnosis is run again without them.
///
/// Where a logger slower than the control loop leaves the record `unexplained` with the
/// set-point's steps compared, it is diagnosed again without their transients
/// ([`shoot::Data::exclude_setpoint_steps`], as where the flux is corrected), and that answer
/// taken where it is one: the loop's voltage moves within a logger sample after a step, faster
/// than the line between two samples follows (effect-free records of the fast PD at 5 kHz came
/// out at 1.11–1.19 times the noise on the fitting part, its windows at the steps at 4.7; of
/// the slow PD at 1 kHz with coloured noise at 1.10–1.13; `none` without the transients).
pub fn diagnose(rec: &Record, base: &PlantParams, opts: &Options) -> Result<Diagnosis, DiagnoseError> {
    fits_in_memory(rec, available_memory())?;
    let first = diagnose_with(rec, base, opts, false)?;
    Ok(coil_average_named(kinematics_first(rec, base, opts, first)))
}

/// Where the averaged coil equation names the coil's resistance
/// ([`coil_average::CoilAverage::names`]) and the answer does not, the updated model takes the
/// fitting part's value and the effects end with it ([`COIL_AVERAGE_VARIANT`]); the shooting's
/// comparison is that of the answer before it. Where the flux is held to the Hall reading the
/// resistance enters none of the shooting's predictions (it is not fitted there); where the
/// flux is corrected towards the reading it does, weakly (the shipped FL at 5 kHz with 300 or
/// 500 Hz noise: a resistance 10–20 % off at ΔBIC −110 to −625, the held-out ρ within 2 %,
/// while the averaged equation read it 16–30 standard errors from the base's on both parts).
/// Not where the answer is `unexplained`: what the shooting misses is not the resistance.
fn coil_average_named(mut dg: Diagnosis) -> Diagnosis {
    let Some(c) = dg.coil_average.filter(|c| c.names()) else { return dg };
    if dg.effect == "unexplained" || dg.effects.iter().any(|e| e.effect == "coil_resistance") || dg.updated.set("R", c.fit.r).is_err() {
        return dg;
    }
    let why = format!(
        "the coil's voltage averaged over {:.0} ms spans against the mean current (eq 3) reads {}: the coil's resistance, named from the averaged coil equation ({})",
        coil_average::COIL_SPAN * 1e3,
        c.reading(),
        if dg.flux_held { "the flux is held to the Hall reading, and the shooting does not fit it" } else { "the shooting's evidence did not name it" }
    );
    dg.reason = if dg.effects.is_empty() {
        dg.effect = "coil_resistance".into();
        format!("{why}; besides it, {}", dg.reason)
    } else {
        format!("{}; and {why}", dg.reason)
    };
    dg.effects.push(Selected::of(
        "coil_resistance",
        COIL_AVERAGE_VARIANT,
        &[Value { name: "R".into(), value: c.fit.r, se: c.fit.se, unit: "Ohm".into() }],
    ));
    dg
}

/// [`diagnose`] against `base` without [`kinematics_first`] (`gain_measured`: the base model's
/// accelerometer gain is the kinematics', not fitted).
fn diagnose_with(rec: &Record, base: &PlantParams, opts: &Options, gain_measured: bool) -> Result<Diagnosis, DiagnoseError> {
    let pass = Pass { gain_measured, ..Pass::default() };
    let first = diagnose_passes(rec, base, opts, pass)?;
    let first = renoise(rec, base, opts, first, pass);
    if first.effect != "unexplained" || !first.transients.is_empty() || !shoot::slower_than_the_loop(rec.dt) {
        return Ok(first);
    }
    let again = diagnose_passes(rec, base, opts, Pass { steps: true, ..pass });
    Ok(answered_again(first, again, "pass with the steps"))
}

/// Where the kinematics name an accelerometer gain ([`kinematics::KinematicGain::names`]: the
/// ratio of the accelerometer to the curvature of the measured position on the fitting part,
/// confirmed on the held-out part) that the answer does not, the record is diagnosed again
/// with the base model's accelerometer at that gain and the gain not fitted, and that answer
/// taken with the gain named first ([`KINEMATICS_VARIANT`]) where it is not `unexplained`.
/// The shooting cannot name such a gain where the model's flux is the Hall reading (the
/// shipped FL below 10 kHz: the predicted acceleration carries the reading's noise, and the gain
/// is not fitted), and where the logger is slow its fit attenuates a noisy input (the rig FL at
/// 1 kHz with white noise: a gain of 1.081 fitted at 0.76–0.82, and a second track mode named
/// for it); the kinematics hold neither.
fn kinematics_first(rec: &Record, base: &PlantParams, opts: &Options, first: Diagnosis) -> Diagnosis {
    let Some(k) = first.kinematic_gain.filter(|k| k.names()) else { return first };
    let mut measured = base.clone();
    if measured.set("accel_gain", k.fit.gain).is_err() {
        return first;
    }
    let mut again = match diagnose_with(rec, &measured, opts, true) {
        Ok(again) if again.effect != "unexplained" => again,
        _ => return first,
    };
    again.count_earlier(&first, None, "pass before the kinematics");
    let why = format!(
        "the accelerometer against the curvature of the magnet's measured position reads {:.4} ± {:.4} on the fitting part ({:+.1} standard errors from the base model's {:.4}) and {:.4} ± {:.4} held out, whose curvature it predicts at a normalized RMS of {:.3} ({:.3} with the base model's gain): the accelerometer's gain, named from the kinematics (no model in them) and the record diagnosed again with it",
        k.fit.gain, k.fit.se, k.fit.z(), k.fit.base, k.hold.gain, k.hold.se, k.nrmse_after, k.nrmse_before
    );
    again.reason = if again.effects.is_empty() {
        format!("{why}; with it {}", again.reason)
    } else {
        format!("{why}; with it, {}: {}", again.effect, again.reason)
    };
    again.effect = "accel_gain".into();
    again.effects.insert(
        0,
        Selected::of(
            "accel_gain",
            KINEMATICS_VARIANT,
            &[Value { name: "accel_gain".into(), value: k.fit.gain, se: k.fit.se, unit: "1".into() }],
        ),
    );
    again.kinematic_gain = Some(k);
    again
}

/// How a pass of the diagnosis differs from the first.
#[derive(Clone, Copy, Default)]
struct Pass<'a> {
    /// The set-point's step transients left out ([`shoot::Data::exclude_setpoint_steps`]).
    steps: bool,
    /// The candidate (label, values) on whose residuals the flux correction is judged
    /// ([`regate_flux`]).
    gated_by: Option<(&'a str, &'a PlantParams)>,
    /// The candidate (label, values) whose residuals the noise models come from ([`renoise`]).
    noise_by: Option<(&'a str, &'a PlantParams)>,
    /// The base model's accelerometer gain is the kinematics' ([`kinematics_first`]): not fitted.
    gain_measured: bool,
}

/// A second pass's answer where it is one (not `unexplained`; the first pass's work counted
/// with it), else the first pass's.
fn answered_again(first: Diagnosis, again: Result<Diagnosis, DiagnoseError>, label: &'static str) -> Diagnosis {
    match again {
        Ok(mut again) if again.effect != "unexplained" => {
            again.count_earlier(&first, None, label);
            again
        }
        _ => first,
    }
}

/// Peak memory of a diagnosis per sample of the record [bytes]: 2.34 GB for a 600 s record at
/// 10 kHz with every channel (6e6 samples; 24 Dec), with a margin.
pub const BYTES_PER_SAMPLE: f64 = 500.0;

/// An error where the record needs more memory than is `available` (bytes; `None`: not known,
/// not checked) rather than the process being killed for it part way.
pub fn fits_in_memory(rec: &Record, available: Option<f64>) -> Result<(), DiagnoseError> {
    let need = BYTES_PER_SAMPLE * rec.len() as f64;
    match available {
        Some(available) if need > available => Err(DiagnoseError::TooLong {
            file: rec.source.clone(),
            samples: rec.len(),
            need,
            available,
            max_s: available / BYTES_PER_SAMPLE * rec.dt,
        }),
        _ => Ok(()),
    }
}

/// The memory this machine has available [bytes] (Linux: `MemAvailable` of /proc/meminfo).
fn available_memory() -> Option<f64> {
    let info = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = info.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024.0)
}

/// A record left `unexplained` where the best candidate (fitted in full, by the held-out
/// normalized RMS) removes at least [`RENOISE_SHARE`] of the base model's held-out misfit is
/// diagnosed again with the noise models estimated from that candidate's residuals, and that
/// answer taken where it is one: the base model's misfit, many times the noise, is then what
/// the noise models were estimated from (an amplifier lag of 1.1–1.4 ms under the rig FL at
/// 5 kHz with the noise low-passed at 300 Hz: the Hall and current noise taken for a random
/// walk of the unlogged voltage at σ ≈ 0, the lag then leaving 2.1–2.7 times the noise).
fn renoise(rec: &Record, base: &PlantParams, opts: &Options, first: Diagnosis, pass: Pass) -> Diagnosis {
    if first.effect != "unexplained" {
        return first;
    }
    let Some(best) = first.best_held_out().filter(|c| c.rho_holdout < RENOISE_SHARE * first.base_rho_holdout) else { return first };
    let label = best.label();
    let again = diagnose_passes(rec, base, opts, Pass { noise_by: Some((&label, &best.fitted)), ..pass });
    answered_again(first, again, "pass under the base model's noise models")
}

/// [`renoise`] where the best candidate leaves at most this share of the base model's held-out
/// normalized RMS.
pub const RENOISE_SHARE: f64 = 0.5;

/// The passes of [`diagnose`] as `pass` sets them up (its flux correction judged on another
/// model where [`regate_flux`] finds one).
fn diagnose_passes(rec: &Record, base: &PlantParams, opts: &Options, pass: Pass) -> Result<Diagnosis, DiagnoseError> {
    let first = diagnose_excluding(rec, base, opts, None, pass)?;
    let (first, gated_by) = regate_flux(rec, base, opts, first, pass)?;
    let pass = Pass { gated_by: gated_by.as_ref().map(|(l, p)| (l.as_str(), p)).or(pass.gated_by), ..pass };
    // With an answer, only a disturbance that stays is looked for (below), where one stood out.
    let answered = first.effect != "unexplained";
    if rec.f_track_applied().is_some() || (answered && first.excluded.is_empty()) {
        return Ok(first);
    }
    // The candidate that fits the fitting part best, by BIC, among those fitted in full that
    // fit better than the base (else the first pass looked already): not the best held out,
    // which is the part an unlogged disturbance that stays spoils.
    let better = |c: &&CandidateResult| c.error.is_none() && c.delta_bic < 0.0;
    let by_bic = |a: &&CandidateResult, b: &&CandidateResult| nan_last(a.delta_bic).total_cmp(&nan_last(b.delta_bic));
    // Where none fits better than the base, the base model is that best fit (an effect-free
    // record without the track channels and `F_track`: every candidate at ΔBIC > 0, the
    // weight's aftermath left the held-out part at 1.29 times the noise).
    let best = first.candidates.iter().filter(better).filter(|c| c.refined).min_by(by_bic);
    let best = best.or_else(|| first.candidates.iter().filter(better).min_by(by_bic));
    let Ok(m) = model_of(best.map_or(base, |c| &c.fitted)) else { return Ok(first) };
    // The record as the first pass compared it (its noise models and excluded ranges).
    let d1 = first.data(rec);
    let before = d1.excluded.clone();
    let mut ranges = before.clone();
    if !answered {
        // Windows that stand out in the candidate's residuals (under their own noise model;
        // its predictions counted with the first pass's).
        let mut d = Data::new(rec);
        if first.flux_held {
            d.hold_flux();
        }
        d.predictions = d1.predictions.clone();
        let p = shoot::predict(&m, &d, 0, rec.len(), &d.setup);
        d.set_noise_from(&p);
        let p = shoot::predict(&m, &d, 0, rec.len(), &d.setup);
        ranges.extend(d.exclude_unlogged(&p));
        ranges.sort();
        let mut merged: Vec<(usize, usize)> = Vec::new();
        for r in ranges {
            shoot::push_range(&mut merged, r, d1.bridge());
        }
        ranges = merged;
    }
    // A disturbance that stays (a weight left on the track), judged by the candidate's
    // prediction under the first pass's noise models (those it was fitted under; the base
    // model's misfit varies with the operating point, the candidate's does not where it is
    // the effect).
    let mut extended = ranges.clone();
    d1.extend_sustained(&shoot::predict(&m, &d1, 0, rec.len(), &d1.setup), &mut extended);
    if extended == ranges {
        d1.extend_lasting(first.n_fit, &mut extended);
    }
    if extended.is_empty() || extended == before {
        return Ok(first);
    }
    let again = match diagnose_excluding(rec, base, opts, Some(extended.clone()), pass) {
        // Too little left after the extension: the ranges as they stood out, if they are new.
        Err(DiagnoseError::TooShort { .. }) if extended != ranges => {
            if ranges == before {
                return Ok(first);
            }
            diagnose_excluding(rec, base, opts, Some(ranges), pass)
        }
        r => r,
    };
    let mut again = again?;
    again.count_earlier(&first, Some(&d1), "first pass");
    Ok(again)
}

/// Where a first pass left the record `unexplained` without the flux correction because the
/// base model's Hall residuals wandered by more than the voltage between the logged samples
/// can drive (a model error to be found, [`UNLOGGED_WALK_MAX`]), and its best candidate (by the
/// held-out normalized RMS, fitted in full) removes that walk so that the correction's
/// conditions hold with its residuals, the record is diagnosed again with the correction (the
/// base model's and every candidate's windows corrected at that candidate's gain): the
/// correction is a part of the comparison that the base model's error kept out (a fast PD with
/// an amplifier lag logged at 2 kHz, in a limit cycle). Returns the pass to go on with and the
/// model the gate was judged on.
fn regate_flux(
    rec: &Record,
    base: &PlantParams,
    opts: &Options,
    first: Diagnosis,
    pass: Pass,
) -> Result<(Diagnosis, Option<(String, PlantParams)>), DiagnoseError> {
    if first.effect != "unexplained" || first.flux_gain > 0.0 || first.flux_held || !noise::random_walk_possible(rec.dt) {
        return Ok((first, None));
    }
    let Some(best) = first.best_held_out().filter(|c| c.rho_holdout < first.base_rho_holdout) else { return Ok((first, None)) };
    let Ok(m) = model_of(&best.fitted) else { return Ok((first, None)) };
    let d = first.data(rec);
    if flux_gate_on_residuals(&m, &d).gain.is_none() {
        return Ok((first, None));
    }
    let (label, values) = (best.label(), best.fitted.clone());
    let mut again = diagnose_excluding(rec, base, opts, None, Pass { gated_by: Some((&label, &values)), ..pass })?;
    again.count_earlier(&first, Some(&d), "uncorrected pass");
    Ok((again, Some((label, values))))
}

fn diagnose_excluding(
    rec: &Record,
    base: &PlantParams,
    opts: &Options,
    preset: Option<Vec<(usize, usize)>>,
    pass: Pass,
) -> Result<Diagnosis, DiagnoseError> {
    let t_all = Instant::now();
    let mut seconds = Vec::new();
    if !(opts.holdout > 0.0 && opts.holdout < 0.9) {
        return Err(DiagnoseError::Holdout(opts.holdout));
    }
    let mut d = Data::new(rec);
    let setup = d.setup;
    let n = rec.len();
    let n_fit = ((1.0 - opts.holdout) * n as f64).round() as usize;
    if n_fit < 10 * setup.len || n - n_fit < 5 * setup.len {
        return Err(DiagnoseError::TooShort {
            file: rec.source.clone(),
            holdout: opts.holdout,
            window_ms: setup.len as f64 * rec.dt * 1e3,
        });
    }
    let base_model = model_of(base).map_err(DiagnoseError::BaseModel)?;
    let spacing = ((opts.fit_spacing / rec.dt).round() as usize).max(1);

    // 1. Compare; first the windows an unlogged disturbance spoils (where the record has no
    // track force), then the noise model, from the base model's residuals over the rest.
    let t = Instant::now();
    // Every window where the exclusion needs them all (no track force logged); else every
    // third (the noise model needs a sample of the record, not all of it).
    let every = if rec.f_track_applied().is_some() { NOISE_SAMPLE_EVERY } else { 1 };
    let mut first = shoot::predict_every(&base_model, &d, 0, n, &setup, every);
    let preset_given = preset.is_some();
    let mut excluded = match preset {
        Some(r) => {
            d.excluded = r.clone();
            r
        }
        None => d.exclude_unlogged(&first),
    };
    if !excluded.is_empty() {
        first = shoot::predict_every(&base_model, &d, 0, n, &setup, NOISE_SAMPLE_EVERY);
    }
    d.set_noise_from(&first);
    // Where the residuals' walk is (before any correction of the flux towards its reading): in
    // the prediction, the logged voltage's error, a candidate's accelerometer gain scales it.
    let walk_in_input = walk_in_input(&d, &first);
    // A logger slower than the control loop, and a voltage that changes between its samples by
    // more than the Hall sensor resolves: every window's flux is corrected towards the Hall
    // reading at each sample, by the gain of the random walk the base model's residuals show
    // (where that walk is what the voltage between the samples can do, not a model error).
    // The walk judged from the base model's residuals, or from the model of a first pass's
    // best candidate ([`diagnose`]: the base model's misfit was the walk).
    let gate = match pass.gated_by {
        Some((_, p)) => flux_gate_on_residuals(&model_of(p).map_err(DiagnoseError::BaseModel)?, &d),
        None => flux_gate(&base_model, &d, &d.noise[Channel::B as usize]),
    };
    let (unlogged_flux, gain) = (gate.unlogged_flux, gate.gain);
    if gate.held {
        // With the flux held the base model's residuals are another's: the noise model from
        // them, and the windows an unlogged disturbance spoils looked for again under it (the
        // voltage's prediction missed everywhere, and no window stood out).
        d.hold_flux();
        first = shoot::predict_every(&base_model, &d, 0, n, &setup, every);
        d.set_noise_from(&first);
        if !preset_given && rec.f_track_applied().is_none() {
            d.excluded.clear();
            first = shoot::predict_every(&base_model, &d, 0, n, &setup, every);
            excluded = d.exclude_unlogged(&first);
        }
        first = shoot::predict_every(&base_model, &d, 0, n, &setup, NOISE_SAMPLE_EVERY);
        d.set_noise_from(&first);
    }
    if let Some(gain) = gain {
        d.flux_gain = gain;
    }
    if gain.is_some() || pass.steps {
        d.exclude_setpoint_steps();
        first = shoot::predict_from(&base_model, &d, 0, n, &setup, &first);
        d.set_noise_from(&first);
    }
    if let Some((_, p)) = pass.noise_by {
        // The noise models from the residuals of a model that explains the record better than
        // the base model ([`renoise`]); the base model's prediction again under them.
        let m = model_of(p).map_err(DiagnoseError::BaseModel)?;
        for _ in 0..2 {
            let pred = shoot::predict_every(&m, &d, 0, n, &setup, NOISE_SAMPLE_EVERY);
            d.set_noise_from(&pred);
        }
        first = shoot::predict_every(&base_model, &d, 0, n, &setup, NOISE_SAMPLE_EVERY);
    }
    let fit_starts = d.windows(0, n_fit, spacing);
    if fit_starts.len() < 10 || d.windows(n_fit, n, setup.len).len() < 5 {
        return Err(DiagnoseError::TooShort {
            file: rec.source.clone(),
            holdout: opts.holdout,
            window_ms: setup.len as f64 * rec.dt * 1e3,
        });
    }
    // The base model's prediction, and the fitting and held-out windows refined with it (the
    // prediction's windows where they are the same).
    let mut base_pred = shoot::predict_parts(&base_model, &d, n_fit, &setup, Some(&first));
    let frozen_fit = shoot::Frozen::from_prediction(&base_model, &d, &fit_starts, &setup, &base_pred);
    let frozen_hold = shoot::Frozen::from_prediction(&base_model, &d, &d.windows(n_fit, n, setup.len), &setup, &base_pred);
    let frozen_between = shoot::Frozen::from_prediction(&base_model, &d, &between_starts(&d, &fit_starts, n_fit), &setup, &base_pred);
    base_pred.shed();
    drop(first);
    let windows = Windows::new(frozen_fit, frozen_hold, frozen_between, &base_model, &d);
    let base_fit = windows.eval(&windows.fit, &base_model, &d);
    // Judged where the base model is near the noise: beyond `RHO_UNEXPLAINED` its misfit is in
    // the residuals' walk as well (a gap-sensor gain of 1.073 at 1 kHz, ρ 4.0: 0.14 with noise
    // low-passed at 500 Hz, where the voltage is smooth between the samples). The base model's
    // windows stay as they are (its gain is the noise model's).
    d.input_walk = walk_in_input.is_some_and(|f| f > 0.0) && base_fit.rho() <= RHO_UNEXPLAINED;
    let between = Between { counts: between_counts(unlogged_flux), base, walk_scales: d.accel_walk_scales(), rec: Some(rec), n_fit };
    let base_bic = bic(base_fit.ss.iter().sum(), base_fit.n_data, base_fit.n_states);
    let base_screen_bic = windows.screen_bic(&base_model, &d, 0);
    let base_hold_eval = windows.eval(&windows.hold, &base_model, &d);
    if !(base_fit.rho().is_finite() && base_hold_eval.rho().is_finite()) {
        return Err(DiagnoseError::BaseNotFinite { rho_fit: base_fit.rho(), rho_hold: base_hold_eval.rho() });
    }
    let base_lag1 = lag1(&base_hold_eval, &d, &setup);
    let base_white = base_lag1.iter().all(|(_, r)| r.abs() < WHITE_MAX_LAG1);
    seconds.push(("compare", t.elapsed().as_secs_f64()));

    // 2. Localize.
    let t = Instant::now();
    let localization = localize::localize(&d, &base_model, &base_pred, &setup, n_fit);
    seconds.push(("localize", t.elapsed().as_secs_f64()));

    // 3. Name.
    let t = Instant::now();
    let mut lib = candidates::library(base, rec, n_fit);
    let mut unseen = not_fitted(d.flux_held, d.flux_gain);
    if pass.gain_measured {
        unseen.push("accel_gain");
    }
    lib.retain(|c| !unseen.contains(&c.effect));
    let pb = progress_bar(lib.len(), opts.progress, "fitting candidates");
    let chains: Vec<Chain> = lib.iter().map(|c| Chain { head: c, before: Vec::new() }).collect();
    let mut results = fit_round(&chains, base, &d, &windows, (base_bic, base_screen_bic), &pb);
    pb.finish_and_clear();
    let dom = localization.dominant;
    // Any candidate that may be named is predicted (through the windows between, at a held-out
    // ρ behind the leaders').
    let qualified: Vec<usize> = (0..results.len()).filter(|&i| qualifies(&results[i], base_hold_eval.rho(), between)).collect();
    predict_nrmse(&mut results, &qualified, &d, n_fit, dom);
    seconds.push(("fit candidates", t.elapsed().as_secs_f64()));
    let base_nrmse_hold = base_pred.nrmse_channel(&d, dom, n_fit, n);
    let (mut effect, chosen, mut reason, mut pick) =
        decide(base_fit.rho(), base_hold_eval.rho(), base_white, base_nrmse_hold, between, &results);

    // 3b. Forward selection: more effects while the model chosen so far misses the record.
    let t = Instant::now();
    let search = Search { lib: &lib, base, d: &d, fit_starts: &fit_starts, n_fit, dom, between, progress: opts.progress };
    let mut sel = pick.and_then(|i| search.select_more(&results[i]));
    // Again from another first effect where the greedy path stays above the noise.
    let mut restart = None;
    if let (Some(p), Some(greedy)) = (pick, sel.as_ref()) {
        if let Some((i, alt)) = search.restart(&results, base_hold_eval.rho(), p, greedy, pass.noise_by.is_some()) {
            restart = Some(Restart {
                greedy_first: results[p].label(),
                greedy_effects: labels(&greedy.effects),
                greedy_rho_holdout: greedy.last.rho_holdout,
                from: results[i].label(),
            });
            pick = Some(i);
            sel = Some(alt);
        }
    }
    seconds.push(("forward selection", t.elapsed().as_secs_f64()));
    let (steps, stopped, revisions, mut effects, last) = match sel {
        Some(s) => (s.steps, s.stopped, s.revisions, s.effects, Some(s.last)),
        None => (Vec::new(), Vec::new(), Vec::new(), Vec::new(), None),
    };
    let last = last.as_ref();
    let (after_fit, after_hold) = last.map_or((base_fit.rho(), base_hold_eval.rho()), |c| (c.rho_fit, c.rho_holdout));
    if !steps.is_empty() || !revisions.is_empty() {
        let names = labels(&effects);
        if after_hold > RHO_UNEXPLAINED {
            effect = "unexplained".into();
            reason = format!(
                "the best combination found, {names}, leaves held-out residuals at {after_hold:.2} times the noise (more than {RHO_UNEXPLAINED}; base {:.2}): the disagreement is real but the library does not remove it",
                base_hold_eval.rho()
            );
            effects.clear();
        } else {
            effect = effects[0].effect.to_string();
            let added = steps.iter().map(|s| {
                format!(
                    "adding {} to the model before it: ΔBIC = {:.0}, held-out {:.2} -> {:.2}{}",
                    s.chosen.label(),
                    s.chosen.delta_bic,
                    s.rho_before,
                    s.chosen.rho_holdout,
                    delay_confirmed_note(between, &s.chosen)
                )
            });
            let revised = revisions
                .iter()
                .map(|r| format!("then {}: ΔBIC = {:.0}, held-out {:.2} -> {:.2}", r.describe(), r.delta_bic, r.rho_before, r.rho_after));
            reason = format!(
                "{names} {} the held-out part: residuals at {after_hold:.2} times the noise (base {:.2}); {}",
                if effects.len() > 1 { "together predict" } else { "predicts" },
                base_hold_eval.rho(),
                added.chain(revised).collect::<Vec<_>>().join("; ")
            ) + &restart.as_ref().map_or(String::new(), |r| format!("; {}", r.describe()));
        }
    } else if chosen.is_none() {
        // The first round's best leaves the record unexplained and nothing adds to it.
        effects.clear();
    }
    let chosen_result = if effects.is_empty() { None } else { last };
    let updated = chosen_result.map_or_else(|| base.clone(), |c| c.fitted.clone());

    let names = labels(&effects);
    let updated_model = model_of(&updated)
        .map_err(|error| DiagnoseError::UpdatedModel { candidate: if names.is_empty() { "base".into() } else { names.clone() }, error })?;

    // 3c. The accelerometer against the measured motion on the fitting and held-out parts,
    // where no accelerometer gain is named ([`kinematics_first`] names it; not again in the
    // pass it makes, whose base model has the gain).
    let kinematic_gain = if !pass.gain_measured && effects.iter().all(|e| e.effect != "accel_gain") {
        kinematics::kinematic_gain(rec, &updated_model, n_fit)
    } else {
        None
    };
    // The kinematics of a delay of the gap reading named, and the averaged coil equation.
    let delay_shift = kinematics::delay_kinematics(rec, &updated_model, base.get("gap_sensor_delay"), n_fit);
    let coil_average = coil_average::coil_average(rec, &updated_model, n_fit);

    // 4. Update and show the gap shrink.
    let t = Instant::now();
    // The base model's (the localization's) where nothing is named.
    let kinematics_updated = if chosen_result.is_some() { kinematics::kinematics(rec, &updated_model) } else { localization.kinematics };
    let rho_after = chosen_result.map(|_| (after_fit, after_hold));
    // No effect named: the updated model is the base model, and so is its prediction.
    let updated_pred = chosen_result.map(|_| {
        let mut p = shoot::predict_parts(&updated_model, &d, n_fit, &setup, None);
        p.shed();
        p
    });
    let updated_ref = updated_pred.as_ref().unwrap_or(&base_pred);
    let per = |p: &Prediction| d.channels.iter().map(|&c| (c, p.nrmse_channel(&d, c, n_fit, n))).collect::<Vec<_>>();
    let nrmse_before_channel = per(&base_pred);
    let nrmse_after_channel = per(updated_ref);
    let mean = |v: &[(Channel, f64)]| v.iter().map(|x| x.1).sum::<f64>() / v.len() as f64;
    seconds.push(("update", t.elapsed().as_secs_f64()));
    seconds.push(("total", t_all.elapsed().as_secs_f64()));
    Ok(Diagnosis {
        effect,
        reason,
        base: base.clone(),
        updated,
        chosen: if effects.is_empty() { None } else { pick },
        effects,
        steps,
        stopped,
        revisions,
        restart,
        excluded: excluded.iter().map(|&(a, b)| (a as f64 * rec.dt, b as f64 * rec.dt)).collect(),
        transients: d.transients.iter().map(|&(a, b)| (a as f64 * rec.dt, b as f64 * rec.dt)).collect(),
        rho_after,
        candidates: results,
        noise: d.channels.iter().map(|&c| (c, d.sigma(c))).collect(),
        noise_models: d.channels.iter().map(|&c| (c, d.noise[c as usize])).collect(),
        walk_gain: d.walk_gain,
        walk_in_input,
        accel_walk_scales: d.accel_walk_scales(),
        setup,
        flux_gain: d.flux_gain,
        flux_held: d.flux_held,
        unlogged_flux,
        flux_gated_by: pass.gated_by.map(|(l, _)| l.to_string()),
        noise_judged_on: pass.noise_by.map(|(l, _)| l.to_string()),
        sigma_u: d.sigma_u,
        n_fit,
        n,
        dt: rec.dt,
        base_rho_fit: base_fit.rho(),
        base_rho_holdout: base_hold_eval.rho(),
        base_lag1,
        base_bic,
        nrmse_channel: dom,
        nrmse_before: base_nrmse_hold,
        nrmse_after: updated_ref.nrmse_channel(&d, dom, n_fit, n),
        nrmse_mean_before: mean(&nrmse_before_channel),
        nrmse_mean_after: mean(&nrmse_after_channel),
        nrmse_before_channel,
        nrmse_after_channel,
        base_pred,
        updated_pred,
        localization,
        kinematics_updated,
        kinematic_gain,
        delay_shift,
        coil_average,
        seconds,
        predictions: d.predictions.load(std::sync::atomic::Ordering::Relaxed),
        options: opts.clone(),
    })
}
