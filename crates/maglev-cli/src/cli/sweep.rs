//! `maglev sweep`: stability chart, track stiffness x loop delay, PD and FL; one task per
//! cell on the chosen engine (crate::batch).

use super::{plant_and_controller, Build, OutDir};
use crate::analysis::sweep;
use crate::batch::{self, kinds::sweep::Sweep, EngineArgs};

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
    #[command(flatten)]
    pub engine: EngineArgs,
}

pub fn run(a: Args) -> anyhow::Result<()> {
    sweep::Grid::new(a.k_min, a.k_max, a.nk, a.d_max, a.nd, a.t_end)?;
    let (plant, ctrl) = plant_and_controller(&a.build)?;
    let kind = Sweep {
        plant_fmu: plant,
        controller_fmu: ctrl,
        out: a.out.out.clone(),
        k_min: a.k_min,
        k_max: a.k_max,
        nk: a.nk,
        d_max: a.d_max,
        nd: a.nd,
        t_end: a.t_end,
        controllers: sweep::pd_and_fl().iter().map(|c| c.label.to_string()).collect(),
    };
    let tasks = kind.tasks()?;
    batch::execute(kind, tasks, &a.engine, true)
}
