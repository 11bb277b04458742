//! fmi2DoStep, fmi2CancelStep (fmi2DoStep is synchronous), the fmi2Get*Status functions and
//! the functions of capabilities the FMUs do not have (directional derivatives, input and
//! output derivatives).

use super::args::status_out;
use super::component::with;
use super::{Fmi2Component, Fmi2Status};
use crate::calls::Call;
use crate::logger::Status;
use crate::Model;
use std::ffi::{c_char, c_int};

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
        unsafe { status_out(Call::GetStatus, value) }?;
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
        let value = unsafe { status_out(Call::GetRealStatus, value) }?;
        if kind == 2 {
            *value = comp.inst.last_successful_time();
            Ok(Status::Ok)
        } else {
            Err(format!("fmi2GetRealStatus: status kind {kind} is not fmi2LastSuccessfulTime (2)"))
        }
    })
}

pub unsafe fn get_integer_status<M: Model>(c: Fmi2Component, kind: c_int, value: *mut c_int) -> Fmi2Status {
    with::<M>(c, Call::GetIntegerStatus, |_| {
        unsafe { status_out(Call::GetIntegerStatus, value) }?;
        Err(format!("fmi2GetIntegerStatus: no Integer status of kind {kind} is defined"))
    })
}

pub unsafe fn get_boolean_status<M: Model>(c: Fmi2Component, kind: c_int, value: *mut c_int) -> Fmi2Status {
    with::<M>(c, Call::GetBooleanStatus, |_| {
        let value = unsafe { status_out(Call::GetBooleanStatus, value) }?;
        if kind == 3 {
            // fmi2Terminated: the slave never asks to end the simulation by itself.
            *value = 0;
            Ok(Status::Ok)
        } else {
            Err(format!("fmi2GetBooleanStatus: status kind {kind} is not fmi2Terminated (3)"))
        }
    })
}

pub unsafe fn get_string_status<M: Model>(c: Fmi2Component, kind: c_int, value: *mut *const c_char) -> Fmi2Status {
    with::<M>(c, Call::GetStringStatus, |_| {
        let value = unsafe { status_out(Call::GetStringStatus, value) }?;
        if kind == 1 {
            *value = c"".as_ptr();
            Ok(Status::Ok)
        } else {
            Err(format!("fmi2GetStringStatus: status kind {kind} is not fmi2PendingStatus (1)"))
        }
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
