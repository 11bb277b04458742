//! Seed 001: DemPlant.fmu + DemController.fmu in the built-in master, against the paper's
//! relations (eq 3, 6, 8, 19, 24, 25) and numbers (Table 1), computed here independently.
mod common;

use maglev_cli::dem_scenarios::{self as ds, DemStimulus};
use maglev_cli::master::{System, Table};
use std::f64::consts::PI;

const G: f64 = 9.81;
// Table 1.
const M: f64 = 14.852;
const I: f64 = 0.5648;
const L: f64 = 0.3;
const SMALL_L: f64 = 0.168;
const N: f64 = 663.0;
const S: f64 = 0.0015;
/// The coil resistance DemPlant assumes (not in the paper).
const R: f64 = 2.0;

/// K = μ0 N² S / 4 (model notes).
fn k() -> f64 {
    4e-7 * PI * N * N * S / 4.0
}

fn plant_and_controller() -> (std::path::PathBuf, std::path::PathBuf) {
    let f = common::fmus();
    (f.dem_plant.clone(), f.dem_controller.clone())
}

fn extra(pairs: &[(&str, f64)]) -> Vec<(String, f64)> {
    pairs.iter().map(|(k, v)| (k.to_string(), *v)).collect()
}

/// Value of column `c` at the row whose time is closest to `t`.
fn at(t: &Table, c: &str, time: f64) -> f64 {
    let tt = t.col("time");
    let k = tt.iter().enumerate().min_by(|a, b| (a.1 - time).abs().total_cmp(&(b.1 - time).abs())).unwrap().0;
    t.col(c)[k]
}

/// Small deterministic generator (xorshift64*), so the "random" trajectory is reproducible.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545F4914F6CDD1D) >> 11) as f64 / (1u64 << 53) as f64
    }
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next()
    }
}

/// Eq (24): with an ideal current loop (plant `ideal_current`, controller mode 2) the
/// decoupling law makes `d1'' = v1`, `d2'' = v2`. The plant computes `d''` from eq (3)–(6)
/// with its own constants, the controller `v` from eq (20)–(21) and the currents from eq (14),
/// (22): equality at every communication point checks every constant of eq (14) and (22).
/// Random set-points (3.5–6.5 mm) and loads (0–80 N, measured) every 50 ms, integral
/// action on, so the trajectory visits many states.
#[test]
fn ideal_current_loop_gives_d_ddot_equal_v_to_1e9_along_a_random_trajectory() {
    let (p, c) = plant_and_controller();
    let mut rng = Rng(0x5eed_0001_d00d_f00d);
    let seg: Vec<DemStimulus> = (0..40)
        .map(|_| {
            DemStimulus::measured(rng.uniform(0.0035, 0.0065), rng.uniform(0.0035, 0.0065), rng.uniform(0.0, 80.0), rng.uniform(0.0, 80.0))
        })
        .collect();
    let stim = move |t: f64| seg[((t / 0.05) as usize).min(39)];
    let s = ds::find("dem-load").unwrap();
    let ex = extra(&[("plant.ideal_current", 1.0), ("controller.k_int", 20000.0)]);
    let worst_of = |t: &Table| {
        let (a1, a2, v1, v2) = (t.col("plant.d1_ddot"), t.col("plant.d2_ddot"), t.col("controller.v1"), t.col("controller.v2"));
        let mut worst = 0.0f64;
        for k in 0..a1.len() {
            for (a, v) in [(a1[k], v1[k]), (a2[k], v2[k])] {
                // Relative to |v|, or to g where v passes zero (the terms of eq 3 that cancel are ~g).
                worst = worst.max((a - v).abs() / v.abs().max(G));
            }
        }
        worst
    };
    let t = ds::simulate_with(s, &p, &c, 2.0, &ex, 1.5, ds::H, &stim).unwrap();
    let worst = worst_of(&t);
    println!("ideal current loop: max |d'' - v| / max(|v|, g) = {worst:.3e} over {} points", t.rows());
    assert!(worst <= 1e-9, "d'' differs from v by {worst:e} (relative)");
    // The check sees a wrong constant: the controller believing l = 0.169 m instead of 0.168 m.
    let mut ex_wrong = ex.clone();
    ex_wrong.push(("controller.l".into(), 0.169));
    let wrong = worst_of(&ds::simulate_with(s, &p, &c, 2.0, &ex_wrong, 1.5, ds::H, &stim).unwrap());
    println!("  with the controller's l off by 0.6 %: {wrong:.3e}");
    assert!(wrong > 1e-4, "a wrong l goes unnoticed ({wrong:e})");
    let v1 = t.col("controller.v1");
    let v2 = t.col("controller.v2");
    // The trajectory is not trivial: large commanded accelerations, gaps over a wide range,
    // no contact.
    let vmax = v1.iter().chain(&v2).fold(0.0f64, |m, x| m.max(x.abs()));
    assert!(vmax > 3.0, "max |v| = {vmax}");
    let d1 = t.col("plant.d1");
    let span = d1.iter().cloned().fold(f64::MIN, f64::max) - d1.iter().cloned().fold(f64::MAX, f64::min);
    assert!(span > 1.5e-3, "d1 spans only {span} m");
    assert!(t.col("plant.contact1").iter().chain(&t.col("plant.contact2")).all(|c| *c == 0.0));
}

