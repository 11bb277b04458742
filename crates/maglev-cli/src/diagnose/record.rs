//! A measured rig record in the data logger's CSV format (docs/diagnosis.md),
//! plain or gzip-compressed: reader with errors that name the file, line and column, and a
//! writer for generated records.
//!
//! Columns (SI units, one header line, comma separated, constant sample period): required
//! `time, gap_ref, u, gap, B, i`; optional `F_track, a_magnet, z_track, v_track`. Other
//! columns are ignored.

use std::io::Write;
use std::path::{Path, PathBuf};

pub const REQUIRED: [&str; 6] = ["time", "gap_ref", "u", "gap", "B", "i"];
pub const OPTIONAL: [&str; 4] = ["F_track", "a_magnet", "z_track", "v_track"];

/// Shortest record the diagnosis accepts [s].
pub const MIN_DURATION: f64 = 0.5;
/// Longest sample period the short-horizon prediction accepts [s].
pub const MAX_SAMPLE_PERIOD: f64 = 1e-3;

#[derive(Debug, Clone, PartialEq)]
pub struct Record {
    /// Where it was read from (for messages and the report).
    pub source: PathBuf,
    /// Sample period [s].
    pub dt: f64,
    pub time: Vec<f64>,
    pub gap_ref: Vec<f64>,
    pub u: Vec<f64>,
    pub gap: Vec<f64>,
    pub b: Vec<f64>,
    pub i: Vec<f64>,
    pub f_track: Option<Vec<f64>>,
    pub a_magnet: Option<Vec<f64>>,
    pub z_track: Option<Vec<f64>>,
    pub v_track: Option<Vec<f64>>,
}

impl Record {
    pub fn len(&self) -> usize {
        self.time.len()
    }

    pub fn is_empty(&self) -> bool {
        self.time.is_empty()
    }

    pub fn duration(&self) -> f64 {
        self.len() as f64 * self.dt
    }

    /// F_track at sample k (0 when the column is absent).
    #[inline]
    pub fn f_track_at(&self, k: usize) -> f64 {
        self.f_track.as_ref().map_or(0.0, |f| f[k])
    }

    /// Names of the columns present, in the order written.
    pub fn columns(&self) -> Vec<&'static str> {
        let mut c = vec!["time", "gap_ref"];
        if self.f_track.is_some() {
            c.push("F_track");
        }
        c.extend(["u", "gap", "B", "i"]);
        for (n, v) in [("a_magnet", &self.a_magnet), ("z_track", &self.z_track), ("v_track", &self.v_track)] {
            if v.is_some() {
                c.push(n);
            }
        }
        c
    }

    fn column(&self, name: &str) -> &[f64] {
        match name {
            "time" => &self.time,
            "gap_ref" => &self.gap_ref,
            "u" => &self.u,
            "gap" => &self.gap,
            "B" => &self.b,
            "i" => &self.i,
            "F_track" => self.f_track.as_deref().unwrap_or(&[]),
            "a_magnet" => self.a_magnet.as_deref().unwrap_or(&[]),
            "z_track" => self.z_track.as_deref().unwrap_or(&[]),
            "v_track" => self.v_track.as_deref().unwrap_or(&[]),
            _ => &[],
        }
    }

    /// Write as CSV in the data logger's format (temporary file, then rename).
    pub fn write_csv(&self, path: &Path) -> Result<(), String> {
        if let Some(d) = path.parent() {
            if !d.as_os_str().is_empty() {
                std::fs::create_dir_all(d).map_err(|e| format!("{}: {e}", d.display()))?;
            }
        }
        let tmp = path.with_extension(format!("csv.{}.part", std::process::id()));
        let f = std::fs::File::create(&tmp).map_err(|e| format!("{}: {e}", tmp.display()))?;
        // `.gz`: gzip-compressed, as rig logs are often archived (read back transparently).
        let sink: Box<dyn Write> =
            if is_gz_path(path) { Box::new(flate2::write::GzEncoder::new(f, flate2::Compression::best())) } else { Box::new(f) };
        let mut w = std::io::BufWriter::new(sink);
        let io = |e: std::io::Error| format!("{}: {e}", tmp.display());
        let cols = self.columns();
        writeln!(w, "{}", cols.join(",")).map_err(io)?;
        let data: Vec<&[f64]> = cols.iter().map(|c| self.column(c)).collect();
        let mut line = String::with_capacity(160);
        for k in 0..self.len() {
            line.clear();
            for (j, col) in data.iter().enumerate() {
                if j > 0 {
                    line.push(',');
                }
                if j == 0 {
                    line.push_str(&format!("{:.6}", col[k]));
                } else {
                    line.push_str(&format!("{:.6e}", col[k]));
                }
            }
            writeln!(w, "{line}").map_err(io)?;
        }
        w.flush().map_err(io)?;
        drop(w.into_inner().map_err(|e| io(e.into_error()))?);
        std::fs::rename(&tmp, path).map_err(|e| format!("{}: {e}", path.display()))
    }
}

