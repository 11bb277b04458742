//! Track-state estimation, seed 000 section 4.3, made robust to accelerometer bias.
//!
//! The paper integrates the accelerometer: `x4 = ∫ a_m dt − δ'` (eq 55), `x3 = ∫ x4 dt`
//! (eq 56). Any accelerometer bias `b` makes that drift as `b t²/2`. This observer keeps the
//! same kinematics but closes it on the gap measurement and estimates the bias as a state:
//!
//! `x = [z_m, v_m, w, w', b]`, `z_m' = v_m`, `v_m' = a_m − b` (eq 54), `w'' = F̂/M − ω1² w
//! − 2 ζ ω1 w'` (eq 14 driven by the force estimated from the measured flux and gap),
//! `b' = 0`, measurement `δ = z_m − w`.
//!
//! At high frequency the estimate is the paper's integration (the gap and the accelerometer
//! fix `w = z_m − δ`); at low frequency the track model fixes the static deflection, and the
//! bias state absorbs a constant accelerometer offset without drift. All five poles are placed
//! at `−ω_obs` (Ackermann). On a rigid track, or when the track states are measured, the
//! observer reduces to `[z_m, v_m, b]` with `z_m` measured.

use nalgebra::{Matrix5, Vector5};
use serde::{Deserialize, Serialize};

pub const Z_M: usize = 0;
pub const V_M: usize = 1;
pub const W: usize = 2;
pub const W_DOT: usize = 3;
pub const BIAS: usize = 4;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Observer {
    a: [[f64; 5]; 5],
    /// Input gains: column 0 the measured acceleration, column 1 the force estimate.
    bu: [[f64; 2]; 5],
    c: [f64; 5],
    l: [f64; 5],
    pub x: [f64; 5],
}

impl Observer {
    /// `[z_m, v_m, b]` with `z_m` measured (rigid track, or track states measured).
    pub fn magnet(omega_obs: f64) -> Observer {
        let p = omega_obs;
        let mut a = [[0.0; 5]; 5];
        a[Z_M][V_M] = 1.0;
        a[V_M][BIAS] = -1.0;
        let mut bu = [[0.0; 2]; 5];
        bu[V_M][0] = 1.0;
        let mut c = [0.0; 5];
        c[Z_M] = 1.0;
        // det(sI − (A − L C)) = s³ + l_z s² + l_v s − l_b = (s + p)³.
        let mut l = [0.0; 5];
        l[Z_M] = 3.0 * p;
        l[V_M] = 3.0 * p * p;
        l[BIAS] = -p * p * p;
        Observer { a, bu, c, l, x: [0.0; 5] }
    }

    /// The five-state observer of an elastic one-mode track with modal mass `m_modal`,
    /// frequency `omega` and damping ratio `zeta`. Measurement: the gap.
    pub fn magnet_and_track(omega_obs: f64, m_modal: f64, omega: f64, zeta: f64) -> Result<Observer, String> {
        let mut a = [[0.0; 5]; 5];
        a[Z_M][V_M] = 1.0;
        a[V_M][BIAS] = -1.0;
        a[W][W_DOT] = 1.0;
        a[W_DOT][W] = -omega * omega;
        a[W_DOT][W_DOT] = -2.0 * zeta * omega;
        let mut bu = [[0.0; 2]; 5];
        bu[V_M][0] = 1.0;
        bu[W_DOT][1] = 1.0 / m_modal;
        let mut c = [0.0; 5];
        c[Z_M] = 1.0;
        c[W] = -1.0;
        let l = ackermann(&a, &c, omega_obs)?;
        Ok(Observer { a, bu, c, l, x: [0.0; 5] })
    }

    /// Observer gains (for tests and reports).
    pub fn gains(&self) -> [f64; 5] {
        self.l
    }

    /// The error-dynamics matrix A − L C.
    pub fn error_matrix(&self) -> Matrix5<f64> {
        Matrix5::from_fn(|i, j| self.a[i][j] - self.l[i] * self.c[j])
    }

    /// One forward-Euler update over `dt` with measurement `y` and inputs `[a_m, F̂]`:
    /// `x += dt (A x + B u + L (y − C x))`, written out on the entries both constructors can
    /// make non-zero (the kinematics of the module doc), in the order of the dense product
    /// (which the tests keep as the reference), so the result is the same to the bit.
    #[inline]
    pub fn update(&mut self, y: f64, inputs: [f64; 2], dt: f64) {
        let (x, a, bu, l) = (self.x, &self.a, &self.bu, &self.l);
        let e = y - (self.c[Z_M] * x[Z_M] + self.c[W] * x[W]);
        let d = [
            l[Z_M] * e + a[Z_M][V_M] * x[V_M],
            bu[V_M][0] * inputs[0] + l[V_M] * e + a[V_M][BIAS] * x[BIAS],
            l[W] * e + a[W][W_DOT] * x[W_DOT],
            bu[W_DOT][1] * inputs[1] + l[W_DOT] * e + a[W_DOT][W] * x[W] + a[W_DOT][W_DOT] * x[W_DOT],
            l[BIAS] * e,
        ];
        for i in 0..5 {
            self.x[i] = x[i] + dt * d[i];
        }
    }
}

