//! `maglev simulate <scenario>|all`: the papers' scenarios through the packaged FMUs in the
//! built-in master: CSV, PNG and the figures the paper quotes.

use super::{fmus, plant_and_controller, Build, OutDir};
use crate::{dem_scenarios, package, scenarios};
use anyhow::Context;
use std::path::Path;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Scenario (listed by `maglev help`), or all
    #[arg(value_name = "SCENARIO|all")]
    pub scenario: String,
    #[command(flatten)]
    pub out: OutDir,
    #[command(flatten)]
    pub build: Build,
    /// Override a parameter of either FMU, e.g. controller.T_delay=0.002 (repeatable)
    #[arg(long = "set", value_name = "slave.var=VALUE", value_parser = super::name_value)]
    pub set: Vec<(String, f64)>,
    /// dem-* scenarios only: ideal current loop (plant ideal_current = true, controller modes 2 and 3)
    #[arg(long)]
    pub ideal_current: bool,
}

pub fn run(a: Args) -> anyhow::Result<()> {
    let which = a.scenario.as_str();
    let crossing = which == "crossing" || which == "all";
    let bridge = which == "bridge-drop" || which == "all";
    let (list, dem_list): (Vec<&scenarios::Scenario>, Vec<&'static dem_scenarios::DemScenario>) = if which == "all" {
        (scenarios::ALL.iter().collect(), dem_scenarios::ALL.iter().collect())
    } else if which == "crossing" || which == "bridge-drop" {
        (vec![], vec![])
    } else if let Some(sc) = scenarios::find(which) {
        (vec![sc], vec![])
    } else if let Some(sc) = dem_scenarios::find(which) {
        (vec![], vec![sc])
    } else {
        let names: Vec<&str> = scenarios::ALL
            .iter()
            .map(|s| s.name)
            .chain(dem_scenarios::ALL.iter().map(|s| s.name))
            .chain(["crossing", "bridge-drop", "all"])
            .collect();
        anyhow::bail!("unknown scenario '{which}' (scenarios: {}; see `maglev help`)", names.join(", "));
    };
    // The crossing and the bridge drop have a fixed configuration (docs/bridges.md): --set does
    // not reach them, so it is refused rather than silently ignored.
    if !a.set.is_empty() && list.is_empty() && dem_list.is_empty() {
        anyhow::bail!(
            "--set does not apply to scenario '{which}': the crossing and the bridge drop run a fixed configuration (docs/bridges.md; `maglev crossing` runs grids)"
        );
    }
    if a.ideal_current && !list.is_empty() && dem_list.is_empty() {
        anyhow::bail!("--ideal-current is only supported for the dem-* scenarios");
    }
    let out = &a.out.out;
    let (plant, ctrl) = plant_and_controller(&a.build)?;
    for sc in list {
        let (figs, csvs) = scenarios::run(sc, &plant, &ctrl, out, &a.set).with_context(|| format!("scenario {}", sc.name))?;
        print!("{}", scenarios::format_figures(&format!("{}: {}", sc.name, sc.description), &figs));
        for c in csvs {
            println!("  wrote {}", c.display());
        }
        println!("  wrote {}", out.join(format!("{}.png", sc.name)).display());
    }
    if !dem_list.is_empty() {
        let [plant, ctrl] = fmus(&Build { build: false }, ["DemPlant", "DemController"])?;
        println!("\nseed 001: peak |gap - 5 mm| after the disturbance starts [um]");
        if a.ideal_current {
            println!("  ideal current loop (plant.ideal_current = true, controller modes 2 and 3)");
        }
        for (k, v) in &a.set {
            println!("  with {k} = {v}");
        }
        println!("{:<10} {:<11} {:>12} {:>12}   undisturbed point: PID / decoupling", "scenario", "controller", "point A", "point B");
        for sc in dem_list {
            let (s, files) =
                dem_scenarios::run(sc, &plant, &ctrl, out, &a.set, a.ideal_current).with_context(|| format!("scenario {}", sc.name))?;
            for (c, (label, _)) in dem_scenarios::CONTROLLERS.iter().enumerate() {
                let point = ["A", "B"][1 - s.disturbed];
                let ratio = match (c, s.coupling_ratio()) {
                    (1, r) if r.is_finite() => format!("{r:.1}x ({point})"),
                    (1, _) => format!("({point} does not move at all under decoupling)"),
                    _ => String::new(),
                };
                println!("{:<10} {:<11} {:>12.3} {:>12.3}   {}", sc.name, label, s.peak[c][0] * 1e6, s.peak[c][1] * 1e6, ratio);
            }
            for f in files {
                println!("           {}", f.display());
            }
        }
    }
    if crossing {
        println!();
        if !a.set.is_empty() {
            println!("(--set does not apply to the crossing and the bridge drop: they run a fixed configuration)");
        }
        run_crossing(out).context("scenario crossing")?;
    }
    if bridge {
        println!();
        run_bridge_drop(out).context("scenario bridge-drop")?;
    }
    Ok(())
}

/// The issue-14 case with both track estimates: CSV, PNG and a summary.
fn run_bridge_drop(out: &Path) -> anyhow::Result<()> {
    use crate::bridge;
    let (summaries, files) = bridge::run_drop(&package::fmu_dir(), out)?;
    println!("bridge-drop: 1 m girder (13.8 Hz, 10 modes, zeta = 2 %), magnet at midspan, controller told the first mode there");
    println!("  {:<62} {:>26} {:>22} {:>20}", "track estimate", "max |gap - set-point| [mm]", "last 0.2 s [mm]", "first contact [s]");
    for (label, s) in &summaries {
        let title = bridge::ESTIMATES.iter().find(|e| e.0 == *label).map(|e| e.1).unwrap_or(label);
        let contact = s.first_contact.map(|t| format!("{t:.4}")).unwrap_or_else(|| "none".into());
        println!("  {:<62} {:>26.3} {:>22.4} {:>20}", title, s.worst * 1e3, s.end * 1e3, contact);
    }
    for f in files {
        println!("  wrote {}", f.display());
    }
    Ok(())
}

/// The crossing: every speed, both controllers; CSV, PNG and a summary.
fn run_crossing(out: &Path) -> anyhow::Result<()> {
    let (summaries, files) = crate::crossing::run_all(&package::fmu_dir(), out)?;
    print_crossing(&summaries, &files);
    Ok(())
}

/// The crossing's summary table and the files written (`simulate crossing`, `maglev crossing`).
pub fn print_crossing(summaries: &[crate::crossing::Summary], files: &[std::path::PathBuf]) {
    println!(
        "{:<24} {:>8} {:>7} {:>22} {:>24} {:>18} {:>8}",
        "crossing", "V [m/s]", "alpha", "max |gap-5mm| [um]", "before entry [um]", "max mid [mm] (DAF)", "stop hit"
    );
    for s in summaries {
        println!(
            "{:<24} {:>8} {:>7.3} {:>22.2} {:>24.4} {:>11.3} ({:.2}) {:>8}",
            s.law.title(),
            s.speed,
            s.alpha,
            s.max_gap_error * 1e6,
            s.gap_error_before * 1e6,
            s.max_mid * 1e3,
            s.amplification,
            if s.touched { "yes" } else { "no" }
        );
    }
    for f in files {
        println!("wrote {}", f.display());
    }
}
