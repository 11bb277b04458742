//! The bridge analyses of issue 14 (docs/bridges.md), through the packaged FMUs:
//! - the coupled loop (controller + plant + GuidewayBeam) identified by ERA: with the
//!   model-based observer the girder's third mode (eq 10: 9 ω1) crosses into the right
//!   half-plane from three modes on, and stays in the left half-plane with the default
//!   kinematic estimate, and with the observer slowed to 50 rad/s;
//! - cells of the bridge stability chart;
//! - the `bridge-drop` scenario with both estimates;
//! - the crossing over a row of spans with the elastic FL design.
mod common;

use maglev_cli::analysis::{bridge_poles, bridge_sweep};
use maglev_cli::{bridge, crossing};

fn identify(label: &str) -> bridge_poles::Identified {
    let cfg = bridge_poles::standard_configs().into_iter().find(|c| c.label == label).unwrap_or_else(|| panic!("no config {label}"));
    bridge_poles::identify(&cfg, &common::fmus().dir).unwrap()
}

/// The crossing eigenvalue. Independent expectations: the girder's third mode alone is
/// `−ζ ω3 ± j ω3·√(1 − ζ²)` with `ω3 = 9 ω1` (eq 10), 780.4 rad/s; the Python linearization of
/// the sampled loop (tests/python/bridge_linearization.py, the models' equations written out
/// again and differentiated) puts it at +5.3 ± 783j with the model-based observer and at
/// −40.9 ± 794j with the kinematic estimate, at −10.7 ± 779j with the observer at 50 rad/s.
#[test]
fn the_girders_third_mode_crosses_with_the_model_based_observer_and_not_with_the_default() {
    let one = identify("model-n1");
    assert!(one.near_mode3().is_none(), "one mode: an eigenvalue near the third mode {:?}", one.near_mode3());
    assert!(one.rightmost().unwrap().re < 0.0, "one mode: unstable, {:?}", one.rightmost());
    for label in ["model-n3", "model-n10"] {
        let r = identify(label);
        let p = r.near_mode3().unwrap_or_else(|| panic!("{label}: no eigenvalue near the third mode in {:?}", r.poles));
        println!("{label}: third mode at {p}, rightmost {:?}", r.rightmost());
        assert!((p.im / r.omega3 - 1.0).abs() < 0.03, "{label}: {p} is not at the third mode ({:.1} rad/s)", r.omega3);
        assert!(p.re > 2.0 && p.re < 10.0, "{label}: third mode at {p}, expected about +5.3");
        assert!((r.rightmost().unwrap().re - p.re).abs() < 1e-9, "{label}: the third mode is not the rightmost eigenvalue");
    }
    for (label, lo, hi) in [("kinematic-n10-x0.5", -50.0, -30.0), ("kinematic-n50-x0.5", -50.0, -30.0), ("model-obs50", -15.0, -6.0)] {
        let r = identify(label);
        let p = r.near_mode3().unwrap();
        println!("{label}: third mode at {p}, rightmost {:?}", r.rightmost());
        assert!((p.im / r.omega3 - 1.0).abs() < 0.03 && p.re > lo && p.re < hi, "{label}: third mode at {p}, expected re in ({lo}, {hi})");
        assert!(r.rightmost().unwrap().re < 0.0, "{label}: unstable, {:?}", r.rightmost());
    }
}

/// The flux loop takes part: with the sampling ten times faster the third mode stays
/// unstable (+4.7 by the Python linearization), with the flux loop made fast as well it is
/// stable (−1.5).
#[test]
fn the_flux_loop_lag_takes_part_in_the_crossing() {
    let fast = identify("model-h1e-5").near_mode3().unwrap();
    let ideal = identify("model-h1e-5-flux").near_mode3().unwrap();
    println!("Ts = h = 1e-5: {fast}; and a_u = 3e5: {ideal}");
    assert!(fast.re > 2.0, "{fast}");
    assert!(ideal.re < 0.0 && ideal.re > -5.0, "{ideal}");
}

