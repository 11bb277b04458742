//! `maglev task PLAN`: run task K, or chunk C, of a plan (what one Slurm array element does).

use crate::batch::{run, Plan};
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// The plan: plan.jsonl (or its folder) written by a batch command with --engine slurm or plan
    #[arg(value_name = "PLAN")]
    pub plan: PathBuf,
    /// Run this task only (numbered from 0 in the plan)
    #[arg(long, value_name = "K", conflicts_with = "chunk")]
    pub task: Option<usize>,
    /// Run this chunk of tasks (default: $SLURM_ARRAY_TASK_ID)
    #[arg(long, value_name = "C")]
    pub chunk: Option<usize>,
    /// Threads for the chunk's tasks (default: $SLURM_CPUS_PER_TASK, else every core)
    #[arg(long, value_name = "N")]
    pub threads: Option<usize>,
}

pub fn run(a: Args) -> anyhow::Result<()> {
    let plan = Plan::read(&a.plan)?;
    run::run_plan(&plan, a.task, a.chunk, a.threads)
}