/// With an ideal current loop the decoupling leaves the undisturbed point where it is (model
/// notes: "exactly zero"), while the single-magnet PID under the same ideal loop moves it: the
/// coupling is in the law, not in the current loop. Load step: with the load measured, no
/// point moves at all.
#[test]
fn ideal_current_loop_decouples_both_scenarios_while_pid_does_not() {
    let (p, c) = plant_and_controller();
    let s = ds::find("dem-load").unwrap();
    let ex = extra(&[("plant.ideal_current", 1.0)]);
    let dec = ds::peak_deviations(&ds::simulate(s, &p, &c, 2.0, &ex).unwrap(), s.t_disturbance);
    let pid = ds::peak_deviations(&ds::simulate(s, &p, &c, 3.0, &ex).unwrap(), s.t_disturbance);
    println!("ideal current loop, dem-load: point A moves {:.3e} m (decoupling), {:.3e} m (PID)", dec[0], pid[0]);
    assert!(dec[0] < 0.05e-6, "decoupling, ideal current: A moves {} um", dec[0] * 1e6);
    assert!(dec[1] < 0.05e-6, "decoupling, ideal current: B moves {} um (the load is measured)", dec[1] * 1e6);
    assert!(pid[0] > 50e-6, "PID, ideal current: A moves only {} um", pid[0] * 1e6);
    // A set-point step of 2 mm on A: B stays, up to the currents being held over each
    // communication step while A moves: the residue vanishes with the step (continuous time:
    // exactly zero). The PID moves B by far more.
    let stim = |t: f64| DemStimulus::measured(if t >= 0.1 { 0.007 } else { 0.005 }, 0.005, 36.5, 36.5);
    let b_peak = |mode: f64, h: f64| ds::peak_deviations(&ds::simulate_with(s, &p, &c, mode, &ex, 0.5, h, &stim).unwrap(), 0.0)[1];
    let (dec, dec_fine, pid) = (b_peak(2.0, ds::H), b_peak(2.0, ds::H / 4.0), b_peak(3.0, ds::H));
    println!("ideal current loop, 2 mm step on A: B moves {dec:.3e} m (decoupling, h = 1e-4 s), {dec_fine:.3e} m (h = 2.5e-5 s), {pid:.3e} m (PID)");
    assert!(dec < 1e-6, "decoupling, ideal current: B moves {} um", dec * 1e6);
    assert!(dec_fine < dec / 3.0, "B's residue does not shrink with the step: {dec} m, then {dec_fine} m");
    assert!(pid > 100e-6, "PID, ideal current: B moves only {} um", pid * 1e6);
}

