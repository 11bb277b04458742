//! `maglev`: package the FMUs and run the papers' scenarios and analyses through the
//! built-in master.

use maglev_cli::analysis::{fit_force, poles, sweep};
use maglev_cli::{dem_scenarios, package, scenarios};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

fn help() -> String {
    let mut s = String::from(
        "maglev — EMS maglev plant and controller FMUs (FMI 2.0 Co-Simulation)\n\n\
USAGE:\n  maglev fmu                              build (release) and package every FMU into target/fmu/\n  \
maglev simulate <scenario>|all [--out DIR] [--no-build] [--set slave.var=VALUE]... [--ideal-current]\n                                          run a scenario through the packaged FMUs: CSV, PNG, figures\n                                          (--ideal-current: dem-* only, ideal current loop, modes 2 and 3)\n  \
maglev poles [--out DIR] [--no-build]   closed-loop poles and Bode identified from the FMUs (ideal and as shipped)\n  \
maglev sweep [--out DIR] [--no-build] [--nk 30] [--nd 9] [--k-min 2e3] [--k-max 1e5] [--d-max 2e-3] [--t-end 3]\n                                          stability chart track stiffness x loop delay, PD and FL, on all cores\n  \
maglev fit-force --data FILE [--mass KG | F column] [--pole-area M2] [--out DIR]\n                                          least-squares fit of eq (16), (19), (21) to static data (CSV: gap,B,F)\n  \
maglev static-data [--out FILE] [--noise 0.005] [--samples 400] [--seed 1] [--force-model 3] [--no-build]\n                                          static levitation data from the plant FMU (clamped magnet, gaps 3-8 mm)\n  \
maglev ssp [--beam] [--out FILE] [--speed V] [--controller fl|pd] [--csv FILE] [--no-build]\n                                          write an SSP 1.0 archive of plant + controller (lift from the skids)\n                                          or, with --beam, plant + controller + GuidewayBeam (the crossing at V);\n                                          --csv also runs it in the built-in master and writes the trajectory\n  \
maglev coupling [--steps H1,H2,...] [--no-build]\n                                          coupling-error table: external girder vs internal track (README)\n  \
maglev interface <ModelIdentifier>      print the variable table (Markdown) of an FMU\n  \
maglev bench [--steps N] [--quick] [--no-python] [--no-instructions] [--no-build]\n                                          ns per doStep of every FMU (C ABI), real-time factors, vs pythonfmu/fmpy and scipy\n  \
maglev diagnose --data FILE.csv --base rig-empirical|rig-fitted|PARAMS.toml [--out DIR] [--holdout F] [--no-build]\n                                          compare a rig record with a base model, name the missing effect,\n                                          write the updated MaglevPlant.fmu, params.toml, report.json/.md (DIR: diagnosis/)\n  \
maglev synth-record --effect NAME|none --seed N --out FILE.csv[.gz] [--duration S] [--base rig-fitted|rig-empirical] [--controller fl|pd] [--set NAME=VALUE]...\n                                          generate a closed-loop rig record with a hidden effect (printed, and in FILE.truth.toml;\n                                          --set fixes a parameter of the effect instead of drawing it)\n  \
maglev help                             this text\n\nSCENARIOS:\n",
    );
    for sc in scenarios::ALL {
        s.push_str(&format!("  {:<15} {}\n", sc.name, sc.description));
    }
    for sc in dem_scenarios::ALL {
        s.push_str(&format!("  {:<14} {}\n", sc.name, sc.description));
    }
    s.push_str(&format!(
        "  {:<15} {}\n",
        "crossing",
        "The magnet crosses a flexible 1 m girder (GuidewayBeam, 10 modes) at 10, 20, 30, 40 m/s, both controllers: gap and midspan deflection against position"
    ));
    s.push_str("\nOutputs go to DIR (default: results/). FMUs in target/fmu/: MaglevPlant, LevitationController (seed 000), DemPlant, DemController\n(seed 001: dem-* scenarios), GuidewayBeam (external girder: crossing, ssp --beam, coupling).\n");
    s
}

