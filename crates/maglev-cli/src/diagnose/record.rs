//! A measured rig record in the data logger's CSV format (docs/diagnosis.md), plain or
//! gzip-compressed: reader (the `csv` crate under it) with errors that name the file, line
//! and column ([`RecordError`]), and a writer for generated records.
//!
//! Columns (SI units, one header line, comma separated, constant sample period): required
//! `time, gap_ref, u, gap, B, i`; optional `F_track, a_magnet, z_track, v_track`. Other
//! columns are ignored.

use super::DiagnoseError;
use std::io::Write;
use std::path::{Path, PathBuf};

pub const REQUIRED: [&str; 6] = ["time", "gap_ref", "u", "gap", "B", "i"];
pub const OPTIONAL: [&str; 4] = ["F_track", "a_magnet", "z_track", "v_track"];

/// Shortest record the diagnosis accepts [s].
pub const MIN_DURATION: f64 = 0.5;
/// Longest sample period the short-horizon prediction accepts [s].
pub const MAX_SAMPLE_PERIOD: f64 = 1e-3;

/// The largest magnitude each channel can take in SI units, far beyond any rig's (a value
/// past it is a unit mistake or a corrupt row, not a measurement): column, bound, unit.
pub const PLAUSIBLE: [(&str, f64, &str); 9] = [
    ("gap_ref", 1.0, "m"),
    ("u", 1e4, "V"),
    ("gap", 1.0, "m"),
    ("B", 10.0, "T"),
    ("i", 1e4, "A"),
    ("F_track", 1e7, "N"),
    ("a_magnet", 1e4, "m/s2"),
    ("z_track", 1.0, "m"),
    ("v_track", 100.0, "m/s"),
];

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

    /// F_track when the track is loaded at some time (the column present and not all zero).
    pub fn f_track_applied(&self) -> Option<&[f64]> {
        self.f_track.as_deref().filter(|f| f.iter().any(|x| *x != 0.0))
    }

    /// The logged inputs: `u`, and `F_track` when it is applied.
    pub fn inputs(&self) -> Vec<(&'static str, &[f64])> {
        let mut v: Vec<(&'static str, &[f64])> = vec![("u", &self.u)];
        v.extend(self.f_track_applied().map(|f| ("F_track", f)));
        v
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
    pub fn write_csv(&self, path: &Path) -> Result<(), DiagnoseError> {
        if let Some(d) = path.parent() {
            if !d.as_os_str().is_empty() {
                std::fs::create_dir_all(d).map_err(DiagnoseError::io(d))?;
            }
        }
        let tmp = path.with_extension(format!("csv.{}.part", std::process::id()));
        let f = std::fs::File::create(&tmp).map_err(DiagnoseError::io(&tmp))?;
        // `.gz`: gzip-compressed, as rig logs are often archived (read back transparently).
        let sink: Box<dyn Write> =
            if is_gz_path(path) { Box::new(flate2::write::GzEncoder::new(f, flate2::Compression::best())) } else { Box::new(f) };
        let mut w = std::io::BufWriter::new(sink);
        let io = |e: std::io::Error| DiagnoseError::io(&tmp)(e);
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
        std::fs::rename(&tmp, path).map_err(DiagnoseError::io(path))
    }
}

fn is_gz_path(path: &Path) -> bool {
    path.extension().is_some_and(|e| e == "gz")
}

/// Where in a record a problem is: the file, and where it applies the line (1-based) and
/// the column (1-based, with its name from the header when it has one).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Location {
    pub file: PathBuf,
    pub line: Option<u64>,
    pub column: Option<usize>,
    pub column_name: Option<String>,
}

impl Location {
    fn file(path: &Path) -> Location {
        Location { file: path.to_path_buf(), line: None, column: None, column_name: None }
    }

    fn line(&self, line: u64) -> Location {
        Location { line: Some(line), ..self.clone() }
    }

    fn cell(&self, line: u64, column: usize, name: Option<&str>) -> Location {
        Location { line: Some(line), column: Some(column), column_name: name.map(str::to_string), file: self.file.clone() }
    }

