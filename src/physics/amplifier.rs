//! The power amplifier between the controller's voltage command `u` (what the rig logs) and
//! the coil (effect `amplifier_lag`, parameter `amp_tau`; off by default).
//!
//! A first-order lag: `τ_a u_c' = u − u_c` [V], `u_c` the voltage at the coil terminals,
//! which then drives eq (3) `N S B' = u_c − R i`. The command is held over a communication
//! step (as every input of the plant), so over a time `s` inside it the lag has the exact
//! solution `u_c(t0 + s) = u + (u_c(t0) − u) e^(−s/τ_a)`. The plant advances the amplifier by
//! this solution and hands the flux equation the voltages it gives at the RK4 stage times
//! (`t0`, `t0 + Δt/2`, `t0 + Δt`) of each substep ([`super::integrate::rk4_step_forced`]):
//! the amplifier itself is exact and stable for every `τ_a ≥ 0`, and the coil's response is
//! resolved for `τ_a ≥ Δt` (a faster lag needs `h_max ≤ τ_a`; docs/conventions.md).

/// The decay factor of the lag over a time `s` [s]: `e^(−s/τ_a)` [-] (`τ_a > 0`).
#[inline]
pub fn decay(s: f64, tau_a: f64) -> f64 {
    (-s / tau_a).exp()
}

/// Exact response of `τ_a u_c' = u − u_c` with `u` held: `u_c(t0 + s) = u + (u_c(t0) − u) d`
/// [V] from the decay factor `d = e^(−s/τ_a)` of [`decay`].
#[inline]
pub fn lag_response(u_c0: f64, u: f64, d: f64) -> f64 {
    u + (u_c0 - u) * d
}

/// The coil voltage [V] at the RK4 stage times `t0`, `t0 + Δt/2`, `t0 + Δt` of a substep from
/// `u_c(t0)`, the held command `u` and the half-substep decay factor `d = e^(−Δt/(2 τ_a))`:
/// `[u_c0, u + (u_c0 − u) d, u + (u_c0 − u) d²]` (the last is `u_c` at the end of the substep).
#[inline]
pub fn stage_voltages(u_c0: f64, u: f64, d_half: f64) -> [f64; 3] {
    [u_c0, lag_response(u_c0, u, d_half), lag_response(u_c0, u, d_half * d_half)]
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The stage voltages are the exact solution `u + (u_c0 − u) e^(−s/τ)` at s = 0, Δt/2, Δt,
    /// and chaining substeps is the same exponential over the whole time.
    #[test]
    fn stage_voltages_are_the_exact_first_order_response() {
        let (tau, dt, u, u0) = (2e-3, 1e-4, 12.0, -3.0);
        let v = stage_voltages(u0, u, decay(dt / 2.0, tau));
        let exact = |s: f64| u + (u0 - u) * (-s / tau).exp();
        for (k, s) in [0.0, dt / 2.0, dt].into_iter().enumerate() {
            assert!((v[k] - exact(s)).abs() < 1e-14 * u.abs(), "stage {k}: {} vs {}", v[k], exact(s));
        }
        let mut uc = u0;
        for _ in 0..1000 {
            uc = stage_voltages(uc, u, decay(dt / 2.0, tau))[2];
        }
        assert!((uc - exact(1000.0 * dt)).abs() < 1e-12 * u.abs());
        // A lag much faster than the substep is at the command at once (no overshoot).
        assert_eq!(stage_voltages(u0, u, decay(dt / 2.0, 1e-9))[1..], [u, u]);
    }
}
