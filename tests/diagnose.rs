//! The diagnosis workflow end to end: generated records with a hidden effect (the acceptance
//! matrix), the two example records of ../shared/data, bad input, and the updated FMU.
mod common;

use maglev_cli::diagnose::{self, candidates::EFFECTS, model::PlantParams, record, shoot, synth};
use rayon::prelude::*;
use std::path::{Path, PathBuf};
use std::process::Command;

/// Length of the generated test records [s] (the excitation is scaled to it).
const DURATION: f64 = 8.0;

struct Outcome {
    effect: &'static str,
    seed: u64,
    controller: synth::Controller,
    variant: String,
    answer: String,
    nrmse_before: f64,
    nrmse_after: f64,
    channel: &'static str,
    /// (parameter, true, fitted)
    params: Vec<(String, f64, f64)>,
    /// Effects named.
    n_effects: usize,
    second: String,
}

fn run_case(effect: &'static str, seed: u64, controller: synth::Controller, disturbance: Option<(f64, f64)>) -> Outcome {
    let o = synth::Options { effect: effect.into(), seed, duration: DURATION, controller, disturbance, ..Default::default() };
    let s = synth::synth(&o).unwrap_or_else(|e| panic!("{effect} seed {seed}: {e}"));
    let dg = diagnose::diagnose(&s.record, &s.base, &diagnose::Options::default()).unwrap_or_else(|e| panic!("{effect} seed {seed}: {e}"));
    let fitted: Vec<_> = dg.effects.iter().flat_map(|e| e.params.iter().cloned()).collect();
    let params = s
        .effect_params
        .iter()
        .filter(|(k, _)| k.as_str() != "force_model")
        .map(|(k, v)| (k.clone(), *v, fitted.iter().find(|p| &p.name == k).map_or(f64::NAN, |p| p.value)))
        .collect();
    // The runner-up, or the further effects the forward selection added.
    let second = if dg.effects.len() > 1 {
        format!("also: {}", dg.effects[1..].iter().map(|e| e.label()).collect::<Vec<_>>().join(" + "))
    } else {
        dg.candidates.iter().find(|c| c.effect != dg.effect).map(|c| format!("{} {:.2}", c.label(), c.rho_holdout)).unwrap_or_default()
    };
    Outcome {
        effect,
        seed,
        controller,
        variant: s.variant,
        answer: dg.effect.clone(),
        nrmse_before: dg.nrmse_before,
        nrmse_after: dg.nrmse_after,
        channel: dg.nrmse_channel.name(),
        params,
        n_effects: dg.effects.len(),
        second,
    }
}

