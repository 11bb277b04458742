//! Monte Carlo over the plant, the loop and the guideway (`maglev montecarlo`).
//!
//! Each sample is the seed-000 magnet lifting from its skids at 8 mm to 5 mm (the
//! `lift-rigid` set-point ramp) and then riding at [`SPEED`] over a rigid guideway with an
//! irregular surface: the plant's external track (`track_model = 2`) follows the profile
//! the magnet passes over. Drawn per sample, from its seed: the magnet's mass `m1` and the
//! winding resistance `R` (each ±10 % about Table 2, seen by the plant only: the controller
//! keeps its nominal model), the controller's extra loop delay `T_delay` (0 to 1.5 ms) and
//! the profile: the RMS roughness (0.05 to 0.3 mm) and the phases of [`N_WAVES`] waves with
//! wavelengths log-spaced from 0.5 m to 20 m (1 to 40 Hz at 20 m/s), amplitudes proportional
//! to the wavelength (a displacement spectrum falling as 1/wavenumber²). The profile fades in
//! over 0.2 s from [`T_ROUGH`], after the lift has settled.
//!
//! Figures: the largest and the RMS |gap − 5 mm| from [`T_ROUGH`] to the end, and whether
//! the magnet touched a stop after lift-off.

use crate::diagnose::rng::Rng;
use crate::scenarios::{self, smoothstep5, LIFT_RAMP};
use std::path::Path;

/// Riding speed [m/s].
pub const SPEED: f64 = 20.0;
/// Irregularity starts fading in [s].
pub const T_ROUGH: f64 = 1.0;
/// Fade-in of the irregularity [s].
pub const T_FADE: f64 = 0.2;
/// Simulated time [s].
pub const T_END: f64 = 3.0;
/// Waves of the profile.
pub const N_WAVES: usize = 12;

/// The parameters of one sample (drawn from its seed by [`draw`]).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Sample {
    pub seed: u64,
    /// Magnet mass [kg] (plant).
    pub m1: f64,
    /// Winding resistance [Ω] (plant).
    #[serde(rename = "R")]
    pub r: f64,
    /// Extra loop delay [s] (controller).
    #[serde(rename = "T_delay")]
    pub t_delay: f64,
    /// RMS of the guideway profile [m].
    pub roughness_rms: f64,
}

/// The seed of sample `k` of a set seeded by `seed`: `seed * 1000000 + k` (readable in the
/// plan; the generator mixes it).
pub fn sample_seed(seed: u64, k: usize) -> u64 {
    seed.wrapping_mul(1_000_000).wrapping_add(k as u64)
}

/// Draw sample `k` of the set seeded by `seed`.
pub fn draw(seed: u64, k: usize) -> Sample {
    let s = sample_seed(seed, k);
    let mut r = Rng::new(s);
    Sample {
        seed: s,
        m1: 7.4 * r.range(0.9, 1.1),
        r: 3.3 * r.range(0.9, 1.1),
        t_delay: r.range(0.0, 1.5e-3),
        roughness_rms: r.range(0.05e-3, 0.3e-3),
    }
}

/// The profile's waves (amplitude [m], frequency at [`SPEED`] [Hz], phase), from the seed.
pub fn waves(s: &Sample) -> Vec<(f64, f64, f64)> {
    // A generator of its own for the phases (not the one the parameters came from), so that
    // a parameter fixed by hand leaves the profile as it was.
    let mut r = Rng::new(s.seed ^ 0x5DEE_CE66_D1CE_B00C);
    let (l0, l1) = (0.5f64, 20.0f64);
    let mut w: Vec<(f64, f64, f64)> = (0..N_WAVES)
        .map(|j| {
            let lambda = l0 * (l1 / l0).powf(j as f64 / (N_WAVES - 1) as f64);
            (lambda, SPEED / lambda, r.range(0.0, 2.0 * std::f64::consts::PI))
        })
        .collect();
    // Scale to the RMS: a sum of sines of amplitudes a_j has RMS sqrt(sum a_j²/2).
    let rms = (w.iter().map(|(a, _, _)| a * a / 2.0).sum::<f64>()).sqrt();
    for x in &mut w {
        x.0 *= s.roughness_rms / rms;
    }
    w
}

