//! `maglev poles`: closed-loop poles and Bode identified from the FMUs (ideal and as shipped).

use super::{plant_and_controller, write, Build, OutDir};
use crate::analysis::poles;
use anyhow::Context;

#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(flatten)]
    pub out: OutDir,
    #[command(flatten)]
    pub build: Build,
}

pub fn run(a: Args) -> anyhow::Result<()> {
    let (plant, ctrl) = plant_and_controller(&a.build)?;
    let mut res = Vec::new();
    for cfg in poles::standard_configs() {
        res.push(poles::identify(&cfg, &plant, &ctrl).context("identifying the closed loop")?);
    }
    let text = poles::report(&res);
    print!("{text}");
    let (txt, png) = (a.out.out.join("poles.txt"), a.out.out.join("bode.png"));
    write(&txt, &text)?;
    poles::plot_bode(&res, &png).with_context(|| format!("plotting {}", png.display()))?;
    println!("wrote {} and {}", txt.display(), png.display());
    Ok(())
}