/// 3 cases of every effect of the library and 5 without an effect, generated closed loop with
/// random effect sizes; the workflow is told only the base model.
#[test]
fn generated_records_name_the_hidden_effect() {
    let mut cases: Vec<(&'static str, u64, synth::Controller)> = Vec::new();
    for e in EFFECTS.into_iter().filter(|e| !SENSOR_EFFECTS.iter().any(|(s, _)| s == e)) {
        for seed in 1..=3 {
            cases.push((e, seed, synth::Controller::Fl));
        }
    }
    for seed in 1..=5 {
        cases.push(("none", seed, if seed <= 3 { synth::Controller::Fl } else { synth::Controller::Pd }));
    }
    let out: Vec<Outcome> = cases.par_iter().map(|&(e, s, c)| run_case(e, s, c, None)).collect();
    println!(
        "{:<20} {:>4} {:>3} {:<22} {:<20} {:<9} {:>9} {:>9} {:>6}  parameters (true / fitted)   runner-up",
        "effect", "seed", "ctl", "variant", "answer", "channel", "NRMSE0", "NRMSE1", "ratio"
    );
    for o in &out {
        let ps: Vec<String> = o.params.iter().map(|(k, t, f)| format!("{k} {t:.4e}/{f:.4e}")).collect();
        println!(
            "{:<20} {:>4} {:>3} {:<22} {:<20} {:<9} {:>9.5} {:>9.5} {:>6.1}  {}   {}",
            o.effect,
            o.seed,
            o.controller.name(),
            o.variant,
            o.answer,
            o.channel,
            o.nrmse_before,
            o.nrmse_after,
            o.nrmse_before / o.nrmse_after,
            ps.join(", "),
            o.second
        );
    }
    let with: Vec<&Outcome> = out.iter().filter(|o| o.effect != "none").collect();
    let named: Vec<&&Outcome> = with.iter().filter(|o| o.answer == o.effect).collect();
    let rate = named.len() as f64 / with.len() as f64;
    println!("identification: {}/{} = {:.1} %", named.len(), with.len(), 100.0 * rate);
    assert!(rate >= 0.9, "named the right effect in {}/{} cases", named.len(), with.len());
    // One effect hidden, one named: the forward selection adds nothing to it.
    for o in &named {
        assert!(o.n_effects == 1, "{} seed {}: named {} effects ({})", o.effect, o.seed, o.n_effects, o.second);
    }
    for o in out.iter().filter(|o| o.effect == "none") {
        assert_eq!(o.answer, "none", "none case seed {} ({}) was named {}", o.seed, o.controller.name(), o.answer);
    }
    for o in &named {
        assert!(
            o.nrmse_after <= o.nrmse_before / 3.0,
            "{} seed {}: held-out NRMSE of {} {:.5} -> {:.5}, not a third",
            o.effect,
            o.seed,
            o.channel,
            o.nrmse_before,
            o.nrmse_after
        );
    }
    // The one-parameter effects come back at their true size.
    for o in named.iter().filter(|o| o.params.len() == 1) {
        let (k, t, f) = &o.params[0];
        assert!(((f - t) / t).abs() < 0.1, "{} seed {}: {k} fitted {f:e}, true {t:e}", o.effect, o.seed);
    }
}

/// Two effects at once: the forward selection names both (in either order) with their
/// parameters near the truth, and the updated model (params.toml, the re-packaged FMU) carries both.
#[test]
fn several_effects_are_named_with_their_parameters() {
    let cases = [("flux_leakage+sensor_delay", 3), ("sensor_bias+coil_resistance", 3), ("magnetic_saturation+mass_offset", 1)];
    let out: Vec<_> = cases
        .par_iter()
        .map(|&(e, seed)| {
            let o = synth::Options { effect: e.into(), seed, duration: DURATION, ..Default::default() };
            let (s, dg) = synth_diagnosed(&o);
            (e, s, dg)
        })
        .collect();
    for (e, s, dg) in &out {
        let named: Vec<&str> = dg.effects.iter().map(|x| x.effect).collect();
        println!("{e}: {} ({}); held-out rho {:.2} -> {:.2}", dg.effect, named.join(" + "), dg.base_rho_holdout, dg.rho_holdout_after());
        let mut want: Vec<&str> = e.split('+').collect();
        let mut got = named.clone();
        want.sort();
        got.sort();
        assert_eq!(got, want, "{e}: named {named:?} ({})", dg.reason);
        for (k, t) in s.effect_params.iter().filter(|(k, _)| k.as_str() != "force_model") {
            let p = dg.effects.iter().flat_map(|x| x.params.iter()).find(|p| &p.name == k).unwrap_or_else(|| panic!("{e}: {k} not fitted"));
            println!("  {k}: true {t:.5e}, fitted {:.5e} ± {:.2e}", p.value, p.se);
            assert!((p.value - t).abs() < 5.0 * p.se + 0.02 * t.abs(), "{e}: {k} fitted {:e} ± {:e}, true {t:e}", p.value, p.se);
        }
        for x in &dg.effects {
            for p in &x.params {
                assert_eq!(dg.updated.get(&p.name), p.value, "{e}: the updated model's {} is not the fitted one", p.name);
            }
        }
    }
}

/// Records without the channels a real rig does not log. Without `F_track` the weight dropped
/// on the track near the end is a disturbance the record does not contain: it must not be
/// named as an effect of the plant (the effect-free record is `none`, the sensor bias is named
/// at its size, and the report lists the windows left out around the drop). Without the track
/// states and the accelerometer (only gap, flux, current and voltage) the track model stands
/// in for them and a core-reluctance change is found at its size. Without the track states a
/// stiffer track (seed 9: k_t × 1.33) is found at its size from the gap and the accelerometer,
/// the windows tied to the track model driven by the measured force (at 10 kHz; below, a
/// known limit, docs/diagnosis.md).
#[test]
fn records_without_the_channels_a_rig_does_not_log() {
    let cases: [(&str, u64, &[&str]); 4] = [
        ("none", 2, &["F_track"]),
        ("sensor_bias", 2, &["F_track"]),
        ("core_reluctance", 2, &["z_track", "v_track", "a_magnet"]),
        ("track_flexibility", 9, &["z_track", "v_track"]),
    ];
    let out: Vec<_> = cases
        .par_iter()
        .map(|&(e, seed, drop)| {
            let logger = synth::DataLogger { drop: drop.iter().map(|c| c.to_string()).collect(), ..Default::default() };
            let o = synth::Options { effect: e.into(), seed, duration: DURATION, logger, ..Default::default() };
            let (s, dg) = synth_diagnosed(&o);
            (e, drop, s, dg)
        })
        .collect();
    for (e, drop, s, dg) in &out {
        println!("{e} without {drop:?}: {} ({}); excluded {:?}", dg.effect, dg.reason, dg.excluded);
        assert!(drop.iter().all(|c| s.record.columns().iter().all(|n| n != c)), "{e}: {drop:?} still in the record");
        assert_eq!(&dg.effect, e, "{e} without {drop:?}: {}", dg.reason);
        if drop.contains(&"F_track") {
            // The weight lands at 11.2/12 of the record: the windows left out are there.
            let t_drop = DURATION * 11.2 / 12.0;
            assert!(!dg.excluded.is_empty(), "{e}: no window left out around the drop at {t_drop:.2} s");
            for &(a, b) in &dg.excluded {
                assert!(b > t_drop - 0.05 && a < DURATION, "{e}: left out {a:.3}-{b:.3} s, the weight lands at {t_drop:.2} s");
            }
        }
        for (name, t) in &s.effect_params {
            let f = dg.effects[0].params.iter().find(|p| &p.name == name).unwrap_or_else(|| panic!("{e}: {name} not fitted")).value;
            assert!(((f - t) / t).abs() < 0.02, "{e} without {drop:?}: {name} fitted {f:e}, true {t:e}");
        }
    }
}

/// A rig's own log: neither the track states nor the weight's force (seed 000: the track is
/// not measured; nobody logs a dropped weight's force). The weight lands at 11.2/12 of the
/// record and stays on the track: its aftermath (the track's load and mass) is as unlogged as
/// its impact, so the held-out part ends where the impact stands out (a stiffer track was named
/// on effect-free records of every firmware below 10 kHz and of the shipped FL at 10 kHz; the
/// others came back `unexplained` at held-out ρ 1.2–1.4). Effect-free records of the four
/// firmwares at 1, 2, 5 and 10 kHz, white or coloured noise, are `none`; effects are named at
/// their size.
#[test]
fn a_rig_log_without_the_track_states_and_the_weights_force() {
    use synth::Controller::{Fl, FlShipped, Pd, PdFast};
    let cases: [(&str, u64, synth::Controller, f64, Option<f64>); 11] = [
        ("none", 41, Fl, 5e3, None),
        ("none", 42, Fl, 2e3, Some(500.0)),
        ("none", 41, Pd, 5e3, Some(500.0)),
        ("none", 42, Pd, 1e3, None),
        ("none", 41, PdFast, 2e3, None),
        ("none", 42, FlShipped, 1e3, None),
        ("none", 41, FlShipped, 1e4, Some(500.0)),
        ("none", 42, FlShipped, 2e3, None),
        ("sensor_bias", 101, Fl, 1e4, None),
        ("core_reluctance", 102, Pd, 5e3, Some(500.0)),
        ("flux_leakage", 103, FlShipped, 2e3, None),
    ];
    let drop = ["z_track", "v_track", "F_track"];
    let out: Vec<_> = cases
        .par_iter()
        .map(|&(effect, seed, controller, rate, noise_corner)| {
            let o = rig_log(effect, seed, controller, rate, noise_corner, &drop);
            (o.duration, synth_diagnosed(&o))
        })
        .collect();
    let mut wrong = Vec::new();
    for (&(effect, seed, controller, rate, corner), (duration, (s, dg))) in cases.iter().zip(&out) {
        let what = format!("{effect} seed {seed} {controller:?} {rate} Hz noise corner {corner:?}");
        println!("{what}: {} ({}); truth {:?}; excluded {:?}", dg.effect, dg.reason, s.effect_params, dg.excluded);
        let t_drop = duration * 11.2 / 12.0;
        match dg.excluded.last() {
            Some(&(a, b)) if (a - t_drop).abs() < 0.1 && b > duration - 0.05 => {}
            last => wrong.push(format!("{what}: left out last {last:?}, not the weight's landing at {t_drop:.2} s to the end")),
        }
        if dg.effect != effect {
            wrong.push(format!("{what}: {} ({})", dg.effect, dg.reason));
            continue;
        }
        params_within(&what, &s.effect_params, dg, 0.02, &mut wrong);
    }
    assert!(wrong.is_empty(), "{}", wrong.join("\n"));
}

/// Without the track states the track estimate starts from the static deflection under the
/// first sample's force; a record that starts with the track in motion (an effect-free record
/// cut 10 ms after its first gap step, the track away from its deflection and moving, as the
/// record's own track channels show before they are dropped) is still `none`.
#[test]
fn a_record_that_starts_with_the_track_in_motion() {
    let o = synth::Options { effect: "none".into(), seed: 5, duration: DURATION + 2.0, ..Default::default() };
    let s = synth::synth(&o).unwrap();
    let r = &s.record;
    let step = r.gap_ref.iter().position(|g| *g != r.gap_ref[0]).expect("a gap step");
    let cut = step + (0.01 / r.dt).round() as usize;
    let (z, v) = (r.z_track.as_ref().unwrap(), r.v_track.as_ref().unwrap());
    // The track before the step: at rest at its deflection.
    let rest = z[step - 1000..step].iter().sum::<f64>() / 1000.0;
    let moving = |k: usize| (z[k] - rest).abs() > 20e-6 && v[k].abs() > 2e-3;
    assert!(moving(cut), "at the cut the track is {:.1} um from rest at {:.2} mm/s", (z[cut] - rest) * 1e6, v[cut] * 1e3);
    let from = |x: &Vec<f64>| x[cut..].to_vec();
    let t0 = r.time[cut];
    let rec = record::Record {
        source: r.source.clone(),
        dt: r.dt,
        time: r.time[cut..].iter().map(|t| t - t0).collect(),
        gap_ref: from(&r.gap_ref),
        u: from(&r.u),
        gap: from(&r.gap),
        b: from(&r.b),
        i: from(&r.i),
        f_track: r.f_track.as_ref().map(from),
        a_magnet: r.a_magnet.as_ref().map(from),
        z_track: None,
        v_track: None,
    };
    let dg = diagnose::diagnose(&rec, &s.base, &diagnose::Options::default()).unwrap();
    println!("starting {:.3} s after the gap step, track in motion: {} ({})", (cut - step) as f64 * r.dt, dg.effect, dg.reason);
    assert_eq!(dg.effect, "none", "{}", dg.reason);
}

/// Two ways one-effect-at-a-time goes astray, each on a record of the random-conditions matrix
/// (docs/diagnosis.md): a weight that stays on the track after its impact, on a record without
/// `F_track` (a payload at 1 kHz under FL: the weight lands at 11.2/12 of the 25 s record and
/// must be left out to the end, the payload found at its size), and effects that stood in for
/// a missing one during the forward selection (a saturation + payload pair without the track
/// states, first named gap-sensor gain + force law + saturation: the revision must end at the
/// pair, with the payload swapped in, both within 3 %).
#[test]
fn a_weight_that_stays_and_effects_that_stood_in() {
    use synth::Controller::{Fl, Pd};
    // (effect, seed, firmware, logger rate, channels left out, duration)
    type Case = (&'static str, u64, synth::Controller, f64, &'static [&'static str], f64);
    let cases: [Case; 2] = [
        ("mass_offset", 114, Fl, 1e3, &["F_track"], 25.0),
        ("magnetic_saturation+mass_offset", 132, Pd, 5e3, &["z_track", "v_track"], 11.0),
    ];
    let out: Vec<_> = cases
        .par_iter()
        .map(|&(e, seed, controller, rate, drop, duration)| {
            let logger = synth::DataLogger { rate, drop: drop.iter().map(|c| c.to_string()).collect() };
            let o =
                synth::Options { effect: e.into(), seed, duration, controller, noise_corner: Some(300.0), logger, ..Default::default() };
            let (s, dg) = synth_diagnosed(&o);
            (e, duration, s, dg)
        })
        .collect();
    for (e, duration, s, dg) in &out {
        let revised: Vec<String> = dg.revisions.iter().map(|r| r.describe()).collect();
        println!("{e}: {} ({}); excluded {:?}; revised {revised:?}", dg.effects_label(), dg.reason, dg.excluded);
        let mut named: Vec<&str> = dg.effects.iter().map(|x| x.effect).collect();
        named.sort();
        let mut hidden: Vec<&str> = e.split('+').collect();
        hidden.sort();
        assert_eq!(named, hidden, "{e}: {}", dg.reason);
        for (name, t) in &s.effect_params {
            let f = dg.effects.iter().flat_map(|x| &x.params).find(|p| &p.name == name).map(|p| p.value);
            let f = f.unwrap_or_else(|| panic!("{e}: {name} not fitted"));
            assert!(((f - t) / t).abs() < 0.03, "{e}: {name} fitted {f:e}, true {t:e}");
        }
        if s.record.f_track_applied().is_none() {
            let t_drop = duration * 11.2 / 12.0;
            let &(a, b) = dg.excluded.last().unwrap_or_else(|| panic!("{e}: nothing left out"));
            assert!(
                (a - t_drop).abs() < 0.05 && b >= duration - 0.01,
                "{e}: left out {a:.3}-{b:.3} s, the weight lands at {t_drop:.2} s and stays"
            );
        } else {
            assert!(
                dg.revisions.iter().any(|r| r.into.as_deref() == Some("mass_offset")),
                "{e}: the payload was not swapped in: {revised:?}"
            );
        }
    }
}

/// The sensor and amplifier effects of issue 15 with the stated tolerance of the effect's
/// size (the parameter's departure from ideal: the bias, offset or lag itself, gain − 1).
const SENSOR_EFFECTS: [(&str, f64); 6] = [
    ("accel_bias", 0.05),
    ("accel_gain", 0.05),
    ("hall_gain", 0.05),
    ("hall_offset", 0.05),
    ("gap_sensor_gain", 0.05),
    ("amplifier_lag", 0.05),
];

/// One generated record of each sensor and amplifier effect (FL firmware, 8 s, seed 1, random
/// size): the effect is named, its parameter comes back within the stated tolerance of its
/// size, and the held-out NRMSE shrinks to a third.
#[test]
fn generated_records_name_the_sensor_and_amplifier_effects() {
    let out: Vec<_> = SENSOR_EFFECTS
        .par_iter()
        .map(|&(effect, tol)| {
            let o = synth::Options { effect: effect.into(), seed: 1, duration: DURATION, ..Default::default() };
            let s = synth::synth(&o).unwrap_or_else(|e| panic!("{effect}: {e}"));
            let t0 = std::time::Instant::now();
            let dg = diagnose::diagnose(&s.record, &s.base, &diagnose::Options::default()).unwrap_or_else(|e| panic!("{effect}: {e}"));
            (effect, tol, s, dg, t0.elapsed().as_secs_f64())
        })
        .collect();
    for (effect, tol, s, dg, secs) in &out {
        let (name, truth) = s.effect_params.iter().next().expect("one parameter");
        let ideal = if name.ends_with("gain") { 1.0 } else { 0.0 };
        let fitted = dg.effects.first().and_then(|e| e.params.iter().find(|p| &p.name == name).cloned());
        let runner_up = dg.candidates.iter().find(|c| c.effect != dg.effect).map(|c| format!("{} {:.2}", c.label(), c.rho_holdout));
        println!(
            "{effect:<16} -> {:<16} {name} true {truth:.6e} fitted {} | NRMSE {:.4} -> {:.4} | runner-up {} | {secs:.1} s",
            dg.effect,
            fitted.as_ref().map_or("-".into(), |p| format!("{:.6e} ± {:.2e} ({:+.1} se)", p.value, p.se, (p.value - truth) / p.se)),
            dg.nrmse_before,
            dg.nrmse_after,
            runner_up.unwrap_or_default()
        );
        assert_eq!(dg.effect, *effect, "{effect}: named {} ({})", dg.effect, dg.reason);
        let f = fitted.expect("the named effect's parameter").value;
        let size = truth - ideal;
        assert!(((f - truth) / size).abs() < *tol, "{effect}: {name} fitted {f:e}, true {truth:e} (size {size:e}, tolerance {tol})");
        assert!(dg.nrmse_after <= dg.nrmse_before / 3.0, "{effect}: NRMSE {:.5} -> {:.5}", dg.nrmse_before, dg.nrmse_after);
    }
}

/// Records shaped like a real rig's logs: sensor noise low-pass filtered (coloured), loggers
/// from 1 to 10 kHz (the control at 10 kHz), firmwares other than the one the library was
/// built on (the seed-000 fast PD through the flux loop, a slow PD, FL with other flux-loop and
/// track-estimate settings), channels left out. Each names its hidden effect, or `none`.
/// (Not here, a known limit, docs/diagnosis.md: the shipped FL firmware logged below 10 kHz.)
#[test]
fn rig_like_records_coloured_noise_any_rate_any_firmware() {
    use synth::Controller::{Fl, FlShipped, Pd, PdFast};
    struct Case {
        effect: &'static str,
        seed: u64,
        controller: synth::Controller,
        rate: f64,
        corner: Option<f64>,
        drop: &'static [&'static str],
        set: &'static [(&'static str, f64)],
    }
    let c = |effect, seed, controller, rate, corner, drop, set| Case { effect, seed, controller, rate, corner, drop, set };
    let cases = [
        c("none", 1, PdFast, 1e4, Some(300.0), &["z_track", "v_track"][..], &[][..]),
        c("none", 2, Fl, 2e3, Some(300.0), &[][..], &[][..]),
        c("none", 3, FlShipped, 1e4, Some(500.0), &["F_track"][..], &[][..]),
        c("none", 4, Pd, 2.5e3, Some(300.0), &["a_magnet"][..], &[][..]),
        c("sensor_delay", 1, Fl, 1e4, Some(300.0), &[][..], &[("gap_sensor_delay", 5e-4)][..]),
        c("core_reluctance", 1, PdFast, 1e4, Some(300.0), &[][..], &[][..]),
        c("flux_leakage", 1, Fl, 2e3, Some(300.0), &[][..], &[][..]),
        c("sensor_bias", 2, Fl, 5e3, None, &[][..], &[][..]),
        c("sensor_bias", 3, FlShipped, 1e4, Some(300.0), &[][..], &[][..]),
        c("coil_resistance", 1, Pd, 1e3, None, &[][..], &[][..]),
        c("mass_offset", 2, FlShipped, 1e4, Some(500.0), &["F_track"][..], &[][..]),
    ];
    let out: Vec<_> = cases
        .par_iter()
        .map(|k| {
            let logger = synth::DataLogger { rate: k.rate, drop: k.drop.iter().map(|c| c.to_string()).collect() };
            let o = synth::Options {
                effect: k.effect.into(),
                seed: k.seed,
                duration: DURATION,
                controller: k.controller,
                noise_corner: k.corner,
                logger,
                set: k.set.iter().map(|(n, v)| (n.to_string(), *v)).collect(),
                ..Default::default()
            };
            synth_diagnosed(&o)
        })
        .collect();
    let mut wrong = Vec::new();
    for (k, (s, dg)) in cases.iter().zip(&out) {
        let what = format!("{} seed {} {} {} Hz corner {:?} without {:?}", k.effect, k.seed, k.controller.name(), k.rate, k.corner, k.drop);
        let ps: Vec<String> = dg.effects.iter().flat_map(|e| e.params.iter()).map(|p| format!("{} {:.4e}", p.name, p.value)).collect();
        println!(
            "{what}: {} [{}] (truth {:?}); rho {:.2} -> {:.2}",
            dg.effect,
            ps.join(", "),
            s.effect_params,
            dg.base_rho_holdout,
            dg.rho_holdout_after()
        );
        if dg.effect != k.effect {
            wrong.push(format!("{what}: {} ({})", dg.effect, dg.reason));
            continue;
        }
        // The hidden effect's parameters within 3 % (the first effect's values).
        params_within(&what, s.effect_params.iter().filter(|(n, _)| n.as_str() != "force_model"), dg, 0.03, &mut wrong);
    }
    assert!(wrong.is_empty(), "{}", wrong.join("\n"));
}

