//! Gather: the outcome of every task (from the result files of a plan, or straight from the
//! local engine) into the outputs the local run writes. A task without a result is named,
//! with its parameters and why, on stderr and in `<out>/<name>.missing.txt`; the outputs
//! keep a place for it where they have one (a row saying it is missing); the command then
//! ends with an error. Nothing but a whole result file of this plan counts as a result.

use super::plan::{Plan, ResultFile};
use super::{slurm, Kind, Outcome};
use anyhow::{bail, Context};
use std::path::PathBuf;

/// The outcome of every task of `plan` from its result files. `no_result(chunk)` says why a
/// chunk may have left none (the engine's word on its array element).
pub fn collect<K: Kind>(_kind: &K, plan: &Plan, no_result: &dyn Fn(usize) -> String) -> anyhow::Result<Vec<(K::Task, Outcome<K::Output>)>> {
    let mut out = Vec::with_capacity(plan.header.tasks);
    for k in 0..plan.header.tasks {
        let task: K::Task = plan.task(k)?;
        let read = |p: PathBuf| -> Option<Result<ResultFile<K::Output>, String>> {
            let text = std::fs::read_to_string(&p).ok()?;
            Some(serde_json::from_str(&text).map_err(|e| format!("{}: {e}", p.display())))
        };
        let outcome = match read(plan.result_path(k)) {
            Some(Ok(r)) if r.plan == plan.header.id && r.task == k && r.result.is_some() => Outcome::Done(r.result.unwrap()),
            Some(Ok(r)) if r.plan != plan.header.id => Outcome::Missing(format!("its result file is of another plan ({})", r.plan)),
            Some(Ok(_)) => Outcome::Missing("its result file holds no result".into()),
            Some(Err(e)) => Outcome::Missing(format!("unreadable result file {e}")),
            None => match read(plan.failure_path(k)) {
                Some(Ok(r)) if r.plan == plan.header.id => Outcome::Failed(r.error.unwrap_or_else(|| "failed".into())),
                _ => Outcome::Missing(no_result(plan.chunk_of(k))),
            },
        };
        out.push((task, outcome));
    }
    Ok(out)
}

/// Write the outputs of `kind` from the outcomes; name what is missing (see the module doc).
pub fn finish<K: Kind>(kind: &K, outcomes: &[(K::Task, Outcome<K::Output>)]) -> anyhow::Result<()> {
    kind.gather(outcomes)?;
    let report = kind.out().join(format!("{}.missing.txt", K::NAME));
    let mut lines = Vec::new();
    for (k, (t, o)) in outcomes.iter().enumerate() {
        match o {
            Outcome::Done(_) => {}
            Outcome::Failed(e) => lines.push(format!("task {k} ({}): failed: {e}", K::describe(t))),
            Outcome::Missing(e) => lines.push(format!("task {k} ({}): no result: {e}", K::describe(t))),
        }
    }
    if lines.is_empty() {
        if report.exists() {
            std::fs::remove_file(&report).with_context(|| format!("removing the stale {}", report.display()))?;
        }
        return Ok(());
    }
    let n = outcomes.len();
    let text = format!(
        "{} of {n} tasks of the {} batch have no result; the outputs leave them out (or say missing where they have a row for them):\n{}\n",
        lines.len(),
        K::NAME,
        lines.join("\n")
    );
    super::plan::write_atomic(&report, &text)?;
    for l in &lines {
        eprintln!("missing: {l}");
    }
    bail!("{} of {n} tasks have no result (listed in {})", lines.len(), report.display())
}

/// `maglev gather PLAN`: follow the plan's Slurm job if it is still queued (and resubmit its
/// failed elements once, if that has not been done), then gather.
pub fn gather_plan(plan: &Plan, opts: &slurm::Options, progress: bool) -> anyhow::Result<()> {
    let jobs = slurm::Jobs::read(plan)?;
    if !jobs.list.is_empty() {
        slurm::follow_and_resubmit(plan, opts, progress)?;
    }
    let jobs = slurm::Jobs::read(plan)?;
    let note = |c: usize| jobs.element_note(plan, c);
    std::env::set_current_dir(&plan.header.cwd)
        .map_err(|e| anyhow::anyhow!("the plan's working directory {}: {e}", plan.header.cwd.display()))?;
    crate::batch_dispatch!(&plan.header.spec, k => {
        let outcomes = collect(k, plan, &note)?;
        finish(k, &outcomes)
    })
}
