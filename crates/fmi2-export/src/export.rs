//! The FMI 2.0 Co-Simulation C functions, generic over a [`Model`].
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
#![allow(clippy::missing_safety_doc)]

use super::calls::{Call, State};
use super::instance::{Instance, Snapshot};
use super::logger::{Logger, LoggerFn, Status};
use super::{Model, VarType, Variables};
use std::ffi::{c_char, c_int, c_uint, c_void, CStr};
use std::panic::{catch_unwind, AssertUnwindSafe};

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

const MAGIC: u64 = 0x4d41_474c_4556_4655; // "MAGLEVFU"

/// The object behind an `fmi2Component`. `repr(C)` with the magic number first, so that a
/// pointer to another model's instance is recognised (and rejected) before anything else
/// of it is read.
#[repr(C)]
pub struct Component<M: Model> {
    magic: u64,
    guid: &'static str,
    pub inst: Instance<M>,
    /// Defaults (start values, possibly overridden from resources/start_values.txt) that
    /// fmi2Reset returns to.
    defaults: M::Vars,
    /// Storage for strings handed out by fmi2GetString until the next call.
    strings: Vec<std::ffi::CString>,
}

pub const TYPES_PLATFORM: &CStr = c"default";
pub const VERSION: &CStr = c"2.0";

/// Resolve a component pointer: non-null, and the magic number of a live instance of `M`.
unsafe fn component<'a, M: Model>(c: Fmi2Component) -> Option<&'a mut Component<M>> {
    if c.is_null() || !(c as usize).is_multiple_of(std::mem::align_of::<Component<M>>()) {
        return None;
    }
    let comp = unsafe { &mut *(c as *mut Component<M>) };
    // The GUID of an instance of this binary is this very constant: compare the pointer
    // first, the text (38 bytes) only for a component from elsewhere.
    // The magic number first: only then is `guid` known to be a string of some instance.
    if comp.magic != MAGIC {
        return None;
    }
    let same_guid =
        (std::ptr::eq(comp.guid.as_ptr(), M::Vars::GUID.as_ptr()) && comp.guid.len() == M::Vars::GUID.len()) || comp.guid == M::Vars::GUID;
    if !same_guid {
        return None;
    }
    Some(comp)
}

/// Run `f` on the instance if the standard's table allows `call` in its state; translate
/// `Err` and panics into a logged fmi2Error.
fn with<M: Model>(c: Fmi2Component, call: Call, f: impl FnOnce(&mut Component<M>) -> Result<Status, String>) -> Fmi2Status {
    let res = catch_unwind(AssertUnwindSafe(|| {
        let Some(comp) = (unsafe { component::<M>(c) }) else {
            return FMI2_ERROR;
        };
        if comp.inst.state == State::Fatal {
            return FMI2_FATAL;
        }
        comp.inst.trace(call.name());
        match call.check(comp.inst.state).and_then(|()| f(comp)) {
            Ok(s) => s as i32,
            Err(msg) => {
                comp.inst.log.error(&msg);
                comp.inst.state = State::Error;
                FMI2_ERROR
            }
        }
    }));
    match res {
        Ok(s) => s,
        Err(panic) => {
            let what = panic
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| panic.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "unknown panic".into());
            // The instance may be inconsistent after a panic: only reset or free from here.
            let _ = catch_unwind(AssertUnwindSafe(|| {
                if let Some(comp) = unsafe { component::<M>(c) } {
                    comp.inst.log.error(&format!("{}: internal error (panic caught): {what}", call.name()));
                    comp.inst.state = State::Error;
                }
            }));
            FMI2_ERROR
        }
    }
}

/// Slices from the master's (pointer, count) pairs; `None` for a null pointer with n > 0.
unsafe fn slice<'a, T>(p: *const T, n: usize) -> Option<&'a [T]> {
    if n == 0 {
        Some(&[])
    } else if p.is_null() {
        None
    } else {
        Some(unsafe { std::slice::from_raw_parts(p, n) })
    }
}

unsafe fn slice_mut<'a, T>(p: *mut T, n: usize) -> Option<&'a mut [T]> {
    if n == 0 {
        Some(&mut [])
    } else if p.is_null() {
        None
    } else {
        Some(unsafe { std::slice::from_raw_parts_mut(p, n) })
    }
}

fn null(call: &str, what: &str) -> String {
    format!("{call}: argument '{what}' is a null pointer")
}

