//! Seed 001 section 5.1 (Fig. 4): the double-electromagnet module under the decoupling
//! controller and under the PID reference controller, through `DemPlant.fmu` and
//! `DemController.fmu` in the built-in master.
//!
//! - `dem-load`: steady at 5 mm with `N1 = N2 = 36.5 N` (Table 1); at t = 3 s the load on
//!   point B grows by 20 N (the paper gives no magnitude). The decoupling law measures the
//!   loads (section 4.2, measure 1), the PID does not (its integral takes the load).
//! - `dem-gap`: from t = 2 s a square wave of 2 mm amplitude (±2 mm) and 5 s period is added
//!   to point A's gap set-point (the model notes' reading of "added to the gap value"), first
//!   half-period +2 mm.
//!
//! Each scenario runs both controllers (`mode` 0 and 1) against the same plant; `run` writes
//! `<name>-decoupling.csv`, `<name>-pid.csv` and `<name>.png` and returns each point's peak
//! deviation from the 5 mm steady gap after the disturbance starts.

use crate::master::{MasterError, System, Table};
use anyhow::Context;
use std::path::{Path, PathBuf};

/// Communication step (the controller is evaluated at every communication point).
pub const H: f64 = 1e-4;
/// Steady gap of both points (Table 1, δ0).
pub const GAP0: f64 = 0.005;
/// Loads at A and B (Table 1).
pub const N_NOMINAL: f64 = 36.5;
/// Extra load on B in `dem-load`.
pub const DELTA_N: f64 = 20.0;
pub const LOAD_TIME: f64 = 3.0;
pub const SQUARE_START: f64 = 2.0;
pub const SQUARE_AMPLITUDE: f64 = 0.002;
pub const SQUARE_PERIOD: f64 = 5.0;

/// Inputs the master sets over time: set-points on the controller, loads on the plant and
/// (measured) on the controller.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DemStimulus {
    pub d1_ref: f64,
    pub d2_ref: f64,
    /// True loads on the plant [N].
    pub n1: f64,
    pub n2: f64,
    /// Loads the controller measures [N] (the scenarios: the true ones).
    pub n1_meas: f64,
    pub n2_meas: f64,
}

impl DemStimulus {
    /// Set-points and loads, the loads measured exactly.
    pub fn measured(d1_ref: f64, d2_ref: f64, n1: f64, n2: f64) -> DemStimulus {
        DemStimulus { d1_ref, d2_ref, n1, n2, n1_meas: n1, n2_meas: n2 }
    }
}

pub struct DemScenario {
    pub name: &'static str,
    pub description: &'static str,
    pub t_end: f64,
    /// When the disturbance starts; peak deviations are taken from here on.
    pub t_disturbance: f64,
    /// The point disturbed (0 = A, 1 = B); the other one shows the coupling.
    pub disturbed: usize,
    /// The plot starts here [s].
    pub plot_from: f64,
    /// Parameters set on both FMUs where they exist, then on the plant, the controller.
    pub shared: &'static [(&'static str, f64)],
    pub plant: &'static [(&'static str, f64)],
    pub controller: &'static [(&'static str, f64)],
    pub stimulus: fn(f64) -> DemStimulus,
}

/// The two controllers compared: (label, `DemController.mode`).
pub const CONTROLLERS: [(&str, f64); 2] = [("decoupling", 0.0), ("pid", 1.0)];

fn load_step_on_b(t: f64) -> DemStimulus {
    let n2 = if t >= LOAD_TIME { N_NOMINAL + DELTA_N } else { N_NOMINAL };
    DemStimulus::measured(GAP0, GAP0, N_NOMINAL, n2)
}

/// `GAP0 ± SQUARE_AMPLITUDE` on A from `SQUARE_START`, +first.
pub fn square_on_a(t: f64) -> DemStimulus {
    let d1_ref = if t < SQUARE_START {
        GAP0
    } else if (t - SQUARE_START) % SQUARE_PERIOD < SQUARE_PERIOD / 2.0 {
        GAP0 + SQUARE_AMPLITUDE
    } else {
        GAP0 - SQUARE_AMPLITUDE
    };
    DemStimulus::measured(d1_ref, GAP0, N_NOMINAL, N_NOMINAL)
}

pub const ALL: &[DemScenario] = &[
    DemScenario {
        name: "dem-load",
        description: "Seed 001 Fig. 4(a): 20 N more load on point B at t = 3 s",
        t_end: 6.0,
        t_disturbance: LOAD_TIME,
        disturbed: 1,
        plot_from: 2.5,
        shared: &[],
        plant: &[("d1_0", 0.005), ("d2_0", 0.005)],
        controller: &[],
        stimulus: load_step_on_b,
    },
    DemScenario {
        name: "dem-gap",
        description: "Seed 001 Fig. 4(b): +-2 mm square wave (period 5 s) on A's set-point from t = 2 s",
        t_end: 11.5,
        t_disturbance: SQUARE_START,
        disturbed: 0,
        plot_from: 1.5,
        shared: &[],
        plant: &[("d1_0", 0.005), ("d2_0", 0.005)],
        controller: &[],
        stimulus: square_on_a,
    },
];

