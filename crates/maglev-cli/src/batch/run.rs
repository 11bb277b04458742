//! Run tasks of a plan (`maglev task PLAN --task K | --chunk C`): each task's result, or its
//! error, is written atomically to the plan's `tasks/` folder. A task that already has a
//! result of this plan is not run again (a resubmitted element redoes only what failed).

use super::plan::{write_atomic, Plan, ResultFile};
use super::{Kind, Outcome};
use anyhow::bail;
use rayon::prelude::*;

/// Run one task, turning a panic into its failure.
pub fn run_one<K: Kind>(kind: &K, task: &K::Task) -> Outcome<K::Output> {
    match std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| kind.run(task))) {
        Ok(Ok(o)) => Outcome::Done(o),
        Ok(Err(e)) => Outcome::Failed(e),
        Err(p) => {
            let msg = p.downcast_ref::<String>().cloned().or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string())).unwrap_or_default();
            Outcome::Failed(format!("panicked: {msg}"))
        }
    }
}

/// Run the tasks `range` of the plan (in parallel on `threads`), writing each result file.
/// Returns an error naming the tasks that failed.
pub fn run_range<K: Kind>(kind: &K, plan: &Plan, range: std::ops::Range<usize>, threads: usize) -> anyhow::Result<()> {
    let todo: Vec<usize> = range.clone().filter(|&k| !plan.is_done(k)).collect();
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads.max(1)).build()?;
    let failures: Vec<String> = pool.install(|| {
        todo.par_iter()
            .filter_map(|&k| {
                let params = plan.tasks[k].clone();
                let (outcome, words) = match plan.task::<K::Task>(k) {
                    Ok(t) => (run_one(kind, &t), K::describe(&t)),
                    Err(e) => (Outcome::Failed(format!("{e:#}")), params.to_string()),
                };
                let (file, text, failed) = match outcome {
                    Outcome::Done(o) => {
                        let r = ResultFile { plan: plan.header.id.clone(), task: k, params, result: Some(o), error: None };
                        (plan.result_path(k), serde_json::to_string(&r), None)
                    }
                    Outcome::Failed(e) | Outcome::Missing(e) => {
                        let r: ResultFile<K::Output> =
                            ResultFile { plan: plan.header.id.clone(), task: k, params, result: None, error: Some(e.clone()) };
                        (plan.failure_path(k), serde_json::to_string(&r), Some(format!("task {k} ({words}): {e}")))
                    }
                };
                let written = text.map_err(anyhow::Error::from).and_then(|t| write_atomic(&file, &(t + "\n")));
                if failed.is_none() {
                    let _ = std::fs::remove_file(plan.failure_path(k));
                }
                match (written, failed) {
                    (Err(e), _) => Some(format!("task {k} ({words}): its result could not be written: {e:#}")),
                    (Ok(()), f) => f,
                }
            })
            .collect()
    });
    let n = range.len();
    eprintln!("{} of {n} tasks run ({} had a result already), {} failed", todo.len(), n - todo.len(), failures.len());
    if !failures.is_empty() {
        bail!("{} of {n} tasks failed:\n  {}", failures.len(), failures.join("\n  "));
    }
    Ok(())
}

/// Threads for a chunk: Slurm's CPUs of the element where it says, else every core.
pub fn threads() -> usize {
    std::env::var("SLURM_CPUS_PER_TASK")
        .ok()
        .and_then(|v| v.trim().parse::<usize>().ok())
        .filter(|n| *n > 0)
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
}

/// `maglev task`: task `k`, or chunk `c` (default: Slurm's `SLURM_ARRAY_TASK_ID`), on
/// `threads` (default: [`threads`]).
pub fn run_plan(plan: &Plan, task: Option<usize>, chunk: Option<usize>, threads: Option<usize>) -> anyhow::Result<()> {
    let range = match (task, chunk) {
        (Some(k), _) => {
            if k >= plan.header.tasks {
                bail!(
                    "task {k} is out of range: the plan {} has {} tasks (0 to {})",
                    plan.path.display(),
                    plan.header.tasks,
                    plan.header.tasks - 1
                );
            }
            k..k + 1
        }
        (None, Some(c)) => plan.chunk_range(c)?,
        (None, None) => match std::env::var("SLURM_ARRAY_TASK_ID") {
            Ok(v) => {
                let c: usize = v.trim().parse().map_err(|_| anyhow::anyhow!("SLURM_ARRAY_TASK_ID = '{v}' is not a chunk number"))?;
                plan.chunk_range(c)?
            }
            Err(_) => bail!("give --task K or --chunk C (or run inside a Slurm array element, which sets SLURM_ARRAY_TASK_ID)"),
        },
    };
    std::env::set_current_dir(&plan.header.cwd)
        .map_err(|e| anyhow::anyhow!("the plan's working directory {}: {e}", plan.header.cwd.display()))?;
    crate::batch_dispatch!(&plan.header.spec, k => run_range(k, plan, range, threads.unwrap_or_else(self::threads)))
}