unsafe fn cstr_opt<'a>(p: *const c_char) -> Option<&'a str> {
    if p.is_null() {
        None
    } else {
        unsafe { CStr::from_ptr(p) }.to_str().ok()
    }
}

/// Start-value overrides shipped in `resources/start_values.txt` (lines `name = value`),
/// written when a workflow re-packages an FMU with fitted parameters.
fn apply_start_overrides<V: Variables>(vars: &mut V, resource_location: Option<&str>) -> Result<(), String> {
    let Some(loc) = resource_location else { return Ok(()) };
    let Some(dir) = uri_to_path(loc) else { return Ok(()) };
    let path = dir.join("start_values.txt");
    let Ok(text) = std::fs::read_to_string(&path) else { return Ok(()) };
    for (n, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let bad = || format!("{}:{}: expected 'name = value', got '{line}'", path.display(), n + 1);
        let (name, value) = line.split_once('=').ok_or_else(bad)?;
        let (name, value) = (name.trim(), value.trim());
        let vr = V::INFO.iter().position(|i| i.name == name).ok_or_else(|| format!("{}:{}: no variable '{name}'", path.display(), n + 1))?
            as u32;
        let ok = match V::INFO[vr as usize].ty {
            VarType::Real => value.parse::<f64>().ok().filter(|v| v.is_finite()).map(|v| vars.set_real(vr, v)),
            VarType::Integer => value.parse::<i32>().ok().map(|v| vars.set_integer(vr, v)),
            VarType::Boolean => match value {
                "true" | "1" => Some(vars.set_boolean(vr, true)),
                "false" | "0" => Some(vars.set_boolean(vr, false)),
                _ => None,
            },
            VarType::String => Some(vars.set_string(vr, value.trim_matches('"'))),
        };
        if ok.is_none() {
            return Err(bad());
        }
    }
    Ok(())
}

/// `file:///a/b`, `file:/a/b`, `file://localhost/a/b` → `/a/b` (percent-decoded).
pub fn uri_to_path(uri: &str) -> Option<std::path::PathBuf> {
    let rest = uri.strip_prefix("file://localhost").or_else(|| uri.strip_prefix("file://")).or_else(|| uri.strip_prefix("file:"))?;
    let mut bytes = Vec::with_capacity(rest.len());
    let b = rest.as_bytes();
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'%' && i + 2 < b.len() {
            if let Ok(v) = u8::from_str_radix(std::str::from_utf8(&b[i + 1..i + 3]).ok()?, 16) {
                bytes.push(v);
                i += 3;
                continue;
            }
        }
        bytes.push(b[i]);
        i += 1;
    }
    Some(std::path::PathBuf::from(String::from_utf8(bytes).ok()?))
}

pub fn get_types_platform() -> *const c_char {
    TYPES_PLATFORM.as_ptr()
}

pub fn get_version() -> *const c_char {
    VERSION.as_ptr()
}

/// fmi2Instantiate: checks the FMU type and the GUID; returns null (after logging) on error.
pub unsafe fn instantiate<M: Model>(
    instance_name: *const c_char,
    fmu_type: c_int,
    guid: *const c_char,
    resource_location: *const c_char,
    functions: *const CallbackFunctions,
    _visible: c_int,
    logging_on: c_int,
) -> Fmi2Component {
    let r = catch_unwind(AssertUnwindSafe(|| {
        if functions.is_null() {
            return std::ptr::null_mut();
        }
        let cb = unsafe { &*functions };
        let name = unsafe { cstr_opt(instance_name) }.unwrap_or("");
        let log = Logger::new(cb.logger, cb.component_environment, name, logging_on != 0, M::Vars::LOG_CATEGORIES);
        if instance_name.is_null() || name.is_empty() {
            log.error("fmi2Instantiate: instanceName is null or empty");
            return std::ptr::null_mut();
        }
        if fmu_type != 1 {
            log.error(&format!(
                "fmi2Instantiate: {} supports Co-Simulation only (fmuType = fmi2CoSimulation = 1, got {fmu_type})",
                M::Vars::MODEL_IDENTIFIER
            ));
            return std::ptr::null_mut();
        }
        let g = unsafe { cstr_opt(guid) };
        if g != Some(M::Vars::GUID) {
            log.error(&format!(
                "fmi2Instantiate: GUID {:?} does not match this binary of {} ({}); the modelDescription.xml belongs to another build",
                g.unwrap_or("<null>"),
                M::Vars::MODEL_IDENTIFIER,
                M::Vars::GUID
            ));
            return std::ptr::null_mut();
        }
        let mut defaults = M::Vars::default();
        if let Err(e) = apply_start_overrides(&mut defaults, unsafe { cstr_opt(resource_location) }) {
            log.error(&format!("fmi2Instantiate: {e}"));
            return std::ptr::null_mut();
        }
        let mut inst = Instance::<M>::new(log);
        inst.vars = defaults.clone();
        inst.model = M::new(&inst.vars);
        let comp = Box::new(Component { magic: MAGIC, guid: M::Vars::GUID, inst, defaults, strings: Vec::new() });
        Box::into_raw(comp) as Fmi2Component
    }));
    r.unwrap_or(std::ptr::null_mut())
}

