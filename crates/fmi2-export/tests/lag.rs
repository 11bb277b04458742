//! The generic layer on a tiny model of its own, added the way every FMU is: an interface
//! table (`lag/Lag.toml`, generated into `LagVars` by build.rs), a model (`lag/model.rs`) and
//! one export line. The test binary then *is* the FMU: its `fmi2*` functions are called as a
//! master calls them, and checked against the standard's table and an analytic solution.

#[path = "lag/model.rs"]
mod model;

use fmi2_export::calls::{Call, State};
use fmi2_export::export::CallbackFunctions;
use fmi2_export::{Instance, Logger, Variables};
use model::{lag_step, vr, Lag, LagVars};
use std::ffi::{c_char, c_int, c_void, CStr, CString};
use std::ptr::null_mut;
use std::sync::Mutex;

fmi2_export::export_fmi2!(model::Lag);
use __fmi2_exports::*;

const OK: c_int = 0;
const ERROR: c_int = 3;

/// Messages per instance name (the master's logger).
static LOG: Mutex<Vec<(String, i32, String)>> = Mutex::new(Vec::new());

/// The master's logger. FMI declares it variadic; the FMU calls it as
/// `logger(env, name, status, category, "%s", message)`, so it is defined here with that sixth
/// argument (the same registers on the platforms this project builds for).
unsafe extern "C" fn logger(
    _env: *mut c_void,
    name: *const c_char,
    status: i32,
    _cat: *const c_char,
    _fmt: *const c_char,
    msg: *const c_char,
) {
    let s = |p: *const c_char| unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned();
    LOG.lock().unwrap().push((s(name), status, s(msg)));
}

fn callbacks() -> Box<CallbackFunctions> {
    // SAFETY: same ABI for the fixed arguments; see `logger`.
    let f: fmi2_export::logger::LoggerFn = unsafe { std::mem::transmute(logger as unsafe extern "C" fn(_, _, _, _, _, _)) };
    Box::new(CallbackFunctions {
        logger: Some(f),
        allocate_memory: None,
        free_memory: None,
        step_finished: None,
        component_environment: null_mut(),
    })
}

fn messages(name: &str) -> Vec<String> {
    LOG.lock().unwrap().iter().filter(|m| m.0 == name).map(|m| m.2.clone()).collect()
}

struct Fmu {
    c: *mut c_void,
    _cb: Box<CallbackFunctions>,
}

impl Fmu {
    fn new(name: &str) -> Fmu {
        let cb = callbacks();
        let n = CString::new(name).unwrap();
        let guid = CString::new(LagVars::GUID).unwrap();
        let c = unsafe { fmi2Instantiate(n.as_ptr(), 1, guid.as_ptr(), std::ptr::null(), &*cb, 0, 0) };
        assert!(!c.is_null(), "fmi2Instantiate: {:?}", messages(name));
        Fmu { c, _cb: cb }
    }
    fn init(&self) {
        assert_eq!(unsafe { fmi2SetupExperiment(self.c, 0, 0.0, 0.0, 0, 0.0) }, OK);
        assert_eq!(unsafe { fmi2EnterInitializationMode(self.c) }, OK);
        assert_eq!(unsafe { fmi2ExitInitializationMode(self.c) }, OK);
    }
    fn set(&self, vr: u32, x: f64) -> c_int {
        unsafe { fmi2SetReal(self.c, &vr, 1, &x) }
    }
    fn get(&self, vr: u32) -> (c_int, f64) {
        let mut x = f64::NAN;
        let s = unsafe { fmi2GetReal(self.c, &vr, 1, &mut x) };
        (s, x)
    }
    fn last_successful_time(&self) -> c_int {
        let mut t = 0.0;
        unsafe { fmi2GetRealStatus(self.c, 2, &mut t) }
    }
}

impl Drop for Fmu {
    fn drop(&mut self) {
        unsafe { fmi2FreeInstance(self.c) };
    }
}

/// The generic checks of `fmi2_export::testing` on the tiny model's table.
#[test]
fn generic_checks_pass_on_the_tiny_model() {
    assert!(fmi2_export::testing::check_all::<LagVars>() > 100);
    assert_eq!(LagVars::MODEL_IDENTIFIER, "Lag");
    // The standard categories are defaults of every table.
    assert_eq!(LagVars::LOG_CATEGORIES, ["logStatusError", "logStatusWarning", "logStatusDiscard", "logFmi2Call"]);
}

