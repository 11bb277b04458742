//! Bridges (issue 14, docs/bridges.md): the levitation controller on a multi-mode girder,
//! as a user couples it: `MaglevPlant` (`track_model = 2`) on `GuidewayBeam`, the controller
//! told the girder's first mode at midspan, the three FMUs stepped Gauss–Seidel in the order
//! controller, plant, girder.
//!
//! - [`Case`]: the girder, the magnet's place on it and the controller's parameters;
//!   [`Case::issue`] is the case of the issue (the rig as a 1 m girder, 13.8 Hz, load fixed);
//! - [`stimulus`]: set-point 5 mm with a 0.5 mm step from 0.2 s to 0.35 s, 0.2 kg dropped
//!   from 20 mm onto the girder at the magnet at 0.5 s;
//! - [`run_drop`]: `maglev simulate bridge-drop`, the case with both track estimates of the
//!   controller (`observer = 0` model-based, `observer = 1` kinematic, the default).
//!
//! The linearization of this loop is [`crate::analysis::bridge_poles`], the stability chart
//! over first-mode frequency and magnet position [`crate::analysis::bridge_sweep`].

use crate::coupled::{Component, Girder, SystemSpec};
use crate::master::{Ordering, Table};
use crate::scenarios::{self, weight_drop_force, Stimulus};
use anyhow::Context;
use maglev_fmu::physics::track::beam_mode_frequency;
use std::f64::consts::PI;
use std::path::{Path, PathBuf};

/// The issue's girder: the seed-000 rig as a 1 m girder (GuidewayBeam's defaults: ρA =
/// 2.66 kg/m, EI = 20000/π⁴ N m², first mode 13.8 Hz).
pub const RIG_EI: f64 = 20000.0 / (PI * PI * PI * PI);
pub const RIG_RHO_A: f64 = 2.66;
pub const RIG_SPAN: f64 = 1.0;

/// The PD baseline (controller `mode = 1`).
pub const PD: &[(&str, f64)] = &[("mode", 1.0), ("kp", 4e4), ("kd", 283.0)];

/// One configuration of the bridge loop.
#[derive(Debug, Clone, PartialEq)]
pub struct Case {
    pub girder: Girder,
    /// Controller parameters after the first-mode ones (e.g. `observer`, `mode`).
    pub controller: Vec<(String, f64)>,
    /// Plant parameters (e.g. `h_max`).
    pub plant: Vec<(String, f64)>,
    /// Communication step [s] (the controller's `Ts` is set to it).
    pub h: f64,
    pub t_end: f64,
}

/// Eq (10) solved for the bending stiffness: `EI = ρA (ω1 L²/π²)²` [N m²] gives the first
/// mode `ω1` [rad/s].
pub fn ei_for_first_mode(omega1: f64, rho_a: f64, span: f64) -> f64 {
    let a = omega1 * span * span / (PI * PI);
    rho_a * a * a
}

/// The controller told the girder's first mode at midspan (eq 14 with `φ1 = 1`, the
/// lightest modal mass `m2/2`): `track_model = 1`, `m2 = ρA L`, `phi1 = 1`, `k_t = m2 ω1²`.
pub fn told_first_mode_at_midspan(g: &Girder) -> Vec<(&'static str, f64)> {
    let m2 = g.mass();
    vec![("track_model", 1.0), ("m2", m2), ("phi1", 1.0), ("k_t", m2 * g.omega1().powi(2))]
}

impl Case {
    /// The issue's case: the rig as a girder with `n_modes` modes at damping `zeta`, the load
    /// fixed at `x0` [m], the load held over a step (`F_hold = 0`), h = 1e-4 s, 2 s.
    pub fn issue(n_modes: u32, x0: f64, zeta: f64) -> Case {
        let girder = Girder { ei: RIG_EI, rho_a: RIG_RHO_A, span: RIG_SPAN, n_modes, zeta, x0, speed: 0.0, f_hold: 0 };
        Case { girder, controller: Vec::new(), plant: Vec::new(), h: scenarios::H, t_end: 2.0 }
    }

    /// The same girder with its first mode at `f1` [Hz] (EI scaled, eq 10).
    pub fn with_first_mode(mut self, f1_hz: f64) -> Case {
        self.girder.ei = ei_for_first_mode(2.0 * PI * f1_hz, self.girder.rho_a, self.girder.span);
        self
    }

    /// Set (or replace) a controller parameter.
    pub fn controller(mut self, name: &str, value: f64) -> Case {
        match self.controller.iter_mut().find(|(n, _)| n == name) {
            Some(p) => p.1 = value,
            None => self.controller.push((name.to_string(), value)),
        }
        self
    }

    /// The PD baseline instead of feedback linearization.
    pub fn pd(self) -> Case {
        PD.iter().fold(self, |c, (k, v)| c.controller(k, *v))
    }