pub unsafe fn free_instance<M: Model>(c: Fmi2Component) {
    let _ = catch_unwind(AssertUnwindSafe(|| {
        if let Some(comp) = unsafe { component::<M>(c) } {
            comp.magic = 0;
            // SAFETY: the pointer came from Box::into_raw in instantiate and is live (magic).
            drop(unsafe { Box::from_raw(comp as *mut Component<M>) });
        }
    }));
}

pub unsafe fn set_debug_logging<M: Model>(c: Fmi2Component, on: c_int, n: usize, cats: *const *const c_char) -> Fmi2Status {
    with::<M>(c, Call::SetDebugLogging, |comp| {
        let list = unsafe { slice(cats, n) }.ok_or_else(|| null("fmi2SetDebugLogging", "categories"))?;
        let mut names = Vec::with_capacity(n);
        for &p in list {
            names.push(unsafe { cstr_opt(p) }.ok_or_else(|| null("fmi2SetDebugLogging", "categories[i]"))?.to_owned());
        }
        comp.inst.log.set_debug_logging(on != 0, &names).map_err(|e| format!("fmi2SetDebugLogging: {e}"))?;
        Ok(Status::Ok)
    })
}

pub unsafe fn setup_experiment<M: Model>(
    c: Fmi2Component,
    tol_defined: c_int,
    tol: f64,
    start: f64,
    stop_defined: c_int,
    stop: f64,
) -> Fmi2Status {
    with::<M>(c, Call::SetupExperiment, |comp| {
        comp.inst.setup_experiment((tol_defined != 0).then_some(tol), start, (stop_defined != 0).then_some(stop)).map(|_| Status::Ok)
    })
}

pub unsafe fn enter_initialization_mode<M: Model>(c: Fmi2Component) -> Fmi2Status {
    with::<M>(c, Call::EnterInitializationMode, |comp| comp.inst.enter_initialization_mode().map(|_| Status::Ok))
}

pub unsafe fn exit_initialization_mode<M: Model>(c: Fmi2Component) -> Fmi2Status {
    with::<M>(c, Call::ExitInitializationMode, |comp| comp.inst.exit_initialization_mode().map(|_| Status::Ok))
}

pub unsafe fn terminate<M: Model>(c: Fmi2Component) -> Fmi2Status {
    with::<M>(c, Call::Terminate, |comp| comp.inst.terminate().map(|_| Status::Ok))
}

pub unsafe fn reset<M: Model>(c: Fmi2Component) -> Fmi2Status {
    with::<M>(c, Call::Reset, |comp| {
        comp.inst.reset()?;
        comp.inst.vars = comp.defaults.clone();
        comp.inst.model = M::new(&comp.inst.vars);
        Ok(Status::Ok)
    })
}

/// The step path of fmi2GetReal/fmi2SetReal: a live instance of this model, non-null arrays,
/// then the instance's own fast path; anything else (and any failed check) goes the full way,
/// which names the problem. Panics are caught here too (none can happen on this path).
#[inline(always)]
unsafe fn fast<M: Model>(
    c: Fmi2Component,
    vr: *const c_uint,
    n: usize,
    values_null: bool,
    f: impl FnOnce(&mut Instance<M>, &[u32]) -> bool,
) -> bool {
    if vr.is_null() || values_null || n == 0 {
        return false;
    }
    catch_unwind(AssertUnwindSafe(|| match unsafe { component::<M>(c) } {
        Some(comp) => f(&mut comp.inst, unsafe { std::slice::from_raw_parts(vr, n) }),
        None => false,
    }))
    .unwrap_or(false)
}

