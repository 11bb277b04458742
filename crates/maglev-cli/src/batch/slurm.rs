//! The Slurm engine: a job array over the chunks of a plan.
//!
//! `job.sh` (beside plan.jsonl) is an ordinary sbatch script: `#SBATCH --array=0-(E-1)` and
//! the options given (`--partition`, `--time`, `--cpus-per-task`, any `--sbatch-arg`), the
//! working directory of the plan, one log per element in `logs/`, and the line
//! `maglev task PLAN --chunk "$SLURM_ARRAY_TASK_ID"`. It is submitted with `sbatch
//! --parsable`; the submissions are kept in `jobs.json`. Following a job means looking, every
//! few seconds, at `squeue` (is any element still pending or running?) and at the result
//! files (the progress bar counts finished tasks). When the job has left the queue, the
//! elements whose tasks do not all have a result have failed; they are resubmitted once
//! (`sbatch --array=<those>`), since a task that has its result is not run again. `sacct` is
//! asked for the elements' final states only to say more in the report, and only where the
//! cluster keeps accounting (a single-node set-up need not).

use super::plan::{write_atomic, Plan};
use anyhow::{bail, Context};
use serde::{Deserialize, Serialize};
use std::path::PathBuf;
use std::process::Command;
use std::time::Duration;

/// The options of the job script.
#[derive(Debug, Clone)]
pub struct Options {
    pub partition: Option<String>,
    pub time: Option<String>,
    pub cpus_per_task: usize,
    /// Further sbatch options, one `#SBATCH` line each.
    pub extra: Vec<String>,
    /// Between two looks at the queue.
    pub poll: Duration,
}

impl Default for Options {
    fn default() -> Options {
        Options { partition: None, time: None, cpus_per_task: 1, extra: Vec::new(), poll: Duration::from_secs(3) }
    }
}

/// A word for the shell, single-quoted.
fn quote(s: &str) -> String {
    format!("'{}'", s.replace('\'', r"'\''"))
}

/// The job script's path.
pub fn script_path(plan: &Plan) -> PathBuf {
    plan.dir().join("job.sh")
}

/// Write `job.sh` for the plan; returns its path.
pub fn write_script(plan: &Plan, o: &Options) -> anyhow::Result<PathBuf> {
    let exe = std::env::current_exe().context("the path of this maglev executable")?;
    let dir = plan.dir();
    let mut s = String::from("#!/bin/bash\n");
    s.push_str(&format!(
        "# maglev batch '{}': {} tasks in {} chunk(s) of {}, one chunk per array element (plan: {}).\n\
         # Submitted by `maglev ... --engine slurm`; by hand: sbatch {}, then maglev gather {}\n",
        plan.header.name,
        plan.header.tasks,
        plan.chunks(),
        plan.header.chunk,
        plan.path.display(),
        script_path(plan).display(),
        plan.path.display()
    ));
    s.push_str(&format!("#SBATCH --job-name=maglev-{}\n", plan.header.name));
    s.push_str(&format!("#SBATCH --array=0-{}\n", plan.chunks() - 1));
    s.push_str(&format!("#SBATCH --output={}\n", dir.join("logs").join("%A_%a.out").display()));
    s.push_str(&format!("#SBATCH --chdir={}\n", plan.header.cwd.display()));
    s.push_str(&format!("#SBATCH --cpus-per-task={}\n", o.cpus_per_task));
    s.push_str("#SBATCH --ntasks=1\n");
    if let Some(p) = &o.partition {
        s.push_str(&format!("#SBATCH --partition={p}\n"));
    }
    if let Some(t) = &o.time {
        s.push_str(&format!("#SBATCH --time={t}\n"));
    }
    for x in &o.extra {
        s.push_str(&format!("#SBATCH {x}\n"));
    }
    s.push_str("set -euo pipefail\n");
    s.push_str(&format!(
        "exec {} task {} --chunk \"$SLURM_ARRAY_TASK_ID\"\n",
        quote(&exe.to_string_lossy()),
        quote(&plan.path.to_string_lossy())
    ));
    let path = script_path(plan);
    write_atomic(&path, &s)?;
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        let _ = std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o755));
    }
    Ok(path)
}