/// Seed 001 Fig. 4(a): 20 N more on B at t = 3 s. Under decoupling A moves at most a fifth
/// of what it moves under the PID reference; both settle back at 5 mm with the currents the
/// moment balance asks for.
#[test]
fn load_scenario_undisturbed_point_moves_at_most_a_fifth_under_decoupling() {
    let (p, c) = plant_and_controller();
    let s = ds::find("dem-load").unwrap();
    let dec = ds::simulate(s, &p, &c, 0.0, &[]).unwrap();
    let pid = ds::simulate(s, &p, &c, 1.0, &[]).unwrap();
    let (pd, pp) = (ds::peak_deviations(&dec, s.t_disturbance), ds::peak_deviations(&pid, s.t_disturbance));
    println!(
        "dem-load peak |d - 5 mm| [um]: decoupling A {:.3} B {:.3}; PID A {:.3} B {:.3}",
        pd[0] * 1e6,
        pd[1] * 1e6,
        pp[0] * 1e6,
        pp[1] * 1e6
    );
    assert!(5.0 * pd[0] <= pp[0], "A moves {} um under decoupling, {} um under PID: less than 5x", pd[0] * 1e6, pp[0] * 1e6);
    // Nothing moves before the load arrives (both start in equilibrium).
    for t in [&dec, &pid] {
        assert!(ds::peak_deviations(t, 0.0)[0] <= ds::peak_deviations(t, s.t_disturbance)[0]);
        assert!((at(t, "plant.d1", 2.99) - 0.005).abs() < 1e-9 && (at(t, "plant.d2", 2.99) - 0.005).abs() < 1e-9);
    }
    // Final state: back at 5 mm; F1 = m g/2 + N1 (L+l)/(2l) + N2 (l−L)/(2l) and the mirror
    // (moment balance about O), i = δ √(F/K) (eq 6).
    let (n1, n2) = (36.5, 56.5);
    let f1 = M * G / 2.0 + n1 * (L + SMALL_L) / (2.0 * SMALL_L) + n2 * (SMALL_L - L) / (2.0 * SMALL_L);
    let f2 = M * G / 2.0 + n2 * (L + SMALL_L) / (2.0 * SMALL_L) + n1 * (SMALL_L - L) / (2.0 * SMALL_L);
    let (i1, i2) = (0.005 * (f1 / k()).sqrt(), 0.005 * (f2 / k()).sqrt());
    for (name, t) in [("decoupling", &dec), ("PID", &pid)] {
        for (c, want) in [("plant.d1", 0.005), ("plant.d2", 0.005), ("plant.i1", i1), ("plant.i2", i2), ("plant.F1", f1), ("plant.F2", f2)]
        {
            let got = at(t, c, s.t_end);
            assert!((got - want).abs() <= 2e-4 * want, "{name}: final {c} = {got}, expected {want}");
        }
    }
}

/// Seed 001 Fig. 4(b): ±2 mm square wave on A's set-point. Under decoupling B moves at most a
/// fifth of what it moves under the PID; A follows eq (19), `s² + 70.7 s + 2500`: overshoot
/// `exp(−π ζ/√(1−ζ²))` = 4.3 % (ζ = 0.707), no steady-state error (R1 = k11).
#[test]
fn gap_scenario_undisturbed_point_moves_at_most_a_fifth_under_decoupling() {
    let (p, c) = plant_and_controller();
    let s = ds::find("dem-gap").unwrap();
    let dec = ds::simulate(s, &p, &c, 0.0, &[]).unwrap();
    let pid = ds::simulate(s, &p, &c, 1.0, &[]).unwrap();
    let (pd, pp) = (ds::peak_deviations(&dec, s.t_disturbance), ds::peak_deviations(&pid, s.t_disturbance));
    println!(
        "dem-gap peak |d - 5 mm| [um]: decoupling A {:.3} B {:.3}; PID A {:.3} B {:.3}",
        pd[0] * 1e6,
        pd[1] * 1e6,
        pp[0] * 1e6,
        pp[1] * 1e6
    );
    assert!(5.0 * pd[1] <= pp[1], "B moves {} um under decoupling, {} um under PID: less than 5x", pd[1] * 1e6, pp[1] * 1e6);
    // A settles on its set-point at the end of each half-period.
    for (time, want) in [(4.49, 0.007), (6.99, 0.003), (9.49, 0.007)] {
        let got = at(&dec, "plant.d1", time);
        assert!((got - want).abs() < 1e-6, "decoupling: d1({time}) = {got}, set-point {want}");
    }
    // Overshoot of the first step (5 → 7 mm) against eq (19).
    let zeta = 70.7 / (2.0 * 2500f64.sqrt());
    let expected = 0.002 * (-PI * zeta / (1.0 - zeta * zeta).sqrt()).exp();
    let time = dec.col("time");
    let peak = time.iter().zip(dec.col("plant.d1")).filter(|(t, _)| **t >= 2.0 && **t < 4.5).map(|(_, d)| d).fold(0.0, f64::max) - 0.007;
    println!("first step overshoot {:.2} um, eq (19) with an ideal current loop: {:.2} um", peak * 1e6, expected * 1e6);
    assert!((peak - expected).abs() < 0.1 * expected, "overshoot {peak} m, eq (19) gives {expected} m");
}