pub unsafe fn get_real<M: Model>(c: Fmi2Component, vr: *const c_uint, n: usize, v: *mut f64) -> Fmi2Status {
    if unsafe { fast::<M>(c, vr, n, v.is_null(), |inst, vr| inst.get_real_fast(vr, std::slice::from_raw_parts_mut(v, n))) } {
        return FMI2_OK;
    }
    unsafe { get_real_full::<M>(c, vr, n, v) }
}

/// fmi2GetReal the full way (out of line, so that the step path saves no registers).
#[inline(never)]
unsafe fn get_real_full<M: Model>(c: Fmi2Component, vr: *const c_uint, n: usize, v: *mut f64) -> Fmi2Status {
    with::<M>(c, Call::GetReal, |comp| {
        let vr = unsafe { slice(vr, n) }.ok_or_else(|| null("fmi2GetReal", "vr"))?;
        let out = unsafe { slice_mut(v, n) }.ok_or_else(|| null("fmi2GetReal", "value"))?;
        comp.inst.get_real(vr, out).map(|_| Status::Ok)
    })
}

pub unsafe fn get_integer<M: Model>(c: Fmi2Component, vr: *const c_uint, n: usize, v: *mut c_int) -> Fmi2Status {
    with::<M>(c, Call::GetInteger, |comp| {
        let vr = unsafe { slice(vr, n) }.ok_or_else(|| null("fmi2GetInteger", "vr"))?;
        let out = unsafe { slice_mut(v, n) }.ok_or_else(|| null("fmi2GetInteger", "value"))?;
        comp.inst.get_integer(vr, out).map(|_| Status::Ok)
    })
}

pub unsafe fn get_boolean<M: Model>(c: Fmi2Component, vr: *const c_uint, n: usize, v: *mut c_int) -> Fmi2Status {
    with::<M>(c, Call::GetBoolean, |comp| {
        let vr = unsafe { slice(vr, n) }.ok_or_else(|| null("fmi2GetBoolean", "vr"))?;
        let out = unsafe { slice_mut(v, n) }.ok_or_else(|| null("fmi2GetBoolean", "value"))?;
        // No allocation on the step path: a stack buffer for the usual few values.
        let mut stack = [false; 32];
        let mut heap = Vec::new();
        let tmp: &mut [bool] = if n <= stack.len() {
            &mut stack[..n]
        } else {
            heap.resize(n, false);
            &mut heap
        };
        comp.inst.get_boolean(vr, tmp)?;
        for (o, &b) in out.iter_mut().zip(tmp.iter()) {
            *o = b as c_int;
        }
        Ok(Status::Ok)
    })
}

pub unsafe fn get_string<M: Model>(c: Fmi2Component, vr: *const c_uint, n: usize, v: *mut *const c_char) -> Fmi2Status {
    with::<M>(c, Call::GetString, |comp| {
        let vr = unsafe { slice(vr, n) }.ok_or_else(|| null("fmi2GetString", "vr"))?;
        let out = unsafe { slice_mut(v, n) }.ok_or_else(|| null("fmi2GetString", "value"))?;
        comp.strings.clear();
        for &r in vr {
            let s = comp.inst.get_string_checked(r)?;
            comp.strings.push(std::ffi::CString::new(s.replace('\0', "")).unwrap_or_default());
        }
        for (o, s) in out.iter_mut().zip(&comp.strings) {
            *o = s.as_ptr();
        }
        Ok(Status::Ok)
    })
}

pub unsafe fn set_real<M: Model>(c: Fmi2Component, vr: *const c_uint, n: usize, v: *const f64) -> Fmi2Status {
    if unsafe { fast::<M>(c, vr, n, v.is_null(), |inst, vr| inst.set_real_fast(vr, std::slice::from_raw_parts(v, n))) } {
        return FMI2_OK;
    }
    unsafe { set_real_full::<M>(c, vr, n, v) }
}

/// fmi2SetReal the full way (out of line, so that the step path saves no registers).
#[inline(never)]
unsafe fn set_real_full<M: Model>(c: Fmi2Component, vr: *const c_uint, n: usize, v: *const f64) -> Fmi2Status {
    with::<M>(c, Call::SetReal, |comp| {
        let vr = unsafe { slice(vr, n) }.ok_or_else(|| null("fmi2SetReal", "vr"))?;
        let vals = unsafe { slice(v, n) }.ok_or_else(|| null("fmi2SetReal", "value"))?;
        comp.inst.set_real(vr, vals).map(|_| Status::Ok)
    })
}

