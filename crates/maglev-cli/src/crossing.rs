//! A vehicle crossing the span: the magnet runs at speed V over a flexible girder
//! (`maglev simulate crossing`).
//!
//! The system is plant (`track_model = 2`) + controller + `GuidewayBeam` ([`girder`]: 2 m,
//! 19.6 kg, first mode at the rig's 13.8 Hz, 10 modes, ζ = 0.02, the load extrapolated over
//! a step for the Jacobi master; the magnet's weight deflects midspan by 1 mm). The magnet starts resting on its landing
//! skids on the rigid approach, `T_ENTRY` before the span; levitation is switched on at
//! `T_ON` (the controller's `t_on`) and has settled at 5 mm when the magnet reaches the span
//! at x = 0. It crosses at V and runs on over the rigid far side while the girder rings.
//! Three controllers: the FL design for the moving load ([`Law::Elastic`], controller
//! `track_model = 3`, [`told_moving_load`]: the gap linearized on the span's first mode seen
//! from the moving magnet, `maglev_fmu::control::moving_load`), and the rigid-track forms of
//! feedback linearization and of the PD law (`track_model = 0`, the magnet-only observer), to
//! which the girder is a disturbance rejected through the gap and accelerometer signals.
//! Seed 000's elastic-track law (`track_model = 1`) needs the track's modal mass at the
//! magnet, which changes along the span (`m2/(2 sin²(πx/L))`) and is infinite at the
//! supports; told the first mode at midspan it moved the gap by 0.33–0.94 mm here (before the
//! moving-load design, docs/bridges.md).
//!
//! With the magnet off the span and not levitating at the start, the zero inputs fmpy's
//! `simulate_ssp` sends on its first step are the true values, so this system's SSP archive
//! reproduces the built-in master there too (see `crate::ssp`).
//!
//! Speed effects (seed 000 ref. [15]): the load's passage excites the girder at about
//! `πV/L`; the speed parameter `α = πV/(ω1 L)` runs from 0.18 at 10 m/s to 0.72 at 40 m/s.

use crate::coupled::{Girder, SystemSpec};
use crate::master::{Ordering, Table};
use crate::scenarios::{self, Stimulus};
use anyhow::Context;
use std::path::{Path, PathBuf};

/// Crossing speeds [m/s].
pub const SPEEDS: &[f64] = &[10.0, 20.0, 30.0, 40.0];
/// Time at which the magnet reaches the span [s].
pub const T_ENTRY: f64 = 0.8;
/// Levitation switched on (controller `t_on`) [s].
pub const T_ON: f64 = 0.01;
/// Simulated time after the magnet has left the span [s].
pub const T_AFTER: f64 = 0.2;
/// Modes of each span.
pub const N_MODES: u32 = 10;
/// Spans in the row the magnet crosses.
pub const N_SPANS: u32 = 3;

/// The controllers compared.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Law {
    /// Seed 000 feedback linearization in its rigid-track form (controller `mode = 0`,
    /// `track_model = 0`: the dynamic extension), the crossing's FL before issue 14.
    FeedbackLinearization,
    /// The FL design for an elastic guideway under the moving magnet (`track_model = 3`,
    /// [`told_moving_load`]): the gap linearized on the span's first mode seen from the moving
    /// magnet plus the static rest of the modes, outer gains kp = 4e4 1/s², kd = 283 1/s, the
    /// support crossings taken at `a_support` = 4.9 m/s².
    Elastic,
    /// Conventional PD gap law (`mode = 1`, kp = 4e4 1/s², kd = 283 1/s).
    Pd,
}

impl Law {
    /// The laws of the crossing table, in its order.
    pub const ALL: [Law; 3] = [Law::Elastic, Law::FeedbackLinearization, Law::Pd];

    pub fn code(self) -> f64 {
        match self {
            Law::FeedbackLinearization | Law::Elastic => 0.0,
            Law::Pd => 1.0,
        }
    }
    pub fn short(self) -> &'static str {
        match self {
            Law::Elastic => "fl",
            Law::FeedbackLinearization => "fl-rigid",
            Law::Pd => "pd",
        }
    }
    pub fn title(self) -> &'static str {
        match self {
            Law::Elastic => "FL (moving-load design)",
            Law::FeedbackLinearization => "FL (rigid-track law)",
            Law::Pd => "PD",
        }
    }
    pub fn parse(s: &str) -> Result<Law, String> {
        match s {
            "fl" => Ok(Law::Elastic),
            "fl-rigid" => Ok(Law::FeedbackLinearization),
            "pd" => Ok(Law::Pd),
            _ => Err(format!("controller '{s}': expected fl, fl-rigid or pd")),
        }
    }
}

