//! Stability chart for bridges (`maglev bridge-sweep`, docs/bridges.md): the girder's first-mode
//! frequency × the magnet's position along the span, for the FL design (the controller's
//! defaults, told the first mode at midspan) and the PD baseline, each cell a co-simulation of
//! the packaged FMUs (controller + plant + `GuidewayBeam`, Gauss–Seidel; run on all cores with
//! rayon, as [`super::sweep`]).
//!
//! The girder is the issue's (1 m, ρA = 2.66 kg/m) with EI scaled to the first-mode
//! frequency (eq 10), `n_modes` modes (10 by default) at a low modal damping (0.5 %); the
//! magnet levitates at 5 mm on it in equilibrium at `x0`, and at `TAP_TIME` a 0.01 N s tap
//! hits the girder at the magnet (5 ms half-sine into `F_ext`). Figures of a cell, from the
//! gap deviation `|gap − 5 mm|`:
//! - early: its peak over the 0.1 s after the tap (the direct response);
//! - middle and late: its peaks over the second before the last and over the last second.
//!
//! A cell is *unstable* when the magnet touched a stop, the FMUs stopped with an error, or
//! the deviation grows from the middle to the last second (late > middle) while still above
//! 1e-6 of the early peak: a loop whose slowest mode decays at any positive rate passes, one
//! with a mode growing at any rate fails (a lightly damped girder mode the loop leaves alone
//! decays at its own `ζω`, 0.1 1/s at 3 Hz, and passes).

use super::metrics::peak_abs;
use crate::bridge::Case;
use crate::scenarios::{self, Stimulus};
use rayon::prelude::*;
use std::path::Path;

/// Tap on the girder [N s] and its time [s].
pub const TAP_IMPULSE: f64 = 0.01;
pub const TAP_TIME: f64 = 0.2;

/// The two controllers of the chart.
pub const CONTROLLERS: &[&str] = &["FL (default controller, told the first mode at midspan)", "PD (kp = 4e4, kd = 283)"];

#[derive(Debug, Clone)]
pub struct Grid {
    /// First-mode frequencies [Hz].
    pub f1: Vec<f64>,
    /// Magnet positions as a fraction of the span.
    pub x: Vec<f64>,
    pub n_modes: u32,
    pub zeta: f64,
    pub t_end: f64,
}

impl Grid {
    /// `nf` frequencies log-spaced over [f_lo, f_hi] Hz (`f = (f_lo, f_hi, nf)`) and `nx`
    /// positions evenly over [x_lo, 0.5] of the span (`x = (x_lo, nx)`; the span is symmetric
    /// about its middle).
    pub fn new(f: (f64, f64, usize), x: (f64, usize), n_modes: u32, zeta: f64, t_end: f64) -> anyhow::Result<Grid> {
        let ((f_lo, f_hi, nf), (x_lo, nx)) = (f, x);
        if !(f_lo > 0.0 && f_hi > f_lo && nf >= 2) {
            anyhow::bail!("bridge chart: need 0 < f_min < f_max and at least 2 frequencies (got {f_lo}, {f_hi}, {nf})");
        }
        if !(x_lo > 0.0 && x_lo < 0.5 && nx >= 2) {
            anyhow::bail!("bridge chart: need 0 < x_min < 0.5 of the span and at least 2 positions (got {x_lo}, {nx})");
        }
        if !(1..=50).contains(&n_modes) {
            anyhow::bail!("bridge chart: n_modes = {n_modes} must be 1 to 50");
        }
        if !(0.0..1.0).contains(&zeta) {
            anyhow::bail!("bridge chart: zeta = {zeta} must be in [0, 1)");
        }
        if !(t_end >= TAP_TIME + 2.1) {
            anyhow::bail!("bridge chart: t_end = {t_end} s must be at least {} s (2 s after the tap)", TAP_TIME + 2.1);
        }
        let f1 = (0..nf).map(|i| f_lo * (f_hi / f_lo).powf(i as f64 / (nf - 1) as f64)).collect();
        let x = (0..nx).map(|i| x_lo + (0.5 - x_lo) * i as f64 / (nx - 1) as f64).collect();
        Ok(Grid { f1, x, n_modes, zeta, t_end })
    }
}

#[derive(Debug, Clone)]
pub struct Cell {
    pub controller: usize,
    pub f1: f64,
    /// Magnet position / span.
    pub x: f64,
    pub early: f64,
    pub middle: f64,
    pub late: f64,
    pub contact: bool,
    pub error: Option<String>,
}

impl Cell {
    pub fn stable(&self) -> bool {
        self.error.is_none() && !self.contact && !(self.late > self.middle && self.late > 1e-6 * self.early)
    }
}

fn tap(t: f64) -> Stimulus {
    Stimulus { gap_ref: 0.005, f_track: scenarios::tap_force(t, TAP_TIME, TAP_IMPULSE, 0.005), f_magnet: 0.0 }
}