pub unsafe fn set_integer<M: Model>(c: Fmi2Component, vr: *const c_uint, n: usize, v: *const c_int) -> Fmi2Status {
    with::<M>(c, Call::SetInteger, |comp| {
        let vr = unsafe { slice(vr, n) }.ok_or_else(|| null("fmi2SetInteger", "vr"))?;
        let vals = unsafe { slice(v, n) }.ok_or_else(|| null("fmi2SetInteger", "value"))?;
        comp.inst.set_integer(vr, vals).map(|_| Status::Ok)
    })
}

pub unsafe fn set_boolean<M: Model>(c: Fmi2Component, vr: *const c_uint, n: usize, v: *const c_int) -> Fmi2Status {
    with::<M>(c, Call::SetBoolean, |comp| {
        let vr = unsafe { slice(vr, n) }.ok_or_else(|| null("fmi2SetBoolean", "vr"))?;
        let vals = unsafe { slice(v, n) }.ok_or_else(|| null("fmi2SetBoolean", "value"))?;
        let mut stack = [false; 32];
        let heap: Vec<bool>;
        let b: &[bool] = if n <= stack.len() {
            for (d, &x) in stack.iter_mut().zip(vals) {
                *d = x != 0;
            }
            &stack[..n]
        } else {
            heap = vals.iter().map(|&x| x != 0).collect();
            &heap
        };
        comp.inst.set_boolean(vr, b).map(|_| Status::Ok)
    })
}

pub unsafe fn set_string<M: Model>(c: Fmi2Component, vr: *const c_uint, n: usize, v: *const *const c_char) -> Fmi2Status {
    with::<M>(c, Call::SetString, |comp| {
        let vr = unsafe { slice(vr, n) }.ok_or_else(|| null("fmi2SetString", "vr"))?;
        let ptrs = unsafe { slice(v, n) }.ok_or_else(|| null("fmi2SetString", "value"))?;
        let mut vals = Vec::with_capacity(n);
        for &p in ptrs {
            vals.push(unsafe { cstr_opt(p) }.ok_or_else(|| "fmi2SetString: a value is null or not UTF-8".to_string())?.to_owned());
        }
        comp.inst.set_string(vr, &vals).map(|_| Status::Ok)
    })
}

pub unsafe fn get_fmu_state<M: Model>(c: Fmi2Component, state: *mut *mut c_void) -> Fmi2Status {
    with::<M>(c, Call::GetFMUstate, |comp| {
        if state.is_null() {
            return Err(null("fmi2GetFMUstate", "FMUstate"));
        }
        let snap = comp.inst.snapshot();
        let existing = unsafe { *state } as *mut Snapshot<M>;
        if !existing.is_null() {
            if !comp.inst.owns(existing) {
                return Err("fmi2GetFMUstate: *FMUstate is neither NULL nor a state of this instance".into());
            }
            // SAFETY: owned by this instance (checked above) and not freed.
            unsafe { *existing = snap };
        } else {
            let p = Box::into_raw(Box::new(snap));
            comp.inst.saved.push(p);
            unsafe { *state = p as *mut c_void };
        }
        Ok(Status::Ok)
    })
}

pub unsafe fn set_fmu_state<M: Model>(c: Fmi2Component, state: *mut c_void) -> Fmi2Status {
    with::<M>(c, Call::SetFMUstate, |comp| {
        let p = state as *mut Snapshot<M>;
        if p.is_null() || !comp.inst.owns(p) {
            return Err("fmi2SetFMUstate: FMUstate is null or not a state of this instance".into());
        }
        let snap = unsafe { &*p };
        comp.inst.restore(snap);
        Ok(Status::Ok)
    })
}

pub unsafe fn free_fmu_state<M: Model>(c: Fmi2Component, state: *mut *mut c_void) -> Fmi2Status {
    with::<M>(c, Call::FreeFMUstate, |comp| {
        if state.is_null() {
            return Err(null("fmi2FreeFMUstate", "FMUstate"));
        }
        let p = unsafe { *state } as *mut Snapshot<M>;
        if p.is_null() {
            return Ok(Status::Ok);
        }
        let Some(pos) = comp.inst.saved.iter().position(|&q| q == p) else {
            return Err("fmi2FreeFMUstate: not a state of this instance (or freed already)".into());
        };
        comp.inst.saved.swap_remove(pos);
        drop(unsafe { Box::from_raw(p) });
        unsafe { *state = std::ptr::null_mut() };
        Ok(Status::Ok)
    })
}