/// The fast PD logged at 2 kHz: its voltage changes between the logged samples (the control
/// runs at 10 kHz) and drives the flux away from any prediction from the log; each window's
/// flux is then corrected towards the Hall reading (the residuals are innovations). Without
/// it the effect-free records of seeds 1 and 2 (11.3 s) were `unexplained` (held-out ρ 1.27
/// and 1.36). Where the Hall residuals wander by more than the unlogged voltage can drive (an
/// amplifier lag under FL at 5 kHz), the correction is not made and the lag is named.
#[test]
fn a_logger_slower_than_a_fast_control_loop() {
    use synth::Controller::{Fl, FlShipped, PdFast};
    /// A record's conditions, whether its flux is to be corrected, and its length [s] where
    /// not the matrix's for the rate.
    type Case = (&'static str, u64, synth::Controller, f64, Option<f64>, &'static [&'static str], bool, Option<f64>);
    let cases: [Case; 9] = [
        ("none", 1, PdFast, 2e3, None, &[], true, None),
        // At 1 kHz the windows after the set-point's steps are left out besides (the loop's
        // voltage transient is faster than the logger): else 1.17 times the noise on the
        // fitting part, `unexplained`.
        ("none", 45, PdFast, 1e3, None, &[], true, None),
        ("none", 2, PdFast, 2e3, None, &[], true, None),
        ("coil_resistance", 3, PdFast, 2e3, None, &[], true, None),
        ("amplifier_lag", 129, Fl, 5e3, Some(300.0), &["a_magnet"], false, None),
        // A 0.54 ms lag puts the fast PD in a 90 Hz limit cycle with the voltage at its
        // limit; the base model's Hall residuals wander by more than the voltage between the
        // samples drives (no correction, held-out rho 24), the lag's (the acceptance matrix's
        // seed 128 of draw 2026) do not: the record is diagnosed again with the correction.
        ("amplifier_lag", 128, PdFast, 2e3, None, &["a_magnet"], true, Some(18.0)),
        // Its gain would be 1: the flux is held instead (a_flux_loop_faster_than_the_logger_
        // holds_the_flux), no effect named.
        ("none", 3, FlShipped, 2e3, None, &[], false, None),
        // At 5 kHz the base model's misfit looks like a Hall noise with a 16 Hz corner (seed
        // 3: no correction, but it wanders as the unlogged voltage drives: held, `none`); on
        // seed 4 the gain would be 1 and the flux is held (`none`; before the gate's floor on
        // the walk, the pass judged on the best candidate, whose residuals wander by 0.003 of
        // what the voltage drives, made the correction). Neither names an effect (were a 5 ms
        // amplifier lag and a second track mode, or that mode).
        ("none", 3, FlShipped, 5e3, None, &[], false, None),
        ("none", 4, FlShipped, 5e3, None, &[], false, None),
    ];
    let out: Vec<_> = cases
        .par_iter()
        .map(|&(effect, seed, controller, rate, corner, drop, _, duration)| {
            let o = synth::Options {
                effect: effect.into(),
                seed,
                duration: duration.unwrap_or((DURATION * (1e4 / rate).sqrt()).round()),
                controller,
                noise_corner: corner,
                logger: synth::DataLogger { rate, drop: drop.iter().map(|c| c.to_string()).collect() },
                ..Default::default()
            };
            synth_diagnosed(&o)
        })
        .collect();
    let mut wrong = Vec::new();
    for (&(effect, seed, controller, rate, _, _, corrected, _), (s, dg)) in cases.iter().zip(&out) {
        let what = format!("{effect} seed {seed} {} {rate} Hz", controller.name());
        println!(
            "{what}: {} (truth {:?}); rho {:.2} -> {:.2}; unlogged flux {:.2}, gain {:.3}",
            if dg.effects.is_empty() { dg.effect.clone() } else { dg.effects_label() },
            s.effect_params,
            dg.base_rho_holdout,
            dg.rho_holdout_after(),
            dg.unlogged_flux,
            dg.flux_gain
        );
        if (dg.flux_gain > 0.0) != corrected {
            wrong.push(format!("{what}: flux correction gain {} (expected {})", dg.flux_gain, if corrected { "> 0" } else { "0" }));
        }
        // The steps are left out exactly where the flux is corrected, each from the step on.
        let steps = s.record.gap_ref.windows(2).filter(|g| (g[1] - g[0]).abs() > 1e-4).count();
        if dg.transients.len() != if corrected { steps } else { 0 } {
            wrong.push(format!("{what}: {} set-point transients left out, {steps} steps", dg.transients.len()));
        }
        if controller == FlShipped {
            if !dg.effects.is_empty() {
                wrong.push(format!("{what}: named {}", dg.effects_label()));
            }
            continue;
        }
        if dg.effect != effect {
            wrong.push(format!("{what}: {} ({})", dg.effect, dg.reason));
            continue;
        }
        // Judged on the candidate's residuals, the correction is made at its gain, and the
        // flux the lag drives is pulled towards the readings (0.79 of the way at each sample):
        // the lag comes out long, 0.582 ms for 0.536.
        let judged_on_candidate = dg.flux_gated_by.is_some();
        if judged_on_candidate != (seed == 128) {
            wrong.push(format!("{what}: flux correction judged on {:?}", dg.flux_gated_by));
        }
        let tolerance = if judged_on_candidate { 0.12 } else { 0.03 };
        params_within(&what, &s.effect_params, dg, tolerance, &mut wrong);
    }
    assert!(wrong.is_empty(), "{}", wrong.join("\n"));
}

/// The shipped FL (flux loop 2000 V/T at 10 kHz) logged at 1, 2, 2.5 and 5 kHz: the voltage between
/// the logger's samples moves the flux by more than the Hall sensor resolves from one sample to
/// the next (a correction's gain would be 1), so the Hall reading is taken as the model's flux
/// (`Data::hold_flux`). The effects that the record can still show are named with their
/// values; an effect between the voltage and the flux (a coil resistance) cannot be seen by the
/// shooting, is not fitted there, and the report says so — the coil's resistance is named by
/// the averaged coil equation instead (`coil_average`); the effect-free records are `none`
/// (all were `unexplained` before, the base model at 12–38 times the noise). An eddy current
/// is named with its resistance within 1 %: the current of its branch at a sample is the one
/// the logged voltage drives there, not the held readings' slope (before, not fitted: `none`).
#[test]
fn a_flux_loop_faster_than_the_logger_holds_the_flux() {
    let cases: [(&str, u64, f64); 14] = [
        ("none", 3, 2e3),
        ("none", 307, 2.5e3),
        // At 1 kHz the base model's Hall residuals are white (2.7 mT) and show no walk,
        // though the voltage between the samples could move the flux by 3.8 times that from
        // one sample to the next: held too.
        ("none", 512, 1e3),
        ("flux_leakage", 501, 1e3),
        // At 5 kHz the base model's Hall residuals look like a slow noise (a corner under one
        // per window) that wanders as the unlogged voltage drives: held too.
        ("none", 313, 5e3),
        ("flux_leakage", 216, 5e3),
        ("flux_leakage", 201, 2e3),
        ("core_reluctance", 202, 2e3),
        ("sensor_bias", 206, 2e3),
        ("mass_offset", 207, 2e3),
        ("hall_gain", 211, 2e3),
        ("coil_resistance", 214, 2e3),
        ("eddy_current", 1302, 1e3),
        ("eddy_current", 1301, 2.5e3),
    ];
    let out: Vec<_> = cases
        .par_iter()
        .map(|&(effect, seed, rate)| synth_diagnosed(&rig_log(effect, seed, synth::Controller::FlShipped, rate, None, &[])))
        .collect();
    let mut wrong = Vec::new();
    for (&(effect, seed, rate), (s, dg)) in cases.iter().zip(&out) {
        let what = format!("{effect} seed {seed} {rate} Hz");
        println!(
            "{what}: {} ({}); truth {:?}; rho {:.2} -> {:.2}",
            dg.effect,
            dg.reason,
            s.effect_params,
            dg.base_rho_holdout,
            dg.rho_holdout_after()
        );
        if !dg.flux_held {
            wrong.push(format!("{what}: the flux is not held (gain {})", dg.flux_gain));
        }
        // None of these effects is the accelerometer's or the gap reading's: the accelerometer
        // reads the curvature of the measured position (the report's kinematics) as it is.
        match &dg.localization.kinematics {
            Some(k) if k.z().abs() < 4.0 && (k.gain - 1.0).abs() < 0.03 => {}
            k => wrong.push(format!("{what}: kinematics {k:?}")),
        }
        // Not fitted where the flux is held: the shooting cannot show it. The coil's resistance
        // is named by the averaged coil equation instead (eq 3 over 100 ms spans).
        let hidden = diagnose::candidates::VOLTAGE_TO_FLUX.contains(&effect);
        if hidden {
            if dg.candidates.iter().any(|c| c.effect == effect) {
                wrong.push(format!("{what}: {effect} was fitted"));
            }
            let expected = if effect == "coil_resistance" { effect } else { "none" };
            if dg.effect != expected {
                wrong.push(format!("{what}: {} named, {expected} expected", dg.effect));
            }
            if effect == "coil_resistance" {
                if !dg.coil_average_named() {
                    wrong.push(format!("{what}: not named by the averaged coil equation"));
                }
                params_within(&what, &s.effect_params, dg, 0.03, &mut wrong);
            }
            continue;
        }
        if dg.effect != effect {
            wrong.push(format!("{what}: {} ({})", dg.effect, dg.reason));
            continue;
        }
        params_within(&what, &s.effect_params, dg, 0.01, &mut wrong);
    }
    assert!(wrong.is_empty(), "{}", wrong.join("\n"));
}

/// The shipped FL at 5 kHz with sensor noise low-passed at 0.5–1.5 kHz: the flux is corrected
/// towards the Hall reading at a gain above `NOISY_FLUX_GAIN`, mostly the reading. An eddy
/// current is named there with its resistance (before, not fitted: an amplifier lag was named
/// instead); an effect-free record is `none` — an amplifier lag of 0.17–0.22 ms (1 kHz noise)
/// that only smooths the voltage between the loop's updates is below the floor
/// (`SMOOTHING_LAG_MAX`), and one at the top of its range, 5 ms (1.5 kHz noise), is refused
/// at its bound — while a 0.45 ms lag under the fast PD at 2 kHz, corrected at gain 0.78, is
/// still named (within the 12 % its limit gives, docs/diagnosis.md).
#[test]
fn a_flux_corrected_at_a_high_gain_names_an_eddy_current_and_no_lag_it_does_not_have() {
    use synth::Controller::{FlShipped, PdFast};
    let rig = ["z_track", "v_track", "F_track"];
    let cases = [
        rig_log("eddy_current", 1302, FlShipped, 5e3, Some(500.0), &[]),
        rig_log("none", 1331, FlShipped, 5e3, Some(1000.0), &[]),
        rig_log("none", 1341, FlShipped, 5e3, Some(1500.0), &[]),
        rig_log("amplifier_lag", 1331, PdFast, 2e3, None, &rig),
    ];
    let out: Vec<_> = cases.par_iter().map(synth_diagnosed).collect();
    let mut wrong = Vec::new();
    for (o, (s, dg)) in cases.iter().zip(&out) {
        let (effect, seed) = (o.effect.as_str(), o.seed);
        let what = format!("{effect} seed {seed} {} Hz corner {:?}", o.logger.rate, o.noise_corner);
        println!("{what}: {} ({}); truth {:?}; flux gain {:.3}", dg.effect, dg.reason, s.effect_params, dg.flux_gain);
        if dg.flux_held || dg.flux_gain <= diagnose::NOISY_FLUX_GAIN {
            wrong.push(format!(
                "{what}: the flux is not corrected above {} (gain {}, held {})",
                diagnose::NOISY_FLUX_GAIN,
                dg.flux_gain,
                dg.flux_held
            ));
        }
        if dg.effect != effect {
            wrong.push(format!("{what}: {} ({})", dg.effect, dg.reason));
            continue;
        }
        if seed == 1341 && !dg.candidates.iter().any(|c| c.effect == "amplifier_lag" && c.at_bound.is_some()) {
            wrong.push(format!("{what}: no amplifier lag refused at its bound"));
        }
        let tolerance = if effect == "amplifier_lag" { 0.12 } else { 0.02 };
        params_within(&what, &s.effect_params, dg, tolerance, &mut wrong);
    }
    assert!(wrong.is_empty(), "{}", wrong.join("\n"));
}

/// The shipped FL at 1 kHz, its flux held to the Hall reading, without the track states and
/// `F_track`, sensor noise low-passed at 2 kHz: a stiffer track passes less of the held flux's
/// noise (through the force) into the gap predicted for a track the record does not show, and
/// the fit ran to 3.3 times the base model's stiffness on effect-free records (named at ΔBIC
/// −1020 and −1152). Fitted within `TRACK_STIFFNESS_RANGE` and refused at its bound, they are
/// `none`; a track 1.2 times stiffer than the base's at 5 kHz without the track states is
/// still named, within 6 % (docs/diagnosis.md).
#[test]
fn a_held_flux_without_the_track_states_names_no_track_stiffer_than_any_guideway() {
    use synth::Controller::FlShipped;
    let rig = ["z_track", "v_track", "F_track"];
    let cases = [
        rig_log("none", 1426, FlShipped, 1e3, Some(2000.0), &rig),
        rig_log("none", 1453, FlShipped, 1e3, Some(2000.0), &rig),
        rig_log("track_flexibility", 1461, FlShipped, 5e3, None, &["z_track", "v_track"]),
    ];
    let out: Vec<_> = cases.par_iter().map(synth_diagnosed).collect();
    let mut wrong = Vec::new();
    let (lo, hi) = diagnose::candidates::TRACK_STIFFNESS_RANGE;
    for (o, (s, dg)) in cases.iter().zip(&out) {
        let what = format!("{} seed {} {} Hz", o.effect, o.seed, o.logger.rate);
        println!("{what}: {} ({}); truth {:?}; held {}", dg.effect, dg.reason, s.effect_params, dg.flux_held);
        if !dg.flux_held {
            wrong.push(format!("{what}: the flux is not held"));
        }
        if dg.effect != o.effect {
            wrong.push(format!("{what}: {} ({})", dg.effect, dg.reason));
            continue;
        }
        // The effect-free records' stiffness candidate ends at the top of its range.
        let stiffness = dg.candidates.iter().find(|c| c.effect == "track_flexibility" && c.variant == "stiffness");
        if o.effect == "none" && stiffness.is_none_or(|c| c.at_bound.is_none()) {
            wrong.push(format!(
                "{what}: the track's stiffness is not at a bound of {lo}-{hi} times the base's: {:?}",
                stiffness.map(|c| &c.theta)
            ));
        }
        params_within(&what, &s.effect_params, dg, 0.06, &mut wrong);
    }
    assert!(wrong.is_empty(), "{}", wrong.join("\n"));
}

/// A logger slower than the loop, the flux not corrected: after a set-point step the loop's
/// voltage moves within a logger sample, faster than the line between two samples follows.
/// Where that alone leaves an effect-free record `unexplained` (the fast PD at 5 kHz: 1.11–1.19
/// times the noise on the fitting part, the windows at the steps at 4.7; the slow PD at 1 kHz
/// with coloured noise: 1.10–1.13), the second pass without the steps' transients answers
/// `none`.
#[test]
fn a_slow_logger_leaves_the_steps_out_where_they_alone_disagree() {
    use synth::Controller::{Pd, PdFast};
    // Seed, firmware, logger rate, noise corner, channels left out.
    type Case = (u64, synth::Controller, f64, Option<f64>, &'static [&'static str]);
    let cases: [Case; 3] = [(41, PdFast, 5e3, None, &[]), (42, PdFast, 5e3, Some(500.0), &["F_track"]), (41, Pd, 1e3, Some(500.0), &[])];
    let out: Vec<_> = cases
        .par_iter()
        .map(|&(seed, controller, rate, noise_corner, drop)| {
            synth_diagnosed(&rig_log("none", seed, controller, rate, noise_corner, drop)).1
        })
        .collect();
    for (&(seed, controller, rate, corner, drop), dg) in cases.iter().zip(&out) {
        let what = format!("seed {seed} {controller:?} {rate} Hz noise corner {corner:?} without {drop:?}");
        println!("{what}: {} ({}); steps left out {}, flux gain {}", dg.effect, dg.reason, dg.transients.len(), dg.flux_gain);
        assert_eq!(dg.effect, "none", "{what}: {}", dg.reason);
        assert!(dg.transients.len() >= 5, "{what}: the steps were not left out ({:?})", dg.transients);
        assert_eq!(dg.flux_gain, 0.0, "{what}: the flux was corrected, the steps left out on the first pass");
    }
}

/// Each true parameter of the hidden effect, fitted in the first effect named within
/// `tolerance` (relative), or a line in `wrong` saying which is not.
fn params_within<'a>(
    what: &str,
    truth: impl IntoIterator<Item = (&'a String, &'a f64)>,
    dg: &diagnose::Diagnosis,
    tolerance: f64,
    wrong: &mut Vec<String>,
) {
    let first = dg.effects.first().map_or(&[][..], |e| &e.params[..]);
    values_within(what, truth, first.iter(), tolerance, wrong);
}

