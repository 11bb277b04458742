//! Batches beyond one machine: a batch (the `maglev sweep` grid, the crossing grid, a Monte
//! Carlo set, a set of records to diagnose) is a **plan** of independent tasks, each task is
//! run on its own and writes its result, and a **gather** turns the results into exactly what
//! the local run writes (docs/batch.md).
//!
//! - [`plan`]: the plan file (`plan.jsonl`: a header line, then one line per task with its
//!   parameters and seed), its chunks (the tasks one Slurm array element runs), the result
//!   files (written atomically: a temporary file renamed into place).
//! - [`run`]: run task *k* or chunk *c* of a plan (`maglev task PLAN`).
//! - [`gather`]: read the result files back (`maglev gather PLAN`) and write the outputs;
//!   what is missing or failed is named with its parameters.
//! - [`local`]: the default engine, the rayon pool with a progress bar (no plan file).
//! - [`slurm`]: the job-array engine: job script, `sbatch --array`, follow with `squeue` and
//!   the result files, resubmit failed elements once, gather.
//! - [`kinds`]: what a task of each kind of batch does and how its results are gathered.
//!
//! A kind of batch is a [`Kind`]: its task parameters and outputs are serde types, `run` does
//! one task, `gather` writes the outputs from every task's [`Outcome`].

pub mod gather;
pub mod kinds;
pub mod local;
pub mod plan;
pub mod run;
pub mod slurm;

use serde::{de::DeserializeOwned, Serialize};
use std::path::{Path, PathBuf};

pub use plan::{Plan, Spec};

/// Where the tasks of a batch run.
#[derive(clap::ValueEnum, Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Engine {
    // This machine's cores (rayon), with a progress bar.
    #[default]
    Local,
    // A Slurm job array: write the job script, submit, follow, resubmit failed elements once, gather.
    Slurm,
    // Write the plan and its job script only: run the chunks yourself (`maglev task`), then `maglev gather`.
    Plan,
}

/// The engine options, shared by the commands that run a batch.
#[derive(clap::Args, Debug, Clone)]
pub struct EngineArgs {
    /// Where the tasks run: local (this machine's cores), slurm (a Slurm job array), plan (write the plan and job script only)
    #[arg(long, value_enum, value_name = "local|slurm|plan", default_value = "local", hide_possible_values = true)]
    pub engine: Engine,
    /// Tasks per Slurm array element (default: about a minute of work each)
    #[arg(long, value_name = "N")]
    pub chunk: Option<usize>,
    /// Slurm partition of the job array (sbatch --partition)
    #[arg(long, value_name = "NAME")]
    pub partition: Option<String>,
    /// Time limit of one array element (sbatch --time), e.g. 00:10:00
    #[arg(long, value_name = "TIME")]
    pub time: Option<String>,
    /// CPUs of one array element (sbatch --cpus-per-task); its tasks run on that many threads
    #[arg(long, value_name = "N", default_value = "1")]
    pub cpus_per_task: usize,
    /// Another sbatch option for the job script, passed through as it is (repeatable), e.g. --sbatch-arg=--account=rail
    #[arg(long = "sbatch-arg", value_name = "OPTION", allow_hyphen_values = true)]
    pub sbatch_args: Vec<String>,
    /// With --engine slurm: submit and return; `maglev gather PLAN` follows the job and gathers later
    #[arg(long)]
    pub no_wait: bool,
    /// Seconds between two looks at squeue and the result files
    #[arg(long, value_name = "S", default_value = "3", hide = true)]
    pub poll: f64,
}

impl EngineArgs {
    /// The Slurm options of the job script.
    pub fn slurm(&self) -> slurm::Options {
        slurm::Options {
            partition: self.partition.clone(),
            time: self.time.clone(),
            cpus_per_task: self.cpus_per_task.max(1),
            extra: self.sbatch_args.clone(),
            poll: std::time::Duration::from_secs_f64(self.poll.clamp(0.1, 600.0)),
        }
    }
}

