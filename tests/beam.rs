//! GuidewayBeam.fmu and the plant's external-track mode, through the built-in master.
//!
//! - the girder's free vibration has the frequencies of eq (10), its static deflection that of
//!   beam theory, and bad parameters are refused;
//! - equivalence: the plant with the one-mode girder as its external track gives the gap of
//!   the plant with its internal one-mode track within 1 µm (lift and weight drop, 1e-4 s);
//! - the coupling error converges at first order with the load held over a step and at second
//!   order with it extrapolated (Jacobi) or interpolated (Gauss–Seidel), and the coupling-error
//!   table of docs/coupling.md holds the values this code computes;
//! - the crossing runs at every speed with both controllers and gives the table of
//!   docs/coupling.md.
mod common;

use maglev_cli::coupled::{self, coupling_error, Girder, SystemSpec};
use maglev_cli::master::{Ordering, System};
use maglev_cli::{crossing, scenarios};
use maglev_fmu::physics::track::beam_mode_frequency;
use std::f64::consts::PI;

fn beam_system(params: &[(&str, f64)]) -> Result<System, maglev_cli::master::MasterError> {
    let mut sys = System::new();
    sys.add("beam", &common::fmus().beam)?;
    for (k, v) in params {
        sys.set_parameter(&format!("beam.{k}"), *v)?;
    }
    Ok(sys)
}

/// |Hann-windowed DTFT| of `y` at frequency `f` [Hz].
fn dtft(t: &[f64], y: &[f64], f: f64) -> f64 {
    let n = y.len() as f64;
    let (mut re, mut im) = (0.0, 0.0);
    for (k, (tt, yy)) in t.iter().zip(y).enumerate() {
        let w = 0.5 - 0.5 * (2.0 * PI * k as f64 / (n - 1.0)).cos();
        let ph = 2.0 * PI * f * tt;
        re += w * yy * ph.cos();
        im -= w * yy * ph.sin();
    }
    (re * re + im * im).sqrt()
}

/// The spectral peak in [lo, hi] Hz: a scan, then golden-section refinement.
fn peak(t: &[f64], y: &[f64], lo: f64, hi: f64) -> f64 {
    let n = 200;
    let best = (0..=n).map(|k| lo + (hi - lo) * k as f64 / n as f64).max_by(|a, b| dtft(t, y, *a).total_cmp(&dtft(t, y, *b))).unwrap();
    let step = (hi - lo) / n as f64;
    let (mut a, mut b) = (best - step, best + step);
    let g = 0.5 * (5f64.sqrt() - 1.0);
    for _ in 0..60 {
        let (c, d) = (b - g * (b - a), a + g * (b - a));
        if dtft(t, y, c) > dtft(t, y, d) {
            b = d;
        } else {
            a = c;
        }
    }
    0.5 * (a + b)
}

#[test]
fn girder_free_vibration_has_the_eq10_frequencies() {
    // The 2 m crossing girder, undamped, three modes, an impulse at x0 = 0.2 L.
    let g = crossing::girder(1.0);
    let (h, impulse) = (1e-4, 0.05);
    let params = [
        ("EI", g.ei),
        ("rhoA", g.rho_a),
        ("L", g.span),
        ("n_modes", 3.0),
        ("zeta", 0.0),
        ("x0", 0.2 * g.span),
        ("start_in_equilibrium", 0.0),
    ];
    let mut sys = beam_system(&params).unwrap();
    let f = sys.var("beam", "F").unwrap();
    let t = sys.simulate(0.0, 2.0, h, &["beam.z_load"], &mut |tt, s| s.set_real(&f, if tt < 0.5 * h { impulse / h } else { 0.0 })).unwrap();
    let (time, z) = (t.col("time"), t.col("beam.z_load"));
    assert!(z.iter().all(|v| v.is_finite()) && z.iter().any(|v| v.abs() > 1e-6));
    for i in 1..=3u32 {
        let exact = beam_mode_frequency(i, g.span, g.ei, g.rho_a) / (2.0 * PI);
        let measured = peak(&time, &z, 0.95 * exact, 1.05 * exact);
        assert!((measured / exact - 1.0).abs() < 5e-4, "mode {i}: {measured:.5} Hz in the response, eq (10) {exact:.5} Hz");
    }
}

#[test]
fn static_deflection_is_beam_theory() {
    // 50 modes, 100 N at x = 0.3 L: w(x) = F a² b² / (3 EI L), midspan by Maxwell–Betti.
    let g = Girder::rig(50);
    let (f, x) = (100.0, 0.3);
    let mut sys = beam_system(&[("n_modes", 50.0), ("x0", x)]).unwrap();
    let fv = sys.var("beam", "F").unwrap();
    let t = sys.simulate(0.0, 0.01, 1e-3, &["beam.z_load", "beam.z_mid", "beam.v_load"], &mut |_, s| s.set_real(&fv, f)).unwrap();
    let (a, b) = (x, g.span - x);
    let exact = f * a * a * b * b / (3.0 * g.ei * g.span);
    let mid = f * a * (3.0 * g.span * g.span - 4.0 * a * a) / (48.0 * g.ei);
    for (z, zm, v) in t.col("beam.z_load").iter().zip(t.col("beam.z_mid")).zip(t.col("beam.v_load")).map(|((a, b), c)| (*a, b, c)) {
        assert!((z / exact - 1.0).abs() < 1e-5, "z_load = {z}, beam theory {exact}");
        assert!((zm / mid - 1.0).abs() < 1e-5, "z_mid = {zm}, beam theory {mid}");
        assert!(v.abs() < 1e-12, "held in equilibrium, v_load = {v}");
    }
}

