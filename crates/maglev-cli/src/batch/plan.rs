//! The plan of a batch: `<out>/<name>.batch/plan.jsonl`, a file a person can read. Its first
//! line is the header (the format, the plan's id, the working directory, the number of tasks
//! and of tasks per chunk, the spec: kind, grid, FMUs, output folder); every other line is one
//! task, `{"task":k,"params":{...}}`, with the task's parameters (and seed, where it has one).
//!
//! Beside it: `tasks/` (the result of task k is `tasks/<k>.json`, or `tasks/<k>.failed.json`
//! when it failed; written to a temporary name and renamed, so a file there is whole),
//! `job.sh` (the Slurm job-array script), `jobs.json` (the submissions), `logs/`.

use super::kinds::{crossing::Crossing, diagnose::Diagnose, montecarlo::MonteCarlo, sweep::Sweep};
use anyhow::{bail, Context};
use serde::{Deserialize, Serialize};
use std::io::Write;
use std::path::{Path, PathBuf};

/// The format of plan.jsonl (the header's `maglev_plan`).
pub const FORMAT: u32 = 1;

/// Wall time one array element should carry [s].
pub const ELEMENT_SECONDS: f64 = 60.0;

/// Tasks per chunk for about [`ELEMENT_SECONDS`] of work at `seconds_per_task`.
pub fn chunk_for(seconds_per_task: f64) -> usize {
    if seconds_per_task > 0.0 {
        ((ELEMENT_SECONDS / seconds_per_task).round() as usize).max(1)
    } else {
        1
    }
}

/// The kind of batch and its settings (the header's `spec`, tagged by `kind`).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum Spec {
    Sweep(Sweep),
    Crossing(Crossing),
    MonteCarlo(MonteCarlo),
    Diagnose(Diagnose),
}

impl From<Sweep> for Spec {
    fn from(k: Sweep) -> Spec {
        Spec::Sweep(k)
    }
}
impl From<Crossing> for Spec {
    fn from(k: Crossing) -> Spec {
        Spec::Crossing(k)
    }
}
impl From<MonteCarlo> for Spec {
    fn from(k: MonteCarlo) -> Spec {
        Spec::MonteCarlo(k)
    }
}
impl From<Diagnose> for Spec {
    fn from(k: Diagnose) -> Spec {
        Spec::Diagnose(k)
    }
}

/// `dispatch!(spec, k => body)`: `body` with `k` the spec's [`super::Kind`].
#[macro_export]
#[doc(hidden)]
macro_rules! batch_dispatch {
    ($spec:expr, $k:ident => $body:expr) => {
        match $spec {
            $crate::batch::Spec::Sweep($k) => $body,
            $crate::batch::Spec::Crossing($k) => $body,
            $crate::batch::Spec::MonteCarlo($k) => $body,
            $crate::batch::Spec::Diagnose($k) => $body,
        }
    };
}
pub use batch_dispatch as dispatch;

/// The header line of plan.jsonl.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Header {
    /// Format of the file ([`FORMAT`]).
    pub maglev_plan: u32,
    /// This plan's id: result files of another plan in the same folder are not taken.
    pub id: String,
    /// The batch's name (sweep, crossing, montecarlo, diagnose).
    pub name: String,
    /// Working directory of the command that wrote the plan (relative paths in it are from here).
    pub cwd: PathBuf,
    pub tasks: usize,
    /// Tasks per chunk (one Slurm array element runs one chunk).
    pub chunk: usize,
    pub spec: Spec,
}

/// One task line.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Line<T> {
    pub task: usize,
    pub params: T,
}

/// A plan read from (or written to) its file.
#[derive(Debug, Clone)]
pub struct Plan {
    /// plan.jsonl (absolute).
    pub path: PathBuf,
    pub header: Header,
    /// The tasks' parameters, in order (task k is `tasks[k]`).
    pub tasks: Vec<serde_json::Value>,
}

/// A result file: a task's output, or its error.
#[derive(Debug, Serialize, Deserialize)]
pub struct ResultFile<O> {
    pub plan: String,
    pub task: usize,
    pub params: serde_json::Value,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub result: Option<O>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
}

fn absolute(p: &Path) -> anyhow::Result<PathBuf> {
    Ok(if p.is_absolute() { p.to_path_buf() } else { std::env::current_dir().context("the working directory")?.join(p) })
}

