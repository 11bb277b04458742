//! Instantiation and the life of an instance: fmi2Instantiate (with the start values shipped
//! in the resources), fmi2FreeInstance, fmi2SetDebugLogging, fmi2SetupExperiment, the
//! initialization mode, fmi2Terminate and fmi2Reset.

use super::args::{cstr_opt, null, slice};
use super::component::{component, with, Component};
use super::{CallbackFunctions, Fmi2Component, Fmi2Status};
use crate::calls::Call;
use crate::instance::Instance;
use crate::logger::{Logger, Status};
use crate::{Model, VarType, Variables};
use std::ffi::{c_char, c_int};
use std::panic::{catch_unwind, AssertUnwindSafe};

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
        Component::into_handle(inst, defaults)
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
