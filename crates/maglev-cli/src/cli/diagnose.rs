//! `maglev diagnose`: compare a rig record with a base model, name the missing effect, add it
//! to MaglevPlant.fmu and show the gap shrink on a held-out part (docs/diagnosis.md). With a
//! pattern (or several records) a batch: every record diagnosed on the chosen engine
//! (crate::batch), one report folder each and a summary table.

use crate::batch::{self, kinds::diagnose::Diagnose, Engine, EngineArgs};
use crate::diagnose::{self, model::PlantParams, record, report};
use anyhow::{bail, Context};
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// The rig record: CSV (or .csv.gz) with time, u, gap, B, i (and a_magnet, z_track, v_track, F_track); a pattern ('DIR/*.csv') or several --data: a batch, one report folder per record in DIR and a summary table
    #[arg(long, value_name = "FILE.csv|PATTERN", required = true)]
    pub data: Vec<String>,
    /// Base model: rig-empirical, rig-fitted, or a params.toml an earlier diagnosis wrote
    #[arg(long, value_name = "rig-empirical|rig-fitted|PARAMS.toml")]
    pub base: String,
    /// Output directory: report.md, report.json, params.toml, MaglevPlant.fmu, plots
    #[arg(long, value_name = "DIR", default_value = "diagnosis")]
    pub out: PathBuf,
    /// Fraction of the record, at its end, held out for validation
    #[arg(long, default_value_t = diagnose::Options::default().holdout, allow_negative_numbers = true)]
    pub holdout: f64,
    /// Package the updated MaglevPlant.fmu from the plant library already built (do not build it first)
    #[arg(long = "no-build", action = clap::ArgAction::SetFalse)]
    pub build: bool,
    /// No progress bars on stderr
    #[arg(long)]
    pub quiet: bool,
    #[command(flatten)]
    pub engine: EngineArgs,
}

fn is_pattern(s: &str) -> bool {
    s.contains(['*', '?', '['])
}

pub fn run(a: Args) -> anyhow::Result<()> {
    if a.data.len() > 1 || a.data.iter().any(|d| is_pattern(d)) || a.engine.engine != Engine::Local {
        return run_batch(a);
    }
    let data = PathBuf::from(&a.data[0]);
    let opts = diagnose::Options { progress: !a.quiet, holdout: a.holdout, ..Default::default() };
    let base = PlantParams::base(&a.base).map_err(anyhow::Error::msg).context("diagnose: base model")?;
    let t0 = std::time::Instant::now();
    // The plant's build checked beside the diagnosis (its FMU is packaged at the end).
    let fmu = if a.build {
        report::FmuSource::Started(crate::package::start_build(&[report::plant_spec()]).context("diagnose: building the plant")?)
    } else {
        report::FmuSource::Existing
    };
    let rec = record::read(&data).map_err(anyhow::Error::msg).context("diagnose: reading the record")?;
    eprintln!(
        "{}: {} samples at {} Hz, {:.1} s; channels {}",
        data.display(),
        rec.len(),
        format!("{:.6}", 1.0 / rec.dt).trim_end_matches('0').trim_end_matches('.'),
        rec.duration(),
        diagnose::shoot::channels_of(&rec).iter().map(|c| c.name()).collect::<Vec<_>>().join(", ")
    );
    let diag =
        diagnose::diagnose(&rec, &base, &opts).map_err(anyhow::Error::msg).with_context(|| format!("diagnosing {}", data.display()))?;
    let d = diag.data(&rec);
    let files = report::write_all(&diag, &d, &a.base, &a.out, fmu)
        .map_err(anyhow::Error::msg)
        .with_context(|| format!("writing the report into {}", a.out.display()))?;
    println!("effect: {}", diag.effect);
    println!("reason: {}", diag.reason);
    for (k, e) in diag.effects.iter().enumerate() {
        if diag.effects.len() > 1 {
            println!("effect {}: {}", k + 1, e.label());
        }
        for p in &e.params {
            println!("  {} = {:e} {} (standard error {:.2e})", p.name, p.value, p.unit, p.se);
        }
    }
    for (c, dbic) in diag.alternatives() {
        println!(
            "  as good on this record: {} (BIC {dbic:+.0} against it, held out {:.3}): the record does not tell them apart",
            c.label(),
            c.rho_holdout
        );
    }
    println!(
        "held-out NRMSE of {}: {:.4} (base) -> {:.4} (updated); all channels: {:.4} -> {:.4}; residual/noise {:.3} -> {:.3}",
        diag.nrmse_channel.name(),
        diag.nrmse_before,
        diag.nrmse_after,
        diag.nrmse_mean_before,
        diag.nrmse_mean_after,
        diag.base_rho_holdout,
        diag.rho_holdout_after()
    );
    if let Some(k) = &diag.delay_shift {
        println!(
            "accelerometer against the measured motion with the gap read {:.3} ms late (against {:.3} ms): curvature NRMSE fitting part {:.4} -> {:.4}, held-out part {:.4} -> {:.4}: {}",
            k.delay * 1e3,
            k.reference * 1e3,
            k.fit_before,
            k.fit_after,
            k.hold_before,
            k.hold_after,
            if k.confirms() { "confirms the delay" } else { "does not confirm it" }
        );
    }
    if let Some(k) = &diag.kinematic_gain {
        println!(
            "accelerometer against the measured motion, fitting / held-out part: {:.4} ± {:.4} / {:.4} ± {:.4} (model {:.4}); held-out curvature NRMSE {:.4} -> {:.4}: {}",
            k.fit.gain,
            k.fit.se,
            k.hold.gain,
            k.hold.se,
            k.fit.base,
            k.nrmse_before,
            k.nrmse_after,
            if diag.kinematics_named() {
                "names the accelerometer's gain"
            } else if k.names() {
                "decisive, not named (with the gain the record was unexplained)"
            } else {
                "not decisive"
            }
        );
    }
    if let Some(c) = &diag.coil_average {
        println!(
            "coil voltage averaged over {:.0} ms spans against the mean current, fitting / held-out part: R = {:.4} ± {:.4} / {:.4} ± {:.4} Ohm (model {:.4}); held-out balance NRMSE {:.4} -> {:.4}: {}",
            crate::diagnose::coil_average::COIL_SPAN * 1e3,
            c.fit.r,
            c.fit.se,
            c.hold.r,
            c.hold.se,
            c.fit.model,
            c.nrmse_before,
            c.nrmse_after,
            if diag.coil_average_named() {
                "names the coil's resistance"
            } else if c.names() {
                "decisive, not named (the answer is unexplained)"
            } else {
                "not decisive"
            }
        );
    }
    println!(
        "{:<32} {:>9} {:>10} {:>10} {:>8} {:>10} {:>10} {:>7}  (screened: rho and dBIC on every third window; between: whitened squares between the fitting windows)",
        "candidate", "rho hold", "dBIC", "between", "rho fit", "NRMSE", "mean NRMSE", "time"
    );
    for c in &diag.candidates {
        println!("{}", candidate_row(&format!("{:<32}", c.label()), c));
    }
    for (k, s) in diag.steps.iter().enumerate() {
        println!("effect {} added to {} (held out {:.3} before):", k + 2, s.to, s.rho_before);
        for c in &s.ranked {
            println!("{}", candidate_row(&format!("  + {:<28}", c.label()), c));
        }
    }
    for r in &diag.revisions {
        println!("revised: {} (dBIC {:.0}, held out {:.3} -> {:.3})", r.describe(), r.delta_bic, r.rho_before, r.rho_after);
    }
    for f in files {
        println!("wrote {}", f.display());
    }
    println!("run time {:.1} s ({} window predictions)", t0.elapsed().as_secs_f64(), diag.predictions);
    Ok(())
}

