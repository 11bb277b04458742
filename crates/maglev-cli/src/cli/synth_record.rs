//! `maglev synth-record`: a closed-loop rig record with a hidden effect, in the data logger's
//! format, and its truth file (examples/records/make.sh makes the example records with it).

use crate::diagnose::synth;
use anyhow::Context;
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// The effect hidden in the record (a candidate of diagnose), several joined by + (flux_leakage+sensor_delay), or none
    #[arg(long, value_name = "NAME[+NAME]|none", default_value_t = synth::Options::default().effect)]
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
    /// The rig's firmware: feedback linearization with the rig's settings, a slow PD, the seed-000 PD (kp 4e4, kd 283), FL with this project's shipped settings
    #[arg(long, value_name = "fl|pd|pd-fast|fl-shipped", default_value = "fl", value_parser = controller)]
    pub controller: synth::Controller,
    /// The logger's rate [Hz]; the control runs at 10 kHz (1000, 2000, 2500, 5000 or 10000)
    #[arg(long, value_name = "HZ", default_value_t = 1e4)]
    pub rate: f64,
    /// Sensor noise low-pass filtered at this corner frequency [Hz] (first order, same standard deviations); default white
    #[arg(long, value_name = "HZ")]
    pub noise_corner: Option<f64>,
    /// Leave an optional channel out of the record (F_track, a_magnet, z_track, v_track; repeatable)
    #[arg(long = "drop", value_name = "CHANNEL")]
    pub drop: Vec<String>,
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
    synth::Controller::from_name(s).ok_or_else(|| "expected fl, pd, pd-fast or fl-shipped".to_string())
}

pub fn run(a: Args) -> anyhow::Result<()> {
    let o = synth::Options {
        effect: a.effect,
        seed: a.seed,
        duration: a.duration,
        base: a.base,
        controller: a.controller,
        set: a.set,
        noise_corner: a.noise_corner,
        logger: synth::DataLogger { rate: a.rate, drop: a.drop },
        ..Default::default()
    };
    let out = a.out;
    let s = synth::synth(&o).map_err(anyhow::Error::msg).context("synth-record")?;
    s.record.write_csv(&out).with_context(|| format!("writing {}", out.display()))?;
    let file = out.file_name().map(|f| f.to_string_lossy().into_owned()).unwrap_or_default();
    let mut truth = format!(
        "# Hidden in {file}: effect = {} {}\n# diagnose against base = {}\n[hidden]\neffect = \"{}\"\nvariant = \"{}\"\nbase = \"{}\"\nseed = {}\ncontroller = \"{}\"\nduration = {:?}\n",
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
    // What the logger did, where it is not the default (10 kHz, white noise, every channel).
    if o.logger.rate != 1e4 {
        truth.push_str(&format!("rate = {:?}\n", o.logger.rate));
    }
    if let Some(fc) = o.noise_corner {
        truth.push_str(&format!("noise_corner = {fc:?}\n"));
    }
    if !o.logger.drop.is_empty() {
        truth.push_str(&format!("dropped = {:?}\n", o.logger.drop));
    }
    truth.push_str("[hidden.parameters]\n");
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
