//! `maglev gather PLAN`: follow the plan's Slurm job while it is queued (resubmitting its
//! failed elements once), then write the batch's outputs from the result files.

use crate::batch::{gather, slurm, Plan};
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// The plan: plan.jsonl (or its folder)
    #[arg(value_name = "PLAN")]
    pub plan: PathBuf,
    /// No progress bar on stderr
    #[arg(long)]
    pub quiet: bool,
    /// Seconds between two looks at squeue and the result files
    #[arg(long, value_name = "S", default_value = "3", hide = true)]
    pub poll: f64,
}

pub fn run(a: Args) -> anyhow::Result<()> {
    let plan = Plan::read(&a.plan)?;
    let opts = slurm::Options { poll: std::time::Duration::from_secs_f64(a.poll.clamp(0.1, 600.0)), ..Default::default() };
    gather::gather_plan(&plan, &opts, !a.quiet)
}
