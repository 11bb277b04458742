//! The `maglev sweep` grid as a batch: one task per cell (controller, k_t, T_delay); the
//! gather writes sweep.csv and sweep.png and prints the summary, as the local run does.

use crate::analysis::sweep::{self, Cell, Grid};
use crate::batch::{plan::float, Kind, Outcome};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Measured seconds of one cell (3 s simulated) on one core (docs/batch.md).
pub const SECONDS_PER_CELL: f64 = 0.05;

/// The sweep: the grid, the FMUs and the output folder.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Sweep {
    pub plant_fmu: PathBuf,
    pub controller_fmu: PathBuf,
    pub out: PathBuf,
    pub k_min: f64,
    pub k_max: f64,
    pub nk: usize,
    pub d_max: f64,
    pub nd: usize,
    pub t_end: f64,
    /// The controllers' labels (`analysis::sweep::pd_and_fl`).
    pub controllers: Vec<String>,
}

/// One cell.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Task {
    pub controller: usize,
    pub label: String,
    pub k_t: f64,
    #[serde(rename = "T_delay")]
    pub delay: f64,
}

/// What a cell did.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Output {
    #[serde(with = "float")]
    pub late_peak_v_track: f64,
    #[serde(with = "float")]
    pub growth: f64,
    pub contact: bool,
    pub error: Option<String>,
}

impl Sweep {
    pub fn grid(&self) -> anyhow::Result<Grid> {
        Grid::new(self.k_min, self.k_max, self.nk, self.d_max, self.nd, self.t_end)
    }

    /// The cells in the order of `analysis::sweep::run`: controller, then k_t, then delay.
    pub fn tasks(&self) -> anyhow::Result<Vec<Task>> {
        let grid = self.grid()?;
        let ctrls = sweep::pd_and_fl();
        let mut v = Vec::new();
        for (c, ctrl) in ctrls.iter().enumerate() {
            for &k_t in &grid.k_t {
                for &delay in &grid.delay {
                    v.push(Task { controller: c, label: ctrl.label.to_string(), k_t, delay });
                }
            }
        }
        Ok(v)
    }
}

impl Kind for Sweep {
    type Task = Task;
    type Output = Output;
    const NAME: &'static str = "sweep";
    const UNIT: &'static str = "cells";

    fn seconds_per_task(&self) -> f64 {
        SECONDS_PER_CELL * self.t_end / 3.0
    }

    fn out(&self) -> &Path {
        &self.out
    }

    fn run(&self, t: &Task) -> Result<Output, String> {
        let ctrls = sweep::pd_and_fl();
        let ctrl =
            ctrls.get(t.controller).ok_or_else(|| format!("controller {} does not exist (0 to {})", t.controller, ctrls.len() - 1))?;
        if !(t.k_t > 0.0 && t.k_t.is_finite()) {
            return Err(format!("k_t = {} N/m is impossible (a track stiffness is > 0)", t.k_t));
        }
        if !(t.delay >= 0.0 && t.delay.is_finite()) {
            return Err(format!("T_delay = {} s is impossible (a loop delay is >= 0)", t.delay));
        }
        let c = sweep::run_cell(ctrl, t.controller, t.k_t, t.delay, self.t_end, &self.plant_fmu, &self.controller_fmu);
        Ok(Output { late_peak_v_track: c.late_amplitude, growth: c.growth, contact: c.contact, error: c.error })
    }

    fn describe(t: &Task) -> String {
        format!("{}, k_t = {:e} N/m, T_delay = {:e} s", t.label, t.k_t, t.delay)
    }

    fn gather(&self, outcomes: &[(Task, Outcome<Output>)]) -> anyhow::Result<Vec<PathBuf>> {
        use anyhow::Context;
        let grid = self.grid()?;
        let ctrls = sweep::pd_and_fl();
        let cell = |t: &Task, o: &Output| Cell {
            controller: t.controller,
            k_t: t.k_t,
            delay: t.delay,
            late_amplitude: o.late_peak_v_track,
            growth: o.growth,
            contact: o.contact,
            error: o.error.clone(),
        };
        // Every cell has a row; a missing one says so in its error column and is left out of
        // the chart and the summary.
        let on_grid = |t: &Task| t.controller < ctrls.len() && grid.k_t.contains(&t.k_t) && grid.delay.contains(&t.delay);
        let mut rows = Vec::new();
        let mut present = Vec::new();
        for (k, (t, o)) in outcomes.iter().enumerate() {
            match o {
                Outcome::Done(o) if on_grid(t) => {
                    rows.push(cell(t, o));
                    present.push(cell(t, o));
                }
                other => {
                    let why = match other {
                        Outcome::Done(_) => "not a point of the grid".to_string(),
                        Outcome::Failed(e) => format!("failed: {e}"),
                        Outcome::Missing(e) => format!("no result: {e}"),
                    };
                    let missing = Output {
                        late_peak_v_track: f64::NAN,
                        growth: f64::NAN,
                        contact: false,
                        error: Some(format!("missing: task {k} {why}")),
                    };
                    if t.controller < ctrls.len() {
                        rows.push(cell(t, &missing));
                    }
                }
            }
        }
        let (csv, png) = (self.out.join("sweep.csv"), self.out.join("sweep.png"));
        crate::cli::write(&csv, &sweep::to_csv(&rows, &ctrls))?;
        sweep::plot(&present, &grid, &ctrls, &png).with_context(|| format!("plotting {}", png.display()))?;
        for (ci, c) in ctrls.iter().enumerate() {
            println!("{}: lightest stable track per loop delay", c.label);
            for (d, k) in sweep::lightest_stable(&present, &grid, ci) {
                match k {
                    Some(k) => println!("  T_delay = {:.2} ms: k_t >= {:.0} N/m", d * 1e3, k),
                    None => println!("  T_delay = {:.2} ms: unstable at every k_t of the grid", d * 1e3),
                }
            }
            let n = present.iter().filter(|x| x.controller == ci).count();
            let ns = present.iter().filter(|x| x.controller == ci && x.stable()).count();
            println!("  {ns} of {n} cells stable");
        }
        println!("wrote {} and {}", csv.display(), png.display());
        Ok(vec![csv, png])
    }
}
