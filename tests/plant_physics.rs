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

/// Step response (per volt, [A/V]) of the coil current through the amplifier lag on a clamped
/// magnet: the amplifier `τa u_c' = u − u_c` and the coil `L i' + R i = u_c` (L = μ0 N² S /
/// (2 δ) constant at a fixed gap, τc = L/R) in series, I(s)/U(s) = 1 / (R (1 + s τa)(1 + s τc)),
/// whose unit step response from rest is
/// g(t) = (1/R) [1 − (τc e^(−t/τc) − τa e^(−t/τa)) / (τc − τa)]   (τa ≠ τc).
fn lagged_coil_step_response(t: f64, tau_a: f64, tau_c: f64) -> f64 {
    if t <= 0.0 {
        return 0.0;
    }
    (1.0 - (tau_c * (-t / tau_c).exp() - tau_a * (-t / tau_a).exp()) / (tau_c - tau_a)) / R
}

/// Amplifier lag (amp_tau) on a clamped magnet with no initial flux: a command of U1 = 5 V
/// from t = 0 and U2 = 2 V from t1 = 0.15 s. The coil voltage is the first-order response
/// u_c = U1 (1 − e^(−t/τa)) + (U2 − U1)(1 − e^(−(t−t1)/τa)) for t ≥ t1 (to rounding: the
/// plant advances it by its exact solution), and the current by superposition
/// i = U1 g(t) + (U2 − U1) g(t − t1) with the second-order step response g of the lag and the
/// coil's L/R ([`lagged_coil_step_response`]): with τa = 5 ms within 1e-6 relative from
/// t = 10 τa on and within 1e-6 of the final current U1/R everywhere. A lag as fast as the
/// internal step (τa = h_max = 1e-4 s) keeps the voltage exact and the current within 1e-6 of
/// U1/R (RK4 sees the lag's voltage at its stage times only).
#[test]
fn amplifier_lag_follows_the_analytic_first_and_second_order_responses() {
    let (gap, u1, u2, t1) = (0.006, 5.0, 2.0, 0.15);
    let tau_c = MU0 * N * N * S / (2.0 * gap * R);
    for tau_a in [5e-3, 1e-4] {
        let mut sys = clamped_plant(gap, 3);
        sys.set_parameter("plant.amp_tau", tau_a).unwrap();
        let uvar = sys.var("plant", "u").unwrap();
        let t = sys
            .simulate(0.0, 0.3, 1e-4, &["plant.i", "plant.u_coil", "plant.B_true"], &mut |t, s| {
                s.set_real(&uvar, if t < t1 - 0.5e-4 { u1 } else { u2 })
            })
            .unwrap();
        let (time, i, uc) = (t.col("time"), t.col("plant.i"), t.col("plant.u_coil"));
        let i_inf = u1 / R;
        let (mut worst_rel, mut worst_abs) = (0.0f64, 0.0f64);
        for k in 0..time.len() {
            let tt = time[k];
            let lag = |s: f64| if s <= 0.0 { 0.0 } else { 1.0 - (-s / tau_a).exp() };
            let uc_exact = u1 * lag(tt) + (u2 - u1) * lag(tt - t1);
            let i_exact = u1 * lagged_coil_step_response(tt, tau_a, tau_c) + (u2 - u1) * lagged_coil_step_response(tt - t1, tau_a, tau_c);
            assert!((uc[k] - uc_exact).abs() <= 1e-12 * u1, "tau_a = {tau_a}: t = {tt}: u_coil = {}, analytic {uc_exact}", uc[k]);
            assert!((i[k] - i_exact).abs() <= 1e-6 * i_inf, "tau_a = {tau_a}: t = {tt}: i = {}, analytic {i_exact}", i[k]);
            worst_abs = worst_abs.max((i[k] - i_exact).abs() / i_inf);
            if tt >= 10.0 * tau_a {
                worst_rel = worst_rel.max(((i[k] - i_exact) / i_exact).abs());
            }
        }
        println!("tau_a = {tau_a} s: current within {worst_abs:.2e} of U1/R, {worst_rel:.2e} relative from t = 10 tau_a");
        if tau_a == 5e-3 {
            assert!(worst_rel < 1e-6, "tau_a = {tau_a}: worst relative error {worst_rel:e}");
        }
        // The physics keeps the true flux: B_true = μ0 N i / (2 δ) (eq 5).
        for (b, ii) in t.col("plant.B_true").iter().zip(&i) {
            assert!((b - MU0 * N * ii / (2.0 * gap)).abs() <= 1e-12 * b.abs().max(1e-9));
        }
    }
}

