//! Closed-loop poles and Bode of the FL loop, identified from the packaged FMUs.
//!
//! FMI 2.0 Co-Simulation exposes no state derivatives, so the loop is linearized as a black
//! box: plant and controller run together in the built-in master from the 5 mm equilibrium,
//! which is saved with `fmi2GetFMUstate`; for each input channel (the set-point `gap_ref`,
//! a force on the magnet `F_magnet`, on an elastic track a force on the track `F_track`) the
//! master rewinds with `fmi2SetFMUstate` and applies a pulse of ±ε held for Δ. The central
//! differences `(y⁺ − y⁻)/(2ε)` sampled every Δ are the Markov parameters of the linearized,
//! Δ-sampled closed loop (second-order terms cancel); ERA ([`super::era`]) turns them into a
//! state-space model whose eigenvalues z give `s = ln(z)/Δ`.
//!
//! The paper's transfer function is `G(s) = z1/v = 1/(s⁴ + a4 s³ + a3 s² + a2 s + a1)` (eq 44)
//! from the FL loop's new input v. An input added to v acts as the set-point term `a1 ẑ1`
//! does (`v = a1 (z1 − ẑ1) + …`, up to the sign convention of v), and on a rigid track `z1`
//! is the gap, so `G = T/a1` with `T` the identified set-point-to-gap response; its
//! low-frequency gain is `|T(0)|/a1`.

use super::era::{era, Realization};
use crate::scenarios;
use nalgebra::{Complex, DMatrix};
use std::path::Path;

/// The paper's poles for a1..a4 = 5e6, 4e5, 8200, 120 (section 5).
pub const PAPER_POLES: [Complex<f64>; 4] =
    [Complex::new(-16.3862, 62.1486), Complex::new(-16.3862, -62.1486), Complex::new(-69.9154, 0.0), Complex::new(-17.3119, 0.0)];

/// The paper's a1 (the DC gain of eq 44 is 1/a1, −134 dB).
pub const PAPER_A1: f64 = 5e6;

