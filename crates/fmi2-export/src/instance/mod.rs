//! One FMU instance: the FMI 2.0 Co-Simulation state machine around a [`Model`].
//!
//! The C layer ([`super::export`]) checks each call against the standard's table
//! ([`super::calls`]) before it reaches a method here; a method returns `Err(message)` for
//! arguments the standard (or this project's documented rules) does not allow. The C layer
//! logs the message, answers fmi2Error and moves the instance to the `Error` state.
//!
//! `rules`: what may be set in which state, and the messages of a refused value;
//! `snapshot`: FMU states and their serialization.

pub use super::calls::State;
use super::logger::{Logger, Status, CAT_CALLS, CAT_DISCARD};
use super::{Causality, Model, StepError, VarType, Variables};

mod rules;
mod snapshot;

pub use rules::settable;
use rules::{bad_vr, not_settable};
pub(crate) use rules::{check_range, real_set_rule, RealSetRule};
pub use snapshot::Snapshot;

pub struct Instance<M: Model> {
    pub log: Logger,
    pub state: State,
    pub model: M,
    pub vars: M::Vars,
    /// Current communication point.
    pub time: f64,
    pub start_time: f64,
    pub stop_time: Option<f64>,
    /// A value was set since outputs were last computed.
    dirty: bool,
    last_successful_time: f64,
    /// FMU states handed out by fmi2GetFMUstate and not yet freed (owned here, so that
    /// foreign pointers are recognised and leftovers are freed with the instance).
    pub saved: Vec<*mut Snapshot<M>>,
    /// Value references of the Real outputs (checked to be finite after every step).
    real_outputs: Vec<u32>,
    /// fmi2SetReal's checks per value reference, derived once from the interface table.
    real_set: Box<[RealSetRule]>,
}

// Raw pointers in `saved` point to boxes this instance owns exclusively.
unsafe impl<M: Model> Send for Instance<M> {}

type R<T = ()> = Result<T, String>;

impl<M: Model> Instance<M> {
    pub fn new(log: Logger) -> Instance<M> {
        let vars = M::Vars::default();
        let model = M::new(&vars);
        Instance {
            log,
            state: State::Instantiated,
            model,
            vars,
            time: 0.0,
            start_time: 0.0,
            stop_time: None,
            dirty: true,
            last_successful_time: 0.0,
            saved: Vec::new(),
            real_outputs: M::Vars::INFO
                .iter()
                .enumerate()
                .filter(|(_, i)| i.ty == VarType::Real && i.causality == Causality::Output)
                .map(|(vr, _)| vr as u32)
                .collect(),
            real_set: M::Vars::INFO.iter().map(real_set_rule).collect(),
        }
    }

    /// Every Real output must be a finite number after a step or an initialization that
    /// reports success: a model driven outside its domain by extreme (finite) inputs or
    /// parameters fails with fmi2Error instead of handing inf or NaN to the master.
    #[inline]
    fn check_outputs(&self, call: &str) -> R {
        if self.vars.real_outputs_finite() {
            return Ok(());
        }
        self.name_non_finite_output(call)
    }

    #[cold]
    #[inline(never)]
    fn name_non_finite_output(&self, call: &str) -> R {
        for &vr in &self.real_outputs {
            let v = self.vars.get_real(vr).unwrap_or(0.0);
            if !v.is_finite() {
                return Err(format!(
                    "{call}: output '{}' became {v} (the inputs or parameters are outside the model's domain)",
                    M::Vars::INFO[vr as usize].name
                ));
            }
        }
        Ok(())
    }

    #[inline]
    pub fn trace(&self, msg: &str) {
        if self.log.calls_enabled() {
            self.log.info(CAT_CALLS, msg);
        }
    }

    pub fn setup_experiment(&mut self, tolerance: Option<f64>, start: f64, stop: Option<f64>) -> R {
        if !start.is_finite() {
            return Err(format!("fmi2SetupExperiment: startTime {start} is not finite"));
        }
        if let Some(t) = tolerance {
            if !(t.is_finite() && t >= 0.0) {
                return Err(format!("fmi2SetupExperiment: tolerance {t} must be finite and >= 0"));
            }
        }
        if let Some(s) = stop {
            if !(s.is_finite() || s == f64::INFINITY) || s < start {
                return Err(format!("fmi2SetupExperiment: stopTime {s} must be >= startTime {start}"));
            }
        }
        self.start_time = start;
        self.time = start;
        self.last_successful_time = start;
        self.stop_time = stop;
        Ok(())
    }

    pub fn enter_initialization_mode(&mut self) -> R {
        self.state = State::InitializationMode;
        self.time = self.start_time;
        self.model.initialize(&mut self.vars, &self.log)?;
        self.check_outputs("fmi2EnterInitializationMode")?;
        self.dirty = false;
        Ok(())
    }

    pub fn exit_initialization_mode(&mut self) -> R {
        self.model.initialize(&mut self.vars, &self.log)?;
        self.check_outputs("fmi2ExitInitializationMode")?;
        self.dirty = false;
        self.state = State::StepComplete;
        Ok(())
    }

