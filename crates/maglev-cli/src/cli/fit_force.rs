//! `maglev fit-force`: least-squares fit of the force laws eq (16), (19), (21) to static data.

use super::OutDir;
use crate::analysis::fit_force;
use anyhow::Context;
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Static data, CSV with columns gap [m], B [T], F [N] (F may be left out with --mass)
    #[arg(long, value_name = "FILE")]
    pub data: PathBuf,
    /// Magnet mass [kg]: F = m1 g for every row instead of an F column
    #[arg(long, value_name = "KG", allow_negative_numbers = true)]
    pub mass: Option<f64>,
    /// Pole area [m2] of eq (2)
    #[arg(long, value_name = "M2", default_value = "0.0019", allow_negative_numbers = true)]
    pub pole_area: f64,
    #[command(flatten)]
    pub out: OutDir,
}

pub fn run(a: Args) -> anyhow::Result<()> {
    let weight = a.mass.map(|m| m * maglev_fmu::physics::G);
    let d = fit_force::read_csv(&a.data, weight).context("reading the static data")?;
    let fits = fit_force::fit_all(&d, a.pole_area).with_context(|| format!("fitting {}", a.data.display()))?;
    println!(
        "{} rows from {}, gaps {:.3}-{:.3} mm",
        d.len(),
        a.data.display(),
        1e3 * d.gap.iter().copied().fold(f64::INFINITY, f64::min),
        1e3 * d.gap.iter().copied().fold(0.0, f64::max)
    );
    println!("{:<5} {:<9} {:>14} {:>14} {:>12}  parameters", "rank", "model", "max rel err", "rms rel err", "at gap [mm]");
    for (k, f) in fits.iter().enumerate() {
        let rank = if f.fitted { format!("{}", k + 1) } else { "ref".into() };
        println!(
            "{:<5} {:<9} {:>13.3}% {:>13.3}% {:>12.3}  {}",
            rank,
            f.equation,
            100.0 * f.max_rel_error,
            100.0 * f.rms_rel_error,
            1e3 * f.gap_of_max,
            f.parameters()
        );
    }
    let png = a.out.out.join("fit-force.png");
    fit_force::plot(&d, &fits, &png).with_context(|| format!("plotting {}", png.display()))?;
    println!("wrote {}", png.display());
    Ok(())
}
