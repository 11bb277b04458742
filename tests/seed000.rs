//! Seed 000 reproduced through the packaged FMUs in the built-in master: each test runs a
//! scenario or analysis of `maglev` and checks the paper's figure (or the criterion
//! where the paper gives only a picture).
mod common;

use maglev_cli::analysis::{fit_force, metrics, poles, sweep};
use maglev_cli::master::Table;
use maglev_cli::scenarios;

fn run(name: &str) -> Vec<(String, Table)> {
    let f = common::fmus();
    scenarios::simulate_all(scenarios::find(name).unwrap(), &f.plant, &f.controller, &[]).unwrap()
}

#[test]
fn poles_of_the_ideal_fl_loop_are_the_papers_within_1e_3() {
    let f = common::fmus();
    let cfg = poles::standard_configs().into_iter().find(|c| c.label == "rigid-ideal").unwrap();
    let r = poles::identify(&cfg, &f.plant, &f.controller).unwrap();
    for (paper, got, rel) in r.match_paper() {
        assert!(rel < 1e-3, "paper pole {paper} vs identified {got}: rel. diff {rel:.2e}; all poles {:?}", r.poles);
    }
    // Every identified pole the paper does not list is much faster (flux loop, sampling).
    for p in &r.poles {
        let near = poles::PAPER_POLES.iter().any(|q| (p - q).norm() / q.norm() < 1e-3);
        assert!(near || p.re < -500.0, "extra slow pole {p} in {:?}", r.poles);
    }
    // Low-frequency gain of G = z1/v: -134 dB (1/a1 = -133.98 dB).
    assert!((r.g0_db - (-134.0)).abs() < 0.5, "G(0) = {} dB", r.g0_db);
    assert!((r.dc_gain - 1.0).abs() < 1e-4, "set-point to gap DC gain {}", r.dc_gain);
}

/// The paper's main claim (eq 41–44): on the elastic track, with the track states known, the
/// feedback-linearizing law makes the magnet-and-track loop exactly the linear system of
/// eq (44): the same four poles as on the rigid track, and no trace of the track's own mode
/// (13.8 Hz, ω1 = √(k_t/m2) = 86.7 rad/s, undamped here), whose response a linear law on the
/// gap alone would carry. Identified through the FMUs from the set-point and from forces on
/// the magnet and on the track, with the gap, the flux and the track displacement measured.
#[test]
fn exact_linearization_on_the_elastic_track_gives_the_eq44_poles() {
    let f = common::fmus();
    let cfg = poles::standard_configs().into_iter().find(|c| c.label == "elastic-ideal").unwrap();
    assert!(cfg.elastic);
    let r = poles::identify(&cfg, &f.plant, &f.controller).unwrap();
    for (paper, got, rel) in r.match_paper() {
        assert!(rel < 1e-3, "paper pole {paper} vs identified {got}: rel. diff {rel:.2e}; all poles {:?}", r.poles);
    }
    let omega1 = (20000.0f64 / 2.66).sqrt();
    for p in &r.poles {
        let paper = poles::PAPER_POLES.iter().any(|q| (p - q).norm() / q.norm() < 1e-3);
        assert!(paper || p.re < -500.0, "pole {p} is neither one of eq (44) nor fast; all poles {:?}", r.poles);
        assert!((p.norm() - omega1).abs() > 5.0 || paper, "the track mode (|s| = {omega1:.1}) is left in the loop: {p}");
    }
    assert_eq!(r.poles.iter().filter(|p| p.re > -500.0).count(), 4, "{:?}", r.poles);
    assert!((r.dc_gain - 1.0).abs() < 1e-4, "set-point to gap DC gain {}", r.dc_gain);
}

#[test]
fn poles_of_the_shipped_loop_are_stable_and_show_what_the_ideal_leaves_out() {
    let f = common::fmus();
    let cfg = poles::standard_configs().into_iter().find(|c| c.label == "rigid-actual").unwrap();
    let r = poles::identify(&cfg, &f.plant, &f.controller).unwrap();
    assert!(r.poles.iter().all(|p| p.re < 0.0), "{:?}", r.poles);
    // The lightly damped pair stays within 5 % of the design but moves measurably
    // (sampling, the master's one-step delay, flux lag, the observer's modes).
    let m = r.match_paper();
    assert!(m[0].2 > 1e-3 && m[0].2 < 0.05, "dominant pair moved by {}", m[0].2);
    assert!(r.model.order() > 4, "the shipped loop has more than the paper's four modes");
}

