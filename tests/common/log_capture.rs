//! Log capture for the tests that drive FMUs through their C ABI: the `fmi` crate's logger
//! callback (fmi-sys `callback_log`) forwards an FMU's messages to the `log` crate with module
//! path "logger" and the instance name as target; this keeps them per instance name.

use std::sync::{Mutex, Once, PoisonError};

#[derive(Debug, Clone)]
pub struct Msg {
    pub level: log::Level,
    pub text: String,
}

static LOG: Mutex<Vec<(String, Msg)>> = Mutex::new(Vec::new());

struct Capture;
static CAPTURE: Capture = Capture;
impl log::Log for Capture {
    fn enabled(&self, _: &log::Metadata) -> bool {
        true
    }
    fn log(&self, r: &log::Record) {
        if r.module_path() == Some("logger") {
            let m = Msg { level: r.level(), text: r.args().to_string() };
            LOG.lock().unwrap_or_else(PoisonError::into_inner).push((r.target().to_string(), m));
        }
    }
    fn flush(&self) {}
}

/// Install the capture (once per test binary).
pub fn install() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        log::set_logger(&CAPTURE).expect("no other logger in this test binary");
        log::set_max_level(log::LevelFilter::Trace);
    });
}

/// Remove and return every message logged so far by the instance called `name`.
pub fn take(name: &str) -> Vec<Msg> {
    let mut all = LOG.lock().unwrap_or_else(PoisonError::into_inner);
    let (mine, rest): (Vec<_>, Vec<_>) = std::mem::take(&mut *all).into_iter().partition(|(n, _)| n == name);
    *all = rest;
    mine.into_iter().map(|(_, m)| m).collect()
}
