//! Stacked time-series plots (PNG) with plotters.

use plotters::prelude::*;
use std::path::{Path, PathBuf};

/// What can go wrong drawing a plot.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    #[error(transparent)]
    Font(#[from] FontError),
    #[error("{}: {error}", dir.display())]
    Dir { dir: PathBuf, error: std::io::Error },
    /// plotters refused to draw (`detail`: its error, as plotters shows it).
    #[error("plot {}: {detail}", path.display())]
    Draw { path: PathBuf, detail: String },
}

impl PlotError {
    /// A plotters error on the plot `path`.
    pub fn draw(path: &Path, error: &dyn std::fmt::Debug) -> PlotError {
        PlotError::Draw { path: path.to_path_buf(), detail: format!("{error:?}") }
    }
}

/// No font for the plots' text (found once per process, so the error is kept and cloned).
#[derive(Debug, Clone, thiserror::Error)]
pub enum FontError {
    #[error("{0}: not a usable TrueType font")]
    Unusable(&'static str),
    #[error("no TrueType font found for plots (looked in {}); install fonts-dejavu-core", FONT_PATHS.join(", "))]
    Missing,
}

/// One line in a panel.
pub struct Series<'a> {
    pub label: String,
    pub x: &'a [f64],
    pub y: &'a [f64],
    pub color: RGBColor,
    pub dashed: bool,
    /// Draw markers at the points instead of a line.
    pub points: bool,
}

/// One panel (sub-plot) of stacked plots.
pub struct Panel<'a> {
    pub ylabel: String,
    pub series: Vec<Series<'a>>,
}

pub const COLORS: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(23, 190, 207),
];

const FONT_PATHS: &[&str] = &[
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
    "/usr/share/fonts/truetype/liberation/LiberationSans-Regular.ttf",
];

/// Register a system TrueType font for plot text (once per process).
pub fn ensure_font() -> Result<(), FontError> {
    static FONT: std::sync::OnceLock<Result<(), FontError>> = std::sync::OnceLock::new();
    FONT.get_or_init(|| {
        for p in FONT_PATHS {
            if let Ok(bytes) = std::fs::read(p) {
                let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
                return plotters::style::register_font("sans-serif", FontStyle::Normal, bytes).map_err(|_| FontError::Unusable(p));
            }
        }
        Err(FontError::Missing)
    })
    .clone()
}

/// Tick text: plain decimals in a readable range, scientific otherwise. A tick within 1e-9
/// of the axis `span` [same unit] of zero is zero (the mesh's own rounding, e.g. -5.55e-17).
fn tick(v: f64, span: f64) -> String {
    let v = if v.abs() <= 1e-9 * span.abs() { 0.0 } else { v };
    let a = v.abs();
    if a == 0.0 || (1e-2..1e4).contains(&a) {
        let s = format!("{v:.4}");
        let s = s.trim_end_matches('0').trim_end_matches('.').to_string();
        if s == "-0" {
            "0".into()
        } else {
            s
        }
    } else {
        format!("{v:.2e}")
    }
}

fn range(vals: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in vals.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let pad = ((hi - lo) * 0.05).max(hi.abs().max(lo.abs()) * 1e-6).max(1e-12);
    (lo - pad, hi + pad)
}

/// The points `(x, y)` of a series in runs of finite values (a non-finite value ends a run: a
/// line drawn through it would go to the edge of the plot), each run thinned to every
/// `step`-th point and its last.
fn finite_runs(x: &[f64], y: &[f64], step: usize) -> Vec<Vec<(f64, f64)>> {
    let mut runs = Vec::new();
    let mut run: Vec<(f64, f64)> = Vec::new();
    let mut flush = |run: &mut Vec<(f64, f64)>| {
        if !run.is_empty() {
            let last = run[run.len() - 1];
            let mut thin: Vec<(f64, f64)> = run.iter().copied().step_by(step.max(1)).collect();
            if thin.last() != Some(&last) {
                thin.push(last);
            }
            runs.push(thin);
            run.clear();
        }
    };
    for (&a, &b) in x.iter().zip(y) {
        if a.is_finite() && b.is_finite() {
            run.push((a, b));
        } else {
            flush(&mut run);
        }
    }
    flush(&mut run);
    runs
}