    pub fn terminate(&mut self) -> R {
        self.state = State::Terminated;
        Ok(())
    }

    /// fmi2Reset: back to `Instantiated` with the start values; saved FMU states stay valid.
    pub fn reset(&mut self) -> R {
        self.vars = M::Vars::default();
        self.model = M::new(&self.vars);
        self.state = State::Instantiated;
        self.time = 0.0;
        self.start_time = 0.0;
        self.stop_time = None;
        self.last_successful_time = 0.0;
        self.dirty = true;
        Ok(())
    }

    #[inline(always)]
    fn info(&self, vr: u32, ty: VarType, call: &str) -> R<&'static crate::VarInfo> {
        match M::Vars::INFO.get(vr as usize) {
            Some(i) if i.ty == ty => Ok(i),
            other => Err(bad_vr(call, vr, ty, other, M::Vars::INFO.len())),
        }
    }

    /// Bring outputs up to date before they are read.
    #[inline(always)]
    fn refresh(&mut self) -> R {
        if self.dirty {
            self.recompute_outputs()
        } else {
            Ok(())
        }
    }

    /// [`Instance::refresh`] when a value was set: out of line, off the step path.
    #[inline(never)]
    fn recompute_outputs(&mut self) -> R {
        match self.state {
            State::InitializationMode => {
                self.model.initialize(&mut self.vars, &self.log)?;
                self.check_outputs("initialization with the values set")?;
            }
            State::StepComplete => {
                self.model.update_outputs(&mut self.vars);
                self.check_outputs("outputs recomputed from the values set")?;
            }
            _ => {}
        }
        self.dirty = false;
        Ok(())
    }

    /// The variable of `vr`, if it is of type `ty` and may be set now (FMI 2.0 section 4.2.4
    /// and 2.2.7).
    #[inline]
    fn check_settable(&self, vr: u32, ty: VarType, call: &str) -> R<&'static crate::VarInfo> {
        let info = self.info(vr, ty, call)?;
        if settable(info, self.state) {
            Ok(info)
        } else {
            Err(not_settable(info, call, self.state))
        }
    }

    #[inline(always)]
    pub fn get_real(&mut self, vr: &[u32], out: &mut [f64]) -> R {
        self.refresh()?;
        self.read_reals(vr, out).or_else(|r| self.info(r, VarType::Real, "fmi2GetReal").map(|_| ()))
    }

    /// Copy the Reals of `vr` into `out`; `Err(vr)` at the first value reference that is not a
    /// Real of the table (the generated accessor answers `None` exactly for those). Cannot panic.
    #[inline(always)]
    fn read_reals(&self, vr: &[u32], out: &mut [f64]) -> Result<(), u32> {
        for (o, &r) in out.iter_mut().zip(vr) {
            *o = self.vars.get_real(r).ok_or(r)?;
        }
        Ok(())
    }

    pub fn get_integer(&mut self, vr: &[u32], out: &mut [i32]) -> R {
        self.refresh()?;
        for (k, &r) in vr.iter().enumerate() {
            self.info(r, VarType::Integer, "fmi2GetInteger")?;
            out[k] = self.vars.get_integer(r).expect("generated accessor covers every Integer");
        }
        Ok(())
    }

    pub fn get_boolean(&mut self, vr: &[u32], out: &mut [bool]) -> R {
        self.refresh()?;
        for (k, &r) in vr.iter().enumerate() {
            self.info(r, VarType::Boolean, "fmi2GetBoolean")?;
            out[k] = self.vars.get_boolean(r).expect("generated accessor covers every Boolean");
        }
        Ok(())
    }

    pub fn get_string_checked(&mut self, vr: u32) -> R<String> {
        self.refresh()?;
        self.info(vr, VarType::String, "fmi2GetString")?;
        Ok(self.vars.get_string(vr).expect("generated accessor covers every String").to_owned())
    }

    /// Validate all values first, then write them all: a rejected call changes nothing.
    #[inline(always)]
    pub fn set_real(&mut self, vr: &[u32], values: &[f64]) -> R {
        if !self.set_real_checked(vr, values) {
            return self.set_real_rejected(vr, values);
        }
        Ok(())
    }

    /// Set every value if every one passes its [`RealSetRule`] (one mask test and two compares
    /// per value) in the current state, else change nothing; true when set. Cannot panic.
    #[inline(always)]
    fn set_real_checked(&mut self, vr: &[u32], values: &[f64]) -> bool {
        let bit = self.state.bit();
        let ok = vr
            .iter()
            .zip(values)
            .all(|(&r, &v)| self.real_set.get(r as usize).is_some_and(|rule| rule.states & bit != 0 && v >= rule.lo && v <= rule.hi));
        if ok {
            for (&r, &v) in vr.iter().zip(values) {
                self.vars.set_real(r, v);
            }
            self.dirty = true;
        }
        ok
    }

    /// fmi2SetReal on the step path (stepComplete, calls not traced): true when done; false
    /// leaves everything unchanged for [`Instance::set_real`] to answer, with its message.
    #[inline(always)]
    pub fn set_real_fast(&mut self, vr: &[u32], values: &[f64]) -> bool {
        self.state == State::StepComplete && !self.log.calls_enabled() && self.set_real_checked(vr, values)
    }

    /// fmi2GetReal on the step path (stepComplete, outputs current, calls not traced, every
    /// value reference a Real): true when done; false for [`Instance::get_real`] to answer
    /// (it may have written some values, as fmi2GetReal does before an error). Cannot panic.
    #[inline(always)]
    pub fn get_real_fast(&self, vr: &[u32], out: &mut [f64]) -> bool {
        self.state == State::StepComplete && !self.dirty && !self.log.calls_enabled() && self.read_reals(vr, out).is_ok()
    }

    /// fmi2SetReal's checks one by one, with the message of the first that fails.
    #[cold]
    #[inline(never)]
    fn set_real_rejected(&self, vr: &[u32], values: &[f64]) -> R {
        // The call's state was checked on entry (the table of `calls`).
        for (&r, &v) in vr.iter().zip(values) {
            let info = self.check_settable(r, VarType::Real, "fmi2SetReal")?;
            if !v.is_finite() {
                return Err(format!("fmi2SetReal: value {v} for '{}' is not a finite number", info.name));
            }
            check_range(info, v, "fmi2SetReal")?;
        }
        Err("fmi2SetReal: internal error: the value checks disagree (please report)".into())
    }

    pub fn set_integer(&mut self, vr: &[u32], values: &[i32]) -> R {
        for (&r, &v) in vr.iter().zip(values) {
            let info = self.check_settable(r, VarType::Integer, "fmi2SetInteger")?;
            check_range(info, v as f64, "fmi2SetInteger")?;
        }
        for (&r, &v) in vr.iter().zip(values) {
            self.vars.set_integer(r, v);
        }
        self.dirty = true;
        Ok(())
    }

    pub fn set_boolean(&mut self, vr: &[u32], values: &[bool]) -> R {
        for &r in vr {
            self.check_settable(r, VarType::Boolean, "fmi2SetBoolean")?;
        }
        for (&r, &v) in vr.iter().zip(values) {
            self.vars.set_boolean(r, v);
        }
        self.dirty = true;
        Ok(())
    }

    pub fn set_string(&mut self, vr: &[u32], values: &[String]) -> R {
        for &r in vr {
            self.check_settable(r, VarType::String, "fmi2SetString")?;
        }
        for (&r, v) in vr.iter().zip(values) {
            self.vars.set_string(r, v);
        }
        self.dirty = true;
        Ok(())
    }

    /// fmi2DoStep. `Ok(Status::Discard)` when the model refused the step (state unchanged).
    #[inline(always)]
    pub fn do_step(&mut self, t: f64, h: f64) -> R<Status> {
        if !t.is_finite() {
            return Err(format!("fmi2DoStep: currentCommunicationPoint {t} is not finite"));
        }
        if !(h.is_finite() && h > 0.0) {
            return Err(format!("fmi2DoStep: communicationStepSize {h} must be a finite number > 0"));
        }
        let tol = 1e-9 * self.time.abs().max(1.0);
        if (t - self.time).abs() > tol {
            return Err(format!(
                "fmi2DoStep: currentCommunicationPoint {t} does not match the FMU's time {} (restore an FMU state to step from another time)",
                self.time
            ));
        }
        if let Some(stop) = self.stop_time {
            if t + h > stop + 1e-9 * stop.abs().max(1.0) {
                return Err(format!("fmi2DoStep: step to {} goes past stopTime {stop}", t + h));
            }
        }
        // No output refresh before the step: `do_step` reads the inputs and leaves every
        // output at t + h.
        match self.model.do_step(&mut self.vars, self.time, h, &self.log) {
            Ok(()) => {
                self.dirty = false;
                self.check_outputs("fmi2DoStep").map_err(|e| format!("{e} at t = {t}, h = {h}"))?;
                self.time = t + h;
                self.last_successful_time = self.time;
                Ok(Status::Ok)
            }
            Err(StepError::Discard(msg)) => {
                // The model contract: a model discards a step before changing its state.
                self.log.log(Status::Discard, CAT_DISCARD, &format!("fmi2DoStep discarded at t = {t}, h = {h}: {msg}"));
                self.state = State::StepFailed;
                Ok(Status::Discard)
            }
            Err(StepError::Error(msg)) => Err(format!("fmi2DoStep at t = {t}, h = {h}: {msg}")),
        }
    }

    pub fn last_successful_time(&self) -> f64 {
        self.last_successful_time
    }
}

impl<M: Model> Drop for Instance<M> {
    fn drop(&mut self) {
        self.free_all_states();
    }
}

/// Map a model's step error into the message and status the C layer reports.
pub fn step_error_status(e: &StepError) -> Status {
    match e {
        StepError::Discard(_) => Status::Discard,
        StepError::Error(_) => Status::Error,
    }
}