/// Span of the crossing girder [m].
pub const SPAN: f64 = 2.0;
/// Mass per length of the crossing girder [kg/m].
pub const RHO_A: f64 = 9.8;

/// The girder of the crossing at speed `v` [m/s]: span 2 m, 19.6 kg, first mode at the rig's
/// 13.8 Hz (`ω1 = √(20000/2.66)` rad/s), so that the magnet's weight deflects midspan by
/// 1.0 mm (`m1 g L³/(48 EI)`), a fifth of the gap; 10 modes, ζ = 0.02.
pub fn girder(v: f64) -> Girder {
    let mut g = Girder::rig(N_MODES);
    let omega1 = (20000.0f64 / 2.66).sqrt();
    g.span = SPAN;
    g.rho_a = RHO_A;
    g.ei = omega1 * omega1 * RHO_A * (SPAN / std::f64::consts::PI).powi(4);
    g.speed = v;
    // The load reaches the span half a communication step after T_ENTRY, so that no span
    // boundary falls on a communication point: there the slope the magnet sees jumps (a
    // kink at the support), and which side a master's rounding of the time picks would
    // decide the step.
    g.x0 = -v * (T_ENTRY + 0.5 * scenarios::H);
    g
}

/// The crossing system at speed `v` with controller `law`.
pub fn spec(v: f64, law: Law) -> anyhow::Result<SystemSpec> {
    if !(v > 0.0 && v.is_finite()) {
        anyhow::bail!("crossing speed {v} m/s must be > 0");
    }
    let g = girder(v);
    let base = scenarios::find("lift-elastic").context("no lift-elastic scenario")?;
    let mut s = SystemSpec::from_scenario(base).with_girder(&g);
    s.name = format!("crossing-{}-{}ms", law.short(), v);
    s.description = format!(
        "{} controller: the magnet lifts off its skids at t = {T_ON} s on the rigid approach and crosses {N_SPANS} simply supported {} m spans ({} modes each, f1 = {:.1} Hz) at {v} m/s from t = {T_ENTRY} s",
        law.title(),
        g.span,
        g.n_modes,
        g.omega1() / (2.0 * std::f64::consts::PI)
    );
    s.component_mut("beam").context("no girder")?.set("n_spans", N_SPANS as f64);
    let ctrl = s.component_mut("controller").context("no controller")?;
    ctrl.set("mode", law.code());
    ctrl.set("t_on", T_ON);
    match law {
        Law::Elastic => {
            for (k, x) in told_moving_load(&g) {
                ctrl.set(k, x);
            }
        }
        Law::FeedbackLinearization | Law::Pd => ctrl.set("track_model", 0.0),
    }
    // A whole number of communication steps (FMUs refuse to step past their stop time).
    s.t_end = ((T_ENTRY + N_SPANS as f64 * g.span / v + T_AFTER) / s.h).ceil() * s.h;
    Ok(s)
}

/// The FL design for the moving load (controller `track_model = 3`,
/// `maglev_fmu::control::moving_load`): the row of spans and the magnet's motion along it as
/// `GuidewayBeam` has them (`L`, `n_spans`, `x0`, `V`), and the span's first mode as for a
/// standing load (`m2 = ρA L`, `k_t = m2 ω1²`, `zeta_t = ζ`).
pub fn told_moving_load(g: &Girder) -> Vec<(&'static str, f64)> {
    let m2 = g.mass();
    vec![
        ("track_model", 3.0),
        ("m2", m2),
        ("k_t", m2 * g.omega1().powi(2)),
        ("zeta_t", g.zeta),
        ("L", g.span),
        ("n_spans", N_SPANS as f64),
        ("x0", g.x0),
        ("V", g.speed),
    ]
}

/// Variables recorded in a crossing run.
pub const RECORD: &[&str] =
    &["beam.x_load", "plant.gap", "beam.z_mid", "beam.z_load", "plant.F_load", "controller.u", "plant.contact", "beam.span"];

fn constant_5mm(_t: f64) -> Stimulus {
    Stimulus { gap_ref: 0.005, ..Default::default() }
}

/// Run one crossing in the built-in master (Jacobi).
pub fn simulate(v: f64, law: Law, fmu_dir: &Path) -> anyhow::Result<Table> {
    Ok(spec(v, law)?.simulate(fmu_dir, Ordering::Jacobi, RECORD, constant_5mm)?)
}

