//! `maglev synth-record`: a closed-loop rig record with a hidden effect, in the data logger's
//! format, and its truth file (examples/records/make.sh makes the example records with it).

use crate::diagnose::synth;
use anyhow::Context;
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// The effect hidden in the record (a candidate of diagnose), or none
    #[arg(long, value_name = "NAME|none", default_value_t = synth::Options::default().effect)]
    pub effect: String,
    /// Seed of the effect's parameters and the noise
    #[arg(long, value_name = "N", default_value_t = synth::Options::default().seed)]
    pub seed: u64,
    /// The record to write; the truth goes to FILE.truth.toml beside it
    #[arg(long, value_name = "FILE.csv[.gz]")]
    pub out: PathBuf,
    /// Length of the record [s], 2 to 600
    #[arg(long, value_name = "S", default_value_t = synth::Options::default().duration, value_parser = duration, allow_negative_numbers = true)]
    pub duration: f64,
    /// Model the record is made to be diagnosed against (default: rig-fitted; rig-empirical for flux_leakage on even seeds)
    #[arg(long, value_name = "rig-fitted|rig-empirical")]
    pub base: Option<String>,
    /// The rig's controller: feedback linearization or PD
    #[arg(long, value_name = "fl|pd", default_value = "fl", value_parser = controller)]
    pub controller: synth::Controller,
    /// Fix a parameter of the effect instead of drawing it (repeatable)
    #[arg(long = "set", value_name = "NAME=VALUE", value_parser = super::name_value)]
    pub set: Vec<(String, f64)>,
}

fn duration(s: &str) -> Result<f64, String> {
    let d: f64 = s.parse().map_err(|_| format!("'{s}' is not a number"))?;
    if !(2.0..=600.0).contains(&d) {
        return Err("expected 2 to 600 s".to_string());
    }
    Ok(d)
}

fn controller(s: &str) -> Result<synth::Controller, String> {
    match s {
        "fl" => Ok(synth::Controller::Fl),
        "pd" => Ok(synth::Controller::Pd),
        _ => Err("expected fl or pd".to_string()),
    }
}

pub fn run(a: Args) -> anyhow::Result<()> {
    let o = synth::Options {
        effect: a.effect,
        seed: a.seed,
        duration: a.duration,
        base: a.base,
        controller: a.controller,
        set: a.set,
        ..Default::default()
    };
    let out = a.out;
    let s = synth::synth(&o).map_err(anyhow::Error::msg).context("synth-record")?;
    s.record.write_csv(&out).with_context(|| format!("writing {}", out.display()))?;
    let file = out.file_name().map(|f| f.to_string_lossy().into_owned()).unwrap_or_default();
    let mut truth = format!(
        "# Hidden in {file}: effect = {} {}\n# diagnose against base = {}\n[hidden]\neffect = \"{}\"\nvariant = \"{}\"\nbase = \"{}\"\nseed = {}\ncontroller = \"{}\"\nduration = {:?}\n[hidden.parameters]\n",
        s.effect,
        s.variant,
        s.base_name,
        s.effect,
        s.variant,
        s.base_name,
        o.seed,
        o.controller.name(),
        o.duration
    );
    for (k, v) in &s.effect_params {
        truth.push_str(&format!("{k} = {v:e}\n"));
    }
    let stem = file.strip_suffix(".gz").unwrap_or(&file);
    let truth_path = out.with_file_name(format!("{}.truth.toml", stem.strip_suffix(".csv").unwrap_or(stem)));
    std::fs::write(&truth_path, &truth).with_context(|| format!("writing {}", truth_path.display()))?;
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
