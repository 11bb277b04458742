//! Batch diagnosis: one task per record, each through the diagnosis's public functions
//! (`record::read`, `diagnose::diagnose`, `report::write_all`), which writes the record's
//! report folder `<out>/<record>/` as `maglev diagnose` does for one record (atomically: a
//! staging folder renamed into place). The gather writes the summary table, `summary.md`
//! and `summary.csv` (record, effect, parameters with standard errors, NRMSE before and
//! after), a record that failed in its row.

use crate::batch::{plan::float, Kind, Outcome};
use crate::diagnose::{self, model::PlantParams, record, report};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Measured seconds of the diagnosis of one second of a 10 kHz record on one core
/// (docs/batch.md).
pub const SECONDS_PER_RECORD_SECOND: f64 = 1.6;

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Diagnose {
    /// rig-empirical, rig-fitted, or a params.toml.
    pub base: String,
    pub holdout: f64,
    pub out: PathBuf,
    /// The records' mean length [s], for the chunks.
    pub mean_duration: f64,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Task {
    /// The record, as the pattern found it.
    pub record: PathBuf,
    /// Its report folder's name in the output folder.
    pub name: String,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Parameter {
    pub name: String,
    #[serde(with = "float")]
    pub value: f64,
    #[serde(with = "float")]
    pub se: f64,
    pub unit: String,
}

/// The summary row of a record.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Output {
    pub effect: String,
    pub parameters: Vec<Parameter>,
    pub nrmse_channel: String,
    #[serde(with = "float")]
    pub nrmse_before: f64,
    #[serde(with = "float")]
    pub nrmse_after: f64,
    #[serde(with = "float")]
    pub nrmse_mean_before: f64,
    #[serde(with = "float")]
    pub nrmse_mean_after: f64,
    /// Other effects that explain the record as well as the first named
    /// ([`crate::diagnose::Diagnosis::alternatives`]).
    #[serde(default)]
    pub alternatives: Vec<String>,
}

/// The report folder name of a record: its file name without `.csv` / `.csv.gz`.
pub fn record_name(p: &Path) -> String {
    let n = p.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let n = n.strip_suffix(".gz").unwrap_or(&n);
    n.strip_suffix(".csv").unwrap_or(n).to_string()
}

fn params_text(p: &[Parameter]) -> String {
    p.iter()
        .map(|p| format!("{} = {:.5e} ± {:.2e} {}", p.name, p.value, p.se, p.unit).trim_end().to_string())
        .collect::<Vec<_>>()
        .join("; ")
}

impl Kind for Diagnose {
    type Task = Task;
    type Output = Output;
    const NAME: &'static str = "diagnose";
    const UNIT: &'static str = "records";

    fn seconds_per_task(&self) -> f64 {
        SECONDS_PER_RECORD_SECOND * self.mean_duration
    }

    fn out(&self) -> &Path {
        &self.out
    }

    fn run(&self, t: &Task) -> Result<Output, String> {
        let base = PlantParams::base(&self.base).map_err(|e| format!("base model '{}': {e}", self.base))?;
        let rec = record::read(&t.record).map_err(|e| e.to_string())?;
        let opts = diagnose::Options { progress: false, holdout: self.holdout, ..Default::default() };
        let diag = diagnose::diagnose(&rec, &base, &opts).map_err(|e| e.to_string())?;
        let d = diag.data(&rec);
        let dir = self.out.join(&t.name);
        report::write_all(&diag, &d, &self.base, &dir, report::FmuSource::Existing)
            .map_err(|e| format!("writing the report into {}: {e}", dir.display()))?;
        // Every effect named, in order of importance, and all their parameters.
        let parameters = diag
            .effects
            .iter()
            .flat_map(|e| e.params.iter())
            .map(|p| Parameter { name: p.name.clone(), value: p.value, se: p.se, unit: p.unit.clone() })
            .collect();
        let effect = if diag.effects.len() > 1 {
            diag.effects.iter().map(|e| e.effect).collect::<Vec<_>>().join(" + ")
        } else {
            diag.effect.clone()
        };
        Ok(Output {
            effect,
            parameters,
            nrmse_channel: diag.nrmse_channel.name().to_string(),
            nrmse_before: diag.nrmse_before,
            nrmse_after: diag.nrmse_after,
            nrmse_mean_before: diag.nrmse_mean_before,
            nrmse_mean_after: diag.nrmse_mean_after,
            alternatives: diag.alternatives().iter().map(|(c, _)| c.label()).collect(),
        })
    }

    fn describe(t: &Task) -> String {
        format!("record {}", t.record.display())
    }

    fn gather(&self, outcomes: &[(Task, Outcome<Output>)]) -> anyhow::Result<Vec<PathBuf>> {
        let mut md = format!(
            "# Batch diagnosis against {}\n\n{} records; each report is in its folder (`<record>/report.md`). NRMSE: held-out, of the channel where the base model disagrees most (before: base model, after: updated).\n\n\
             | record | effect | parameters (± standard error) | channel | NRMSE before | NRMSE after | mean NRMSE before | mean NRMSE after | as well (not told apart) |\n|---|---|---|---|---|---|---|---|---|\n",
            self.base,
            outcomes.len()
        );
        let mut csv = String::from(
            "record,report,effect,parameters,nrmse_channel,nrmse_before,nrmse_after,nrmse_mean_before,nrmse_mean_after,alternatives,error\n",
        );
        let q = |s: &str| format!("\"{}\"", s.replace('"', "'"));
        for (t, o) in outcomes {
            let rec = t.record.display().to_string();
            match o {
                Outcome::Done(o) => {
                    let p = params_text(&o.parameters);
                    let alt = o.alternatives.join("; ");
                    md.push_str(&format!(
                        "| [`{rec}`]({}/report.md) | `{}` | {} | {} | {:.4} | {:.4} | {:.4} | {:.4} | {} |\n",
                        t.name,
                        o.effect,
                        if p.is_empty() { "-".to_string() } else { p.clone() },
                        o.nrmse_channel,
                        o.nrmse_before,
                        o.nrmse_after,
                        o.nrmse_mean_before,
                        o.nrmse_mean_after,
                        if alt.is_empty() { "-".to_string() } else { alt.clone() }
                    ));
                    csv.push_str(&format!(
                        "{},{},{},{},{},{:e},{:e},{:e},{:e},{},\"\"\n",
                        q(&rec),
                        q(&t.name),
                        o.effect,
                        q(&p),
                        o.nrmse_channel,
                        o.nrmse_before,
                        o.nrmse_after,
                        o.nrmse_mean_before,
                        o.nrmse_mean_after,
                        q(&alt)
                    ));
                }
                Outcome::Failed(e) | Outcome::Missing(e) => {
                    let what = if matches!(o, Outcome::Failed(_)) { "failed" } else { "no result" };
                    md.push_str(&format!("| `{rec}` | **missing** | {what}: {} | | | | | | |\n", e.replace('|', "/").replace('\n', " ")));
                    csv.push_str(&format!(
                        "{},{},missing,\"\",,NaN,NaN,NaN,NaN,\"\",{}\n",
                        q(&rec),
                        q(&t.name),
                        q(&format!("{what}: {e}"))
                    ));
                }
            }
        }
        let (md_path, csv_path) = (self.out.join("summary.md"), self.out.join("summary.csv"));
        crate::cli::write(&md_path, &md)?;
        crate::cli::write(&csv_path, &csv)?;
        println!("{:<40} {:<22} {:>9} {:>9}  parameters", "record", "effect", "NRMSE", "after");
        for (t, o) in outcomes {
            match o {
                Outcome::Done(o) => println!(
                    "{:<40} {:<22} {:>9.4} {:>9.4}  {}",
                    t.record.display(),
                    o.effect,
                    o.nrmse_before,
                    o.nrmse_after,
                    params_text(&o.parameters)
                ),
                _ => println!("{:<40} {:<22}", t.record.display(), "missing"),
            }
        }
        println!("wrote {} and {} (one report folder per record in {})", md_path.display(), csv_path.display(), self.out.display());
        Ok(vec![md_path, csv_path])
    }
}