/// What a crossing did.
#[derive(Debug, Clone)]
pub struct Summary {
    pub speed: f64,
    pub law: Law,
    /// πV/(ω1 L).
    pub alpha: f64,
    /// Largest |gap − 5 mm| from the entry on [m].
    pub max_gap_error: f64,
    /// Largest |gap − 5 mm| in the 50 ms before the entry (how settled the lift was) [m].
    pub gap_error_before: f64,
    /// Largest midspan deflection [m] and its ratio to the static one under `m1 g` at midspan.
    pub max_mid: f64,
    pub amplification: f64,
    /// The magnet touched a stop after lift-off.
    pub touched: bool,
}

pub fn summarize(t: &Table, v: f64, law: Law) -> Summary {
    let g = girder(v);
    let time = t.col("time");
    let gap = t.col("plant.gap");
    let mid = t.col("beam.z_mid");
    let contact = t.col("plant.contact");
    let err = |from: f64, to: f64| {
        time.iter().zip(&gap).filter(|(tt, _)| **tt >= from && **tt <= to).map(|(_, g)| (g - 0.005).abs()).fold(0.0, f64::max)
    };
    let ei = g.ei;
    let m1g = 7.4 * maglev_fmu::physics::G;
    let static_mid = m1g * g.span.powi(3) / (48.0 * ei);
    let max_mid = mid.iter().copied().fold(0.0, f64::max);
    let first_free = contact.iter().position(|c| *c == 0.0).unwrap_or(contact.len());
    Summary {
        speed: v,
        law,
        alpha: std::f64::consts::PI * v / (g.omega1() * g.span),
        max_gap_error: err(T_ENTRY, f64::INFINITY),
        gap_error_before: err(T_ENTRY - 0.05, T_ENTRY),
        max_mid,
        amplification: max_mid / static_mid,
        touched: contact[first_free..].iter().any(|c| *c != 0.0),
    }
}

/// Plot gap and midspan deflection against the load position, one line per speed.
pub fn plot(runs: &[(f64, Table)], law: Law, path: &Path) -> Result<(), crate::plot::PlotError> {
    use crate::plot::{stacked, Panel, Series, COLORS};
    let span = girder(1.0).span;
    let (lo, hi) = (-0.25 * span, (N_SPANS as f64 + 1.0) * span);
    let mut data: Vec<(String, Vec<f64>, Vec<f64>, Vec<f64>)> = Vec::new();
    for (v, t) in runs {
        let (x, gap, mid) = (t.col("beam.x_load"), t.col("plant.gap"), t.col("beam.z_mid"));
        let keep: Vec<usize> = (0..x.len()).filter(|&i| x[i] >= lo && x[i] <= hi).collect();
        data.push((
            format!("{v} m/s"),
            keep.iter().map(|&i| x[i]).collect(),
            keep.iter().map(|&i| gap[i] * 1e3).collect(),
            keep.iter().map(|&i| mid[i] * 1e3).collect(),
        ));
    }
    let gap_series = data
        .iter()
        .enumerate()
        .map(|(k, d)| Series { label: d.0.clone(), x: &d.1, y: &d.2, color: COLORS[k % COLORS.len()], dashed: false, points: false })
        .collect();
    let mid_series = data
        .iter()
        .enumerate()
        .map(|(k, d)| Series { label: d.0.clone(), x: &d.1, y: &d.3, color: COLORS[k % COLORS.len()], dashed: false, points: false })
        .collect();
    let panels = vec![
        Panel { ylabel: "gap [mm]".into(), series: gap_series },
        Panel { ylabel: "midspan deflection of the span under the magnet [mm]".into(), series: mid_series },
    ];
    let title = format!("Magnet crossing {N_SPANS} spans of {span} m (13.8 Hz, 10 modes), {}", law.title());
    stacked(path, &title, "load position x [m]", &panels)
}

/// Run every speed with both controllers; write `crossing-<law>-<V>ms.csv` and
/// `crossing-<law>.png` into `out`. Returns the summaries and the written files.
pub fn run_all(fmu_dir: &Path, out: &Path) -> anyhow::Result<(Vec<Summary>, Vec<PathBuf>)> {
    let mut summaries = Vec::new();
    let mut files = Vec::new();
    for law in Law::ALL {
        let mut runs = Vec::new();
        for &v in SPEEDS {
            let t = simulate(v, law, fmu_dir)?;
            let csv = out.join(format!("crossing-{}-{}ms.csv", law.short(), v));
            t.write_csv(&csv)?;
            files.push(csv);
            summaries.push(summarize(&t, v, law));
            runs.push((v, t));
        }
        let png = out.join(format!("crossing-{}.png", law.short()));
        plot(&runs, law, &png)?;
        files.push(png);
    }
    Ok((summaries, files))
}
