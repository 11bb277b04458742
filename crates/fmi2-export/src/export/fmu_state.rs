//! FMU states: fmi2GetFMUstate, fmi2SetFMUstate, fmi2FreeFMUstate and their serialization.
//! The instance owns every state it hands out, so that a foreign or freed pointer is refused.

use super::args::{null, slice, slice_mut};
use super::component::{with, Component};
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
        if !existing.is_null() && !comp.inst.owns(existing) {
            return Err("fmi2GetFMUstate: *FMUstate is neither NULL nor a state of this instance".into());
        }
        unsafe { hand_out(comp, state, existing, snap) };
        Ok(Status::Ok)
    })
}

pub unsafe fn set_fmu_state<M: Model>(c: Fmi2Component, state: *mut c_void) -> Fmi2Status {
    with::<M>(c, Call::SetFMUstate, |comp| {
        let snap = own(comp, state).ok_or("fmi2SetFMUstate: FMUstate is null or not a state of this instance")?;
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
        let (Some(snap), false) = (own(comp, state), size.is_null()) else {
            return Err("fmi2SerializedFMUstateSize: FMUstate is not a state of this instance, or size is null".into());
        };
        let bytes = comp.inst.serialize(snap)?;
        unsafe { *size = bytes.len() };
        Ok(Status::Ok)
    })
}

pub unsafe fn serialize_fmu_state<M: Model>(c: Fmi2Component, state: *mut c_void, out: *mut c_char, size: usize) -> Fmi2Status {
    with::<M>(c, Call::SerializeFMUstate, |comp| {
        let snap = own(comp, state).ok_or("fmi2SerializeFMUstate: FMUstate is not a state of this instance")?;
        let bytes = comp.inst.serialize(snap)?;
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
        // Into the state *FMUstate if it is one of this instance's, else a new one.
        let existing = unsafe { *state } as *mut Snapshot<M>;
        let existing = if comp.inst.owns(existing) { existing } else { std::ptr::null_mut() };
        unsafe { hand_out(comp, state, existing, snap) };
        Ok(Status::Ok)
    })
}

/// The FMU state `state` if it is one of this instance's (not null, not foreign, not freed).
fn own<'a, M: Model>(comp: &Component<M>, state: *mut c_void) -> Option<&'a Snapshot<M>> {
    let p = state as *mut Snapshot<M>;
    // SAFETY: the states of an instance are live boxes it owns.
    (!p.is_null() && comp.inst.owns(p)).then(|| unsafe { &*p })
}

/// Hand `snap` to the master through `*state`: written into `existing`, a state of this
/// instance, or (`existing` null) as a new state the instance owns.
unsafe fn hand_out<M: Model>(comp: &mut Component<M>, state: *mut *mut c_void, existing: *mut Snapshot<M>, snap: Snapshot<M>) {
    if existing.is_null() {
        let p = Box::into_raw(Box::new(snap));
        comp.inst.saved.push(p);
        unsafe { *state = p as *mut c_void };
    } else {
        // SAFETY: owned by this instance (the callers check) and not freed.
        unsafe { *existing = snap };
    }
}
