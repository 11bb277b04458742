//! A column table of f64 with CSV output (first column `time`, as fmpy writes results).

use super::MasterError;
use std::io::Write;
use std::path::Path;

#[derive(Debug, Clone, PartialEq)]
pub struct Table {
    pub names: Vec<String>,
    /// Row-major values.
    pub data: Vec<f64>,
}

impl Table {
    pub fn new(names: Vec<String>) -> Table {
        Table { names, data: Vec::new() }
    }

    pub fn reserve(&mut self, rows: usize) {
        self.data.reserve(rows * self.names.len());
    }

    pub fn push(&mut self, row: &[f64]) {
        assert_eq!(row.len(), self.names.len());
        self.data.extend_from_slice(row);
    }

    pub fn rows(&self) -> usize {
        self.data.len() / self.names.len().max(1)
    }

    /// Row `k` (panics out of range).
    pub fn row(&self, k: usize) -> &[f64] {
        let w = self.names.len();
        &self.data[k * w..(k + 1) * w]
    }

    pub fn index(&self, name: &str) -> Option<usize> {
        self.names.iter().position(|n| n == name)
    }

    /// A column by name (panics on a wrong name: a programming error).
    pub fn col(&self, name: &str) -> Vec<f64> {
        let j = self.index(name).unwrap_or_else(|| panic!("no column '{name}' in {:?}", self.names));
        self.data.iter().skip(j).step_by(self.names.len()).copied().collect()
    }

    pub fn write_csv(&self, path: &Path) -> Result<(), MasterError> {
        if let Some(d) = path.parent() {
            std::fs::create_dir_all(d).map_err(MasterError::io(d))?;
        }
        let tmp = path.with_extension(format!("csv.{}.part", std::process::id()));
        let f = std::fs::File::create(&tmp).map_err(MasterError::io(&tmp))?;
        let mut w = std::io::BufWriter::new(f);
        let mut write = || -> std::io::Result<()> {
            writeln!(w, "{}", self.names.join(","))?;
            for r in self.data.chunks(self.names.len()) {
                let line: Vec<String> = r.iter().map(|x| format!("{x:e}")).collect();
                writeln!(w, "{}", line.join(","))?;
            }
            w.flush()
        };
        write().map_err(MasterError::io(&tmp))?;
        drop(w);
        std::fs::rename(&tmp, path).map_err(MasterError::io(path))
    }
}