/// Profile under the magnet at `t`: displacement, velocity and acceleration (downward
/// positive, as the plant's track).
fn profile(w: &[(f64, f64, f64)], t: f64) -> (f64, f64, f64) {
    let (mut z, mut v, mut a) = (0.0, 0.0, 0.0);
    for &(amp, f, ph) in w {
        let om = 2.0 * std::f64::consts::PI * f;
        let arg = om * t + ph;
        z += amp * arg.sin();
        v += amp * om * arg.cos();
        a -= amp * om * om * arg.sin();
    }
    // Fade-in: smoothstep over T_FADE (its slope and curvature by finite differences).
    let fade = |t: f64| smoothstep5((t - T_ROUGH) / T_FADE);
    let e = 1e-6;
    let (f0, f1) = (fade(t), (fade(t + e) - fade(t - e)) / (2.0 * e));
    let f2 = (fade(t + e) - 2.0 * f0 + fade(t - e)) / (e * e);
    (f0 * z, f0 * v + f1 * z, f0 * a + 2.0 * f1 * v + f2 * z)
}

/// What a sample did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Outcome {
    pub max_gap_error: f64,
    pub rms_gap_error: f64,
    pub touched: bool,
}

/// Run one sample through the packaged FMUs.
pub fn run(s: &Sample, plant_fmu: &Path, controller_fmu: &Path) -> anyhow::Result<Outcome> {
    for (name, x, lo) in [("m1", s.m1, 0.0), ("R", s.r, 0.0), ("roughness_rms", s.roughness_rms, 0.0)] {
        if !(x > lo && x.is_finite()) {
            anyhow::bail!("{name} = {x} is impossible (must be > {lo})");
        }
    }
    if !(s.t_delay >= 0.0 && s.t_delay.is_finite()) {
        anyhow::bail!("T_delay = {} s is impossible (must be >= 0)", s.t_delay);
    }
    let w = waves(s);
    let extra = vec![("plant.m1".to_string(), s.m1), ("plant.R".to_string(), s.r), ("controller.T_delay".to_string(), s.t_delay)];
    let mut sys = scenarios::build_with(
        &[("track_model", 0.0)],
        &[("gap0", 0.008), ("start_in_equilibrium", 0.0), ("track_model", 2.0)],
        &[],
        plant_fmu,
        controller_fmu,
        &extra,
    )?;
    let (gap_ref, z_in, v_in, a_in) = (
        sys.var("controller", "gap_ref")?,
        sys.var("plant", "z_track_in")?,
        sys.var("plant", "v_track_in")?,
        sys.var("plant", "a_track_in")?,
    );
    let t = sys.simulate(0.0, T_END, scenarios::H, &["plant.gap", "plant.contact"], &mut |t, sys| {
        let (z, v, a) = profile(&w, t);
        sys.set_real(&gap_ref, 0.008 + (0.005 - 0.008) * smoothstep5(t / LIFT_RAMP))?;
        sys.set_real(&z_in, z)?;
        sys.set_real(&v_in, v)?;
        sys.set_real(&a_in, a)
    })?;
    let (time, gap, contact) = (t.col("time"), t.col("plant.gap"), t.col("plant.contact"));
    let errs: Vec<f64> = time.iter().zip(&gap).filter(|(tt, _)| **tt >= T_ROUGH).map(|(_, g)| (g - 0.005).abs()).collect();
    let first_free = contact.iter().position(|c| *c == 0.0).unwrap_or(contact.len());
    Ok(Outcome {
        max_gap_error: errs.iter().copied().fold(0.0, f64::max),
        rms_gap_error: (errs.iter().map(|e| e * e).sum::<f64>() / errs.len().max(1) as f64).sqrt(),
        touched: contact[first_free..].iter().any(|c| *c != 0.0),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn samples_are_reproducible_and_the_profile_has_its_rms_and_derivatives() {
        let s = draw(1, 7);
        assert_eq!(s, draw(1, 7));
        assert_ne!(s, draw(1, 8));
        assert_eq!(s.seed, 1_000_007);
        let w = waves(&s);
        let rms = (w.iter().map(|(a, _, _)| a * a / 2.0).sum::<f64>()).sqrt();
        assert!((rms / s.roughness_rms - 1.0).abs() < 1e-12);
        // Zero before the fade-in; velocity and acceleration are the profile's derivatives.
        assert_eq!(profile(&w, 0.5), (0.0, 0.0, 0.0));
        for t in [1.05, 1.1, 1.5, 2.7] {
            let e = 1e-6;
            let (z0, v0, a0) = profile(&w, t);
            let (zp, vp, _) = profile(&w, t + e);
            let (zm, vm, _) = profile(&w, t - e);
            assert!(((zp - zm) / (2.0 * e) - v0).abs() <= 1e-4 * v0.abs().max(1e-3), "v at {t}");
            assert!(((vp - vm) / (2.0 * e) - a0).abs() <= 2e-3 * a0.abs().max(1.0), "a at {t}");
            assert!(z0.abs() < 10.0 * s.roughness_rms);
        }
    }
}