#[test]
fn bad_girder_parameters_are_refused_with_the_name() {
    for (k, v) in [("n_modes", 0.0), ("n_modes", 51.0), ("zeta", 0.99), ("F_hold", 3.0), ("L", -1.0), ("EI", 0.0)] {
        let mut sys = System::new();
        sys.add("beam", &common::fmus().beam).unwrap();
        let e = sys.set_parameter(&format!("beam.{k}"), v).expect_err(&format!("{k} = {v} accepted")).to_string();
        assert!(e.contains(k), "{k} = {v}: error does not name it: {e}");
    }
    let e = beam_system(&[("V", f64::NAN)]).err().expect("V = NaN accepted").to_string();
    assert!(e.contains("V"), "{e}");
}

#[test]
fn system_spec_reproduces_the_scenario_bit_for_bit() {
    let f = common::fmus();
    let s = scenarios::find("weight-drop").unwrap();
    let a = scenarios::simulate(s, &f.plant, &f.controller, &[]).unwrap();
    let b = SystemSpec::from_scenario(s).simulate(&f.dir, Ordering::Jacobi, scenarios::RECORD, s.stimulus).unwrap();
    assert_eq!(a, b);
}

/// The equivalence of item 3: one girder mode = the internal one-mode track.
fn equivalence(name: &str, g: &Girder, ordering: Ordering) -> f64 {
    let s = scenarios::find(name).unwrap();
    coupling_error(s, g, 1e-4, ordering, &common::fmus().dir).unwrap()
}

#[test]
fn one_mode_girder_is_the_internal_track_within_1um_jacobi() {
    // The rig as a girder, load at L/4 (phi1 = 1/√2, modal mass m2), load extrapolated.
    let g = Girder::rig(1);
    assert_eq!(g.f_hold, 1);
    for name in ["lift-elastic", "weight-drop"] {
        let e = equivalence(name, &g, Ordering::Jacobi);
        assert!(e < 1e-6, "{name}: gap differs by {:.3} um", e * 1e6);
    }
}

#[test]
fn one_mode_girder_is_the_internal_track_within_1um_gauss_seidel_and_at_midspan() {
    let mut g = Girder::rig(1);
    g.f_hold = 2;
    for name in ["lift-elastic", "weight-drop"] {
        let e = equivalence(name, &g, Ordering::GaussSeidel);
        assert!(e < 1e-6, "{name}, Gauss-Seidel: gap differs by {:.3} um", e * 1e6);
    }
    // Another girder and position: the 2 m girder at midspan (phi1 = 1, modal mass m2/2).
    let mut g = crossing::girder(1.0);
    g.n_modes = 1;
    g.speed = 0.0;
    g.x0 = 0.5 * g.span;
    let e = equivalence("weight-drop", &g, Ordering::Jacobi);
    assert!(e < 1e-6, "2 m girder at midspan: gap differs by {:.3} um", e * 1e6);
}

/// The page with the coupling-error and crossing tables.
fn coupling_page() -> String {
    std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/docs/coupling.md")).unwrap()
}

/// Read a value of the coupling-error table of docs/coupling.md: block `scenario`, row `h`,
/// column `col`.
fn documented_cell(page: &str, scenario: &str, h: &str, col: usize) -> f64 {
    let start = page.find("<!-- BEGIN coupling-error").expect("docs/coupling.md lacks the coupling-error table");
    let end = page[start..].find("<!-- END coupling-error -->").unwrap() + start;
    let table = &page[start..end];
    let block = &table[table.find(&format!("{scenario}:")).unwrap_or_else(|| panic!("no block {scenario}"))..];
    let row = block.lines().find(|l| l.starts_with(&format!("| {h} |"))).unwrap_or_else(|| panic!("no row {h} in {scenario}"));
    let cells: Vec<&str> = row.split('|').map(str::trim).filter(|c| !c.is_empty()).collect();
    cells[col + 1].trim_end_matches(['*', '†', ' ']).parse().unwrap_or_else(|e| panic!("{row}: {e}"))
}

