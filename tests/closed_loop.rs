//! Plant + controller in the built-in master: lift from rest at 8 mm to 5 mm and hold.
mod common;

use maglev_cli::scenarios;

fn check_lift(name: &str) {
    let f = common::fmus();
    let s = scenarios::find(name).unwrap();
    let t = scenarios::simulate(s, &f.plant, &f.controller, &[]).unwrap();
    let (time, gap) = (t.col("time"), t.col("plant.gap"));
    assert!((gap[0] - 0.008).abs() < 1e-12, "starts at 8 mm");
    let worst = time.iter().zip(&gap).filter(|(tt, _)| **tt >= 1.0).map(|(_, g)| (g - 0.005).abs()).fold(0.0, f64::max);
    assert!(worst < 10e-6, "{name}: |gap - 5 mm| up to {:.2} um after 1 s", worst * 1e6);
    assert!(gap.iter().all(|g| g.is_finite() && *g > 0.0));
}

#[test]
fn lift_on_rigid_track_holds_5mm_within_10um() {
    check_lift("lift-rigid");
}

#[test]
fn lift_on_spring_rig_holds_5mm_within_10um() {
    check_lift("lift-elastic");
}

/// The plant's default internal step (`h_max = 1e-4 s`, one RK4 substep per 1e-4 s
/// communication step) against a 100× finer reference (`h_max = 1e-6 s`): the gap traces of
/// the lift from the skids (a contact release), the square wave and the weight drop agree to
/// within 0.1 nm (measured 2e-11 m), five orders below the 10 µm the figures are read at. RK4's error is
/// O(h⁴ λ⁴) with the rig's fastest closed-loop time scale 1/λ ≈ 0.8 ms (the flux loop).
#[test]
fn default_internal_step_is_within_0_1nm_of_a_100x_finer_one() {
    let f = common::fmus();
    for name in ["lift-elastic", "square-wave", "weight-drop"] {
        let s = scenarios::find(name).unwrap();
        let coarse = scenarios::simulate(s, &f.plant, &f.controller, &[]).unwrap();
        let fine = scenarios::simulate(s, &f.plant, &f.controller, &[("plant.h_max".to_string(), 1e-6)]).unwrap();
        let (a, b) = (coarse.col("plant.gap"), fine.col("plant.gap"));
        assert_eq!(a.len(), b.len());
        let span = b.iter().cloned().fold(f64::MIN, f64::max) - b.iter().cloned().fold(f64::MAX, f64::min);
        let worst = a.iter().zip(&b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max);
        eprintln!("{name}: max |gap(h_max 1e-4) - gap(h_max 1e-6)| = {worst:.3e} m over a {:.2} mm trace", span * 1e3);
        assert!(worst < 1e-10, "{name}: the default internal step is {worst:e} m off the fine reference");
        assert!(span > 1e-4, "{name}: the trace should move (span {span} m)");
    }
}
