//! The paper's scenarios, run through the packaged FMUs in the built-in master.
//!
//! Each scenario names the parameters of plant and controller, a stimulus (set-point and
//! external forces over time), optional variants (runs compared in one figure) and the paper
//! figure it reproduces; `run` writes `<name>.csv` (or one per variant) and `<name>.png` and
//! returns the figures the paper quotes, each with the criterion it is held to.

use crate::master::{MasterError, System, Table};
use maglev_fmu::physics::G;
use std::path::{Path, PathBuf};

/// Communication step of every scenario (= the controller's sample period).
pub const H: f64 = 1e-4;

pub struct Scenario {
    pub name: &'static str,
    pub description: &'static str,
    pub t_end: f64,
    /// Parameters set on both FMUs where they exist (one parameter set configures both).
    pub shared: &'static [(&'static str, f64)],
    pub plant: &'static [(&'static str, f64)],
    pub controller: &'static [(&'static str, f64)],
    /// Stimulus: values of inputs at time t (set before each exchange).
    pub stimulus: fn(f64) -> Stimulus,
    /// Runs shown together, each with its own extra parameters (`"slave.var"`); empty: one run.
    /// A scenario with variants writes `<name>-<label>.csv` per variant.
    pub variants: &'static [Variant],
    /// Which paper figure it reproduces: selects the plot and the printed figures.
    pub figure: Figure,
}

/// One run of a scenario with extra parameters.
pub struct Variant {
    pub label: &'static str,
    pub params: &'static [(&'static str, f64)],
}

/// The paper figure a scenario reproduces.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Figure {
    /// Levitation from the start position to 5 mm (Fig. 15 left part, Fig. 16).
    Lift,
    /// ±1 mm square wave about 5 mm (Fig. 15).
    SquareWave,
    /// Weight dropped onto the track (Fig. 17).
    WeightDrop,
    /// Conventional PD against FL under a loop delay on a soft track (Fig. 13, the problem).
    SelfExcited,
    /// Track states estimated from a biased accelerometer (section 4.3).
    Estimator,
}

#[derive(Debug, Clone, Copy, Default)]
pub struct Stimulus {
    pub gap_ref: f64,
    pub f_track: f64,
    pub f_magnet: f64,
}

/// A weight of mass `m` [kg] dropped from `height` [m] onto the track at `t0`, staying on it:
/// a half-sine impact pulse of duration `dur` carrying the momentum `m √(2 g h)`, then the
/// weight's gravity. (The weight's mass is not added to the track's inertia.)
pub fn weight_drop_force(t: f64, t0: f64, m: f64, height: f64, dur: f64) -> f64 {
    if t < t0 {
        return 0.0;
    }
    let p = m * (2.0 * G * height).sqrt();
    let amp = p * std::f64::consts::PI / (2.0 * dur);
    let pulse = if t <= t0 + dur { amp * (std::f64::consts::PI * (t - t0) / dur).sin() } else { 0.0 };
    m * G + pulse
}

pub const DROP_TIME: f64 = 0.5;

/// A tap on the track: a half-sine force pulse of duration `dur` [s] from `t0` carrying the
/// impulse `p` [N s] (no lasting force). Starts the self-excited vibration of Fig. 13.
pub fn tap_force(t: f64, t0: f64, p: f64, dur: f64) -> f64 {
    if t < t0 || t > t0 + dur {
        return 0.0;
    }
    p * std::f64::consts::PI / (2.0 * dur) * (std::f64::consts::PI * (t - t0) / dur).sin()
}

pub const TAP_TIME: f64 = 0.2;

/// Quintic smoothstep `10 s³ − 15 s⁴ + 6 s⁵` on [0, 1] (zero slope and curvature at both
/// ends), written with + − × only so that another master computes the same bits.
pub fn smoothstep5(s: f64) -> f64 {
    let s = s.clamp(0.0, 1.0);
    s * s * s * (10.0 + s * (-15.0 + 6.0 * s))
}

/// Levitation sequence: the set-point moves from the start position 8 mm (the skids) to
/// 5 mm along a quintic smoothstep over `LIFT_RAMP` seconds, as a rig's lift sequence does.
pub const LIFT_RAMP: f64 = 0.5;