/// One submission of the plan's job script.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Submission {
    pub job: String,
    /// The array elements submitted (`0-5`, or `2,4` for a resubmission).
    pub array: String,
    pub resubmission: bool,
}

/// jobs.json: the submissions of a plan, in order.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct Jobs {
    pub list: Vec<Submission>,
}

impl Jobs {
    fn path(plan: &Plan) -> PathBuf {
        plan.dir().join("jobs.json")
    }

    pub fn read(plan: &Plan) -> anyhow::Result<Jobs> {
        match std::fs::read_to_string(Jobs::path(plan)) {
            Ok(t) => serde_json::from_str(&t).with_context(|| format!("{}: not a list of submissions", Jobs::path(plan).display())),
            Err(_) => Ok(Jobs::default()),
        }
    }

    fn write(&self, plan: &Plan) -> anyhow::Result<()> {
        write_atomic(&Jobs::path(plan), &(serde_json::to_string_pretty(self)? + "\n"))
    }

    /// Why chunk `c` may have left no result, from the submissions (and sacct, where the
    /// cluster keeps accounting).
    pub fn element_note(&self, plan: &Plan, c: usize) -> String {
        let Some(last) = self.list.iter().rev().find(|s| elements(&s.array).contains(&c)) else {
            return format!("chunk {c} has not run (no job ran it: `maglev task {} --chunk {c}`)", plan.path.display());
        };
        let log = plan.dir().join("logs").join(format!("{}_{c}.out", last.job));
        let state = sacct_state(&last.job, c).map(|s| format!(", Slurm state {s}")).unwrap_or_default();
        format!("array element {c} of job {}{state} left no result: see {}", last.job, log.display())
    }
}

/// The element numbers of an `--array` value (`0-5`, `1,3`, `0-3,7`).
pub fn elements(array: &str) -> Vec<usize> {
    let mut v = Vec::new();
    for part in array.split(',') {
        match part.split_once('-') {
            Some((a, b)) => {
                if let (Ok(a), Ok(b)) = (a.trim().parse::<usize>(), b.trim().parse::<usize>()) {
                    v.extend(a..=b);
                }
            }
            None => v.extend(part.trim().parse::<usize>().ok()),
        }
    }
    v
}

/// `1,2,3,5` as `1-3,5`.
pub fn array_spec(elements: &[usize]) -> String {
    let mut parts = Vec::new();
    let mut i = 0;
    while i < elements.len() {
        let mut j = i;
        while j + 1 < elements.len() && elements[j + 1] == elements[j] + 1 {
            j += 1;
        }
        parts.push(if j > i { format!("{}-{}", elements[i], elements[j]) } else { elements[i].to_string() });
        i = j + 1;
    }
    parts.join(",")
}

fn run(cmd: &mut Command) -> anyhow::Result<std::process::Output> {
    let name = format!("{cmd:?}");
    cmd.output().with_context(|| format!("running {name} (is Slurm installed and SLURM_CONF set?)"))
}

/// Submit the plan's job script: every element, or only `elements`. Returns the job id.
pub fn submit(plan: &Plan, only: Option<&[usize]>) -> anyhow::Result<String> {
    let script = script_path(plan);
    let mut cmd = Command::new("sbatch");
    cmd.arg("--parsable");
    let array = match only {
        Some(e) => {
            let a = array_spec(e);
            cmd.arg(format!("--array={a}"));
            a
        }
        None => format!("0-{}", plan.chunks() - 1),
    };
    cmd.arg(&script);
    let out = run(&mut cmd)?;
    if !out.status.success() {
        bail!("sbatch {} failed: {}", script.display(), String::from_utf8_lossy(&out.stderr).trim());
    }
    let text = String::from_utf8_lossy(&out.stdout);
    let job = text.trim().split(';').next().unwrap_or("").to_string();
    if job.is_empty() || !job.chars().all(|c| c.is_ascii_digit()) {
        bail!("sbatch {}: no job id in its answer '{}'", script.display(), text.trim());
    }
    let mut jobs = Jobs::read(plan)?;
    jobs.list.push(Submission { job: job.clone(), array, resubmission: only.is_some() });
    jobs.write(plan)?;
    Ok(job)
}

