//! `maglev ssp`: an SSP 1.0 archive of plant + controller (the rig lift from the skids) or,
//! with `--beam`, of plant + controller + GuidewayBeam (the crossing); optionally run in the
//! built-in master.

use super::Build;
use crate::{crossing, package, ssp};
use anyhow::Context;
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Plant + controller + GuidewayBeam: the vehicle crossing
    #[arg(long)]
    pub beam: bool,
    /// Archive to write (default: target/ssp/<system>.ssp)
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,
    /// Crossing speed [m/s] (with --beam)
    #[arg(long, value_name = "V", default_value = "20", value_parser = speed, allow_negative_numbers = true, requires = "beam")]
    pub speed: f64,
    /// Controller of the crossing (with --beam): FL elastic design, FL rigid-track law, or PD
    #[arg(long, value_name = "fl|fl-rigid|pd", default_value = "fl", value_parser = crossing::Law::parse, requires = "beam")]
    pub controller: crossing::Law,
    /// Also run the system in the built-in master and write its trajectory to FILE
    #[arg(long, value_name = "FILE")]
    pub csv: Option<PathBuf>,
    #[command(flatten)]
    pub build: Build,
}

fn speed(s: &str) -> Result<f64, String> {
    let v: f64 = s.parse().map_err(|e| format!("'{s}': {e}"))?;
    if !(v > 0.0 && v.is_finite()) {
        return Err("the crossing speed must be > 0 m/s".to_string());
    }
    Ok(v)
}

pub fn run(a: Args) -> anyhow::Result<()> {
    let spec = if a.beam { crossing::spec(a.speed, a.controller) } else { Ok(ssp::plant_controller_system()?) }
        .context("describing the system")?;
    let out = a.out.unwrap_or_else(|| package::target_dir().join("ssp").join(format!("{}.ssp", spec.name)));
    a.build.package()?;
    ssp::write(&spec, &package::fmu_dir(), &out).with_context(|| format!("writing {}", out.display()))?;
    println!("wrote {}", out.display());
    if let Some(csv) = a.csv {
        let record: Vec<&str> = if a.beam {
            crossing::RECORD.to_vec()
        } else {
            vec!["plant.gap", "plant.z_track", "plant.F_load", "controller.u", "plant.contact"]
        };
        let t = spec
            .simulate(&package::fmu_dir(), crate::master::Ordering::Jacobi, &record, |_| crate::scenarios::Stimulus {
                gap_ref: 0.005,
                ..Default::default()
            })
            .with_context(|| format!("running {}", out.display()))?;
        t.write_csv(&csv).with_context(|| format!("writing {}", csv.display()))?;
        println!("wrote {}", csv.display());
    }
    Ok(())
}