/// One loop configuration to linearize.
#[derive(Debug, Clone)]
pub struct LoopConfig {
    pub label: &'static str,
    pub description: &'static str,
    /// Parameters as in a scenario: shared, plant, controller.
    pub shared: Vec<(&'static str, f64)>,
    pub plant: Vec<(&'static str, f64)>,
    pub controller: Vec<(&'static str, f64)>,
    /// Communication step [s] (= the controller's Ts).
    pub h: f64,
    /// Elastic track: add the F_track input and the z_track output.
    pub elastic: bool,
}

/// The four loops `maglev poles` reports: the paper's idealization and the loop as shipped,
/// on the rigid track (Fig. 14) and on the spring rig.
pub fn standard_configs() -> Vec<LoopConfig> {
    // Ideal: 1 MHz sampling and communication, a flux loop of about 1.9e5 rad/s
    // (a_u = 3e5 V/T), so that sampling, the master's one-step delay and the flux lag
    // shift the poles by less than 1e-3; state knowledge: measured gap and the accelerometer
    // through an observer 30 times faster than shipped (omega_obs = 3000 rad/s) on the rigid
    // track, measured track states and no track damping (elastic, the paper's eq 28).
    let ideal_ctrl = vec![("Ts", 1e-6), ("a_u", 3e5), ("omega_obs", 3000.0)];
    vec![
        LoopConfig {
            label: "rigid-ideal",
            description: "rigid track, ideal: Ts = h = 1 us, a_u = 3e5 V/T (flux loop ~1.9e5 rad/s), omega_obs = 3000 rad/s",
            shared: vec![("track_model", 0.0)],
            plant: vec![],
            controller: ideal_ctrl.clone(),
            h: 1e-6,
            elastic: false,
        },
        LoopConfig {
            label: "rigid-actual",
            description: "rigid track, as shipped: Ts = h = 0.1 ms, a_u = 2000 V/T (flux loop ~1300 rad/s), omega_obs = 100 rad/s",
            shared: vec![("track_model", 0.0)],
            plant: vec![],
            controller: vec![],
            h: 1e-4,
            elastic: false,
        },
        LoopConfig {
            label: "elastic-ideal",
            description: "spring rig k_t = 20000 N/m, zeta_t = 0, measured track states, Ts = h = 1 us, a_u = 3e5 V/T, omega_obs = 3000 rad/s",
            shared: vec![("track_model", 1.0), ("k_t", 20000.0), ("zeta_t", 0.0)],
            plant: vec![],
            controller: [ideal_ctrl.as_slice(), &[("track_states", 1.0)]].concat(),
            h: 1e-6,
            elastic: true,
        },
        LoopConfig {
            label: "elastic-actual",
            description: "spring rig k_t = 20000 N/m, zeta_t = 0.02, observer from the accelerometer (omega_obs = 100 rad/s), Ts = h = 0.1 ms, a_u = 2000 V/T",
            shared: vec![("track_model", 1.0), ("k_t", 20000.0)],
            plant: vec![],
            controller: vec![],
            h: 1e-4,
            elastic: true,
        },
    ]
}

/// An identified loop.
#[derive(Debug, Clone)]
pub struct LoopPoles {
    pub label: &'static str,
    pub description: &'static str,
    /// Continuous-time poles s = ln(z)/Δ, sorted by |s|.
    pub poles: Vec<Complex<f64>>,
    pub model: Realization,
    /// Set-point-to-gap gain at DC, T(0).
    pub dc_gain: f64,
    /// 20 log10(|T(0)| / a1) [dB]: the low-frequency gain of eq (44).
    pub g0_db: f64,
    pub a1: f64,
    /// Index of the gap output and the set-point input in the model.
    pub gap_out: usize,
    pub ref_in: usize,
}

impl LoopPoles {
    /// For each paper pole: the nearest identified pole and its relative distance.
    pub fn match_paper(&self) -> Vec<(Complex<f64>, Complex<f64>, f64)> {
        PAPER_POLES
            .iter()
            .map(|p| {
                let q = self
                    .poles
                    .iter()
                    .copied()
                    .min_by(|a, b| (a - p).norm().total_cmp(&(b - p).norm()))
                    .unwrap_or(Complex::new(f64::NAN, f64::NAN));
                (*p, q, (q - p).norm() / p.norm())
            })
            .collect()
    }

    /// G(jω) = T(jω)/a1 at each ω [rad/s], T from the identified Δ-sampled model with the
    /// pulse's zero-order hold taken out (a factor `e^(−jωΔ/2) sin(ωΔ/2)/(ωΔ/2)` that the
    /// sampled pulse response carries and the continuous loop does not).
    pub fn bode(&self, omegas: &[f64]) -> anyhow::Result<Vec<Complex<f64>>> {
        omegas
            .iter()
            .map(|w| {
                let x = 0.5 * w * self.model.dt;
                let zoh = Complex::new(0.0, -x).exp() * (if x > 0.0 { x.sin() / x } else { 1.0 });
                Ok(self.model.freq_response(self.gap_out, self.ref_in, *w)? / zoh / self.a1)
            })
            .collect()
    }
}

/// Sampling of the identification: Δ [s] and the number of Markov parameters.
pub const DELTA: f64 = 2e-3;
pub const N_MARKOV: usize = 60;
/// Relative singular-value threshold for the ERA order.
pub const ERA_TOL: f64 = 1e-7;

/// Identify one loop from the FMUs.
pub fn identify(cfg: &LoopConfig, plant_fmu: &Path, controller_fmu: &Path) -> anyhow::Result<LoopPoles> {
    let mut plant = cfg.plant.clone();
    plant.extend([("gap0", 0.005), ("start_in_equilibrium", 1.0)]);
    let mut sys = scenarios::build_with(&cfg.shared, &plant, &cfg.controller, plant_fmu, controller_fmu, &[])?;
    // a1 as configured (the controller's default is the paper's).
    let a1 = cfg.controller.iter().find(|(k, _)| *k == "a1").map(|(_, v)| *v).unwrap_or(PAPER_A1);
    let inputs: Vec<(&str, &str, f64)> = {
        let mut v = vec![("controller", "gap_ref", 1e-5), ("plant", "F_magnet", 0.5)];
        if cfg.elastic {
            v.push(("plant", "F_track", 0.5));
        }
        v
    };
    let mut outputs = vec![sys.var("plant", "gap")?, sys.var("plant", "B")?];
    if cfg.elastic {
        outputs.push(sys.var("plant", "z_track")?);
    }
    let base = scenarios::Stimulus { gap_ref: 0.005, f_track: 0.0, f_magnet: 0.0 };
    sys.initialize(0.0, 10.0, &mut |_, s| scenarios::apply(s, base))?;
    let snap = sys.snapshot()?;
    let per = (DELTA / cfg.h).round() as u64;
    if per < 1 || ((per as f64) * cfg.h - DELTA).abs() > 1e-9 * DELTA {
        anyhow::bail!("{}: the identification step {DELTA} s is not a multiple of h = {} s", cfg.label, cfg.h);
    }
    let n_steps = per * (N_MARKOV as u64 + 1);
    let (p, m) = (outputs.len(), inputs.len());
    let mut markov = vec![DMatrix::<f64>::zeros(p, m); N_MARKOV];
    for (j, &(slave, var, eps)) in inputs.iter().enumerate() {
        let mut resp = Vec::new();
        for sign in [1.0, -1.0] {
            sys.restore(&snap)?;
            let t0 = sys.time;
            let (h, slave, var) = (cfg.h, slave.to_string(), var.to_string());
            let mut stim = |t: f64, s: &mut crate::master::System| -> Result<(), crate::master::MasterError> {
                let mut st = base;
                if t < t0 + DELTA - 0.5 * h {
                    match (slave.as_str(), var.as_str()) {
                        ("controller", "gap_ref") => st.gap_ref += sign * eps,
                        ("plant", "F_magnet") => st.f_magnet += sign * eps,
                        _ => st.f_track += sign * eps,
                    }
                }
                scenarios::apply(s, st)
            };
            let t = sys.advance(n_steps, cfg.h, &outputs, &mut stim)?;
            resp.push(t);
        }
        for k in 1..=N_MARKOV {
            let (rp, rm) = (resp[0].row(k * per as usize), resp[1].row(k * per as usize));
            for i in 0..p {
                markov[k - 1][(i, j)] = (rp[i + 1] - rm[i + 1]) / (2.0 * eps);
            }
        }
    }
    // Scale channels to comparable size, realize, undo the scaling.
    let so: Vec<f64> = (0..p).map(|i| markov.iter().map(|y| y.row(i).amax()).fold(0.0, f64::max).max(1e-300)).collect();
    let si: Vec<f64> = (0..m).map(|j| markov.iter().map(|y| y.column(j).amax()).fold(0.0, f64::max).max(1e-300)).collect();
    let scaled: Vec<DMatrix<f64>> = markov.iter().map(|y| DMatrix::from_fn(p, m, |i, j| y[(i, j)] / (so[i] * si[j]))).collect();
    let half = N_MARKOV / 2;
    let mut model = era(&scaled, half, N_MARKOV - half - 1, ERA_TOL, DELTA)?;
    for i in 0..p {
        for k in 0..model.c.ncols() {
            model.c[(i, k)] *= so[i];
        }
    }
    for j in 0..m {
        for k in 0..model.b.nrows() {
            model.b[(k, j)] *= si[j];
        }
    }
    let poles = model.s_poles();
    let dc = model.transfer(0, 0, Complex::new(1.0, 0.0))?;
    Ok(LoopPoles {
        label: cfg.label,
        description: cfg.description,
        poles,
        dc_gain: dc.re,
        g0_db: 20.0 * (dc.norm() / a1).log10(),
        a1,
        model,
        gap_out: 0,
        ref_in: 0,
    })
}

/// Text report of identified loops: every pole, the paper's four against the nearest ones.
pub fn report(results: &[LoopPoles]) -> String {
    let mut s = String::new();
    for r in results {
        s.push_str(&format!("{} ({})\n", r.label, r.description));
        s.push_str(&format!(
            "  ERA order {} (Hankel singular values {})\n",
            r.model.order(),
            r.model.singular_values.iter().take(r.model.order() + 2).map(|x| format!("{x:.2e}")).collect::<Vec<_>>().join(" ")
        ));
        s.push_str("  poles [1/s]: ");
        s.push_str(&r.poles.iter().map(|p| fmt_c(*p)).collect::<Vec<_>>().join(", "));
        s.push('\n');
        for (paper, got, rel) in r.match_paper() {
            s.push_str(&format!("    paper {:>22}   FMUs {:>24}   rel. diff {:.2e}\n", fmt_c(paper), fmt_c(got), rel));
        }
        s.push_str(&format!(
            "  set-point -> gap DC gain T(0) = {:.6}; low-frequency gain of G = z1/v: {:.2} dB (paper: -134 dB, 1/a1 = {:.2} dB)\n\n",
            r.dc_gain,
            r.g0_db,
            20.0 * (1.0 / r.a1).log10()
        ));
    }
    s
}

fn fmt_c(z: Complex<f64>) -> String {
    if z.im.abs() < 1e-9 * z.norm().max(1e-300) {
        format!("{:.4}", z.re)
    } else {
        format!("{:.4} {} {:.4}i", z.re, if z.im < 0.0 { "-" } else { "+" }, z.im.abs())
    }
}

/// Bode plot of G = z1/v: each identified loop against eq (44) with the paper's gains.
pub fn plot_bode(results: &[LoopPoles], path: &Path) -> anyhow::Result<()> {
    use crate::plot::{stacked, Panel, Series, COLORS};
    let w_max = 0.8 * std::f64::consts::PI / DELTA;
    let n = 300;
    let omegas: Vec<f64> = (0..n).map(|k| 10f64.powf(-1.0 + (w_max.log10() + 1.0) * k as f64 / (n - 1) as f64)).collect();
    let lw: Vec<f64> = omegas.iter().map(|w| w.log10()).collect();
    let paper: Vec<Complex<f64>> = omegas
        .iter()
        .map(|w| {
            let s = Complex::new(0.0, *w);
            Complex::new(1.0, 0.0) / (s.powi(4) + s.powi(3) * 120.0 + s.powi(2) * 8200.0 + s * 4e5 + 5e6)
        })
        .collect();
    let db = |g: &[Complex<f64>]| g.iter().map(|z| 20.0 * z.norm().log10()).collect::<Vec<f64>>();
    let ph = |g: &[Complex<f64>]| {
        // Unwrapped phase in degrees.
        let mut out: Vec<f64> = Vec::with_capacity(g.len());
        for z in g {
            let mut a = z.arg().to_degrees();
            if let Some(prev) = out.last() {
                while a - prev > 180.0 {
                    a -= 360.0;
                }
                while a - prev < -180.0 {
                    a += 360.0;
                }
            }
            out.push(a);
        }
        out
    };
    let curves: Vec<(String, Vec<f64>, Vec<f64>)> = results
        .iter()
        .filter(|r| !r.label.starts_with("elastic"))
        .map(|r| {
            let g = r.bode(&omegas)?;
            Ok((format!("FMUs, {}", r.label), db(&g), ph(&g)))
        })
        .collect::<anyhow::Result<_>>()?;
    let (pm, pp) = (db(&paper), ph(&paper));
    let mut mag = vec![Series { label: "eq (44), paper's gains".into(), x: &lw, y: &pm, color: COLORS[1], dashed: true, points: false }];
    let mut phase = vec![Series { label: "eq (44), paper's gains".into(), x: &lw, y: &pp, color: COLORS[1], dashed: true, points: false }];
    for (k, (label, m, p)) in curves.iter().enumerate() {
        let c = [COLORS[0], COLORS[2], COLORS[3]][k % 3];
        mag.push(Series { label: label.clone(), x: &lw, y: m, color: c, dashed: false, points: false });
        phase.push(Series { label: label.clone(), x: &lw, y: p, color: c, dashed: false, points: false });
    }
    let panels = vec![Panel { ylabel: "|G| [dB]".into(), series: mag }, Panel { ylabel: "phase [deg]".into(), series: phase }];
    Ok(stacked(path, "Bode of G = z1/v identified from the FMUs (seed 000 Fig. 14)", "log10 frequency [rad/s]", &panels)?)
}