pub unsafe fn serialized_fmu_state_size<M: Model>(c: Fmi2Component, state: *mut c_void, size: *mut usize) -> Fmi2Status {
    with::<M>(c, Call::SerializedFMUstateSize, |comp| {
        let p = state as *mut Snapshot<M>;
        if p.is_null() || !comp.inst.owns(p) || size.is_null() {
            return Err("fmi2SerializedFMUstateSize: FMUstate is not a state of this instance, or size is null".into());
        }
        let bytes = comp.inst.serialize(unsafe { &*p })?;
        unsafe { *size = bytes.len() };
        Ok(Status::Ok)
    })
}

pub unsafe fn serialize_fmu_state<M: Model>(c: Fmi2Component, state: *mut c_void, out: *mut c_char, size: usize) -> Fmi2Status {
    with::<M>(c, Call::SerializeFMUstate, |comp| {
        let p = state as *mut Snapshot<M>;
        if p.is_null() || !comp.inst.owns(p) {
            return Err("fmi2SerializeFMUstate: FMUstate is not a state of this instance".into());
        }
        let bytes = comp.inst.serialize(unsafe { &*p })?;
        if bytes.len() > size {
            return Err(format!(
                "fmi2SerializeFMUstate: buffer of {size} bytes, state needs {} (ask fmi2SerializedFMUstateSize)",
                bytes.len()
            ));
        }
        let dst = unsafe { slice_mut(out as *mut u8, bytes.len()) }.ok_or_else(|| null("fmi2SerializeFMUstate", "serializedState"))?;
        dst.copy_from_slice(&bytes);
        Ok(Status::Ok)
    })
}

pub unsafe fn deserialize_fmu_state<M: Model>(c: Fmi2Component, data: *const c_char, size: usize, state: *mut *mut c_void) -> Fmi2Status {
    with::<M>(c, Call::DeSerializeFMUstate, |comp| {
        let bytes = unsafe { slice(data as *const u8, size) }.ok_or_else(|| null("fmi2DeSerializeFMUstate", "serializedState"))?;
        if state.is_null() {
            return Err(null("fmi2DeSerializeFMUstate", "FMUstate"));
        }
        let snap = comp.inst.deserialize(bytes)?;
        let existing = unsafe { *state } as *mut Snapshot<M>;
        if !existing.is_null() && comp.inst.owns(existing) {
            unsafe { *existing = snap };
        } else {
            let p = Box::into_raw(Box::new(snap));
            comp.inst.saved.push(p);
            unsafe { *state = p as *mut c_void };
        }
        Ok(Status::Ok)
    })
}

pub unsafe fn get_directional_derivative<M: Model>(c: Fmi2Component) -> Fmi2Status {
    with::<M>(c, Call::GetDirectionalDerivative, |_| {
        Err("fmi2GetDirectionalDerivative: not provided (providesDirectionalDerivative = false)".into())
    })
}

pub unsafe fn set_real_input_derivatives<M: Model>(c: Fmi2Component) -> Fmi2Status {
    with::<M>(c, Call::SetRealInputDerivatives, |_| Err("fmi2SetRealInputDerivatives: not supported (canInterpolateInputs = false)".into()))
}

pub unsafe fn get_real_output_derivatives<M: Model>(c: Fmi2Component) -> Fmi2Status {
    with::<M>(c, Call::GetRealOutputDerivatives, |_| {
        Err("fmi2GetRealOutputDerivatives: not supported (maxOutputDerivativeOrder = 0)".into())
    })
}

pub unsafe fn do_step<M: Model>(c: Fmi2Component, t: f64, h: f64, _no_set_prior: c_int) -> Fmi2Status {
    with::<M>(c, Call::DoStep, |comp| comp.inst.do_step(t, h))
}

pub unsafe fn cancel_step<M: Model>(c: Fmi2Component) -> Fmi2Status {
    with::<M>(c, Call::CancelStep, |comp| {
        Err(format!("fmi2CancelStep: no asynchronous step is running (fmi2DoStep is synchronous; state '{}')", comp.inst.state.name()))
    })
}

pub unsafe fn get_status<M: Model>(c: Fmi2Component, kind: c_int, value: *mut c_int) -> Fmi2Status {
    with::<M>(c, Call::GetStatus, |_| {
        if value.is_null() {
            return Err(null("fmi2GetStatus", "value"));
        }
        match kind {
            0 => {
                // fmi2DoStepStatus: only meaningful while a step is pending; none ever is.
                Err("fmi2GetStatus(fmi2DoStepStatus): no asynchronous step is pending".into())
            }
            _ => Err(format!("fmi2GetStatus: status kind {kind} is not of type fmi2Status")),
        }
    })
}

