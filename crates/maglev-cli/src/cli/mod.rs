//! The `maglev` command line: one module per subcommand, each with its options (a clap
//! `Args` struct, the only place an option, its default and its help text are written) and
//! the one function that runs it. `src/bin/maglev.rs` parses and dispatches.
//!
//! `maglev help` is clap's help of [`command`] with, after it, the synopsis (one line per
//! subcommand, generated from the same definitions) and the scenarios; docs/cli.md shows
//! that text and the help of every subcommand, and a test checks it is what the command prints.

use anyhow::Context;
use clap::error::{ContextKind, ContextValue, ErrorKind};
use clap::{CommandFactory, FromArgMatches};
use std::ffi::OsString;
use std::path::{Path, PathBuf};

pub mod bench;
pub mod bridge_poles;
pub mod bridge_sweep;
pub mod coupling;
pub mod crossing;
pub mod diagnose;
pub mod fit_force;
pub mod fmu;
pub mod gather;
pub mod interface;
pub mod montecarlo;
pub mod poles;
pub mod simulate;
pub mod ssp;
pub mod static_data;
pub mod sweep;
pub mod synth_record;
pub mod task;

/// maglev — EMS maglev plant and controller FMUs (FMI 2.0 Co-Simulation)
#[derive(clap::Parser, Debug)]
#[command(name = "maglev")]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(clap::Subcommand, Debug)]
pub enum Command {
    /// Build (release) and package every FMU into target/fmu/
    Fmu(fmu::Args),
    /// Run a scenario (or all) through the packaged FMUs: CSV, PNG and the paper's figures
    Simulate(simulate::Args),
    /// Closed-loop poles and Bode identified from the FMUs (ideal loop and as shipped)
    Poles(poles::Args),
    /// Stability chart, track stiffness x loop delay, PD and FL, on all cores or a Slurm job array
    Sweep(sweep::Args),
    /// The bridge loop (controller + plant + GuidewayBeam) linearized through the FMUs: the eigenvalue that crosses
    BridgePoles(bridge_poles::Args),
    /// Stability chart for bridges, girder first-mode frequency x magnet position, FL and PD, on all cores
    BridgeSweep(bridge_sweep::Args),
    /// Least-squares fit of the force laws eq (16), (19), (21) to static data
    FitForce(fit_force::Args),
    /// Static levitation data from the plant FMU (clamped magnet, 26 gaps 3-8 mm)
    StaticData(static_data::Args),
    /// Print the variable table (Markdown) of an FMU
    Interface(interface::Args),
    /// Write an SSP 1.0 archive: plant + controller, or with --beam the crossing
    Ssp(ssp::Args),
    /// Coupling-error table: external girder (GuidewayBeam) against the internal track
    Coupling(coupling::Args),
    /// Time every FMU and the closed loops (C ABI) against pythonfmu/fmpy and scipy
    Bench(bench::Args),
    /// Compare a rig record with a base model, name the missing effect, write the updated FMU
    Diagnose(diagnose::Args),
    /// Generate a closed-loop rig record with a hidden effect (and its truth file)
    SynthRecord(synth_record::Args),
    /// The vehicle-crossing grid: speeds x controllers over the flexible girder
    Crossing(crossing::Args),
    /// Monte Carlo over plant parameters, loop delay and guideway irregularity (seeded)
    Montecarlo(montecarlo::Args),
    /// Run task K or chunk C of a batch plan (what one Slurm array element does)
    Task(task::Args),
    /// Gather a batch plan's results into its outputs (following its Slurm job first)
    Gather(gather::Args),
}

/// `--no-build`, shared by the commands that run the packaged FMUs.
#[derive(clap::Args, Debug, Clone)]
pub struct Build {
    /// Use the FMUs in target/fmu/ as they are (do not build and package them first)
    #[arg(long = "no-build", action = clap::ArgAction::SetFalse)]
    pub build: bool,
}

impl Build {
    /// Build and package every FMU unless `--no-build`.
    pub fn package(&self) -> anyhow::Result<()> {
        if self.build {
            crate::package::package_all().context("packaging the FMUs")?;
        }
        Ok(())
    }
}

/// `--out DIR`, the output directory of the commands that write results.
#[derive(clap::Args, Debug, Clone)]
pub struct OutDir {
    /// Output directory
    #[arg(long = "out", value_name = "DIR", default_value = "results")]
    pub out: PathBuf,
}