/// Options shared by the commands: `--out`, `--no-build`, `--set`, and `--key value` pairs.
struct Opts {
    out: PathBuf,
    build: bool,
    set: Vec<(String, f64)>,
    kv: Vec<(String, String)>,
    positional: Vec<String>,
}

fn parse(args: &[String], keys: &[&str]) -> Result<Opts, String> {
    let mut o = Opts { out: PathBuf::from("results"), build: true, set: Vec::new(), kv: Vec::new(), positional: Vec::new() };
    let mut it = args.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--out" => o.out = PathBuf::from(it.next().ok_or("--out needs a directory")?),
            "--no-build" => o.build = false,
            "--set" => {
                let kv = it.next().ok_or("--set needs slave.var=VALUE")?;
                let (k, v) = kv.split_once('=').ok_or_else(|| format!("--set {kv}: expected slave.var=VALUE"))?;
                let x: f64 = v.parse().map_err(|_| format!("--set {kv}: '{v}' is not a number"))?;
                o.set.push((k.to_string(), x));
            }
            "--help" | "-h" => return Err(help()),
            s if s.starts_with("--") && keys.contains(&&s[2..]) => {
                let v = it.next().ok_or_else(|| format!("{s} needs a value"))?;
                o.kv.push((s[2..].to_string(), v.clone()));
            }
            s if s.starts_with('-') => return Err(format!("unknown option '{s}'\n\n{}", help())),
            s => o.positional.push(s.to_string()),
        }
    }
    Ok(o)
}

impl Opts {
    fn get<T: std::str::FromStr>(&self, key: &str, default: T) -> Result<T, String> {
        match self.kv.iter().rev().find(|(k, _)| k == key) {
            Some((_, v)) => v.parse().map_err(|_| format!("--{key} {v}: not a valid value")),
            None => Ok(default),
        }
    }
    fn opt(&self, key: &str) -> Option<&str> {
        self.kv.iter().rev().find(|(k, _)| k == key).map(|(_, v)| v.as_str())
    }
}

fn fmus(build: bool) -> Result<(PathBuf, PathBuf), String> {
    if build {
        package::package_all()?;
    }
    let plant = package::fmu_path("MaglevPlant");
    let ctrl = package::fmu_path("LevitationController");
    for p in [&plant, &ctrl] {
        if !p.exists() {
            return Err(format!("{} is missing: run `maglev fmu` first", p.display()));
        }
    }
    Ok((plant, ctrl))
}

fn write(path: &Path, text: &str) -> Result<(), String> {
    if let Some(d) = path.parent() {
        std::fs::create_dir_all(d).map_err(|e| format!("{}: {e}", d.display()))?;
    }
    std::fs::write(path, text).map_err(|e| format!("{}: {e}", path.display()))
}

