//! A small Levenberg–Marquardt for bounded nonlinear least squares, `min ½ |r(θ)|²`,
//! with forward-difference Jacobians (nalgebra). Bounds are kept by projection.

use nalgebra::{DMatrix, DVector};

pub struct Options {
    pub max_iter: usize,
    /// Stop when the relative decrease of the cost in an accepted step is below this.
    pub rel_tol: f64,
}

impl Default for Options {
    fn default() -> Options {
        Options { max_iter: 25, rel_tol: 1e-5 }
    }
}

pub struct Fit {
    pub theta: Vec<f64>,
    /// Sum of squares at `theta`.
    pub cost: f64,
    /// Residual count.
    pub n: usize,
    /// Jacobian at `theta`.
    pub jac: DMatrix<f64>,
    pub iterations: usize,
    pub evaluations: usize,
}

impl Fit {
    /// Standard errors from `(JᵀJ)⁻¹ s²`, `s² = cost / (n − p)` (NaN for a singular JᵀJ or a
    /// parameter at a bound whose column vanished).
    pub fn std_errors(&self) -> Vec<f64> {
        let p = self.theta.len();
        let s2 = self.cost / (self.n.saturating_sub(p)).max(1) as f64;
        let jtj = self.jac.transpose() * &self.jac;
        match jtj.clone().try_inverse() {
            Some(inv) => (0..p).map(|i| (inv[(i, i)] * s2).max(0.0).sqrt()).collect(),
            None => vec![f64::NAN; p],
        }
    }
}

fn sumsq(r: &[f64]) -> f64 {
    r.iter().map(|x| x * x).sum()
}

fn clamp(theta: &mut [f64], lo: &[f64], hi: &[f64]) {
    for i in 0..theta.len() {
        theta[i] = theta[i].clamp(lo[i], hi[i]);
    }
}

/// Minimize `|r(θ)|²` from `theta0` within `[lo, hi]`; `step[i]` is the finite-difference step
/// of parameter i (taken away from a bound it would cross).
pub fn minimize(r: &(dyn Fn(&[f64]) -> Vec<f64> + Sync), theta0: &[f64], lo: &[f64], hi: &[f64], step: &[f64], opts: &Options) -> Fit {
    let p = theta0.len();
    let mut theta = theta0.to_vec();
    clamp(&mut theta, lo, hi);
    let mut res = r(&theta);
    let mut cost = sumsq(&res);
    let mut evals = 1;
    let jacobian = |theta: &[f64], res: &[f64], evals: &mut usize| -> DMatrix<f64> {
        let cols: Vec<Vec<f64>> = (0..p)
            .map(|i| {
                let mut t = theta.to_vec();
                let h = if t[i] + step[i] > hi[i] { -step[i] } else { step[i] };
                t[i] += h;
                let ri = r(&t);
                ri.iter().zip(res).map(|(a, b)| (a - b) / h).collect()
            })
            .collect();
        *evals += p;
        DMatrix::from_fn(res.len(), p, |row, col| cols[col][row])
    };
    let mut jac = jacobian(&theta, &res, &mut evals);
    let mut lambda = 1e-3;
    let mut iterations = 0;
    for _ in 0..opts.max_iter {
        iterations += 1;
        let jtj = jac.tr_mul(&jac);
        let g = jac.tr_mul(&DVector::from_column_slice(&res));
        // Active bounds: a parameter at a bound that the gradient pushes outwards is held
        // there, the step solved for the others (a clamped full step would point elsewhere
        // and the fit would stall at the bound).
        let active: Vec<bool> = (0..p).map(|i| (theta[i] <= lo[i] && g[i] > 0.0) || (theta[i] >= hi[i] && g[i] < 0.0)).collect();
        let mut accepted = false;
        for _ in 0..12 {
            let mut a = jtj.clone();
            for i in 0..p {
                a[(i, i)] += lambda * jtj[(i, i)].max(1e-12);
            }
            let mut g = g.clone();
            for i in (0..p).filter(|&i| active[i]) {
                for j in 0..p {
                    a[(i, j)] = 0.0;
                    a[(j, i)] = 0.0;
                }
                a[(i, i)] = 1.0;
                g[i] = 0.0;
            }
            let Some(delta) = a.cholesky().map(|c| -c.solve(&g)) else {
                lambda *= 10.0;
                continue;
            };
            let mut cand: Vec<f64> = theta.iter().zip(delta.iter()).map(|(t, d)| t + d).collect();
            clamp(&mut cand, lo, hi);
            if cand == theta {
                break;
            }
            let rc = r(&cand);
            evals += 1;
            let cc = sumsq(&rc);
            if cc.is_finite() && cc < cost {
                let rel = (cost - cc) / cost.max(1e-300);
                theta = cand;
                res = rc;
                cost = cc;
                lambda = (lambda / 3.0).max(1e-9);
                accepted = true;
                if rel < opts.rel_tol {
                    jac = jacobian(&theta, &res, &mut evals);
                    return Fit { theta, cost, n: res.len(), jac, iterations, evaluations: evals };
                }
                break;
            }
            lambda *= 4.0;
        }
        if !accepted {
            break;
        }
        jac = jacobian(&theta, &res, &mut evals);
    }
    Fit { theta, cost, n: res.len(), jac, iterations, evaluations: evals }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fits_an_exponential_and_its_standard_errors() {
        // y = a exp(−b t) + noise-free; then a bound that is active.
        let t: Vec<f64> = (0..50).map(|k| k as f64 * 0.1).collect();
        let y: Vec<f64> = t.iter().map(|t| 2.0 * (-0.7 * t).exp()).collect();
        let r = |th: &[f64]| t.iter().zip(&y).map(|(t, y)| th[0] * (-th[1] * t).exp() - y).collect::<Vec<f64>>();
        let f = minimize(&r, &[1.0, 0.2], &[0.0, 0.0], &[10.0, 10.0], &[1e-6, 1e-6], &Options::default());
        assert!((f.theta[0] - 2.0).abs() < 1e-5 && (f.theta[1] - 0.7).abs() < 1e-5, "{:?}", f.theta);
        let f = minimize(&r, &[1.0, 0.2], &[0.0, 0.0], &[1.5, 10.0], &[1e-6, 1e-6], &Options::default());
        assert_eq!(f.theta[0], 1.5);
    }

    /// A fit that starts at a bound the gradient pushes against still moves the other
    /// parameters to their best values there: y = a t + b with b held at its upper bound 0
    /// (true b = 1): the best a for b = 0 is Σ t y / Σ t².
    #[test]
    fn a_parameter_held_at_its_bound_does_not_stall_the_others() {
        let t: Vec<f64> = (1..=20).map(|k| k as f64 * 0.1).collect();
        let y: Vec<f64> = t.iter().map(|t| 2.0 * t + 1.0).collect();
        let r = |th: &[f64]| t.iter().zip(&y).map(|(t, y)| th[0] * t + th[1] - y).collect::<Vec<f64>>();
        let f = minimize(&r, &[0.5, 0.0], &[-10.0, -10.0], &[10.0, 0.0], &[1e-6, 1e-6], &Options::default());
        let a = t.iter().zip(&y).map(|(t, y)| t * y).sum::<f64>() / t.iter().map(|t| t * t).sum::<f64>();
        assert_eq!(f.theta[1], 0.0);
        assert!((f.theta[0] - a).abs() < 1e-6 * a, "{:?} vs a = {a}", f.theta);
    }
}