/// The packaged FMUs `names` in target/fmu/, after packaging them unless `--no-build`.
pub fn fmus<const N: usize>(build: &Build, names: [&str; N]) -> anyhow::Result<[PathBuf; N]> {
    build.package()?;
    let paths = names.map(crate::package::fmu_path);
    for p in &paths {
        if !p.exists() {
            anyhow::bail!("{} is missing: run `maglev fmu` first", p.display());
        }
    }
    Ok(paths)
}

/// The seed-000 pair: MaglevPlant.fmu and LevitationController.fmu.
pub fn plant_and_controller(build: &Build) -> anyhow::Result<(PathBuf, PathBuf)> {
    let [plant, ctrl] = fmus(build, ["MaglevPlant", "LevitationController"])?;
    Ok((plant, ctrl))
}

/// Write `text` to `path`, creating its directory.
pub fn write(path: &Path, text: &str) -> anyhow::Result<()> {
    if let Some(d) = path.parent() {
        std::fs::create_dir_all(d).with_context(|| format!("creating {}", d.display()))?;
    }
    std::fs::write(path, text).with_context(|| format!("writing {}", path.display()))
}

/// `NAME=VALUE` of `--set` (NAME is `slave.var` for simulate, an effect parameter for
/// synth-record).
pub fn name_value(s: &str) -> Result<(String, f64), String> {
    let (k, v) = s.split_once('=').ok_or_else(|| "expected NAME=VALUE".to_string())?;
    let x: f64 = v.parse().map_err(|_| format!("'{v}' is not a number"))?;
    Ok((k.to_string(), x))
}

/// The command with, after clap's help, the synopsis and the scenarios.
pub fn command() -> clap::Command {
    let mut built = Cli::command();
    built.build();
    Cli::command().after_help(format!("{}\n\n{}", synopsis(&built), scenarios()))
}

/// One line per subcommand, `maglev sweep [--out DIR] [--no-build] [--nk 30] ...`, from the
/// definitions: `<X>` a required argument, `[X]` an optional one, `...` repeatable; an
/// option's value is its value name, or its default where it has no name of its own.
pub fn synopsis(cmd: &clap::Command) -> String {
    let header = cmd.get_styles().get_header();
    let mut s = format!("{}Synopsis:{}", header.render(), header.render_reset());
    for sub in cmd.get_subcommands() {
        s.push_str("\n  ");
        s.push_str(&usage_line(sub));
    }
    s
}

fn usage_line(sub: &clap::Command) -> String {
    let mut parts = vec![format!("maglev {}", sub.get_name())];
    let args = || sub.get_arguments().filter(|a| !a.is_hide_set() && a.get_id() != "help");
    let repeated = |a: &clap::Arg| matches!(a.get_action(), clap::ArgAction::Append) && a.get_value_delimiter().is_none();
    for a in args().filter(|a| a.is_positional()) {
        let many = if repeated(a) { "..." } else { "" };
        let name = value_name(a);
        parts.push(if a.is_required_set() { format!("<{name}>{many}") } else { format!("[{name}]{many}") });
    }
    for a in args().filter(|a| !a.is_positional()) {
        let flag = format!("--{}", a.get_long().unwrap_or_default());
        let item = if !a.get_action().takes_values() {
            flag
        } else {
            let own_name = value_name(a) != a.get_id().as_str().to_uppercase().replace('-', "_");
            let defaults: Vec<String> = a.get_default_values().iter().map(|v| v.to_string_lossy().into_owned()).collect();
            let value = if own_name || defaults.is_empty() { value_name(a) } else { defaults.join(",") };
            format!("{flag} {value}")
        };
        let many = if repeated(a) { "..." } else { "" };
        parts.push(if a.is_required_set() { format!("{item}{many}") } else { format!("[{item}]{many}") });
    }
    parts.join(" ")
}

fn value_name(a: &clap::Arg) -> String {
    a.get_value_names().map(|v| v.join(" ")).unwrap_or_else(|| a.get_id().as_str().to_uppercase().replace('-', "_"))
}