    fn error(self, problem: Problem) -> RecordError {
        RecordError { at: Box::new(self), problem }
    }
}

impl std::fmt::Display for Location {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}", self.file.display())?;
        if let Some(n) = self.line {
            write!(f, ": line {n}")?;
        }
        if let Some(j) = self.column {
            write!(f, ", column {j}")?;
        }
        if let Some(name) = &self.column_name {
            write!(f, " ('{name}')")?;
        }
        Ok(())
    }
}

/// What is wrong with a record (the text after its [`Location`]).
#[derive(Debug, thiserror::Error)]
pub enum Problem {
    #[error("cannot read: {0}")]
    CannotRead(std::io::Error),
    #[error("gzip data is corrupt or truncated: {0}")]
    Gzip(std::io::Error),
    #[error("not UTF-8 text (byte {byte})")]
    NotUtf8 { byte: usize },
    #[error("the file is empty (expected a header line with at least the columns {})", REQUIRED.join(","))]
    Empty,
    #[error("empty column name in the header")]
    EmptyColumnName,
    #[error("column '{name}' appears twice (also column {first})")]
    DuplicateColumn { name: String, first: usize },
    #[error(
        "missing required column '{name}' (the header has: {}; required: {}; optional: {})",
        header.join(", "),
        REQUIRED.join(", "),
        OPTIONAL.join(", ")
    )]
    MissingColumn { name: &'static str, header: Vec<String> },
    #[error("the file has a header but no data rows")]
    NoDataRows,
    #[error("empty line inside the data")]
    EmptyLine,
    #[error("empty value")]
    EmptyValue,
    #[error("'{text}' is not a number")]
    NotANumber { text: String },
    #[error("'{text}' is not a finite number")]
    NotFinite { text: String },
    #[error("short row: {fields} fields, the header has {columns} (column {} '{first_missing}' onwards missing)", fields + 1)]
    ShortRow { fields: usize, columns: usize, first_missing: String },
    #[error("{fields} fields, the header has {columns} (column {} has no name)", columns + 1)]
    LongRow { fields: usize, columns: usize },
    #[error("only {rows} data row; a record needs a constant sample period and at least {MIN_DURATION} s")]
    TooFewRows { rows: usize },
    #[error("time {time} s is not after the previous row's {previous} s (time must increase)")]
    TimeNotIncreasing { time: f64, previous: f64 },
    #[error(
        "the sample period changes from {period} s (lines {first_line}-{}) to {step} s; the record needs a constant sample period",
        first_line + 1
    )]
    PeriodChanges { period: f64, first_line: u64, step: f64 },
    #[error("sample period {period} s is longer than {MAX_SAMPLE_PERIOD} s: too coarse for the short-horizon prediction")]
    PeriodTooLong { period: f64 },
    #[error("the record lasts {duration} s; the diagnosis needs at least {MIN_DURATION} s")]
    TooShort { duration: f64 },
    #[error("{} {unit} is beyond what this channel can measure (at most {limit} {unit} in magnitude): the columns are in SI units (a gap in metres, not millimetres)", shown(*value))]
    Implausible { value: f64, limit: f64, unit: &'static str },
    #[error("{0}")]
    Csv(csv::Error),
}