    /// Frequency of girder mode `i` [rad/s] (eq 10).
    pub fn omega(&self, i: u32) -> f64 {
        beam_mode_frequency(i, self.girder.span, self.girder.ei, self.girder.rho_a)
    }

    /// The system: the weight-drop scenario's plant and controller (5 mm, levitating in
    /// equilibrium), the plant on the girder, the controller told the first mode at midspan
    /// and then [`Self::controller`], `Ts = h`; components in the order controller, plant,
    /// girder (the Gauss–Seidel order).
    pub fn spec(&self) -> anyhow::Result<SystemSpec> {
        if !(self.h > 0.0 && self.t_end > self.h) {
            anyhow::bail!("bridge case: need 0 < h < t_end (got {}, {})", self.h, self.t_end);
        }
        let s = scenarios::find("weight-drop").context("no weight-drop scenario")?;
        let mut spec = SystemSpec::from_scenario(s).with_girder(&self.girder);
        spec.name = "bridge".into();
        spec.description = format!(
            "plant on a {} m girder ({} modes, f1 = {:.2} Hz, zeta = {}) at x0 = {} m, controller told the first mode at midspan",
            self.girder.span,
            self.girder.n_modes,
            self.girder.omega1() / (2.0 * PI),
            self.girder.zeta,
            self.girder.x0
        );
        let plant = spec.component_mut("plant").context("no plant")?;
        for (k, v) in &self.plant {
            plant.set(k, *v);
        }
        let ctrl = spec.component_mut("controller").context("no controller")?;
        for (k, v) in told_first_mode_at_midspan(&self.girder) {
            ctrl.set(k, v);
        }
        ctrl.set("Ts", self.h);
        for (k, v) in &self.controller {
            ctrl.set(k, *v);
        }
        let at = spec.components.iter().position(|c| c.name == "controller").context("no controller")?;
        let c: Component = spec.components.remove(at);
        spec.components.insert(0, c);
        spec.h = self.h;
        spec.t_end = self.t_end;
        Ok(spec)
    }

    /// Run with `stimulus` (Gauss–Seidel), recording `record`.
    pub fn simulate(&self, fmu_dir: &Path, record: &[&str], stimulus: fn(f64) -> Stimulus) -> anyhow::Result<Table> {
        Ok(self.spec()?.simulate(fmu_dir, Ordering::GaussSeidel, record, stimulus)?)
    }
}

/// Start of the set-point step, its end, and the drop [s].
pub const STEP_ON: f64 = 0.2;
pub const STEP_OFF: f64 = 0.35;
pub const DROP_AT: f64 = 0.5;

/// The issue's disturbances: set-point 5 mm with a 0.5 mm step from 0.2 s to 0.35 s, 0.2 kg
/// dropped from 20 mm onto the girder at the magnet at 0.5 s (its weight plus a 5 ms
/// half-sine impact, on the girder's `F_ext`).
pub fn stimulus(t: f64) -> Stimulus {
    let gap_ref = if (STEP_ON..STEP_OFF).contains(&t) { 0.0055 } else { 0.005 };
    Stimulus { gap_ref, f_track: weight_drop_force(t, DROP_AT, 0.2, 0.02, 0.005), f_magnet: 0.0 }
}

/// What a run of the case did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Summary {
    /// Largest |gap − set-point| over the run [m].
    pub worst: f64,
    /// Largest |gap − 5 mm| over the last 0.2 s [m].
    pub end: f64,
    /// First time the magnet touched a stop (pole faces or skids) [s].
    pub first_contact: Option<f64>,
}

/// Summarize a run recorded with `plant.gap` and `plant.contact` under [`stimulus`].
pub fn summarize(t: &Table) -> Summary {
    let (time, gap, contact) = (t.col("time"), t.col("plant.gap"), t.col("plant.contact"));
    let worst = time.iter().zip(&gap).map(|(tt, g)| (g - stimulus(*tt).gap_ref).abs()).fold(0.0, f64::max);
    let t_end = time[time.len() - 1];
    let end = time.iter().zip(&gap).filter(|(tt, _)| **tt > t_end - 0.2).map(|(_, g)| (g - 0.005).abs()).fold(0.0, f64::max);
    let first_contact = time.iter().zip(&contact).find(|(_, c)| **c != 0.0).map(|(tt, _)| *tt);
    Summary { worst, end, first_contact }
}

/// The two track estimates the scenario compares: label, title, controller `observer`.
pub const ESTIMATES: &[(&str, &str, f64)] = &[
    ("model", "model-based observer (observer = 0, omega_obs = 100 rad/s)", 0.0),
    ("kinematic", "kinematic estimate (observer = 1, the default)", 1.0),
];