/// Each hidden parameter among `values` (by name) within `tolerance` (relative) of its truth.
fn values_within<'a, 'v>(
    what: &str,
    truth: impl IntoIterator<Item = (&'a String, &'a f64)>,
    values: impl Iterator<Item = &'v diagnose::candidates::Value> + Clone,
    tolerance: f64,
    wrong: &mut Vec<String>,
) {
    for (name, t) in truth {
        match values.clone().find(|p| &p.name == name) {
            Some(p) if ((p.value - t) / t).abs() < tolerance => {}
            p => wrong.push(format!("{what}: {name} fitted {:?}, true {t:e}", p.map(|p| p.value))),
        }
    }
}

/// A generated record's options as a rig logs it: at `rate` (as long as [`DURATION`] times
/// √(10 kHz / rate): a slower logger logs longer, about the same evidence), sensor noise
/// low-passed at `noise_corner` (`None`: white), the channels in `drop` left out.
fn rig_log(effect: &str, seed: u64, controller: synth::Controller, rate: f64, noise_corner: Option<f64>, drop: &[&str]) -> synth::Options {
    synth::Options {
        effect: effect.into(),
        seed,
        duration: (DURATION * (1e4 / rate).sqrt()).round(),
        controller,
        noise_corner,
        logger: synth::DataLogger { rate, drop: drop.iter().map(|c| c.to_string()).collect() },
        ..Default::default()
    }
}

/// A generated record and its diagnosis against the record's base model, with the default
/// options (a panic naming the effect where either fails).
fn synth_diagnosed(o: &synth::Options) -> (synth::Synth, diagnose::Diagnosis) {
    let s = synth::synth(o).unwrap_or_else(|e| panic!("{}: {e}", o.effect));
    let dg = diagnose::diagnose(&s.record, &s.base, &diagnose::Options::default()).unwrap_or_else(|e| panic!("{}: {e}", o.effect));
    (s, dg)
}

/// A generated rig log whose effect the windows between the fitting windows confirm: named
/// alone, the gate of [`diagnose::between_counts`] open or closed as `gate_open`, the chosen
/// candidate's Δ between below [`diagnose::DSS_BETWEEN`] and its parameters within `tol` of the
/// hidden ones; the same log of seed `none_seed` without the effect `none`. The diagnosis, for
/// the checks of the path it took.
fn confirmed_between(o: &synth::Options, gate_open: bool, tol: f64, none_seed: u64) -> diagnose::Diagnosis {
    let (s, dg) = synth_diagnosed(o);
    let named: Vec<&str> = dg.effects.iter().map(|e| e.effect).collect();
    println!("{named:?}: {}", dg.reason);
    assert_eq!(named, [o.effect.as_str()], "{}", dg.reason);
    assert_eq!(dg.between_counts(), gate_open, "unlogged flux {:.2}", dg.unlogged_flux);
    let c = &dg.candidates[dg.chosen.expect("a first effect")];
    assert!(c.delta_ss_between < diagnose::DSS_BETWEEN, "between {:.0}", c.delta_ss_between);
    let mut wrong = Vec::new();
    params_within(&o.effect, &s.effect_params, &dg, tol, &mut wrong);
    assert!(wrong.is_empty(), "{wrong:?}");
    let (_, none) = synth_diagnosed(&synth::Options { effect: "none".into(), seed: none_seed, ..o.clone() });
    assert_eq!(none.effect, "none", "{}", none.reason);
    dg
}

/// An unmodelled disturbance force on the magnet (not in the library, not logged).
#[test]
fn an_effect_outside_the_library_is_unexplained() {
    let o = run_case("none", 11, synth::Controller::Fl, Some((4.0, 23.0)));
    println!("answer {} (runner-up {}), NRMSE {:.4} -> {:.4}", o.answer, o.second, o.nrmse_before, o.nrmse_after);
    assert_eq!(o.answer, "unexplained");
}

/// The project's example records (examples/records, made by `make.sh` there).
fn example(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/records").join(name)
}

/// The value of `name` under `[hidden.parameters]` of a truth file.
fn truth_param(truth: &Path, name: &str) -> f64 {
    let text = std::fs::read_to_string(truth).unwrap_or_else(|e| panic!("{}: {e}", truth.display()));
    let t: fmi2_interface::toml::Value = text.parse().unwrap_or_else(|e| panic!("{}: {e}", truth.display()));
    t["hidden"]["parameters"][name].as_float().unwrap_or_else(|| panic!("{}: no hidden parameter {name}", truth.display()))
}

/// `../shared/data/<name>` (records of an outside simulator, beside the repository on the
/// developers' machines only), or `None` with a note on the terminal that the test did not
/// run: written past the test harness's capture, so a passing run says what it skipped.
fn shared(test: &str, name: &str) -> Option<PathBuf> {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data").join(name);
    if p.is_file() {
        return Some(p);
    }
    use std::io::Write;
    let _ = writeln!(
        std::io::stderr(),
        "note: {test} NOT RUN: {} is not beside the repository (outside-simulator records; optional)",
        p.display()
    );
    None
}

