//! Force-model least squares of seed 000 section 3 (eq 16–24), on static levitation data.
//!
//! Data: rows of gap δ [m], flux density B [T] and force F [N] (in the paper's experiment
//! the magnet levitates statically, so F = m1 g on every row). Each model is fitted in the
//! paper's linear form `Y = Φ θ` (eq 17, 18, 23) with nalgebra's SVD least squares:
//! - eq (16) `F = k B²/δ²`: `Y_i = F_i δ_i²/B_i²`, `Φ_i = 1`;
//! - eq (19) `F = k B²/δ`: `Y_i = F_i δ_i/B_i²`, `Φ_i = 1` (eq 20);
//! - eq (21) `F = k1 B²/(δ + k2)`: `Y_i = B_i²/F_i`, `Φ_i = [δ_i, 1]`, `θ = [1/k1, k2/k1]`
//!   (eq 22–24).
//!
//! Each fitted model is scored by its largest relative force error over the data,
//! `max_i |F̂(B_i, δ_i) − F_i| / F_i` (the paper's 58.76 %, 9.67 %, 1.59 %), and ranked.
//! Eq (2) `F = S B²/μ0` has no fitted parameter and is reported for reference.

use anyhow::Context;
use maglev_fmu::physics::force::{fitted_from_theta, ForceLaw};
use nalgebra::{DMatrix, DVector};
use std::path::Path;

/// Static levitation data.
#[derive(Debug, Clone, Default)]
pub struct StaticData {
    pub gap: Vec<f64>,
    pub b: Vec<f64>,
    pub force: Vec<f64>,
}

impl StaticData {
    pub fn len(&self) -> usize {
        self.gap.len()
    }
    pub fn is_empty(&self) -> bool {
        self.gap.is_empty()
    }
}

/// Read a CSV file with a header naming the columns `gap` [m], `B` [T] and `F` [N]
/// (any order, other columns ignored; `#` starts a comment line, blank lines are skipped).
/// Without an `F` column, `weight` [N] (e.g. m1 g) is the force of every row.
/// Every error names the file, the line and (for a bad value) the column.
pub fn read_csv(path: &Path, weight: Option<f64>) -> anyhow::Result<StaticData> {
    let text = std::fs::read_to_string(path).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    parse_csv(&text, &path.display().to_string(), weight)
}

/// [`read_csv`] on text; `name` is used in error messages.
pub fn parse_csv(text: &str, name: &str, weight: Option<f64>) -> anyhow::Result<StaticData> {
    let mut lines = text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty() && !l.trim_start().starts_with('#'));
    let (hline, header) = lines
        .next()
        .with_context(|| format!("{name}: empty file: expected a header line naming the columns gap, B and F (or give --mass)"))?;
    let cols: Vec<String> = header.split(',').map(|c| c.trim().to_string()).collect();
    let find = |want: &[&str]| cols.iter().position(|c| want.iter().any(|w| c.eq_ignore_ascii_case(w)));
    let ig = find(&["gap", "delta"])
        .with_context(|| format!("{name}:{}: missing column 'gap' [m] (header has: {})", hline + 1, cols.join(", ")))?;
    let ib =
        find(&["B", "flux"]).with_context(|| format!("{name}:{}: missing column 'B' [T] (header has: {})", hline + 1, cols.join(", ")))?;
    let iff = find(&["F", "force"]);
    if iff.is_none() && weight.is_none() {
        anyhow::bail!(
            "{name}:{}: missing column 'F' [N] (header has: {}); for levitation data with F = m1 g give the mass (--mass)",
            hline + 1,
            cols.join(", ")
        );
    }
    if let Some(w) = weight {
        if !(w.is_finite() && w > 0.0) {
            anyhow::bail!("{name}: the weight m1 g = {w} N must be finite and > 0");
        }
    }
    let mut d = StaticData::default();
    for (ln, line) in lines {
        let fields: Vec<&str> = line.split(',').map(str::trim).collect();
        if fields.len() != cols.len() {
            anyhow::bail!("{name}:{}: row has {} fields, the header has {} ({})", ln + 1, fields.len(), cols.len(), cols.join(", "));
        }
        let num = |i: usize| -> anyhow::Result<f64> {
            let s = fields[i];
            let v: f64 = s.parse().map_err(|_| anyhow::anyhow!("{name}:{}:{} ({}): '{s}' is not a number", ln + 1, i + 1, cols[i]))?;
            if !v.is_finite() {
                anyhow::bail!("{name}:{}:{} ({}): '{s}' is not a finite number", ln + 1, i + 1, cols[i]);
            }
            Ok(v)
        };
        let (g, b) = (num(ig)?, num(ib)?);
        let f = match iff {
            Some(i) => num(i)?,
            None => weight.unwrap(),
        };
        if g <= 0.0 {
            anyhow::bail!("{name}:{}:{} ({}): gap {g} m must be > 0", ln + 1, ig + 1, cols[ig]);
        }
        if b == 0.0 {
            anyhow::bail!("{name}:{}:{} ({}): flux density 0 T carries no force", ln + 1, ib + 1, cols[ib]);
        }
        if f <= 0.0 {
            let col = iff.map(|i| format!(":{} ({})", i + 1, cols[i])).unwrap_or_default();
            anyhow::bail!("{name}:{}{col}: force {f} N must be > 0", ln + 1);
        }
        d.gap.push(g);
        d.b.push(b);
        d.force.push(f);
    }
    if d.len() < 2 {
        anyhow::bail!("{name}: {} data row(s); the fits need at least 2", d.len());
    }
    Ok(d)
}