/// The case of one cell: the issue's girder with first mode `f1` [Hz], magnet at `x` of the
/// span, controller `ci` of [`CONTROLLERS`].
pub fn case(ci: usize, f1: f64, x: f64, n_modes: u32, zeta: f64, t_end: f64) -> Case {
    let mut c = Case::issue(n_modes, x * crate::bridge::RIG_SPAN, zeta).with_first_mode(f1);
    c.t_end = t_end;
    if ci == 1 {
        c = c.pd();
    }
    c
}

/// One cell.
pub fn run_cell(ci: usize, f1: f64, x: f64, grid: &Grid, fmu_dir: &Path) -> Cell {
    let r = (|| -> anyhow::Result<(f64, f64, f64, bool)> {
        let c = case(ci, f1, x, grid.n_modes, grid.zeta, grid.t_end);
        let t = c.simulate(fmu_dir, &["plant.gap", "plant.contact"], tap)?;
        let (time, gap, contact) = (t.col("time"), t.col("plant.gap"), t.col("plant.contact"));
        let dev: Vec<f64> = gap.iter().map(|g| g - 0.005).collect();
        let end = grid.t_end + 1e-9;
        Ok((
            peak_abs(&time, &dev, TAP_TIME, TAP_TIME + 0.1),
            peak_abs(&time, &dev, grid.t_end - 2.0, grid.t_end - 1.0),
            peak_abs(&time, &dev, grid.t_end - 1.0, end),
            contact.iter().any(|c| *c != 0.0),
        ))
    })();
    match r {
        Ok((early, middle, late, contact)) => Cell { controller: ci, f1, x, early, middle, late, contact, error: None },
        Err(e) => Cell {
            controller: ci,
            f1,
            x,
            early: f64::NAN,
            middle: f64::NAN,
            late: f64::INFINITY,
            contact: false,
            error: Some(format!("{e:#}")),
        },
    }
}

