//! One FMU instance: the FMI 2.0 Co-Simulation state machine around a [`Model`].
//!
//! The C layer ([`super::export`]) checks each call against the standard's table
//! ([`super::calls`]) before it reaches a method here; a method returns `Err(message)` for
//! arguments the standard (or this project's documented rules) does not allow. The C layer
//! logs the message, answers fmi2Error and moves the instance to the `Error` state.

use super::calls::Call;
pub use super::calls::State;
use super::logger::{Logger, Status, CAT_CALLS, CAT_DISCARD};
use super::{Causality, Initial, Model, StepError, VarType, Variability, Variables};
use serde::{Deserialize, Serialize};

/// What `fmi2GetFMUstate` saves and `fmi2SetFMUstate` restores.
#[derive(Clone, Serialize, Deserialize)]
#[serde(bound = "")]
pub struct Snapshot<M: Model> {
    pub model: M,
    pub vars: M::Vars,
    pub time: f64,
    pub state: State,
    pub dirty: bool,
    pub start_time: f64,
    pub stop_time: Option<f64>,
}

const SERIAL_MAGIC: &[u8; 8] = b"FMI2MGLV";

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

/// Everything fmi2SetReal checks of one variable, as one mask and two compares: the states in
/// which it may be set ([`Instance::check_settable`] within the states of fmi2SetReal's row of
/// the table, one bit per [`State`]) and its range, `min`/`max` or `∓f64::MAX` without, so that NaN and ±inf fail the
/// same compares. Non-Real value references allow no state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct RealSetRule {
    pub(crate) states: u16,
    pub(crate) lo: f64,
    pub(crate) hi: f64,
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
    fn info(&self, vr: u32, ty: VarType, call: &str) -> R<&'static super::VarInfo> {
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

    /// Check that the variable may be set now (FMI 2.0 section 4.2.4 and 2.2.7).
    #[inline]
    fn check_settable(&self, info: &super::VarInfo, call: &str) -> R {
        if settable(info, self.state) {
            Ok(())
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
            let info = self.info(r, VarType::Real, "fmi2SetReal")?;
            self.check_settable(info, "fmi2SetReal")?;
            if !v.is_finite() {
                return Err(format!("fmi2SetReal: value {v} for '{}' is not a finite number", info.name));
            }
            check_range(info, v, "fmi2SetReal")?;
        }
        Err("fmi2SetReal: internal error: the value checks disagree (please report)".into())
    }

    pub fn set_integer(&mut self, vr: &[u32], values: &[i32]) -> R {
        for (&r, &v) in vr.iter().zip(values) {
            let info = self.info(r, VarType::Integer, "fmi2SetInteger")?;
            self.check_settable(info, "fmi2SetInteger")?;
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
            let info = self.info(r, VarType::Boolean, "fmi2SetBoolean")?;
            self.check_settable(info, "fmi2SetBoolean")?;
        }
        for (&r, &v) in vr.iter().zip(values) {
            self.vars.set_boolean(r, v);
        }
        self.dirty = true;
        Ok(())
    }

    pub fn set_string(&mut self, vr: &[u32], values: &[String]) -> R {
        for &r in vr {
            let info = self.info(r, VarType::String, "fmi2SetString")?;
            self.check_settable(info, "fmi2SetString")?;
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

    pub fn snapshot(&self) -> Snapshot<M> {
        Snapshot {
            model: self.model.clone(),
            vars: self.vars.clone(),
            time: self.time,
            state: self.state,
            dirty: self.dirty,
            start_time: self.start_time,
            stop_time: self.stop_time,
        }
    }

    pub fn restore(&mut self, s: &Snapshot<M>) {
        self.model = s.model.clone();
        self.vars = s.vars.clone();
        self.time = s.time;
        self.state = s.state;
        self.dirty = s.dirty;
        self.start_time = s.start_time;
        self.stop_time = s.stop_time;
        self.last_successful_time = s.time;
    }

    pub fn owns(&self, p: *mut Snapshot<M>) -> bool {
        self.saved.contains(&p)
    }

    pub fn serialize(&self, s: &Snapshot<M>) -> R<Vec<u8>> {
        let mut out = Vec::with_capacity(256);
        out.extend_from_slice(SERIAL_MAGIC);
        out.extend_from_slice(&(M::Vars::GUID.len() as u32).to_le_bytes());
        out.extend_from_slice(M::Vars::GUID.as_bytes());
        let sum_at = out.len();
        out.extend_from_slice(&[0u8; 8]);
        bincode::serialize_into(&mut out, s).map_err(|e| format!("fmi2SerializeFMUstate: {e}"))?;
        let sum = fnv1a64(&out[sum_at + 8..]);
        out[sum_at..sum_at + 8].copy_from_slice(&sum.to_le_bytes());
        Ok(out)
    }

    pub fn deserialize(&self, bytes: &[u8]) -> R<Snapshot<M>> {
        let bad = |why: &str| Err(format!("fmi2DeSerializeFMUstate: {why}"));
        if bytes.len() < 12 || &bytes[..8] != SERIAL_MAGIC {
            return bad("the bytes are not an FMU state serialized by this FMU");
        }
        let n = u32::from_le_bytes(bytes[8..12].try_into().unwrap()) as usize;
        if bytes.len() < 12 + n || &bytes[12..12 + n] != M::Vars::GUID.as_bytes() {
            return bad(&format!("the state was serialized by another FMU or version (this one is {})", M::Vars::GUID));
        }
        let rest = &bytes[12 + n..];
        if rest.len() < 8 {
            return bad("the bytes are truncated");
        }
        let (sum, payload) = rest.split_at(8);
        if u64::from_le_bytes(sum.try_into().unwrap()) != fnv1a64(payload) {
            return bad("checksum mismatch: the bytes were corrupted or truncated");
        }
        match bincode::deserialize::<Snapshot<M>>(payload) {
            Ok(s) => Ok(s),
            Err(e) => bad(&format!("corrupt state: {e}")),
        }
    }

    /// Free every FMU state still held (on fmi2FreeInstance).
    pub fn free_all_states(&mut self) {
        for p in self.saved.drain(..) {
            // SAFETY: every pointer in `saved` came from Box::into_raw and is freed once.
            unsafe { drop(Box::from_raw(p)) };
        }
    }
}

/// FNV-1a, 64 bit: detects corrupted or truncated serialized FMU states before they are
/// decoded (a flipped bit must not become a plausible but wrong state).
fn fnv1a64(bytes: &[u8]) -> u64 {
    let mut h = fnv::FnvHasher::default();
    std::hash::Hasher::write(&mut h, bytes);
    std::hash::Hasher::finish(&h)
}

#[cold]
#[inline(never)]
fn bad_vr(call: &str, vr: u32, ty: VarType, info: Option<&super::VarInfo>, n: usize) -> String {
    match info {
        Some(i) => format!("{call}: value reference {vr} is '{}', a {:?}, not a {:?}", i.name, i.ty, ty),
        None => format!("{call}: unknown value reference {vr} (this FMU has {n} variables)"),
    }
}

#[cold]
#[inline(never)]
fn not_settable(info: &super::VarInfo, call: &str, state: State) -> String {
    format!(
        "{call}: variable '{}' ({}, {}) cannot be set in state '{}'",
        info.name,
        format!("{:?}", info.causality).to_lowercase(),
        format!("{:?}", info.variability).to_lowercase(),
        state.name()
    )
}

#[inline]
/// May a variable be set in this state (FMI 2.0 2.2.7, the table of when variables can be set)?
pub fn settable(info: &super::VarInfo, state: State) -> bool {
    match state {
        State::Instantiated => {
            info.variability != Variability::Constant
                && (matches!(info.initial, Some(Initial::Exact | Initial::Approx)) || info.causality == Causality::Input)
        }
        State::InitializationMode => {
            info.variability != Variability::Constant && (info.initial == Some(Initial::Exact) || info.causality == Causality::Input)
        }
        State::StepComplete => {
            info.causality == Causality::Input || (info.causality == Causality::Parameter && info.variability == Variability::Tunable)
        }
        _ => false,
    }
}

/// [`RealSetRule`] of one variable: the states of fmi2SetReal's row in which it is
/// [`settable`], and its range.
pub(crate) fn real_set_rule(info: &super::VarInfo) -> RealSetRule {
    let states = if info.ty == VarType::Real {
        State::ALL.iter().filter(|&&s| s.allows(Call::SetReal) && settable(info, s)).fold(0, |m, s| m | s.bit())
    } else {
        0
    };
    RealSetRule { states, lo: info.min.unwrap_or(f64::MIN).max(f64::MIN), hi: info.max.unwrap_or(f64::MAX).min(f64::MAX) }
}

#[inline]
pub(crate) fn check_range(info: &super::VarInfo, v: f64, call: &str) -> R {
    if info.min.is_some_and(|lo| v < lo) || info.max.is_some_and(|hi| v > hi) {
        return Err(out_of_range(info, v, call));
    }
    Ok(())
}

#[cold]
#[inline(never)]
fn out_of_range(info: &super::VarInfo, v: f64, call: &str) -> String {
    format!(
        "{call}: value {v} for '{}' is outside [{}, {}]",
        info.name,
        info.min.map_or("-inf".into(), |x| x.to_string()),
        info.max.map_or("inf".into(), |x| x.to_string())
    )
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

#[cfg(test)]
mod tests {
    use super::fnv1a64;

    /// The checksum is FNV-1a 64 (the published test vectors): FMU states serialized by an
    /// earlier build still read back.
    #[test]
    fn checksum_is_fnv1a64() {
        assert_eq!(fnv1a64(b""), 0xcbf29ce484222325);
        assert_eq!(fnv1a64(b"a"), 0xaf63dc4c8601ec8c);
        assert_eq!(fnv1a64(b"foobar"), 0x85944171f73967e8);
    }
}