/// What became of one task.
#[derive(Debug, Clone)]
pub enum Outcome<O> {
    /// Its result.
    Done(O),
    /// The task ran and failed: the error it reported.
    Failed(String),
    /// No result: never ran, killed, or a result file that is not this plan's.
    Missing(String),
}

impl<O> Outcome<O> {
    pub fn done(&self) -> Option<&O> {
        match self {
            Outcome::Done(o) => Some(o),
            _ => None,
        }
    }
}

/// A kind of batch: the spec (the plan's header: grid, FMUs, output folder), its tasks, what
/// one task does and how the outputs are gathered.
pub trait Kind: Serialize + DeserializeOwned + Sync {
    /// The parameters of one task (one line of the plan).
    type Task: Serialize + DeserializeOwned + Send + Sync;
    /// What one task returns (its result file).
    type Output: Serialize + DeserializeOwned + Send;
    /// Name of the batch: the plan folder is `<out>/<NAME>.batch`.
    const NAME: &'static str;
    /// What a task is, in the progress bar ("cells").
    const UNIT: &'static str;
    /// Measured seconds of one task on one core (docs/batch.md), for chunks of about a minute.
    fn seconds_per_task(&self) -> f64;
    /// The output folder.
    fn out(&self) -> &Path;
    /// One task. An error is the task's failure, reported with its parameters.
    fn run(&self, task: &Self::Task) -> Result<Self::Output, String>;
    /// The task's parameters in words, for progress and failure reports.
    fn describe(task: &Self::Task) -> String;
    /// Write the outputs from every task's outcome (in plan order; the failed and missing
    /// ones are named in the outputs where they have a place); returns the files written.
    fn gather(&self, outcomes: &[(Self::Task, Outcome<Self::Output>)]) -> anyhow::Result<Vec<PathBuf>>;
}

/// Run a batch on the chosen engine: locally (gathered at once), or as a plan (`--engine
/// plan`: written; `--engine slurm`: written, submitted, followed and gathered unless
/// `--no-wait`).
pub fn execute<K: Kind>(kind: K, tasks: Vec<K::Task>, engine: &EngineArgs, progress: bool) -> anyhow::Result<()>
where
    Spec: From<K>,
{
    match engine.engine {
        Engine::Local => {
            let outcomes = local::run(&kind, tasks, progress);
            gather::finish(&kind, &outcomes)
        }
        Engine::Plan | Engine::Slurm => {
            let chunk = engine.chunk.unwrap_or_else(|| plan::chunk_for(kind.seconds_per_task()));
            let out = kind.out().to_path_buf();
            let plan = Plan::write(Spec::from(kind), &tasks, chunk, &out)?;
            let opts = engine.slurm();
            let script = slurm::write_script(&plan, &opts)?;
            if engine.engine == Engine::Plan {
                println!(
                    "wrote {} ({} tasks in {} chunk(s) of {}) and its job script {}",
                    plan.path.display(),
                    plan.header.tasks,
                    plan.chunks(),
                    plan.header.chunk,
                    script.display()
                );
                println!("run each chunk:  maglev task {} --chunk C   (C = 0..{})", plan.path.display(), plan.chunks().saturating_sub(1));
                println!("then:            maglev gather {}", plan.path.display());
                return Ok(());
            }
            let job = slurm::submit(&plan, None)?;
            println!(
                "submitted job {job}: {} tasks of {} in {} array elements ({})",
                plan.header.tasks,
                K::NAME,
                plan.chunks(),
                script.display()
            );
            if engine.no_wait {
                println!("follow and gather later with:  maglev gather {}", plan.path.display());
                return Ok(());
            }
            gather::gather_plan(&plan, &opts, progress)
        }
    }
}

/// The name of a kind of batch (for [`plan::dispatch`]).
pub fn kind_name<K: Kind>(_: &K) -> &'static str {
    K::NAME
}
