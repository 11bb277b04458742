//! Eigensystem realization (ERA, Juang & Pappa 1985): a linear state-space model from
//! Markov parameters, i.e. from finite-difference pulse responses of a black box.
//!
//! Given `Y_k = C A^(k−1) B` (p outputs × m inputs) for k = 1…K of a discrete system with
//! sample period `dt`, the block Hankel matrices `H0(i,j) = Y_(i+j+1)` and
//! `H1(i,j) = Y_(i+j+2)` factor as `H0 = O R`, `H1 = O A R`. With the SVD `H0 = U Σ Vᵀ`
//! truncated to order n: `A = Σ^(−1/2) Uᵀ H1 V Σ^(−1/2)`, `B` = the first m columns of
//! `Σ^(1/2) Vᵀ`, `C` = the first p rows of `U Σ^(1/2)`. The order is the number of singular
//! values above `rel_tol · σ1`. For noise-free data (a deterministic simulation) the
//! realization is exact up to the truncated modes.

use anyhow::Context;
use nalgebra::{Complex, DMatrix};

/// A discrete-time realization `x⁺ = A x + B u`, `y = C x` with sample period `dt`.
#[derive(Debug, Clone)]
pub struct Realization {
    pub a: DMatrix<f64>,
    pub b: DMatrix<f64>,
    pub c: DMatrix<f64>,
    pub dt: f64,
    /// All singular values of the Hankel matrix, largest first (to judge the order).
    pub singular_values: Vec<f64>,
}

/// ERA with `rows` × `cols` blocks; `markov[k]` is `Y_(k+1)`, so `markov.len()` must be at
/// least `rows + cols`. Returns an error if the data are too short or all zero.
pub fn era(markov: &[DMatrix<f64>], rows: usize, cols: usize, rel_tol: f64, dt: f64) -> anyhow::Result<Realization> {
    if markov.len() < rows + cols {
        anyhow::bail!("ERA needs {} Markov parameters for {rows} x {cols} blocks, got {}", rows + cols, markov.len());
    }
    let (p, m) = markov[0].shape();
    let mut h0 = DMatrix::zeros(rows * p, cols * m);
    let mut h1 = DMatrix::zeros(rows * p, cols * m);
    for i in 0..rows {
        for j in 0..cols {
            h0.view_mut((i * p, j * m), (p, m)).copy_from(&markov[i + j]);
            h1.view_mut((i * p, j * m), (p, m)).copy_from(&markov[i + j + 1]);
        }
    }
    let svd = h0.svd(true, true);
    let (u, vt) = (svd.u.context("ERA: SVD failed")?, svd.v_t.context("ERA: SVD failed")?);
    let mut idx: Vec<usize> = (0..svd.singular_values.len()).collect();
    idx.sort_by(|&a, &b| svd.singular_values[b].total_cmp(&svd.singular_values[a]));
    let sv: Vec<f64> = idx.iter().map(|&i| svd.singular_values[i]).collect();
    if !(sv[0] > 0.0) {
        anyhow::bail!("ERA: the pulse responses are all zero");
    }
    let n = sv.iter().filter(|s| **s > rel_tol * sv[0]).count();
    let un = DMatrix::from_fn(rows * p, n, |r, c| u[(r, idx[c])]);
    let vn = DMatrix::from_fn(cols * m, n, |r, c| vt[(idx[c], r)]);
    let s_half = DMatrix::from_fn(n, n, |r, c| if r == c { sv[r].sqrt() } else { 0.0 });
    let s_mhalf = DMatrix::from_fn(n, n, |r, c| if r == c { 1.0 / sv[r].sqrt() } else { 0.0 });
    let a = &s_mhalf * un.transpose() * &h1 * &vn * &s_mhalf;
    let rm = &s_half * vn.transpose();
    let b = rm.columns(0, m).into_owned();
    let om = &un * &s_half;
    let c = om.rows(0, p).into_owned();
    Ok(Realization { a, b, c, dt, singular_values: sv })
}