#[test]
fn coupling_error_orders_and_the_documented_table() {
    let dir = &common::fmus().dir;
    let page = coupling_page();
    let rows = coupled::coupling_table(dir, &[5e-5, 1e-4]).unwrap();
    for (j, name) in coupled::TABLE_SCENARIOS.iter().enumerate() {
        for (c, &(ordering, hold)) in coupled::TABLE_CONFIGS.iter().enumerate() {
            let (e1, e2) = (rows[0].cells[j][c].error, rows[1].cells[j][c].error);
            let ratio = e2 / e1;
            let what = format!("{name}, {} F_hold = {hold}", ordering.name());
            // h doubled: the error doubles when the load is held (first order), and grows
            // about four times when it is extrapolated or interpolated (second order).
            if hold == 0 {
                assert!((1.6..2.5).contains(&ratio), "{what}: error ratio {ratio:.2} for h doubled (first order expected)");
            } else {
                // At least second order (the weight drop's interpolated coupling converges
                // faster still: ratio about 7 with the smooth controller of seed 000).
                assert!(ratio >= 3.2, "{what}: error ratio {ratio:.2} for h doubled (at least second order expected)");
                assert!(
                    e2 < 0.1 * rows[1].cells[j][if ordering.name() == "Jacobi" { 0 } else { 2 }].error,
                    "{what}: not far below the held load's error"
                );
            }
            for (row, h) in [(&rows[0], "5e-5"), (&rows[1], "1e-4")] {
                let cell = row.cells[j][c];
                assert!(!cell.reference_hit && !cell.external_hit, "{what}, h = {h}: a stop was hit");
                let documented = documented_cell(&page, name, h, c);
                let computed = cell.error * 1e6;
                // 1 % of the documented value, and 1 nm absolute: below that the difference is
                // floating-point rounding of two nearly equal trajectories.
                assert!(
                    (computed - documented).abs() < 0.01 * documented + 1e-3,
                    "{what}, h = {h}: docs/coupling.md says {documented} um, computed {computed:.4} um (regenerate: maglev coupling)"
                );
            }
        }
    }
    // The equivalence requirement at 1e-4 s: below 1 µm with the second-order couplings.
    for j in 0..coupled::TABLE_SCENARIOS.len() {
        assert!(rows[1].cells[j][1].error < 1e-6 && rows[1].cells[j][3].error < 1e-6);
    }
}

/// The crossing table of docs/coupling.md: (largest |gap − 5 mm| [µm], largest midspan deflection [mm])
/// of the row for `law` at `v`.
fn documented_crossing_row(page: &str, law: crossing::Law, v: f64) -> (f64, f64) {
    let start = page.find("<!-- crossing summary").expect("docs/coupling.md lacks the crossing table");
    let title = match law {
        crossing::Law::FeedbackLinearization => "FL (rigid-track law)",
        crossing::Law::Elastic => "FL (moving-load design)",
        crossing::Law::Pd => "PD",
    };
    let row = page[start..]
        .lines()
        .skip(3)
        .take_while(|l| l.starts_with('|'))
        .map(|l| l.split('|').map(str::trim).collect::<Vec<_>>())
        .find(|c| c[1] == title && c[2].parse::<f64>().ok() == Some(v))
        .unwrap_or_else(|| panic!("docs/coupling.md crossing table has no row {title} at {v} m/s"));
    let mid = row[5].split_whitespace().next().unwrap();
    (row[4].parse().unwrap(), mid.parse().unwrap())
}

#[test]
fn crossing_runs_at_every_speed_with_both_controllers() {
    let dir = &common::fmus().dir;
    let page = coupling_page();
    for law in [crossing::Law::FeedbackLinearization, crossing::Law::Pd] {
        for &v in crossing::SPEEDS {
            let t = crossing::simulate(v, law, dir).unwrap();
            let s = crossing::summarize(&t, v, law);
            // The documented table is this run (regenerate it with `maglev simulate crossing`).
            let (gap_um, mid_mm) = documented_crossing_row(&page, law, v);
            assert!(
                (s.max_gap_error * 1e6 - gap_um).abs() <= 0.01 * gap_um + 1.0,
                "{} at {v} m/s: docs/coupling.md says {gap_um} um, the run {:.1} um",
                law.title(),
                s.max_gap_error * 1e6
            );
            assert!(
                (s.max_mid * 1e3 - mid_mm).abs() <= 0.01 * mid_mm + 1e-3,
                "{} at {v} m/s: docs/coupling.md says {mid_mm} mm midspan, the run {:.4} mm",
                law.title(),
                s.max_mid * 1e3
            );
            let x = t.col("beam.x_load");
            let g = crossing::girder(v);
            assert!(x[0] < 0.0 && *x.last().unwrap() > g.span, "{v} m/s: the magnet did not cross");
            assert!(!s.touched, "{} at {v} m/s: the magnet touched a stop", law.title());
            assert!(s.gap_error_before < 2e-6, "{} at {v} m/s: not settled at the entry ({:.3} um)", law.title(), s.gap_error_before * 1e6);
            // The girder deflects under the passing magnet: at least the static midspan
            // deflection's order, and it is back to zero before the entry.
            assert!(s.amplification > 0.5 && s.amplification < 3.0, "{v} m/s: midspan deflection {:.3} of the static one", s.amplification);
            let mid = t.col("beam.z_mid");
            let time = t.col("time");
            assert!(time.iter().zip(&mid).filter(|(tt, _)| **tt < crossing::T_ENTRY).all(|(_, z)| *z == 0.0));
        }
    }
}
