//! What can go wrong in the built-in master: loading or instantiating an FMU, naming a slave
//! or a variable, an fmi2 call that returns an error status (with the slave, the function
//! and the master's time), the run's arguments, and writing a table. `Display` is the
//! message the `maglev` command prints.

use super::{Kind, Status};
use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum MasterError {
    #[error("a slave named '{0}' exists already")]
    DuplicateSlave(String),
    /// The `.fmu` cannot be read, unpacked or its modelDescription.xml parsed.
    #[error("{}: cannot load FMU: {error}", path.display())]
    Load { path: PathBuf, error: fmi::Error },
    #[error("{}: fmi2Instantiate failed: {error}", path.display())]
    Instantiate { path: PathBuf, name: String, error: fmi::Error },
    #[error("no slave named '{0}'")]
    NoSlave(String),
    #[error("slave '{slave}' has no variable '{var}'")]
    NoVariable { slave: String, var: String },
    #[error("'{0}': expected slave.variable")]
    NotDotted(String),
    #[error("cannot connect {from} ({from_kind:?}) to {to} ({to_kind:?})")]
    KindMismatch { from: String, from_kind: Kind, to: String, to_kind: Kind },
    /// An fmi2 function of slave `slave` returned `status` at master time `time`; `what` is
    /// the call in words (function, variables, values).
    #[error("{what}: {status:?}")]
    Call { slave: String, function: &'static str, time: f64, what: String, status: Status },
    /// `fmi2DoStep(t, h)` returned an error status (the FMU has logged why).
    #[error("{slave}: fmi2DoStep(t = {t}, h = {h}) returned {status:?} (see the FMU's log above)")]
    DoStep { slave: String, t: f64, h: f64, status: Status },
    #[error("communication step {0} must be > 0")]
    Step(f64),
    #[error("t_end = {t_end} must be > t0 = {t0}")]
    Interval { t0: f64, t_end: f64 },
    #[error("advance: call initialize first")]
    NotInitialized,
    #[error("restore: the snapshot belongs to another system")]
    ForeignSnapshot,
    /// Writing a results table.
    #[error("{}: {error}", path.display())]
    Io { path: PathBuf, error: std::io::Error },
}

impl MasterError {
    /// An I/O error on `path`.
    pub fn io(path: impl Into<PathBuf>) -> impl FnOnce(std::io::Error) -> MasterError {
        let path = path.into();
        move |error| MasterError::Io { path, error }
    }

    /// The fmi2 status of a failed call, if it was one.
    pub fn status(&self) -> Option<&Status> {
        match self {
            MasterError::Call { status, .. } | MasterError::DoStep { status, .. } => Some(status),
            _ => None,
        }
    }
}