/// A number as a message shows it: plain, or in exponent form where plain would be long.
fn shown(v: f64) -> String {
    if v != 0.0 && !(1e-4..1e6).contains(&v.abs()) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

/// A record that cannot be read: where, and what is wrong (`Display`: `FILE[: line N[, column
/// J ('NAME')]]: PROBLEM`).
#[derive(Debug, thiserror::Error)]
#[error("{at}: {problem}")]
pub struct RecordError {
    /// (Boxed: the error stays small on the happy path's `Result`.)
    pub at: Box<Location>,
    pub problem: Problem,
}

/// For callers whose errors are still strings (the `maglev` command's glue).
impl From<RecordError> for String {
    fn from(e: RecordError) -> String {
        e.to_string()
    }
}

/// Read a record (CSV, or gzip-compressed CSV, recognized by its content); every error names
/// the file, and where it applies the line and column.
pub fn read(path: &Path) -> Result<Record, RecordError> {
    let at = Location::file(path);
    let mut bytes = std::fs::read(path).map_err(|e| at.clone().error(Problem::CannotRead(e)))?;
    if bytes.starts_with(&[0x1f, 0x8b]) {
        let mut plain = Vec::with_capacity(bytes.len() * 4);
        std::io::Read::read_to_end(&mut flate2::read::MultiGzDecoder::new(&bytes[..]), &mut plain)
            .map_err(|e| at.clone().error(Problem::Gzip(e)))?;
        bytes = plain;
    }
    let text = std::str::from_utf8(&bytes).map_err(|e| at.clone().error(Problem::NotUtf8 { byte: e.valid_up_to() }))?;
    parse(text, path)
}

/// The header: column names (trimmed), checked for empty and repeated names and the
/// required columns.
fn header(rdr: &mut Rows, at: &Location) -> Result<Vec<String>, RecordError> {
    let Some(line) = rdr.next_row()? else {
        return Err(at.clone().error(Problem::Empty));
    };
    // Blank lines before the header: the header line is empty.
    let names: Vec<String> = if line == 1 { (0..rdr.row.len()).map(|j| rdr.field(j).to_string()).collect() } else { vec![String::new()] };
    for (j, n) in names.iter().enumerate() {
        if n.is_empty() {
            return Err(at.cell(1, j + 1, None).error(Problem::EmptyColumnName));
        }
        if let Some(first) = names[..j].iter().position(|m| m == n) {
            return Err(at.cell(1, j + 1, None).error(Problem::DuplicateColumn { name: n.clone(), first: first + 1 }));
        }
    }
    if let Some(r) = REQUIRED.into_iter().find(|r| !names.iter().any(|n| n == r)) {
        return Err(at.line(1).error(Problem::MissingColumn { name: r, header: names }));
    }
    Ok(names)
}

/// The rows of a CSV text, one line each, with the line each is on.
struct Rows<'a> {
    text: &'a [u8],
    csv: csv::Reader<&'a [u8]>,
    row: csv::StringRecord,
    at: Location,
}

