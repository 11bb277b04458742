//! Logging through the master's `fmi2CallbackLogger`, honouring `fmi2SetDebugLogging`.

use std::ffi::{c_char, c_void, CString};

/// fmi2Status values.
#[repr(i32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Status {
    Ok = 0,
    Warning = 1,
    Discard = 2,
    Error = 3,
    Fatal = 4,
    Pending = 5,
}

/// `void logger(fmi2ComponentEnvironment, fmi2String instanceName, fmi2Status, fmi2String category, fmi2String message, ...)`
pub type LoggerFn = unsafe extern "C" fn(*mut c_void, *const c_char, i32, *const c_char, *const c_char, ...);

/// Category names every FMU of this project declares (FMI 2.0 recommends these).
pub const CAT_ERROR: &str = "logStatusError";
pub const CAT_WARNING: &str = "logStatusWarning";
pub const CAT_DISCARD: &str = "logStatusDiscard";
pub const CAT_CALLS: &str = "logFmi2Call";
pub const CAT_EVENTS: &str = "logEvents";

pub struct Logger {
    callback: Option<LoggerFn>,
    env: *mut c_void,
    instance_name: CString,
    logging_on: bool,
    /// Enabled categories (indices into the model's LOG_CATEGORIES); empty slice = all.
    enabled: Vec<bool>,
    categories: &'static [&'static str],
    /// Cached: a message of category `logFmi2Call` would reach the master (checked on every
    /// call, so it must not cost a string search).
    calls_on: bool,
}

// The environment pointer belongs to the master, which guarantees it lives as long as the
// instance; the logger is only used from the thread that calls into the instance.
unsafe impl Send for Logger {}

impl Logger {
    pub fn new(
        callback: Option<LoggerFn>,
        env: *mut c_void,
        instance_name: &str,
        logging_on: bool,
        categories: &'static [&'static str],
    ) -> Logger {
        let name = CString::new(instance_name.replace('\0', "")).unwrap_or_default();
        let mut l =
            Logger { callback, env, instance_name: name, logging_on, enabled: vec![true; categories.len()], categories, calls_on: false };
        l.update_cache();
        l
    }

    fn update_cache(&mut self) {
        self.calls_on = self.callback.is_some() && self.category_enabled(CAT_CALLS);
    }

    /// True when every fmi2 call is to be traced (category `logFmi2Call` enabled).
    #[inline]
    pub fn calls_enabled(&self) -> bool {
        self.calls_on
    }

    /// A logger that drops everything (models used outside an FMU, tests).
    pub fn silent() -> Logger {
        Logger::new(None, std::ptr::null_mut(), "", false, &[])
    }

    pub fn set_debug_logging(&mut self, on: bool, categories: &[String]) -> Result<(), String> {
        if categories.is_empty() {
            self.logging_on = on;
            self.enabled.iter_mut().for_each(|e| *e = true);
            self.update_cache();
            return Ok(());
        }
        // Check every name first: a rejected call changes nothing.
        let mut listed = Vec::with_capacity(categories.len());
        for c in categories {
            match self.categories.iter().position(|k| k == c) {
                Some(i) => listed.push(i),
                None => return Err(format!("unknown log category '{c}'; declared: {}", self.categories.join(", "))),
            }
        }
        if on {
            // FMI 2.0 2.1.5: loggingOn = fmi2True with categories: only those categories.
            self.enabled.iter_mut().for_each(|e| *e = false);
            self.logging_on = true;
        }
        // loggingOn = fmi2False with categories: switch those off, leave the rest as it was.
        for i in listed {
            self.enabled[i] = on;
        }
        self.update_cache();
        Ok(())
    }

    fn category_enabled(&self, category: &str) -> bool {
        if !self.logging_on {
            return false;
        }
        match self.categories.iter().position(|k| *k == category) {
            Some(i) => self.enabled[i],
            None => true,
        }
    }

    /// True when a message of this category would reach the master (so callers can skip
    /// formatting on hot paths).
    pub fn enabled(&self, category: &str) -> bool {
        self.callback.is_some() && self.category_enabled(category)
    }

    /// Log a message. Errors and warnings are always passed on (the standard asks the FMU to
    /// report them even when debug logging is off); other categories only when enabled.
    pub fn log(&self, status: Status, category: &str, message: &str) {
        let Some(cb) = self.callback else { return };
        let always = matches!(status, Status::Error | Status::Fatal | Status::Warning | Status::Discard);
        if !always && !self.category_enabled(category) {
            return;
        }
        let cat = CString::new(category).unwrap_or_default();
        let msg = CString::new(message.replace('\0', " ")).unwrap_or_default();
        // "%s" keeps '%' in messages from being read as format directives.
        unsafe { cb(self.env, self.instance_name.as_ptr(), status as i32, cat.as_ptr(), c"%s".as_ptr(), msg.as_ptr()) };
    }

    pub fn error(&self, message: &str) {
        self.log(Status::Error, CAT_ERROR, message);
    }
    pub fn warning(&self, message: &str) {
        self.log(Status::Warning, CAT_WARNING, message);
    }
    pub fn info(&self, category: &str, message: &str) {
        self.log(Status::Ok, category, message);
    }
}