/// The step path of fmi2GetReal/fmi2SetReal runs only in stepComplete, where the table
/// allows both calls; anything else goes the full way through the table.
#[test]
fn the_step_paths_run_only_where_the_table_allows_them() {
    assert!(State::StepComplete.allows(Call::GetReal) && State::StepComplete.allows(Call::SetReal));
    let mut inst = Instance::<Lag>::new(Logger::silent());
    for state in State::ALL {
        inst.state = state;
        assert_eq!(inst.set_real_fast(&[], &[]), state == State::StepComplete, "{}", state.name());
    }
}

/// Through the C functions: the output follows the exact solution of the lag, the tunable
/// gain changes between steps, the direct-feedthrough output follows a set input at once.
#[test]
fn the_exported_fmu_steps_the_lag_exactly() {
    let f = Fmu::new("lag-run");
    f.init();
    assert_eq!(f.set(vr::u, 2.0), OK);
    assert_eq!(f.get(vr::ku), (OK, 2.0));
    let (mut t, h) = (0.0, 1e-3);
    let mut y = 0.0;
    for k in 0..200 {
        if k == 100 {
            assert_eq!(f.set(vr::k, 0.5), OK, "k is tunable");
        }
        assert_eq!(unsafe { fmi2DoStep(f.c, t, h, 1) }, OK);
        t += h;
        y = lag_step(y, if k < 100 { 2.0 } else { 1.0 }, 0.1, h);
        let (s, got) = f.get(vr::y);
        assert_eq!(s, OK);
        assert!((got - y).abs() < 1e-14, "step {k}: y = {got}, exact {y}");
    }
    let mut steps = 0;
    assert_eq!(unsafe { fmi2GetInteger(f.c, &vr::steps, 1, &mut steps) }, OK);
    assert_eq!(steps, 200);
    // tau is fixed: refused after initialization, with a message naming it.
    assert_eq!(f.set(vr::tau, 0.2), ERROR);
    assert!(messages("lag-run").iter().any(|m| m.contains("'tau'")), "{:?}", messages("lag-run"));
}

/// The state table on entry: fmi2Get*Status only in stepComplete, stepFailed, terminated
/// (not in the error state); a refused call names the call, the state and where it is allowed.
#[test]
fn status_calls_follow_the_standards_table() {
    let f = Fmu::new("lag-status");
    assert_eq!(f.last_successful_time(), ERROR, "instantiated");
    let f = Fmu::new("lag-status-2");
    f.init();
    assert_eq!(f.last_successful_time(), OK, "stepComplete");
    assert_eq!(unsafe { fmi2Terminate(f.c) }, OK);
    assert_eq!(f.last_successful_time(), OK, "terminated");
    assert_eq!(unsafe { fmi2Reset(f.c) }, OK);
    f.init();
    assert_eq!(f.set(vr::u, f64::NAN), ERROR, "NaN input");
    assert_eq!(f.last_successful_time(), ERROR, "error state");
    assert!(
        messages("lag-status-2")
            .iter()
            .any(|m| m
                == "fmi2GetRealStatus is not allowed in state 'error' (allowed in: stepComplete, stepInProgress, stepFailed, terminated)"),
        "{:?}",
        messages("lag-status-2")
    );
    // In the error state the getters still answer (for debugging), and fmi2Reset recovers.
    assert_eq!(f.get(vr::y).0, OK);
    assert_eq!(unsafe { fmi2Reset(f.c) }, OK);
    f.init();
    assert_eq!(unsafe { fmi2DoStep(f.c, 0.0, 1e-3, 1) }, OK);
}

/// Many instances in one process, each its own state.
#[test]
fn instances_do_not_share_state() {
    let fmus: Vec<Fmu> = (0..8).map(|k| Fmu::new(&format!("lag-many-{k}"))).collect();
    for (k, f) in fmus.iter().enumerate() {
        f.init();
        assert_eq!(f.set(vr::u, k as f64), OK);
        assert_eq!(unsafe { fmi2DoStep(f.c, 0.0, 0.05, 1) }, OK);
    }
    for (k, f) in fmus.iter().enumerate() {
        let want = lag_step(0.0, k as f64, 0.1, 0.05);
        assert!((f.get(vr::y).1 - want).abs() < 1e-15);
    }
}