/// One fitted (or reference) model.
#[derive(Debug, Clone)]
pub struct Fit {
    /// "eq (16)", "eq (19)", "eq (21)" or "eq (2)".
    pub equation: &'static str,
    pub law: ForceLaw,
    /// θ of the linear form (eq 18 / 24); empty for eq (2).
    pub theta: Vec<f64>,
    pub fitted: bool,
    /// max_i |F̂_i − F_i| / F_i.
    pub max_rel_error: f64,
    pub rms_rel_error: f64,
    /// Where the largest error occurs [m].
    pub gap_of_max: f64,
}

impl Fit {
    pub fn parameters(&self) -> String {
        match self.law {
            ForceLaw::Empirical { s } => format!("S/mu0 with S = {s} m^2 (not fitted)"),
            ForceLaw::GapSquared { k } => format!("k = {k:.6} N m^2/T^2"),
            ForceLaw::GapInverse { k } => format!("k = {k:.6} N m/T^2"),
            ForceLaw::Fitted { k1, k2 } => {
                format!("k1 = {k1:.6} N m/T^2, k2 = {k2:.8} m (theta = [{:.7}, {:.7e}])", self.theta[0], self.theta[1])
            }
        }
    }
}

/// Linear least squares `min |Φ θ − Y|` by SVD.
fn lstsq(phi: &DMatrix<f64>, y: &DVector<f64>) -> anyhow::Result<DVector<f64>> {
    phi.clone().svd(true, true).solve(y, 1e-14).map_err(|e| anyhow::anyhow!("least squares: {e}"))
}

fn score(equation: &'static str, law: ForceLaw, theta: Vec<f64>, fitted: bool, d: &StaticData) -> Fit {
    let mut max = 0.0;
    let mut at = d.gap[0];
    let mut ss = 0.0;
    for i in 0..d.len() {
        let e = (law.force(d.b[i], d.gap[i]) - d.force[i]).abs() / d.force[i];
        ss += e * e;
        if e > max {
            max = e;
            at = d.gap[i];
        }
    }
    Fit { equation, law, theta, fitted, max_rel_error: max, rms_rel_error: (ss / d.len() as f64).sqrt(), gap_of_max: at }
}

/// Eq (18) for a one-parameter model `F = k B² φ(δ)`: `k = mean(F / (B² φ(δ)))`.
fn fit_one(d: &StaticData, phi_of_gap: impl Fn(f64) -> f64) -> anyhow::Result<f64> {
    let n = d.len();
    let phi = DMatrix::from_element(n, 1, 1.0);
    let y = DVector::from_fn(n, |i, _| d.force[i] / (d.b[i] * d.b[i] * phi_of_gap(d.gap[i])));
    Ok(lstsq(&phi, &y)?[0])
}