fn is_gz_path(path: &Path) -> bool {
    path.extension().is_some_and(|e| e == "gz")
}

/// Read a record (CSV, or gzip-compressed CSV); every error names the file, and where it
/// applies the line and column.
pub fn read(path: &Path) -> Result<Record, String> {
    let mut bytes = std::fs::read(path).map_err(|e| format!("{}: cannot read: {e}", path.display()))?;
    if bytes.starts_with(&[0x1f, 0x8b]) {
        let mut plain = Vec::with_capacity(bytes.len() * 4);
        std::io::Read::read_to_end(&mut flate2::read::MultiGzDecoder::new(&bytes[..]), &mut plain)
            .map_err(|e| format!("{}: gzip data is corrupt or truncated: {e}", path.display()))?;
        bytes = plain;
    }
    let text =
        String::from_utf8(bytes).map_err(|e| format!("{}: not UTF-8 text (byte {})", path.display(), e.utf8_error().valid_up_to()))?;
    parse(&text, path)
}

/// Parse CSV text as a record (`path` is used in messages).
pub fn parse(text: &str, path: &Path) -> Result<Record, String> {
    let file = path.display().to_string();
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    if text.trim().is_empty() {
        return Err(format!("{file}: the file is empty (expected a header line with at least the columns {})", REQUIRED.join(",")));
    }
    let mut lines = text.lines().enumerate().map(|(n, l)| (n + 1, l.strip_suffix('\r').unwrap_or(l)));
    let (_, header) = lines.next().expect("non-empty");
    let names: Vec<&str> = header.split(',').map(|s| s.trim()).collect();
    for (j, n) in names.iter().enumerate() {
        if n.is_empty() {
            return Err(format!("{file}: line 1, column {}: empty column name in the header", j + 1));
        }
        if let Some(first) = names[..j].iter().position(|m| m == n) {
            return Err(format!("{file}: line 1, column {}: column '{n}' appears twice (also column {})", j + 1, first + 1));
        }
    }
    for r in REQUIRED {
        if !names.contains(&r) {
            return Err(format!(
                "{file}: line 1: missing required column '{r}' (the header has: {}; required: {}; optional: {})",
                names.join(", "),
                REQUIRED.join(", "),
                OPTIONAL.join(", ")
            ));
        }
    }
    let ncol = names.len();
    let mut cols: Vec<Vec<f64>> = vec![Vec::new(); ncol];
    let body: Vec<(usize, &str)> = lines.collect();
    // Blank lines are allowed only at the end of the file.
    let last_nonblank = body.iter().rposition(|(_, l)| !l.trim().is_empty());
    let body = match last_nonblank {
        Some(k) => &body[..=k],
        None => return Err(format!("{file}: the file has a header but no data rows")),
    };
    for c in cols.iter_mut() {
        c.reserve(body.len());
    }
    for &(n, line) in body {
        if line.trim().is_empty() {
            return Err(format!("{file}: line {n}: empty line inside the data"));
        }
        let mut count = 0;
        for (j, field) in line.split(',').enumerate() {
            count = j + 1;
            if j >= ncol {
                continue;
            }
            let f = field.trim();
            let v: f64 = f.parse().map_err(|_| {
                if f.is_empty() {
                    format!("{file}: line {n}, column {} ('{}'): empty value", j + 1, names[j])
                } else {
                    format!("{file}: line {n}, column {} ('{}'): '{f}' is not a number", j + 1, names[j])
                }
            })?;
            if !v.is_finite() {
                return Err(format!("{file}: line {n}, column {} ('{}'): '{f}' is not a finite number", j + 1, names[j]));
            }
            cols[j].push(v);
        }
        if count < ncol {
            return Err(format!(
                "{file}: line {n}: short row: {count} fields, the header has {ncol} (column {} '{}' onwards missing)",
                count + 1,
                names[count]
            ));
        }
        if count > ncol {
            return Err(format!("{file}: line {n}: {count} fields, the header has {ncol} (column {} has no name)", ncol + 1));
        }
    }
    let idx = |name: &str| names.iter().position(|n| *n == name);
    let take = |name: &str| idx(name).map(|j| cols[j].clone());
    let time = take("time").expect("required");
    let tcol = idx("time").expect("required") + 1;
    let first_line = body[0].0;
    if time.len() < 2 {
        return Err(format!("{file}: only {} data row; a record needs a constant sample period and at least {MIN_DURATION} s", time.len()));
    }
    let dt = time[1] - time[0];
    for k in 1..time.len() {
        let step = time[k] - time[k - 1];
        let line = body[k].0;
        if !(step > 0.0) {
            return Err(format!(
                "{file}: line {line}, column {tcol} ('time'): time {} s is not after the previous row's {} s (time must increase)",
                time[k],
                time[k - 1]
            ));
        }
        if (step - dt).abs() > 1e-3 * dt + 1e-12 {
            return Err(format!(
                "{file}: line {line}, column {tcol} ('time'): the sample period changes from {dt} s (lines {first_line}-{}) to {step} s; the record needs a constant sample period",
                first_line + 1
            ));
        }
    }
    // The period from the whole record (the printed times are rounded).
    let dt = (time[time.len() - 1] - time[0]) / (time.len() - 1) as f64;
    if dt > MAX_SAMPLE_PERIOD {
        return Err(format!(
            "{file}: sample period {dt} s is longer than {MAX_SAMPLE_PERIOD} s: too coarse for the short-horizon prediction"
        ));
    }
    let duration = time.len() as f64 * dt;
    if duration < MIN_DURATION {
        return Err(format!("{file}: the record lasts {duration} s; the diagnosis needs at least {MIN_DURATION} s"));
    }
    Ok(Record {
        source: path.to_path_buf(),
        dt,
        gap_ref: take("gap_ref").expect("required"),
        u: take("u").expect("required"),
        gap: take("gap").expect("required"),
        b: take("B").expect("required"),
        i: take("i").expect("required"),
        f_track: take("F_track"),
        a_magnet: take("a_magnet"),
        z_track: take("z_track"),
        v_track: take("v_track"),
        time,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p(text: &str) -> Result<Record, String> {
        parse(text, Path::new("rec.csv"))
    }

    fn rows(n: usize) -> String {
        let mut s = String::from("time,gap_ref,u,gap,B,i\n");
        for k in 0..n {
            s.push_str(&format!("{:.4},0.005,4.8,0.005,0.152,1.46\n", k as f64 * 1e-4));
        }
        s
    }

    #[test]
    fn reads_a_minimal_record() {
        let r = p(&rows(6000)).unwrap();
        assert_eq!(r.len(), 6000);
        assert!((r.dt - 1e-4).abs() < 1e-12);
        assert!(r.f_track.is_none() && r.z_track.is_none());
    }

    #[test]
    fn errors_name_file_line_and_column() {
        let e = p("").unwrap_err();
        assert!(e.starts_with("rec.csv: the file is empty"), "{e}");
        let e = p("time,gap_ref,u,B,i\n0,0,0,0,0\n").unwrap_err();
        assert!(e.contains("rec.csv: line 1: missing required column 'gap'"), "{e}");
        let mut s = rows(6000);
        s = s.replacen("0.0003,0.005,4.8,0.005,0.152,1.46", "0.0003,0.005,4.8,nan,0.152,1.46", 1);
        let e = p(&s).unwrap_err();
        assert!(e.contains("rec.csv: line 5, column 4 ('gap'): 'nan' is not a finite number"), "{e}");
        let s = rows(6000).replacen("0.0003,0.005,4.8,0.005,0.152,1.46", "0.0003,0.005,4.8,0.005", 1);
        let e = p(&s).unwrap_err();
        assert!(e.contains("rec.csv: line 5: short row: 4 fields, the header has 6 (column 5 'B' onwards missing)"), "{e}");
        let s = rows(6000).replacen("0.0003,", "0.0001,", 1);
        let e = p(&s).unwrap_err();
        assert!(e.contains("rec.csv: line 5, column 1 ('time'): time 0.0001 s is not after the previous row's 0.0002 s"), "{e}");
        let e = p("time,gap_ref,u,gap,B,i\n").unwrap_err();
        assert!(e.contains("no data rows"), "{e}");
    }
}
