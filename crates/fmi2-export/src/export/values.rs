//! fmi2Get* and fmi2Set* of the Integer, Boolean and String variables (the Reals, whose calls
//! are on the step path, are in `component`).

use super::args::{cstr_opt, get_args, set_args};
use super::component::with;
use super::{Fmi2Component, Fmi2Status};
use crate::calls::Call;
use crate::logger::Status;
use crate::Model;
use std::ffi::{c_char, c_int, c_uint};

pub unsafe fn get_integer<M: Model>(c: Fmi2Component, vr: *const c_uint, n: usize, v: *mut c_int) -> Fmi2Status {
    with::<M>(c, Call::GetInteger, |comp| {
        let (vr, out) = unsafe { get_args(Call::GetInteger, vr, n, v) }?;
        comp.inst.get_integer(vr, out).map(|_| Status::Ok)
    })
}

pub unsafe fn get_boolean<M: Model>(c: Fmi2Component, vr: *const c_uint, n: usize, v: *mut c_int) -> Fmi2Status {
    with::<M>(c, Call::GetBoolean, |comp| {
        let (vr, out) = unsafe { get_args(Call::GetBoolean, vr, n, v) }?;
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
        let (vr, out) = unsafe { get_args(Call::GetString, vr, n, v) }?;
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

pub unsafe fn set_integer<M: Model>(c: Fmi2Component, vr: *const c_uint, n: usize, v: *const c_int) -> Fmi2Status {
    with::<M>(c, Call::SetInteger, |comp| {
        let (vr, vals) = unsafe { set_args(Call::SetInteger, vr, n, v) }?;
        comp.inst.set_integer(vr, vals).map(|_| Status::Ok)
    })
}

pub unsafe fn set_boolean<M: Model>(c: Fmi2Component, vr: *const c_uint, n: usize, v: *const c_int) -> Fmi2Status {
    with::<M>(c, Call::SetBoolean, |comp| {
        let (vr, vals) = unsafe { set_args(Call::SetBoolean, vr, n, v) }?;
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
        let (vr, ptrs) = unsafe { set_args(Call::SetString, vr, n, v) }?;
        let mut vals = Vec::with_capacity(n);
        for &p in ptrs {
            vals.push(unsafe { cstr_opt(p) }.ok_or_else(|| "fmi2SetString: a value is null or not UTF-8".to_string())?.to_owned());
        }
        comp.inst.set_string(vr, &vals).map(|_| Status::Ok)
    })
}