/// Fit eq (16), (19), (21), score them and eq (2) with pole area `s_pole`; fitted models
/// ranked best first (smallest maximum relative force error), eq (2) last.
pub fn fit_all(d: &StaticData, s_pole: f64) -> anyhow::Result<Vec<Fit>> {
    let k16 = fit_one(d, |g| 1.0 / (g * g))?;
    let k19 = fit_one(d, |g| 1.0 / g)?;
    let n = d.len();
    let phi = DMatrix::from_fn(n, 2, |i, j| if j == 0 { d.gap[i] } else { 1.0 });
    let y = DVector::from_fn(n, |i, _| d.b[i] * d.b[i] / d.force[i]);
    let th = lstsq(&phi, &y)?;
    if !(th[0] > 0.0) {
        anyhow::bail!("eq (21): theta = [{}, {}] gives k1 = 1/theta0 <= 0: the data do not follow B^2/F = (gap + k2)/k1", th[0], th[1]);
    }
    let (k1, k2) = fitted_from_theta(th[0], th[1]);
    let mut fits = vec![
        score("eq (16)", ForceLaw::GapSquared { k: k16 }, vec![k16], true, d),
        score("eq (19)", ForceLaw::GapInverse { k: k19 }, vec![k19], true, d),
        score("eq (21)", ForceLaw::Fitted { k1, k2 }, vec![th[0], th[1]], true, d),
    ];
    fits.sort_by(|a, b| a.max_rel_error.total_cmp(&b.max_rel_error));
    fits.push(score("eq (2)", ForceLaw::Empirical { s: s_pole }, vec![], false, d));
    Ok(fits)
}

/// Plot the data against every model: force vs gap (the models' force at the measured B,
/// seed 000 Fig. 4, 6, 8) and flux vs gap (the flux each model needs for the measured force,
/// Fig. 5, 7, 9).
pub fn plot(d: &StaticData, fits: &[Fit], path: &Path) -> Result<(), crate::plot::PlotError> {
    use crate::plot::{stacked, Panel, Series, COLORS};
    let mut order: Vec<usize> = (0..d.len()).collect();
    order.sort_by(|&a, &b| d.gap[a].total_cmp(&d.gap[b]));
    let gap: Vec<f64> = order.iter().map(|&i| d.gap[i] * 1e3).collect();
    let f: Vec<f64> = order.iter().map(|&i| d.force[i]).collect();
    let b: Vec<f64> = order.iter().map(|&i| d.b[i]).collect();
    // Model curves through the mean (B, F) of each distinct gap (rounded to 1 um), so that
    // repeated noisy readings at one gap give one point of each curve.
    let mut groups: Vec<(f64, f64, f64, usize)> = Vec::new();
    for &i in &order {
        match groups.last_mut() {
            Some(g) if ((g.0 / g.3 as f64) - d.gap[i]).abs() < 1e-6 => {
                g.0 += d.gap[i];
                g.1 += d.b[i];
                g.2 += d.force[i];
                g.3 += 1;
            }
            _ => groups.push((d.gap[i], d.b[i], d.force[i], 1)),
        }
    }
    let gm: Vec<(f64, f64, f64)> = groups.iter().map(|g| (g.0 / g.3 as f64, g.1 / g.3 as f64, g.2 / g.3 as f64)).collect();
    let ggap: Vec<f64> = gm.iter().map(|g| g.0 * 1e3).collect();
    let fm: Vec<Vec<f64>> = fits.iter().map(|m| gm.iter().map(|g| m.law.force(g.1, g.0)).collect()).collect();
    let bm: Vec<Vec<f64>> = fits.iter().map(|m| gm.iter().map(|g| m.law.flux_for_force(g.2, g.0)).collect()).collect();
    let mut fs = vec![Series { label: "data".into(), x: &gap, y: &f, color: COLORS[0], dashed: false, points: true }];
    let mut bs = vec![Series { label: "data".into(), x: &gap, y: &b, color: COLORS[0], dashed: false, points: true }];
    for (k, m) in fits.iter().enumerate() {
        let label = format!("{} (max err {:.2} %)", m.equation, 100.0 * m.max_rel_error);
        fs.push(Series { label: label.clone(), x: &ggap, y: &fm[k], color: COLORS[k + 1], dashed: !m.fitted, points: false });
        bs.push(Series { label, x: &ggap, y: &bm[k], color: COLORS[k + 1], dashed: !m.fitted, points: false });
    }
    let panels = vec![Panel { ylabel: "force [N]".into(), series: fs }, Panel { ylabel: "flux density [T]".into(), series: bs }];
    stacked(path, "Force models against static data (seed 000 Fig. 4-9)", "gap [mm]", &panels)
}

