//! The FMI 2.0 Co-Simulation C functions, generic over a [`Model`](crate::Model).
//!
//! Every function: catches panics (`catch_unwind`), rejects null pointers and pointers that
//! are not a live instance of this model, logs the reason of every fmi2Error through the
//! master's logger and moves the instance to the error state. No global state: everything
//! lives in the `fmi2Component` the master holds.
//!
//! # Safety
//!
//! The `unsafe fn`s here are the bodies of the C functions [`export_fmi2!`](crate::export_fmi2)
//! emits, with the C signatures of FMI 2.0: each pointer argument is NULL or valid for the
//! count the call gives, as the standard requires of the master. Everything the standard
//! lets a master get wrong (NULL arrays, foreign or freed instances and FMU states, calls in
//! the wrong state) is checked here and answered with fmi2Error.
//!
//! One module per part: `component` (the object behind an `fmi2Component`, the `with`
//! wrapper every call goes through, the step path of fmi2GetReal/fmi2SetReal), `args` (the
//! master's pointers as slices and strings), `lifecycle` (instantiate, free, setup, the mode
//! changes, reset), `values` (get and set of the other types),
//! `fmu_state` (get, set, free, serialize), `step` (fmi2DoStep, fmi2CancelStep, the status
//! functions and the unsupported ones) and `c_api` (the [`export_fmi2!`](crate::export_fmi2)
//! macro).
#![allow(clippy::missing_safety_doc)]

mod args;
mod c_api;
mod component;
mod fmu_state;
mod lifecycle;
mod step;
mod values;

pub use component::{get_real, set_real, Component};
pub use fmu_state::*;
pub use lifecycle::*;
pub use step::*;
pub use values::*;

use super::logger::{LoggerFn, Status};
use std::ffi::{c_char, c_int, c_void, CStr};

pub type Fmi2Component = *mut c_void;
pub type Fmi2Status = c_int;
pub const FMI2_OK: Fmi2Status = Status::Ok as i32;
pub const FMI2_WARNING: Fmi2Status = Status::Warning as i32;
pub const FMI2_DISCARD: Fmi2Status = Status::Discard as i32;
pub const FMI2_ERROR: Fmi2Status = Status::Error as i32;
pub const FMI2_FATAL: Fmi2Status = Status::Fatal as i32;

/// `fmi2CallbackFunctions` (FMI 2.0 2.1.5).
#[repr(C)]
pub struct CallbackFunctions {
    pub logger: Option<LoggerFn>,
    pub allocate_memory: Option<unsafe extern "C" fn(usize, usize) -> *mut c_void>,
    pub free_memory: Option<unsafe extern "C" fn(*mut c_void)>,
    pub step_finished: Option<unsafe extern "C" fn(*mut c_void, c_int)>,
    pub component_environment: *mut c_void,
}

pub const TYPES_PLATFORM: &CStr = c"default";
pub const VERSION: &CStr = c"2.0";

pub fn get_types_platform() -> *const c_char {
    TYPES_PLATFORM.as_ptr()
}

pub fn get_version() -> *const c_char {
    VERSION.as_ptr()
}
