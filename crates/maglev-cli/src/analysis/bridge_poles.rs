//! The bridge loop linearized through the FMUs (`maglev bridge-poles`, docs/bridges.md):
//! controller + plant + `GuidewayBeam` of [`crate::bridge::Case`], Gauss–Seidel, identified
//! as [`super::poles`] identifies the rig's loop.
//!
//! From the 5 mm equilibrium on the statically deflected girder, saved with
//! `fmi2GetFMUstate`, the master applies ±ε pulses held for `Δ` to three inputs (the
//! set-point, a force on the magnet `F_magnet`, a force on the girder at the magnet
//! `F_ext`), rewinding with `fmi2SetFMUstate` before each; the central differences of three
//! outputs (gap, flux density, girder deflection at the magnet) sampled every `Δ` are the
//! Markov parameters of the linearized `Δ`-sampled loop, and ERA ([`super::era`]) gives its
//! eigenvalues `z`, `s = ln(z)/Δ`. `Δ` = 0.5 ms resolves the girder's modes up to
//! π/Δ = 6283 rad/s (1 kHz; faster ones alias, with their real part kept).
//!
//! The question it answers: which eigenvalue crosses into the right half-plane when the
//! model-based observer meets the girder's higher modes, and what the observer, the flux loop
//! and the sampling contribute ([`standard_configs`]).

use super::era::{era, Realization};
use crate::bridge::Case;
use crate::coupled;
use crate::master::Ordering;
use crate::scenarios::Stimulus;
use nalgebra::{Complex, DMatrix};
use std::path::Path;

/// Sampling of the identification [s], the number of Markov parameters, ERA's relative
/// singular-value threshold.
pub const DELTA: f64 = 5e-4;
pub const N_MARKOV: usize = 240;
pub const ERA_TOL: f64 = 1e-8;

/// A loop to identify.
#[derive(Debug, Clone)]
pub struct Config {
    pub label: String,
    pub description: String,
    pub case: Case,
}

/// An identified loop.
#[derive(Debug, Clone)]
pub struct Identified {
    pub label: String,
    pub description: String,
    /// Continuous-time eigenvalues `s = ln(z)/Δ` [1/s], sorted by |s|.
    pub poles: Vec<Complex<f64>>,
    pub model: Realization,
    /// The girder's mode 3 [rad/s] (eq 10) and its own decay rate `−ζ ω3` [1/s].
    pub omega3: f64,
    pub own_decay3: f64,
}

impl Identified {
    /// The identified eigenvalue nearest the girder's third mode `j ω3` (upper half-plane,
    /// frequency within 15 % of `ω3`; `None` where the loop has no such mode, e.g. a girder
    /// of fewer than three modes).
    pub fn near_mode3(&self) -> Option<Complex<f64>> {
        let target = Complex::new(0.0, self.omega3);
        self.poles
            .iter()
            .copied()
            .filter(|p| p.im > 0.0 && (p.im / self.omega3 - 1.0).abs() < 0.15)
            .min_by(|a, b| (a - target).norm().total_cmp(&(b - target).norm()))
    }

    /// The eigenvalue with the largest real part.
    pub fn rightmost(&self) -> Option<Complex<f64>> {
        self.poles.iter().copied().max_by(|a, b| a.re.total_cmp(&b.re).then(a.im.abs().total_cmp(&b.im.abs())))
    }
}