#[test]
fn square_wave_tracks_without_overshoot_and_flux_follows() {
    let runs = run("square-wave");
    let t = &runs[0].1;
    let (time, gap, r, b, bd) =
        (t.col("time"), t.col("plant.gap"), t.col("controller.gap_ref"), t.col("plant.B"), t.col("controller.B_des"));
    // Edges at 0.5 (5 -> 6 mm), 1.5 (6 -> 4), 2.5 (4 -> 6), ... 5.5 (4 -> 6).
    let mut edges = 0;
    for (k, tt) in time.iter().enumerate().skip(1) {
        if r[k] != r[k - 1] && *tt < 6.5 - 0.5 {
            let (from, to) = (r[k - 1], r[k]);
            let os = metrics::overshoot(&time, &gap, *tt, tt + 1.0 - 1e-6, from, to);
            assert!(os < 0.02, "step at {tt}: overshoot {:.3} % of the step", os * 100.0);
            let sse = metrics::max_deviation(&time, &gap, tt + 0.9, tt + 1.0 - 1e-6, to);
            assert!(sse < 10e-6, "step at {tt}: error {:.3} um 0.9-1 s after", sse * 1e6);
            edges += 1;
        }
    }
    assert_eq!(edges, 6);
    // Actual flux follows desired flux within 1 % of the levitation flux.
    let fe = b.iter().zip(&bd).map(|(a, d)| (a - d).abs()).fold(0.0, f64::max);
    assert!(fe < 0.01 * 0.1521, "max |B - B_des| = {fe} T");
}

#[test]
fn lift_on_the_elastic_track_without_overshoot_or_coupled_vibration() {
    let runs = run("lift-elastic");
    let t = &runs[0].1;
    let (time, gap, vt) = (t.col("time"), t.col("plant.gap"), t.col("plant.v_track"));
    assert_eq!(gap[0], 0.008, "starts on the skids");
    let os = metrics::overshoot(&time, &gap, 0.0, 2.1, 0.008, 0.005);
    assert!(os < 0.02, "overshoot {:.3} % of the 3 mm lift", os * 100.0);
    let late_v = metrics::peak_abs(&time, &vt, 1.0, 2.1);
    assert!(late_v < 1e-3, "track velocity {:.3} mm/s after 1 s", late_v * 1e3);
    assert!(metrics::max_deviation(&time, &gap, 1.0, 2.1, 0.005) < 10e-6);
}

#[test]
fn weight_drop_gap_back_within_02mm_03s_after_the_impact() {
    let runs = run("weight-drop");
    let t = &runs[0].1;
    let (time, gap, zt, ft) = (t.col("time"), t.col("plant.gap"), t.col("plant.z_track"), t.col("plant.F_track"));
    // The impact really happens: 0.70 N s in the pulse, the track pushed down.
    let impulse: f64 = ft
        .windows(2)
        .zip(&time)
        .filter(|(_, tt)| **tt >= scenarios::DROP_TIME && **tt < scenarios::DROP_TIME + 0.005)
        .map(|(w, _)| (w[0] - 0.6 * 9.81) * 1e-4)
        .sum();
    assert!((impulse - 0.6 * (2.0f64 * 9.81 * 0.07).sqrt()).abs() < 0.02, "impulse {impulse} N s");
    assert!(metrics::max_deviation(&time, &zt, scenarios::DROP_TIME, 1.6, zt[0]) > 1e-3, "the track moved by more than 1 mm");
    let dev = metrics::max_deviation(&time, &gap, scenarios::DROP_TIME + 0.3, 1.6, 0.005);
    assert!(dev < 0.2e-3, "|gap - 5 mm| up to {:.3} mm from 0.3 s after the impact", dev * 1e3);
    assert!(t.col("plant.contact").iter().all(|c| *c == 0.0), "the magnet never touches the track");
}

#[test]
fn pd_self_excites_under_1ms_delay_on_a_soft_track_while_fl_settles() {
    let runs = run("self-excited");
    let get = |l: &str| &runs.iter().find(|r| r.0 == l).unwrap().1;
    let (pd, fl) = (get("pd"), get("fl"));
    let env = |t: &Table| {
        let (time, v) = (t.col("time"), t.col("plant.v_track"));
        (metrics::envelope_growth(&time, &v, scenarios::TAP_TIME, 0.1, 4.0, 1.0), metrics::peak_abs(&time, &v, 3.0, 4.1))
    };
    let ((g_pd, late_pd), (g_fl, late_fl)) = (env(pd), env(fl));
    assert!(g_pd >= 1.0 || late_pd >= 10.0 * late_fl, "PD: growth {g_pd}, late {late_pd}; FL late {late_fl}");
    assert!(late_pd > 10e-3, "PD keeps vibrating: {late_pd} m/s");
    assert!(g_fl < 0.1, "FL settles: growth {g_fl}");
    assert!(late_fl < 1e-3, "FL late track velocity {late_fl} m/s");
}

