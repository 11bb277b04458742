//! Response figures of a recorded run: overshoot, settling, envelopes.
//!
//! Plain functions over time series (`t`, `y` of equal length, `t` increasing), so that the
//! CLI summaries and the tests share the definitions (the tests check them against
//! independent expectations: the paper's numbers and the criteria of the issue).

/// Overshoot of a step from `y0` to `y1` in the window `[t_a, t_b)`: how far `y` goes past
/// `y1` away from `y0`, as a fraction of the step `|y1 − y0|` (0 if it never passes `y1`).
pub fn overshoot(t: &[f64], y: &[f64], t_a: f64, t_b: f64, y0: f64, y1: f64) -> f64 {
    let dir = (y1 - y0).signum();
    let step = (y1 - y0).abs();
    let past = t.iter().zip(y).filter(|(tt, _)| **tt >= t_a && **tt < t_b).map(|(_, v)| dir * (v - y1)).fold(0.0, f64::max);
    past / step
}

/// Largest `|y − target|` over `[t_a, t_b)` (`NaN`-free input expected).
pub fn max_deviation(t: &[f64], y: &[f64], t_a: f64, t_b: f64, target: f64) -> f64 {
    t.iter().zip(y).filter(|(tt, _)| **tt >= t_a && **tt < t_b).map(|(_, v)| (v - target).abs()).fold(0.0, f64::max)
}

/// Largest `|y|` over `[t_a, t_b)`.
pub fn peak_abs(t: &[f64], y: &[f64], t_a: f64, t_b: f64) -> f64 {
    max_deviation(t, y, t_a, t_b, 0.0)
}

/// Mean of `y` over `[t_a, t_b)`.
pub fn mean(t: &[f64], y: &[f64], t_a: f64, t_b: f64) -> f64 {
    let (s, n) = t.iter().zip(y).filter(|(tt, _)| **tt >= t_a && **tt < t_b).fold((0.0, 0usize), |(s, n), (_, v)| (s + v, n + 1));
    s / n as f64
}

/// First time `t_s >= t_a` after which `|y − target| <= tol` holds up to `t_b`
/// (`None` if it never settles in the window).
pub fn settling_time(t: &[f64], y: &[f64], t_a: f64, t_b: f64, target: f64, tol: f64) -> Option<f64> {
    let mut settled: Option<f64> = None;
    for (tt, v) in t.iter().zip(y) {
        if *tt < t_a || *tt >= t_b {
            continue;
        }
        if (v - target).abs() > tol {
            settled = None;
        } else if settled.is_none() {
            settled = Some(*tt);
        }
    }
    settled
}

/// Envelope growth: peak `|y|` over the last `late` seconds before `t_end` divided by the
/// peak over the `early` seconds from `t_a` (the immediate response to a disturbance at
/// `t_a`). Below 1: the disturbance dies out; at or above 1 it grows or keeps a limit cycle.
pub fn envelope_growth(t: &[f64], y: &[f64], t_a: f64, early: f64, t_end: f64, late: f64) -> f64 {
    let e = peak_abs(t, y, t_a, t_a + early);
    let l = peak_abs(t, y, t_end - late, t_end + 1e-12);
    l / e
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn overshoot_and_settling_of_a_damped_step() {
        // y = 1 − e^{−t}(cos 5t + 0.2 sin 5t): ζ ≈ 0.196, overshoot e^{−π/5} = 53.4 %.
        let t: Vec<f64> = (0..20001).map(|k| k as f64 * 1e-3).collect();
        let y: Vec<f64> = t.iter().map(|t| 1.0 - (-t).exp() * ((5.0 * t).cos() + 0.2 * (5.0 * t).sin())).collect();
        let os = overshoot(&t, &y, 0.0, 20.0, 0.0, 1.0);
        assert!((os - (-std::f64::consts::PI / 5.0).exp()).abs() < 1e-4, "{os}");
        // e^{−t}·√1.04 < 0.02 from t = ln(√1.04/0.02) ≈ 3.93 s; the crossing is at or before it.
        let ts = settling_time(&t, &y, 0.0, 20.0, 1.0, 0.02).unwrap();
        assert!(ts > 3.0 && ts <= 3.94, "{ts}");
        assert_eq!(overshoot(&t, &y.iter().map(|v| v.min(1.0)).collect::<Vec<_>>(), 0.0, 20.0, 0.0, 1.0), 0.0);
        // Downward step: overshoot measured below the target.
        let yd: Vec<f64> = y.iter().map(|v| 5.0 - 2.0 * v).collect();
        assert!((overshoot(&t, &yd, 0.0, 20.0, 5.0, 3.0) - os).abs() < 1e-12);
    }

    #[test]
    fn envelope_growth_tells_growing_from_decaying() {
        let t: Vec<f64> = (0..4001).map(|k| k as f64 * 1e-3).collect();
        let grow: Vec<f64> = t.iter().map(|t| (0.5 * t).exp() * (60.0 * t).sin()).collect();
        let decay: Vec<f64> = t.iter().map(|t| (-0.5 * t).exp() * (60.0 * t).sin()).collect();
        assert!(envelope_growth(&t, &grow, 0.0, 0.5, 4.0, 0.5) > 4.0);
        assert!(envelope_growth(&t, &decay, 0.0, 0.5, 4.0, 0.5) < 0.25);
    }
}