/// The configurations `maglev bridge-poles` reports, all on the issue's 1 m girder with the
/// magnet at midspan and ζ = 2 % (the controller told the first mode there): the
/// model-based observer as the modes go 1 → 2 → 3 → 10, as `omega_obs` goes 50 → 75 → 100 →
/// 150, with faster sampling and with an ideal flux loop; measured track states; the
/// default kinematic estimate with 10 and 50 modes and at a quarter span.
pub fn standard_configs() -> Vec<Config> {
    let model = |n: u32| Case::issue(n, 0.5, 0.02).controller("observer", 0.0);
    let mut v = Vec::new();
    for n in [1, 2, 3, 10] {
        v.push(Config {
            label: format!("model-n{n}"),
            description: format!("observer = 0 (model-based, omega_obs = 100), {n} mode(s)"),
            case: model(n),
        });
    }
    for w in [50.0, 75.0, 150.0] {
        v.push(Config {
            label: format!("model-obs{w}"),
            description: format!("observer = 0, omega_obs = {w} rad/s, 10 modes"),
            case: model(10).controller("omega_obs", w),
        });
    }
    let mut fast = model(10);
    fast.h = 1e-5;
    v.push(Config {
        label: "model-h1e-5".into(),
        description: "observer = 0, 10 modes, Ts = h = 1e-5 s (sampling ten times faster)".into(),
        case: fast.clone(),
    });
    v.push(Config {
        label: "model-h1e-5-flux".into(),
        description: "observer = 0, 10 modes, Ts = h = 1e-5 s and a_u = 3e5 V/T (flux loop ~1.9e5 rad/s instead of ~1300)".into(),
        case: fast.controller("a_u", 3e5),
    });
    v.push(Config {
        label: "measured".into(),
        description: "measured track states (track_states = 1), 10 modes".into(),
        case: Case::issue(10, 0.5, 0.02).controller("track_states", 1.0),
    });
    for (n, x0) in [(10, 0.5), (50, 0.5), (10, 0.25)] {
        v.push(Config {
            label: format!("kinematic-n{n}-x{x0}"),
            description: format!("observer = 1 (kinematic, the default, omega_anchor = 25), {n} modes, x0 = {x0} m"),
            case: Case::issue(n, x0, 0.02),
        });
    }
    v.push(Config {
        label: "pd-n10".into(),
        description: "PD (mode = 1, kp = 4e4, kd = 283), 10 modes".into(),
        case: Case::issue(10, 0.5, 0.02).pd(),
    });
    let mut pd_fine = Case::issue(10, 0.5, 0.02).pd().controller("Ts", 1e-4);
    pd_fine.h = 1e-5;
    v.push(Config {
        label: "pd-n10-h1e-5".into(),
        description: "PD, 10 modes, communication step 1e-5 s (Ts = 1e-4)".into(),
        case: pd_fine,
    });
    let mut k_fine = Case::issue(10, 0.5, 0.02).controller("Ts", 1e-4);
    k_fine.h = 1e-5;
    v.push(Config {
        label: "kin-n10-h1e-5".into(),
        description: "kinematic, 10 modes, communication step 1e-5 s (Ts = 1e-4)".into(),
        case: k_fine,
    });
    v.push(Config {
        label: "model-n10-x0.25".into(),
        description: "observer = 0, 10 modes, x0 = 0.25 m".into(),
        case: Case::issue(10, 0.25, 0.02).controller("observer", 0.0),
    });
    v
}