/// Eq (25): a load change the controller does not measure shifts the gaps by
/// `C ΔN / k11` (B) and `D ΔN / k11` (A) in steady state; integral action removes it.
#[test]
fn unmeasured_load_offsets_follow_eq25_and_integral_action_removes_them() {
    let (p, c) = plant_and_controller();
    let s = ds::find("dem-load").unwrap();
    let dn = 20.0;
    let stim = move |t: f64| {
        let n2 = if t >= 0.5 { 36.5 + dn } else { 36.5 };
        DemStimulus { d1_ref: 0.005, d2_ref: 0.005, n1: 36.5, n2, n1_meas: 36.5, n2_meas: 36.5 }
    };
    let (cc, dd) = (1.0 / M + L * L / I, 1.0 / M - L * L / I);
    let t = ds::simulate_with(s, &p, &c, 0.0, &[], 2.5, ds::H, &stim).unwrap();
    let (e1, e2) = (at(&t, "plant.d1", 2.5) - 0.005, at(&t, "plant.d2", 2.5) - 0.005);
    println!(
        "unmeasured 20 N on B: offsets A {:.2} um, B {:.2} um; eq (25): {:.2} um, {:.2} um",
        e1 * 1e6,
        e2 * 1e6,
        dd * dn / 2500.0 * 1e6,
        cc * dn / 2500.0 * 1e6
    );
    assert!((e2 - cc * dn / 2500.0).abs() < 1e-3 * (cc * dn / 2500.0), "B offset {e2}");
    assert!((e1 - dd * dn / 2500.0).abs() < 1e-3 * (dd * dn / 2500.0).abs(), "A offset {e1}");
    let t = ds::simulate_with(s, &p, &c, 0.0, &extra(&[("controller.k_int", 25000.0)]), 4.0, ds::H, &stim).unwrap();
    for col in ["plant.d1", "plant.d2"] {
        let e = at(&t, col, 4.0) - 0.005;
        assert!(e.abs() < 1e-6, "with integral action {col} is still {e} m off");
    }
}