fn lift_ramp(t: f64) -> Stimulus {
    Stimulus { gap_ref: 0.008 + (0.005 - 0.008) * smoothstep5(t / LIFT_RAMP), ..Default::default() }
}

fn square_wave(t: f64) -> Stimulus {
    // ±1 mm about 5 mm, period 2 s, starting with the upper half after 0.5 s at 5 mm.
    let gap_ref = if t < 0.5 {
        0.005
    } else if ((t - 0.5) % 2.0) < 1.0 {
        0.006
    } else {
        0.004
    };
    Stimulus { gap_ref, ..Default::default() }
}

fn weight_drop(t: f64) -> Stimulus {
    Stimulus { gap_ref: 0.005, f_track: weight_drop_force(t, DROP_TIME, 0.6, 0.07, 0.005), ..Default::default() }
}

fn tap(t: f64) -> Stimulus {
    Stimulus { gap_ref: 0.005, f_track: tap_force(t, TAP_TIME, 0.01, 0.005), ..Default::default() }
}

pub const ALL: &[Scenario] = &[
    Scenario {
        name: "lift-rigid",
        description: "Rigid track: lift from rest at 8 mm to 5 mm, set-point ramp 0.5 s (FL, dynamic extension)",
        t_end: 2.0,
        shared: &[("track_model", 0.0)],
        plant: &[("gap0", 0.008), ("start_in_equilibrium", 0.0)],
        controller: &[],
        stimulus: lift_ramp,
        variants: &[],
        figure: Figure::Lift,
    },
    Scenario {
        name: "lift-elastic",
        description: "Spring rig k_t = 20000 N/m: lift from rest at 8 mm to 5 mm, set-point ramp 0.5 s (seed 000 Fig. 16)",
        t_end: 2.0,
        shared: &[("track_model", 1.0), ("k_t", 20000.0)],
        plant: &[("gap0", 0.008), ("start_in_equilibrium", 0.0)],
        controller: &[],
        stimulus: lift_ramp,
        variants: &[],
        figure: Figure::Lift,
    },
    Scenario {
        name: "square-wave",
        description: "Rigid track: +-1 mm square wave about 5 mm, period 2 s (seed 000 Fig. 15)",
        t_end: 6.5,
        shared: &[("track_model", 0.0)],
        plant: &[],
        controller: &[],
        stimulus: square_wave,
        variants: &[],
        figure: Figure::SquareWave,
    },
    Scenario {
        name: "weight-drop",
        description: "Spring rig: 0.6 kg dropped from 70 mm onto the track at t = 0.5 s, it stays (seed 000 Fig. 17)",
        t_end: 1.5,
        shared: &[("track_model", 1.0), ("k_t", 20000.0)],
        plant: &[],
        controller: &[],
        stimulus: weight_drop,
        variants: &[],
        figure: Figure::WeightDrop,
    },
    Scenario {
        name: "self-excited",
        description: "k_t = 5000 N/m, 1 ms delay, 0.01 N s tap at 0.2 s: PD (kp = 4e4, kd = 283) vs FL (seed 000 Fig. 13)",
        t_end: 4.0,
        shared: &[("track_model", 1.0), ("k_t", 5000.0)],
        plant: &[],
        controller: &[("T_delay", 0.001)],
        stimulus: tap,
        variants: &[
            Variant { label: "pd", params: &[("controller.mode", 1.0), ("controller.kp", 40000.0), ("controller.kd", 283.0)] },
            Variant { label: "fl", params: &[("controller.mode", 0.0)] },
        ],
        figure: Figure::SelfExcited,
    },
    Scenario {
        name: "estimator-bias",
        description: "Spring rig, accelerometer bias 0.05 m/s2: track states from the accelerometer (seed 000 sec. 4.3)",
        t_end: 20.0,
        shared: &[("track_model", 1.0), ("k_t", 20000.0)],
        plant: &[("accel_bias", 0.05)],
        controller: &[("track_states", 0.0)],
        stimulus: tap,
        variants: &[],
        figure: Figure::Estimator,
    },
];

pub fn find(name: &str) -> Option<&'static Scenario> {
    ALL.iter().find(|s| s.name == name)
}