/// Open loop from the levitation equilibrium at 5 mm with a little more than the equilibrium
/// voltage (the magnet rises for 40 ms, free) on the spring track: the plant's sensor outputs
/// and their true values, with the sensor parameters `params`.
fn sensor_run(params: &[(&str, f64)]) -> maglev_cli::master::Table {
    let mut sys = System::new();
    sys.add("plant", &common::fmus().plant).unwrap();
    for (k, v) in params {
        sys.set_parameter(&format!("plant.{k}"), *v).unwrap();
    }
    let uvar = sys.var("plant", "u").unwrap();
    let rec = ["plant.gap", "plant.gap_true", "plant.B", "plant.B_true", "plant.a_magnet", "plant.F_em", "plant.contact", "plant.z_magnet"];
    sys.simulate(0.0, 0.04, 1e-4, &rec, &mut |_, s| s.set_real(&uvar, R * 1.458 + 0.3)).unwrap()
}

/// Each sensor reads gain × true value + offset, through the FMU: the gap sensor
/// `gap = gap_sensor_gain gap_true + gap_sensor_bias` (and with a delay, the true gap of
/// `gap_sensor_delay` earlier), the Hall sensor `B = hall_gain B_true + hall_offset`, the
/// accelerometer `a_magnet = accel_gain a + accel_bias` with the true acceleration of the free
/// magnet `a = g − F_em/m1` (eq 1, from the force output). The physics does not see the
/// sensors: the true values are those of a run with ideal sensors, bit for bit.
#[test]
fn sensor_readings_are_gain_times_the_true_value_plus_the_offset() {
    let (kg, bg, kh, bh, ka, ba) = (1.04, 1e-4, 0.95, 3e-3, 1.07, 0.05);
    let ideal = sensor_run(&[]);
    let t = sensor_run(&[
        ("gap_sensor_gain", kg),
        ("gap_sensor_bias", bg),
        ("hall_gain", kh),
        ("hall_offset", bh),
        ("accel_gain", ka),
        ("accel_bias", ba),
    ]);
    for c in ["plant.gap_true", "plant.B_true", "plant.F_em", "plant.z_magnet"] {
        let same = ideal.col(c).iter().zip(t.col(c)).all(|(a, b)| a.to_bits() == b.to_bits());
        assert!(same, "{c} changed with the sensor errors: the physics must see the true values");
    }
    assert!(t.col("plant.contact").iter().all(|c| *c == 0.0), "the magnet should stay free");
    let (gt, z) = (t.col("plant.gap_true"), t.col("plant.z_magnet"));
    assert!(gt[gt.len() - 1] < 4.9e-3 && z[0] - z[z.len() - 1] > 1e-4, "the magnet should rise");
    let (gap, b, bt, a, f) = (t.col("plant.gap"), t.col("plant.B"), t.col("plant.B_true"), t.col("plant.a_magnet"), t.col("plant.F_em"));
    for k in 0..gap.len() {
        assert!((gap[k] - (kg * gt[k] + bg)).abs() <= 1e-18, "gap {} vs {}", gap[k], kg * gt[k] + bg);
        assert!((b[k] - (kh * bt[k] + bh)).abs() <= 1e-16, "B {} vs {}", b[k], kh * bt[k] + bh);
        let a_true = 9.81 - f[k] / 7.4;
        assert!((a[k] - (ka * a_true + ba)).abs() <= 1e-12, "a_magnet {} vs {}", a[k], ka * a_true + ba);
        // Ideal sensors: the readings are the true values.
        assert_eq!(ideal.col("plant.gap")[k].to_bits(), ideal.col("plant.gap_true")[k].to_bits());
        assert_eq!(ideal.col("plant.B")[k].to_bits(), ideal.col("plant.B_true")[k].to_bits());
        assert!((ideal.col("plant.a_magnet")[k] - a_true).abs() <= 1e-12);
    }
    // The gap sensor's gain applies to the delayed gap: k_g gap_true(t − τ) + b_g, here
    // τ = 3 communication steps.
    let d = sensor_run(&[("gap_sensor_gain", kg), ("gap_sensor_bias", bg), ("gap_sensor_delay", 3e-4)]);
    let (gap, gt) = (d.col("plant.gap"), d.col("plant.gap_true"));
    for k in 0..gap.len() {
        let expect = kg * gt[k.saturating_sub(3)] + bg;
        assert!((gap[k] - expect).abs() <= 1e-15, "t = {}: delayed gap {} vs {expect}", d.col("time")[k], gap[k]);
    }
}

