//! What can go wrong in a diagnosis, and where: the record (file, line, column), the
//! parameters (which one, which file), the workflow (the record too short, the base or the
//! updated model refused), the generated records (which part of the closed loop, when), and
//! the outputs (which file). `Display` is the message the `maglev` command prints.

use super::candidates::EFFECTS;
use super::model::ParamError;
use super::record::RecordError;
use std::collections::BTreeMap;
use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum DiagnoseError {
    #[error(transparent)]
    Record(#[from] RecordError),
    #[error(transparent)]
    Params(#[from] ParamError),
    #[error("holdout fraction {0} must lie in (0, 0.9)")]
    Holdout(f64),
    #[error(
        "{}: the record is too short to fit on {:.0} % and validate on {:.0} % with {window_ms} ms windows",
        file.display(),
        100.0 * (1.0 - holdout),
        100.0 * holdout
    )]
    TooShort { file: PathBuf, holdout: f64, window_ms: f64 },
    #[error("base model: {0}")]
    BaseModel(ParamError),
    /// The record is longer than this machine's memory can diagnose at once.
    #[error(
        "{}: {samples} samples need about {:.1} GB to diagnose and this machine has {:.1} GB available: diagnose the record in parts (at most {max_s:.0} s each)",
        file.display(),
        need / 1e9,
        available / 1e9
    )]
    TooLong { file: PathBuf, samples: usize, need: f64, available: f64, max_s: f64 },
    /// The base model's prediction of the record overflows (a parameter far from any rig's).
    #[error("the base model's prediction of the record is not finite (normalized RMS {rho_fit} fitting, {rho_hold} held out): is a parameter of the base model far from any rig's?")]
    BaseNotFinite { rho_fit: f64, rho_hold: f64 },
    /// The updated model (the chosen candidate's, by its label) is refused.
    #[error("updated model ({candidate}): {error}")]
    UpdatedModel { candidate: String, error: ParamError },

    // Generated records (`synth`).
    #[error("unknown effect '{effect}'; expected none or one of {}", EFFECTS.join(", "))]
    UnknownEffect { effect: String },
    #[error("logger rate {0} Hz: the rig's control runs at 10 kHz, so the rate must divide it (1, 2, 2.5, 5 or 10 kHz)")]
    LoggerRate(f64),
    #[error("channel '{0}' cannot be left out of a record: only the optional F_track, a_magnet, z_track, v_track can")]
    UnknownChannel(String),
    /// `part`: plant or controller.
    #[error("{part}: {message}")]
    Initialize { part: &'static str, message: String },
    #[error("{part} step at t = {t}: {message}")]
    Step { part: &'static str, t: f64, message: String },
    #[error("the closed loop left the operating range at t = {t:.4} s (gap {:.3} mm, contact {contact})", gap * 1e3)]
    OperatingRange { t: f64, gap: f64, contact: i32 },
    /// Every draw of the effect's parameters failed; the last one's error and changes.
    #[error("no stable closed loop in {draws} draws of {effect}: {last} (with {changes:?})")]
    NoStableLoop { draws: usize, effect: String, last: Box<DiagnoseError>, changes: BTreeMap<String, f64> },

    // The outputs (`report`).
    #[error("{}: {error}", path.display())]
    Io { path: PathBuf, error: std::io::Error },
    #[error("{}: cannot replace: {error}", path.display())]
    Replace { path: PathBuf, error: std::io::Error },
    #[error("report.json: {0}")]
    Json(serde_json::Error),
    /// A plot (the message names its file).
    #[error("{0}")]
    Plot(String),
    /// Building or writing the updated MaglevPlant.fmu.
    #[error("{0}")]
    Package(String),
}

impl DiagnoseError {
    /// An I/O error on `path`.
    pub fn io(path: impl Into<PathBuf>) -> impl FnOnce(std::io::Error) -> DiagnoseError {
        let path = path.into();
        move |error| DiagnoseError::Io { path, error }
    }
}

/// For callers whose errors are still strings (the `maglev` command's glue).
impl From<DiagnoseError> for String {
    fn from(e: DiagnoseError) -> String {
        e.to_string()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::diagnose::{model::PlantParams, synth};

    /// The messages are those of the strings the errors replaced.
    #[test]
    fn messages_say_what_and_where() {
        assert_eq!(DiagnoseError::Holdout(0.95).to_string(), "holdout fraction 0.95 must lie in (0, 0.9)");
        let e = DiagnoseError::TooShort { file: "rec.csv".into(), holdout: 0.3, window_ms: 20.0 };
        assert_eq!(e.to_string(), "rec.csv: the record is too short to fit on 70 % and validate on 30 % with 20 ms windows");
        let e = DiagnoseError::OperatingRange { t: 1.23456, gap: 7.96e-3, contact: 0 };
        assert_eq!(e.to_string(), "the closed loop left the operating range at t = 1.2346 s (gap 7.960 mm, contact 0)");
        let e = synth::synth(&synth::Options { effect: "nope".into(), ..Default::default() }).err().unwrap();
        assert!(matches!(&e, DiagnoseError::UnknownEffect { effect } if effect == "nope"));
        assert!(e.to_string().starts_with("unknown effect 'nope'; expected none or one of flux_leakage, core_reluctance"), "{e}");
        // A logger the rig cannot have is said at once, not after every draw of the effect.
        let o = synth::Options { logger: synth::DataLogger { rate: 3000.0, drop: Vec::new() }, ..Default::default() };
        let e = synth::synth(&o).err().unwrap();
        assert_eq!(
            e.to_string(),
            "logger rate 3000 Hz: the rig's control runs at 10 kHz, so the rate must divide it (1, 2, 2.5, 5 or 10 kHz)"
        );
        let e = DiagnoseError::from(PlantParams::base("rig-nope").unwrap_err());
        assert_eq!(e.to_string(), "--base 'rig-nope': expected rig-empirical, rig-fitted or a parameter file PARAMS.toml");
        let e = PlantParams::parse_toml("[MaglevPlant]\nk1 = true\n").unwrap_err();
        assert_eq!(e.to_string(), "[MaglevPlant] k1 = true: expected a Real (a number)");
        let e = PlantParams::read_toml(std::path::Path::new("/nonexistent/params.toml")).unwrap_err();
        assert!(e.to_string().starts_with("/nonexistent/params.toml: cannot read: "), "{e}");
    }
}