/// Eq (8) on a clamped bracket: `i(t) = u/R (1 − exp(−t/τ))`, `τ = 2K/(δ R)` (inductance 2K/δ
/// of eq 7 with K = μ0 N² S/4).
#[test]
fn coil_current_follows_eq8_with_the_inductance_2k_over_delta() {
    let mut sys = System::new();
    sys.add("plant", &common::fmus().dem_plant).unwrap();
    for (k, v) in [("fix_bracket", 1.0), ("start_in_equilibrium", 0.0), ("d1_0", 0.006), ("d2_0", 0.006)] {
        sys.set_parameter(&format!("plant.{k}"), v).unwrap();
    }
    let (u1, u2) = (sys.var("plant", "u1").unwrap(), sys.var("plant", "u2").unwrap());
    let t = sys
        .simulate(0.0, 0.2, 1e-4, &["plant.i1", "plant.i2", "plant.d1", "plant.F1", "plant.K"], &mut |_, s| {
            s.set_real(&u1, 5.0)?;
            s.set_real(&u2, 2.0)
        })
        .unwrap();
    let tau = 2.0 * k() / (0.006 * R);
    let kk = t.col("plant.K")[0];
    assert!((kk - k()).abs() <= 1e-15 * k(), "K = {kk}, mu0 N^2 S/4 = {}", k());
    for (col, u) in [("plant.i1", 5.0), ("plant.i2", 2.0)] {
        for (tt, i) in t.col("time").iter().zip(t.col(col)) {
            let exact = u / R * (1.0 - (-tt / tau).exp());
            assert!((i - exact).abs() <= 1e-7 * u / R, "{col}({tt}) = {i}, eq (8) gives {exact}");
        }
    }
    // Eq (6) at the clamped gap.
    for ((i, f), d) in t.col("plant.i1").iter().zip(t.col("plant.F1")).zip(t.col("plant.d1")) {
        assert!((d - 0.006).abs() < 1e-15);
        assert!((f - k() * i * i / (0.006 * 0.006)).abs() <= 1e-12 * f.max(1e-9));
    }
}

fn init_error(params: &[(&str, f64)]) -> Result<(), maglev_cli::master::MasterError> {
    let (p, c) = plant_and_controller();
    let s = ds::find("dem-load").unwrap();
    let mut sys = ds::build_system(s, &p, &c, 0.0, &extra(params))?;
    sys.initialize(0.0, 1.0, &mut |t, sys| ds::apply(sys, (s.stimulus)(t)))
}

#[test]
fn bad_parameters_and_inputs_are_refused() {
    // Out of the table's range: refused when set.
    assert!(init_error(&[("controller.mode", 4.0)]).is_err());
    assert!(init_error(&[("plant.R", -1.0)]).is_err());
    // Inconsistent: refused at initialization.
    assert!(init_error(&[("plant.l", 0.35)]).is_err(), "magnets outside the sensors (l > L)");
    assert!(init_error(&[("controller.l", 0.3)]).is_err(), "l = L");
    assert!(init_error(&[("controller.mode", 1.0), ("controller.ki", 1e9)]).is_err(), "unstable PID");
    assert!(init_error(&[("controller.k_int", 1e6)]).is_err(), "unstable integral action");
    assert!(init_error(&[("plant.d1_0", 0.02)]).is_err(), "start beyond the skids");
    assert!(init_error(&[]).is_ok());
    // A NaN input is refused.
    let (p, c) = plant_and_controller();
    let s = ds::find("dem-load").unwrap();
    let mut sys = ds::build_system(s, &p, &c, 0.0, &[]).unwrap();
    sys.initialize(0.0, 1.0, &mut |t, sys| ds::apply(sys, (s.stimulus)(t))).unwrap();
    let n1 = sys.var("plant", "N1").unwrap();
    let e = sys.set_real(&n1, f64::NAN).expect_err("N1 = NaN accepted");
    // The error says which slave and which fmi2 function refused it, and with what status.
    let maglev_cli::master::MasterError::Call { slave, function, .. } = &e else { panic!("not a refused call: {e}") };
    assert_eq!((slave.as_str(), *function), ("plant", "fmi2SetReal"), "{e}");
    assert!(e.status().is_some() && e.to_string().starts_with("fmi2SetReal plant.N1 = NaN: "), "{e}");
}

/// No levitation equilibrium when a load would need a magnet to push: a clear refusal.
#[test]
fn infeasible_equilibrium_is_refused() {
    let (p, c) = plant_and_controller();
    let s = ds::find("dem-load").unwrap();
    let mut sys = ds::build_system(s, &p, &c, 0.0, &[]).unwrap();
    let r = sys.initialize(0.0, 1.0, &mut |_, sys| ds::apply(sys, DemStimulus::measured(0.005, 0.005, 400.0, 0.0)));
    assert!(r.is_err(), "N1 = 400 N at the end of the bracket needs F2 < 0");
}