fn run(args: &[String]) -> Result<(), String> {
    let cmd = args.first().map(String::as_str).unwrap_or("help");
    let rest = if args.is_empty() { &[][..] } else { &args[1..] };
    match cmd {
        "help" | "--help" | "-h" => {
            print!("{}", help());
            Ok(())
        }
        "interface" => {
            let id = args.get(1).ok_or("interface: name a model (MaglevPlant, LevitationController, DemPlant, DemController)")?;
            let spec = maglev_fmu::models::ALL.iter().find(|s| s.model_identifier == id).ok_or_else(|| format!("unknown model '{id}'"))?;
            let iface = fmi2_interface::Interface::from_toml(spec.interface_toml)?;
            print!("{}", iface.markdown_table());
            Ok(())
        }
        "coupling" => {
            // The coupling-error table of the README (plant + one-mode girder vs internal track).
            let mut build = true;
            let mut steps: Vec<f64> = maglev_cli::coupled::TABLE_STEPS.to_vec();
            let mut it = args[1..].iter();
            while let Some(a) = it.next() {
                match a.as_str() {
                    "--no-build" => build = false,
                    "--steps" => {
                        let list = it.next().ok_or("--steps needs a comma-separated list of steps in seconds")?;
                        steps = list
                            .split(',')
                            .map(|x| x.trim().parse::<f64>().map_err(|e| format!("--steps: '{x}': {e}")))
                            .collect::<Result<_, _>>()?;
                        if let Some(bad) = steps.iter().find(|h| !(**h > 0.0 && h.is_finite())) {
                            return Err(format!("--steps: {bad} is not a positive step"));
                        }
                    }
                    s => return Err(format!("coupling: unknown option '{s}' (options: --steps H1,H2,..., --no-build)")),
                }
            }
            if build {
                package::package_all()?;
            }
            let rows = maglev_cli::coupled::coupling_table(&package::fmu_dir(), &steps)?;
            print!("{}", maglev_cli::coupled::coupling_table_markdown(&rows));
            Ok(())
        }
        "fmu" => {
            if let Some(a) = rest.first() {
                return Err(format!("fmu: unexpected argument '{a}' (maglev fmu takes none)"));
            }
            for p in package::package_all()? {
                println!("wrote {}", p.display());
            }
            Ok(())
        }
        "simulate" => {
            let ideal_current = rest.iter().any(|a| a == "--ideal-current");
            let rest: Vec<String> = rest.iter().filter(|a| *a != "--ideal-current").cloned().collect();
            let o = parse(&rest, &[])?;
            if o.positional.len() != 1 {
                return Err(format!("simulate: name one scenario (or 'all')\n\n{}", help()));
            }
            let which = &o.positional[0];
            let crossing = which == "crossing" || which == "all";
            let (list, dem_list): (Vec<&scenarios::Scenario>, Vec<&'static dem_scenarios::DemScenario>) = if which == "all" {
                (scenarios::ALL.iter().collect(), dem_scenarios::ALL.iter().collect())
            } else if which == "crossing" {
                (vec![], vec![])
            } else if let Some(sc) = scenarios::find(which) {
                (vec![sc], vec![])
            } else if let Some(sc) = dem_scenarios::find(which) {
                (vec![], vec![sc])
            } else {
                return Err(format!("unknown scenario '{which}'\n\n{}", help()));
            };
            if ideal_current && !list.is_empty() && dem_list.is_empty() {
                return Err("--ideal-current is only supported for the dem-* scenarios".into());
            }
            let (plant, ctrl) = fmus(o.build)?;
            for sc in list {
                let (figs, csvs) = scenarios::run(sc, &plant, &ctrl, &o.out, &o.set)?;
                print!("{}", scenarios::format_figures(&format!("{}: {}", sc.name, sc.description), &figs));
                for c in csvs {
                    println!("  wrote {}", c.display());
                }
                println!("  wrote {}", o.out.join(format!("{}.png", sc.name)).display());
            }
            let out = o.out.clone();
            let extra = o.set.clone();
            if !dem_list.is_empty() {
                let plant = package::fmu_path("DemPlant");
                let ctrl = package::fmu_path("DemController");
                for p in [&plant, &ctrl] {
                    if !p.exists() {
                        return Err(format!("{} is missing: run `maglev fmu` first", p.display()));
                    }
                }
                println!("\nseed 001: peak |gap - 5 mm| after the disturbance starts [um]");
                if ideal_current {
                    println!("  ideal current loop (plant.ideal_current = true, controller modes 2 and 3)");
                }
                for (k, v) in &extra {
                    println!("  with {k} = {v}");
                }
                println!(
                    "{:<10} {:<11} {:>12} {:>12}   undisturbed point: PID / decoupling",
                    "scenario", "controller", "point A", "point B"
                );
                for sc in dem_list {
                    let (s, files) = dem_scenarios::run(sc, &plant, &ctrl, &out, &extra, ideal_current)?;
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
                run_crossing(&o.out)?;
            }
            Ok(())
        }
        "bench" => {
            let mut o = maglev_cli::bench::Options::default();
            let mut build = true;
            let mut it = args[1..].iter();
            while let Some(a) = it.next() {
                match a.as_str() {
                    "--steps" => o.steps = it.next().and_then(|s| s.parse().ok()).ok_or("--steps needs a number")?,
                    "--quick" => {
                        o.steps = 20_000;
                        o.master_seconds = 2.0;
                        o.python_seconds = 0.2;
                        o.skip_commands = true;
                        o.instructions = false;
                    }
                    "--no-instructions" => o.instructions = false,
                    "--no-python" => o.python = None,
                    "--no-build" => build = false,
                    "--help" | "-h" => {
                        print!("{}", help());
                        return Ok(());
                    }
                    s => return Err(format!("bench: unknown option '{s}'")),
                }
            }
            if build {
                package::package_all()?;
            }
            maglev_cli::bench::run(&o).map(|_| ())
        }
        "poles" => {
            let o = parse(rest, &[])?;
            let (plant, ctrl) = fmus(o.build)?;
            let mut res = Vec::new();
            for cfg in poles::standard_configs() {
                res.push(poles::identify(&cfg, &plant, &ctrl)?);
            }
            let text = poles::report(&res);
            print!("{text}");
            write(&o.out.join("poles.txt"), &text)?;
            poles::plot_bode(&res, &o.out.join("bode.png"))?;
            println!("wrote {} and {}", o.out.join("poles.txt").display(), o.out.join("bode.png").display());
            Ok(())
        }
        "sweep" => {
            let o = parse(rest, &["nk", "nd", "k-min", "k-max", "d-max", "t-end"])?;
            let grid = sweep::Grid::new(
                o.get("k-min", 2e3)?,
                o.get("k-max", 1e5)?,
                o.get("nk", 30)?,
                o.get("d-max", 2e-3)?,
                o.get("nd", 9)?,
                o.get("t-end", 3.0)?,
            )?;
            let (plant, ctrl) = fmus(o.build)?;
            let ctrls = sweep::pd_and_fl();
            let cells = sweep::run(&grid, &ctrls, &plant, &ctrl, true);
            write(&o.out.join("sweep.csv"), &sweep::to_csv(&cells, &ctrls))?;
            sweep::plot(&cells, &grid, &ctrls, &o.out.join("sweep.png"))?;
            for (ci, c) in ctrls.iter().enumerate() {
                println!("{}: lightest stable track per loop delay", c.label);
                for (d, k) in sweep::lightest_stable(&cells, &grid, ci) {
                    match k {
                        Some(k) => println!("  T_delay = {:.2} ms: k_t >= {:.0} N/m", d * 1e3, k),
                        None => println!("  T_delay = {:.2} ms: unstable at every k_t of the grid", d * 1e3),
                    }
                }
                let n = cells.iter().filter(|x| x.controller == ci).count();
                let ns = cells.iter().filter(|x| x.controller == ci && x.stable()).count();
                println!("  {ns} of {n} cells stable");
            }
            println!("wrote {} and {}", o.out.join("sweep.csv").display(), o.out.join("sweep.png").display());
            Ok(())
        }
        "fit-force" => {
            let o = parse(rest, &["data", "mass", "pole-area"])?;
            let data =
                o.opt("data").ok_or("fit-force: give --data FILE (CSV with columns gap [m], B [T], F [N]; or --mass KG for F = m1 g)")?;
            let weight = match o.opt("mass") {
                Some(m) => Some(m.parse::<f64>().map_err(|_| format!("--mass {m}: not a number"))? * maglev_fmu::physics::G),
                None => None,
            };
            let d = fit_force::read_csv(Path::new(data), weight)?;
            let fits = fit_force::fit_all(&d, o.get("pole-area", 0.0019)?)?;
            println!(
                "{} rows from {data}, gaps {:.3}-{:.3} mm",
                d.len(),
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
            let png = o.out.join("fit-force.png");
            fit_force::plot(&d, &fits, &png)?;
            println!("wrote {}", png.display());
            Ok(())
        }
        "static-data" => {
            let o = parse(rest, &["noise", "samples", "seed", "force-model"])?;
            let (plant, _) = fmus(o.build)?;
            let gaps: Vec<f64> = (0..=25).map(|k| 3e-3 + 2e-4 * k as f64).collect();
            let d = fit_force::static_data_from_plant(
                &plant,
                &gaps,
                o.get("samples", 400)?,
                o.get("noise", 0.005)?,
                o.get("force-model", 3)?,
                o.get("seed", 1)?,
            )?;
            let path = o.out.join("static-data.csv");
            let path = match o.positional.first() {
                Some(p) => PathBuf::from(p),
                None => path,
            };
            write(&path, &fit_force::to_csv(&d))?;
            println!("wrote {} ({} rows: 26 gaps 3-8 mm)", path.display(), d.len());
            Ok(())
        }
        "ssp" => run_ssp(&args[1..]),
        "diagnose" => diagnose(&args[1..]),
        "synth-record" => synth_record(&args[1..]),
        other => Err(format!("unknown command '{other}'\n\n{}", help())),
    }
}

/// `maglev simulate crossing`: every speed, both controllers; CSV, PNG and a summary.
fn run_crossing(out: &std::path::Path) -> Result<(), String> {
    use maglev_cli::crossing;
    let (summaries, files) = crossing::run_all(&package::fmu_dir(), out)?;
    println!(
        "{:<24} {:>8} {:>7} {:>22} {:>24} {:>18} {:>8}",
        "crossing", "V [m/s]", "alpha", "max |gap-5mm| [um]", "before entry [um]", "max mid [mm] (DAF)", "stop hit"
    );
    for s in &summaries {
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
    Ok(())
}

/// `maglev ssp`: write an SSP archive (and optionally the built-in master's trajectory).
fn run_ssp(args: &[String]) -> Result<(), String> {
    use maglev_cli::{crossing, ssp};
    let mut beam = false;
    let mut out: Option<PathBuf> = None;
    let mut csv: Option<PathBuf> = None;
    let mut speed: f64 = 20.0;
    let mut law = crossing::Law::FeedbackLinearization;
    let mut build = true;
    let mut it = args.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--beam" => beam = true,
            "--out" => out = Some(PathBuf::from(it.next().ok_or("--out needs a file name")?)),
            "--csv" => csv = Some(PathBuf::from(it.next().ok_or("--csv needs a file name")?)),
            "--speed" => {
                let v = it.next().ok_or("--speed needs a speed in m/s")?;
                speed = v.parse().map_err(|e| format!("--speed '{v}': {e}"))?;
                if !(speed > 0.0 && speed.is_finite()) {
                    return Err(format!("--speed {speed}: the crossing speed must be > 0 m/s"));
                }
            }
            "--controller" => law = crossing::Law::parse(it.next().ok_or("--controller needs fl or pd")?)?,
            "--no-build" => build = false,
            s => return Err(format!("ssp: unknown option '{s}'\n\n{}", help())),
        }
    }
    if !beam && args.iter().any(|a| a == "--speed" || a == "--controller") {
        return Err("ssp: --speed and --controller describe the crossing: add --beam".into());
    }
    let spec = if beam { crossing::spec(speed, law)? } else { ssp::plant_controller_system()? };
    let out = out.unwrap_or_else(|| package::target_dir().join("ssp").join(format!("{}.ssp", spec.name)));
    if build {
        package::package_all()?;
    }
    ssp::write(&spec, &package::fmu_dir(), &out)?;
    println!("wrote {}", out.display());
    if let Some(csv) = csv {
        let record: Vec<&str> = if beam {
            crossing::RECORD.to_vec()
        } else {
            vec!["plant.gap", "plant.z_track", "plant.F_load", "controller.u", "plant.contact"]
        };
        let t = spec.simulate(&package::fmu_dir(), maglev_cli::master::Ordering::Jacobi, &record, |_| maglev_cli::scenarios::Stimulus {
            gap_ref: 0.005,
            ..Default::default()
        })?;
        t.write_csv(&csv)?;
        println!("wrote {}", csv.display());
    }
    Ok(())
}

fn diagnose(args: &[String]) -> Result<(), String> {
    use maglev_cli::diagnose::{self, model::PlantParams, record, report};
    let (mut data, mut base, mut out) = (None, None, PathBuf::from("diagnosis"));
    let mut opts = diagnose::Options { progress: true, ..Default::default() };
    let mut build = true;
    let mut it = args.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--data" => data = Some(PathBuf::from(it.next().ok_or("--data needs a CSV file")?)),
            "--base" => base = Some(it.next().ok_or("--base needs rig-empirical, rig-fitted or PARAMS.toml")?.clone()),
            "--out" => out = PathBuf::from(it.next().ok_or("--out needs a directory")?),
            "--holdout" => opts.holdout = it.next().ok_or("--holdout needs a fraction")?.parse().map_err(|_| "--holdout: not a number")?,
            "--no-build" => build = false,
            "--quiet" => opts.progress = false,
            "--help" | "-h" => {
                print!("{}", help());
                return Ok(());
            }
            s => return Err(format!("diagnose: unknown argument '{s}'\n\n{}", help())),
        }
    }
    let data = data.ok_or("diagnose: --data FILE.csv is required")?;
    let base_label = base.ok_or("diagnose: --base rig-empirical|rig-fitted|PARAMS.toml is required")?;
    let base = PlantParams::base(&base_label)?;
    let t0 = std::time::Instant::now();
    let rec = record::read(&data)?;
    let d = diagnose::shoot::Data::new(&rec);
    eprintln!(
        "{}: {} samples at {} Hz, {:.1} s; channels {}",
        data.display(),
        rec.len(),
        format!("{:.6}", 1.0 / rec.dt).trim_end_matches('0').trim_end_matches('.'),
        rec.duration(),
        d.channels.iter().map(|c| c.name()).collect::<Vec<_>>().join(", ")
    );
    let diag = diagnose::diagnose(&rec, &base, &opts)?;
    let files = report::write_all(&diag, &d, &base_label, &out, report::FmuSource::Build { build })?;
    println!("effect: {}", diag.effect);
    println!("reason: {}", diag.reason);
    if let Some(i) = diag.chosen {
        for p in &diag.candidates[i].params {
            println!("  {} = {:e} {} (standard error {:.2e})", p.name, p.value, p.unit, p.se);
        }
    }
    println!(
        "held-out NRMSE of {}: {:.4} (base) -> {:.4} (updated); all channels: {:.4} -> {:.4}; residual/noise {:.3} -> {:.3}",
        diag.nrmse_channel.name(),
        diag.nrmse_before,
        diag.nrmse_after,
        diag.nrmse_mean_before,
        diag.nrmse_mean_after,
        diag.base_rho_holdout,
        diag.rho_holdout_after()
    );
    println!("{:<32} {:>9} {:>10} {:>8} {:>10} {:>10} {:>7}", "candidate", "rho hold", "dBIC", "rho fit", "NRMSE", "mean NRMSE", "time");
    for c in &diag.candidates {
        println!(
            "{:<32} {:>9.3} {:>10.0} {:>8.3} {:>10.5} {:>10.5} {:>6.1}s",
            c.label(),
            c.rho_holdout,
            c.delta_bic,
            c.rho_fit,
            c.nrmse_holdout,
            c.nrmse_mean_holdout,
            c.seconds
        );
    }
    for f in files {
        println!("wrote {}", f.display());
    }
    println!("run time {:.1} s", t0.elapsed().as_secs_f64());
    Ok(())
}