/// How many elements of `job` squeue still lists (pending or running). A job squeue no
/// longer knows has none.
pub fn queued(job: &str) -> anyhow::Result<usize> {
    let out = run(Command::new("squeue").args(["-h", "-j", job, "-o", "%i %T"]))?;
    if out.status.success() {
        return Ok(String::from_utf8_lossy(&out.stdout).lines().filter(|l| !l.trim().is_empty()).count());
    }
    let err = String::from_utf8_lossy(&out.stderr);
    if err.contains("Invalid job id") {
        return Ok(0);
    }
    bail!("squeue -j {job}: {}", err.trim())
}

/// The final state of element `c` of `job` from sacct, where the cluster keeps accounting.
pub fn sacct_state(job: &str, c: usize) -> Option<String> {
    let out = Command::new("sacct").args(["-n", "-P", "-X", "-j", &format!("{job}_{c}"), "-o", "State"]).output().ok()?;
    if !out.status.success() {
        return None;
    }
    String::from_utf8_lossy(&out.stdout).lines().map(str::trim).find(|l| !l.is_empty()).map(str::to_string)
}

/// Wait until `job` has left the queue, with a progress bar over the plan's finished tasks.
pub fn follow(plan: &Plan, job: &str, o: &Options, progress: bool) -> anyhow::Result<()> {
    let bar = super::local::bar(plan.header.tasks, progress, format!("{} on Slurm, job {job}", plan.header.name), "tasks finished");
    let mut errors = 0;
    loop {
        bar.set_position(plan.finished() as u64);
        match queued(job) {
            Ok(0) => break,
            Ok(_) => errors = 0,
            Err(e) => {
                errors += 1;
                if errors >= 10 {
                    bar.abandon();
                    return Err(e.context(format!(
                        "following job {job}: squeue failed 10 times in a row (gather later: maglev gather {})",
                        plan.path.display()
                    )));
                }
            }
        }
        std::thread::sleep(o.poll);
    }
    bar.set_position(plan.finished() as u64);
    bar.finish_and_clear();
    Ok(())
}

/// The chunks that do not have a result for every task.
pub fn incomplete(plan: &Plan) -> Vec<usize> {
    (0..plan.chunks()).filter(|&c| plan.chunk_range(c).map(|r| r.clone().any(|k| !plan.is_done(k))).unwrap_or(true)).collect()
}

/// Follow the plan's last submission; if elements failed and none was resubmitted yet,
/// resubmit them once and follow that too.
pub fn follow_and_resubmit(plan: &Plan, o: &Options, progress: bool) -> anyhow::Result<()> {
    let jobs = Jobs::read(plan)?;
    let Some(last) = jobs.list.last().cloned() else { return Ok(()) };
    if Command::new("squeue").arg("--version").output().is_err() {
        eprintln!("squeue is not available here: gathering the results there are (job {} is not followed)", last.job);
        return Ok(());
    }
    follow(plan, &last.job, o, progress)?;
    if last.resubmission {
        return Ok(());
    }
    let failed = incomplete(plan);
    if failed.is_empty() {
        return Ok(());
    }
    let job = submit(plan, Some(&failed))?;
    eprintln!(
        "{} array element(s) of job {} left tasks without a result: resubmitted once as job {job} (--array={})",
        failed.len(),
        last.job,
        array_spec(&failed)
    );
    follow(plan, &job, o, progress)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn array_specs_round_trip() {
        assert_eq!(array_spec(&[0, 1, 2, 5, 7, 8]), "0-2,5,7-8");
        assert_eq!(elements("0-2,5,7-8"), vec![0, 1, 2, 5, 7, 8]);
        assert_eq!(elements("3"), vec![3]);
        assert_eq!(quote("a'b"), r"'a'\''b'");
    }
}