impl<'a> Rows<'a> {
    fn new(text: &'a str, at: &Location) -> Rows<'a> {
        // The data logger's format: one record a line, fields as they stand (no quoting),
        // any number of fields a row (checked against the header here, with the line).
        let csv = csv::ReaderBuilder::new()
            .has_headers(false)
            .flexible(true)
            .quoting(false)
            .terminator(csv::Terminator::Any(b'\n'))
            .from_reader(text.as_bytes());
        Rows { text: text.as_bytes(), csv, row: csv::StringRecord::new(), at: at.clone() }
    }

    /// The next row and its line (the csv reader skips empty lines: the caller sees the jump).
    fn next_row(&mut self) -> Result<Option<u64>, RecordError> {
        match self.csv.read_record(&mut self.row) {
            Ok(false) => Ok(None),
            Ok(true) => {
                let end = self.csv.position();
                let ended_by_newline = end.byte() > 0 && self.text[end.byte() as usize - 1] == b'\n';
                Ok(Some(end.line() - ended_by_newline as u64))
            }
            Err(e) => {
                let line = e.position().map_or(self.csv.position().line(), |p| p.line());
                Err(self.at.line(line).error(Problem::Csv(e)))
            }
        }
    }

    /// Field `j` of the current row, trimmed.
    fn field(&self, j: usize) -> &str {
        let f = &self.row[j];
        // Most fields start and end with a printable ASCII byte: nothing to trim.
        match (f.as_bytes().first(), f.as_bytes().last()) {
            (Some(a), Some(b)) if a.is_ascii_graphic() && b.is_ascii_graphic() => f,
            _ => f.trim(),
        }
    }

    fn is_blank(&self) -> bool {
        self.row.len() == 1 && self.field(0).is_empty()
    }
}

/// The data rows as columns; returns them with the line of the first row (the rows follow
/// on consecutive lines: an empty line inside the data is an error).
fn columns(rdr: &mut Rows, names: &[String], at: &Location) -> Result<(Vec<Vec<f64>>, u64), RecordError> {
    let ncol = names.len();
    let rest = &rdr.text[rdr.csv.position().byte() as usize..];
    if let Some(cols) = columns_clean(rest, ncol, at) {
        return Ok((cols, rdr.csv.position().line()));
    }
    let capacity = rdr.text.iter().filter(|&&b| b == b'\n').count();
    let mut cols: Vec<Vec<f64>> = (0..ncol).map(|_| Vec::with_capacity(capacity)).collect();
    let (mut first_line, mut prev_line, mut blank) = (None, 1, None);
    while let Some(n) = rdr.next_row()? {
        if n > prev_line + 1 {
            blank.get_or_insert(prev_line + 1);
        }
        prev_line = n;
        // Blank lines are allowed only at the end of the file.
        if rdr.is_blank() {
            blank.get_or_insert(n);
            continue;
        }
        if let Some(b) = blank {
            return Err(at.line(b).error(Problem::EmptyLine));
        }
        first_line.get_or_insert(n);
        let count = rdr.row.len();
        for (j, col) in cols.iter_mut().enumerate().take(count) {
            let f = rdr.field(j);
            let v: f64 = f.parse().map_err(|_| {
                let problem = if f.is_empty() { Problem::EmptyValue } else { Problem::NotANumber { text: f.to_string() } };
                at.cell(n, j + 1, Some(&names[j])).error(problem)
            })?;
            if !v.is_finite() {
                return Err(at.cell(n, j + 1, Some(&names[j])).error(Problem::NotFinite { text: f.to_string() }));
            }
            col.push(v);
        }
        if count < ncol {
            return Err(at.line(n).error(Problem::ShortRow { fields: count, columns: ncol, first_missing: names[count].clone() }));
        }
        if count > ncol {
            return Err(at.line(n).error(Problem::LongRow { fields: count, columns: ncol }));
        }
    }
    match first_line {
        Some(l) => Ok((cols, l)),
        None => Err(at.clone().error(Problem::NoDataRows)),
    }
}

/// Pieces of a large record read in parallel (about this many bytes each).
const PIECE_BYTES: usize = 1 << 20;

/// The data rows (`text`, after the header) as columns, read in pieces of whole lines in
/// parallel: `None` unless every line is a row of `ncol` finite numbers (no blank line, not
/// even at the end) — then [`columns`] reads the text row by row and names what is wrong.
fn columns_clean(text: &[u8], ncol: usize, at: &Location) -> Option<Vec<Vec<f64>>> {
    use rayon::prelude::*;
    let mut pieces = Vec::new();
    let mut start = 0;
    while start < text.len() {
        let end = match text[(start + PIECE_BYTES).min(text.len())..].iter().position(|&b| b == b'\n') {
            Some(i) => (start + PIECE_BYTES).min(text.len()) + i + 1,
            None => text.len(),
        };
        pieces.push(&text[start..end]);
        start = end;
    }
    let parts: Vec<Option<Vec<Vec<f64>>>> = pieces
        .par_iter()
        .map(|piece| {
            let lines = piece.iter().filter(|&&b| b == b'\n').count() + usize::from(piece.last() != Some(&b'\n'));
            let mut cols: Vec<Vec<f64>> = (0..ncol).map(|_| Vec::with_capacity(lines)).collect();
            let mut rows = Rows::new(std::str::from_utf8(piece).ok()?, at);
            while rows.csv.read_record(&mut rows.row).ok()? {
                if rows.row.len() != ncol {
                    return None;
                }
                for (j, col) in cols.iter_mut().enumerate() {
                    let v: f64 = rows.field(j).parse().ok()?;
                    v.is_finite().then_some(())?;
                    col.push(v);
                }
            }
            // The csv reader skips empty lines: one row per line, or not clean.
            (cols[0].len() == lines).then_some(cols)
        })
        .collect();
    let parts = parts.into_iter().collect::<Option<Vec<_>>>()?;
    // Each column allocated once at its length (growing it piece by piece left it up to twice
    // that, and copied it at each doubling), each piece freed once appended.
    let total: usize = parts.iter().map(|p| p[0].len()).sum();
    if parts.first()?[0].is_empty() {
        return None;
    }
    let mut cols: Vec<Vec<f64>> = (0..ncol).map(|_| Vec::with_capacity(total)).collect();
    for part in parts {
        for (c, p) in cols.iter_mut().zip(part) {
            c.extend_from_slice(&p);
        }
    }
    Some(cols)
}

/// The sample period: constant (to 0.1 %) and short enough, from the whole record (the
/// printed times are rounded); the time column is column `tcol`, its first row on
/// `first_line`.
fn sample_period(time: &[f64], tcol: usize, first_line: u64, at: &Location) -> Result<f64, RecordError> {
    if time.len() < 2 {
        return Err(at.clone().error(Problem::TooFewRows { rows: time.len() }));
    }
    let dt = time[1] - time[0];
    let here = |k: usize| at.cell(first_line + k as u64, tcol, Some("time"));
    for k in 1..time.len() {
        let step = time[k] - time[k - 1];
        if !(step > 0.0) {
            return Err(here(k).error(Problem::TimeNotIncreasing { time: time[k], previous: time[k - 1] }));
        }
        if (step - dt).abs() > 1e-3 * dt + 1e-12 {
            return Err(here(k).error(Problem::PeriodChanges { period: dt, first_line, step }));
        }
    }
    let dt = (time[time.len() - 1] - time[0]) / (time.len() - 1) as f64;
    if dt > MAX_SAMPLE_PERIOD {
        return Err(at.clone().error(Problem::PeriodTooLong { period: dt }));
    }
    let duration = time.len() as f64 * dt;
    if duration < MIN_DURATION {
        return Err(at.clone().error(Problem::TooShort { duration }));
    }
    Ok(dt)
}

/// Parse CSV text as a record (`path` is used in messages).
pub fn parse(text: &str, path: &Path) -> Result<Record, RecordError> {
    let at = Location::file(path);
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    if text.trim().is_empty() {
        return Err(at.error(Problem::Empty));
    }
    let mut rdr = Rows::new(text, &at);
    let names = header(&mut rdr, &at)?;
    let (mut cols, first_line) = columns(&mut rdr, &names, &at)?;
    let idx = |name: &str| names.iter().position(|n| n == name);
    for (name, limit, unit) in PLAUSIBLE {
        let Some(j) = idx(name) else { continue };
        if let Some(k) = cols[j].iter().position(|v| v.abs() > limit) {
            let value = cols[j][k];
            return Err(at.cell(first_line + k as u64, j + 1, Some(name)).error(Problem::Implausible { value, limit, unit }));
        }
    }
    let mut take = |name: &str| idx(name).map(|j| std::mem::take(&mut cols[j]));
    let tcol = idx("time").expect("required") + 1;
    let time = take("time").expect("required");
    let dt = sample_period(&time, tcol, first_line, &at)?;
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
        parse(text, Path::new("rec.csv")).map_err(|e| e.to_string())
    }