fn synth_record(args: &[String]) -> Result<(), String> {
    use maglev_cli::diagnose::synth;
    let mut o = synth::Options::default();
    let mut out = None;
    let mut it = args.iter();
    while let Some(a) = it.next() {
        let mut val = |what: &str| it.next().cloned().ok_or(format!("{a} needs {what}"));
        match a.as_str() {
            "--effect" => o.effect = val("an effect name or none")?,
            "--seed" => o.seed = val("a number")?.parse().map_err(|_| "--seed: not an integer")?,
            "--duration" => o.duration = val("seconds")?.parse().map_err(|_| "--duration: not a number")?,
            "--base" => o.base = Some(val("rig-fitted or rig-empirical")?),
            "--controller" => {
                o.controller = match val("fl or pd")?.as_str() {
                    "fl" => synth::Controller::Fl,
                    "pd" => synth::Controller::Pd,
                    c => return Err(format!("--controller {c}: expected fl or pd")),
                }
            }
            "--out" => out = Some(PathBuf::from(val("a CSV file")?)),
            "--set" => {
                let kv = val("NAME=VALUE")?;
                let (k, v) = kv.split_once('=').ok_or_else(|| format!("--set {kv}: expected NAME=VALUE"))?;
                let x: f64 = v.parse().map_err(|_| format!("--set {kv}: '{v}' is not a number"))?;
                o.set.push((k.to_string(), x));
            }
            s => return Err(format!("synth-record: unknown argument '{s}'\n\n{}", help())),
        }
    }
    let out = out.ok_or("synth-record: --out FILE.csv is required")?;
    if !(o.duration >= 2.0 && o.duration <= 600.0) {
        return Err(format!("--duration {}: expected 2 to 600 s", o.duration));
    }
    let s = synth::synth(&o)?;
    s.record.write_csv(&out)?;
    let file = out.file_name().map(|f| f.to_string_lossy().into_owned()).unwrap_or_default();
    let mut truth = format!("# Hidden in {file}: effect = {} {}\n# diagnose against base = {}\n[hidden]\neffect = \"{}\"\nvariant = \"{}\"\nbase = \"{}\"\nseed = {}\ncontroller = \"{}\"\nduration = {:?}\n[hidden.parameters]\n", s.effect, s.variant, s.base_name, s.effect, s.variant, s.base_name, o.seed, o.controller.name(), o.duration);
    for (k, v) in &s.effect_params {
        truth.push_str(&format!("{k} = {v:e}\n"));
    }
    let stem = file.strip_suffix(".gz").unwrap_or(&file);
    let truth_path = out.with_file_name(format!("{}.truth.toml", stem.strip_suffix(".csv").unwrap_or(stem)));
    std::fs::write(&truth_path, &truth).map_err(|e| format!("{}: {e}", truth_path.display()))?;
    println!(
        "wrote {} ({} samples, {:.1} s); hidden: {} {} {:?} (draw {}); diagnose against --base {}",
        out.display(),
        s.record.len(),
        s.record.duration(),
        s.effect,
        s.variant,
        s.effect_params,
        s.attempts,
        s.base_name
    );
    println!("wrote {}", truth_path.display());
    Ok(())
}

fn main() -> ExitCode {
    // Output piped into `head` and the like: end quietly when the reader goes away, as Unix
    // tools do, instead of panicking on the failed print (Rust ignores SIGPIPE by default).
    // SAFETY: restoring a signal's default disposition at start-up, before any thread exists.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    let args: Vec<String> = std::env::args().skip(1).collect();
    match run(&args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}
