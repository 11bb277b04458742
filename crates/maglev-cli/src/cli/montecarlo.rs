//! `maglev montecarlo`: a seeded Monte Carlo set over the plant (m1, R), the loop delay and
//! the guideway's irregularity (crate::analysis::montecarlo), one task per sample on the
//! chosen engine (crate::batch): montecarlo.csv and the distribution of the figures.

use super::{plant_and_controller, Build, OutDir};
use crate::batch::{self, kinds::montecarlo::MonteCarlo, EngineArgs};

#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(flatten)]
    pub out: OutDir,
    #[command(flatten)]
    pub build: Build,
    /// Samples of the set
    #[arg(long, default_value = "200")]
    pub samples: usize,
    /// Seed of the set (sample k has seed SEED * 1000000 + k)
    #[arg(long, default_value = "1")]
    pub seed: u64,
    #[command(flatten)]
    pub engine: EngineArgs,
}

pub fn run(a: Args) -> anyhow::Result<()> {
    if a.samples == 0 {
        anyhow::bail!("montecarlo: --samples must be at least 1");
    }
    let (plant, ctrl) = plant_and_controller(&a.build)?;
    let kind = MonteCarlo { plant_fmu: plant, controller_fmu: ctrl, out: a.out.out.clone(), samples: a.samples, seed: a.seed };
    let tasks = kind.tasks();
    batch::execute(kind, tasks, &a.engine, true)
}