/// Every cell for both controllers, in parallel on all cores; `progress` shows a bar.
pub fn run(grid: &Grid, fmu_dir: &Path, progress: bool) -> Vec<Cell> {
    let jobs: Vec<(usize, f64, f64)> =
        (0..CONTROLLERS.len()).flat_map(|c| grid.f1.iter().flat_map(move |f| grid.x.iter().map(move |x| (c, *f, *x)))).collect();
    let bar = if progress { indicatif::ProgressBar::new(jobs.len() as u64) } else { indicatif::ProgressBar::hidden() };
    bar.set_style(
        indicatif::ProgressStyle::with_template("{prefix} [{elapsed_precise}] {wide_bar} {pos}/{len} cells, eta {eta}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    bar.set_prefix(format!("bridge chart on {} threads", rayon::current_num_threads()));
    let cells = jobs
        .par_iter()
        .map(|&(c, f, x)| {
            let cell = run_cell(c, f, x, grid, fmu_dir);
            bar.inc(1);
            cell
        })
        .collect();
    bar.finish_and_clear();
    cells
}

/// CSV of the cells.
pub fn to_csv(cells: &[Cell], grid: &Grid) -> String {
    let mut s =
        format!("# n_modes = {}, zeta = {}, t_end = {} s, tap {TAP_IMPULSE} N s at {TAP_TIME} s\n", grid.n_modes, grid.zeta, grid.t_end);
    s.push_str("controller,f1_hz,x_over_L,early_peak_gap_dev,middle_peak_gap_dev,late_peak_gap_dev,contact,stable,error\n");
    for c in cells {
        s.push_str(&format!(
            "\"{}\",{:e},{:e},{:e},{:e},{:e},{},{},\"{}\"\n",
            CONTROLLERS[c.controller],
            c.f1,
            c.x,
            c.early,
            c.middle,
            c.late,
            c.contact as u8,
            c.stable() as u8,
            c.error.as_deref().unwrap_or("").replace('"', "'")
        ));
    }
    s
}

/// For each controller and frequency: the positions (fractions of the span) where it holds.
pub fn stable_positions(cells: &[Cell], grid: &Grid, ci: usize) -> Vec<(f64, Vec<f64>)> {
    grid.f1
        .iter()
        .map(|f| {
            (
                *f,
                grid.x
                    .iter()
                    .copied()
                    .filter(|x| cells.iter().any(|c| c.controller == ci && c.f1 == *f && c.x == *x && c.stable()))
                    .collect(),
            )
        })
        .collect()
}

/// Heat map per controller: log10 of the late gap deviation over the early one, with the
/// stability boundary; unstable cells crossed.
pub fn plot(cells: &[Cell], grid: &Grid, path: &Path) -> Result<(), crate::plot::PlotError> {
    use plotters::prelude::*;
    crate::plot::ensure_font()?;
    let (lo, hi) = (-6.0f64, 1.0f64);
    let e = |x: &dyn std::fmt::Debug| crate::plot::PlotError::draw(path, x);
    let w = 620 * CONTROLLERS.len() as u32 + 140;
    let root = BitMapBackend::new(path, (w, 620)).into_drawing_area();
    root.fill(&WHITE).map_err(|x| e(&x))?;
    let title = format!(
        "1 m girder, {} modes, zeta = {} %: log10 late / early gap deviation after a tap; black line: stability boundary",
        grid.n_modes,
        100.0 * grid.zeta
    );
    let root = root.titled(&title, ("sans-serif", 19)).map_err(|x| e(&x))?;
    let (maps, bar) = root.split_horizontally(w - 140);
    let areas = maps.split_evenly((1, CONTROLLERS.len()));
    let (nf, nx) = (grid.f1.len(), grid.x.len());
    let fedge: Vec<f64> = (0..=nf)
        .map(|i| {
            if i == 0 {
                grid.f1[0] * (grid.f1[0] / grid.f1[1]).sqrt()
            } else if i == nf {
                grid.f1[nf - 1] * (grid.f1[nf - 1] / grid.f1[nf - 2]).sqrt()
            } else {
                (grid.f1[i - 1] * grid.f1[i]).sqrt()
            }
        })
        .collect();
    let xedge: Vec<f64> = (0..=nx)
        .map(|i| {
            if i == 0 {
                grid.x[0] - 0.5 * (grid.x[1] - grid.x[0])
            } else if i == nx {
                grid.x[nx - 1] + 0.5 * (grid.x[nx - 1] - grid.x[nx - 2])
            } else {
                0.5 * (grid.x[i - 1] + grid.x[i])
            }
        })
        .collect();
    // Cells where the magnet hit a stop, or the run failed, take the top colour.
    let ratio = |c: &Cell| if c.error.is_none() && !c.contact && c.early > 0.0 { (c.late / c.early).max(1e-300).log10() } else { hi };
    for (ci, area) in areas.iter().enumerate() {
        let mut chart = ChartBuilder::on(area)
            .caption(CONTROLLERS[ci], ("sans-serif", 17))
            .margin(10)
            .x_label_area_size(45)
            .y_label_area_size(60)
            .build_cartesian_2d((fedge[0]..fedge[nf]).log_scale(), xedge[0]..xedge[nx])
            .map_err(|x| e(&x))?;
        chart
            .configure_mesh()
            .x_desc("first-mode frequency f1 [Hz]")
            .y_desc("magnet position x0 / L")
            .x_labels(12)
            .x_label_formatter(&|v| format!("{v:.0}"))
            .label_style(("sans-serif", 13))
            .disable_mesh()
            .draw()
            .map_err(|x| e(&x))?;
        let stable =
            |i: usize, j: usize| cells.iter().find(|c| c.controller == ci && c.f1 == grid.f1[i] && c.x == grid.x[j]).map(|c| c.stable());
        for c in cells.iter().filter(|c| c.controller == ci) {
            let i = grid.f1.iter().position(|f| *f == c.f1).unwrap();
            let j = grid.x.iter().position(|x| *x == c.x).unwrap();
            let col = super::sweep::color((ratio(c) - lo) / (hi - lo));
            chart
                .draw_series(std::iter::once(Rectangle::new([(fedge[i], xedge[j]), (fedge[i + 1], xedge[j + 1])], col.filled())))
                .map_err(|x| e(&x))?;
            if !c.stable() {
                let (fm, xm) = ((fedge[i] * fedge[i + 1]).sqrt(), 0.5 * (xedge[j] + xedge[j + 1]));
                chart.draw_series(std::iter::once(Cross::new((fm, xm), 4, WHITE.mix(0.8)))).map_err(|x| e(&x))?;
            }
        }
        let thick = ShapeStyle::from(&BLACK).stroke_width(3);
        for i in 0..nf {
            for j in 0..nx {
                let s = stable(i, j);
                if i + 1 < nf && s != stable(i + 1, j) {
                    chart
                        .draw_series(std::iter::once(PathElement::new(vec![(fedge[i + 1], xedge[j]), (fedge[i + 1], xedge[j + 1])], thick)))
                        .map_err(|x| e(&x))?;
                }
                if j + 1 < nx && s != stable(i, j + 1) {
                    chart
                        .draw_series(std::iter::once(PathElement::new(vec![(fedge[i], xedge[j + 1]), (fedge[i + 1], xedge[j + 1])], thick)))
                        .map_err(|x| e(&x))?;
                }
            }
        }
    }
    let mut cb =
        ChartBuilder::on(&bar).margin(30).margin_top(60).y_label_area_size(45).build_cartesian_2d(0.0..1.0, lo..hi).map_err(|x| e(&x))?;
    cb.configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .y_desc("log10 late / early |gap - 5 mm|")
        .label_style(("sans-serif", 13))
        .draw()
        .map_err(|x| e(&x))?;
    let n = 100;
    for k in 0..n {
        let (a, b) = (lo + (hi - lo) * k as f64 / n as f64, lo + (hi - lo) * (k + 1) as f64 / n as f64);
        cb.draw_series(std::iter::once(Rectangle::new([(0.0, a), (1.0, b)], super::sweep::color((a - lo) / (hi - lo)).filled())))
            .map_err(|x| e(&x))?;
    }
    root.present().map_err(|x| e(&x))?;
    Ok(())
}