/// Contact (as for the seed-000 plant): without current the bracket lands on both skids at
/// `gap_land` and rests there; with a large voltage on coil 1 magnet 1 is pulled onto the rail
/// and held at `gap_min`; the magnet gaps never leave `[gap_min, gap_land]`, nothing is NaN.
#[test]
fn contact_keeps_the_magnet_gaps_between_rail_and_skids() {
    let run = |params: &[(&str, f64)], u1: f64| {
        let mut sys = System::new();
        sys.add("plant", &common::fmus().dem_plant).unwrap();
        for (k, v) in params {
            sys.set_parameter(&format!("plant.{k}"), *v).unwrap();
        }
        let (uv1, uv2) = (sys.var("plant", "u1").unwrap(), sys.var("plant", "u2").unwrap());
        sys.simulate(
            0.0,
            0.5,
            1e-4,
            &["plant.delta1", "plant.delta2", "plant.d1_dot", "plant.d2_dot", "plant.contact1", "plant.contact2"],
            &mut |_, s| {
                s.set_real(&uv1, u1)?;
                s.set_real(&uv2, 7.266)
            },
        )
        .unwrap()
    };
    for t in [run(&[("start_in_equilibrium", 0.0)], 0.0), run(&[], 80.0)] {
        for c in ["plant.delta1", "plant.delta2"] {
            assert!(t.col(c).iter().all(|g| g.is_finite() && *g >= 0.0005 - 1e-12 && *g <= 0.01 + 1e-12), "{c} left the stops");
        }
    }
    let landed = run(&[("start_in_equilibrium", 0.0)], 0.0);
    let end = landed.rows() - 1;
    for (c, want) in [
        ("plant.delta1", 0.01),
        ("plant.delta2", 0.01),
        ("plant.contact1", 2.0),
        ("plant.contact2", 2.0),
        ("plant.d1_dot", 0.0),
        ("plant.d2_dot", 0.0),
    ] {
        assert!((landed.col(c)[end] - want).abs() < 1e-12, "landed: {c} = {}", landed.col(c)[end]);
    }
    let pulled = run(&[], 80.0);
    assert_eq!(pulled.col("plant.contact1")[end], 1.0, "magnet 1 on the rail");
    assert!((pulled.col("plant.delta1")[end] - 0.0005).abs() < 1e-12);
}

/// The plant's default internal step (`h_max = 1e-4 s`, one RK4 substep per communication
/// step) against a 100× finer one: both scenarios, decoupling and PID (modes 0 and 1), each
/// driving the coils through the 1 ms proportional current loop (the fastest time scale), agree
/// to within 10 pm at both sensors. The runs must levitate and respond: no contact, and the
/// disturbed point moves by more than 10 µm (so the comparison is of a moving trajectory).
#[test]
fn default_internal_step_is_within_10pm_of_a_100x_finer_one() {
    let (p, c) = plant_and_controller();
    for name in ["dem-load", "dem-gap"] {
        let s = ds::find(name).unwrap();
        for mode in [0.0, 1.0] {
            let coarse = ds::simulate(s, &p, &c, mode, &[]).unwrap();
            let fine = ds::simulate(s, &p, &c, mode, &extra(&[("plant.h_max", 1e-6)])).unwrap();
            for t in [&coarse, &fine] {
                for col in ["plant.contact1", "plant.contact2"] {
                    assert!(t.col(col).iter().all(|&x| x == 0.0), "{name}, mode {mode}: {col} touched a stop");
                }
            }
            let moved = ds::peak_deviations(&coarse, 0.0);
            assert!(moved[s.disturbed] > 1e-5, "{name}, mode {mode}: the disturbed point moved only {:e} m", moved[s.disturbed]);
            for col in ["plant.d1", "plant.d2"] {
                let (a, b) = (coarse.col(col), fine.col(col));
                let worst = a.iter().zip(&b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max);
                println!(
                    "{name}, mode {mode}: max |{col}(h_max 1e-4) - {col}(h_max 1e-6)| = {worst:.3e} m (peak deviations {:.3e}, {:.3e} m)",
                    moved[0], moved[1]
                );
                assert!(worst < 1e-11, "{name}, mode {mode}, {col}: {worst:e} m off the fine reference");
            }
        }
    }
}