/// A small deterministic normal generator (xorshift64* + Box–Muller) for synthetic noise.
pub struct Noise {
    s: u64,
    spare: Option<f64>,
}

impl Noise {
    pub fn new(seed: u64) -> Noise {
        Noise { s: seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1, spare: None }
    }
    fn uniform(&mut self) -> f64 {
        self.s ^= self.s >> 12;
        self.s ^= self.s << 25;
        self.s ^= self.s >> 27;
        let x = self.s.wrapping_mul(0x2545_F491_4F6C_DD1D);
        ((x >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }
    /// Standard normal sample.
    pub fn normal(&mut self) -> f64 {
        if let Some(z) = self.spare.take() {
            return z;
        }
        let (u1, u2) = (self.uniform(), self.uniform());
        let r = (-2.0 * u1.ln()).sqrt();
        let t = 2.0 * std::f64::consts::PI * u2;
        self.spare = Some(r * t.sin());
        r * t.cos()
    }
}

/// Static levitation data from the plant FMU: for each gap the magnet is clamped
/// (`fix_magnet`) on a rigid track, started with the flux that carries `m1 g` by the plant's
/// force law (`force_model`), and held there with the coil voltage `u = R i`; `samples`
/// readings of (gap, B, F_em) are taken 1 ms apart, each with independent Gaussian relative
/// noise `noise` on B and F (sensor noise). Returns the data and the CSV text.
pub fn static_data_from_plant(
    plant_fmu: &Path,
    gaps: &[f64],
    samples: usize,
    noise: f64,
    force_model: i32,
    seed: u64,
) -> anyhow::Result<StaticData> {
    use crate::master::System;
    anyhow::ensure!(samples >= 1, "static data: {samples} readings per gap; at least 1 is needed");
    anyhow::ensure!(noise.is_finite() && noise >= 0.0, "static data: relative noise {noise} must be finite and at least 0");
    let mut rng = Noise::new(seed);
    let mut d = StaticData::default();
    for &g in gaps {
        let mut sys = System::new();
        sys.add("plant", plant_fmu)?;
        for (k, v) in
            [("track_model", 0.0), ("fix_magnet", 1.0), ("start_in_equilibrium", 1.0), ("gap0", g), ("force_model", force_model as f64)]
        {
            sys.set_parameter(&format!("plant.{k}"), v)?;
        }
        let (vu, vi, vr, vg, vb, vf) = (
            sys.var("plant", "u")?,
            sys.var("plant", "i")?,
            sys.var("plant", "R")?,
            sys.var("plant", "gap")?,
            sys.var("plant", "B")?,
            sys.var("plant", "F_em")?,
        );
        sys.initialize(0.0, 1.0, &mut |_, _| Ok(()))?;
        let u = sys.get(&vr)? * sys.get(&vi)?;
        let rec = [vg, vb, vf];
        let uu = vu.clone();
        let t = sys.advance((samples * 10) as u64, 1e-4, &rec, &mut |_, s| s.set_real(&uu, u))?;
        for k in 1..=samples {
            let row = t.row(k * 10);
            d.gap.push(row[1]);
            d.b.push(row[2] * (1.0 + noise * rng.normal()));
            d.force.push(row[3] * (1.0 + noise * rng.normal()));
        }
    }
    Ok(d)
}

/// CSV text of static data (header `gap,B,F`).
pub fn to_csv(d: &StaticData) -> String {
    let mut s = String::from("# static levitation data: gap [m], flux density B [T], force F [N]\ngap,B,F\n");
    for i in 0..d.len() {
        s.push_str(&format!("{:e},{:e},{:e}\n", d.gap[i], d.b[i], d.force[i]));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn exact(k1: f64, k2: f64) -> StaticData {
        let w = 7.4 * maglev_fmu::physics::G;
        let gap: Vec<f64> = (0..=50).map(|k| 3e-3 + k as f64 * 1e-4).collect();
        let b = gap.iter().map(|g| (w * (g + k2) / k1).sqrt()).collect();
        StaticData { force: vec![w; gap.len()], gap, b }
    }

    #[test]
    fn exact_eq21_data_give_the_papers_theta_and_k1_k2() {
        // theta = [0.0501126, 6.803929e-5] (eq 24) <=> k1 = 19.955073, k2 = 0.00135773.
        let (k1, k2) = fitted_from_theta(0.0501126, 6.803929e-5);
        // (the paper rounds theta to 6-7 digits: agreement to 1e-6 relative)
        assert!((k1 / 19.955073 - 1.0).abs() < 1e-6 && (k2 / 0.00135773 - 1.0).abs() < 1e-5, "{k1} {k2}");
        let fits = fit_all(&exact(k1, k2), 0.0019).unwrap();
        assert_eq!(fits[0].equation, "eq (21)");
        assert!((fits[0].theta[0] - 0.0501126).abs() < 1e-10, "{:?}", fits[0].theta);
        assert!((fits[0].theta[1] - 6.803929e-5).abs() < 1e-12, "{:?}", fits[0].theta);
        assert!(fits[0].max_rel_error < 1e-9);
        assert!(fits[1].max_rel_error > 0.05, "eq (19) cannot fit eq (21) data over 3-8 mm");
    }

    #[test]
    fn bad_csv_errors_name_file_line_and_column() {
        let e = parse_csv("", "d.csv", None).unwrap_err().to_string();
        assert!(e.starts_with("d.csv: empty file"), "{e}");
        let e = parse_csv("gap,F\n0.005,72\n", "d.csv", None).unwrap_err().to_string();
        assert!(e.starts_with("d.csv:1: missing column 'B'"), "{e}");
        let e = parse_csv("gap,B\n0.005,0.15\n", "d.csv", None).unwrap_err().to_string();
        assert!(e.starts_with("d.csv:1: missing column 'F'"), "{e}");
        let e = parse_csv("gap,B,F\n0.005,0.15,72\n0.006,nan,72\n", "d.csv", None).unwrap_err().to_string();
        assert!(e.starts_with("d.csv:3:2 (B): 'nan' is not a finite number"), "{e}");
        let e = parse_csv("# c\ngap,B,F\n0.005,0.15,72\n0.006,0.16\n", "d.csv", None).unwrap_err().to_string();
        assert!(e.starts_with("d.csv:4: row has 2 fields, the header has 3"), "{e}");
        let e = parse_csv("gap,B,F\n0.005,x,72\n0.006,0.16,72\n", "d.csv", None).unwrap_err().to_string();
        assert!(e.starts_with("d.csv:2:2 (B): 'x' is not a number"), "{e}");
        let e = parse_csv("gap,B,F\n-0.005,0.15,72\n0.006,0.16,72\n", "d.csv", None).unwrap_err().to_string();
        assert!(e.starts_with("d.csv:2:1 (gap): gap -0.005 m must be > 0"), "{e}");
        // With the weight given, no F column is needed.
        let d = parse_csv("gap,B\n0.005,0.15\n0.006,0.16\n", "d.csv", Some(72.6)).unwrap();
        assert_eq!(d.force, vec![72.6, 72.6]);
    }

    #[test]
    fn noise_is_standard_normal() {
        let mut n = Noise::new(7);
        let x: Vec<f64> = (0..200_000).map(|_| n.normal()).collect();
        let m = x.iter().sum::<f64>() / x.len() as f64;
        let v = x.iter().map(|a| (a - m) * (a - m)).sum::<f64>() / x.len() as f64;
        assert!(m.abs() < 0.01 && (v - 1.0).abs() < 0.01, "mean {m} var {v}");
    }
}
