//! FMU states: fmi2GetFMUstate, fmi2SetFMUstate, fmi2FreeFMUstate and their serialization.
//! The instance owns every state it hands out, so that a foreign or freed pointer is refused.

use super::args::{null, slice, slice_mut};
use super::component::with;
use super::{Fmi2Component, Fmi2Status};
use crate::calls::Call;
use crate::instance::Snapshot;
use crate::logger::Status;
use crate::Model;
use std::ffi::{c_char, c_void};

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
