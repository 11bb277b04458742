//! The master's arguments as Rust values: (pointer, count) pairs as slices (the arrays of a
//! get or set call), C strings as `&str`, and the message for a null pointer.

use crate::calls::Call;
use std::ffi::{c_char, c_uint, CStr};

/// Slices from the master's (pointer, count) pairs; `None` for a null pointer with n > 0.
pub(super) unsafe fn slice<'a, T>(p: *const T, n: usize) -> Option<&'a [T]> {
    if n == 0 {
        Some(&[])
    } else if p.is_null() {
        None
    } else {
        Some(unsafe { std::slice::from_raw_parts(p, n) })
    }
}

pub(super) unsafe fn slice_mut<'a, T>(p: *mut T, n: usize) -> Option<&'a mut [T]> {
    if n == 0 {
        Some(&mut [])
    } else if p.is_null() {
        None
    } else {
        Some(unsafe { std::slice::from_raw_parts_mut(p, n) })
    }
}

/// The arrays of an fmi2Get* call: the value references and the values to fill.
pub(super) unsafe fn get_args<'a, T>(call: Call, vr: *const c_uint, n: usize, v: *mut T) -> Result<(&'a [u32], &'a mut [T]), String> {
    let vr = unsafe { slice(vr, n) }.ok_or_else(|| null(call.name(), "vr"))?;
    let out = unsafe { slice_mut(v, n) }.ok_or_else(|| null(call.name(), "value"))?;
    Ok((vr, out))
}

/// The arrays of an fmi2Set* call: the value references and their values.
pub(super) unsafe fn set_args<'a, T>(call: Call, vr: *const c_uint, n: usize, v: *const T) -> Result<(&'a [u32], &'a [T]), String> {
    let vr = unsafe { slice(vr, n) }.ok_or_else(|| null(call.name(), "vr"))?;
    let vals = unsafe { slice(v, n) }.ok_or_else(|| null(call.name(), "value"))?;
    Ok((vr, vals))
}

/// The `value` of an fmi2Get*Status call, to write the status to.
pub(super) unsafe fn status_out<'a, T>(call: Call, value: *mut T) -> Result<&'a mut T, String> {
    unsafe { value.as_mut() }.ok_or_else(|| null(call.name(), "value"))
}

pub(super) fn null(call: &str, what: &str) -> String {
    format!("{call}: argument '{what}' is a null pointer")
}

pub(super) unsafe fn cstr_opt<'a>(p: *const c_char) -> Option<&'a str> {
    if p.is_null() {
        None
    } else {
        unsafe { CStr::from_ptr(p) }.to_str().ok()
    }
}