impl Realization {
    pub fn order(&self) -> usize {
        self.a.nrows()
    }

    /// Discrete eigenvalues z of A.
    pub fn z_poles(&self) -> Vec<Complex<f64>> {
        if self.order() == 0 {
            return Vec::new();
        }
        nalgebra::linalg::Schur::new(self.a.clone()).complex_eigenvalues().iter().copied().collect()
    }

    /// Continuous-time poles `s = ln(z) / dt` (principal branch), sorted by |s|.
    pub fn s_poles(&self) -> Vec<Complex<f64>> {
        let mut s: Vec<Complex<f64>> = self.z_poles().into_iter().map(|z| z.ln() / self.dt).collect();
        s.sort_by(|a, b| a.norm().total_cmp(&b.norm()).then(b.im.total_cmp(&a.im)));
        s
    }

    /// Transfer function from input `j` to output `i` at `z`: `C (zI − A)⁻¹ B`.
    pub fn transfer(&self, i: usize, j: usize, z: Complex<f64>) -> anyhow::Result<Complex<f64>> {
        let n = self.order();
        let m = DMatrix::from_fn(n, n, |r, c| {
            let d = if r == c { z } else { Complex::new(0.0, 0.0) };
            d - Complex::new(self.a[(r, c)], 0.0)
        });
        let bj = DMatrix::from_fn(n, 1, |r, _| Complex::new(self.b[(r, j)], 0.0));
        let x = m.lu().solve(&bj).context("transfer: zI - A is singular (a pole on the unit circle at this z)")?;
        Ok((0..n).map(|k| Complex::new(self.c[(i, k)], 0.0) * x[(k, 0)]).sum())
    }

    /// Frequency response at ω [rad/s] (z = e^(jωdt)).
    pub fn freq_response(&self, i: usize, j: usize, omega: f64) -> anyhow::Result<Complex<f64>> {
        self.transfer(i, j, Complex::new(0.0, omega * self.dt).exp())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A known 3rd-order continuous system, sampled exactly: the poles come back.
    #[test]
    fn recovers_the_poles_of_a_sampled_system() {
        // s = −2 ± 10i, −5; y = Σ residues e^{s t}: build A in modal real form.
        let dt = 0.01;
        let ac = DMatrix::from_row_slice(3, 3, &[-2.0, 10.0, 0.0, -10.0, -2.0, 0.0, 0.0, 0.0, -5.0]);
        // Exact discretisation by a fine power series of exp(A dt).
        let mut ad = DMatrix::identity(3, 3);
        let mut term = DMatrix::identity(3, 3);
        for k in 1..30 {
            term = &term * &ac * (dt / k as f64);
            ad += &term;
        }
        let b = DMatrix::from_row_slice(3, 1, &[1.0, 0.5, 2.0]);
        let c = DMatrix::from_row_slice(1, 3, &[1.0, -1.0, 0.3]);
        let mut x = b.clone();
        let mut y = Vec::new();
        for _ in 0..40 {
            y.push(&c * &x);
            x = &ad * x;
        }
        let r = era(&y, 15, 15, 1e-9, dt).unwrap();
        assert_eq!(r.order(), 3, "{:?}", r.singular_values);
        let s = r.s_poles();
        let expect = [Complex::new(-2.0, 10.0), Complex::new(-2.0, -10.0), Complex::new(-5.0, 0.0)];
        for e in expect {
            let d = s.iter().map(|p| (p - e).norm()).fold(f64::INFINITY, f64::min);
            assert!(d < 1e-8, "pole {e} not found in {s:?}");
        }
        // DC gain of the discrete model equals C (I − A)^−1 B computed directly.
        let g = r.transfer(0, 0, Complex::new(1.0, 0.0)).unwrap();
        let direct = (&c * (DMatrix::identity(3, 3) - &ad).try_inverse().unwrap() * &b)[(0, 0)];
        assert!((g.re - direct).abs() < 1e-9 * direct.abs() && g.im.abs() < 1e-9);
    }
}