/// The records of `--data`: each pattern expanded (in its sorted order), each plain path as
/// it is; none twice.
pub fn records(data: &[String]) -> anyhow::Result<Vec<PathBuf>> {
    let mut v: Vec<PathBuf> = Vec::new();
    for d in data {
        let found: Vec<PathBuf> = if is_pattern(d) {
            let paths = glob::glob(d).with_context(|| format!("--data '{d}': not a valid pattern"))?;
            let mut f = Vec::new();
            for p in paths {
                let p = p.with_context(|| format!("--data '{d}'"))?;
                if p.is_file() {
                    f.push(p);
                }
            }
            if f.is_empty() {
                bail!("--data '{d}': the pattern matches no file");
            }
            f
        } else {
            let p = PathBuf::from(d);
            if !p.is_file() {
                bail!("--data '{d}': no such file");
            }
            vec![p]
        };
        for p in found {
            if !v.contains(&p) {
                v.push(p);
            }
        }
    }
    Ok(v)
}

/// Batch diagnosis: every record on the engine, one report folder each, the summary table.
fn run_batch(a: Args) -> anyhow::Result<()> {
    use crate::batch::kinds::diagnose::{record_name, Task};
    PlantParams::base(&a.base).map_err(anyhow::Error::msg).context("diagnose: base model")?;
    let recs = records(&a.data)?;
    let mut tasks: Vec<Task> = Vec::new();
    for r in recs {
        let name = record_name(&r);
        if let Some(other) = tasks.iter().find(|t| t.name == name) {
            bail!(
                "{} and {} would both report into {}: give records of different names",
                other.record.display(),
                r.display(),
                a.out.join(&name).display()
            );
        }
        tasks.push(Task { record: r, name });
    }
    // The plant library the reports' FMUs are packaged from: built once here, not by every task.
    let spec = report::plant_spec();
    if a.build || !crate::package::cdylib_path(spec).exists() {
        crate::package::build_cdylibs(&[spec]).map_err(anyhow::Error::msg).context("building the plant library")?;
    }
    // The first record's length stands for all of them (the chunks' size).
    let mean_duration = record::read(&tasks[0].record).map(|r| r.duration()).unwrap_or(12.0);
    eprintln!("{} records to diagnose against {} into {}", tasks.len(), a.base, a.out.display());
    let kind = Diagnose { base: a.base.clone(), holdout: a.holdout, out: a.out.clone(), mean_duration };
    batch::execute(kind, tasks, &a.engine, !a.quiet)
}

/// A row of the candidate table after its (padded) label: held-out and fit ρ, ΔBIC, NRMSE,
/// time, and whether it was only screened.
fn candidate_row(label: &str, c: &diagnose::CandidateResult) -> String {
    format!(
        "{label} {:>9.3} {:>10.0} {:>10.0} {:>8.3} {:>10.5} {:>10.5} {:>6.1}s{}",
        c.rho_holdout,
        c.delta_bic,
        c.delta_ss_between,
        c.rho_fit,
        c.nrmse_holdout,
        c.nrmse_mean_holdout,
        c.seconds,
        if c.refined { "" } else { "  screened" }
    )
}