/// Variables every scenario records.
pub const RECORD: &[&str] = &[
    "controller.gap_ref",
    "plant.gap",
    "plant.B",
    "controller.B_des",
    "plant.i",
    "controller.u",
    "plant.z_track",
    "plant.v_track",
    "plant.F_em",
    "plant.F_track",
    "controller.z_track_est",
    "controller.v_track_est",
    "plant.contact",
    "controller.a_bias_est",
];

/// Build the plant + controller system with the given parameters (shared ones on both FMUs
/// where they exist, then the plant's, the controller's, and `extra` as `"slave.var"`).
pub fn build_with(
    shared: &[(&str, f64)],
    plant: &[(&str, f64)],
    controller: &[(&str, f64)],
    plant_fmu: &Path,
    controller_fmu: &Path,
    extra: &[(String, f64)],
) -> Result<System, MasterError> {
    let mut sys = System::new();
    sys.add("plant", plant_fmu)?;
    sys.add("controller", controller_fmu)?;
    sys.auto_connect()?;
    for (k, v) in shared {
        for slave in ["plant", "controller"] {
            if sys.var(slave, k).is_ok() {
                sys.set_parameter(&format!("{slave}.{k}"), *v)?;
            }
        }
    }
    for (k, v) in plant {
        sys.set_parameter(&format!("plant.{k}"), *v)?;
    }
    for (k, v) in controller {
        sys.set_parameter(&format!("controller.{k}"), *v)?;
    }
    for (k, v) in extra {
        sys.set_parameter(k, *v)?;
    }
    Ok(sys)
}

/// Build the plant + controller system for a scenario (parameters set, connections made).
pub fn build_system(s: &Scenario, plant_fmu: &Path, controller_fmu: &Path, extra: &[(String, f64)]) -> Result<System, MasterError> {
    build_with(s.shared, s.plant, s.controller, plant_fmu, controller_fmu, extra)
}

/// Apply a stimulus to the system's inputs.
pub fn apply(sys: &mut System, st: Stimulus) -> Result<(), MasterError> {
    let r = sys.var("controller", "gap_ref")?;
    sys.set_real(&r, st.gap_ref)?;
    let f = sys.var("plant", "F_track")?;
    sys.set_real(&f, st.f_track)?;
    let m = sys.var("plant", "F_magnet")?;
    sys.set_real(&m, st.f_magnet)?;
    Ok(())
}

/// Run a scenario (its first variant, if it has variants, then `extra`) through the built-in
/// master; returns the recorded table.
pub fn simulate(s: &Scenario, plant_fmu: &Path, controller_fmu: &Path, extra: &[(String, f64)]) -> Result<Table, MasterError> {
    let mut all: Vec<(String, f64)> =
        s.variants.first().map(|v| v.params.iter().map(|(k, x)| (k.to_string(), *x)).collect()).unwrap_or_default();
    all.extend_from_slice(extra);
    simulate_with(s, plant_fmu, controller_fmu, &all)
}

fn simulate_with(s: &Scenario, plant_fmu: &Path, controller_fmu: &Path, extra: &[(String, f64)]) -> Result<Table, MasterError> {
    let mut sys = build_system(s, plant_fmu, controller_fmu, extra)?;
    let stim = s.stimulus;
    sys.simulate(0.0, s.t_end, H, RECORD, &mut |t, sys| apply(sys, stim(t)))
}

/// Every run of a scenario: `(label, table)`; label `""` for a scenario without variants.
pub fn simulate_all(
    s: &Scenario,
    plant_fmu: &Path,
    controller_fmu: &Path,
    extra: &[(String, f64)],
) -> Result<Vec<(String, Table)>, MasterError> {
    if s.variants.is_empty() {
        return Ok(vec![(String::new(), simulate_with(s, plant_fmu, controller_fmu, extra)?)]);
    }
    let mut out = Vec::new();
    for v in s.variants {
        let mut all: Vec<(String, f64)> = v.params.iter().map(|(k, x)| (k.to_string(), *x)).collect();
        all.extend_from_slice(extra);
        out.push((v.label.to_string(), simulate_with(s, plant_fmu, controller_fmu, &all)?));
    }
    Ok(out)
}