/// Observer gain by Ackermann's formula, all poles at `−p`: `L = φ(A) O⁻¹ e_n`,
/// `φ(s) = (s + p)⁵`, `O = [C; C A; …; C A⁴]`.
fn ackermann(a: &[[f64; 5]; 5], c: &[f64; 5], p: f64) -> Result<[f64; 5], String> {
    let am = Matrix5::from_fn(|i, j| a[i][j]);
    let cv = nalgebra::RowVector5::from_iterator(c.iter().copied());
    let mut o = Matrix5::zeros();
    let mut row = cv;
    for k in 0..5 {
        o.set_row(k, &row);
        row *= am;
    }
    let oinv = o.try_inverse().ok_or("observer: the track model is not observable from the gap (is omega1 > 0?)")?;
    let shifted = am + Matrix5::identity() * p;
    let phi = shifted * shifted * shifted * shifted * shifted;
    let mut e = Vector5::zeros();
    e[4] = 1.0;
    let l = phi * oinv * e;
    Ok([l[0], l[1], l[2], l[3], l[4]])
}

#[cfg(test)]
mod tests {
    use super::*;

    fn max_real_eig(m: Matrix5<f64>) -> f64 {
        m.complex_eigenvalues().iter().map(|z| z.re).fold(f64::MIN, f64::max)
    }

    #[test]
    fn poles_are_placed() {
        let o = Observer::magnet_and_track(300.0, 2.66, (20000.0f64 / 2.66).sqrt(), 0.02).unwrap();
        // Characteristic polynomial of A − LC must be (s + 300)^5: check via trace and det.
        let m = o.error_matrix();
        assert!((m.trace() + 1500.0).abs() < 1e-6 * 1500.0, "trace {}", m.trace());
        assert!((m.determinant() + 300f64.powi(5)).abs() < 1e-6 * 300f64.powi(5), "det {}", m.determinant());
        assert!(max_real_eig(m) < 0.0);
    }

    /// The dense update `x += dt (A x + B u + L (y − C x))` over all 25 + 10 + 5 entries.
    fn update_dense(o: &mut Observer, y: f64, inputs: [f64; 2], dt: f64) {
        let x = o.x;
        let e = y - (0..5).map(|j| o.c[j] * x[j]).sum::<f64>();
        for i in 0..5 {
            let mut d = o.bu[i][0] * inputs[0] + o.bu[i][1] * inputs[1] + o.l[i] * e;
            for j in 0..5 {
                d += o.a[i][j] * x[j];
            }
            o.x[i] = x[i] + dt * d;
        }
    }

    #[test]
    fn structured_update_equals_the_dense_product() {
        let mut seed = 11u64;
        let mut r = || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        for mut o in [Observer::magnet(120.0), Observer::magnet_and_track(100.0, 2.66, 86.7, 0.02).unwrap()] {
            // No other entries are non-zero (the structured update reads only these).
            for i in 0..5 {
                for j in 0..5 {
                    let used = matches!((i, j), (Z_M, V_M) | (V_M, BIAS) | (W, W_DOT) | (W_DOT, W) | (W_DOT, W_DOT));
                    assert!(used || o.a[i][j] == 0.0, "A[{i}][{j}]");
                }
                assert!((i == V_M || o.bu[i][0] == 0.0) && (i == W_DOT || o.bu[i][1] == 0.0));
                assert!(i == Z_M || i == W || o.c[i] == 0.0);
            }
            for _ in 0..1000 {
                o.x = [r() * 1e-2, r(), r() * 1e-3, r() * 0.1, r()];
                let (y, u) = (r() * 1e-2, [r() * 10.0, 50.0 + r() * 10.0]);
                let mut dense = o.clone();
                update_dense(&mut dense, y, u, 1e-4);
                o.update(y, u, 1e-4);
                assert_eq!(o.x, dense.x);
            }
        }
    }

    #[test]
    fn constant_bias_is_estimated_without_drift() {
        // Magnet at rest on a rigid support: z_m = 5 mm, true acceleration 0, sensor bias 0.05.
        let mut o = Observer::magnet(300.0);
        o.x[Z_M] = 0.005;
        for _ in 0..200_000 {
            o.update(0.005, [0.05, 0.0], 1e-4);
        }
        assert!((o.x[BIAS] - 0.05).abs() < 1e-9);
        assert!((o.x[Z_M] - 0.005).abs() < 1e-12);
    }
}
