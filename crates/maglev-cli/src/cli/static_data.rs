//! `maglev static-data [FILE] [--out DIR]`: static levitation data from the plant FMU
//! (clamped magnet, 26 gaps 3-8 mm), written to FILE or DIR/static-data.csv.

use super::{plant_and_controller, write, Build, OutDir};
use crate::analysis::fit_force;
use anyhow::Context;
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Output file (default: DIR/static-data.csv)
    #[arg(value_name = "FILE")]
    pub file: Option<PathBuf>,
    #[command(flatten)]
    pub out: OutDir,
    /// Relative noise on B and F (standard deviation)
    #[arg(long, default_value = "0.005", allow_negative_numbers = true)]
    pub noise: f64,
    /// Readings per gap
    #[arg(long, default_value = "400", allow_negative_numbers = true)]
    pub samples: usize,
    /// Seed of the noise
    #[arg(long, default_value = "1", allow_negative_numbers = true)]
    pub seed: u64,
    /// The plant's force law (0 eq 2, 1 eq 16, 2 eq 19, 3 eq 21)
    #[arg(long, default_value = "3", allow_negative_numbers = true)]
    pub force_model: i32,
    #[command(flatten)]
    pub build: Build,
}

pub fn run(a: Args) -> anyhow::Result<()> {
    let (plant, _) = plant_and_controller(&a.build)?;
    let gaps: Vec<f64> = (0..=25).map(|k| 3e-3 + 2e-4 * k as f64).collect();
    let d = fit_force::static_data_from_plant(&plant, &gaps, a.samples, a.noise, a.force_model, a.seed)
        .with_context(|| format!("static data from {}", plant.display()))?;
    let path = a.file.unwrap_or_else(|| a.out.out.join("static-data.csv"));
    write(&path, &fit_force::to_csv(&d))?;
    println!("wrote {} ({} rows: 26 gaps 3-8 mm)", path.display(), d.len());
    Ok(())
}
