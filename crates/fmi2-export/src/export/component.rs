//! The object behind an `fmi2Component`: its creation, the live-instance check
//! ([`component`]), the wrapper every call goes through ([`with`]: the standard's state table,
//! errors and panics as a logged fmi2Error) and the step path of fmi2GetReal/fmi2SetReal
//! ([`fast`], inlined into [`get_real`] and [`set_real`]).
//!
//! One module on purpose: the check compares the GUID's address first (its text only for a
//! component from elsewhere), and a constant has one address per codegen unit, which is one
//! module's code. Creation, the check and the inlined step path stay together, so that the
//! step path never compares the text.

use super::args::{get_args, set_args};
use super::{Fmi2Component, Fmi2Status, FMI2_ERROR, FMI2_FATAL, FMI2_OK};
use crate::calls::{Call, State};
use crate::instance::Instance;
use crate::logger::Status;
use crate::{Model, Variables};
use std::ffi::c_uint;
use std::panic::{catch_unwind, AssertUnwindSafe};

/// The first field of every [`Component`] of this layer (8 ASCII bytes); zeroed on free.
const MAGIC: u64 = 0x4d41_474c_4556_4655;

/// The object behind an `fmi2Component`. `repr(C)` with the magic number first, so that a
/// pointer to another model's instance is recognised (and rejected) before anything else
/// of it is read.
#[repr(C)]
pub struct Component<M: Model> {
    pub(super) magic: u64,
    guid: &'static str,
    pub inst: Instance<M>,
    /// Defaults (start values, possibly overridden from resources/start_values.txt) that
    /// fmi2Reset returns to.
    pub(super) defaults: M::Vars,
    /// Storage for strings handed out by fmi2GetString until the next call.
    pub(super) strings: Vec<std::ffi::CString>,
}

impl<M: Model> Component<M> {
    /// A new component on the heap, as the `fmi2Component` handed to the master. Here, beside
    /// [`component`], and out of line (not copied into fmi2Instantiate's codegen unit), so
    /// that the GUID stored is the very constant the check compares first.
    #[inline(never)]
    pub(super) fn into_handle(inst: Instance<M>, defaults: M::Vars) -> Fmi2Component {
        Box::into_raw(Box::new(Component { magic: MAGIC, guid: M::Vars::GUID, inst, defaults, strings: Vec::new() })) as Fmi2Component
    }
}

/// Resolve a component pointer: non-null, and the magic number of a live instance of `M`.
pub(super) unsafe fn component<'a, M: Model>(c: Fmi2Component) -> Option<&'a mut Component<M>> {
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
pub(super) fn with<M: Model>(c: Fmi2Component, call: Call, f: impl FnOnce(&mut Component<M>) -> Result<Status, String>) -> Fmi2Status {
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

/// The step path of fmi2GetReal/fmi2SetReal: a live instance of this model, non-null arrays,
/// then the instance's own fast path; anything else (and any failed check) goes the full way,
/// which names the problem. Panics are caught here too (none can happen on this path).
#[inline(always)]
pub(super) unsafe fn fast<M: Model>(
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
        let (vr, out) = unsafe { get_args(Call::GetReal, vr, n, v) }?;
        comp.inst.get_real(vr, out).map(|_| Status::Ok)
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
        let (vr, vals) = unsafe { set_args(Call::SetReal, vr, n, v) }?;
        comp.inst.set_real(vr, vals).map(|_| Status::Ok)
    })
}
