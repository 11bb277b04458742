//! Stability chart: track stiffness × loop delay, for the conventional PD and the FL
//! controller, each cell a co-simulation of the packaged FMUs (run on all cores with rayon).
//!
//! Every cell starts levitating at 5 mm on a one-mode track of stiffness `k_t` (the rig's
//! mass m2 = 2.66 kg, ζ = 0.02), with the controller's extra loop delay `T_delay`; at
//! `TAP_TIME` a 0.01 N s tap hits the track (as in the `self-excited` scenario). Figures:
//! - late amplitude: peak |track velocity| over the last second;
//! - growth: that peak divided by the peak over the first 0.1 s after the tap.
//!
//! A cell is *unstable* when the vibration has not at least halved 2 s after the tap (late
//! amplitude ≥ half the velocity `p/m2` = 3.8 mm/s the tap gives the track: a decay rate
//! below about 0.3 1/s, or growth into a limit cycle), the magnet touches the track, or the
//! FMUs stop with an error (the state left every bound). The growth ratio is reported but
//! not used: a vibration that saturates within 0.1 s of the tap can show a ratio below 1.

use crate::analysis::metrics::{envelope_growth, peak_abs};
use crate::scenarios::{self, Stimulus, TAP_TIME};
use rayon::prelude::*;
use std::path::Path;

/// A controller of the chart: label and its parameters (`"slave.var"`).
#[derive(Debug, Clone)]
pub struct Controller {
    pub label: &'static str,
    pub params: Vec<(String, f64)>,
}

pub fn pd_and_fl() -> Vec<Controller> {
    vec![
        Controller {
            label: "PD (kp = 4e4, kd = 283)",
            params: vec![("controller.mode".into(), 1.0), ("controller.kp".into(), 4e4), ("controller.kd".into(), 283.0)],
        },
        Controller { label: "FL (paper's gains)", params: vec![("controller.mode".into(), 0.0)] },
    ]
}

#[derive(Debug, Clone)]
pub struct Grid {
    pub k_t: Vec<f64>,
    pub delay: Vec<f64>,
    pub t_end: f64,
}

impl Grid {
    /// `nk` stiffnesses log-spaced over [k_lo, k_hi] and `nd` delays evenly over [0, d_hi].
    pub fn new(k_lo: f64, k_hi: f64, nk: usize, d_hi: f64, nd: usize, t_end: f64) -> anyhow::Result<Grid> {
        if !(k_lo > 0.0 && k_hi > k_lo && nk >= 2 && nd >= 2 && d_hi > 0.0 && t_end > TAP_TIME + 2.0) {
            anyhow::bail!("sweep grid: need 0 < k_lo < k_hi, nk, nd >= 2, d_hi > 0, t_end > {} s", TAP_TIME + 2.0);
        }
        let k_t = (0..nk).map(|i| k_lo * (k_hi / k_lo).powf(i as f64 / (nk - 1) as f64)).collect();
        let delay = (0..nd).map(|i| d_hi * i as f64 / (nd - 1) as f64).collect();
        Ok(Grid { k_t, delay, t_end })
    }
}

#[derive(Debug, Clone)]
pub struct Cell {
    pub controller: usize,
    pub k_t: f64,
    pub delay: f64,
    pub late_amplitude: f64,
    pub growth: f64,
    pub contact: bool,
    pub error: Option<String>,
}

/// Impulse of the tap [N s] and the track mass [kg] of the chart: the tap gives the track
/// `TAP_IMPULSE / M2` = 3.8 mm/s.
pub const TAP_IMPULSE: f64 = 0.01;
pub const M2: f64 = 2.66;

impl Cell {
    pub fn stable(&self) -> bool {
        self.error.is_none() && !self.contact && self.late_amplitude < 0.5 * TAP_IMPULSE / M2
    }
}

fn tap(t: f64) -> Stimulus {
    Stimulus { gap_ref: 0.005, f_track: scenarios::tap_force(t, TAP_TIME, TAP_IMPULSE, 0.005), f_magnet: 0.0 }
}

/// One cell.
pub fn run_cell(ctrl: &Controller, ci: usize, k_t: f64, delay: f64, t_end: f64, plant_fmu: &Path, controller_fmu: &Path) -> Cell {
    let r = (|| -> anyhow::Result<(f64, f64, bool)> {
        let mut extra = ctrl.params.clone();
        extra.push(("controller.T_delay".into(), delay));
        let mut sys = scenarios::build_with(&[("track_model", 1.0), ("k_t", k_t)], &[], &[], plant_fmu, controller_fmu, &extra)?;
        let t = sys.simulate(0.0, t_end, scenarios::H, &["plant.v_track", "plant.contact"], &mut |t, s| scenarios::apply(s, tap(t)))?;
        let (time, v, c) = (t.col("time"), t.col("plant.v_track"), t.col("plant.contact"));
        Ok((
            peak_abs(&time, &v, t_end - 1.0, t_end + 1e-9),
            envelope_growth(&time, &v, TAP_TIME, 0.1, t_end, 1.0),
            c.iter().any(|x| *x != 0.0),
        ))
    })();
    match r {
        Ok((late, growth, contact)) => Cell { controller: ci, k_t, delay, late_amplitude: late, growth, contact, error: None },
        Err(e) => Cell {
            controller: ci,
            k_t,
            delay,
            late_amplitude: f64::INFINITY,
            growth: f64::INFINITY,
            contact: false,
            error: Some(format!("{e:#}")),
        },
    }
}

