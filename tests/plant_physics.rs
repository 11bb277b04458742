//! The plant FMU alone in the built-in master, against analytic expectations.
mod common;

use maglev_cli::master::System;
use maglev_fmu::physics::MU0;

const N: f64 = 830.0;
const S: f64 = 0.0019;
const R: f64 = 3.3;

fn clamped_plant(gap0: f64, force_model: i32) -> System {
    let mut sys = System::new();
    sys.add("plant", &common::fmus().plant).unwrap();
    for (k, v) in
        [("fix_magnet", 1.0), ("track_model", 0.0), ("start_in_equilibrium", 0.0), ("gap0", gap0), ("force_model", force_model as f64)]
    {
        sys.set_parameter(&format!("plant.{k}"), v).unwrap();
    }
    sys
}

/// Coil on a clamped magnet: i(t) = u/R (1 − exp(−t/τ)), τ = μ0 N² S / (2 δ R).
#[test]
fn coil_current_follows_the_analytic_first_order_rise() {
    let (gap, u) = (0.006, 5.0);
    let mut sys = clamped_plant(gap, 3);
    let uvar = sys.var("plant", "u").unwrap();
    let t = sys.simulate(0.0, 0.3, 1e-4, &["plant.i", "plant.gap", "plant.B"], &mut |_, s| s.set_real(&uvar, u)).unwrap();
    let tau = MU0 * N * N * S / (2.0 * gap * R);
    let (time, i) = (t.col("time"), t.col("plant.i"));
    let i_inf = u / R;
    let mut worst = 0.0f64;
    for (tt, ii) in time.iter().zip(&i) {
        let exact = i_inf * (1.0 - (-tt / tau).exp());
        if *tt >= tau / 10.0 {
            worst = worst.max(((ii - exact) / exact).abs());
        }
        assert!((ii - exact).abs() <= 1e-6 * i_inf, "t = {tt}: i = {ii}, analytic {exact}");
    }
    assert!(worst < 1e-6, "worst relative error {worst:e}");
    // The gap stays clamped and B = μ0 N i / (2 δ) (eq 5).
    for (g, (b, ii)) in t.col("plant.gap").iter().zip(t.col("plant.B").iter().zip(&i)) {
        assert!((g - gap).abs() < 1e-15);
        assert!((b - MU0 * N * ii / (2.0 * gap)).abs() <= 1e-12 * b.abs().max(1e-9));
    }
}

/// F_em equals the chosen force law at that gap and flux, for every law.
#[test]
fn force_output_is_the_chosen_law() {
    let gap = 0.005;
    type Law = fn(f64, f64) -> f64;
    let laws: [(i32, Law); 4] = [
        (0, |b, _| S * b * b / MU0),                      // eq (2)
        (1, |b, d| 0.077141 * b * b / (d * d)),           // eq (16)
        (2, |b, d| 15.672928 * b * b / d),                // eq (19)
        (3, |b, d| 19.955073 * b * b / (d + 0.00135773)), // eq (21)
    ];
    for (code, law) in laws {
        let mut sys = clamped_plant(gap, code);
        let uvar = sys.var("plant", "u").unwrap();
        let t = sys.simulate(0.0, 0.05, 1e-4, &["plant.B", "plant.F_em", "plant.gap"], &mut |_, s| s.set_real(&uvar, 4.0)).unwrap();
        let (b, f) = (t.col("plant.B"), t.col("plant.F_em"));
        assert!(b[b.len() - 1] > 0.01, "flux should rise");
        for (bb, ff) in b.iter().zip(&f) {
            let expect = law(*bb, gap);
            assert!((ff - expect).abs() <= 1e-12 * expect.abs().max(1e-12), "force_model {code}: F_em = {ff}, law {expect}");
        }
    }
}

/// Started in equilibrium with the equilibrium voltage, the plant stays there; the flux
/// matches the model-notes figure for the fitted law at 5 mm.
#[test]
fn equilibrium_start_holds_and_matches_the_notes() {
    for track in [0.0, 1.0] {
        let mut sys = System::new();
        sys.add("plant", &common::fmus().plant).unwrap();
        sys.set_parameter("plant.track_model", track).unwrap();
        let uvar = sys.var("plant", "u").unwrap();
        let u_eq = R * 1.458_f64;
        let mut first = true;
        let t = sys
            .simulate(0.0, 0.01, 1e-4, &["plant.gap", "plant.B", "plant.i", "plant.z_track"], &mut |_, s| {
                if first {
                    first = false;
                }
                s.set_real(&uvar, u_eq)
            })
            .unwrap();
        let b0 = t.col("plant.B")[0];
        let i0 = t.col("plant.i")[0];
        assert!((b0 - 0.1521).abs() < 1e-4, "B at 5 mm = {b0}");
        assert!((i0 - 1.458).abs() < 1e-3, "i at 5 mm = {i0}");
        if track == 1.0 {
            let z = t.col("plant.z_track")[0];
            assert!((z - 7.4 * 9.81 / 20000.0).abs() < 1e-12, "static deflection {z}");
        }
    }
}