/// Write `text` to `path` through a temporary file in the same folder and a rename: a reader
/// sees the whole file or none.
pub fn write_atomic(path: &Path, text: &str) -> anyhow::Result<()> {
    let dir = path.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let tmp = dir.join(format!(".{name}.{}.part", std::process::id()));
    let mut f = std::fs::File::create(&tmp).with_context(|| format!("writing {}", tmp.display()))?;
    f.write_all(text.as_bytes()).and_then(|_| f.sync_all()).with_context(|| format!("writing {}", tmp.display()))?;
    drop(f);
    std::fs::rename(&tmp, path).with_context(|| format!("renaming {} to {}", tmp.display(), path.display()))
}

impl Plan {
    /// The plan folder of batch `name` writing into `out`.
    pub fn dir_for(out: &Path, name: &str) -> PathBuf {
        out.join(format!("{name}.batch"))
    }

    /// Write a new plan for `spec` and its tasks into `<out>/<name>.batch/` (an earlier plan
    /// there and its results are removed).
    pub fn write<T: Serialize>(spec: Spec, tasks: &[T], chunk: usize, out: &Path) -> anyhow::Result<Plan> {
        if tasks.is_empty() {
            bail!("the batch has no tasks");
        }
        let name = crate::batch_dispatch!(&spec, k => super::kind_name(k)).to_string();
        let dir = absolute(&Plan::dir_for(out, &name))?;
        if dir.exists() {
            std::fs::remove_dir_all(&dir).with_context(|| format!("removing the earlier plan {}", dir.display()))?;
        }
        for sub in ["tasks", "logs"] {
            std::fs::create_dir_all(dir.join(sub)).with_context(|| format!("creating {}", dir.join(sub).display()))?;
        }
        let now = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap_or_default();
        let header = Header {
            maglev_plan: FORMAT,
            id: format!("{:x}-{:x}", now.as_nanos(), std::process::id()),
            name,
            cwd: std::env::current_dir().context("the working directory")?,
            tasks: tasks.len(),
            chunk: chunk.clamp(1, tasks.len()),
            spec,
        };
        let mut text = serde_json::to_string(&header).context("the plan's header")? + "\n";
        let mut values = Vec::with_capacity(tasks.len());
        for (k, t) in tasks.iter().enumerate() {
            let v = serde_json::to_value(t).context("a task of the plan")?;
            // From the task itself: its fields in their order, as the reader expects them.
            text.push_str(&serde_json::to_string(&Line { task: k, params: t })?);
            text.push('\n');
            values.push(v);
        }
        let path = dir.join("plan.jsonl");
        write_atomic(&path, &text)?;
        Ok(Plan { path, header, tasks: values })
    }