pub unsafe fn get_real_status<M: Model>(c: Fmi2Component, kind: c_int, value: *mut f64) -> Fmi2Status {
    with::<M>(c, Call::GetRealStatus, |comp| {
        if value.is_null() {
            return Err(null("fmi2GetRealStatus", "value"));
        }
        if kind == 2 {
            unsafe { *value = comp.inst.last_successful_time() };
            Ok(Status::Ok)
        } else {
            Err(format!("fmi2GetRealStatus: status kind {kind} is not fmi2LastSuccessfulTime (2)"))
        }
    })
}

pub unsafe fn get_integer_status<M: Model>(c: Fmi2Component, kind: c_int, value: *mut c_int) -> Fmi2Status {
    with::<M>(c, Call::GetIntegerStatus, |_| {
        if value.is_null() {
            return Err(null("fmi2GetIntegerStatus", "value"));
        }
        Err(format!("fmi2GetIntegerStatus: no Integer status of kind {kind} is defined"))
    })
}

pub unsafe fn get_boolean_status<M: Model>(c: Fmi2Component, kind: c_int, value: *mut c_int) -> Fmi2Status {
    with::<M>(c, Call::GetBooleanStatus, |_| {
        if value.is_null() {
            return Err(null("fmi2GetBooleanStatus", "value"));
        }
        if kind == 3 {
            // fmi2Terminated: the slave never asks to end the simulation by itself.
            unsafe { *value = 0 };
            Ok(Status::Ok)
        } else {
            Err(format!("fmi2GetBooleanStatus: status kind {kind} is not fmi2Terminated (3)"))
        }
    })
}

pub unsafe fn get_string_status<M: Model>(c: Fmi2Component, kind: c_int, value: *mut *const c_char) -> Fmi2Status {
    with::<M>(c, Call::GetStringStatus, |_| {
        if value.is_null() {
            return Err(null("fmi2GetStringStatus", "value"));
        }
        if kind == 1 {
            unsafe { *value = c"".as_ptr() };
            Ok(Status::Ok)
        } else {
            Err(format!("fmi2GetStringStatus: status kind {kind} is not fmi2PendingStatus (1)"))
        }
    })
}

