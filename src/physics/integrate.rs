//! Fixed-step classical Runge–Kutta (RK4) that lands exactly on the communication point.
//!
//! A communication step `h` is split into `n = ceil(h / h_max)` equal substeps of `h / n`
//! (so any step the master sends, 0.10000000000000003 included, ends exactly at `t + h`).
//! The local error is O((h/n)⁵), the global error O((h/n)⁴). The rig's fastest time scales
//! are the flux loop in closed loop (~0.8 ms) and the track (1/ω1 = 12 ms): at the plant's
//! default `h_max = 1e-4 s` the coil rise is within 1e-6 of the analytic solution and a
//! closed-loop gap within 2e-11 m of `h_max = 1e-6 s` (tests plant_physics, closed_loop).

/// Largest number of substeps a single communication step may take: bounds the time an
/// enormous step can hang the master (it is refused instead).
pub const MAX_SUBSTEPS: u64 = 20_000_000;

/// Number of equal substeps for a communication step `h` with at most `h_max` each.
#[inline]
pub fn substeps(h: f64, h_max: f64) -> Result<u64, String> {
    if h <= h_max {
        return Ok(1);
    }
    let n = (h / h_max).ceil();
    // Guard against 0.1/1e-5 = 10000.000000000002 → 10001 substeps.
    let n = if n > 1.0 && (h / (n - 1.0)) <= h_max * (1.0 + 1e-12) { n - 1.0 } else { n };
    if !(n.is_finite()) || n > MAX_SUBSTEPS as f64 {
        return Err(format!(
            "communication step {h} s needs {n:e} internal steps of at most {h_max} s (limit {MAX_SUBSTEPS}); use a shorter step"
        ));
    }
    Ok((n as u64).max(1))
}

/// One RK4 step of `x' = f(x)` over `dt` for a fixed-size state.
#[inline(always)]
pub fn rk4_step<const N: usize>(x: &mut [f64; N], dt: f64, mut f: impl FnMut(&[f64; N]) -> [f64; N]) {
    let k1 = f(x);
    let mut tmp = *x;
    for j in 0..N {
        tmp[j] = x[j] + 0.5 * dt * k1[j];
    }
    let k2 = f(&tmp);
    for j in 0..N {
        tmp[j] = x[j] + 0.5 * dt * k2[j];
    }
    let k3 = f(&tmp);
    for j in 0..N {
        tmp[j] = x[j] + dt * k3[j];
    }
    let k4 = f(&tmp);
    for j in 0..N {
        x[j] += dt / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j]);
    }
}

/// One RK4 step of the non-autonomous `x' = f(x, v(t))` over `dt`, with an input `v` known at
/// the stage times: `v = [v(t0), v(t0 + dt/2), v(t0 + dt)]` (classical RK4's nodes 0, 1/2,
/// 1/2, 1). With `v` constant it is [`rk4_step`]. The plant's amplifier lag drives the coil
/// with its exact response through it ([`super::amplifier::stage_voltages`]).
#[inline(always)]
pub fn rk4_step_forced<const N: usize>(x: &mut [f64; N], dt: f64, v: [f64; 3], mut f: impl FnMut(&[f64; N], f64) -> [f64; N]) {
    let k1 = f(x, v[0]);
    let mut tmp = *x;
    for j in 0..N {
        tmp[j] = x[j] + 0.5 * dt * k1[j];
    }
    let k2 = f(&tmp, v[1]);
    for j in 0..N {
        tmp[j] = x[j] + 0.5 * dt * k2[j];
    }
    let k3 = f(&tmp, v[1]);
    for j in 0..N {
        tmp[j] = x[j] + dt * k3[j];
    }
    let k4 = f(&tmp, v[2]);
    for j in 0..N {
        x[j] += dt / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn substeps_land_on_the_point() {
        assert_eq!(substeps(1e-4, 1e-5).unwrap(), 10);
        assert_eq!(substeps(0.10000000000000003, 1e-5).unwrap(), 10000);
        assert_eq!(substeps(1.5e-5, 1e-5).unwrap(), 2);
        assert!(substeps(1e300, 1e-5).is_err());
    }
    #[test]
    fn rk4_evaluates_the_right_hand_side_four_times_per_substep() {
        // The benchmark's RHS count per communication step is 4 × substeps(h, h_max).
        let mut calls = 0;
        let mut x = [1.0, 2.0];
        let n = substeps(1e-4, 1e-5).unwrap();
        for _ in 0..n {
            rk4_step(&mut x, 1e-5, |x| {
                calls += 1;
                [x[1], -x[0]]
            });
        }
        assert_eq!(calls, 4 * n);
    }

    /// Fourth order in dt for `x' = −x + sin t` (input at the stage times), the same as
    /// [`rk4_step`] with a constant input.
    #[test]
    fn rk4_forced_is_fourth_order_and_reduces_to_rk4() {
        let exact = |t: f64| 1.5 * (-t).exp() + 0.5 * (t.sin() - t.cos());
        let err = |n: usize| {
            let (dt, mut x) = (1.0 / n as f64, [1.0]);
            for k in 0..n {
                let t = k as f64 * dt;
                rk4_step_forced(&mut x, dt, [t.sin(), (t + dt / 2.0).sin(), (t + dt).sin()], |x, v| [-x[0] + v]);
            }
            (x[0] - exact(1.0)).abs()
        };
        let ratio = err(20) / err(40);
        assert!((ratio - 16.0).abs() < 1.0, "error ratio {ratio} for dt halved (fourth order: 16)");
        let (mut a, mut b) = ([1.0, 0.3], [1.0, 0.3]);
        rk4_step(&mut a, 0.1, |x| [x[1] + 2.0, -x[0]]);
        rk4_step_forced(&mut b, 0.1, [2.0; 3], |x, v| [x[1] + v, -x[0]]);
        assert_eq!(a, b);
    }

    #[test]
    fn rk4_exponential_decay() {
        let mut x = [1.0];
        for _ in 0..100 {
            rk4_step(&mut x, 0.01, |x| [-x[0]]);
        }
        assert!((x[0] - (-1.0f64).exp()).abs() < 1e-10);
    }
}