/// Cells of the bridge chart (10 modes, ζ = 0.5 %, a tap at 0.2 s). Expectations: the
/// issue's girder (13.8 Hz) holds for FL at midspan and at a quarter span, and for PD; FL
/// told a first mode of 5 Hz at midspan (modal stiffness M ω1² = 1300 N/m, the magnet 5.6
/// times the modal mass) fails, as the Python linearization of the loop says (unstable below
/// about 9 Hz, docs/bridges.md); PD holds there.
#[test]
fn bridge_chart_cells() {
    let grid = bridge_sweep::Grid::new((3.0, 30.0, 2), (0.05, 2), 10, 0.005, 3.0).unwrap();
    let dir = &common::fmus().dir;
    let f_issue = (20000.0f64 / 2.66).sqrt() / (2.0 * std::f64::consts::PI);
    for (ci, f1, x, stable) in
        [(0, f_issue, 0.5, true), (0, f_issue, 0.25, true), (1, f_issue, 0.5, true), (0, 5.0, 0.5, false), (1, 5.0, 0.5, true)]
    {
        let c = bridge_sweep::run_cell(ci, f1, x, &grid, dir);
        println!("{} f1 = {f1:.2} Hz, x0/L = {x}: {c:?}", bridge_sweep::CONTROLLERS[ci]);
        assert_eq!(c.stable(), stable, "{} at f1 = {f1:.2} Hz, x0/L = {x}: {c:?}", bridge_sweep::CONTROLLERS[ci]);
        if stable {
            assert!(!c.contact && c.late < 0.5 * c.early, "{c:?}");
        }
    }
    assert!(bridge_sweep::Grid::new((3.0, 30.0, 2), (0.6, 2), 10, 0.005, 3.0).unwrap_err().to_string().contains("x_min"));
    assert!(bridge_sweep::Grid::new((3.0, 30.0, 2), (0.05, 2), 10, 0.005, 1.0).unwrap_err().to_string().contains("t_end"));
}

/// `maglev simulate bridge-drop`: the model-based estimate loses the magnet from about
/// 1.17 s (the issue's report), the default holds within 1 mm of the set-point and settles.
#[test]
fn bridge_drop_scenario_compares_the_two_estimates() {
    let out = std::env::temp_dir().join(format!("maglev-bridge-drop-{}", std::process::id()));
    std::fs::create_dir_all(&out).unwrap();
    let (summaries, files) = bridge::run_drop(&common::fmus().dir, &out).unwrap();
    let model = summaries.iter().find(|s| s.0 == "model").unwrap().1;
    let kin = summaries.iter().find(|s| s.0 == "kinematic").unwrap().1;
    println!("model-based: {model:?}\nkinematic: {kin:?}");
    let hit = model.first_contact.expect("the model-based estimate held");
    assert!((1.0..1.4).contains(&hit), "first contact at {hit} s");
    assert!(kin.first_contact.is_none() && kin.worst < 1e-3 && kin.end < 20e-6, "{kin:?}");
    for f in &files {
        assert!(std::fs::metadata(f).map(|m| m.len() > 0).unwrap_or(false), "{} not written", f.display());
    }
    let _ = std::fs::remove_dir_all(&out);
}

/// The crossing over three spans: the magnet passes from the approach over spans 1, 2, 3 to
/// the far side (GuidewayBeam's `span` output), levitating throughout with every controller;
/// the FL design for the moving load moves the gap less than PD (its own run, from the same
/// master) and than the rigid-track law at every speed of the grid (issue 14), and the table
/// of docs/coupling.md is this run.
#[test]
fn crossing_over_a_row_of_spans_fl_beats_pd_at_every_speed() {
    let dir = &common::fmus().dir;
    let page = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/docs/coupling.md")).unwrap();
    let start = page.find("<!-- crossing summary").expect("docs/coupling.md lacks the crossing table");
    for &v in crossing::SPEEDS {
        let mut gap = Vec::new();
        for law in crossing::Law::ALL {
            let t = crossing::simulate(v, law, dir).unwrap();
            let s = crossing::summarize(&t, v, law);
            let spans: Vec<f64> = t.col("beam.span");
            let mut seen: Vec<f64> = spans.clone();
            seen.dedup();
            assert_eq!(seen, vec![0.0, 1.0, 2.0, 3.0, 4.0], "{} at {v} m/s: spans {seen:?}", law.title());
            assert!(!s.touched && s.gap_error_before < 2e-6, "{} at {v} m/s: {s:?}", law.title());
            let row = page[start..]
                .lines()
                .map(|l| l.split('|').map(str::trim).collect::<Vec<_>>())
                .find(|c| c.len() > 4 && c[1] == law.title() && c[2].parse::<f64>().ok() == Some(v))
                .unwrap_or_else(|| panic!("docs/coupling.md has no crossing row {} at {v} m/s", law.title()));
            let documented: f64 = row[4].parse().unwrap();
            assert!(
                (s.max_gap_error * 1e6 - documented).abs() <= 0.01 * documented + 1.0,
                "{} at {v} m/s: docs say {documented} um, the run {:.1} um",
                law.title(),
                s.max_gap_error * 1e6
            );
            gap.push((law, s.max_gap_error));
        }
        let of = |l: crossing::Law| gap.iter().find(|g| g.0 == l).unwrap().1;
        assert!(
            of(crossing::Law::Elastic) < of(crossing::Law::Pd),
            "{v} m/s: FL (moving-load design) {:.0} um, PD {:.0} um",
            of(crossing::Law::Elastic) * 1e6,
            of(crossing::Law::Pd) * 1e6
        );
        assert!(
            of(crossing::Law::Elastic) < of(crossing::Law::FeedbackLinearization),
            "{v} m/s: elastic {:.0} um, rigid-track law {:.0} um",
            of(crossing::Law::Elastic) * 1e6,
            of(crossing::Law::FeedbackLinearization) * 1e6
        );
    }
}