/// Identify one configuration from the FMUs in `fmu_dir`.
pub fn identify(cfg: &Config, fmu_dir: &Path) -> anyhow::Result<Identified> {
    let h = cfg.case.h;
    let mut case = cfg.case.clone();
    case.t_end = 10.0;
    let spec = case.spec()?;
    let mut sys = spec.build(fmu_dir)?;
    sys.set_ordering(Ordering::GaussSeidel);
    let outputs = vec![sys.var("plant", "gap")?, sys.var("plant", "B")?, sys.var("beam", "z_load")?];
    // (input, ε): set-point [m], force on the magnet [N], force on the girder [N].
    let inputs: [(usize, f64); 3] = [(0, 1e-5), (1, 0.5), (2, 0.5)];
    let base = Stimulus { gap_ref: 0.005, f_track: 0.0, f_magnet: 0.0 };
    let pulse = |input: usize, eps: f64| {
        let mut st = base;
        match input {
            0 => st.gap_ref += eps,
            1 => st.f_magnet += eps,
            _ => st.f_track += eps,
        }
        st
    };
    sys.initialize(0.0, case.t_end, &mut |_, s| coupled::apply(s, base, true))?;
    let snap = sys.snapshot()?;
    let per = (DELTA / h).round() as u64;
    if per < 1 || ((per as f64) * h - DELTA).abs() > 1e-9 * DELTA {
        anyhow::bail!("{}: the identification step {DELTA} s is not a multiple of h = {h} s", cfg.label);
    }
    let n_steps = per * (N_MARKOV as u64 + 1);
    let (p, m) = (outputs.len(), inputs.len());
    let mut markov = vec![DMatrix::<f64>::zeros(p, m); N_MARKOV];
    for (j, &(input, eps)) in inputs.iter().enumerate() {
        let mut resp = Vec::new();
        for sign in [1.0, -1.0] {
            sys.restore(&snap)?;
            let t0 = sys.time;
            let mut stim = |t: f64, s: &mut crate::master::System| {
                let st = if t < t0 + DELTA - 0.5 * h { pulse(input, sign * eps) } else { base };
                coupled::apply(s, st, true)
            };
            resp.push(sys.advance(n_steps, h, &outputs, &mut stim)?);
        }
        for k in 1..=N_MARKOV {
            let (rp, rm) = (resp[0].row(k * per as usize), resp[1].row(k * per as usize));
            for i in 0..p {
                markov[k - 1][(i, j)] = (rp[i + 1] - rm[i + 1]) / (2.0 * eps);
            }
        }
    }
    // Scale channels to comparable size, realize, undo the scaling (as super::poles does).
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
    let omega3 = cfg.case.omega(3);
    Ok(Identified {
        label: cfg.label.clone(),
        description: cfg.description.clone(),
        poles: model.s_poles(),
        model,
        omega3,
        own_decay3: -cfg.case.girder.zeta * omega3,
    })
}

fn fmt_c(z: Complex<f64>) -> String {
    if z.im.abs() < 1e-9 * z.norm().max(1e-300) {
        format!("{:+.2}", z.re)
    } else {
        format!("{:+.2} {} {:.1}i", z.re, if z.im < 0.0 { "-" } else { "+" }, z.im.abs())
    }
}

/// Text report: per loop the eigenvalue nearest the girder's third mode, the rightmost one,
/// and every eigenvalue.
pub fn report(results: &[Identified]) -> String {
    let mut s = String::from(
        "Bridge loop (1 m girder, 13.8 Hz first mode, zeta = 2 %, controller told the first mode at midspan), identified from the FMUs\n\
         (ERA of pulse responses every 0.5 ms; eigenvalues s [1/s]; the girder's third mode alone: -15.61 + 780.4i)\n\n",
    );
    s.push_str(&format!("{:<22} {:>24} {:>24}  {}\n", "loop", "nearest mode 3", "rightmost", "stable"));
    for r in results {
        let n3 = r.near_mode3().map(fmt_c).unwrap_or_else(|| "-".into());
        let right = r.rightmost();
        let stable = right.map(|z| if z.re < 0.0 { "yes" } else { "NO" }).unwrap_or("?");
        s.push_str(&format!("{:<22} {:>24} {:>24}  {}\n", r.label, n3, right.map(fmt_c).unwrap_or_default(), stable));
    }
    s.push('\n');
    for r in results {
        s.push_str(&format!("{} ({}): ERA order {}\n  ", r.label, r.description, r.model.order()));
        s.push_str(&r.poles.iter().filter(|p| p.im >= 0.0).map(|p| fmt_c(*p)).collect::<Vec<_>>().join(", "));
        s.push_str("\n\n");
    }
    s
}

/// CSV: one row per loop and eigenvalue (upper half-plane and real ones).
pub fn to_csv(results: &[Identified]) -> String {
    let mut s = String::from("loop,re,im,near_mode3\n");
    for r in results {
        let n3 = r.near_mode3();
        for p in r.poles.iter().filter(|p| p.im >= 0.0) {
            s.push_str(&format!("{},{:e},{:e},{}\n", r.label, p.re, p.im, (Some(*p) == n3) as u8));
        }
    }
    s
}