/// One printed figure: a name, a value with its unit, and the criterion it is held to.
#[derive(Debug, Clone)]
pub struct Metric {
    pub name: String,
    pub value: f64,
    pub unit: &'static str,
    /// (criterion text, met?)
    pub check: Option<(String, bool)>,
}

impl Metric {
    fn new(name: impl Into<String>, value: f64, unit: &'static str) -> Metric {
        Metric { name: name.into(), value, unit, check: None }
    }
    fn below(mut self, limit: f64, text: &str) -> Metric {
        self.check = Some((format!("< {text}"), self.value < limit));
        self
    }
}

/// The figures of a scenario's runs (the numbers the paper quotes, with the criteria).
pub fn figures(s: &Scenario, runs: &[(String, Table)]) -> Vec<Metric> {
    use crate::analysis::metrics::*;
    let mut m = Vec::new();
    let t = &runs[0].1;
    let time = t.col("time");
    let gap = t.col("plant.gap");
    let vt = t.col("plant.v_track");
    let end = s.t_end + 1e-9;
    match s.figure {
        Figure::Lift => {
            let g0 = gap[0];
            let os = overshoot(&time, &gap, 0.0, end, g0, 0.005);
            m.push(Metric::new("overshoot past 5 mm", 100.0 * os, "% of step").below(2.0, "2 %"));
            m.push(Metric::new("max |gap - 5 mm| after 1 s", 1e6 * max_deviation(&time, &gap, 1.0, end, 0.005), "um").below(10.0, "10 um"));
            let ts = settling_time(&time, &gap, 0.0, end, 0.005, 0.02 * (g0 - 0.005).abs()).unwrap_or(f64::NAN);
            m.push(Metric::new("settled within 2 % of the step at", ts, "s"));
            m.push(Metric::new("peak |track velocity|", 1e3 * peak_abs(&time, &vt, 0.0, end), "mm/s"));
            let quiet = settling_time(&time, &vt, 0.0, end, 0.0, 1e-3).unwrap_or(f64::NAN);
            m.push(Metric::new("|track velocity| < 1 mm/s from", quiet, "s").below(1.0 + 1e-9, "1 s"));
        }
        Figure::SquareWave => {
            let r = t.col("controller.gap_ref");
            let (b, bd) = (t.col("plant.B"), t.col("controller.B_des"));
            let mut worst_os: f64 = 0.0;
            let mut worst_sse: f64 = 0.0;
            let mut edge = 0.5;
            while edge + 1.0 <= s.t_end + 1e-9 {
                let k = ((edge - H / 2.0) / H).round() as usize;
                let (from, to) = (r[k.saturating_sub(1)], r[k + 1]);
                worst_os = worst_os.max(overshoot(&time, &gap, edge, edge + 1.0, from, to));
                worst_sse = worst_sse.max(max_deviation(&time, &gap, edge + 0.9, edge + 1.0 - H / 2.0, to));
                edge += 1.0;
            }
            m.push(Metric::new("largest overshoot of the 2 mm steps", 100.0 * worst_os, "% of step").below(2.0, "2 %"));
            m.push(Metric::new("largest error 0.9-1 s after a step", 1e6 * worst_sse, "um").below(10.0, "10 um"));
            let fe = time.iter().zip(b.iter().zip(&bd)).filter(|(tt, _)| **tt >= 0.5).map(|(_, (b, d))| (b - d).abs()).fold(0.0, f64::max);
            m.push(Metric::new("max |B - B_des|", 1e3 * fe, "mT"));
            m.push(Metric::new("max |B - B_des| / B", 100.0 * fe / b[0], "%"));
        }
        Figure::WeightDrop => {
            let hit = DROP_TIME;
            m.push(Metric::new("min gap", 1e3 * gap.iter().copied().fold(f64::INFINITY, f64::min), "mm"));
            let zt = t.col("plant.z_track");
            m.push(Metric::new(
                "peak track displacement change",
                1e3 * max_deviation(&time, &zt, hit, end, zt[((hit - 0.01) / H) as usize]),
                "mm",
            ));
            m.push(Metric::new("peak |track velocity|", 1e3 * peak_abs(&time, &vt, hit, end), "mm/s"));
            m.push(
                Metric::new("max |gap - 5 mm| from 0.3 s after impact", 1e3 * max_deviation(&time, &gap, hit + 0.3, end, 0.005), "mm")
                    .below(0.2, "0.2 mm"),
            );
            let back = settling_time(&time, &gap, hit, end, 0.005, 2e-4).map(|x| x - hit).unwrap_or(f64::NAN);
            m.push(Metric::new("back within 0.2 mm of 5 mm after", back, "s").below(0.3 + 1e-9, "0.3 s"));
        }
        Figure::SelfExcited => {
            let mut late = Vec::new();
            for (label, tb) in runs {
                let (tt, v) = (tb.col("time"), tb.col("plant.v_track"));
                let g = envelope_growth(&tt, &v, TAP_TIME, 0.1, s.t_end, 1.0);
                let l = peak_abs(&tt, &v, s.t_end - 1.0, end);
                m.push(Metric::new(format!("{label}: peak |v_track| last s / first 0.1 s after the tap"), g, ""));
                m.push(Metric::new(format!("{label}: peak |track velocity| in the last s"), 1e3 * l, "mm/s"));
                late.push((label.clone(), g, l));
            }
            if let (Some(pd), Some(fl)) = (late.iter().find(|x| x.0 == "pd"), late.iter().find(|x| x.0 == "fl")) {
                m.push(Metric::new("fl: envelope decays (growth)", fl.1, "").below(1.0, "1"));
                let ratio = pd.2 / fl.2;
                let grows = pd.1 > 1.0;
                let mut r = Metric::new("pd/fl peak |track velocity| in the last s", ratio, "");
                r.check = Some(("pd grows, or ratio >= 10".into(), grows || ratio >= 10.0));
                m.push(r);
            }
        }
        Figure::Estimator => {
            let (zt, ze) = (t.col("plant.z_track"), t.col("controller.z_track_est"));
            let (ve, bias) = (t.col("controller.v_track_est"), t.col("controller.a_bias_est"));
            let ez = time.iter().zip(zt.iter().zip(&ze)).map(|(_, (a, b))| (a - b).abs()).fold(0.0, f64::max);
            let ev = vt.iter().zip(&ve).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
            m.push(Metric::new("max |z_track_est - z_track| over the run", 1e3 * ez, "mm").below(0.2, "0.2 mm"));
            m.push(Metric::new("max |v_track_est - v_track|", 1e3 * ev, "mm/s"));
            m.push(Metric::new("estimated accelerometer bias at the end", bias[bias.len() - 1], "m/s2"));
            m.push(Metric::new("max |gap - 5 mm|", 1e3 * max_deviation(&time, &gap, 0.0, end, 0.005), "mm").below(1.0, "1 mm"));
            let contact = t.col("plant.contact");
            m.push(Metric::new("samples in contact", contact.iter().filter(|c| **c != 0.0).count() as f64, "").below(0.5, "1"));
            // The paper's open integration (eq 55-56) drifts as b t^2 / 2.
            m.push(Metric::new(
                "eq (55)-(56) open-integration drift b t^2/2 at the end (analytic)",
                1e3 * 0.05 * s.t_end * s.t_end / 2.0,
                "mm",
            ));
        }
    }
    m
}

