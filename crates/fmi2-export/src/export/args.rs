//! The master's arguments as Rust values: (pointer, count) pairs as slices, C strings as
//! `&str`, and the message for a null pointer.

use std::ffi::{c_char, CStr};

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
