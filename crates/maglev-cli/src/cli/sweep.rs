//! `maglev sweep`: stability chart, track stiffness x loop delay, PD and FL.

use super::{plant_and_controller, write, Build, OutDir};
use crate::analysis::sweep;
use anyhow::Context;

#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(flatten)]
    pub out: OutDir,
    #[command(flatten)]
    pub build: Build,
    /// Track stiffnesses (log-spaced from --k-min to --k-max)
    #[arg(long, default_value = "30", allow_negative_numbers = true)]
    pub nk: usize,
    /// Loop delays (from 0 to --d-max)
    #[arg(long, default_value = "9", allow_negative_numbers = true)]
    pub nd: usize,
    /// Softest track stiffness [N/m]
    #[arg(long, default_value = "2e3", allow_negative_numbers = true)]
    pub k_min: f64,
    /// Stiffest track stiffness [N/m]
    #[arg(long, default_value = "1e5", allow_negative_numbers = true)]
    pub k_max: f64,
    /// Longest loop delay [s]
    #[arg(long, default_value = "2e-3", allow_negative_numbers = true)]
    pub d_max: f64,
    /// Simulated time per cell [s]
    #[arg(long, default_value = "3", allow_negative_numbers = true)]
    pub t_end: f64,
}

pub fn run(a: Args) -> anyhow::Result<()> {
    let grid = sweep::Grid::new(a.k_min, a.k_max, a.nk, a.d_max, a.nd, a.t_end).map_err(anyhow::Error::msg)?;
    let (plant, ctrl) = plant_and_controller(&a.build)?;
    let ctrls = sweep::pd_and_fl();
    let cells = sweep::run(&grid, &ctrls, &plant, &ctrl, true);
    let (csv, png) = (a.out.out.join("sweep.csv"), a.out.out.join("sweep.png"));
    write(&csv, &sweep::to_csv(&cells, &ctrls))?;
    sweep::plot(&cells, &grid, &ctrls, &png).map_err(anyhow::Error::msg).with_context(|| format!("plotting {}", png.display()))?;
    for (ci, c) in ctrls.iter().enumerate() {
        println!("{}: lightest stable track per loop delay", c.label);
        for (d, k) in sweep::lightest_stable(&cells, &grid, ci) {
            match k {
                Some(k) => println!("  T_delay = {:.2} ms: k_t >= {:.0} N/m", d * 1e3, k),
                None => println!("  T_delay = {:.2} ms: unstable at every k_t of the grid", d * 1e3),
            }
        }
        let n = cells.iter().filter(|x| x.controller == ci).count();
        let ns = cells.iter().filter(|x| x.controller == ci && x.stable()).count();
        println!("  {ns} of {n} cells stable");
    }
    println!("wrote {} and {}", csv.display(), png.display());
    Ok(())
}