#[test]
fn coarse_stability_chart_matches_the_notes() {
    let f = common::fmus();
    let grid = sweep::Grid { k_t: vec![5000.0, 20000.0], delay: vec![0.0, 1e-3], t_end: 3.0 };
    let ctrls = sweep::pd_and_fl();
    let cells = sweep::run(&grid, &ctrls, &f.plant, &f.controller, false);
    let stable = |c: usize, k: f64, d: f64| cells.iter().find(|x| x.controller == c && x.k_t == k && x.delay == d).unwrap().stable();
    // model-notes: PD (kp = 4e4, kd = 283) with 1 ms delay self-excites at 5000 and 20000 N/m;
    // without delay it levitates; FL settles under the same delay.
    assert!(stable(0, 20000.0, 0.0) && stable(0, 5000.0, 0.0));
    assert!(!stable(0, 5000.0, 1e-3) && !stable(0, 20000.0, 1e-3));
    for k in [5000.0, 20000.0] {
        for d in [0.0, 1e-3] {
            assert!(stable(1, k, d), "FL at k_t = {k}, delay {d}");
        }
    }
    assert_eq!(sweep::lightest_stable(&cells, &grid, 1), vec![(0.0, Some(5000.0)), (1e-3, Some(5000.0))]);
}

#[test]
fn force_fit_on_plant_fmu_static_data_recovers_k1_k2_and_ranks_eq21_first() {
    let f = common::fmus();
    let gaps: Vec<f64> = (0..=25).map(|k| 3e-3 + 2e-4 * k as f64).collect();
    let d = fit_force::static_data_from_plant(&f.plant, &gaps, 400, 0.005, 3, 1).unwrap();
    assert_eq!(d.len(), 26 * 400);
    // The data went through a CSV file and back.
    let path = std::env::temp_dir().join(format!("maglev-static-{}.csv", std::process::id()));
    std::fs::write(&path, fit_force::to_csv(&d)).unwrap();
    let d = fit_force::read_csv(&path, None).unwrap();
    let fits = fit_force::fit_all(&d, 0.0019).unwrap();
    assert_eq!(fits[0].equation, "eq (21)", "ranking {:?}", fits.iter().map(|f| (f.equation, f.max_rel_error)).collect::<Vec<_>>());
    match fits[0].law {
        maglev_fmu::physics::force::ForceLaw::Fitted { k1, k2 } => {
            assert!((k1 / 19.955073 - 1.0).abs() < 0.01, "k1 = {k1}");
            assert!((k2 / 0.00135773 - 1.0).abs() < 0.01, "k2 = {k2}");
        }
        other => panic!("{other:?}"),
    }
    // Eq (16) and (19) cannot follow eq (21) data over 3-8 mm.
    assert!(fits[1].max_rel_error > 0.08 && fits[2].max_rel_error > fits[1].max_rel_error);
    // A broken file: the error names the file, the line and the column.
    std::fs::write(&path, "gap,B,F\n0.005,0.15,72.6\n0.006,NaN,72.6\n").unwrap();
    let e = fit_force::read_csv(&path, None).unwrap_err().to_string();
    assert!(e.starts_with(&format!("{}:3:2 (B):", path.display())), "{e}");
    std::fs::write(&path, "").unwrap();
    let e = fit_force::read_csv(&path, None).unwrap_err().to_string();
    assert!(e.contains(&path.display().to_string()) && e.contains("empty file"), "{e}");
    std::fs::remove_file(&path).ok();
    // No readings, or a negative noise, is an error, not an empty or a meaningless table.
    let e = fit_force::static_data_from_plant(&f.plant, &gaps, 0, 0.005, 3, 1).unwrap_err().to_string();
    assert!(e.contains("0 readings per gap"), "{e}");
    let e = fit_force::static_data_from_plant(&f.plant, &gaps, 400, -0.005, 3, 1).unwrap_err().to_string();
    assert!(e.contains("relative noise -0.005 must be finite and at least 0"), "{e}");
}

#[test]
fn track_states_from_a_biased_accelerometer_stay_within_02mm_for_20s() {
    let runs = run("estimator-bias");
    let t = &runs[0].1;
    let (time, gap, zt, ze, b) =
        (t.col("time"), t.col("plant.gap"), t.col("plant.z_track"), t.col("controller.z_track_est"), t.col("controller.a_bias_est"));
    assert!(time[time.len() - 1] >= 20.0 - 1e-9);
    let err = zt.iter().zip(&ze).map(|(a, e)| (a - e).abs()).fold(0.0, f64::max);
    assert!(err < 0.2e-3, "track-state estimate off by {:.3} mm", err * 1e3);
    assert!((b[b.len() - 1] - 0.05).abs() < 1e-3, "bias estimate {}", b[b.len() - 1]);
    assert!(metrics::max_deviation(&time, &gap, 0.0, 20.1, 0.005) < 1e-3, "levitation holds near 5 mm");
    assert!(t.col("plant.contact").iter().all(|c| *c == 0.0));
    // The bias reaches the controller: without it the estimate would be exact.
    let a = common::fmus();
    let s = scenarios::find("estimator-bias").unwrap();
    let t0 = scenarios::simulate(s, &a.plant, &a.controller, &[("plant.accel_bias".into(), 0.0)]).unwrap();
    let b0 = t0.col("controller.a_bias_est");
    assert!(b0[b0.len() - 1].abs() < 1e-3, "bias estimate without bias {}", b0[b0.len() - 1]);
}
