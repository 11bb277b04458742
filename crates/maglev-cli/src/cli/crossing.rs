//! `maglev crossing`: the crossing grid, speeds x controllers, one task per crossing on the
//! chosen engine (crate::batch); with the default grid it writes what `maglev simulate
//! crossing` writes.

use super::{fmus, Build, OutDir};
use crate::batch::{self, kinds::crossing::Crossing, EngineArgs};
use crate::package;

#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(flatten)]
    pub out: OutDir,
    #[command(flatten)]
    pub build: Build,
    /// Crossing speeds [m/s], comma-separated
    #[arg(long, value_delimiter = ',', default_value = "10,20,30,40", allow_negative_numbers = true)]
    pub speeds: Vec<f64>,
    /// Controllers, comma-separated: fl (feedback linearization), pd
    #[arg(long, value_delimiter = ',', default_value = "fl,pd", value_parser = ["fl", "pd"])]
    pub controllers: Vec<String>,
    #[command(flatten)]
    pub engine: EngineArgs,
}

pub fn run(a: Args) -> anyhow::Result<()> {
    if a.speeds.is_empty() || a.controllers.is_empty() {
        anyhow::bail!("crossing: give at least one speed and one controller");
    }
    fmus(&a.build, ["MaglevPlant", "LevitationController", "GuidewayBeam"])?;
    let kind =
        Crossing { fmu_dir: package::fmu_dir(), out: a.out.out.clone(), speeds: a.speeds.clone(), controllers: a.controllers.clone() };
    let tasks = kind.tasks();
    batch::execute(kind, tasks, &a.engine, true)
}
