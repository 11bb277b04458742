//! `maglev bench`: every packaged FMU and the closed loops through the C ABI, against
//! pythonfmu/fmpy and scipy, and the timing of `diagnose` and `sweep` (docs/performance.md).

use super::Build;
use crate::bench;
use anyhow::Context;

#[derive(clap::Args, Debug)]
pub struct Args {
    #[arg(long, value_name = "N", value_parser = steps,
          help = format!("Communication steps per C-ABI measurement [default: {}; {} with --quick]", bench::STEPS, bench::QUICK_STEPS))]
    pub steps: Option<usize>,
    /// A short run: fewer steps, 2 s of master, 0.2 s of Python, no diagnose/sweep, no callgrind
    #[arg(long)]
    pub quick: bool,
    /// Skip the Python alternatives (pythonfmu/fmpy, scipy)
    #[arg(long)]
    pub no_python: bool,
    /// Skip the callgrind instruction counts
    #[arg(long)]
    pub no_instructions: bool,
    #[command(flatten)]
    pub build: Build,
}

fn steps(s: &str) -> Result<usize, String> {
    s.parse().map_err(|_| "--steps needs a number".to_string())
}

pub fn run(a: Args) -> anyhow::Result<()> {
    let mut o = bench::Options::default();
    if a.quick {
        o = o.quick();
    }
    if let Some(n) = a.steps {
        o.steps = n;
    }
    if a.no_instructions {
        o.instructions = false;
    }
    if a.no_python {
        o.python = None;
    }
    a.build.package()?;
    bench::run(&o).context("bench")?;
    Ok(())
}
