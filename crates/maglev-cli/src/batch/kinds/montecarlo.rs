//! A seeded Monte Carlo set as a batch ([`crate::analysis::montecarlo`]): one task per
//! sample, its parameters and seed drawn when the plan is made (so the plan shows them); the
//! gather writes montecarlo.csv (one row per sample) and prints the distribution of the
//! figures.

use crate::analysis::montecarlo::{self as mc, Sample};
use crate::batch::{plan::float, Kind, Outcome};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Measured seconds of one sample (3 s simulated) on one core (docs/batch.md).
pub const SECONDS_PER_SAMPLE: f64 = 0.05;

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct MonteCarlo {
    pub plant_fmu: PathBuf,
    pub controller_fmu: PathBuf,
    pub out: PathBuf,
    pub samples: usize,
    pub seed: u64,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Task {
    pub sample: usize,
    #[serde(flatten)]
    pub params: Sample,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Output {
    #[serde(with = "float")]
    pub max_gap_error: f64,
    #[serde(with = "float")]
    pub rms_gap_error: f64,
    pub touched: bool,
}

impl MonteCarlo {
    pub fn tasks(&self) -> Vec<Task> {
        (0..self.samples).map(|k| Task { sample: k, params: mc::draw(self.seed, k) }).collect()
    }
}

/// The `q` quantile (0..1) of sorted values (nearest rank).
fn quantile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    sorted[((q * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len()) - 1]
}

impl Kind for MonteCarlo {
    type Task = Task;
    type Output = Output;
    const NAME: &'static str = "montecarlo";
    const UNIT: &'static str = "samples";

    fn seconds_per_task(&self) -> f64 {
        SECONDS_PER_SAMPLE
    }

    fn out(&self) -> &Path {
        &self.out
    }

    fn run(&self, t: &Task) -> Result<Output, String> {
        let o = mc::run(&t.params, &self.plant_fmu, &self.controller_fmu).map_err(|e| format!("{e:#}"))?;
        Ok(Output { max_gap_error: o.max_gap_error, rms_gap_error: o.rms_gap_error, touched: o.touched })
    }

    fn describe(t: &Task) -> String {
        let p = &t.params;
        format!(
            "sample {}, seed {}, m1 = {:.4} kg, R = {:.4} Ohm, T_delay = {:.4} ms, roughness {:.4} mm RMS",
            t.sample,
            p.seed,
            p.m1,
            p.r,
            p.t_delay * 1e3,
            p.roughness_rms * 1e3
        )
    }

    fn gather(&self, outcomes: &[(Task, Outcome<Output>)]) -> anyhow::Result<Vec<PathBuf>> {
        let mut s = String::from("sample,seed,m1,R,T_delay,roughness_rms,max_gap_error,rms_gap_error,touched,error\n");
        let mut max_err = Vec::new();
        let mut touched = 0;
        for (t, o) in outcomes {
            let p = &t.params;
            let (figs, error) = match o {
                Outcome::Done(o) => {
                    max_err.push(o.max_gap_error);
                    touched += o.touched as usize;
                    (format!("{:e},{:e},{}", o.max_gap_error, o.rms_gap_error, o.touched as u8), String::new())
                }
                Outcome::Failed(e) => ("NaN,NaN,".to_string(), format!("missing: failed: {e}")),
                Outcome::Missing(e) => ("NaN,NaN,".to_string(), format!("missing: no result: {e}")),
            };
            s.push_str(&format!(
                "{},{},{:e},{:e},{:e},{:e},{figs},\"{}\"\n",
                t.sample,
                p.seed,
                p.m1,
                p.r,
                p.t_delay,
                p.roughness_rms,
                error.replace('"', "'")
            ));
        }
        let csv = self.out.join("montecarlo.csv");
        crate::cli::write(&csv, &s)?;
        max_err.sort_by(|a, b| a.total_cmp(b));
        println!(
            "Monte Carlo, {} samples (seed {}): m1, R +-10 %, T_delay 0-1.5 ms, guideway roughness 0.05-0.3 mm RMS at {} m/s",
            outcomes.len(),
            self.seed,
            mc::SPEED
        );
        println!(
            "  max |gap - 5 mm| after {} s [um]: median {:.1}, 90 % {:.1}, largest {:.1}; touched a stop: {} of {}",
            mc::T_ROUGH,
            quantile(&max_err, 0.5) * 1e6,
            quantile(&max_err, 0.9) * 1e6,
            max_err.last().copied().unwrap_or(f64::NAN) * 1e6,
            touched,
            max_err.len()
        );
        println!("wrote {}", csv.display());
        Ok(vec![csv])
    }
}