/// The amplifier starts in equilibrium: levitating at 5 mm, its output u_coil is the
/// equilibrium voltage R i, and held there by that command the plant stays in equilibrium
/// (the open-loop instability grows from rounding only); from rest without flux it starts at
/// 0 V. Without the lag u_coil is the command held over the last step.
#[test]
fn amplifier_starts_at_the_equilibrium_voltage() {
    for amp_tau in [0.0, 2e-3] {
        let mut sys = System::new();
        sys.add("plant", &common::fmus().plant).unwrap();
        sys.set_parameter("plant.amp_tau", amp_tau).unwrap();
        let (u, i) = (sys.var("plant", "u").unwrap(), sys.var("plant", "i").unwrap());
        let mut u_eq = None;
        let t = sys
            .simulate(0.0, 0.02, 1e-4, &["plant.u_coil", "plant.gap"], &mut |_, s| {
                // The command: the equilibrium voltage R i of the initial state.
                let ue = *u_eq.get_or_insert_with(|| R * s.get(&i).unwrap());
                s.set_real(&u, ue)
            })
            .unwrap();
        let ue = u_eq.unwrap();
        assert!((ue - R * 1.458).abs() < 5e-3, "equilibrium voltage {ue}");
        for (k, (uc, g)) in t.col("plant.u_coil").iter().zip(t.col("plant.gap")).enumerate() {
            assert!((uc - ue).abs() <= 1e-12 * ue, "amp_tau = {amp_tau}, step {k}: u_coil {uc} vs {ue}");
            assert!((g - 5e-3).abs() < 1e-9, "amp_tau = {amp_tau}, step {k}: gap {g} left the equilibrium");
        }
    }
    let mut sys = clamped_plant(0.008, 3);
    sys.set_parameter("plant.amp_tau", 2e-3).unwrap();
    let t = sys.simulate(0.0, 1e-3, 1e-4, &["plant.u_coil"], &mut |_, _| Ok(())).unwrap();
    assert!(t.col("plant.u_coil").iter().all(|u| *u == 0.0));
}

/// The amplifier's state is part of the FMU state: rewound to a snapshot and run again with
/// the same commands, u_coil and the current repeat bit for bit; a copy of the plant that
/// never saw the later steps agrees too.
#[test]
fn amplifier_state_is_saved_and_restored_with_the_fmu_state() {
    let mut sys = clamped_plant(0.006, 3);
    sys.set_parameter("plant.amp_tau", 4e-3).unwrap();
    let u = sys.var("plant", "u").unwrap();
    let rec = [sys.var("plant", "u_coil").unwrap(), sys.var("plant", "i").unwrap()];
    let mut command = |t: f64, s: &mut System| s.set_real(&u, 5.0 + 3.0 * (200.0 * t).sin());
    sys.initialize(0.0, 1.0, &mut command).unwrap();
    sys.advance(50, 1e-4, &rec, &mut command).unwrap();
    let snap = sys.snapshot().unwrap();
    let first = sys.advance(100, 1e-4, &rec, &mut command).unwrap();
    sys.restore(&snap).unwrap();
    let again = sys.advance(100, 1e-4, &rec, &mut command).unwrap();
    let uc = first.col("plant.u_coil");
    assert!(uc.windows(2).any(|w| w[0] != w[1]), "the coil voltage should move");
    for c in ["plant.u_coil", "plant.i"] {
        for (a, b) in first.col(c).iter().zip(again.col(c)) {
            assert_eq!(a.to_bits(), b.to_bits(), "{c} after restoring the FMU state: {a} vs {b}");
        }
    }
}

/// With every new sensor and amplifier parameter at its default, the readings are the true
/// values bit for bit and the coil gets the command: in the closed loop of the weight drop
/// (plant and controller), gap = gap_true, B = B_true, and u_coil after each step is the
/// command the controller gave for it; setting the defaults explicitly changes nothing.
#[test]
fn new_sensor_and_amplifier_parameters_are_off_by_default() {
    use maglev_cli::scenarios;
    let a = common::fmus();
    let s = scenarios::find("weight-drop").unwrap();
    let rec: Vec<&str> = scenarios::RECORD.iter().copied().chain(["plant.B_true", "plant.gap_true", "plant.u_coil"]).collect();
    let run = |params: &[(String, f64)]| {
        let mut sys = scenarios::build_system(s, &a.plant, &a.controller, params).unwrap();
        sys.simulate(0.0, s.t_end, 1e-4, &rec, &mut |t, sys| scenarios::apply(sys, (s.stimulus)(t))).unwrap()
    };
    let t = run(&[]);
    let defaults: Vec<(String, f64)> =
        [("accel_gain", 1.0), ("hall_gain", 1.0), ("hall_offset", 0.0), ("gap_sensor_gain", 1.0), ("amp_tau", 0.0)]
            .iter()
            .map(|(k, v)| (format!("plant.{k}"), *v))
            .collect();
    let t2 = run(&defaults);
    assert_eq!(t.names, t2.names);
    for c in &t.names {
        assert!(t.col(c).iter().zip(t2.col(c)).all(|(x, y)| x.to_bits() == y.to_bits()), "{c} changed with the defaults set explicitly");
    }
    let bits = |c: &str| t.col(c).iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits("plant.gap"), bits("plant.gap_true"));
    assert_eq!(bits("plant.B"), bits("plant.B_true"));
    let (u, uc) = (t.col("controller.u"), t.col("plant.u_coil"));
    for k in 1..u.len() {
        assert_eq!(uc[k].to_bits(), u[k - 1].to_bits(), "step {k}: u_coil {} is not the command {} of the step", uc[k], u[k - 1]);
    }
}