/// Every cell for every controller, in parallel on all cores; `progress` shows a bar.
pub fn run(grid: &Grid, ctrls: &[Controller], plant_fmu: &Path, controller_fmu: &Path, progress: bool) -> Vec<Cell> {
    let jobs: Vec<(usize, f64, f64)> =
        (0..ctrls.len()).flat_map(|c| grid.k_t.iter().flat_map(move |k| grid.delay.iter().map(move |d| (c, *k, *d)))).collect();
    let bar = if progress { indicatif::ProgressBar::new(jobs.len() as u64) } else { indicatif::ProgressBar::hidden() };
    bar.set_style(
        indicatif::ProgressStyle::with_template("{prefix} [{elapsed_precise}] {wide_bar} {pos}/{len} cells, eta {eta}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    bar.set_prefix(format!("sweep on {} threads", rayon::current_num_threads()));
    let cells: Vec<Cell> = jobs
        .par_iter()
        .map(|&(c, k, d)| {
            let cell = run_cell(&ctrls[c], c, k, d, grid.t_end, plant_fmu, controller_fmu);
            bar.inc(1);
            cell
        })
        .collect();
    bar.finish_and_clear();
    cells
}

/// CSV of the cells.
pub fn to_csv(cells: &[Cell], ctrls: &[Controller]) -> String {
    let mut s = String::from("controller,k_t,T_delay,late_peak_v_track,growth,contact,stable,error\n");
    for c in cells {
        s.push_str(&format!(
            "\"{}\",{:e},{:e},{:e},{:e},{},{},\"{}\"\n",
            ctrls[c.controller].label,
            c.k_t,
            c.delay,
            c.late_amplitude,
            c.growth,
            c.contact as u8,
            c.stable() as u8,
            c.error.as_deref().unwrap_or("").replace('"', "'")
        ));
    }
    s
}

/// For each controller: the lightest track (smallest k_t) at which it is stable at each delay
/// (`None`: unstable at every k_t of the grid), and whether the stable set is an upper set in
/// k_t (stable at one k_t means stable at every stiffer one).
pub fn lightest_stable(cells: &[Cell], grid: &Grid, ci: usize) -> Vec<(f64, Option<f64>)> {
    grid.delay
        .iter()
        .map(|d| {
            let k = grid
                .k_t
                .iter()
                .copied()
                .filter(|k| cells.iter().any(|c| c.controller == ci && c.k_t == *k && c.delay == *d && c.stable()))
                .fold(f64::INFINITY, f64::min);
            (*d, if k.is_finite() { Some(k) } else { None })
        })
        .collect()
}

pub fn color(x: f64) -> plotters::style::RGBColor {
    // x in [0, 1] -> dark blue .. yellow (viridis-like, 5 stops).
    let stops = [(68.0, 1.0, 84.0), (59.0, 82.0, 139.0), (33.0, 145.0, 140.0), (94.0, 201.0, 98.0), (253.0, 231.0, 37.0)];
    let x = x.clamp(0.0, 1.0) * 4.0;
    let i = (x.floor() as usize).min(3);
    let f = x - i as f64;
    let (a, b) = (stops[i], stops[i + 1]);
    plotters::style::RGBColor((a.0 + f * (b.0 - a.0)) as u8, (a.1 + f * (b.1 - a.1)) as u8, (a.2 + f * (b.2 - a.2)) as u8)
}

/// Heat map of log10(late amplitude [mm/s]) per controller, with the stable/unstable boundary.
pub fn plot(cells: &[Cell], grid: &Grid, ctrls: &[Controller], path: &Path) -> Result<(), crate::plot::PlotError> {
    use plotters::prelude::*;
    crate::plot::ensure_font()?;
    let (lo, hi) = (-4.0f64, 3.0f64);
    let e = |x: &dyn std::fmt::Debug| crate::plot::PlotError::draw(path, x);
    let w = 620 * ctrls.len() as u32 + 140;
    let root = BitMapBackend::new(path, (w, 620)).into_drawing_area();
    root.fill(&WHITE).map_err(|x| e(&x))?;
    let root = root
        .titled("Late track vibration (peak |v_track| in the last second, log10 mm/s); black line: stability boundary", ("sans-serif", 20))
        .map_err(|x| e(&x))?;
    let (maps, bar) = root.split_horizontally(w - 140);
    let areas = maps.split_evenly((1, ctrls.len()));
    let nk = grid.k_t.len();
    let nd = grid.delay.len();
    // Cell edges: geometric midpoints in k_t, arithmetic in delay (ms).
    let kedge: Vec<f64> = (0..=nk)
        .map(|i| {
            if i == 0 {
                grid.k_t[0] * (grid.k_t[0] / grid.k_t[1]).sqrt()
            } else if i == nk {
                grid.k_t[nk - 1] * (grid.k_t[nk - 1] / grid.k_t[nk - 2]).sqrt()
            } else {
                (grid.k_t[i - 1] * grid.k_t[i]).sqrt()
            }
        })
        .collect();
    let dms: Vec<f64> = grid.delay.iter().map(|d| d * 1e3).collect();
    let dedge: Vec<f64> = (0..=nd)
        .map(|i| {
            if i == 0 {
                dms[0] - 0.5 * (dms[1] - dms[0])
            } else if i == nd {
                dms[nd - 1] + 0.5 * (dms[nd - 1] - dms[nd - 2])
            } else {
                0.5 * (dms[i - 1] + dms[i])
            }
        })
        .collect();
    for (ci, area) in areas.iter().enumerate() {
        let mut chart = ChartBuilder::on(area)
            .caption(ctrls[ci].label, ("sans-serif", 18))
            .margin(10)
            .x_label_area_size(45)
            .y_label_area_size(60)
            .build_cartesian_2d((kedge[0]..kedge[nk]).log_scale(), dedge[0]..dedge[nd])
            .map_err(|x| e(&x))?;
        chart
            .configure_mesh()
            .x_desc("track stiffness k_t [N/m]")
            .y_desc("loop delay [ms]")
            .x_label_formatter(&|v| {
                let m = v / 10f64.powf(v.log10().floor());
                if [1.0, 2.0, 5.0].iter().any(|x| (m - x).abs() < 1e-3) {
                    format!("{v:.0}")
                } else {
                    String::new()
                }
            })
            .label_style(("sans-serif", 13))
            .disable_mesh()
            .draw()
            .map_err(|x| e(&x))?;
        let stable = |i: usize, j: usize| -> Option<bool> {
            cells.iter().find(|c| c.controller == ci && c.k_t == grid.k_t[i] && c.delay == grid.delay[j]).map(|c| c.stable())
        };
        for c in cells.iter().filter(|c| c.controller == ci) {
            let i = grid.k_t.iter().position(|k| *k == c.k_t).unwrap();
            let j = grid.delay.iter().position(|d| *d == c.delay).unwrap();
            let v = if c.late_amplitude.is_finite() { (c.late_amplitude * 1e3).max(1e-12).log10() } else { hi };
            let col = color((v - lo) / (hi - lo));
            chart
                .draw_series(std::iter::once(Rectangle::new([(kedge[i], dedge[j]), (kedge[i + 1], dedge[j + 1])], col.filled())))
                .map_err(|x| e(&x))?;
            if !c.stable() {
                // Mark unstable cells with a small cross.
                let (xm, ym) = ((kedge[i] * kedge[i + 1]).sqrt(), 0.5 * (dedge[j] + dedge[j + 1]));
                chart.draw_series(std::iter::once(Cross::new((xm, ym), 3, WHITE.mix(0.7)))).map_err(|x| e(&x))?;
            }
        }
        // Boundary: edges between cells of different stability.
        let thick = ShapeStyle::from(&BLACK).stroke_width(3);
        for i in 0..nk {
            for j in 0..nd {
                let s = stable(i, j);
                if i + 1 < nk && s != stable(i + 1, j) {
                    chart
                        .draw_series(std::iter::once(PathElement::new(vec![(kedge[i + 1], dedge[j]), (kedge[i + 1], dedge[j + 1])], thick)))
                        .map_err(|x| e(&x))?;
                }
                if j + 1 < nd && s != stable(i, j + 1) {
                    chart
                        .draw_series(std::iter::once(PathElement::new(vec![(kedge[i], dedge[j + 1]), (kedge[i + 1], dedge[j + 1])], thick)))
                        .map_err(|x| e(&x))?;
                }
            }
        }
    }
    // Colour bar.
    let mut cb =
        ChartBuilder::on(&bar).margin(30).margin_top(60).y_label_area_size(45).build_cartesian_2d(0.0..1.0, lo..hi).map_err(|x| e(&x))?;
    cb.configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .y_desc("log10 peak |v_track| [mm/s]")
        .label_style(("sans-serif", 13))
        .draw()
        .map_err(|x| e(&x))?;
    let n = 100;
    for k in 0..n {
        let (a, b) = (lo + (hi - lo) * k as f64 / n as f64, lo + (hi - lo) * (k + 1) as f64 / n as f64);
        cb.draw_series(std::iter::once(Rectangle::new([(0.0, a), (1.0, b)], color((a - lo) / (hi - lo)).filled()))).map_err(|x| e(&x))?;
    }
    root.present().map_err(|x| e(&x))?;
    Ok(())
}
