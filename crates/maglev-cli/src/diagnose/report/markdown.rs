//! report.md: the answer, the method, the localization, the candidates and the plots, readable
//! without having run anything.

use crate::diagnose::shoot::Data;
use crate::diagnose::{Diagnosis, DBIC_MIN, RESTARTS, RHO_NONE, RHO_TIE, RHO_UNEXPLAINED, WHITE_MAX_LAG1};

fn fmt_val(v: f64, unit: &str) -> String {
    match unit {
        "m" => format!("{:.4} mm", v * 1e3),
        "s" => format!("{:.3} ms", v * 1e3),
        "" => format!("{v}"),
        u => format!("{v:.5} {u}"),
    }
}

fn fmt_se(v: f64, unit: &str) -> String {
    if !v.is_finite() {
        return "-".into();
    }
    match unit {
        "m" => format!("{:.2e} mm", v * 1e3),
        "s" => format!("{:.2e} ms", v * 1e3),
        "" => "-".into(),
        u => format!("{v:.2e} {u}"),
    }
}

/// report.md.
pub fn markdown(diag: &Diagnosis, d: &Data, base_label: &str, fmu_written: bool) -> String {
    let rec = d.rec;
    let dt = rec.dt;
    let loc = &diag.localization;
    let mut s = String::new();
    s.push_str(&format!("# Diagnosis of `{}`\n\n", rec.source.display()));
    s.push_str(&format!("Base model: **{base_label}**. Answer: **`{}`**.\n\n{}.\n\n", diag.effect, diag.reason));
    if !diag.effects.is_empty() {
        let names = diag.effects.iter().map(|e| format!("**{}**", e.label())).collect::<Vec<_>>().join(" and ");
        s.push_str(&format!(
            "The updated model is the base model with {names} switched on{}:\n\n| effect | parameter | value | standard error |\n|---|---|---|---|\n",
            if diag.effects.len() > 1 { " (in order of importance; values of their joint fit)" } else { "" }
        ));
        for e in &diag.effects {
            for p in &e.params {
                s.push_str(&format!("| {} | `{}` | {} | {} |\n", e.label(), p.name, fmt_val(p.value, &p.unit), fmt_se(p.se, &p.unit)));
            }
        }
        s.push('\n');
        for (c, dbic) in diag.alternatives() {
            let values = c.params.iter().map(|p| format!("`{}` = {}", p.name, fmt_val(p.value, &p.unit))).collect::<Vec<_>>().join(", ");
            let why = crate::diagnose::why_alike(diag.effects[0].effect, c.effect).map_or(String::new(), |w| format!(": {w}"));
            s.push_str(&format!(
                "**{}** explains the record as well ({values}; BIC {:.0} {} {}'s, held out {:.3} against {:.3}): this record does not tell the two apart{why}.\n\n",
                c.label(),
                dbic.abs(),
                if dbic >= 0.0 { "above" } else { "below" },
                diag.effects[0].label(),
                c.rho_holdout,
                diag.first_named().map_or(f64::NAN, |n| n.rho_holdout),
            ));
        }
    }
    for a in diag.alike_beside() {
        s.push_str(&format!(
            "Without the track states, **{}** in place of **{}** would explain the record alike: {}.\n\n",
            a.alike, a.named, a.why
        ));
    }
    let (ch, part) = (
        diag.nrmse_channel.name(),
        format!("On the held-out part ({:.2}-{:.2} s, never used for fitting)", diag.n_fit as f64 * dt, diag.n as f64 * dt),
    );
    if diag.effects.is_empty() {
        s.push_str(&format!(
            "{part} the base model's NRMSE of `{ch}`, the channel where it disagrees most, is **{:.4}**; averaged over all channels {:.4}; the residuals are {:.2} times the noise. No effect is named, so the updated model is the base model.\n\n",
            diag.nrmse_before, diag.nrmse_mean_before, diag.base_rho_holdout,
        ));
    } else if diag.coil_average_named() && diag.effects.len() == 1 {
        s.push_str(&format!(
            "{part} the base model's NRMSE of `{ch}`, the channel where it disagrees most, is **{:.4}**; averaged over all channels {:.4}; the residuals are {:.2} times the noise. The coil's resistance named below is named from the averaged coil equation, not from these predictions; its gap shrink is that equation's (below).\n\n",
            diag.nrmse_before, diag.nrmse_mean_before, diag.base_rho_holdout,
        ));
    } else if diag.only_kinematics_named() {
        s.push_str(&format!(
            "{part} the base model with the accelerometer's gain below has an NRMSE of `{ch}`, the channel where it disagrees most, of **{:.4}**; averaged over all channels {:.4}; the residuals are {:.2} times the noise. No other effect is named, so the updated model is that model.\n\n",
            diag.nrmse_before, diag.nrmse_mean_before, diag.base_rho_holdout,
        ));
    } else {
        s.push_str(&format!(
            "{part} the NRMSE of `{ch}`, the channel where the base model disagrees most, goes from **{:.4}** (base) to **{:.4}** (updated); averaged over all channels from {:.4} to {:.4}; the residuals from {:.2} to {:.2} times the noise.\n\n",
            diag.nrmse_before, diag.nrmse_after, diag.nrmse_mean_before, diag.nrmse_mean_after, diag.base_rho_holdout, diag.rho_holdout_after()
        ));
    }
    if let Some(k) = diag.delay_shift {
        s.push_str(&format!(
            "**The gap reading's delay, against the measured motion:** with the gap read {:.3} ms late (the updated model's delay; the base model's is {:.3} ms) the accelerometer predicts the curvature of the magnet's measured position (gap plus z_track, no model in it) at a normalized RMS of {:.4} on the fitting part (against {:.4}) and {:.4} on the held-out part with the fitting part's line (against {:.4}): {}.\n\n",
            k.delay * 1e3,
            k.reference * 1e3,
            k.fit_after,
            k.fit_before,
            k.hold_after,
            k.hold_before,
            if k.confirms() {
                format!("both at most {} times the base's, which confirms the delay (a delay of the reading moves the curvature against the accelerometer in time; no effect of the plant does)", crate::diagnose::kinematics::DELAY_SHRINK)
            } else {
                "the kinematics do not confirm it".to_string()
            }
        ));
    }
    if let Some(c) = diag.coil_average.filter(|c| c.names()) {
        s.push_str(&format!(
            "**The coil's resistance, from the averaged coil equation:** eq (3) averaged over {:.0} ms spans (the mean voltage less the flux's change through the coil, against the mean current; no force law, gap or track in it) reads {}. {}\n\n",
            crate::diagnose::coil_average::COIL_SPAN * 1e3,
            c.reading(),
            if diag.coil_average_named() && diag.flux_held {
                "That is this effect's gap shrink. The shooting does not show it: the flux loop runs between the logger's samples, the model's flux is held to the Hall reading, and the resistance enters no prediction."
            } else if diag.coil_average_named() {
                "That is this effect's gap shrink; the shooting's evidence alone did not name it (the comparison above is the model's before it)."
            } else {
                "It is not named: the answer is `unexplained`, and what the shooting misses is not the resistance."
            }
        ));
    }
    if let Some(k) = diag.kinematic_gain.filter(|_| diag.kinematics_named()) {
        s.push_str(&format!(
            "**The accelerometer's gain, from the measured motion:** the accelerometer against the curvature of the magnet's measured position (gap plus z_track over ±{:.0} ms, no model in it) reads **{:.4} ± {:.4}** on the fitting part, {:+.1} standard errors from the model's gain {:.4}, and {:.4} ± {:.4} on the held-out part; the fitting part's line predicts the held-out part's curvature from the accelerometer at a normalized RMS of **{:.4}**, against {:.4} with the model's gain. That is this effect's gap shrink. The shooting does not show it: where the model's flux is the Hall reading (held to it, or corrected towards it) the predicted acceleration carries the reading's noise and the gain is not fitted, and where the logger is slow a fitted gain attenuates a noisy input. The gain was therefore named first and the record diagnosed again with it: the base model of the comparison above and below is the base model with this gain, and the effects named after it are named against that.\n\n",
            k.fit.span * 1e3,
            k.fit.gain,
            k.fit.se,
            k.fit.z(),
            k.fit.base,
            k.hold.gain,
            k.hold.se,
            k.nrmse_after,
            k.nrmse_before
        ));
    }
    let by = diag.decided_by();
    if !by.is_empty() {
        s.push_str(&format!(
            "The channels that carried the decision (held-out NRMSE before / after): {}.\n\n",
            by.iter().map(|(c, r)| format!("`{}` {r:.1}", c.name())).collect::<Vec<_>>().join(", ")
        ));
    }
    let missing: Vec<&str> = crate::diagnose::record::OPTIONAL.iter().copied().filter(|c| !rec.columns().contains(c)).collect();
    if !missing.is_empty() {
        s.push_str(&format!(
            "The record has no {}{}.\n\n",
            missing.iter().map(|c| format!("`{c}`")).collect::<Vec<_>>().join(", "),
            if !missing.contains(&"z_track") {
                ""
            } else if crate::diagnose::shoot::track_tied(d) {
                ": the track states come from the track model driven by the measured force, every window tied to it"
            } else {
                ": the track states come from the track model driven by the measured force, each window's refined freely (a logger below 10 kHz: a track effect is not resolved without the track channels)"
            }
        ));
    }
    if !diag.excluded.is_empty() {
        s.push_str(&format!(
            "Left out of the comparison (windows that stand out where the record logs no track force: a disturbance the record does not contain, not an effect of the plant): {}.\n\n",
            diag.excluded.iter().map(|(a, b)| format!("{a:.3}-{b:.3} s")).collect::<Vec<_>>().join(", ")
        ));
    }
    if !diag.transients.is_empty() {
        s.push_str(&format!(
            "Left out after each step of the logged set-point ({} steps, {:.0} ms each): the loop's voltage goes through a transient faster than the logger, which the log does not hold.\n\n",
            diag.transients.len(),
            1e3 * crate::diagnose::shoot::STEP_TRANSIENT
        ));
    }
    s.push_str("| channel | noise σ | NRMSE before | NRMSE after |\n|---|---|---|---|\n");
    for (k, (c, sg)) in diag.noise.iter().enumerate() {
        s.push_str(&format!(
            "| {} | {:.3e} {} | {:.4} | {:.4} |\n",
            c.name(),
            sg,
            c.unit(),
            diag.nrmse_before_channel[k].1,
            diag.nrmse_after_channel[k].1
        ));
    }
    s.push_str(&format!("| u (input; its sample-to-sample content, noise and control activity) | {:.3e} V | | |\n\n", diag.sigma_u));
    if let Some(c) = &diag.noise_judged_on {
        s.push_str(&format!(
            "Under noise models estimated from the base model's residuals the record was `unexplained`: the base model's misfit, many times the noise, was taken for noise. The noise models were estimated again from the residuals of that pass's best candidate, {c}, and the record diagnosed again under them.\n\n"
        ));
    }
    if diag.flux_gain > 0.0 {
        s.push_str(&format!(
            "The logger is slower than the control loop and the voltage between its samples can move the flux over a window by {:.1} times the Hall sensor's noise: each window's flux was corrected towards the Hall reading at every sample (gain {:.3}, the steady-state Kalman gain of the random walk in the base model's Hall residuals), and the residuals are the readings against the flux predicted from the sample before.\n\n",
            diag.unlogged_flux, diag.flux_gain
        ));
        if diag.flux_gain > super::super::NOISY_FLUX_GAIN {
            s.push_str(&format!(
                "At that gain the flux is mostly the reading, and the reading's noise enters every prediction: the effects it biases ({}) were not fitted.\n\n",
                diag.not_fitted().join(", ")
            ));
        }
        if let Some(c) = &diag.flux_gated_by {
            s.push_str(&format!(
                "The base model's Hall residuals wandered by more than that voltage can drive (a model error), and without the correction the record was `unexplained`; the correction was judged on the residuals of the best candidate of that pass, {c}, and the record diagnosed again with it.

"
            ));
        }
    }
    if diag.flux_held {
        s.push_str(&format!(
            "The logger is slower than the control loop, and the voltage between its samples moves the flux by more than the Hall sensor resolves from one sample to the next (a correction's gain would be above {}): a flux loop running faster than the logger sets the flux. The Hall reading was therefore taken as the model's flux at every sample (linear between samples, the coil voltage the one that drives it), an input like the voltage, and the Hall channel was not compared. **What this record cannot show:** the effects between the voltage and the flux ({}), and those a noisy flux input biases ({}); they were not fitted by the shooting, and `none` means none of the others. {}{}\n\n",
            super::super::FLUX_GAIN_MAX,
            super::super::candidates::VOLTAGE_TO_FLUX.join(", "),
            diag.not_fitted().into_iter().filter(|e| !super::super::candidates::VOLTAGE_TO_FLUX.contains(e)).collect::<Vec<_>>().join(", "),
            match diag.kinematic_gain {
                Some(_) if diag.kinematics_named() => "The accelerometer's gain is named by the kinematics instead (above).",
                Some(_) => "The accelerometer's gain was looked for by the kinematics instead (the accelerometer against the measured motion on the fitting and held-out parts), which did not name it.",
                None => "",
            },
            match diag.coil_average {
                Some(_) if diag.coil_average_named() => " The coil's resistance is named by the averaged coil equation instead (above).",
                Some(_) => " The coil's resistance was looked for by the averaged coil equation instead (eq 3 over 100 ms spans on the fitting and held-out parts), which did not name it.",
                None => "",
            }
        ));
    }
    if let Some(k) = diag.kinematics_point_to_accel_gain() {
        s.push_str(&format!(
            "**The accelerometer against the measured motion:** the accelerometer reads {:.3} ± {:.3} times the curvature of the magnet's measured position (gap{} plus z_track, over ±{:.0} ms), {:+.1} standard errors from the model's accelerometer gain {:.3}: an accelerometer gain of about {:.3}, or a delay of the gap reading the diagnosis did not name (a delay moves the ratio too). {}\n\n",
            k.gain,
            k.se,
            if diag.updated.get("gap_sensor_delay") > 0.0 { " taken back by the delay named" } else { "" },
            k.span * 1e3,
            k.z(),
            k.base,
            k.gain,
            match diag.effects.iter().flat_map(|e| &e.params).find(|p| p.name == "accel_gain") {
                Some(p) => format!("The accelerometer gain named, {:.3}, is not what the accelerometer reads against the motion: a gain fitted against a prediction that carries a noisy input takes up part of that input's error (errors in variables), which the kinematics do not hold.", p.value),
                None if diag.kinematic_gain.is_some_and(|k| k.names()) => "It is not named: the kinematics of the fitting and the held-out part name it, but with it the record was `unexplained`.".into(),
                None if diag.not_fitted().contains(&"accel_gain") => "It is not named: the accelerometer's gain is not fitted here (the model's predicted acceleration carries the Hall reading's noise), and the kinematics of the fitting and the held-out part alone did not both show it.".into(),
                None => "No accelerometer gain was named: the fitting part did not show one decisively, or the gain fitted did not agree with this ratio (a gain fitted by attenuating a noisy input does not).".into(),
            }
        ));
    }
    s.push_str("NRMSE: per channel RMS(prediction − measurement) / std(measurement) over the held-out part. A channel the effect does not touch stays at its noise floor (σ / std) before and after, so the headline is the channel where the disagreement sits. Noise σ is estimated from the record: from third differences of the base model's residuals (a first-order noise spectrum, plus a random walk of the unlogged voltage where the logger is slower than the control).\n\n");
    s.push_str("![measured, base and updated on the held-out part](compare.png)\n\n");
    s.push_str("## How the model was compared with the record\n\n");
    s.push_str(&format!(
        "The rig is open-loop unstable and its controller is not known, so the logged voltage cannot be replayed over the record. The record is cut into {:.0} ms windows; in each the model is simulated from the measured state (gap, flux, track displacement and velocity; velocities from local fits) with the logged voltage and track force, and compared with every measured channel in units of its noise. The initial state of each window is refined by Gauss–Newton over the window's own data, with the measured values as a weak prior (multiple shooting with measured initial states); what remains is the model's prediction error. Fitting uses windows every {:.0} ms of the first {:.0} % of the record; the last {:.0} % is held out.\n\n",
        diag.setup.len as f64 * dt * 1e3,
        diag.options.fit_spacing * 1e3,
        100.0 * (1.0 - diag.options.holdout),
        100.0 * diag.options.holdout
    ));
    s.push_str("## Where the base model disagrees\n\n");
    for line in &loc.summary {
        s.push_str(&format!("- {line}\n"));
    }
    s.push_str("\n![residual against time](residual_time.png)\n\n![residual against gap](residual_gap.png)\n\n![residual spectrum](residual_spectrum.png)\n\n![residual-input cross-correlation](xcorr.png)\n\n");
    s.push_str("Equation errors of the individual relations (measured channels only, base model; in units of their noise, 1 = consistent):\n\n| relation | equation | RMS [σ] | mean [σ] | corr. with gap | corr. with its terms |\n|---|---|---|---|---|---|\n");
    for r in &loc.relations {
        let corr: Vec<String> = r.corr.iter().map(|(n, c)| format!("{n} {c:+.2}")).collect();
        s.push_str(&format!(
            "| {} | {} | {:.2} | {:+.2} | {:+.2} | {} |\n",
            r.name,
            r.equation,
            r.rho,
            r.mean,
            r.corr_gap,
            corr.join(", ")
        ));
    }
    s.push_str("\n## Candidates\n\nEach candidate is screened (fitted by Levenberg–Marquardt on every third fitting window), the best (marked *full*) fitted in full on the fitting part, and all ranked by ρ held out, the normalized RMS of its held-out residuals over all channels (1 = noise); ΔBIC is against the base model on the fitting part (negative: better; for a candidate only screened, ρ and ΔBIC are on every third window); Δ between is its whitened sum of squares on the fitting part's windows between the fitting windows, never fitted, less the base model's (negative: better out of sample; — where only screened); the held-out NRMSE is of `");
    s.push_str(&format!("{}` and averaged over the channels; whiteness is the lag-1 autocorrelation of the held-out residuals (below {} in every channel).\n\n| rank | candidate | fit | ρ held out | ΔBIC | Δ between | ρ fit | NRMSE held out | mean NRMSE | white | parameters |\n|---|---|---|---|---|---|---|---|---|---|---|\n", diag.nrmse_channel.name(), WHITE_MAX_LAG1));
    s.push_str(&format!(
        "| - | base model | | {:.3} | 0 | 0 | {:.3} | {:.4} | {:.4} | {} | |\n",
        diag.base_rho_holdout,
        diag.base_rho_fit,
        diag.nrmse_before,
        diag.nrmse_mean_before,
        if diag.base_lag1.iter().all(|x| x.1.abs() < WHITE_MAX_LAG1) { "yes" } else { "no" }
    ));
    for (k, c) in diag.candidates.iter().enumerate() {
        let ps: Vec<String> =
            c.params.iter().filter(|p| !p.unit.is_empty()).map(|p| format!("{} = {}", p.name, fmt_val(p.value, &p.unit))).collect();
        s.push_str(&format!(
            "| {} | {}{} | {} | {:.3} | {:.0} | {} | {:.3} | {:.4} | {:.4} | {} | {} |\n",
            k + 1,
            c.label(),
            if Some(k) == diag.chosen { " **(chosen)**" } else { "" },
            fit_kind(c),
            c.rho_holdout,
            c.delta_bic,
            if c.delta_ss_between.is_finite() { format!("{:.0}", c.delta_ss_between) } else { "—".into() },
            c.rho_fit,
            c.nrmse_holdout,
            c.nrmse_mean_holdout,
            if c.white() { "yes" } else { "no" },
            ps.join(", ")
        ));
    }
    for (k, st) in diag.steps.iter().enumerate() {
        s.push_str(&format!(
            "\nForward selection, effect {}: each remaining candidate fitted jointly with {} (held-out ρ {:.3} before; ΔBIC against that model):\n\n| rank | candidate | fit | held-out ρ | ΔBIC | fit ρ | white |\n|---|---|---|---|---|---|---|\n",
            k + 2,
            st.to,
            st.rho_before
        ));
        for (r, c) in st.ranked.iter().enumerate() {
            s.push_str(&format!(
                "| {} | {}{} | {} | {:.3} | {:.0} | {:.3} | {} |\n",
                r + 1,
                c.label(),
                if c.label() == st.chosen.label() { " **(added)**" } else { "" },
                fit_kind(c),
                c.rho_holdout,
                c.delta_bic,
                c.rho_fit,
                if c.white() { "yes" } else { "no" }
            ));
        }
    }
    if !diag.revisions.is_empty() {
        s.push_str("\nRevision after the forward selection (each chosen effect and each pair taken out in turn, the rest refitted without them and with every effect left out in their place; the best change by BIC):\n\n| change | ΔBIC | held-out ρ before | after |\n|---|---|---|---|\n");
        for r in &diag.revisions {
            s.push_str(&format!("| {} | {:.0} | {:.3} | {:.3} |\n", r.describe(), r.delta_bic, r.rho_before, r.rho_after));
        }
    }
    if let Some(r) = &diag.restart {
        s.push_str(&format!(
            "\nSelection started again from another first effect: {} (held-out ρ above {RHO_NONE} there, and at most {RHO_UNEXPLAINED} unless the noise models are a better model's; the first round's next candidates by held-out ρ each tried, up to {RESTARTS}).\n",
            r.describe()
        ));
    }
    if !diag.stopped.is_empty() {
        s.push_str(&format!(
            "\nForward selection stopped: no remaining candidate, fitted jointly with {}, has ΔBIC < {} and a lower held-out ρ. Best three:\n\n| candidate | held-out ρ | ΔBIC | fit ρ |\n|---|---|---|---|\n",
            diag.effects_label(),
            DBIC_MIN
        ));
        for c in diag.stopped.iter().take(3) {
            s.push_str(&format!("| {} | {:.3} | {:.0} | {:.3} |\n", c.label(), c.rho_holdout, c.delta_bic, c.rho_fit));
        }
    }
    s.push_str(&format!(
        "\nDecision rule (among the candidates fitted in full): `none` when the base model's ρ is at most {} on both parts and no candidate has ΔBIC < {} and a held-out ρ below {} times the base's (or ΔBIC < {} and {} times, or {}); otherwise the candidate with the lowest held-out ρ among those with ΔBIC < {} and a held-out ρ at most {} times the base's (within a factor {} of the best ρ, the lowest BIC, unless one with fewer parameters has a BIC at most 50 above it). Then each remaining candidate is fitted jointly with the effects chosen (forward selection, at most {} effects) and the best is added if ΔBIC < {} against the model before it and it lowers the held-out ρ below {} times that model's (where that model is within the noise: ΔBIC < {} and {} times); with two effects or more, each effect and each pair is then taken out and the rest refitted without them and with every other effect in their place, and the best change by BIC made where it has fewer parameters and a lower BIC (held-out ρ within a factor {} of the model before), or ΔBIC < {} at no higher held-out ρ (at most {} changes). `unexplained` when the final model leaves held-out ρ above {}.\n\n",
        RHO_NONE,
        crate::diagnose::DBIC_STRONG,
        crate::diagnose::RHO_SMALL_STEP,
        DBIC_MIN,
        crate::diagnose::RHO_STEP,
        between_rule(diag),
        DBIC_MIN,
        crate::diagnose::RHO_STEP,
        RHO_TIE,
        crate::diagnose::MAX_EFFECTS,
        DBIC_MIN,
        crate::diagnose::RHO_STEP,
        crate::diagnose::DBIC_STRONG,
        crate::diagnose::RHO_SMALL_STEP,
        RHO_TIE,
        DBIC_MIN,
        crate::diagnose::MAX_REVISIONS,
        RHO_UNEXPLAINED
    ));
    s.push_str("## Files\n\n- `report.json`: everything above, machine-readable.\n- `params.toml`: the updated model's MaglevPlant parameters (`maglev diagnose --base params.toml` reads it).\n");
    if fmu_written {
        s.push_str("- `MaglevPlant.fmu`: the plant FMU re-packaged with these parameters as start values.\n");
    }
    s.push_str("- `compare.png`, `residual_time.png`, `residual_gap.png`, `residual_spectrum.png`, `xcorr.png`: the plots.\n\n");
    let t: Vec<String> = diag.seconds.iter().map(|(k, v)| format!("{k} {v:.1} s")).collect();
    s.push_str(&format!("Run time: {}; {} window predictions.\n", t.join(", "), diag.predictions));
    s
}

/// Whether a candidate was fitted in full or screened only (the table's `fit` column).
fn fit_kind(c: &crate::diagnose::CandidateResult) -> &'static str {
    if c.refined {
        "full"
    } else {
        "screened"
    }
}

/// The decision rule's path through the windows between the fitting windows, as it applied to
/// this record.
fn between_rule(diag: &Diagnosis) -> String {
    use crate::diagnose::UNLOGGED_BETWEEN_MAX;
    let rule = crate::diagnose::between_rule();
    if diag.between_counts() {
        format!("{rule}, the voltage between the logger's samples moving the flux over a window by {:.2} times the Hall noise, at most {UNLOGGED_BETWEEN_MAX}", diag.unlogged_flux)
    } else {
        let gain = if diag.accel_walk_scales {
            "each candidate carries the accelerometer's walk at its own gain"
        } else {
            "a smaller gain would carry less of that voltage's misfit"
        };
        format!("{} only here: {rule} where the voltage between the logger's samples moves the flux over a window by at most {UNLOGGED_BETWEEN_MAX} times the Hall noise, here {:.2} (a delay shifts the reading in time, not the response to that voltage; {gain})", diag.between().counted_for(), diag.unlogged_flux)
    }
}