/// Print figures as an aligned table.
pub fn format_figures(name: &str, m: &[Metric]) -> String {
    let mut s = format!("{name}\n");
    for x in m {
        let check = match &x.check {
            Some((c, ok)) => format!("  [{} {c}]", if *ok { "ok" } else { "FAIL" }),
            None => String::new(),
        };
        let a = x.value.abs();
        let v = if a != 0.0 && !(1e-3..1e5).contains(&a) { format!("{:.3e}", x.value) } else { format!("{:.4}", x.value) };
        s.push_str(&format!("  {:<64} {:>12} {:<10}{check}\n", x.name, v, x.unit));
    }
    s
}

/// Plot a scenario's runs like the paper's figure.
pub fn plot(s: &Scenario, runs: &[(String, Table)], path: &Path) -> Result<(), crate::plot::PlotError> {
    use crate::plot::{stacked, Panel, Series, COLORS};
    let mm = |t: &Table, c: &str| t.col(c).iter().map(|x| x * 1e3).collect::<Vec<f64>>();
    let cols: Vec<(Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>)> = runs
        .iter()
        .map(|(_, t)| {
            (
                t.col("time"),
                mm(t, "plant.gap"),
                mm(t, "controller.gap_ref"),
                t.col("plant.B"),
                t.col("controller.B_des"),
                mm(t, "plant.z_track"),
                mm(t, "plant.v_track"),
                mm(t, "controller.z_track_est"),
            )
        })
        .collect();
    fn ser<'a>(label: String, x: &'a [f64], y: &'a [f64], k: usize, dashed: bool) -> Series<'a> {
        Series { label, x, y, color: COLORS[k % COLORS.len()], dashed, points: false }
    }
    let (time, gap, r, b, bd, z, v, ze) = &cols[0];
    let panels: Vec<Panel> = match s.figure {
        Figure::SelfExcited => {
            let mut gp = Vec::new();
            let mut vp = Vec::new();
            for (k, ((label, _), c)) in runs.iter().zip(&cols).enumerate() {
                gp.push(ser(format!("gap ({label})"), &c.0, &c.1, k, false));
                vp.push(ser(format!("v_track ({label})"), &c.0, &c.6, k, false));
            }
            vec![Panel { ylabel: "gap [mm]".into(), series: gp }, Panel { ylabel: "track velocity [mm/s]".into(), series: vp }]
        }
        Figure::WeightDrop => vec![
            Panel {
                ylabel: "gap [mm]".into(),
                series: vec![ser("gap".into(), time, gap, 0, false), ser("set-point".into(), time, r, 1, true)],
            },
            Panel { ylabel: "track displacement [mm]".into(), series: vec![ser("z_track".into(), time, z, 2, false)] },
            Panel { ylabel: "track velocity [mm/s]".into(), series: vec![ser("v_track".into(), time, v, 3, false)] },
        ],
        Figure::Estimator => vec![
            Panel {
                ylabel: "gap [mm]".into(),
                series: vec![ser("gap".into(), time, gap, 0, false), ser("set-point".into(), time, r, 1, true)],
            },
            Panel {
                ylabel: "track displacement [mm]".into(),
                series: vec![ser("z_track (true)".into(), time, z, 2, false), ser("z_track_est".into(), time, ze, 1, true)],
            },
            Panel { ylabel: "track velocity [mm/s]".into(), series: vec![ser("v_track".into(), time, v, 3, false)] },
        ],
        Figure::Lift | Figure::SquareWave => vec![
            Panel {
                ylabel: "gap [mm]".into(),
                series: vec![ser("gap".into(), time, gap, 0, false), ser("set-point".into(), time, r, 1, true)],
            },
            Panel {
                ylabel: "flux density [T]".into(),
                series: vec![ser("B (actual)".into(), time, b, 0, false), ser("B desired".into(), time, bd, 1, true)],
            },
            Panel { ylabel: "track displacement [mm]".into(), series: vec![ser("z_track".into(), time, z, 2, false)] },
            Panel { ylabel: "track velocity [mm/s]".into(), series: vec![ser("v_track".into(), time, v, 3, false)] },
        ],
    };
    stacked(path, s.description, "time [s]", &panels)
}

/// Run a scenario and write `<out>/<name>.csv` (or `<name>-<label>.csv` per variant) and
/// `<out>/<name>.png`; returns the figures and the CSV paths.
pub fn run(
    s: &Scenario,
    plant_fmu: &Path,
    controller_fmu: &Path,
    out: &Path,
    extra: &[(String, f64)],
) -> anyhow::Result<(Vec<Metric>, Vec<PathBuf>)> {
    let runs = simulate_all(s, plant_fmu, controller_fmu, extra)?;
    let mut csvs = Vec::new();
    for (label, t) in &runs {
        let csv = if label.is_empty() { out.join(format!("{}.csv", s.name)) } else { out.join(format!("{}-{label}.csv", s.name)) };
        t.write_csv(&csv)?;
        csvs.push(csv);
    }
    plot(s, &runs, &out.join(format!("{}.png", s.name)))?;
    Ok((figures(s, &runs), csvs))
}
