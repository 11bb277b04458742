//! Flux loop, seed 000 eq (48)–(52) with erratum 2.
//!
//! `u = a_u1 B̂ − a_u2 B` (eq 49) with `a_u1 = 2 R δ/(μ0 N) + a_u`, `a_u2 = a_u` (eq 51)
//! gives `B' = (2 R δ/(μ0 N) + a_u)(B̂ − B)/(S N)`: the loop's bandwidth is
//! `(2 R δ/(μ0 N) + a_u)/(S N)` (about 340 rad/s with a_u = 500 on the rig).

use crate::physics::MU0;

/// Eq (49) with (51): coil voltage [V] for desired flux `b_des` and measured flux `b` [T].
#[inline]
pub fn voltage(b_des: f64, b: f64, gap: f64, r_ohm: f64, n_turns: f64, a_u: f64) -> f64 {
    (2.0 * r_ohm * gap / (MU0 * n_turns) + a_u) * b_des - a_u * b
}

/// `2 R/(μ0 N)` [V/(T m)] of eq (51), for [`voltage_with`].
pub fn resistive_gain(r_ohm: f64, n_turns: f64) -> f64 {
    2.0 * r_ohm / (MU0 * n_turns)
}

/// [`voltage`] with `2 R/(μ0 N)` computed once ([`resistive_gain`]): no division per sample.
#[inline]
pub fn voltage_with(b_des: f64, b: f64, gap: f64, resistive_gain: f64, a_u: f64) -> f64 {
    (resistive_gain * gap + a_u) * b_des - a_u * b
}

/// Closed flux-loop bandwidth [rad/s] (erratum 2 of eq 52).
pub fn bandwidth(gap: f64, r_ohm: f64, n_turns: f64, s_m2: f64, a_u: f64) -> f64 {
    (2.0 * r_ohm * gap / (MU0 * n_turns) + a_u) / (s_m2 * n_turns)
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn voltage_with_the_gain_once_is_eq_49() {
        for (gap, bd, b, a_u) in [(0.005, 0.152, 0.15, 500.0), (0.008, 0.3, 0.0, 2000.0), (0.003, 0.0, 0.2, 0.0)] {
            let a = voltage(bd, b, gap, 3.3, 830.0, a_u);
            let c = voltage_with(bd, b, gap, resistive_gain(3.3, 830.0), a_u);
            assert!((a - c).abs() <= 1e-13 * a.abs().max(1.0), "{a} vs {c}");
        }
    }

    #[test]
    fn bandwidth_matches_the_notes() {
        // model-notes: a_u = 0 gives about 20 rad/s, a_u = 500 about 340 rad/s.
        let b0 = bandwidth(0.005, 3.3, 830.0, 0.0019, 0.0);
        let b500 = bandwidth(0.005, 3.3, 830.0, 0.0019, 500.0);
        assert!((b0 - 20.0).abs() < 1.0, "{b0}");
        assert!((b500 - 337.0).abs() < 5.0, "{b500}");
    }
}
