//! `maglev bridge-poles`: the bridge loop (controller + plant + GuidewayBeam) linearized
//! through the FMUs, the eigenvalue that crosses into the right half-plane (docs/bridges.md).

use super::{fmus, write, Build, OutDir};
use crate::analysis::bridge_poles;
use anyhow::Context;

#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(flatten)]
    pub out: OutDir,
    #[command(flatten)]
    pub build: Build,
}

pub fn run(a: Args) -> anyhow::Result<()> {
    fmus(&a.build, ["MaglevPlant", "LevitationController", "GuidewayBeam"])?;
    let dir = crate::package::fmu_dir();
    let mut res = Vec::new();
    for cfg in bridge_poles::standard_configs() {
        res.push(bridge_poles::identify(&cfg, &dir).with_context(|| format!("identifying {}", cfg.label))?);
    }
    let text = bridge_poles::report(&res);
    print!("{text}");
    let (txt, csv) = (a.out.out.join("bridge-poles.txt"), a.out.out.join("bridge-poles.csv"));
    write(&txt, &text)?;
    write(&csv, &bridge_poles::to_csv(&res))?;
    println!("wrote {} and {}", txt.display(), csv.display());
    Ok(())
}