/// The scenarios `maglev simulate` runs, and where the results go.
pub fn scenarios() -> String {
    use crate::{dem_scenarios, scenarios};
    let mut list: Vec<(&str, String)> = scenarios::ALL.iter().map(|s| (s.name, s.description.to_string())).collect();
    list.extend(dem_scenarios::ALL.iter().map(|s| (s.name, s.description.to_string())));
    list.push((
        "crossing",
        format!(
            "The magnet crosses {} simply supported {} m spans (GuidewayBeam, 10 modes) at 10-40 m/s: FL elastic, FL rigid-track, PD",
            crate::crossing::N_SPANS,
            crate::crossing::SPAN
        ),
    ));
    list.push((
        "bridge-drop",
        "The issue-14 case: 1 m girder, 10 modes, magnet at midspan, step and a 0.2 kg drop; model-based vs kinematic track estimate"
            .into(),
    ));
    list.push(("all", "every scenario above".into()));
    let w = list.iter().map(|(n, _)| n.len()).max().unwrap_or(0);
    let header = clap::builder::Styles::default().get_header().to_owned();
    let mut s = format!("{}Scenarios:{}", header.render(), header.render_reset());
    for (name, description) in list {
        s.push_str(&format!("\n  {name:<w$}  {description}"));
    }
    s.push_str(
        "\n\nOutputs go to DIR (default: results/). FMUs in target/fmu/: MaglevPlant, LevitationController (seed 000),\n\
         DemPlant, DemController (seed 001: dem-* scenarios), GuidewayBeam (external girder: crossing, ssp --beam, coupling).",
    );
    s
}

/// Parse the command line; print help (stdout) or a usage error (stderr, exit code 2) and
/// exit when that is all there is to do. No argument is `maglev help`.
pub fn parse_or_exit(args: impl IntoIterator<Item = OsString>) -> Cli {
    let mut args: Vec<OsString> = args.into_iter().collect();
    if args.len() == 1 {
        args.push("help".into());
    }
    let mut cmd = command();
    let parsed = cmd.try_get_matches_from_mut(&args).and_then(|m| Cli::from_arg_matches(&m));
    match parsed {
        Ok(cli) => cli,
        Err(e) => match usage_error(&e, &cmd, &args) {
            Some(text) => {
                eprint!("{text}");
                std::process::exit(2);
            }
            None => e.exit(),
        },
    }
}

/// Unknown commands and arguments, in the words of the `maglev` command: `unknown command
/// 'x'`, `sweep: unknown option '--x'`, `fmu: unexpected argument 'x' (maglev fmu takes none)`.
/// Other errors (and help) are clap's own.
fn usage_error(e: &clap::Error, cmd: &clap::Command, args: &[OsString]) -> Option<String> {
    let string = |kind| match e.get(kind) {
        Some(ContextValue::String(s)) => Some(s.clone()),
        Some(ContextValue::Strings(v)) => v.first().cloned(),
        _ => None,
    };
    let sub = args.get(1).and_then(|a| a.to_str()).and_then(|a| cmd.find_subcommand(a));
    let (message, tip, help) = match e.kind() {
        ErrorKind::InvalidSubcommand => {
            let tip = string(ContextKind::SuggestedSubcommand).map(|s| format!("a similar command exists: '{s}'"));
            (format!("unknown command '{}'", string(ContextKind::InvalidSubcommand)?), tip, "maglev help".to_string())
        }
        ErrorKind::UnknownArgument => {
            let arg = string(ContextKind::InvalidArg)?;
            let tip = string(ContextKind::SuggestedArg).map(|s| format!("a similar argument exists: '{s}'"));
            let message = match sub {
                Some(sub) if sub.get_arguments().all(|a| a.get_id() == "help") => {
                    format!("{0}: unexpected argument '{arg}' (maglev {0} takes none)", sub.get_name())
                }
                Some(sub) if arg.starts_with('-') => format!("{}: unknown option '{arg}'", sub.get_name()),
                Some(sub) => format!("{}: unexpected argument '{arg}'", sub.get_name()),
                None => format!("unknown option '{arg}'"),
            };
            let help = sub.map(|s| format!("maglev {} --help", s.get_name())).unwrap_or_else(|| "maglev help".into());
            (message, tip, help)
        }
        _ => return None,
    };
    let mut text = format!("error: {message}\n");
    if let Some(tip) = tip {
        text.push_str(&format!("\n  tip: {tip}\n"));
    }
    if let Some(ContextValue::StyledStr(usage)) = e.get(ContextKind::Usage) {
        text.push_str(&format!("\n{usage}\n"));
    }
    text.push_str(&format!("\nFor more information, try '{help}'.\n"));
    Some(text)
}

/// Print the error of a subcommand (with its context chain) on stderr.
pub fn report(e: &anyhow::Error) {
    eprintln!("error: {e:#}");
}