/// Export the FMI 2.0 Co-Simulation C API for one model type. Use once per cdylib:
/// `fmi2_export::export_fmi2!(my_crate::MyModel);`
#[macro_export]
macro_rules! export_fmi2 {
    ($model:ty) => {
        mod __fmi2_exports {
            #![allow(non_snake_case, clippy::missing_safety_doc)]
            use super::*;
            use std::ffi::{c_char, c_int, c_uint, c_void};
            use $crate::export as x;
            type M = $model;

            #[no_mangle]
            pub extern "C" fn fmi2GetTypesPlatform() -> *const c_char {
                x::get_types_platform()
            }
            #[no_mangle]
            pub extern "C" fn fmi2GetVersion() -> *const c_char {
                x::get_version()
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetDebugLogging(c: *mut c_void, on: c_int, n: usize, cats: *const *const c_char) -> c_int {
                unsafe { x::set_debug_logging::<M>(c, on, n, cats) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2Instantiate(
                name: *const c_char,
                ty: c_int,
                guid: *const c_char,
                res: *const c_char,
                f: *const x::CallbackFunctions,
                visible: c_int,
                logging: c_int,
            ) -> *mut c_void {
                unsafe { x::instantiate::<M>(name, ty, guid, res, f, visible, logging) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2FreeInstance(c: *mut c_void) {
                unsafe { x::free_instance::<M>(c) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetupExperiment(
                c: *mut c_void,
                tol_def: c_int,
                tol: f64,
                start: f64,
                stop_def: c_int,
                stop: f64,
            ) -> c_int {
                unsafe { x::setup_experiment::<M>(c, tol_def, tol, start, stop_def, stop) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2EnterInitializationMode(c: *mut c_void) -> c_int {
                unsafe { x::enter_initialization_mode::<M>(c) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2ExitInitializationMode(c: *mut c_void) -> c_int {
                unsafe { x::exit_initialization_mode::<M>(c) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2Terminate(c: *mut c_void) -> c_int {
                unsafe { x::terminate::<M>(c) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2Reset(c: *mut c_void) -> c_int {
                unsafe { x::reset::<M>(c) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetReal(c: *mut c_void, vr: *const c_uint, n: usize, v: *mut f64) -> c_int {
                unsafe { x::get_real::<M>(c, vr, n, v) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetInteger(c: *mut c_void, vr: *const c_uint, n: usize, v: *mut c_int) -> c_int {
                unsafe { x::get_integer::<M>(c, vr, n, v) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetBoolean(c: *mut c_void, vr: *const c_uint, n: usize, v: *mut c_int) -> c_int {
                unsafe { x::get_boolean::<M>(c, vr, n, v) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetString(c: *mut c_void, vr: *const c_uint, n: usize, v: *mut *const c_char) -> c_int {
                unsafe { x::get_string::<M>(c, vr, n, v) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetReal(c: *mut c_void, vr: *const c_uint, n: usize, v: *const f64) -> c_int {
                unsafe { x::set_real::<M>(c, vr, n, v) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetInteger(c: *mut c_void, vr: *const c_uint, n: usize, v: *const c_int) -> c_int {
                unsafe { x::set_integer::<M>(c, vr, n, v) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetBoolean(c: *mut c_void, vr: *const c_uint, n: usize, v: *const c_int) -> c_int {
                unsafe { x::set_boolean::<M>(c, vr, n, v) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetString(c: *mut c_void, vr: *const c_uint, n: usize, v: *const *const c_char) -> c_int {
                unsafe { x::set_string::<M>(c, vr, n, v) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetFMUstate(c: *mut c_void, s: *mut *mut c_void) -> c_int {
                unsafe { x::get_fmu_state::<M>(c, s) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetFMUstate(c: *mut c_void, s: *mut c_void) -> c_int {
                unsafe { x::set_fmu_state::<M>(c, s) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2FreeFMUstate(c: *mut c_void, s: *mut *mut c_void) -> c_int {
                unsafe { x::free_fmu_state::<M>(c, s) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SerializedFMUstateSize(c: *mut c_void, s: *mut c_void, size: *mut usize) -> c_int {
                unsafe { x::serialized_fmu_state_size::<M>(c, s, size) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SerializeFMUstate(c: *mut c_void, s: *mut c_void, out: *mut c_char, size: usize) -> c_int {
                unsafe { x::serialize_fmu_state::<M>(c, s, out, size) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2DeSerializeFMUstate(
                c: *mut c_void,
                data: *const c_char,
                size: usize,
                s: *mut *mut c_void,
            ) -> c_int {
                unsafe { x::deserialize_fmu_state::<M>(c, data, size, s) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetDirectionalDerivative(
                c: *mut c_void,
                _vu: *const c_uint,
                _nu: usize,
                _vk: *const c_uint,
                _nk: usize,
                _dvk: *const f64,
                _dvu: *mut f64,
            ) -> c_int {
                unsafe { x::get_directional_derivative::<M>(c) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetRealInputDerivatives(
                c: *mut c_void,
                _vr: *const c_uint,
                _n: usize,
                _order: *const c_int,
                _v: *const f64,
            ) -> c_int {
                unsafe { x::set_real_input_derivatives::<M>(c) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetRealOutputDerivatives(
                c: *mut c_void,
                _vr: *const c_uint,
                _n: usize,
                _order: *const c_int,
                _v: *mut f64,
            ) -> c_int {
                unsafe { x::get_real_output_derivatives::<M>(c) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2DoStep(c: *mut c_void, t: f64, h: f64, no_set_prior: c_int) -> c_int {
                unsafe { x::do_step::<M>(c, t, h, no_set_prior) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2CancelStep(c: *mut c_void) -> c_int {
                unsafe { x::cancel_step::<M>(c) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetStatus(c: *mut c_void, kind: c_int, v: *mut c_int) -> c_int {
                unsafe { x::get_status::<M>(c, kind, v) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetRealStatus(c: *mut c_void, kind: c_int, v: *mut f64) -> c_int {
                unsafe { x::get_real_status::<M>(c, kind, v) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetIntegerStatus(c: *mut c_void, kind: c_int, v: *mut c_int) -> c_int {
                unsafe { x::get_integer_status::<M>(c, kind, v) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetBooleanStatus(c: *mut c_void, kind: c_int, v: *mut c_int) -> c_int {
                unsafe { x::get_boolean_status::<M>(c, kind, v) }
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetStringStatus(c: *mut c_void, kind: c_int, v: *mut *const c_char) -> c_int {
                unsafe { x::get_string_status::<M>(c, kind, v) }
            }
        }
    };
}
