//! `maglev bridge-sweep`: stability chart for bridges, first-mode frequency x magnet
//! position, FL (told the first mode at midspan) and PD (docs/bridges.md).

use super::{fmus, write, Build, OutDir};
use crate::analysis::bridge_sweep;
use anyhow::Context;

#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(flatten)]
    pub out: OutDir,
    #[command(flatten)]
    pub build: Build,
    /// First-mode frequencies (log-spaced from --f-min to --f-max)
    #[arg(long, default_value = "12", allow_negative_numbers = true)]
    pub nf: usize,
    /// Magnet positions (from --x-min to 0.5 of the span)
    #[arg(long, default_value = "10", allow_negative_numbers = true)]
    pub nx: usize,
    /// Lowest first-mode frequency [Hz]
    #[arg(long, default_value = "3", allow_negative_numbers = true)]
    pub f_min: f64,
    /// Highest first-mode frequency [Hz]
    #[arg(long, default_value = "30", allow_negative_numbers = true)]
    pub f_max: f64,
    /// Magnet position nearest the support, as a fraction of the span
    #[arg(long, default_value = "0.05", allow_negative_numbers = true)]
    pub x_min: f64,
    /// Girder modes
    #[arg(long, default_value = "10", allow_negative_numbers = true)]
    pub modes: u32,
    /// Modal damping ratio of every girder mode
    #[arg(long, default_value = "0.005", allow_negative_numbers = true)]
    pub zeta: f64,
    /// Simulated time per cell [s]
    #[arg(long, default_value = "3", allow_negative_numbers = true)]
    pub t_end: f64,
}

pub fn run(a: Args) -> anyhow::Result<()> {
    let grid = bridge_sweep::Grid::new((a.f_min, a.f_max, a.nf), (a.x_min, a.nx), a.modes, a.zeta, a.t_end)?;
    fmus(&a.build, ["MaglevPlant", "LevitationController", "GuidewayBeam"])?;
    let cells = bridge_sweep::run(&grid, &crate::package::fmu_dir(), true);
    let (csv, png) = (a.out.out.join("bridge-sweep.csv"), a.out.out.join("bridge-sweep.png"));
    write(&csv, &bridge_sweep::to_csv(&cells, &grid))?;
    bridge_sweep::plot(&cells, &grid, &png).with_context(|| format!("plotting {}", png.display()))?;
    for (ci, c) in bridge_sweep::CONTROLLERS.iter().enumerate() {
        println!("{c}: magnet positions x0/L where it holds");
        for (f, xs) in bridge_sweep::stable_positions(&cells, &grid, ci) {
            let list: Vec<String> = xs.iter().map(|x| format!("{x:.3}")).collect();
            println!("  f1 = {f:5.2} Hz: {}", if list.is_empty() { "nowhere".to_string() } else { list.join(" ") });
        }
        let n = cells.iter().filter(|x| x.controller == ci).count();
        let ns = cells.iter().filter(|x| x.controller == ci && x.stable()).count();
        println!("  {ns} of {n} cells stable");
    }
    println!("wrote {} and {}", csv.display(), png.display());
    Ok(())
}
