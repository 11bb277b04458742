//! `maglev diagnose`: compare a rig record with a base model, name the missing effect, add it
//! to MaglevPlant.fmu and show the gap shrink on a held-out part (docs/diagnosis.md).

use crate::diagnose::{self, model::PlantParams, record, report};
use anyhow::Context;
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// The rig record: CSV (or .csv.gz) with time, u, gap, B, i (and a_magnet, z_track, v_track, F_track)
    #[arg(long, value_name = "FILE.csv")]
    pub data: PathBuf,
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
}

pub fn run(a: Args) -> anyhow::Result<()> {
    let opts = diagnose::Options { progress: !a.quiet, holdout: a.holdout, ..Default::default() };
    let base = PlantParams::base(&a.base).map_err(anyhow::Error::msg).context("diagnose: base model")?;
    let t0 = std::time::Instant::now();
    let rec = record::read(&a.data).map_err(anyhow::Error::msg).context("diagnose: reading the record")?;
    let d = diagnose::shoot::Data::new(&rec);
    eprintln!(
        "{}: {} samples at {} Hz, {:.1} s; channels {}",
        a.data.display(),
        rec.len(),
        format!("{:.6}", 1.0 / rec.dt).trim_end_matches('0').trim_end_matches('.'),
        rec.duration(),
        d.channels.iter().map(|c| c.name()).collect::<Vec<_>>().join(", ")
    );
    let diag =
        diagnose::diagnose(&rec, &base, &opts).map_err(anyhow::Error::msg).with_context(|| format!("diagnosing {}", a.data.display()))?;
    let files = report::write_all(&diag, &d, &a.base, &a.out, report::FmuSource::Build { build: a.build })
        .map_err(anyhow::Error::msg)
        .with_context(|| format!("writing the report into {}", a.out.display()))?;
    println!("effect: {}", diag.effect);
    println!("reason: {}", diag.reason);
    if let Some(i) = diag.chosen {
        for p in &diag.candidates[i].params {
            println!("  {} = {:e} {} (standard error {:.2e})", p.name, p.value, p.unit, p.se);
        }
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
    println!("{:<32} {:>9} {:>10} {:>8} {:>10} {:>10} {:>7}", "candidate", "rho hold", "dBIC", "rho fit", "NRMSE", "mean NRMSE", "time");
    for c in &diag.candidates {
        println!(
            "{:<32} {:>9.3} {:>10.0} {:>8.3} {:>10.5} {:>10.5} {:>6.1}s",
            c.label(),
            c.rho_holdout,
            c.delta_bic,
            c.rho_fit,
            c.nrmse_holdout,
            c.nrmse_mean_holdout,
            c.seconds
        );
    }
    for f in files {
        println!("wrote {}", f.display());
    }
    println!("run time {:.1} s", t0.elapsed().as_secs_f64());
    Ok(())
}