    fn rows(n: usize) -> String {
        let mut s = String::from("time,gap_ref,u,gap,B,i\n");
        for k in 0..n {
            s.push_str(&format!("{:.4},0.005,4.8,0.005,0.152,1.46\n", k as f64 * 1e-4));
        }
        s
    }

    #[test]
    fn a_gap_in_millimetres_is_refused_where_it_is() {
        let text = rows(6000).replacen("\n0.0002,0.005,4.8,0.005,", "\n0.0002,0.005,4.8,5.0,", 1);
        let e = p(&text).unwrap_err();
        assert!(e.contains("rec.csv: line 4, column 4 ('gap'): 5 m is beyond what this channel can measure (at most 1 m"), "{e}");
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

    #[test]
    fn errors_carry_file_line_and_column() {
        let s = rows(6000).replacen("0.0003,0.005,4.8,0.005,0.152,1.46", "0.0003,0.005,4.8,x,0.152,1.46", 1);
        let e = parse(&s, Path::new("rec.csv")).unwrap_err();
        assert_eq!(e.at.file, Path::new("rec.csv"));
        assert_eq!((e.at.line, e.at.column, e.at.column_name.as_deref()), (Some(5), Some(4), Some("gap")));
        assert!(matches!(&e.problem, Problem::NotANumber { text } if text == "x"), "{e:?}");
        // Empty lines inside the data are refused with their line (the csv reader skips them),
        // at the end allowed; CRLF line ends and a BOM are read.
        let e = p(&rows(6000).replacen("\n0.0003,", "\n\n0.0003,", 1)).unwrap_err();
        assert!(e.contains("rec.csv: line 5: empty line inside the data"), "{e}");
        let e = p(&rows(6000).replacen("\n0.0003,", "\n\n\n0.0003,0", 1)).unwrap_err();
        assert!(e.contains("rec.csv: line 5: empty line inside the data"), "{e}");
        let r = p(&format!("\u{feff}{}\n\n \n", rows(6000).replace('\n', "\r\n"))).unwrap();
        assert_eq!(r, p(&rows(6000)).unwrap());
        let e = p(&format!("\n{}", rows(6000))).unwrap_err();
        assert!(e.contains("rec.csv: line 1, column 1: empty column name in the header"), "{e}");
        let e = p(&rows(6000).replacen("gap_ref,u", "gap_ref,time", 1)).unwrap_err();
        assert!(e.contains("rec.csv: line 1, column 3: column 'time' appears twice (also column 1)"), "{e}");
        let e = p(&rows(6000).replacen("1.46\n", "1.46,2\n", 1)).unwrap_err();
        assert!(e.contains("rec.csv: line 2: 7 fields, the header has 6 (column 7 has no name)"), "{e}");
        let e = p(&rows(6000).replacen("0.0003,", "0.00031,", 1)).unwrap_err();
        assert!(e.contains("rec.csv: line 5, column 1 ('time'): the sample period changes from 0.0001 s (lines 2-3)"), "{e}");
    }

    #[test]
    fn a_record_of_many_pieces_reads_as_row_by_row() {
        // 4 MB of rows: read in pieces in parallel; the same rows read one by one (a blank
        // line at the end sends the whole text the row-by-row way).
        let text = rows(120_000);
        assert!(text.len() > 2 * PIECE_BYTES);
        let fast = p(&text).unwrap();
        let slow = p(&format!("{text}\n")).unwrap();
        assert_eq!(fast, slow);
        assert_eq!(fast.len(), 120_000);
        assert_eq!(fast.time[119_999], 11.9999);
        // An error in a later piece is named with its line.
        let bad = text.replacen("5.0000,0.005,4.8,0.005", "5.0000,0.005,4.8,0.00x", 1);
        let e = p(&bad).unwrap_err();
        assert!(e.contains("line 50002, column 4 ('gap'): '0.00x' is not a number"), "{e}");
    }

    #[test]
    fn gzip_is_read_by_content() {
        let dir = std::env::temp_dir().join(format!("maglev-record-gz-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let text = rows(6000);
        let mut gz = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::fast());
        gz.write_all(text.as_bytes()).unwrap();
        let bytes = gz.finish().unwrap();
        // Compressed data under a plain name, and a truncated archive.
        let (plain, cut) = (dir.join("rec.csv"), dir.join("cut.csv.gz"));
        std::fs::write(&plain, &bytes).unwrap();
        std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
        let r = read(&plain).unwrap();
        assert_eq!(Record { source: "rec.csv".into(), ..r }, p(&text).unwrap());
        let e = read(&cut).unwrap_err();
        assert!(matches!(e.problem, Problem::Gzip(_)), "{e}");
        assert!(e.to_string().starts_with(&format!("{}: gzip data is corrupt or truncated: ", cut.display())), "{e}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
