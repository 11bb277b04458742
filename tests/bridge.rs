//! The levitation controller on a multi-mode girder (issue 14): the case that failed with the
//! model-based track observer, through the packaged FMUs in the built-in master.
mod common;

use maglev_cli::coupled::{Component, Girder, SystemSpec};
use maglev_cli::master::{Ordering, Table};
use maglev_cli::scenarios::{self, weight_drop_force, Stimulus};

/// Set-point 5 mm with a 0.5 mm step from 0.2 s to 0.35 s, 0.2 kg dropped from 20 mm onto the
/// girder at the magnet at 0.5 s (its weight plus a 5 ms half-sine impact).
fn stimulus(t: f64) -> Stimulus {
    let gap_ref = if (0.2..0.35).contains(&t) { 0.0055 } else { 0.005 };
    Stimulus { gap_ref, f_track: weight_drop_force(t, 0.5, 0.2, 0.02, 0.005), f_magnet: 0.0 }
}

/// GuidewayBeam EI = 205.32 N m², ρA = 2.66 kg/m, L = 1 m (13.8 Hz), `n_modes`, `zeta`, load
/// fixed at `x0`; the plant on it (track_model = 2), the controller told the first mode at
/// midspan (track_model = 1, m2 = 2.66, phi1 = 1, k_t = 20000); Gauss–Seidel in the order
/// controller, plant, girder, h = 1e-4 s.
pub fn bridge_case(n_modes: u32, x0: f64, zeta: f64, controller: &[(&str, f64)], t_end: f64) -> Table {
    let s = scenarios::find("weight-drop").unwrap();
    let mut spec = SystemSpec::from_scenario(s);
    let girder = Girder { ei: 20000.0 / std::f64::consts::PI.powi(4), rho_a: 2.66, span: 1.0, n_modes, zeta, x0, speed: 0.0, f_hold: 0 };
    spec = spec.with_girder(&girder);
    let ctrl = spec.component_mut("controller").unwrap();
    for (k, v) in [("track_model", 1.0), ("m2", 2.66), ("phi1", 1.0), ("k_t", 20000.0)].iter().chain(controller) {
        ctrl.set(k, *v);
    }
    let c: Component = spec.components.remove(spec.components.iter().position(|c| c.name == "controller").unwrap());
    spec.components.insert(0, c);
    spec.t_end = t_end;
    let f = common::fmus();
    spec.simulate(&f.dir, Ordering::GaussSeidel, &["plant.gap", "plant.contact", "beam.z_load"], stimulus).unwrap()
}

/// Largest |gap − set-point| [m] over the run (the set-point of [`stimulus`]), largest
/// |gap − 5 mm| over its last 0.2 s, and whether the magnet touched a stop.
fn summary(t: &Table) -> (f64, f64, bool) {
    let (time, gap, contact) = (t.col("time"), t.col("plant.gap"), t.col("plant.contact"));
    let worst = time.iter().zip(&gap).map(|(tt, g)| (g - stimulus(*tt).gap_ref).abs()).fold(0.0, f64::max);
    let t_end = time[time.len() - 1];
    let end = time.iter().zip(&gap).filter(|(tt, _)| **tt > t_end - 0.2).map(|(_, g)| (g - 0.005).abs()).fold(0.0, f64::max);
    (worst, end, contact.iter().any(|c| *c != 0.0))
}

/// The failure the issue reports, kept as a regression reference: the model-based track
/// observer (`observer = 0`, the one-mode model shaping the estimate above the first mode) on
/// the 10-mode girder loses the magnet (it strikes its stops); with one mode it holds.
#[test]
fn the_model_based_observer_loses_the_magnet_on_a_ten_mode_girder() {
    let (_, _, touched) = summary(&bridge_case(10, 0.5, 0.02, &[("observer", 0.0)], 1.5));
    assert!(touched, "the model-based observer held on the 10-mode girder");
    let (worst, end, touched) = summary(&bridge_case(1, 0.5, 0.02, &[("observer", 0.0)], 1.5));
    println!("model-based, one mode: largest |gap - set-point| {:.3} mm, last 0.2 s {:.4} mm", worst * 1e3, end * 1e3);
    assert!(!touched && end < 0.05e-3);
}

/// The controller's defaults (the kinematic track estimate) hold the case on the 10-mode
/// girder at midspan, at a quarter span and with 50 modes, and at 0.5 % and 5 % modal damping:
/// no contact, the gap within 1 mm of its set-point throughout and back within 20 µm of 5 mm.
#[test]
fn the_default_controller_holds_on_multi_mode_girders() {
    for (n, x0, zeta) in [(10, 0.5, 0.02), (10, 0.25, 0.02), (50, 0.5, 0.02), (50, 0.1, 0.005), (50, 0.25, 0.05), (1, 0.5, 0.02)] {
        let (worst, end, touched) = summary(&bridge_case(n, x0, zeta, &[], 2.0));
        println!("{n} modes, x0 = {x0}, zeta = {zeta}: largest |gap - set-point| {:.3} mm, last 0.2 s {:.4} mm", worst * 1e3, end * 1e3);
        assert!(!touched, "{n} modes at x0 = {x0}, zeta = {zeta}: the magnet touched a stop");
        assert!(worst < 1e-3, "{n} modes at x0 = {x0}, zeta = {zeta}: gap {:.3} mm off its set-point", worst * 1e3);
        assert!(end < 20e-6, "{n} modes at x0 = {x0}, zeta = {zeta}: {:.4} mm off 5 mm at the end", end * 1e3);
    }
}
