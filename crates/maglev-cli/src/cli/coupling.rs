//! `maglev coupling`: the coupling-error table of docs/coupling.md (plant + one-mode girder
//! against the plant's internal track).

use super::Build;
use crate::coupled;
use anyhow::Context;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Communication steps [s], comma-separated (default: the table's, 1e-5 to 1e-3)
    #[arg(long, value_name = "H1,H2,...", value_delimiter = ',', value_parser = step, allow_negative_numbers = true)]
    pub steps: Vec<f64>,
    #[command(flatten)]
    pub build: Build,
}

fn step(s: &str) -> Result<f64, String> {
    let h: f64 = s.trim().parse().map_err(|e| format!("'{s}': {e}"))?;
    if !(h > 0.0 && h.is_finite()) {
        return Err(format!("{h} is not a positive step"));
    }
    Ok(h)
}

pub fn run(a: Args) -> anyhow::Result<()> {
    let steps = if a.steps.is_empty() { coupled::TABLE_STEPS.to_vec() } else { a.steps };
    a.build.package()?;
    let rows = coupled::coupling_table(&crate::package::fmu_dir(), &steps).context("coupling table")?;
    print!("{}", coupled::coupling_table_markdown(&rows));
    Ok(())
}