    /// Read a plan: `PLAN` is plan.jsonl or its folder.
    pub fn read(path: &Path) -> anyhow::Result<Plan> {
        let path = absolute(path)?;
        let path = if path.is_dir() { path.join("plan.jsonl") } else { path };
        let text = std::fs::read_to_string(&path).with_context(|| format!("reading the plan {}", path.display()))?;
        let mut lines = text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty());
        let (_, first) = lines.next().with_context(|| format!("{}: empty file, not a plan", path.display()))?;
        let header: Header = serde_json::from_str(first)
            .with_context(|| format!("{}:1: not a plan header (maglev_plan, id, name, cwd, tasks, chunk, spec)", path.display()))?;
        if header.maglev_plan != FORMAT {
            bail!("{}: plan format {} (this maglev reads format {FORMAT})", path.display(), header.maglev_plan);
        }
        if header.chunk == 0 {
            bail!("{}:1: chunk is 0 (at least one task per chunk)", path.display());
        }
        let mut tasks = Vec::with_capacity(header.tasks);
        for (n, l) in lines {
            let line: Line<serde_json::Value> = serde_json::from_str(l)
                .with_context(|| format!("{}:{}: not a task line {{\"task\":k,\"params\":{{...}}}}", path.display(), n + 1))?;
            if line.task != tasks.len() {
                bail!(
                    "{}:{}: task {} where task {} was due (tasks are numbered from 0 in order)",
                    path.display(),
                    n + 1,
                    line.task,
                    tasks.len()
                );
            }
            tasks.push(line.params);
        }
        if tasks.len() != header.tasks {
            bail!("{}: the header says {} tasks, the file has {}", path.display(), header.tasks, tasks.len());
        }
        Ok(Plan { path, header, tasks })
    }

    /// The plan folder.
    pub fn dir(&self) -> &Path {
        self.path.parent().unwrap_or(Path::new("."))
    }

    pub fn chunks(&self) -> usize {
        self.header.tasks.div_ceil(self.header.chunk)
    }

    /// The tasks of chunk `c`.
    pub fn chunk_range(&self, c: usize) -> anyhow::Result<std::ops::Range<usize>> {
        if c >= self.chunks() {
            bail!(
                "chunk {c} is out of range: the plan {} has {} chunks (0 to {}) of {} tasks",
                self.path.display(),
                self.chunks(),
                self.chunks() - 1,
                self.header.chunk
            );
        }
        Ok(c * self.header.chunk..((c + 1) * self.header.chunk).min(self.header.tasks))
    }

    /// The chunk task `k` is in.
    pub fn chunk_of(&self, k: usize) -> usize {
        k / self.header.chunk
    }

    /// Task `k`'s parameters as the kind's type.
    pub fn task<T: serde::de::DeserializeOwned>(&self, k: usize) -> anyhow::Result<T> {
        let v = self.tasks.get(k).with_context(|| {
            format!(
                "task {k} is out of range: the plan {} has {} tasks (0 to {})",
                self.path.display(),
                self.tasks.len(),
                self.tasks.len().saturating_sub(1)
            )
        })?;
        serde_json::from_value(v.clone()).with_context(|| format!("{}: task {k}: parameters {v}", self.path.display()))
    }

    pub fn result_path(&self, k: usize) -> PathBuf {
        self.dir().join("tasks").join(format!("{k:06}.json"))
    }

    pub fn failure_path(&self, k: usize) -> PathBuf {
        self.dir().join("tasks").join(format!("{k:06}.failed.json"))
    }

    /// Tasks with a result file (done or failed), counted from the folder's names.
    pub fn finished(&self) -> usize {
        std::fs::read_dir(self.dir().join("tasks"))
            .map(|d| {
                d.filter_map(|e| e.ok())
                    .filter(|e| e.file_name().to_str().is_some_and(|n| !n.starts_with('.') && n.ends_with(".json")))
                    .count()
            })
            .unwrap_or(0)
    }

    /// Task `k` has a result of this plan.
    pub fn is_done(&self, k: usize) -> bool {
        std::fs::read_to_string(self.result_path(k))
            .ok()
            .and_then(|t| serde_json::from_str::<ResultFile<serde_json::Value>>(&t).ok())
            .is_some_and(|r| r.plan == self.header.id && r.task == k && r.result.is_some())
    }
}

/// Non-finite numbers in result files (JSON has none): `"inf"`, `"-inf"`, `"NaN"`; finite
/// ones as numbers (read back to the very f64 written).
pub mod float {
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    #[derive(Serialize, Deserialize)]
    #[serde(untagged)]
    enum Repr {
        Number(f64),
        Text(String),
    }

    pub fn serialize<S: Serializer>(x: &f64, s: S) -> Result<S::Ok, S::Error> {
        if x.is_finite() {
            s.serialize_f64(*x)
        } else if x.is_nan() {
            s.serialize_str("NaN")
        } else if *x > 0.0 {
            s.serialize_str("inf")
        } else {
            s.serialize_str("-inf")
        }
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
        match Repr::deserialize(d)? {
            Repr::Number(x) => Ok(x),
            Repr::Text(t) => match t.as_str() {
                "NaN" => Ok(f64::NAN),
                "inf" => Ok(f64::INFINITY),
                "-inf" => Ok(f64::NEG_INFINITY),
                _ => Err(serde::de::Error::custom(format!("'{t}' is not a number (inf, -inf, NaN or a JSON number)"))),
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Serialize, Deserialize, PartialEq, Debug)]
    struct X {
        #[serde(with = "float")]
        x: f64,
    }

    #[test]
    fn non_finite_numbers_survive_a_result_file() {
        for x in [f64::INFINITY, f64::NEG_INFINITY, 0.1 + 0.2, -3.0e-300, 7.0] {
            let back: X = serde_json::from_str(&serde_json::to_string(&X { x }).unwrap()).unwrap();
            assert_eq!(back.x.to_bits(), x.to_bits());
        }
        let back: X = serde_json::from_str(&serde_json::to_string(&X { x: f64::NAN }).unwrap()).unwrap();
        assert!(back.x.is_nan());
        assert!(serde_json::from_str::<X>(r#"{"x":"many"}"#).is_err());
    }

    #[test]
    fn chunks_carry_about_a_minute() {
        assert_eq!(chunk_for(0.03), 2000);
        assert_eq!(chunk_for(10.0), 6);
        assert_eq!(chunk_for(600.0), 1);
    }
}
