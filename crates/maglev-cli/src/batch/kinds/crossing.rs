//! The crossing grid as a batch: one task per crossing (speed, controller), each through the
//! crossing's own public functions (`crossing::simulate`, `crossing::summarize`). A task
//! writes its trajectory `crossing-<law>-<V>ms.csv` into the output folder (atomically, as
//! `Table::write_csv` does) and returns the summary; the gather draws `crossing-<law>.png`
//! from the trajectories and prints the table `maglev simulate crossing` prints.

use crate::batch::{plan::float, Kind, Outcome};
use crate::crossing::{self, Law, Summary};
use crate::master::Table;
use anyhow::Context;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Measured seconds of one crossing point on one core (docs/batch.md).
pub const SECONDS_PER_CROSSING: f64 = 0.1;

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Crossing {
    pub fmu_dir: PathBuf,
    pub out: PathBuf,
    pub speeds: Vec<f64>,
    /// `fl`, `pd`.
    pub controllers: Vec<String>,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Task {
    /// m/s
    pub speed: f64,
    /// `fl` or `pd`.
    pub controller: String,
}

/// A crossing's summary (`crossing::Summary`) and its trajectory file.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Output {
    pub csv: PathBuf,
    #[serde(with = "float")]
    pub alpha: f64,
    #[serde(with = "float")]
    pub max_gap_error: f64,
    #[serde(with = "float")]
    pub gap_error_before: f64,
    #[serde(with = "float")]
    pub max_mid: f64,
    #[serde(with = "float")]
    pub amplification: f64,
    pub touched: bool,
}

impl Crossing {
    /// Controllers outer, speeds inner: the order of `crossing::run_all`.
    pub fn tasks(&self) -> Vec<Task> {
        self.controllers.iter().flat_map(|c| self.speeds.iter().map(move |&v| Task { speed: v, controller: c.clone() })).collect()
    }

    fn csv(&self, law: Law, v: f64) -> PathBuf {
        self.out.join(format!("crossing-{}-{}ms.csv", law.short(), v))
    }
}

/// A trajectory CSV back into a table (the numbers are read back to the f64 written).
pub fn read_table(path: &Path) -> anyhow::Result<Table> {
    let mut r = csv::Reader::from_path(path).with_context(|| format!("reading {}", path.display()))?;
    let names: Vec<String> = r.headers().with_context(|| format!("{}: header", path.display()))?.iter().map(str::to_string).collect();
    let mut t = Table::new(names);
    let mut row = Vec::new();
    for (n, rec) in r.records().enumerate() {
        let rec = rec.with_context(|| format!("{}: row {}", path.display(), n + 2))?;
        row.clear();
        for x in rec.iter() {
            row.push(x.trim().parse::<f64>().with_context(|| format!("{}: row {}: '{x}' is not a number", path.display(), n + 2))?);
        }
        if row.len() != t.names.len() {
            anyhow::bail!("{}: row {} has {} values for {} columns", path.display(), n + 2, row.len(), t.names.len());
        }
        t.push(&row);
    }
    Ok(t)
}

impl Kind for Crossing {
    type Task = Task;
    type Output = Output;
    const NAME: &'static str = "crossing";
    const UNIT: &'static str = "crossings";

    fn seconds_per_task(&self) -> f64 {
        SECONDS_PER_CROSSING
    }

    fn out(&self) -> &Path {
        &self.out
    }

    fn run(&self, t: &Task) -> Result<Output, String> {
        let law = Law::parse(&t.controller)?;
        let table = crossing::simulate(t.speed, law, &self.fmu_dir).map_err(|e| format!("{e:#}"))?;
        let csv = self.csv(law, t.speed);
        table.write_csv(&csv).map_err(|e| e.to_string())?;
        let s = crossing::summarize(&table, t.speed, law);
        Ok(Output {
            csv,
            alpha: s.alpha,
            max_gap_error: s.max_gap_error,
            gap_error_before: s.gap_error_before,
            max_mid: s.max_mid,
            amplification: s.amplification,
            touched: s.touched,
        })
    }

    fn describe(t: &Task) -> String {
        format!("speed = {} m/s, controller {}", t.speed, t.controller)
    }

    fn gather(&self, outcomes: &[(Task, Outcome<Output>)]) -> anyhow::Result<Vec<PathBuf>> {
        let mut summaries = Vec::new();
        let mut files = Vec::new();
        for c in &self.controllers {
            let law = Law::parse(c).map_err(anyhow::Error::msg)?;
            let mut runs = Vec::new();
            for (t, o) in outcomes.iter().filter(|(t, _)| &t.controller == c) {
                let Outcome::Done(o) = o else { continue };
                runs.push((t.speed, read_table(&o.csv)?));
                files.push(o.csv.clone());
                summaries.push(Summary {
                    speed: t.speed,
                    law,
                    alpha: o.alpha,
                    max_gap_error: o.max_gap_error,
                    gap_error_before: o.gap_error_before,
                    max_mid: o.max_mid,
                    amplification: o.amplification,
                    touched: o.touched,
                });
            }
            if runs.is_empty() {
                continue;
            }
            let png = self.out.join(format!("crossing-{}.png", law.short()));
            crossing::plot(&runs, law, &png).with_context(|| format!("plotting {}", png.display()))?;
            files.push(png);
        }
        crate::cli::simulate::print_crossing(&summaries, &files);
        Ok(files)
    }
}