/// Variables recorded by the scenario.
pub const RECORD: &[&str] = &[
    "controller.gap_ref",
    "plant.gap",
    "plant.contact",
    "beam.z_load",
    "beam.v_load",
    "controller.z_track_est",
    "controller.v_track_est",
    "plant.F_load",
    "controller.u",
];

/// `maglev simulate bridge-drop`: the issue's case (10 modes, midspan, ζ = 2 %) with both
/// track estimates; writes `bridge-drop-<model|kinematic>.csv` and `bridge-drop.png`.
pub fn run_drop(fmu_dir: &Path, out: &Path) -> anyhow::Result<(Vec<(&'static str, Summary)>, Vec<PathBuf>)> {
    let mut runs = Vec::new();
    let mut files = Vec::new();
    for &(label, _, observer) in ESTIMATES {
        let case = Case::issue(10, 0.5, 0.02).controller("observer", observer);
        let t = case.simulate(fmu_dir, RECORD, stimulus)?;
        let csv = out.join(format!("bridge-drop-{label}.csv"));
        t.write_csv(&csv)?;
        files.push(csv);
        runs.push((label, t));
    }
    let png = out.join("bridge-drop.png");
    plot_drop(&runs, &png)?;
    files.push(png);
    Ok((runs.iter().map(|(l, t)| (*l, summarize(t))).collect(), files))
}

/// The plot's time axis ends here [s].
const PLOT_END: f64 = 1.3;

fn plot_drop(runs: &[(&str, Table)], path: &Path) -> Result<(), crate::plot::PlotError> {
    use crate::plot::{stacked, Panel, Series, COLORS};
    let mm = |t: &Table, c: &str| t.col(c).iter().map(|x| x * 1e3).collect::<Vec<f64>>();
    // Up to just past the model-based run's first strike on the stop (1.17 s): after it the
    // magnet hammers between its stops and the girder swings by ±0.2 m.
    let keep =
        |t: &Table, v: Vec<f64>| -> Vec<f64> { t.col("time").iter().zip(v).filter(|(tt, _)| **tt <= PLOT_END).map(|(_, x)| x).collect() };
    let data: Vec<(String, Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>)> = runs
        .iter()
        .map(|(l, t)| {
            let title = ESTIMATES.iter().find(|e| e.0 == *l).map(|e| e.1).unwrap_or(l);
            (
                title.to_string(),
                keep(t, t.col("time")),
                keep(t, mm(t, "plant.gap")),
                keep(t, mm(t, "beam.z_load")),
                keep(t, mm(t, "controller.gap_ref")),
            )
        })
        .collect();
    let mut gap = Vec::new();
    let mut zl = Vec::new();
    for (k, d) in data.iter().enumerate() {
        gap.push(Series { label: d.0.clone(), x: &d.1, y: &d.2, color: COLORS[k % COLORS.len()], dashed: false, points: false });
        zl.push(Series { label: d.0.clone(), x: &d.1, y: &d.3, color: COLORS[k % COLORS.len()], dashed: false, points: false });
    }
    gap.push(Series { label: "set-point".into(), x: &data[0].1, y: &data[0].4, color: COLORS[2], dashed: true, points: false });
    let panels =
        vec![Panel { ylabel: "gap [mm]".into(), series: gap }, Panel { ylabel: "girder deflection at the magnet [mm]".into(), series: zl }];
    stacked(path, "1 m girder, 10 modes, magnet at midspan: set-point step, 0.2 kg dropped at 0.5 s", "time [s]", &panels)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_issue_girder_is_the_rig() {
        let c = Case::issue(10, 0.5, 0.02);
        assert!((c.girder.omega1() - (20000.0f64 / 2.66).sqrt()).abs() < 1e-9);
        let told = told_first_mode_at_midspan(&c.girder);
        assert_eq!(told[0], ("track_model", 1.0));
        assert!((told[3].1 - 20000.0).abs() < 1e-9 && told[2].1 == 1.0 && (told[1].1 - 2.66).abs() < 1e-15);
        // EI for a first mode of 13.8 Hz: eq (10) back.
        let f = Case::issue(10, 0.5, 0.02).with_first_mode(7.0);
        assert!((f.girder.omega1() / (2.0 * PI) - 7.0).abs() < 1e-12);
        assert!((c.omega(3) / c.omega(1) - 9.0).abs() < 1e-12);
    }

    #[test]
    fn the_stimulus_is_the_issues() {
        assert_eq!(stimulus(0.1).gap_ref, 0.005);
        assert_eq!(stimulus(0.25).gap_ref, 0.0055);
        assert_eq!(stimulus(0.36).gap_ref, 0.005);
        assert_eq!(stimulus(0.49).f_track, 0.0);
        // After the impact: the weight, 0.2 kg g.
        assert!((stimulus(0.6).f_track - 0.2 * maglev_fmu::physics::G).abs() < 1e-12);
    }
}