pub fn find(name: &str) -> Option<&'static DemScenario> {
    ALL.iter().find(|s| s.name == name)
}

/// Variables every run records.
pub const RECORD: &[&str] = &[
    "controller.d1_ref",
    "controller.d2_ref",
    "plant.d1",
    "plant.d2",
    "plant.d1_dot",
    "plant.d2_dot",
    "plant.d1_ddot",
    "plant.d2_ddot",
    "plant.delta1",
    "plant.delta2",
    "plant.i1",
    "plant.i2",
    "plant.F1",
    "plant.F2",
    "plant.N1",
    "plant.N2",
    "controller.u1",
    "controller.u2",
    "controller.i1_cmd",
    "controller.i2_cmd",
    "controller.v1",
    "controller.v2",
    "plant.contact1",
    "plant.contact2",
];

/// Plant + controller, auto-connected (plant d1, d2, d1_dot, d2_dot, i1, i2 → controller;
/// controller u1, u2, i1_cmd, i2_cmd → plant), with the scenario's parameters, the
/// controller `mode`, then `extra` ("slave.var", value) pairs.
pub fn build_system(
    s: &DemScenario,
    plant_fmu: &Path,
    controller_fmu: &Path,
    mode: f64,
    extra: &[(String, f64)],
) -> Result<System, MasterError> {
    let mut sys = System::new();
    sys.add("plant", plant_fmu)?;
    sys.add("controller", controller_fmu)?;
    sys.auto_connect()?;
    for (k, v) in s.shared {
        for slave in ["plant", "controller"] {
            if sys.var(slave, k).is_ok() {
                sys.set_parameter(&format!("{slave}.{k}"), *v)?;
            }
        }
    }
    for (k, v) in s.plant {
        sys.set_parameter(&format!("plant.{k}"), *v)?;
    }
    for (k, v) in s.controller {
        sys.set_parameter(&format!("controller.{k}"), *v)?;
    }
    sys.set_parameter("controller.mode", mode)?;
    for (k, v) in extra {
        sys.set_parameter(k, *v)?;
    }
    Ok(sys)
}

/// Apply a stimulus: set-points (controller), loads (plant, and measured on the controller).
pub fn apply(sys: &mut System, st: DemStimulus) -> Result<(), MasterError> {
    for (slave, var, x) in [
        ("controller", "d1_ref", st.d1_ref),
        ("controller", "d2_ref", st.d2_ref),
        ("plant", "N1", st.n1),
        ("plant", "N2", st.n2),
        ("controller", "N1", st.n1_meas),
        ("controller", "N2", st.n2_meas),
    ] {
        let v = sys.var(slave, var)?;
        sys.set_real(&v, x)?;
    }
    Ok(())
}

/// Run one controller (`mode`) through a scenario's parameters with another stimulus, end
/// time and communication step (tests).
#[allow(clippy::too_many_arguments)]
pub fn simulate_with(
    s: &DemScenario,
    plant_fmu: &Path,
    controller_fmu: &Path,
    mode: f64,
    extra: &[(String, f64)],
    t_end: f64,
    h: f64,
    stimulus: &dyn Fn(f64) -> DemStimulus,
) -> Result<Table, MasterError> {
    let mut sys = build_system(s, plant_fmu, controller_fmu, mode, extra)?;
    sys.simulate(0.0, t_end, h, RECORD, &mut |t, sys| apply(sys, stimulus(t)))
}

/// Run one controller (`mode`) through a scenario.
pub fn simulate(
    s: &DemScenario,
    plant_fmu: &Path,
    controller_fmu: &Path,
    mode: f64,
    extra: &[(String, f64)],
) -> Result<Table, MasterError> {
    let stim = s.stimulus;
    simulate_with(s, plant_fmu, controller_fmu, mode, extra, s.t_end, H, &stim)
}

/// Peak `|d_j − GAP0|` of points A and B for `t ≥ t_from` [m].
pub fn peak_deviations(t: &Table, t_from: f64) -> [f64; 2] {
    let time = t.col("time");
    let mut out = [0.0; 2];
    for (j, c) in ["plant.d1", "plant.d2"].iter().enumerate() {
        out[j] = time.iter().zip(t.col(c)).filter(|(tt, _)| **tt >= t_from).map(|(_, d)| (d - GAP0).abs()).fold(0.0, f64::max);
    }
    out
}