/// Read a record and diagnose it against a named base model, with the default options.
fn diagnose_file(path: &Path, base: &str) -> diagnose::Diagnosis {
    let rec = record::read(path).unwrap_or_else(|e| panic!("{e}"));
    diagnose::diagnose(&rec, &PlantParams::base(base).unwrap(), &diagnose::Options::default())
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn param(d: &diagnose::Diagnosis, name: &str) -> f64 {
    let i = d.chosen.unwrap_or_else(|| panic!("no effect chosen ({})", d.effect));
    d.candidates[i].params.iter().find(|p| p.name == name).unwrap_or_else(|| panic!("no parameter {name}")).value
}

fn gunzip(path: &Path) -> Vec<u8> {
    let mut out = Vec::new();
    std::io::Read::read_to_end(&mut flate2::read::GzDecoder::new(std::fs::File::open(path).unwrap()), &mut out).unwrap();
    out
}

/// The committed example records are exactly what `examples/records/make.sh` (that is,
/// `maglev synth-record`) makes today: same samples to the last digit, same truth files.
#[test]
fn example_records_are_what_synth_record_makes() {
    let dir = tmpdir("examples");
    let r = Command::new("bash")
        .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/records/make.sh"))
        .arg(&dir)
        .env("MAGLEV", common::maglev_bin())
        .output()
        .unwrap();
    assert!(r.status.success(), "make.sh: {}", String::from_utf8_lossy(&r.stderr));
    let mut n = 0;
    for e in std::fs::read_dir(example("")).unwrap() {
        let name = e.unwrap().file_name().to_string_lossy().into_owned();
        let (committed, made) = (example(&name), dir.join(&name));
        if name.ends_with(".csv.gz") {
            assert!(gunzip(&committed) == gunzip(&made), "{name}: the committed record is not what make.sh makes (run it and commit)");
            n += 1;
        } else if name.ends_with(".toml") {
            assert_eq!(std::fs::read_to_string(&committed).unwrap(), std::fs::read_to_string(&made).unwrap(), "{name}");
        }
    }
    assert_eq!(n, 3, "example records");
    let _ = std::fs::remove_dir_all(&dir);
}

/// The example records give the answers hidden in them: the paper's force law with its k1, k2
/// against the empirical model, the 0.2 mm gap-sensor bias, and nothing under the PD firmware.
#[test]
fn example_records_give_their_answers() {
    let d = diagnose_file(&example("rig_flux_leakage.csv.gz"), "rig-empirical");
    let (k1, k2) = (param(&d, "k1"), param(&d, "k2"));
    let truth = example("rig_flux_leakage.truth.toml");
    let (t1, t2) = (truth_param(&truth, "k1"), truth_param(&truth, "k2"));
    println!("{}: k1 = {k1} ({t1}), k2 = {k2} ({t2}); NRMSE {:.4} -> {:.4}", d.effect, d.nrmse_before, d.nrmse_after);
    assert_eq!(d.effect, "flux_leakage");
    assert!(((k1 - t1) / t1).abs() < 0.01, "k1 = {k1}, hidden {t1}");
    assert!(((k2 - t2) / t2).abs() < 0.02, "k2 = {k2}, hidden {t2}");
    assert!(d.nrmse_after <= d.nrmse_before / 3.0);

    let d = diagnose_file(&example("rig_sensor_bias.csv.gz"), "rig-fitted");
    let (b, t) = (param(&d, "gap_sensor_bias"), truth_param(&example("rig_sensor_bias.truth.toml"), "gap_sensor_bias"));
    println!("{}: gap_sensor_bias = {b} ({t}); NRMSE {:.4} -> {:.4}", d.effect, d.nrmse_before, d.nrmse_after);
    assert_eq!(d.effect, "sensor_bias");
    assert!((b - t).abs() < 0.01 * t, "bias = {b} m, hidden {t}");
    assert!(d.nrmse_after <= d.nrmse_before / 3.0);

    let d = diagnose_file(&example("rig_pd_none.csv.gz"), "rig-fitted");
    println!("rig_pd_none: {} ({})", d.effect, d.reason);
    assert_eq!(d.effect, "none");
}

#[test]
fn shared_flux_leakage_example_gives_the_papers_k1_k2() {
    let Some(path) = shared("shared_flux_leakage_example_gives_the_papers_k1_k2", "rig_flux_leakage.csv") else { return };
    let d = diagnose_file(&path, "rig-empirical");
    let (k1, k2) = (param(&d, "k1"), param(&d, "k2"));
    println!("{}: k1 = {k1}, k2 = {k2}; NRMSE {:.4} -> {:.4}", d.effect, d.nrmse_before, d.nrmse_after);
    assert_eq!(d.effect, "flux_leakage");
    assert!(((k1 - 19.955073) / 19.955073).abs() < 0.03, "k1 = {k1}");
    assert!(((k2 - 0.00135773) / 0.00135773).abs() < 0.03, "k2 = {k2}");
    assert!(d.nrmse_after <= d.nrmse_before / 3.0);
}

#[test]
fn shared_sensor_bias_example_gives_0_2_mm() {
    let Some(path) = shared("shared_sensor_bias_example_gives_0_2_mm", "rig_sensor_bias.csv") else { return };
    let d = diagnose_file(&path, "rig-fitted");
    let b = param(&d, "gap_sensor_bias");
    println!("{}: gap_sensor_bias = {b}; NRMSE {:.4} -> {:.4}", d.effect, d.nrmse_before, d.nrmse_after);
    assert_eq!(d.effect, "sensor_bias");
    assert!((b - 2e-4).abs() < 1e-5, "bias = {b} m");
    assert!(d.nrmse_after <= d.nrmse_before / 3.0);
}

/// One step per sample of RK4 predicts the same as ten (the comparison's integrator).
#[test]
fn one_rk4_step_per_sample_is_accurate_enough() {
    let s = synth::synth(&synth::Options { effect: "none".into(), seed: 3, duration: 4.0, ..Default::default() }).unwrap();
    let d = shoot::Data::new(&s.record);
    let m = s.truth.model().unwrap();
    let one = shoot::predict(&m, &d, 0, s.record.len(), &shoot::Setup::default());
    let ten = shoot::predict(&m, &d, 0, s.record.len(), &shoot::Setup { substeps: 10, ..Default::default() });
    for &c in &d.channels {
        let worst = (0..s.record.len())
            .filter(|&k| one.y[c as usize][k].is_finite())
            .map(|k| (one.y[c as usize][k] - ten.y[c as usize][k]).abs())
            .fold(0.0, f64::max);
        println!("{}: max difference {worst:.3e} ({:.4} sigma)", c.name(), worst / d.sigma(c));
        assert!(worst < 0.02 * d.sigma(c), "{}: one vs ten RK4 steps differ by {worst:e}", c.name());
    }
}

fn maglev(args: &[&str]) -> std::process::Output {
    Command::new(common::maglev_bin()).args(args).output().expect("run maglev")
}

/// `maglev diagnose --data DATA --base BASE --out OUT --no-build --quiet`.
fn maglev_diagnose(data: &str, base: &str, out: &Path) -> std::process::Output {
    maglev(&["diagnose", "--data", data, "--base", base, "--out", out.to_str().unwrap(), "--no-build", "--quiet"])
}

fn tmpdir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("maglev-diagnose-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn minimal_csv(rows: usize) -> String {
    let mut s = String::from("time,gap_ref,u,gap,B,i\n");
    for k in 0..rows {
        s.push_str(&format!("{:.4},0.005,4.8,0.005,0.152,1.46\n", k as f64 * 1e-4));
    }
    s
}

/// Each malformed record gives a clear error naming the file, line and column; nothing is
/// written to DIR (neither created nor touched when it exists).
#[test]
fn bad_input_is_refused_with_file_line_and_column() {
    let dir = tmpdir("bad");
    let good = minimal_csv(10000);
    let cases: Vec<(&str, String, &str)> = vec![
        (
            "missing_column",
            good.replace("time,gap_ref,u,gap,B,i", "time,gap_ref,u,gap,i").replace(",0.152,1.46", ",1.46"),
            "line 1: missing required column 'B'",
        ),
        (
            "non_monotonic",
            good.replacen("0.0005,", "0.0003,", 1),
            "line 7, column 1 ('time'): time 0.0003 s is not after the previous row's 0.0004 s",
        ),
        (
            "nan",
            good.replacen("0.0002,0.005,4.8,0.005,", "0.0002,0.005,4.8,NaN,", 1),
            "line 4, column 4 ('gap'): 'NaN' is not a finite number",
        ),
        (
            "short_row",
            good.replacen("0.0002,0.005,4.8,0.005,0.152,1.46", "0.0002,0.005,4.8,0.005,0.152", 1),
            "line 4: short row: 5 fields, the header has 6 (column 6 'i' onwards missing)",
        ),
        ("empty", String::new(), "the file is empty"),
        (
            // A gap of 1e300 m once sent the localization's 0.5 mm gap bins out of memory.
            "huge",
            good.replacen("0.0002,0.005,4.8,0.005,", "0.0002,0.005,4.8,1e300,", 1),
            "line 4, column 4 ('gap'): 1e300 m is beyond what this channel can measure (at most 1 m in magnitude)",
        ),
        (
            "millimetres",
            good.replacen("0.0003,0.005,4.8,0.005,", "0.0003,0.005,4.8,5.0,", 1),
            "line 5, column 4 ('gap'): 5 m is beyond what this channel can measure",
        ),
    ];
    for (name, text, expect) in cases {
        let csv = dir.join(format!("{name}.csv"));
        std::fs::write(&csv, text).unwrap();
        let out = dir.join(format!("out_{name}"));
        let diagnose = || maglev_diagnose(csv.to_str().unwrap(), "rig-fitted", &out);
        let r = diagnose();
        let err = String::from_utf8_lossy(&r.stderr);
        assert!(!r.status.success(), "{name}: accepted");
        assert!(err.contains(&format!("{}: {expect}", csv.display())), "{name}: error does not name file, line and column:\n{err}");
        assert!(!out.exists(), "{name}: {} was created", out.display());
        // An existing DIR is left as it was.
        std::fs::create_dir_all(&out).unwrap();
        std::fs::write(out.join("keep.txt"), "earlier result").unwrap();
        let r = diagnose();
        assert!(!r.status.success());
        let left: Vec<_> = std::fs::read_dir(&out).unwrap().map(|e| e.unwrap().file_name()).collect();
        assert_eq!(left, vec![std::ffi::OsString::from("keep.txt")], "{name}: DIR changed");
        assert!(
            std::fs::read_dir(&dir).unwrap().all(|e| !e.unwrap().file_name().to_string_lossy().contains("partial")),
            "{name}: a staging directory was left behind"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// A base model whose prediction overflows on the record (k1 = 1e300 in its parameter file)
/// is an error saying so, not an `unexplained` answer at a normalized RMS of NaN.
#[test]
fn a_base_model_that_overflows_is_an_error() {
    let s = synth::synth(&synth::Options { effect: "none".into(), seed: 5, duration: 4.0, ..Default::default() }).unwrap();
    let mut base = s.base.clone();
    base.set("k1", 1e300).unwrap();
    let e = diagnose::diagnose(&s.record, &base, &diagnose::Options::default()).err().expect("an overflowing base model is refused");
    assert!(e.to_string().starts_with("the base model's prediction of the record is not finite"), "{e}");
    // The same record against the plain base model is answered.
    assert!(diagnose::diagnose(&s.record, &s.base, &diagnose::Options::default()).is_ok());
    // A record longer than the memory available is refused before the work, with how long a
    // part can be (40 000 samples need 20 MB; with 10 MB, parts of 2 s).
    let e = diagnose::fits_in_memory(&s.record, Some(10e6)).unwrap_err().to_string();
    assert!(e.ends_with("40000 samples need about 0.0 GB to diagnose and this machine has 0.0 GB available: diagnose the record in parts (at most 2 s each)"), "{e}");
    assert!(diagnose::fits_in_memory(&s.record, Some(1e9)).is_ok() && diagnose::fits_in_memory(&s.record, None).is_ok());
}

/// The CLI writes the report and the updated FMU; the FMU loads in the built-in master with the
/// fitted start values; diagnosing the record again against the written parameter file finds
/// nothing left.
#[test]
fn updated_fmu_carries_the_fitted_parameters() {
    common::fmus();
    let dir = tmpdir("fmu");
    let csv = dir.join("rec.csv");
    let r = maglev(&["synth-record", "--effect", "sensor_bias", "--seed", "7", "--duration", "6", "--out", csv.to_str().unwrap()]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let out = dir.join("diag");
    let r = maglev_diagnose(csv.to_str().unwrap(), "rig-fitted", &out);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    for f in [
        "report.json",
        "report.md",
        "params.toml",
        "MaglevPlant.fmu",
        "compare.png",
        "residual_time.png",
        "residual_gap.png",
        "residual_spectrum.png",
        "xcorr.png",
    ] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    let j: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    assert_eq!(j["effect"], "sensor_bias");
    for k in ["parameters", "candidates", "nrmse_before", "nrmse_after", "localization"] {
        assert!(!j[k].is_null(), "report.json lacks {k}");
    }
    let c0 = &j["candidates"][0];
    assert!(c0["name"].is_string() && c0["heldout_nrmse"].is_number() && c0["delta_bic"].is_number());
    assert!(c0["delta_ss_between"].is_number(), "the first candidate, fitted in full, has no Δ between");
    // report.md states each path of the decision rule with its own thresholds.
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    let paths = format!("(or ΔBIC < {} and {} times, or {}", diagnose::DBIC_MIN, diagnose::RHO_STEP, diagnose::between_rule());
    assert!(md.contains(&paths), "report.md's decision rule lacks {paths}");
    let bias = j["parameters"]["gap_sensor_bias"]["value"].as_f64().unwrap();
    assert!(j["parameters"]["gap_sensor_bias"]["se"].as_f64().unwrap() > 0.0);
    let truth = std::fs::read_to_string(dir.join("rec.truth.toml")).unwrap();
    let t: f64 = truth.lines().find_map(|l| l.strip_prefix("gap_sensor_bias = ")).unwrap().parse().unwrap();
    assert!(((bias - t) / t).abs() < 0.05, "fitted {bias}, true {t}");
    // The FMU: start values after instantiation, and the gap output carries the bias.
    let mut sys = maglev_cli::master::System::new();
    sys.add("plant", &out.join("MaglevPlant.fmu")).unwrap();
    let u = sys.var("plant", "u").unwrap();
    let table = sys.simulate(0.0, 0.01, 1e-4, &["plant.gap", "plant.gap_true"], &mut |_, s| s.set_real(&u, 4.8)).unwrap();
    let got = sys.get(&sys.var("plant", "gap_sensor_bias").unwrap()).unwrap();
    assert_eq!(got, bias, "fmi2GetReal(gap_sensor_bias) = {got}, report says {bias}");
    for (g, gt) in table.col("plant.gap").iter().zip(table.col("plant.gap_true")) {
        assert!((g - gt - bias).abs() < 1e-15);
    }
    // Against the updated parameters nothing is left to explain.
    let again = dir.join("again");
    let r = maglev_diagnose(csv.to_str().unwrap(), out.join("params.toml").to_str().unwrap(), &again);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let j2: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(again.join("report.json")).unwrap()).unwrap();
    assert_eq!(j2["effect"], "none", "{}", j2["reason"]);
    let _ = std::fs::remove_dir_all(&dir);
}

/// The acceptance matrix over the conditions of a real rig's logs, drawn at random (seeded):
/// for each record the hidden effect (every library effect twice with its own random size,
/// two effects at once, or none), the rig's firmware (FL, slow PD, fast PD, the shipped FL),
/// the logger's rate (1, 2, 5, 10 kHz), the noise (white, or low-passed at 300 or 500 Hz) and
/// the channels left out (none, the track states, the impact force, the accelerometer, or the
/// track states and the impact force together, as a rig's own log); 8 s at
/// 10 kHz, longer at a slower logger (8 s × √(10 kHz / rate): 25 s at 1 kHz). Left out of the
/// draw are the combinations docs/diagnosis.md lists as limits: the shipped FL below 10 kHz
/// (its flux held to the Hall reading) with an effect such a record cannot show (the
/// accelerometer's gain only without `z_track`: the kinematics name it; not the coil's
/// resistance: the averaged coil equation names it), a track effect without the track states below 10 kHz, an accelerometer effect without the
/// accelerometer. Asserted: every condition drawn at least once, no effect-free
/// record named, the median held-out NRMSE after / before at most 1/3, and the records with
/// effects answered with exactly the effects hidden (both where two are) in at least
/// [`MATRIX_FLOOR`] of them, the issue's aim (measured and the misses: docs/diagnosis.md).
const MATRIX_FLOOR: f64 = 0.9;

#[test]
fn acceptance_matrix_over_random_rig_conditions() {
    use diagnose::rng::Rng;
    use synth::Controller::{Fl, FlShipped, Pd, PdFast};
    const PAIRS: [&str; 3] = ["flux_leakage+sensor_delay", "sensor_bias+coil_resistance", "magnetic_saturation+mass_offset"];
    let controllers = [Fl, Pd, PdFast, FlShipped];
    let rates = [1e3, 2e3, 5e3, 1e4];
    let corners = [None, Some(300.0), Some(500.0)];
    let drops: [&[&str]; 5] = [&[], &["z_track", "v_track"], &["F_track"], &["a_magnet"], &["z_track", "v_track", "F_track"]];
    struct Case {
        effect: String,
        seed: u64,
        controller: synth::Controller,
        rate: f64,
        corner: Option<f64>,
        drop: &'static [&'static str],
    }
    let mut effects: Vec<String> = EFFECTS.iter().flat_map(|e| [e.to_string(), e.to_string()]).collect();
    effects.extend(PAIRS.iter().map(|p| p.to_string()));
    effects.extend(std::iter::repeat_n("none".to_string(), 8));
    let pick = |rng: &mut Rng, n: usize| ((rng.uniform() * n as f64) as usize).min(n - 1);
    // The draw (2026: the one asserted); another with MAGLEV_MATRIX_DRAW=N (N > 2000) checks that
    // the rules were not tuned to it (docs/diagnosis.md gives three).
    let draw: u64 = std::env::var("MAGLEV_MATRIX_DRAW").ok().and_then(|v| v.parse().ok()).filter(|&d| d > 2000).unwrap_or(2026);
    // Each record draws its conditions from its own generator (seeded by its index), again
    // where the combination is a listed limit or the drawn effect leaves the firmware no
    // stable closed loop (a 1.5 ms amplifier lag under the fast PD).
    let out: Vec<(Case, Vec<String>, diagnose::Diagnosis)> = effects
        .into_par_iter()
        .enumerate()
        .map(|(k, effect)| {
            let mut rng = Rng::new(draw + k as u64);
            let track = effect.contains("track_flexibility");
            let accel = effect.contains("accel_");
            // What a record whose flux is held to the Hall reading cannot show (the accelerometer's
            // gain the kinematics name where the track's displacement is logged, the coil's
            // resistance the averaged coil equation names, an eddy current the logged voltage
            // drives at each sample).
            let unseen_held = |drop: &[&str]| {
                effect.split('+').any(|e| {
                    (diagnose::candidates::VOLTAGE_TO_FLUX.contains(&e) && e != "coil_resistance")
                        || (diagnose::candidates::FLUX_NOISE_ATTENUATORS.contains(&e) && drop.contains(&"z_track"))
                })
            };
            for _ in 0..50 {
                let c = Case {
                    seed: draw - 1926 + k as u64,
                    controller: controllers[pick(&mut rng, 4)],
                    rate: rates[pick(&mut rng, 4)],
                    corner: corners[pick(&mut rng, 3)],
                    drop: drops[pick(&mut rng, 5)],
                    effect: effect.clone(),
                };
                let limit = (c.controller == FlShipped && c.rate < 1e4 && unseen_held(c.drop))
                    || (track && c.drop.contains(&"z_track") && c.rate < 1e4)
                    || (accel && c.drop.contains(&"a_magnet"));
                if limit {
                    continue;
                }
                let logger = synth::DataLogger { rate: c.rate, drop: c.drop.iter().map(|c| c.to_string()).collect() };
                // A slower logger logs longer (as a rig engineer would): about the same evidence.
                let duration = (DURATION * (1e4 / c.rate).sqrt()).round();
                let o = synth::Options {
                    effect: c.effect.clone(),
                    seed: c.seed,
                    duration,
                    controller: c.controller,
                    noise_corner: c.corner,
                    logger,
                    ..Default::default()
                };
                let s = match synth::synth(&o) {
                    Ok(s) => s,
                    Err(e) if e.to_string().contains("no stable closed loop") => continue,
                    Err(e) => panic!("{} seed {}: {e}", c.effect, c.seed),
                };
                let dg = diagnose::diagnose(&s.record, &s.base, &diagnose::Options::default())
                    .unwrap_or_else(|e| panic!("{} seed {}: {e}", c.effect, c.seed));
                let mut named: Vec<String> = dg.effects.iter().map(|e| e.effect.to_string()).collect();
                named.sort();
                return (c, named, dg);
            }
            panic!("{effect}: no drawable record in 50 tries");
        })
        .collect();
    // Every condition drawn.
    for ctl in controllers {
        assert!(out.iter().any(|(c, ..)| c.controller == ctl), "no record with the {} firmware", ctl.name());
    }
    for r in rates {
        assert!(out.iter().any(|(c, ..)| c.rate == r), "no record at {r} Hz");
    }
    for n in corners {
        assert!(out.iter().any(|(c, ..)| c.corner == n), "no record with noise corner {n:?}");
    }
    for d in drops {
        assert!(out.iter().any(|(c, ..)| c.drop == d && c.effect != "none"), "no record with an effect without {d:?}");
    }
    let (mut right, mut with, mut false_alarms, mut ratios, mut wrong) = (0, 0, 0, Vec::new(), Vec::new());
    let (mut nones, mut none_right) = (0, 0);
    for (k, named, dg) in &out {
        let mut hidden: Vec<String> = if k.effect == "none" { Vec::new() } else { k.effect.split('+').map(String::from).collect() };
        hidden.sort();
        let ok = if hidden.is_empty() { dg.effect == "none" } else { *named == hidden };
        let what = format!(
            "{:<32} seed {:>3} {:<10} {:>5} Hz corner {:<5} without {:<22}",
            k.effect,
            k.seed,
            k.controller.name(),
            k.rate,
            k.corner.map_or("-".into(), |c| format!("{c}")),
            format!("{:?}", k.drop)
        );
        println!(
            "{what} -> {:<28} {} held-out rho {:.2} -> {:.2}, NRMSE {:.4} -> {:.4}",
            if named.is_empty() { dg.effect.clone() } else { named.join("+") },
            if ok { "ok " } else { "NO " },
            dg.base_rho_holdout,
            dg.rho_holdout_after(),
            dg.nrmse_before,
            dg.nrmse_after
        );
        if hidden.is_empty() {
            nones += 1;
            none_right += usize::from(dg.effect == "none");
            if dg.effect != "none" && !dg.effects.is_empty() {
                false_alarms += 1;
                wrong.push(format!("{what}: an effect-free record named {}", named.join("+")));
            }
            continue;
        }
        with += 1;
        if ok {
            right += 1;
            // A gain only the kinematics named: its gap shrink is the held-out curvature's; a
            // resistance only the averaged coil equation named: the held-out spans' balance's
            // (report.md).
            ratios.push(match (dg.kinematic_gain, dg.coil_average) {
                (Some(k), _) if dg.only_kinematics_named() => k.nrmse_after / k.nrmse_before,
                (_, Some(c)) if dg.coil_average_named() && dg.effects.len() == 1 => c.nrmse_after / c.nrmse_before,
                _ => dg.nrmse_after / dg.nrmse_before,
            });
        } else {
            wrong.push(format!("{what}: {} ({})", dg.effect, dg.reason));
        }
    }
    ratios.sort_by(|a, b| a.partial_cmp(b).unwrap());
    let median = ratios.get(ratios.len() / 2).copied().unwrap_or(f64::NAN);
    println!(
        "named exactly the hidden effects in {right}/{with} = {:.1} %; effect-free records named: {false_alarms}, answered none: {none_right}/{nones}; median held-out NRMSE after/before {median:.3}",
        100.0 * right as f64 / with as f64
    );
    for w in &wrong {
        println!("  miss: {w}");
    }
    assert!(right as f64 >= MATRIX_FLOOR * with as f64, "named the hidden effects in {right}/{with} records:\n{}", wrong.join("\n"));
    assert_eq!(false_alarms, 0, "effect-free records named:\n{}", wrong.join("\n"));
    assert!(median <= 1.0 / 3.0, "median held-out NRMSE after/before {median:.3}");
}

/// A saturation + payload pair without the track states, where the greedy selection's first
/// effect is a gap-sensor gain that stands in for both and the further effects do not bring
/// the held-out part within the noise (matrix draw 4026 seed 2132: the gap-sensor gain alone at
/// 1.18; draw 3026 seed 1132: with a Hall offset and a flux leakage at 1.12): the selection
/// run again from the next first effects names the saturation, and beside it the payload (or
/// the force law weaker by the same factor the record does not tell from it: the
/// identifiability note, which the report gives beside it), each at its hidden value; the
/// report says where the greedy one went.
#[test]
fn a_pair_the_first_effect_stands_in_for_is_found_from_another_first_effect() {
    use synth::Controller::{Fl, FlShipped};
    let notrack: &[&str] = &["z_track", "v_track"];
    for (seed, controller, rate, corner) in [(2132, Fl, 2e3, Some(500.0)), (1132, FlShipped, 1e3, None)] {
        let (s, dg) = synth_diagnosed(&rig_log("magnetic_saturation+mass_offset", seed, controller, rate, corner, notrack));
        let what = format!("seed {seed}");
        let named: Vec<&str> = dg.effects.iter().map(|e| e.effect).collect();
        println!("{what}: {named:?} at {:.3}: {}", dg.rho_holdout_after(), dg.reason);
        let r = dg.restart.as_ref().unwrap_or_else(|| panic!("{what}: no restart: {}", dg.reason));
        assert_eq!(r.greedy_first, "gap_sensor_gain", "{what}");
        assert!(r.greedy_rho_holdout > diagnose::RHO_NONE, "{what}: {}", r.greedy_rho_holdout);
        assert!(dg.rho_holdout_after() <= diagnose::RHO_NONE, "{what}: held out at {:.3}", dg.rho_holdout_after());
        assert_eq!(named.len(), 2, "{what}: {named:?}");
        let sat = dg.effects.iter().find(|e| e.effect == "magnetic_saturation").unwrap_or_else(|| panic!("{what}: {named:?}"));
        let other = dg.effects.iter().find(|e| e.effect != "magnetic_saturation").unwrap();
        let mut wrong = Vec::new();
        let b_sat = s.effect_params.iter().filter(|(k, _)| *k == "B_sat");
        values_within(&what, b_sat, sat.params.iter(), 0.01, &mut wrong);
        match other.effect {
            "mass_offset" => {
                values_within(&what, s.effect_params.iter().filter(|(k, _)| *k == "m_payload"), other.params.iter(), 0.02, &mut wrong)
            }
            e => {
                assert!(
                    diagnose::why_alike(e, "mass_offset").is_some(),
                    "{what}: {e} beside the saturation, not the payload nor its alike"
                );
                // ... and the report says so.
                let alike = dg.alike_beside();
                assert!(alike.iter().any(|a| a.named == e && a.alike == "mass_offset"), "{what}: {alike:?}");
            }
        }
        assert!(wrong.is_empty(), "{wrong:?}");
    }
}

/// Without the track states a payload and a force law weaker by the same factor give the
/// magnet the same equation of motion (the docs' identifiability note): whichever is named,
/// the other is reported beside it as explaining the record as well, with what would tell them
/// apart. With the track states logged the payload is named alone.
#[test]
fn a_payload_without_the_track_states_is_reported_beside_the_weaker_force_law() {
    let o = rig_log("mass_offset", 164, synth::Controller::FlShipped, 1e4, Some(500.0), &["z_track", "v_track"]);
    let (_, dg) = synth_diagnosed(&o);
    let alt: Vec<&str> = dg.alternatives().iter().map(|(c, _)| c.effect).collect();
    println!("without the track states: {} beside {alt:?}", dg.effect);
    let other = match dg.effect.as_str() {
        "mass_offset" => "flux_leakage",
        "flux_leakage" => "mass_offset",
        e => panic!("named {e}, neither the payload nor the force law"),
    };
    assert!(alt.contains(&other), "{other} not reported as an alternative: {alt:?}");
    assert!(diagnose::why_alike(&dg.effect, other).is_some());
    let (_, dg) = synth_diagnosed(&synth::Options { logger: synth::DataLogger::default(), ..o });
    let alt: Vec<&str> = dg.alternatives().iter().map(|(c, _)| c.effect).collect();
    println!("with them: {} beside {alt:?}", dg.effect);
    assert_eq!(dg.effect, "mass_offset");
    assert!(alt.is_empty(), "{alt:?}");
}

/// A misfit many times the noise is not noise: an amplifier lag of 1.36 ms under the rig FL at
/// 5 kHz with the sensor noise low-passed at 300 Hz left the base model at 25 times the noise,
/// and the noise models estimated from those residuals took the Hall and current noise for a
/// random walk at σ ≈ 0, so the lag itself left 2.7 times the noise (`unexplained`). Estimated
/// again from the lag's residuals, the lag is named alone at its size.
#[test]
fn the_noise_models_from_a_model_that_explains_the_misfit() {
    let (s, dg) = synth_diagnosed(&rig_log("amplifier_lag", 1108, synth::Controller::Fl, 5e3, Some(300.0), &[]));
    let named: Vec<&str> = dg.effects.iter().map(|e| e.effect).collect();
    println!("{} {named:?}: {} (noise from {:?})", dg.effect, dg.reason, dg.noise_judged_on);
    assert_eq!(named, ["amplifier_lag"], "{}", dg.reason);
    assert_eq!(dg.noise_judged_on.as_deref(), Some("amplifier_lag"));
    let mut wrong = Vec::new();
    params_within("amplifier_lag", &s.effect_params, &dg, 0.06, &mut wrong);
    assert!(wrong.is_empty(), "{wrong:?}");
    assert!(dg.rho_holdout_after() < diagnose::RHO_NONE, "held out at {:.2} times the noise", dg.rho_holdout_after());
}

/// A batch's summary says which records another effect explains as well: the payload without
/// the track states (seed 164, as above) lists the force law or the payload beside the effect
/// named, an effect-free record nothing.
#[test]
fn a_batch_summary_lists_the_effects_a_record_does_not_tell_apart() {
    let dir = tmpdir("batch-alt");
    let recs = dir.join("records");
    std::fs::create_dir_all(&recs).unwrap();
    for (name, effect, seed, drop) in [("payload", "mass_offset", "164", true), ("nothing", "none", "41", false)] {
        let csv = recs.join(format!("{name}.csv"));
        let mut args = vec!["synth-record", "--effect", effect, "--seed", seed, "--controller", "fl-shipped", "--noise-corner", "500"];
        args.extend(["--duration", "8", "--out", csv.to_str().unwrap()]);
        if drop {
            args.extend(["--drop", "z_track", "--drop", "v_track"]);
        }
        let r = maglev(&args);
        assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    }
    let out = dir.join("diag");
    let pattern = format!("{}/*.csv", recs.display());
    let r = maglev_diagnose(&pattern, "rig-fitted", &out);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let csv = std::fs::read_to_string(out.join("summary.csv")).unwrap();
    let mut rows = csv.lines();
    let header: Vec<&str> = rows.next().unwrap().split(',').collect();
    let col = header.iter().position(|h| *h == "alternatives").expect("an alternatives column");
    let effect_col = header.iter().position(|h| *h == "effect").unwrap();
    for row in rows {
        // The fields are quoted where they may hold commas; these rows' do not.
        let f: Vec<&str> = row.split(',').collect();
        let (effect, alt) = (f[effect_col], f[col].trim_matches('"'));
        println!("{row}");
        if row.contains("payload.csv") {
            let other = match effect {
                "mass_offset" => "flux_leakage",
                "flux_leakage" => "mass_offset",
                e => panic!("named {e}: {row}"),
            };
            assert!(alt.contains(other), "{row}");
        } else {
            assert_eq!((effect, alt), ("none", ""), "{row}");
        }
    }
    let md = std::fs::read_to_string(out.join("summary.md")).unwrap();
    assert!(md.contains("as well (not told apart)"), "{md}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// An accelerometer gain above 1 on a rig's own log under the fast PD logged at 1 kHz: the
/// voltage between the logger's samples moves the flux by several Hall noise σ over a window,
/// where the windows between the fitting windows do not count for most candidates (a smaller
/// accelerometer gain takes up part of that voltage's misfit in every window alike); a larger
/// gain carries more of it, so they count for it. The held-out part's small set-point steps
/// cannot confirm the gain (its held-out ρ within 0.5 % of the base's), the windows between do.
/// The same log without the gain stays `none`.
#[test]
fn an_accelerometer_gain_above_one_is_confirmed_between_the_windows_of_a_slow_logger() {
    let drop = ["z_track", "v_track", "F_track"];
    // The value: the voltage between the samples still shrinks its deviation from 1 a little.
    let dg = confirmed_between(&rig_log("accel_gain", 601, synth::Controller::PdFast, 1e3, None, &drop), false, 0.03, 702);
    let c = &dg.candidates[dg.chosen.expect("a first effect")];
    // The held-out part alone does not name it.
    assert!(
        c.rho_holdout > diagnose::RHO_SMALL_STEP * dg.base_rho_holdout,
        "held out {:.4} (base {:.4})",
        c.rho_holdout,
        dg.base_rho_holdout
    );
    assert!(c.nrmse_holdout < dg.nrmse_before, "held-out NRMSE {:.4} (base {:.4})", c.nrmse_holdout, dg.nrmse_before);
}

/// A sensor delay on a rig's own log (no track states, no `F_track`): the held-out part's small
/// set-point steps cannot confirm it, the windows between the fitting windows do (a 0.73 ms
/// delay under the rig FL at 10 kHz with 500 Hz noise: ΔBIC above the strong path's, the
/// held-out ρ less than 5 % lower); the same log without the delay stays `none`.
#[test]
fn a_sensor_delay_is_confirmed_between_the_fitting_windows() {
    let drop = ["z_track", "v_track", "F_track"];
    let dg = confirmed_between(&rig_log("sensor_delay", 379, synth::Controller::Fl, 1e4, Some(500.0), &drop), true, 0.08, 315);
    let c = &dg.candidates[dg.chosen.expect("a first effect")];
    // Neither path through the held-out part alone names it.
    assert!(c.delta_bic > diagnose::DBIC_STRONG, "ΔBIC {:.0}", c.delta_bic);
    assert!(c.rho_holdout > diagnose::RHO_STEP * dg.base_rho_holdout, "held out {:.3} (base {:.3})", c.rho_holdout, dg.base_rho_holdout);
}

/// A sensor delay under the shipped FL logged at 2 kHz without `F_track`: its flux loop runs
/// between the logger's samples, so the windows between the fitting windows do not count for
/// most candidates (the voltage between the samples misfits every window alike, and a smaller
/// accelerometer gain or a stiffer track takes up part of it there too) — but a delay of the
/// gap reading changes the reading, not the model's response to that voltage, and they count
/// for it: named (the held-out part alone cannot: within 0.5 % of the base's ρ), the value
/// within 5 % (1.141 ms), and the same firmware's log without the delay stays `none`.
#[test]
fn a_delay_of_the_gap_reading_is_confirmed_between_the_windows_where_the_flux_loop_runs_between_the_samples() {
    let drop = ["F_track"];
    let dg = confirmed_between(&rig_log("sensor_delay", 418, synth::Controller::FlShipped, 2e3, None, &drop), false, 0.05, 354);
    let c = &dg.candidates[dg.chosen.expect("a first effect")];
    assert!(c.delta_bic > diagnose::DBIC_STRONG, "ΔBIC {:.0}", c.delta_bic);
    assert!(
        c.rho_holdout > diagnose::RHO_SMALL_STEP * dg.base_rho_holdout,
        "held out {:.4} (base {:.4})",
        c.rho_holdout,
        dg.base_rho_holdout
    );
}

/// A delay of the gap reading the kinematics confirm (`Between::delay_confirm`): under the
/// shipped FL logged at 2 kHz with 300 Hz sensor noise and without `F_track`, whose flux loop
/// runs between the logger's samples, the shooting's evidence for the delay is weak (ΔBIC −216
/// alone; −318 beside a flux leakage, Δ between above the path's −300) and neither path of the
/// shooting names it — but with the gap read that late the accelerometer predicts the curvature
/// of the magnet's measured position (gap plus `z_track`, no model in it) better on both parts.
/// A delay alone and a flux leakage with a delay (the acceptance matrix's draw 2026, seed 130)
/// are named, every parameter within 10 % (the delay 8 % long and short); the same firmware's
/// effect-free log stays `none`.
#[test]
fn a_delay_of_the_gap_reading_the_kinematics_confirm_is_named() {
    use synth::Controller::FlShipped;
    let drop = ["F_track"];
    for (effect, seed) in [("sensor_delay", 560), ("flux_leakage+sensor_delay", 130)] {
        let (s, dg) = synth_diagnosed(&rig_log(effect, seed, FlShipped, 2e3, Some(300.0), &drop));
        let mut named: Vec<&str> = dg.effects.iter().map(|e| e.effect).collect();
        named.sort();
        println!("{effect} {seed}: {named:?}: {}", dg.reason);
        let mut hidden: Vec<&str> = effect.split('+').collect();
        hidden.sort();
        assert_eq!(named, hidden, "{effect} {seed}: {}", dg.reason);
        let mut wrong = Vec::new();
        values_within(effect, &s.effect_params, dg.effects.iter().flat_map(|e| e.params.iter()), 0.1, &mut wrong);
        assert!(wrong.is_empty(), "{wrong:?}");
        let k = dg.delay_shift.expect("the named delay's kinematics");
        assert!(k.confirms(), "{k:?}");
        assert!(dg.reason.contains("the kinematics confirm the delay"), "{}", dg.reason);
        // Not by the windows between alone: the delay's own step was not decisive there.
        let c = if dg.effects[0].effect == "sensor_delay" {
            &dg.candidates[dg.chosen.expect("a first effect")]
        } else {
            &dg.steps.first().expect("a second effect").chosen
        };
        assert!(
            c.delta_bic > diagnose::DBIC_BETWEEN || c.delta_ss_between.is_nan() || c.delta_ss_between >= diagnose::DSS_BETWEEN,
            "ΔBIC {:.0}, Δ between {:.0}",
            c.delta_bic,
            c.delta_ss_between
        );
    }
    let (_, none) = synth_diagnosed(&rig_log("none", 528, FlShipped, 2e3, Some(300.0), &drop));
    assert_eq!(none.effect, "none", "{}", none.reason);
}

/// An effect whose full prediction of the held-out part is worse than the base model's in the
/// headline channel is not named (`diagnose::NRMSE_WORSE`), however its whitened residuals
/// compare: the rig FL's effect-free log at 1 kHz without `F_track` (seed 803) had a second
/// track mode of 200 kg at 13.1 Hz, undamped (both at their bounds), named at a held-out ρ of
/// 0.97 (base 1.10) while the accelerometer's held-out NRMSE went from 0.835 to 1.137; it is
/// `none`.
#[test]
fn an_effect_that_predicts_the_held_out_part_worse_is_not_named() {
    let (_, dg) = synth_diagnosed(&rig_log("none", 803, synth::Controller::Fl, 1e3, None, &["F_track"]));
    assert_eq!(dg.effect, "none", "{}", dg.reason);
}

/// Where the voltage between a slow logger's samples misfits every window alike (the windows
/// between do not count), an effect that attenuates a noisy input is not added beside another
/// one unless the kinematics confirm it (`Search::stacks_an_attenuator`): the rig FL's log at
/// 1 kHz with 500 Hz noise and none of the track states and `F_track` (seed 968) was named an
/// eddy current with an accelerometer gain of 0.896 beside it; it is the eddy current alone,
/// within 10 %.
#[test]
fn an_attenuator_is_not_stacked_on_another_where_the_unlogged_voltage_misfits_every_window() {
    let drop = ["z_track", "v_track", "F_track"];
    let (s, dg) = synth_diagnosed(&rig_log("eddy_current", 968, synth::Controller::Fl, 1e3, Some(500.0), &drop));
    assert!(!dg.between_counts(), "unlogged flux {:.1}: the windows between count", dg.unlogged_flux);
    let named: Vec<&str> = dg.effects.iter().map(|e| e.effect).collect();
    assert_eq!(named, ["eddy_current"], "{}", dg.reason);
    let mut wrong = Vec::new();
    params_within("eddy_current", &s.effect_params, &dg, 0.1, &mut wrong);
    assert!(wrong.is_empty(), "{wrong:?}");
}

/// Where the base model's Hall and current residuals walk in the prediction (a slow logger's
/// sample of a voltage that is rough at the loop's rate: the rig's FL and slow PD with white
/// sensor noise at 1 kHz), a candidate carries the accelerometer's walk at its own gain, and
/// the gain is no longer shrunk by that voltage's error (errors in variables): the effect-free
/// log without `F_track` stays `none` with its accelerometer gain fitted within 3 % of 1 (0.757
/// and named, ΔBIC −1166, with the walk held at the base's), and a gain of 1.081 under the slow PD
/// is named within 3 % (1.002, `none`, before).
#[test]
fn a_rough_logged_voltage_does_not_shrink_the_accelerometer_gain() {
    let drop = ["F_track"];
    let (_, none) = synth_diagnosed(&rig_log("none", 41, synth::Controller::Fl, 1e3, None, &drop));
    println!("{}: walk in the input {:?}", none.effect, none.walk_in_input);
    assert_eq!(none.effect, "none", "{}", none.reason);
    assert!(none.walk_in_input.is_some_and(|f| f > 0.0) && none.accel_walk_scales, "{:?}", none.walk_in_input);
    let gain =
        none.candidates.iter().find(|c| c.effect == "accel_gain").and_then(|c| c.params.first()).expect("an accelerometer gain fitted");
    assert!((gain.value - 1.0).abs() < 0.03, "accelerometer gain {:.3}", gain.value);
    let (s, dg) = synth_diagnosed(&rig_log("accel_gain", 601, synth::Controller::Pd, 1e3, None, &drop));
    let named: Vec<&str> = dg.effects.iter().map(|e| e.effect).collect();
    println!("{named:?}: {}", dg.reason);
    assert_eq!(named, ["accel_gain"], "{}", dg.reason);
    let mut wrong = Vec::new();
    params_within("accel_gain", &s.effect_params, &dg, 0.03, &mut wrong);
    assert!(wrong.is_empty(), "{wrong:?}");
}

/// The accelerometer against the curvature of the magnet's measured position (gap plus track
/// displacement; `diagnose::kinematics`), where the shooting cannot fit its gain: the shipped FL
/// below 10 kHz holds the flux to the noisy Hall reading, and the accelerometer's gain is not
/// fitted there. The ratio is the generator's hidden gain within 3 % and at least 6 standard
/// errors from 1; on the same firmware's effect-free records it is within 3 % of 1 and 4
/// standard errors. Without `z_track` there is no comparison, and a diagnosis reports it.
#[test]
fn the_accelerometer_against_the_measured_position_reads_its_gain_where_the_flux_is_held() {
    use synth::Controller::FlShipped;
    let cases: [(&str, u64, f64, Option<f64>); 8] = [
        ("accel_gain", 601, 2e3, None),
        ("accel_gain", 602, 2e3, Some(500.0)),
        ("accel_gain", 77, 1e3, None),
        ("accel_gain", 80, 5e3, Some(500.0)),
        ("none", 41, 2e3, None),
        ("none", 42, 1e3, Some(500.0)),
        ("none", 41, 5e3, None),
        ("none", 43, 2e3, Some(500.0)),
    ];
    let out: Vec<_> = cases
        .par_iter()
        .map(|&(effect, seed, rate, corner)| {
            let s = synth::synth(&rig_log(effect, seed, FlShipped, rate, corner, &["F_track"])).unwrap_or_else(|e| panic!("{effect}: {e}"));
            let m = s.base.model().expect("the base model");
            let kin = diagnose::kinematics::kinematics(&s.record, &m);
            (s, kin)
        })
        .collect();
    let mut wrong = Vec::new();
    for (&(effect, seed, rate, corner), (s, kin)) in cases.iter().zip(&out) {
        let what = format!("{effect} seed {seed} {rate} Hz noise corner {corner:?}");
        let Some(k) = kin else {
            wrong.push(format!("{what}: no comparison"));
            continue;
        };
        let truth = s.effect_params.get("accel_gain").copied().unwrap_or(1.0);
        println!("{what}: {:.4} ± {:.4} ({:+.1} se), truth {truth:.4}", k.gain, k.se, k.z());
        let (tol, z_ok) = if effect == "none" { (0.03, k.z().abs() < 4.0) } else { (0.03, k.z().abs() >= 6.0) };
        if ((k.gain - truth) / truth).abs() > tol || !z_ok {
            wrong.push(format!("{what}: {:.4} ± {:.4} ({:+.1} se) for {truth:.4}", k.gain, k.se, k.z()));
        }
    }
    assert!(wrong.is_empty(), "{}", wrong.join("\n"));
    // Without the track's displacement the magnet's position is not measured.
    let mut rec = out[0].0.record.clone();
    rec.z_track = None;
    assert!(diagnose::kinematics::kinematics(&rec, &out[0].0.base.model().unwrap()).is_none());
}

/// Where the flux is held to the Hall reading (the shipped FL below 10 kHz) the shooting does
/// not fit the accelerometer's gain; the kinematics name it (`diagnose::kinematics::kinematic_gain`):
/// the ratio of the accelerometer to the curvature of the measured position on the fitting part,
/// confirmed on the held-out part, whose curvature it predicts better than the model's gain.
/// Named alone on two records (2 and 5 kHz, coloured and white noise, no `F_track`), within 3 %
/// of the generator's hidden gain, the updated model carrying it; with a flux leakage beside it
/// (2 kHz) both are named, the gain first, every parameter within 3 %; the same firmware's
/// effect-free record at 2 kHz is looked at the same way and stays `none`.
#[test]
fn an_accelerometer_gain_where_the_flux_is_held_is_named_by_the_kinematics() {
    use synth::Controller::FlShipped;
    let cases: [(&str, u64, f64, Option<f64>); 4] = [
        ("accel_gain", 602, 2e3, Some(500.0)),
        ("accel_gain", 79, 5e3, None),
        ("accel_gain+flux_leakage", 972, 2e3, Some(500.0)),
        ("none", 41, 2e3, None),
    ];
    let out: Vec<_> = cases
        .par_iter()
        .map(|&(effect, seed, rate, corner)| synth_diagnosed(&rig_log(effect, seed, FlShipped, rate, corner, &["F_track"])))
        .collect();
    let mut wrong = Vec::new();
    for (&(effect, seed, rate, _), (s, dg)) in cases.iter().zip(&out) {
        let what = format!("{effect} seed {seed} at {rate} Hz");
        let named: Vec<(&str, &str)> = dg.effects.iter().map(|e| (e.effect, e.variant)).collect();
        println!("{what}: {named:?}; {:?}\n  {}", dg.kinematic_gain, dg.reason);
        if !dg.flux_held {
            wrong.push(format!("{what}: the flux is not held"));
        }
        let Some(k) = dg.kinematic_gain else {
            wrong.push(format!("{what}: no kinematics on the fitting and held-out parts"));
            continue;
        };
        if effect == "none" {
            if !named.is_empty() || k.names() {
                wrong.push(format!("{what}: {named:?} named"));
            }
            continue;
        }
        let expected: Vec<&str> = effect.split('+').collect();
        if named.first() != Some(&("accel_gain", diagnose::KINEMATICS_VARIANT)) || named.iter().map(|n| n.0).collect::<Vec<_>>() != expected
        {
            wrong.push(format!("{what}: {named:?} ({})", dg.reason));
            continue;
        }
        values_within(&what, &s.effect_params, dg.effects.iter().flat_map(|e| &e.params), 0.03, &mut wrong);
        if dg.updated.get("accel_gain") != k.fit.gain || k.nrmse_after >= k.nrmse_before {
            wrong.push(format!("{what}: updated gain {} for {k:?}", dg.updated.get("accel_gain")));
        }
        // What the named gain leaves of the ratio over the whole record: nothing decisive.
        if dg.kinematics_point_to_accel_gain().is_some() {
            wrong.push(format!("{what}: the kinematics still point to a gain: {:?}", dg.kinematics_updated));
        }
    }
    assert!(wrong.is_empty(), "{}", wrong.join("\n"));
}

/// A fitted accelerometer gain the kinematics contradict is not named
/// (`Between::kinematics_contradict`): under the shipped FL at 5 kHz with 500 Hz noise a magnetic
/// saturation and a Hall offset were each named with a gain of 0.5 (at its bound) beside them,
/// ΔBIC −1146 for the saturation's, while the accelerometer reads the measured motion within 2 %
/// of the base model's gain. Each record's effect is named alone, within 3 % of the hidden value,
/// and the gain the last round fitted, decisive on the fitting part, is one the kinematics with
/// its model contradict.
#[test]
fn an_accelerometer_gain_the_kinematics_contradict_is_not_named() {
    use synth::Controller::FlShipped;
    let cases: [(&str, u64); 2] = [("magnetic_saturation", 918), ("hall_offset", 954)];
    let out: Vec<_> = cases
        .par_iter()
        .map(|&(effect, seed)| synth_diagnosed(&rig_log(effect, seed, FlShipped, 5e3, Some(500.0), &["F_track"])))
        .collect();
    let mut wrong = Vec::new();
    for (&(effect, seed), (s, dg)) in cases.iter().zip(&out) {
        let what = format!("{effect} seed {seed}");
        let named: Vec<&str> = dg.effects.iter().map(|e| e.effect).collect();
        println!("{what}: {named:?}: {}", dg.reason);
        if named != [effect] {
            wrong.push(format!("{what}: {named:?} ({})", dg.reason));
            continue;
        }
        params_within(&what, &s.effect_params, dg, 0.03, &mut wrong);
        let Some(c) = dg.stopped.iter().find(|c| c.effect == "accel_gain" && c.refined) else {
            wrong.push(format!("{what}: no accelerometer gain fitted in full in the last round"));
            continue;
        };
        let k =
            diagnose::kinematics::kinematics(&s.record, &c.fitted.model().expect("the candidate's model")).expect("z_track and a_magnet");
        println!(
            "  accel_gain {:.4} at ΔBIC {:.0}, held out {:.3}; kinematics {:.4} ± {:.4}",
            c.params[0].value, c.delta_bic, c.rho_holdout, k.gain, k.se
        );
        if !(c.delta_bic < diagnose::DBIC_MIN && k.contradicts(c.params[0].value) && !k.decisive_against(1.0)) {
            wrong.push(format!("{what}: accel_gain {:?} at ΔBIC {:.0}, kinematics {k:?}", c.params, c.delta_bic));
        }
    }
    assert!(wrong.is_empty(), "{}", wrong.join("\n"));
}

/// An accelerometer gain that the fitting part shows only weakly, confirmed by the kinematics
/// (the accelerometer against the curvature of the magnet's measured position, with the
/// candidate's model; `Between::kinematics_confirm`): the rig FL at 1 kHz with 500 Hz sensor
/// noise, whose logged voltage leaves the flux's path between the samples out of every window,
/// a gain of 1.081 fitted at ΔBIC −159 with the held-out ρ 2.9 % lower — short of the 5 % and
/// of the between path's −300 — and the kinematics 1.076, 19 standard errors from 1. Named,
/// and within 3 % of the hidden gain (`none` before); the same firmware's effect-free record
/// stays `none`.
#[test]
fn an_accelerometer_gain_the_kinematics_confirm_is_named_where_the_fit_alone_is_not_decisive() {
    use synth::Controller::Fl;
    let (s, dg) = synth_diagnosed(&rig_log("accel_gain", 601, Fl, 1e3, Some(500.0), &[]));
    let named: Vec<&str> = dg.effects.iter().map(|e| e.effect).collect();
    println!("{named:?}: {}", dg.reason);
    assert_eq!(named, ["accel_gain"], "{}", dg.reason);
    let c = dg.first_named().expect("the candidate named");
    let k = dg.localization.kinematics.expect("the record logs z_track and a_magnet");
    println!(
        "ΔBIC {:.0}, held out {:.4} of the base's; kinematics {:.4} ± {:.4}",
        c.delta_bic,
        c.rho_holdout / dg.base_rho_holdout,
        k.gain,
        k.se
    );
    // Neither the held-out step nor the windows between would name it.
    assert!(c.delta_bic > diagnose::DBIC_BETWEEN && c.rho_holdout > diagnose::RHO_STEP * dg.base_rho_holdout, "ΔBIC {}", c.delta_bic);
    assert!(k.decisive(), "{k:?}");
    let mut wrong = Vec::new();
    params_within("accel_gain", &s.effect_params, &dg, 0.03, &mut wrong);
    assert!(wrong.is_empty(), "{wrong:?}");
    // The gain named takes up the ratio: the report points to no other.
    assert!(dg.kinematics_point_to_accel_gain().is_none(), "{:?}", dg.kinematics_updated);
    let (_, none) = synth_diagnosed(&rig_log("none", 41, Fl, 1e3, Some(500.0), &[]));
    assert_eq!(none.effect, "none", "{}", none.reason);
    assert!(none.kinematics_point_to_accel_gain().is_none(), "{:?}", none.kinematics_updated);
}

/// The averaged coil equation (`diagnose::coil_average`: eq 3 over 100 ms spans, the mean
/// voltage less the flux's change through the coil against the mean current). Under the shipped
/// FL logged below 10 kHz the flux loop runs between the logger's samples: at 5 kHz with
/// coloured noise the flux is corrected towards the Hall reading and the shooting's evidence of a
/// coil resistance is weak (ΔBIC −110 and −625 on these records, `none` before), at 2.5 kHz it
/// is held to the reading and the shooting does not fit the resistance at all. The averaged
/// equation names it on both parts of each record (16–30 standard errors from the base's at 5 kHz)
/// and the value is within 2 %; the effect-free records stay `none`, the equation within 3
/// standard errors of the base's resistance on both parts.
#[test]
fn the_averaged_coil_equation_names_a_coil_resistance_the_shooting_cannot() {
    use synth::Controller::FlShipped;
    let rig = ["z_track", "v_track", "F_track"];
    // (effect, seed, rate, noise corner, the rig's log: without the track states and F_track)
    let cases: [(&str, u64, f64, Option<f64>, bool); 5] = [
        ("coil_resistance", 1221, 5e3, Some(300.0), false),
        ("coil_resistance", 1223, 5e3, Some(500.0), false),
        ("coil_resistance", 1216, 2.5e3, Some(300.0), true),
        ("none", 1243, 5e3, None, true),
        // An accelerometer gain fitted at its bound of 0.5 (the flux corrected at gain 0.67) is
        // not named (`CandidateResult::at_bound`): it was, at ΔBIC −1273.
        ("none", 1246, 5e3, Some(500.0), true),
    ];
    let out: Vec<_> = cases
        .par_iter()
        .map(|&(e, seed, rate, corner, log)| synth_diagnosed(&rig_log(e, seed, FlShipped, rate, corner, if log { &rig[..] } else { &[] })))
        .collect();
    let mut wrong = Vec::new();
    for (&(effect, seed, rate, corner, _), (s, dg)) in cases.iter().zip(&out) {
        let what = format!("{effect} seed {seed} {rate} Hz, noise corner {corner:?}");
        let c = dg.coil_average.unwrap_or_else(|| panic!("{what}: no averaged coil equation"));
        println!("{what}: {} ({}); truth {:?}; held {}; coil {c:?}", dg.effect, dg.reason, s.effect_params, dg.flux_held);
        if dg.effect != effect {
            wrong.push(format!("{what}: {} named", dg.effect));
        }
        if effect == "none" {
            if c.fit.z().abs() > 3.0 || c.hold.z().abs() > 3.0 {
                wrong.push(format!("{what}: the averaged coil equation {c:?}"));
            }
            if seed == 1246 && !dg.candidates.iter().any(|c| c.effect == "accel_gain" && c.at_bound.is_some()) {
                wrong.push(format!("{what}: the accelerometer gain is not at its bound"));
            }
            continue;
        }
        if !dg.coil_average_named() || dg.effects.len() != 1 {
            wrong.push(format!("{what}: {} named, not the coil's resistance from the averaged equation alone", dg.effects_label()));
        }
        if c.nrmse_after >= c.nrmse_before {
            wrong.push(format!("{what}: the held-out balance is not predicted better ({c:?})"));
        }
        params_within(&what, &s.effect_params, dg, 0.02, &mut wrong);
        // The record's resistance is written to the updated model (and so to the FMU).
        let r = dg.updated.get("R");
        values_within(
            &what,
            &s.effect_params,
            [diagnose::candidates::Value { name: "R".into(), value: r, se: 0.0, unit: "Ohm".into() }].iter(),
            0.02,
            &mut wrong,
        );
    }
    assert!(wrong.is_empty(), "{}", wrong.join("\n"));
}

/// The coil's resistance named from the averaged coil equation, end to end through the CLI: the
/// shipped FL's rig log at 2.5 kHz (the flux held to the Hall reading, the shooting does not fit
/// the resistance) is answered `coil_resistance`; report.json says which relation named it and
/// what it read; the re-packaged FMU starts with the resistance; and diagnosed again against
/// the written parameters, the record has nothing left to explain.
#[test]
fn the_averaged_coil_equation_s_resistance_reaches_the_report_and_the_fmu() {
    common::fmus();
    let dir = tmpdir("coil");
    let csv = dir.join("rec.csv");
    let mut args = vec!["synth-record", "--effect", "coil_resistance", "--seed", "1216", "--controller", "fl-shipped", "--rate", "2500"];
    args.extend(["--noise-corner", "300", "--duration", "16", "--drop", "z_track", "--drop", "v_track", "--drop", "F_track"]);
    args.extend(["--out", csv.to_str().unwrap()]);
    let r = maglev(&args);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let out = dir.join("diag");
    let r = maglev_diagnose(csv.to_str().unwrap(), "rig-fitted", &out);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let j: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    assert_eq!(j["effect"], "coil_resistance", "{}", j["reason"]);
    assert_eq!(j["effects"][0]["variant"], diagnose::COIL_AVERAGE_VARIANT);
    let c = &j["coil_average"];
    assert_eq!(c["names_coil_resistance"], true, "{c}");
    let r_fit = j["parameters"]["R"]["value"].as_f64().unwrap();
    assert_eq!(c["fit"]["r_ohm"].as_f64().unwrap(), r_fit);
    let truth = std::fs::read_to_string(dir.join("rec.truth.toml")).unwrap();
    let t: f64 = truth.lines().find_map(|l| l.strip_prefix("R = ")).unwrap().parse().unwrap();
    assert!(((r_fit - t) / t).abs() < 0.02, "fitted {r_fit}, true {t}");
    assert!(std::fs::read_to_string(out.join("report.md")).unwrap().contains("The coil's resistance, from the averaged coil equation"));
    // The FMU starts with the record's resistance.
    let mut sys = maglev_cli::master::System::new();
    sys.add("plant", &out.join("MaglevPlant.fmu")).unwrap();
    let u = sys.var("plant", "u").unwrap();
    sys.simulate(0.0, 0.01, 1e-4, &["plant.gap"], &mut |_, s| s.set_real(&u, 4.8)).unwrap();
    assert_eq!(sys.get(&sys.var("plant", "R").unwrap()).unwrap(), r_fit);
    // Against the updated parameters the averaged equation is not decisive and nothing is named.
    let again = dir.join("again");
    let r = maglev_diagnose(csv.to_str().unwrap(), out.join("params.toml").to_str().unwrap(), &again);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let j2: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(again.join("report.json")).unwrap()).unwrap();
    assert_eq!(j2["effect"], "none", "{}", j2["reason"]);
    assert_eq!(j2["coil_average"]["names_coil_resistance"], false);
    let _ = std::fs::remove_dir_all(&dir);
}