/// Draw panels stacked vertically sharing the x axis; `xlabel` below the last.
pub fn stacked(path: &Path, title: &str, xlabel: &str, panels: &[Panel]) -> Result<(), PlotError> {
    ensure_font()?;
    if let Some(d) = path.parent() {
        std::fs::create_dir_all(d).map_err(|error| PlotError::Dir { dir: d.to_path_buf(), error })?;
    }
    let h = 60 + 260 * panels.len() as u32;
    let root = BitMapBackend::new(path, (1000, h)).into_drawing_area();
    let e = |x: &dyn std::fmt::Debug| PlotError::draw(path, x);
    root.fill(&WHITE).map_err(|x| e(&x))?;
    let root = root.titled(title, ("sans-serif", 22)).map_err(|x| e(&x))?;
    let areas = root.split_evenly((panels.len(), 1));
    for (area, panel) in areas.iter().zip(panels) {
        let (x0, x1) = range(panel.series.iter().flat_map(|s| s.x.iter().copied()));
        let (y0, y1) = range(panel.series.iter().flat_map(|s| s.y.iter().copied()));
        let mut chart = ChartBuilder::on(area)
            .margin(8)
            .x_label_area_size(35)
            .y_label_area_size(80)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(|x| e(&x))?;
        chart
            .configure_mesh()
            .x_desc(xlabel)
            .y_desc(panel.ylabel.as_str())
            .y_label_formatter(&|v| tick(*v, y1 - y0))
            .label_style(("sans-serif", 13))
            .draw()
            .map_err(|x| e(&x))?;
        for s in &panel.series {
            // Thin the line to at most ~4000 points per series for speed.
            let step = (s.x.len() / 4000).max(1);
            let color = s.color;
            let style = ShapeStyle::from(&color).stroke_width(2);
            // One line per finite run: a gap (samples not predicted) is left open.
            let runs = finite_runs(s.x, s.y, step);
            let anno = if s.points {
                chart.draw_series(runs.into_iter().flatten().map(|p| Circle::new(p, 2, color.filled()))).map_err(|x| e(&x))?
            } else if s.dashed {
                chart.draw_series(runs.into_iter().flat_map(|run| DashedLineSeries::new(run, 8, 5, style))).map_err(|x| e(&x))?
            } else {
                chart.draw_series(runs.into_iter().flat_map(|run| LineSeries::new(run, style))).map_err(|x| e(&x))?
            };
            anno.label(s.label.clone()).legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2)));
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .label_font(("sans-serif", 13))
            .draw()
            .map_err(|x| e(&x))?;
    }
    root.present().map_err(|x| e(&x))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::{finite_runs, tick};

    /// A gap of non-finite values splits a series (no line is drawn through it), and thinning
    /// keeps each run's ends.
    #[test]
    fn a_gap_splits_the_line() {
        let x: Vec<f64> = (0..10).map(f64::from).collect();
        let y = [0.0, 1.0, 2.0, f64::NAN, f64::NAN, 5.0, 6.0, 7.0, 8.0, f64::INFINITY];
        let runs = finite_runs(&x, &y, 1);
        assert_eq!(runs, vec![vec![(0.0, 0.0), (1.0, 1.0), (2.0, 2.0)], vec![(5.0, 5.0), (6.0, 6.0), (7.0, 7.0), (8.0, 8.0)]]);
        let thin = finite_runs(&x, &y, 3);
        assert_eq!(thin, vec![vec![(0.0, 0.0), (2.0, 2.0)], vec![(5.0, 5.0), (8.0, 8.0)]]);
        assert!(finite_runs(&x, &[f64::NAN; 10], 1).is_empty());
    }

    #[test]
    fn tick_text() {
        // The mesh's rounding of zero on a ±0.25 axis reads 0; a small value on a small axis does not.
        assert_eq!(tick(-5.55e-17, 0.5), "0");
        assert_eq!(tick(3e-12, 1e-11), "3.00e-12");
        assert_eq!(tick(0.25, 0.5), "0.25");
        assert_eq!(tick(-0.0, 1.0), "0");
        assert_eq!(tick(12345.0, 1e5), "1.23e4");
    }
}