/// Peak deviations of both points under both controllers.
#[derive(Debug, Clone)]
pub struct DemSummary {
    pub scenario: &'static str,
    pub disturbed: usize,
    /// `[controller][point]` [m], controllers in the order of [`CONTROLLERS`].
    pub peak: [[f64; 2]; 2],
}

impl DemSummary {
    /// PID over decoupling for the undisturbed point.
    pub fn coupling_ratio(&self) -> f64 {
        let u = 1 - self.disturbed;
        self.peak[1][u] / self.peak[0][u]
    }
}

/// Gaps of A and B (decoupling solid, PID dashed, set-point green) and coil currents, from
/// `plot_from` on.
pub fn plot(s: &DemScenario, runs: &[Table; 2], path: &Path) -> Result<(), crate::plot::PlotError> {
    use crate::plot::{stacked, Panel, Series, COLORS};
    let all_time = runs[0].col("time");
    let k0 = all_time.iter().position(|t| *t >= s.plot_from).unwrap_or(0);
    let time = all_time[k0..].to_vec();
    let win = |v: Vec<f64>| v[k0..].to_vec();
    let mm = |t: &Table, c: &str| win(t.col(c).iter().map(|x| x * 1e3).collect::<Vec<f64>>());
    let gaps: Vec<[Vec<f64>; 2]> = runs.iter().map(|t| [mm(t, "plant.d1"), mm(t, "plant.d2")]).collect();
    let refs = [mm(&runs[0], "controller.d1_ref"), mm(&runs[0], "controller.d2_ref")];
    let cur: Vec<[Vec<f64>; 2]> = runs.iter().map(|t| [win(t.col("plant.i1")), win(t.col("plant.i2"))]).collect();
    let mut panels = Vec::new();
    for (j, point) in ["A", "B"].iter().enumerate() {
        panels.push(Panel {
            ylabel: format!("gap d{} at point {point} [mm]", j + 1),
            series: vec![
                Series { label: "set-point".into(), x: &time, y: &refs[j], color: COLORS[2], dashed: false, points: false },
                Series { label: "decoupling".into(), x: &time, y: &gaps[0][j], color: COLORS[0], dashed: false, points: false },
                Series { label: "PID reference".into(), x: &time, y: &gaps[1][j], color: COLORS[1], dashed: true, points: false },
            ],
        });
    }
    panels.push(Panel {
        ylabel: "coil current [A]".into(),
        series: vec![
            Series { label: "i1 decoupling".into(), x: &time, y: &cur[0][0], color: COLORS[0], dashed: false, points: false },
            Series { label: "i1 PID".into(), x: &time, y: &cur[1][0], color: COLORS[0], dashed: true, points: false },
            Series { label: "i2 decoupling".into(), x: &time, y: &cur[0][1], color: COLORS[3], dashed: false, points: false },
            Series { label: "i2 PID".into(), x: &time, y: &cur[1][1], color: COLORS[3], dashed: true, points: false },
        ],
    });
    stacked(path, s.description, "time [s]", &panels)
}

/// Run both controllers, write `<out>/<name>-decoupling.csv`, `<name>-pid.csv`, `<name>.png`.
/// `extra`: ("slave.var", value) parameters set on both runs after the scenario's.
/// `ideal_current`: plant `ideal_current` and controller modes 2, 3 (files `<name>-ideal*`).
pub fn run(
    s: &'static DemScenario,
    plant_fmu: &Path,
    controller_fmu: &Path,
    out: &Path,
    extra: &[(String, f64)],
    ideal_current: bool,
) -> anyhow::Result<(DemSummary, Vec<PathBuf>)> {
    if extra.iter().any(|(k, _)| k == "controller.mode") {
        anyhow::bail!("controller.mode is set by the comparison itself (0 decoupling, 1 PID; 2, 3 with --ideal-current)");
    }
    let mut extra = extra.to_vec();
    let stem = if ideal_current {
        extra.insert(0, ("plant.ideal_current".to_string(), 1.0));
        format!("{}-ideal", s.name)
    } else {
        s.name.to_string()
    };
    let mut tables = Vec::new();
    let mut files = Vec::new();
    for (label, mode) in CONTROLLERS {
        let mode = if ideal_current { mode + 2.0 } else { mode };
        let t = simulate(s, plant_fmu, controller_fmu, mode, &extra).with_context(|| format!("{} ({label})", s.name))?;
        let csv = out.join(format!("{stem}-{label}.csv"));
        t.write_csv(&csv)?;
        files.push(csv);
        tables.push(t);
    }
    let runs: [Table; 2] = [tables.remove(0), tables.remove(0)];
    let png = out.join(format!("{stem}.png"));
    plot(s, &runs, &png)?;
    files.push(png);
    let peak = [peak_deviations(&runs[0], s.t_disturbance), peak_deviations(&runs[1], s.t_disturbance)];
    Ok((DemSummary { scenario: s.name, disturbed: s.disturbed, peak }, files))
}
