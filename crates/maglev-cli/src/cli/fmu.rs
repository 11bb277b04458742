//! `maglev fmu`: build (release) and package every FMU into target/fmu/.

use anyhow::Context;

#[derive(clap::Args, Debug)]
pub struct Args {}

pub fn run(_: Args) -> anyhow::Result<()> {
    for p in crate::package::package_all().context("packaging the FMUs")? {
        println!("wrote {}", p.display());
    }
    Ok(())
}
