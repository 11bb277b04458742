//! The packaged FMUs driven through their C ABI, as a third-party master would: the shared
//! library is loaded from inside the `.fmu`, every `fmi2*` function is called through the raw
//! function pointers of `fmi::fmi2::binding::Fmi2Binding`, and the FMU's log messages reach
//! this test binary through `callback_logger_handler` (fmi-sys), which forwards them to the
//! `log` crate; `common::log_capture` keeps them per instance name so that tests can
//! assert what was logged.
//!
//! Every test checks FMI 2.0 Co-Simulation semantics (state machine of section 4.2.4, value
//! checks, FMU state get/set/serialize, logging categories) for both FMUs where it applies.

mod common;

use fmi::fmi2::binding as b;
use fmi::fmi2::import::Fmi2Import;
use fmi::traits::FmiImport;
use fmi2_export::State;
use maglev_cli::abi;
use maglev_fmu::models::levitation_controller::vr as cvr;
use maglev_fmu::models::maglev_plant::vr as pvr;
use std::ffi::{c_char, c_int, CStr, CString};
use std::ptr::{null, null_mut};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::OnceLock;

type Status = b::fmi2Status;
const OK: Status = b::fmi2Status_fmi2OK;
const ERROR: Status = b::fmi2Status_fmi2Error;
const CO_SIMULATION: b::fmi2Type = b::fmi2Type_fmi2CoSimulation;
const MODEL_EXCHANGE: b::fmi2Type = b::fmi2Type_fmi2ModelExchange;
/// Communication step of the default experiment.
const H: f64 = 1e-4;
const UNKNOWN_VR: u32 = 9999;

// ---------------------------------------------------------------------------------------------
// Log capture
// ---------------------------------------------------------------------------------------------

use common::log_capture::{self, Msg};

// ---------------------------------------------------------------------------------------------
// The two FMUs, loaded once per test process from the packaged .fmu files
// ---------------------------------------------------------------------------------------------

/// Variables of one FMU the generic tests use.
struct Spec {
    /// Two Real inputs.
    input: (u32, &'static str),
    input2: (u32, &'static str),
    /// A Real output.
    output: (u32, &'static str),
    /// A fixed Real parameter, its start value and another valid value.
    fixed: (u32, &'static str, f64, f64),
    /// An Integer variable (any causality) and a fixed Integer parameter with a valid value.
    integer: (u32, &'static str),
    fixed_int: (u32, &'static str, i32),
}

struct Lib {
    id: &'static str,
    b: b::Fmi2Binding,
    guid: CString,
    spec: Spec,
}

fn load(id: &'static str, path: &std::path::Path, expected_guid: &str, spec: Spec) -> Lib {
    log_capture::install();
    let import: Fmi2Import = fmi::import::from_path(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let guid = import.model_description().guid.clone();
    assert_eq!(guid, expected_guid, "{id}: GUID in modelDescription.xml differs from the one compiled into the crate");
    let binding = import.binding(id).unwrap_or_else(|e| panic!("{id}: cannot load binaries/linux64/{id}.so: {e}"));
    // `import` (the unzipped FMU in a temporary directory) is dropped here: the library
    // stays mapped, and no temporary directory outlives the test process.
    Lib { id, b: binding, guid: CString::new(guid).unwrap(), spec }
}

fn plant() -> &'static Lib {
    static L: OnceLock<Lib> = OnceLock::new();
    L.get_or_init(|| {
        let spec = Spec {
            input: (pvr::u, "u"),
            input2: (pvr::F_magnet, "F_magnet"),
            output: (pvr::gap, "gap"),
            fixed: (pvr::m1, "m1", 7.4, 8.0),
            integer: (pvr::contact, "contact"),
            fixed_int: (pvr::force_model, "force_model", 2),
        };
        load("MaglevPlant", &common::fmus().plant, maglev_fmu::models::maglev_plant::iface::GUID, spec)
    })
}

fn controller() -> &'static Lib {
    static L: OnceLock<Lib> = OnceLock::new();
    L.get_or_init(|| {
        let spec = Spec {
            input: (cvr::gap, "gap"),
            input2: (cvr::B, "B"),
            output: (cvr::u, "u"),
            fixed: (cvr::Ts, "Ts", 1e-4, 2e-4),
            integer: (cvr::mode, "mode"),
            fixed_int: (cvr::mode, "mode", 1),
        };
        load("LevitationController", &common::fmus().controller, maglev_fmu::models::levitation_controller::iface::GUID, spec)
    })
}

fn both() -> [&'static Lib; 2] {
    [plant(), controller()]
}

fn unique_name(lib: &Lib, tag: &str) -> String {
    static N: AtomicUsize = AtomicUsize::new(0);
    format!("{}-{tag}-{}", lib.id, N.fetch_add(1, Ordering::Relaxed))
}

/// fmi2Instantiate with every argument under the caller's control (None = NULL pointer).
fn instantiate_raw(
    lib: &Lib,
    name: Option<&CStr>,
    ty: b::fmi2Type,
    guid: Option<&CStr>,
    cb: Option<&b::fmi2CallbackFunctions>,
) -> b::fmi2Component {
    unsafe {
        lib.b.fmi2Instantiate(
            name.map_or(null(), CStr::as_ptr),
            ty,
            guid.map_or(null(), CStr::as_ptr),
            null(),
            cb.map_or(null(), |c| c as *const _),
            0,
            0,
        )
    }
}

// ---------------------------------------------------------------------------------------------
// One instance, with thin safe wrappers that return the raw fmi2Status
// ---------------------------------------------------------------------------------------------

struct Fmu {
    lib: &'static Lib,
    c: b::fmi2Component,
    name: String,
    _callbacks: Box<b::fmi2CallbackFunctions>,
}

impl Drop for Fmu {
    fn drop(&mut self) {
        unsafe { self.lib.b.fmi2FreeInstance(self.c) };
    }
}

impl Fmu {
    /// A Co-Simulation instance with loggingOn = false (errors are logged regardless).
    fn new(lib: &'static Lib, tag: &str) -> Fmu {
        Fmu::with_logging(lib, tag, false)
    }

    fn with_logging(lib: &'static Lib, tag: &str, logging_on: bool) -> Fmu {
        let name = unique_name(lib, tag);
        let cname = CString::new(name.clone()).unwrap();
        let cb = abi::callbacks();
        let c = unsafe { lib.b.fmi2Instantiate(cname.as_ptr(), CO_SIMULATION, lib.guid.as_ptr(), null(), &*cb, 0, logging_on as c_int) };
        assert!(!c.is_null(), "{name}: fmi2Instantiate returned NULL; logged: {:?}", log_capture::take(&name));
        Fmu { lib, c, name, _callbacks: cb }
    }

    fn b(&self) -> &b::Fmi2Binding {
        &self.lib.b
    }
    fn spec(&self) -> &Spec {
        &self.lib.spec
    }

    fn setup(&self, start: f64) -> Status {
        unsafe { self.b().fmi2SetupExperiment(self.c, 0, 0.0, start, 0, 0.0) }
    }
    fn enter_init(&self) -> Status {
        unsafe { self.b().fmi2EnterInitializationMode(self.c) }
    }
    fn exit_init(&self) -> Status {
        unsafe { self.b().fmi2ExitInitializationMode(self.c) }
    }
    fn terminate(&self) -> Status {
        unsafe { self.b().fmi2Terminate(self.c) }
    }
    fn reset(&self) -> Status {
        unsafe { self.b().fmi2Reset(self.c) }
    }
    fn step(&self, t: f64, h: f64) -> Status {
        unsafe { self.b().fmi2DoStep(self.c, t, h, 1) }
    }

    /// fmi2SetupExperiment(start 0), enter and exit initialization mode: all must be OK.
    fn init(&self) {
        self.ok(self.setup(0.0), "fmi2SetupExperiment");
        self.ok(self.enter_init(), "fmi2EnterInitializationMode");
        self.ok(self.exit_init(), "fmi2ExitInitializationMode");
    }

    /// fmi2Reset followed by a full initialization.
    fn reinit(&self) {
        self.ok(self.reset(), "fmi2Reset");
        self.init();
    }

    fn get_reals(&self, vr: &[u32]) -> (Status, Vec<f64>) {
        let mut v = vec![f64::from_bits(0x7ff8_dead_beef_0001); vr.len()];
        let s = unsafe { self.b().fmi2GetReal(self.c, vr.as_ptr(), vr.len(), v.as_mut_ptr()) };
        (s, v)
    }
    fn real(&self, vr: u32) -> f64 {
        let (s, v) = self.get_reals(&[vr]);
        self.ok(s, &format!("fmi2GetReal vr {vr}"));
        v[0]
    }
    fn set_reals(&self, vr: &[u32], v: &[f64]) -> Status {
        assert_eq!(vr.len(), v.len());
        unsafe { self.b().fmi2SetReal(self.c, vr.as_ptr(), vr.len(), v.as_ptr()) }
    }
    fn set_real(&self, vr: u32, v: f64) -> Status {
        self.set_reals(&[vr], &[v])
    }
    fn get_ints(&self, vr: &[u32]) -> (Status, Vec<i32>) {
        let mut v = vec![-77; vr.len()];
        let s = unsafe { self.b().fmi2GetInteger(self.c, vr.as_ptr(), vr.len(), v.as_mut_ptr()) };
        (s, v)
    }
    fn set_int(&self, vr: u32, v: i32) -> Status {
        unsafe { self.b().fmi2SetInteger(self.c, &vr, 1, &v) }
    }
    fn get_bools(&self, vr: &[u32]) -> (Status, Vec<i32>) {
        let mut v = vec![-77; vr.len()];
        let s = unsafe { self.b().fmi2GetBoolean(self.c, vr.as_ptr(), vr.len(), v.as_mut_ptr()) };
        (s, v)
    }
    fn set_bool(&self, vr: u32, v: bool) -> Status {
        let x = v as c_int;
        unsafe { self.b().fmi2SetBoolean(self.c, &vr, 1, &x) }
    }
    fn get_string(&self, vr: u32) -> Status {
        let mut p: b::fmi2String = null();
        unsafe { self.b().fmi2GetString(self.c, &vr, 1, &mut p) }
    }
    fn set_string(&self, vr: u32, v: &CStr) -> Status {
        let p = v.as_ptr();
        unsafe { self.b().fmi2SetString(self.c, &vr, 1, &p) }
    }

    fn get_state(&self, s: &mut b::fmi2FMUstate) -> Status {
        unsafe { self.b().fmi2GetFMUstate(self.c, s) }
    }
    fn set_state(&self, s: b::fmi2FMUstate) -> Status {
        unsafe { self.b().fmi2SetFMUstate(self.c, s) }
    }
    fn free_state(&self, s: &mut b::fmi2FMUstate) -> Status {
        unsafe { self.b().fmi2FreeFMUstate(self.c, s) }
    }
    fn serialized_size(&self, s: b::fmi2FMUstate) -> (Status, usize) {
        let mut n = 0usize;
        let st = unsafe { self.b().fmi2SerializedFMUstateSize(self.c, s, &mut n) };
        (st, n)
    }
    /// Size query plus serialization; both must succeed.
    fn serialize(&self, s: b::fmi2FMUstate) -> Vec<u8> {
        let (st, n) = self.serialized_size(s);
        self.ok(st, "fmi2SerializedFMUstateSize");
        assert!(n > 0, "{}: serialized FMU state of 0 bytes", self.name);
        let mut buf = vec![0u8; n];
        let st = unsafe { self.b().fmi2SerializeFMUstate(self.c, s, buf.as_mut_ptr() as *mut c_char, n) };
        self.ok(st, "fmi2SerializeFMUstate");
        buf
    }
    fn serialize_into(&self, s: b::fmi2FMUstate, buf: &mut [u8]) -> Status {
        unsafe { self.b().fmi2SerializeFMUstate(self.c, s, buf.as_mut_ptr() as *mut c_char, buf.len()) }
    }
    fn deserialize(&self, bytes: &[u8], s: &mut b::fmi2FMUstate) -> Status {
        unsafe { self.b().fmi2DeSerializeFMUstate(self.c, bytes.as_ptr() as *const c_char, bytes.len(), s) }
    }

    fn debug_logging(&self, on: bool, categories: &[&str]) -> Status {
        let owned: Vec<CString> = categories.iter().map(|c| CString::new(*c).unwrap()).collect();
        let ptrs: Vec<b::fmi2String> = owned.iter().map(|c| c.as_ptr()).collect();
        let p = if ptrs.is_empty() { null() } else { ptrs.as_ptr() };
        unsafe { self.b().fmi2SetDebugLogging(self.c, on as c_int, ptrs.len(), p) }
    }

    /// The instance's whole state as fmi2SerializeFMUstate writes it (allowed in every state
    /// but stepInProgress and fatal, error included).
    fn state_bytes(&self) -> Vec<u8> {
        let mut s = null_mut();
        self.ok(self.get_state(&mut s), "fmi2GetFMUstate");
        let bytes = self.serialize(s);
        self.ok(self.free_state(&mut s), "fmi2FreeFMUstate");
        bytes
    }

    fn last_successful_time(&self) -> f64 {
        let mut t = f64::NAN;
        let s = unsafe { self.b().fmi2GetRealStatus(self.c, b::fmi2StatusKind_fmi2LastSuccessfulTime, &mut t) };
        self.ok(s, "fmi2GetRealStatus(fmi2LastSuccessfulTime)");
        t
    }

    /// Messages this instance logged since the last look.
    fn log(&self) -> Vec<Msg> {
        log_capture::take(&self.name)
    }

    fn ok(&self, status: Status, what: &str) {
        if status != OK {
            panic!("{}: {what} returned {status}, expected fmi2OK; logged: {:?}", self.name, self.log());
        }
    }

    /// `status` is fmi2Error and one error message logged since the last look contains all `words`.
    fn expect_error(&self, status: Status, what: &str, words: &[&str]) {
        let log = self.log();
        assert_eq!(status, ERROR, "{}: {what}: expected fmi2Error (3); logged: {log:?}", self.name);
        let errors: Vec<&String> = log.iter().filter(|m| m.level == log::Level::Error).map(|m| &m.text).collect();
        assert!(
            errors.iter().any(|e| words.iter().all(|w| e.contains(w))),
            "{}: {what}: no logged error message contains all of {words:?}; errors logged: {errors:?}",
            self.name
        );
    }

    /// After an error: fmi2Reset is OK, and a full initialization and a few steps work again.
    fn assert_recovers(&self) {
        self.ok(self.reset(), "fmi2Reset after an error");
        self.init();
        let mut t = 0.0;
        for _ in 0..3 {
            self.ok(self.step(t, H), "fmi2DoStep after fmi2Reset");
            t += H;
        }
        let y = self.real(self.spec().output.0);
        assert!(y.is_finite(), "{}: output {} = {y} after reset", self.name, self.spec().output.1);
        assert!(self.log().iter().all(|m| m.level != log::Level::Error), "{}: errors logged after reset", self.name);
    }
}

fn bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

// ---------------------------------------------------------------------------------------------
// 6. Platform and version
// ---------------------------------------------------------------------------------------------

#[test]
fn types_platform_is_default_and_version_is_2_0() {
    for lib in both() {
        let tp = unsafe { CStr::from_ptr(lib.b.fmi2GetTypesPlatform()) };
        let v = unsafe { CStr::from_ptr(lib.b.fmi2GetVersion()) };
        assert_eq!(tp.to_str().unwrap(), "default", "{}", lib.id);
        assert_eq!(v.to_str().unwrap(), "2.0", "{}", lib.id);
    }
}

// ---------------------------------------------------------------------------------------------
// 1. Calls in the wrong state
// ---------------------------------------------------------------------------------------------

#[test]
fn do_step_before_initialization_is_an_error_and_the_instance_recovers() {
    for lib in both() {
        let f = Fmu::new(lib, "early-step");
        f.expect_error(f.step(0.0, H), "fmi2DoStep in instantiated", &["fmi2DoStep", "state 'instantiated'"]);
        // After fmi2Error the simulation cannot go on with this instance...
        f.expect_error(f.step(0.0, H), "fmi2DoStep in error", &["fmi2DoStep", "state 'error'"]);
        // ...until it is reset.
        f.assert_recovers();

        // Also not in initialization mode.
        f.ok(f.reset(), "fmi2Reset");
        f.ok(f.setup(0.0), "fmi2SetupExperiment");
        f.ok(f.enter_init(), "fmi2EnterInitializationMode");
        f.expect_error(f.step(0.0, H), "fmi2DoStep in initializationMode", &["fmi2DoStep", "state 'initializationMode'"]);
        f.assert_recovers();
    }
}

#[test]
fn exit_initialization_mode_in_instantiated_is_an_error() {
    for lib in both() {
        let f = Fmu::new(lib, "early-exit");
        f.expect_error(
            f.exit_init(),
            "fmi2ExitInitializationMode in instantiated",
            &["fmi2ExitInitializationMode", "state 'instantiated'"],
        );
        f.assert_recovers();

        // Entering initialization mode twice is not allowed either.
        f.ok(f.reset(), "fmi2Reset");
        f.ok(f.enter_init(), "fmi2EnterInitializationMode");
        f.expect_error(
            f.enter_init(),
            "second fmi2EnterInitializationMode",
            &["fmi2EnterInitializationMode", "state 'initializationMode'"],
        );
        f.assert_recovers();
    }
}

#[test]
fn get_in_instantiated_is_an_error_but_allowed_in_initialization_mode() {
    for lib in both() {
        let sp = &lib.spec;
        let f = Fmu::new(lib, "early-get");
        let (s, _) = f.get_reals(&[sp.output.0]);
        f.expect_error(s, "fmi2GetReal in instantiated", &["fmi2GetReal", "state 'instantiated'"]);
        f.ok(f.reset(), "fmi2Reset");
        let (s, _) = f.get_ints(&[sp.integer.0]);
        f.expect_error(s, "fmi2GetInteger in instantiated", &["fmi2GetInteger", "state 'instantiated'"]);
        f.ok(f.reset(), "fmi2Reset");

        // In initialization mode outputs can be read (and are computed).
        f.ok(f.setup(0.0), "fmi2SetupExperiment");
        f.ok(f.enter_init(), "fmi2EnterInitializationMode");
        let y = f.real(sp.output.0);
        assert!(y.is_finite(), "{}: {} = {y} in initialization mode", lib.id, sp.output.1);
        f.ok(f.exit_init(), "fmi2ExitInitializationMode");
        f.ok(f.step(0.0, H), "fmi2DoStep");
    }
}

#[test]
fn setup_experiment_after_initialization_is_an_error() {
    for lib in both() {
        let f = Fmu::new(lib, "late-setup");
        f.init();
        f.expect_error(f.setup(0.0), "fmi2SetupExperiment in stepComplete", &["fmi2SetupExperiment", "state 'stepComplete'"]);
        f.assert_recovers();

        f.ok(f.reset(), "fmi2Reset");
        f.ok(f.setup(0.0), "fmi2SetupExperiment");
        f.ok(f.enter_init(), "fmi2EnterInitializationMode");
        f.expect_error(f.setup(0.0), "fmi2SetupExperiment in initializationMode", &["fmi2SetupExperiment", "state 'initializationMode'"]);
        f.assert_recovers();
    }
}

#[test]
fn terminate_twice_is_an_error_and_terminated_allows_get_and_reset() {
    for lib in both() {
        let sp = &lib.spec;
        let f = Fmu::new(lib, "terminate");
        f.init();
        f.ok(f.step(0.0, H), "fmi2DoStep");
        let y = f.real(sp.output.0);
        f.ok(f.terminate(), "fmi2Terminate");
        // Outputs can still be read after fmi2Terminate, and are those of the last step.
        assert_eq!(f.real(sp.output.0).to_bits(), y.to_bits(), "{}: output changed by fmi2Terminate", lib.id);
        f.expect_error(f.terminate(), "second fmi2Terminate", &["fmi2Terminate", "state 'terminated'"]);
        f.assert_recovers();

        f.ok(f.terminate(), "fmi2Terminate");
        f.expect_error(f.step(3.0 * H, H), "fmi2DoStep after fmi2Terminate", &["fmi2DoStep", "state 'terminated'"]);
        // Free in the error state (Drop) must not crash.
    }
}

#[test]
fn free_instance_in_any_state_does_not_crash() {
    for lib in both() {
        drop(Fmu::new(lib, "free-instantiated"));
        let f = Fmu::new(lib, "free-init");
        f.ok(f.enter_init(), "fmi2EnterInitializationMode");
        drop(f);
        let f = Fmu::new(lib, "free-error");
        f.expect_error(f.exit_init(), "fmi2ExitInitializationMode in instantiated", &["fmi2ExitInitializationMode"]);
        drop(f);
        // An instance holding FMU states frees them with itself.
        let f = Fmu::new(lib, "free-with-states");
        f.init();
        let (mut s1, mut s2) = (null_mut(), null_mut());
        f.ok(f.get_state(&mut s1), "fmi2GetFMUstate");
        f.ok(f.get_state(&mut s2), "fmi2GetFMUstate");
        assert!(!s1.is_null() && !s2.is_null() && s1 != s2);
        drop(f);
        unsafe { lib.b.fmi2FreeInstance(null_mut()) };
    }
}

#[test]
fn setting_an_output_is_an_error_and_changes_nothing() {
    for lib in both() {
        let sp = &lib.spec;
        let (vr, name) = sp.output;
        let f = Fmu::new(lib, "set-output");
        f.expect_error(
            f.set_real(vr, 1.0),
            "fmi2SetReal of an output in instantiated",
            &["fmi2SetReal", &format!("'{name}'"), "output", "state 'instantiated'"],
        );
        f.assert_recovers();

        let before = f.real(vr);
        f.expect_error(
            f.set_real(vr, before + 1.0),
            "fmi2SetReal of an output in stepComplete",
            &["fmi2SetReal", &format!("'{name}'"), "output", "state 'stepComplete'"],
        );
        // Get-functions remain allowed in the error state: the output was not overwritten.
        assert_eq!(f.real(vr).to_bits(), before.to_bits(), "{}: rejected fmi2SetReal changed {name}", lib.id);
        f.assert_recovers();
    }
    // An Integer output.
    let f = Fmu::new(plant(), "set-int-output");
    f.init();
    f.expect_error(f.set_int(pvr::contact, 2), "fmi2SetInteger of output contact", &["fmi2SetInteger", "'contact'", "output"]);
    assert_eq!(f.get_ints(&[pvr::contact]), (OK, vec![0]));
}

#[test]
fn fixed_parameters_can_be_set_before_but_not_after_initialization() {
    for lib in both() {
        let sp = &lib.spec;
        let (vr, name, start, other) = sp.fixed;
        let f = Fmu::new(lib, "fixed-param");
        // Instantiated: allowed, and the value is used.
        f.ok(f.set_real(vr, other), &format!("fmi2SetReal {name} in instantiated"));
        f.ok(f.setup(0.0), "fmi2SetupExperiment");
        f.ok(f.enter_init(), "fmi2EnterInitializationMode");
        assert_eq!(f.real(vr), other, "{}: {name} in initialization mode", lib.id);
        // Initialization mode: allowed too (initial = exact).
        f.ok(f.set_real(vr, start), &format!("fmi2SetReal {name} in initializationMode"));
        f.ok(f.set_real(vr, other), &format!("fmi2SetReal {name} in initializationMode"));
        f.ok(f.exit_init(), "fmi2ExitInitializationMode");
        // Step mode: not allowed for a fixed parameter.
        f.expect_error(
            f.set_real(vr, start),
            &format!("fmi2SetReal {name} in stepComplete"),
            &["fmi2SetReal", &format!("'{name}'"), "fixed", "state 'stepComplete'"],
        );
        assert_eq!(f.real(vr), other, "{}: rejected fmi2SetReal changed {name}", lib.id);
        f.assert_recovers();
        // fmi2Reset went back to the start value.
        assert_eq!(f.real(vr), start, "{}: {name} after fmi2Reset", lib.id);

        // A fixed Integer parameter.
        let (ivr, iname, ival) = sp.fixed_int;
        let (_, before) = f.get_ints(&[ivr]);
        f.expect_error(
            f.set_int(ivr, ival),
            &format!("fmi2SetInteger {iname} in stepComplete"),
            &["fmi2SetInteger", &format!("'{iname}'"), "fixed", "state 'stepComplete'"],
        );
        assert_eq!(f.get_ints(&[ivr]), (OK, before), "{}: rejected fmi2SetInteger changed {iname}", lib.id);
        f.assert_recovers();
    }
    // A fixed Boolean parameter of the plant.
    let f = Fmu::new(plant(), "fixed-bool");
    f.init();
    f.expect_error(
        f.set_bool(pvr::start_in_equilibrium, false),
        "fmi2SetBoolean start_in_equilibrium in stepComplete",
        &["fmi2SetBoolean", "'start_in_equilibrium'", "fixed"],
    );
    assert_eq!(f.get_bools(&[pvr::start_in_equilibrium]), (OK, vec![1]));

    // A tunable parameter of the controller may be set in step mode.
    let f = Fmu::new(controller(), "tunable");
    f.init();
    f.ok(f.step(0.0, H), "fmi2DoStep");
    f.ok(f.set_real(cvr::a_u, 400.0), "fmi2SetReal of tunable a_u in stepComplete");
    assert_eq!(f.real(cvr::a_u), 400.0);
    f.ok(f.step(H, H), "fmi2DoStep after tuning a_u");
}

// ---------------------------------------------------------------------------------------------
// 2. Non-finite inputs
// ---------------------------------------------------------------------------------------------

#[test]
fn nan_and_infinite_inputs_are_rejected_and_not_stored() {
    for lib in both() {
        let sp = &lib.spec;
        let (vr, name) = sp.input;
        let (vr2, _) = sp.input2;
        let f = Fmu::new(lib, "nonfinite");
        for initialized in [false, true] {
            for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
                f.ok(f.reset(), "fmi2Reset");
                if initialized {
                    f.init();
                }
                let good = 0.0055;
                f.ok(f.set_real(vr, good), &format!("fmi2SetReal {name} = {good}"));
                let other_before = if initialized { Some(f.real(vr2)) } else { None };
                f.expect_error(
                    f.set_real(vr, bad),
                    &format!("fmi2SetReal {name} = {bad}"),
                    &["fmi2SetReal", &format!("'{name}'"), "not a finite number"],
                );
                // In the error state get-functions are allowed: the value was not stored.
                assert_eq!(f.real(vr).to_bits(), good.to_bits(), "{}: {name} after rejected {bad}", lib.id);

                // All or nothing: a call with one bad value writes none of its values.
                f.ok(f.reset(), "fmi2Reset");
                if initialized {
                    f.init();
                }
                f.ok(f.set_real(vr, good), &format!("fmi2SetReal {name} = {good}"));
                f.expect_error(
                    f.set_reals(&[vr, vr2], &[2.0 * good, bad]),
                    "fmi2SetReal with a bad second value",
                    &["fmi2SetReal", "not a finite number"],
                );
                assert_eq!(f.real(vr).to_bits(), good.to_bits(), "{}: {name} written by a rejected fmi2SetReal", lib.id);
                if let Some(o) = other_before {
                    assert_eq!(f.real(vr2).to_bits(), o.to_bits(), "{}: second input written by a rejected fmi2SetReal", lib.id);
                }
            }
        }
        f.assert_recovers();
    }
}

/// A refused call changed nothing but the FMI state (stepComplete -> error): the serialized
/// FMU states before and after differ only in the checksum and in the one byte that holds the
/// state's index. (fmi2GetRealStatus, which would tell the time, is not allowed in the error
/// state by the standard's table.)
fn assert_only_the_state_changed(before: &[u8], after: &[u8], what: &str) {
    assert_eq!(before.len(), after.len(), "{what}: the FMU state changed size");
    let guid_len = u32::from_le_bytes(before[8..12].try_into().unwrap()) as usize;
    let sum = 12 + guid_len..12 + guid_len + 8;
    let diff: Vec<usize> = (0..before.len()).filter(|&i| before[i] != after[i] && !sum.contains(&i)).collect();
    let (done, error) = (State::StepComplete as u8, State::Error as u8);
    assert!(diff.len() == 1 && before[diff[0]] == done && after[diff[0]] == error, "{what}: bytes {diff:?} of the FMU state changed");
}

// ---------------------------------------------------------------------------------------------
// 3. Bad communication steps
// ---------------------------------------------------------------------------------------------

#[test]
fn do_step_rejects_zero_negative_and_nan_step_sizes() {
    for lib in both() {
        let f = Fmu::new(lib, "bad-h");
        for h in [0.0, -0.0, -H, f64::NAN, f64::INFINITY] {
            f.reinit();
            f.ok(f.step(0.0, H), "fmi2DoStep");
            let before = f.state_bytes();
            f.expect_error(f.step(H, h), &format!("fmi2DoStep with h = {h}"), &["fmi2DoStep", "communicationStepSize"]);
            // The rejected step did not advance the FMU.
            assert_only_the_state_changed(&before, &f.state_bytes(), &format!("{}: rejected h = {h}", lib.id));
        }
        f.assert_recovers();
    }
}

#[test]
fn do_step_rejects_a_communication_point_that_is_not_the_fmu_time() {
    for lib in both() {
        let f = Fmu::new(lib, "bad-t");
        for t in [0.0, 3.0 * H, -H, 1.0] {
            f.reinit();
            f.ok(f.step(0.0, H), "fmi2DoStep");
            f.ok(f.step(H, H), "fmi2DoStep");
            assert_eq!(f.last_successful_time(), H + H, "{}: last successful time", lib.id);
            let before = f.state_bytes();
            f.expect_error(f.step(t, H), &format!("fmi2DoStep at t = {t} (FMU at {})", 2.0 * H), &["fmi2DoStep", "does not match"]);
            assert_only_the_state_changed(&before, &f.state_bytes(), &format!("{}: rejected t = {t}", lib.id));
        }
        f.reinit();
        f.expect_error(f.step(f64::NAN, H), "fmi2DoStep at t = NaN", &["fmi2DoStep", "currentCommunicationPoint"]);

        // The start time of fmi2SetupExperiment is the first communication point.
        f.ok(f.reset(), "fmi2Reset");
        f.ok(f.setup(0.5), "fmi2SetupExperiment(startTime = 0.5)");
        f.ok(f.enter_init(), "fmi2EnterInitializationMode");
        f.ok(f.exit_init(), "fmi2ExitInitializationMode");
        f.expect_error(f.step(0.0, H), "fmi2DoStep at 0 after startTime 0.5", &["fmi2DoStep", "does not match"]);
        f.ok(f.reset(), "fmi2Reset");
        f.ok(f.setup(0.5), "fmi2SetupExperiment(startTime = 0.5)");
        f.ok(f.enter_init(), "fmi2EnterInitializationMode");
        f.ok(f.exit_init(), "fmi2ExitInitializationMode");
        // Variable communication step sizes are supported.
        f.ok(f.step(0.5, H), "fmi2DoStep at startTime");
        f.ok(f.step(0.5 + H, 2.5 * H), "fmi2DoStep with another step size");
        assert_eq!(f.last_successful_time(), 0.5 + H + 2.5 * H);
    }
}

// ---------------------------------------------------------------------------------------------
// 4. Unknown and mistyped value references
// ---------------------------------------------------------------------------------------------

#[test]
fn unknown_value_references_are_errors_for_every_type() {
    let unknown = format!("unknown value reference {UNKNOWN_VR}");
    let s = CString::new("x").unwrap();
    for lib in both() {
        let f = Fmu::new(lib, "unknown-vr");
        f.init();
        // Get-functions (allowed in the error state, so each one reports the value reference).
        let (st, _) = f.get_reals(&[UNKNOWN_VR]);
        f.expect_error(st, "fmi2GetReal vr 9999", &["fmi2GetReal", &unknown]);
        let (st, _) = f.get_ints(&[UNKNOWN_VR]);
        f.expect_error(st, "fmi2GetInteger vr 9999", &["fmi2GetInteger", &unknown]);
        let (st, _) = f.get_bools(&[UNKNOWN_VR]);
        f.expect_error(st, "fmi2GetBoolean vr 9999", &["fmi2GetBoolean", &unknown]);
        f.expect_error(f.get_string(UNKNOWN_VR), "fmi2GetString vr 9999", &["fmi2GetString", &unknown]);

        // Set-functions, each from a fresh initialized instance.
        f.reinit();
        f.expect_error(f.set_real(UNKNOWN_VR, 1.0), "fmi2SetReal vr 9999", &["fmi2SetReal", &unknown]);
        f.reinit();
        f.expect_error(f.set_int(UNKNOWN_VR, 1), "fmi2SetInteger vr 9999", &["fmi2SetInteger", &unknown]);
        f.reinit();
        f.expect_error(f.set_bool(UNKNOWN_VR, true), "fmi2SetBoolean vr 9999", &["fmi2SetBoolean", &unknown]);
        f.reinit();
        f.expect_error(f.set_string(UNKNOWN_VR, &s), "fmi2SetString vr 9999", &["fmi2SetString", &unknown]);

        // One unknown value reference among good ones: nothing is written.
        f.reinit();
        let (vr, name) = lib.spec.input;
        let before = f.real(vr);
        f.expect_error(f.set_reals(&[vr, UNKNOWN_VR], &[before + 1e-3, 1.0]), "fmi2SetReal [input, 9999]", &["fmi2SetReal", &unknown]);
        assert_eq!(f.real(vr).to_bits(), before.to_bits(), "{}: {name} written by a rejected fmi2SetReal", lib.id);
        f.assert_recovers();
    }
}

#[test]
fn value_references_of_another_type_are_errors() {
    for lib in both() {
        let sp = &lib.spec;
        let f = Fmu::new(lib, "typed-vr");
        f.init();
        // Positive controls: the right function for each type works.
        let (st, _) = f.get_ints(&[sp.integer.0]);
        f.ok(st, &format!("fmi2GetInteger {}", sp.integer.1));
        f.real(sp.output.0);

        let (st, _) = f.get_ints(&[sp.output.0]);
        f.expect_error(st, "fmi2GetInteger of a Real", &["fmi2GetInteger", &format!("'{}'", sp.output.1), "Real"]);
        let (st, _) = f.get_reals(&[sp.integer.0]);
        f.expect_error(st, "fmi2GetReal of an Integer", &["fmi2GetReal", &format!("'{}'", sp.integer.1), "Integer"]);
        let (st, _) = f.get_bools(&[sp.output.0]);
        f.expect_error(st, "fmi2GetBoolean of a Real", &["fmi2GetBoolean", &format!("'{}'", sp.output.1), "Real"]);
        f.expect_error(f.get_string(sp.output.0), "fmi2GetString of a Real", &["fmi2GetString", &format!("'{}'", sp.output.1), "Real"]);

        f.reinit();
        f.expect_error(
            f.set_int(sp.input.0, 1),
            "fmi2SetInteger of a Real input",
            &["fmi2SetInteger", &format!("'{}'", sp.input.1), "Real"],
        );
        f.reinit();
        f.expect_error(
            f.set_real(sp.fixed_int.0, 1.0),
            "fmi2SetReal of an Integer",
            &["fmi2SetReal", &format!("'{}'", sp.fixed_int.1), "Integer"],
        );
        f.assert_recovers();
    }
    let f = Fmu::new(plant(), "typed-bool");
    f.init();
    assert_eq!(f.get_bools(&[pvr::start_in_equilibrium, pvr::fix_magnet]), (OK, vec![1, 0]));
    let (st, _) = f.get_reals(&[pvr::start_in_equilibrium]);
    f.expect_error(st, "fmi2GetReal of a Boolean", &["fmi2GetReal", "'start_in_equilibrium'", "Boolean"]);
}

// ---------------------------------------------------------------------------------------------
// 5. fmi2Instantiate arguments, null pointers
// ---------------------------------------------------------------------------------------------

#[test]
fn instantiate_rejects_wrong_guid_type_name_and_callbacks() {
    for lib in both() {
        let cb = abi::callbacks();

        let name = unique_name(lib, "wrong-guid");
        let cname = CString::new(name.clone()).unwrap();
        let bad_guid = c"{00000000-0000-0000-0000-000000000000}";
        let c = instantiate_raw(lib, Some(cname.as_c_str()), CO_SIMULATION, Some(bad_guid), Some(&*cb));
        assert!(c.is_null(), "{}: instantiated with a wrong GUID", lib.id);
        let log = log_capture::take(&name);
        assert!(
            log.iter().any(|m| m.level == log::Level::Error && m.text.contains("GUID") && m.text.contains("{00000000-0000")),
            "{}: wrong GUID: no error naming it was logged: {log:?}",
            lib.id
        );

        let name = unique_name(lib, "null-guid");
        let cname = CString::new(name.clone()).unwrap();
        assert!(
            instantiate_raw(lib, Some(cname.as_c_str()), CO_SIMULATION, None, Some(&*cb)).is_null(),
            "{}: instantiated with GUID NULL",
            lib.id
        );
        let log = log_capture::take(&name);
        assert!(log.iter().any(|m| m.level == log::Level::Error && m.text.contains("GUID")), "{}: GUID NULL: {log:?}", lib.id);

        let name = unique_name(lib, "model-exchange");
        let cname = CString::new(name.clone()).unwrap();
        let c = instantiate_raw(lib, Some(cname.as_c_str()), MODEL_EXCHANGE, Some(lib.guid.as_c_str()), Some(&*cb));
        assert!(c.is_null(), "{}: instantiated as Model Exchange", lib.id);
        let log = log_capture::take(&name);
        assert!(
            log.iter().any(|m| m.level == log::Level::Error && m.text.contains("Co-Simulation") && m.text.contains("got 0")),
            "{}: fmuType = ModelExchange: {log:?}",
            lib.id
        );

        // Null and empty instance names: NULL, and the error is logged (with an empty name).
        log_capture::take("");
        assert!(
            instantiate_raw(lib, None, CO_SIMULATION, Some(lib.guid.as_c_str()), Some(&*cb)).is_null(),
            "{}: instantiated with instanceName NULL",
            lib.id
        );
        assert!(
            instantiate_raw(lib, Some(c""), CO_SIMULATION, Some(lib.guid.as_c_str()), Some(&*cb)).is_null(),
            "{}: instantiated with instanceName \"\"",
            lib.id
        );
        let log = log_capture::take("");
        assert!(
            log.iter().filter(|m| m.level == log::Level::Error && m.text.contains("instanceName")).count() >= 2,
            "{}: null/empty instanceName: {log:?}",
            lib.id
        );

        // Null callback functions: NULL, no crash.
        let name = unique_name(lib, "null-callbacks");
        let cname = CString::new(name).unwrap();
        assert!(
            instantiate_raw(lib, Some(cname.as_c_str()), CO_SIMULATION, Some(lib.guid.as_c_str()), None).is_null(),
            "{}: instantiated with functions NULL",
            lib.id
        );

        // Positive control: the same arguments with the right GUID and type work.
        let name = unique_name(lib, "good");
        let cname = CString::new(name.clone()).unwrap();
        let c = instantiate_raw(lib, Some(cname.as_c_str()), CO_SIMULATION, Some(lib.guid.as_c_str()), Some(&*cb));
        assert!(!c.is_null(), "{}: correct fmi2Instantiate failed: {:?}", lib.id, log_capture::take(&name));
        unsafe { lib.b.fmi2FreeInstance(c) };
    }
}

#[test]
fn null_pointer_arrays_with_n_above_zero_are_errors() {
    for lib in both() {
        let f = Fmu::new(lib, "null-arrays");
        let api = f.b();
        let vr = [lib.spec.output.0];
        let ivr = [lib.spec.integer.0];
        let mut r = [0.0f64];
        let mut i = [0 as c_int];
        let mut s: [b::fmi2String; 1] = [null()];
        f.init();
        unsafe {
            // n = 0 with null arrays is a valid no-op.
            f.ok(api.fmi2GetReal(f.c, null(), 0, null_mut()), "fmi2GetReal n = 0");
            f.ok(api.fmi2SetReal(f.c, null(), 0, null()), "fmi2SetReal n = 0");

            f.expect_error(
                api.fmi2GetReal(f.c, null(), 1, r.as_mut_ptr()),
                "fmi2GetReal vr NULL",
                &["fmi2GetReal", "'vr'", "null pointer"],
            );
            f.expect_error(
                api.fmi2GetReal(f.c, vr.as_ptr(), 1, null_mut()),
                "fmi2GetReal value NULL",
                &["fmi2GetReal", "'value'", "null pointer"],
            );
            f.expect_error(
                api.fmi2GetInteger(f.c, null(), 1, i.as_mut_ptr()),
                "fmi2GetInteger vr NULL",
                &["fmi2GetInteger", "null pointer"],
            );
            f.expect_error(
                api.fmi2GetInteger(f.c, ivr.as_ptr(), 1, null_mut()),
                "fmi2GetInteger value NULL",
                &["fmi2GetInteger", "null pointer"],
            );
            f.expect_error(
                api.fmi2GetBoolean(f.c, null(), 1, i.as_mut_ptr()),
                "fmi2GetBoolean vr NULL",
                &["fmi2GetBoolean", "null pointer"],
            );
            f.expect_error(api.fmi2GetString(f.c, null(), 1, s.as_mut_ptr()), "fmi2GetString vr NULL", &["fmi2GetString", "null pointer"]);

            let vin = [lib.spec.input.0];
            for (what, call) in [
                ("fmi2SetReal vr NULL", 0),
                ("fmi2SetReal value NULL", 1),
                ("fmi2SetInteger vr NULL", 2),
                ("fmi2SetBoolean value NULL", 3),
                ("fmi2SetString value NULL", 4),
                ("fmi2SetDebugLogging categories NULL", 5),
            ] {
                f.reinit();
                let st = match call {
                    0 => api.fmi2SetReal(f.c, null(), 1, r.as_ptr()),
                    1 => api.fmi2SetReal(f.c, vin.as_ptr(), 1, null()),
                    2 => api.fmi2SetInteger(f.c, null(), 1, i.as_ptr()),
                    3 => api.fmi2SetBoolean(f.c, vin.as_ptr(), 1, null()),
                    4 => api.fmi2SetString(f.c, vin.as_ptr(), 1, null()),
                    _ => api.fmi2SetDebugLogging(f.c, 1, 2, null()),
                };
                let call_name = what.split(' ').next().unwrap();
                f.expect_error(st, what, &[call_name, "null pointer"]);
            }

            // FMU-state functions.
            f.reinit();
            f.expect_error(api.fmi2GetFMUstate(f.c, null_mut()), "fmi2GetFMUstate(NULL)", &["fmi2GetFMUstate", "null pointer"]);
            f.reinit();
            let mut st = null_mut();
            f.ok(f.get_state(&mut st), "fmi2GetFMUstate");
            f.expect_error(
                api.fmi2SerializedFMUstateSize(f.c, st, null_mut()),
                "fmi2SerializedFMUstateSize size NULL",
                &["fmi2SerializedFMUstateSize"],
            );
            f.reinit();
            f.expect_error(
                api.fmi2DeSerializeFMUstate(f.c, null(), 16, &mut st),
                "fmi2DeSerializeFMUstate data NULL",
                &["fmi2DeSerializeFMUstate", "null pointer"],
            );
            f.reinit();
            f.expect_error(api.fmi2SetFMUstate(f.c, null_mut()), "fmi2SetFMUstate(NULL)", &["fmi2SetFMUstate"]);
            f.ok(f.free_state(&mut st), "fmi2FreeFMUstate");

            // A null component is rejected without a crash.
            assert_eq!(api.fmi2DoStep(null_mut(), 0.0, H, 1), ERROR);
            assert_eq!(api.fmi2GetReal(null_mut(), vr.as_ptr(), 1, r.as_mut_ptr()), ERROR);
            assert_eq!(api.fmi2Reset(null_mut()), ERROR);
            assert_eq!(api.fmi2SetupExperiment(null_mut(), 0, 0.0, 0.0, 0, 0.0), ERROR);
            api.fmi2FreeInstance(null_mut());
        }
        f.assert_recovers();
    }
}

// ---------------------------------------------------------------------------------------------
// 7. FMU state: get/set, serialize/deserialize, bit-for-bit rollback
// ---------------------------------------------------------------------------------------------

/// Drive an instance for `n` steps from `*t` (inputs re-set before every step, as a master
/// does) and record the bits of `record` after each step.
fn run(f: &Fmu, t: &mut f64, n: usize, inputs: &[(u32, f64)], h_of: fn(usize) -> f64, record: &[u32]) -> Vec<Vec<u64>> {
    let (ivr, ival): (Vec<u32>, Vec<f64>) = inputs.iter().copied().unzip();
    let mut out = Vec::with_capacity(n);
    for k in 0..n {
        f.ok(f.set_reals(&ivr, &ival), "fmi2SetReal inputs");
        let h = h_of(k);
        f.ok(f.step(*t, h), &format!("fmi2DoStep at t = {t}"));
        *t += h;
        let (s, v) = f.get_reals(record);
        f.ok(s, "fmi2GetReal");
        out.push(bits(&v));
    }
    out
}

fn assert_moves(traj: &[Vec<u64>], what: &str) {
    let first = &traj[0];
    let last = &traj[traj.len() - 1];
    for (j, (a, b)) in first.iter().zip(last).enumerate() {
        assert_ne!(a, b, "{what}: recorded variable #{j} did not change over the run; the comparison would prove nothing");
        assert!(f64::from_bits(*b).is_finite(), "{what}: recorded variable #{j} not finite");
    }
}

/// The rollback check shared by both FMUs.
fn check_rollback(lib: &'static Lib, inputs: &[(u32, f64)], h_of: fn(usize) -> f64, record: &[u32], n: usize, m: usize) {
    let f = Fmu::new(lib, "rollback");
    f.init();
    let mut t = 0.0;
    run(&f, &mut t, n, inputs, h_of, record);
    let t_n = t;

    let mut s = null_mut();
    f.ok(f.get_state(&mut s), "fmi2GetFMUstate");
    assert!(!s.is_null(), "{}: fmi2GetFMUstate gave NULL", lib.id);
    let first = run(&f, &mut t, m, inputs, h_of, record);
    assert_moves(&first, lib.id);
    let t_end = t;

    // Restore and replay: bit-for-bit identical.
    f.ok(f.set_state(s), "fmi2SetFMUstate");
    assert_eq!(f.last_successful_time(), t_n, "{}: time after fmi2SetFMUstate", lib.id);
    // The FMU is back at t_n: stepping from t_end is now a mismatch...
    f.expect_error(f.step(t_end, h_of(0)), "fmi2DoStep from the pre-rollback time", &["fmi2DoStep", "does not match"]);
    // ...and after that fmi2Error the simulation restarts from the stored state (FMI 2.0 2.1.3).
    f.ok(f.set_state(s), "fmi2SetFMUstate in the error state");
    let mut t2 = t_n;
    let second = run(&f, &mut t2, m, inputs, h_of, record);
    assert_eq!(first, second, "{}: replay after fmi2SetFMUstate is not bit-identical", lib.id);
    assert_eq!(t2, t_end);

    // fmi2GetFMUstate into an existing state overwrites it.
    f.ok(f.set_state(s), "fmi2SetFMUstate");
    let mut s_again = s;
    f.ok(f.get_state(&mut s_again), "fmi2GetFMUstate into the existing state");
    assert_eq!(s_again, s, "{}: fmi2GetFMUstate with a non-NULL state must reuse it", lib.id);

    // Serialize, free, deserialize, restore, replay.
    let bytes = f.serialize(s);
    let mut small = vec![0u8; bytes.len() - 1];
    f.expect_error(f.serialize_into(s, &mut small), "fmi2SerializeFMUstate into a too small buffer", &["fmi2SerializeFMUstate", "buffer"]);
    f.ok(f.set_state(s), "fmi2SetFMUstate after an error");
    let stale = s;
    f.ok(f.free_state(&mut s), "fmi2FreeFMUstate");
    assert!(s.is_null(), "{}: fmi2FreeFMUstate must set the state to NULL", lib.id);
    let mut stale_copy = stale;
    f.expect_error(f.free_state(&mut stale_copy), "fmi2FreeFMUstate twice", &["fmi2FreeFMUstate", "not a state of this instance"]);
    f.ok(f.reset(), "fmi2Reset");
    f.init();

    let mut s2 = null_mut();
    f.ok(f.deserialize(&bytes, &mut s2), "fmi2DeSerializeFMUstate");
    assert!(!s2.is_null());
    assert_eq!(f.serialize(s2), bytes, "{}: serialize(deserialize(bytes)) differs from bytes", lib.id);
    f.ok(f.set_state(s2), "fmi2SetFMUstate (deserialized)");
    let mut t3 = t_n;
    let third = run(&f, &mut t3, m, inputs, h_of, record);
    assert_eq!(first, third, "{}: replay from the deserialized state is not bit-identical", lib.id);
    f.ok(f.free_state(&mut s2), "fmi2FreeFMUstate");

    // The serialized state moves to another instance that was never initialized.
    let g = Fmu::new(lib, "rollback-target");
    let mut s3 = null_mut();
    g.ok(g.deserialize(&bytes, &mut s3), "fmi2DeSerializeFMUstate in a fresh instance");
    g.ok(g.set_state(s3), "fmi2SetFMUstate in a fresh instance");
    let mut t4 = t_n;
    let fourth = run(&g, &mut t4, m, inputs, h_of, record);
    assert_eq!(first, fourth, "{}: another instance restored from the serialized state is not bit-identical", lib.id);
}

#[test]
fn plant_fmu_state_rollback_is_bit_identical() {
    // start_in_equilibrium (default) at 5 mm, then a constant 6 V coil voltage moves it.
    check_rollback(plant(), &[(pvr::u, 6.0)], |_| H, &[pvr::gap, pvr::B, pvr::i], 200, 300);
}

#[test]
fn controller_fmu_state_rollback_is_bit_identical() {
    let inputs =
        [(cvr::gap, 0.0051), (cvr::B, 0.15), (cvr::a_magnet, 0.1), (cvr::gap_ref, 0.005), (cvr::z_track, 0.0), (cvr::v_track, 0.0)];
    // Communication steps of 1, 2 and 3 controller samples.
    check_rollback(controller(), &inputs, |k| [H, 2.0 * H, H, 3.0 * H][k % 4], &[cvr::u, cvr::B_des, cvr::F_des], 100, 200);
}

#[test]
fn foreign_and_garbage_fmu_states_are_rejected() {
    for lib in both() {
        let other = if lib.id == plant().id { controller() } else { plant() };
        let a = Fmu::new(lib, "state-owner");
        let b = Fmu::new(lib, "state-thief");
        a.init();
        b.init();
        a.ok(a.step(0.0, H), "fmi2DoStep");
        let mut sa = null_mut();
        a.ok(a.get_state(&mut sa), "fmi2GetFMUstate");

        // A state of another instance.
        let before = b.state_bytes();
        b.expect_error(
            b.set_state(sa),
            "fmi2SetFMUstate with another instance's state",
            &["fmi2SetFMUstate", "not a state of this instance"],
        );
        assert_only_the_state_changed(&before, &b.state_bytes(), &format!("{}: a rejected fmi2SetFMUstate", lib.id));
        b.ok(b.reset(), "fmi2Reset");
        let mut sa_copy = sa;
        b.expect_error(
            b.free_state(&mut sa_copy),
            "fmi2FreeFMUstate with another instance's state",
            &["fmi2FreeFMUstate", "not a state of this instance"],
        );
        b.reinit();
        let (st, _) = b.serialized_size(sa);
        b.expect_error(st, "fmi2SerializedFMUstateSize with another instance's state", &["fmi2SerializedFMUstateSize"]);
        // The owner still has it.
        a.ok(a.set_state(sa), "fmi2SetFMUstate by the owner");
        let bytes = a.serialize(sa);

        // Garbage, truncated and other-FMU bytes.
        b.reinit();
        let mut s = null_mut();
        b.expect_error(
            b.deserialize(b"this is not an FMU state, just some bytes", &mut s),
            "fmi2DeSerializeFMUstate(garbage)",
            &["fmi2DeSerializeFMUstate", "not an FMU state"],
        );
        assert!(s.is_null(), "{}: a state was created from garbage", lib.id);
        b.reinit();
        b.expect_error(
            b.deserialize(&bytes[..bytes.len() / 2], &mut s),
            "fmi2DeSerializeFMUstate(truncated)",
            &["fmi2DeSerializeFMUstate", "corrupt"],
        );
        assert!(s.is_null());
        b.reinit();
        b.expect_error(b.deserialize(&[], &mut s), "fmi2DeSerializeFMUstate(empty)", &["fmi2DeSerializeFMUstate"]);
        assert!(s.is_null());

        let c = Fmu::new(other, "state-other-fmu");
        c.init();
        let mut sc = null_mut();
        c.ok(c.get_state(&mut sc), "fmi2GetFMUstate");
        let other_bytes = c.serialize(sc);
        b.reinit();
        b.expect_error(
            b.deserialize(&other_bytes, &mut s),
            "fmi2DeSerializeFMUstate(bytes of the other FMU)",
            &["fmi2DeSerializeFMUstate", "another FMU"],
        );
        assert!(s.is_null());

        // And the valid bytes are accepted by b.
        b.reinit();
        b.ok(b.deserialize(&bytes, &mut s), "fmi2DeSerializeFMUstate(valid)");
        b.ok(b.set_state(s), "fmi2SetFMUstate(deserialized)");
        assert_eq!(b.last_successful_time(), H);
        a.ok(a.free_state(&mut sa), "fmi2FreeFMUstate");
        b.ok(b.free_state(&mut s), "fmi2FreeFMUstate");
    }
}

// ---------------------------------------------------------------------------------------------
// 8. Threads and many instances
// ---------------------------------------------------------------------------------------------

/// An open-loop voltage profile around the equilibrium voltage.
fn voltage(t: f64) -> f64 {
    5.0 + 2.0 * (2.0 * std::f64::consts::PI * 20.0 * t).sin()
}

fn open_loop_run(f: &Fmu, steps: usize) -> Vec<[u64; 3]> {
    f.init();
    let mut t = 0.0;
    let mut out = Vec::with_capacity(steps);
    for _ in 0..steps {
        f.ok(f.set_real(pvr::u, voltage(t)), "fmi2SetReal u");
        f.ok(f.step(t, H), "fmi2DoStep");
        t += H;
        let (s, v) = f.get_reals(&[pvr::gap, pvr::B, pvr::i]);
        f.ok(s, "fmi2GetReal");
        out.push([v[0].to_bits(), v[1].to_bits(), v[2].to_bits()]);
    }
    out
}

#[test]
fn eight_threads_give_bit_identical_trajectories() {
    const STEPS: usize = 2000;
    let reference = open_loop_run(&Fmu::new(plant(), "thread-ref"), STEPS);
    let r: Vec<Vec<u64>> = reference.iter().map(|x| x.to_vec()).collect();
    assert_moves(&r, "open-loop reference");

    let barrier = std::sync::Barrier::new(8);
    let runs: Vec<Vec<[u64; 3]>> = std::thread::scope(|scope| {
        let handles: Vec<_> = (0..8)
            .map(|k| {
                let barrier = &barrier;
                scope.spawn(move || {
                    let f = Fmu::new(plant(), &format!("thread{k}"));
                    barrier.wait();
                    open_loop_run(&f, STEPS)
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join().expect("worker thread panicked")).collect()
    });
    for (k, run) in runs.iter().enumerate() {
        if let Some(step) = run.iter().zip(&reference).position(|(a, b)| a != b) {
            panic!("thread {k}: trajectory differs from the main-thread run at step {step}: {:?} vs {:?}", run[step], reference[step]);
        }
        assert_eq!(run.len(), reference.len());
    }
}

#[test]
fn hundred_plant_instances_at_once_do_not_interfere() {
    let fmus: Vec<Fmu> = (0..100).map(|k| Fmu::new(plant(), &format!("many{k}"))).collect();
    let ptrs: std::collections::HashSet<usize> = fmus.iter().map(|f| f.c as usize).collect();
    assert_eq!(ptrs.len(), 100, "instances share a component pointer");
    for f in &fmus {
        f.init();
    }
    let u_of = |k: usize| 4.0 + (k % 10) as f64 * 0.5;
    let mut t = 0.0;
    for _ in 0..50 {
        // Round robin: every instance takes its step before any takes the next.
        for (k, f) in fmus.iter().enumerate() {
            f.ok(f.set_real(pvr::u, u_of(k)), "fmi2SetReal u");
            f.ok(f.step(t, H), "fmi2DoStep");
        }
        t += H;
    }
    let outputs: Vec<Vec<u64>> = fmus
        .iter()
        .map(|f| {
            let (s, v) = f.get_reals(&[pvr::gap, pvr::B, pvr::i, pvr::v_magnet]);
            f.ok(s, "fmi2GetReal");
            bits(&v)
        })
        .collect();
    for k in 0..100 {
        assert_eq!(outputs[k], outputs[k % 10], "instance {k} differs from instance {} with the same input", k % 10);
    }
    let distinct: std::collections::HashSet<&Vec<u64>> = outputs[..10].iter().collect();
    assert_eq!(distinct.len(), 10, "different inputs gave equal outputs: instances are not independent");
    drop(fmus);
}

// ---------------------------------------------------------------------------------------------
// 9. Debug logging categories
// ---------------------------------------------------------------------------------------------

fn call_traces(log: &[Msg]) -> Vec<String> {
    log.iter().filter(|m| m.level == log::Level::Info && m.text.starts_with("fmi2")).map(|m| m.text.clone()).collect()
}

#[test]
fn debug_logging_accepts_declared_and_rejects_unknown_categories() {
    for lib in both() {
        let f = Fmu::new(lib, "debug-logging");
        f.expect_error(
            f.debug_logging(true, &["noSuchCategory"]),
            "fmi2SetDebugLogging(noSuchCategory)",
            &["fmi2SetDebugLogging", "noSuchCategory", "logEvents"],
        );
        f.expect_error(
            f.debug_logging(true, &["logEvents", "noSuchCategory"]),
            "fmi2SetDebugLogging(logEvents, noSuchCategory)",
            &["noSuchCategory"],
        );
        f.ok(f.reset(), "fmi2Reset");
        f.ok(f.debug_logging(true, &["logEvents"]), "fmi2SetDebugLogging(logEvents)");
        // Only logEvents is on: fmi2 calls are not traced.
        f.init();
        f.ok(f.step(0.0, H), "fmi2DoStep");
        let traces = call_traces(&f.log());
        assert!(traces.is_empty(), "{}: only logEvents enabled, but logFmi2Call messages arrived: {traces:?}", lib.id);
        // Turning one category off while logging is off must not turn the others on.
        let g = Fmu::new(lib, "debug-logging-off");
        g.ok(g.debug_logging(false, &["logEvents"]), "fmi2SetDebugLogging(off, logEvents)");
        g.init();
        g.ok(g.step(0.0, H), "fmi2DoStep");
        let traces = call_traces(&g.log());
        assert!(traces.is_empty(), "{}: logging off, one category switched off, but messages arrived: {traces:?}", lib.id);

        // logFmi2Call on: calls are traced; off again: they are not.
        f.ok(f.debug_logging(true, &["logFmi2Call"]), "fmi2SetDebugLogging(logFmi2Call)");
        f.ok(f.step(H, H), "fmi2DoStep");
        let traces = call_traces(&f.log());
        assert!(traces.iter().any(|t| t.contains("fmi2DoStep")), "{}: logFmi2Call enabled but fmi2DoStep not traced: {traces:?}", lib.id);
        f.ok(f.debug_logging(false, &["logFmi2Call"]), "fmi2SetDebugLogging(off, logFmi2Call)");
        f.log();
        f.ok(f.step(2.0 * H, H), "fmi2DoStep");
        let traces = call_traces(&f.log());
        assert!(traces.is_empty(), "{}: logFmi2Call disabled but still traced: {traces:?}", lib.id);
        // No categories: all on / all off.
        f.ok(f.debug_logging(true, &[]), "fmi2SetDebugLogging(on, all)");
        f.ok(f.step(3.0 * H, H), "fmi2DoStep");
        assert!(call_traces(&f.log()).iter().any(|t| t.contains("fmi2DoStep")), "{}: all categories on, fmi2DoStep not traced", lib.id);
        f.ok(f.debug_logging(false, &[]), "fmi2SetDebugLogging(off, all)");
        f.log(); // (the fmi2SetDebugLogging call itself was traced)
        f.ok(f.step(4.0 * H, H), "fmi2DoStep");
        assert!(call_traces(&f.log()).is_empty(), "{}: logging off, still traced", lib.id);
    }
}

#[test]
fn log_events_category_delivers_plant_contact_events_only_when_enabled() {
    // Drive the magnet from equilibrium into contact (coil switched off: it drops onto the
    // skids) with logEvents on in one instance and logging off in another.
    let on = Fmu::new(plant(), "events-on");
    let off = Fmu::new(plant(), "events-off");
    on.ok(on.debug_logging(true, &["logEvents"]), "fmi2SetDebugLogging(logEvents)");
    let mut contacts = Vec::new();
    for f in [&on, &off] {
        f.init();
        let mut t = 0.0;
        let mut contact = 0;
        for _ in 0..10_000 {
            f.ok(f.set_real(pvr::u, 0.0), "fmi2SetReal u");
            f.ok(f.step(t, H), "fmi2DoStep");
            t += H;
            let (s, c) = f.get_ints(&[pvr::contact]);
            f.ok(s, "fmi2GetInteger contact");
            contact = c[0];
            if contact != 0 {
                break;
            }
        }
        contacts.push(contact);
    }
    assert!(contacts.iter().all(|&c| c != 0), "no contact within 1 s with the coil off: {contacts:?}");
    let log_on = on.log();
    assert!(
        log_on.iter().any(|m| m.level == log::Level::Info && m.text.contains("contact changed")),
        "logEvents on: no contact event logged: {log_on:?}"
    );
    assert!(call_traces(&log_on).is_empty(), "only logEvents on, but calls traced");
    let log_off = off.log();
    assert!(log_off.is_empty(), "logging off: messages arrived: {log_off:?}");
}

/// ModelStructure of every packaged FMU (FMI 2.0 section 2.2.8): each output is listed once
/// in `<Outputs>`, and every `dependencies` list of every section names variables in
/// ascending index order, as the schema requires. The modelDescription reader enforces the
/// same rule, so a master built on it refuses a description that breaks it (checked on one).
#[test]
fn every_dependency_list_of_every_fmu_is_in_ascending_order() {
    let fmus = abi::packaged_fmus(&common::fmus().dir);
    assert!(fmus.len() >= 5, "packaged FMUs: {fmus:?}");
    let mut lists = 0;
    for path in &fmus {
        let lib = abi::load(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let md = &lib.md;
        let outputs: Vec<usize> =
            md.variables.iter().enumerate().filter(|(_, v)| v.causality == abi::Causality::Output).map(|(i, _)| i + 1).collect();
        let listed: Vec<usize> = md.unknowns.iter().filter(|u| u.0 == "Outputs").map(|u| u.1).collect();
        assert_eq!(listed, outputs, "{}: <Outputs> must list every output once, in order", md.model_name);
        for (section, index, deps) in &md.unknowns {
            if let Some(d) = deps {
                lists += 1;
                assert!(d.windows(2).all(|w| w[0] < w[1]), "{} {section} {index}: dependencies {d:?} not ascending", md.model_name);
                assert!(d.iter().all(|&j| j >= 1 && j <= md.variables.len()), "{} {section} {index}: {d:?}", md.model_name);
            }
        }
    }
    assert!(lists > 20, "only {lists} dependency lists seen");
    // The reader refuses the order the issue found in MaglevPlant's a_magnet.
    let mut zip = zip::ZipArchive::new(std::fs::File::open(&fmus[0]).unwrap()).unwrap();
    let mut xml = String::new();
    std::io::Read::read_to_string(&mut zip.by_name("modelDescription.xml").unwrap(), &mut xml).unwrap();
    assert!(abi::parse_model_description(&xml).is_ok());
    let at = xml.find("dependencies=\"").expect("a dependencies attribute") + "dependencies=\"".len();
    let end = at + xml[at..].find('"').unwrap();
    let mut list: Vec<&str> = xml[at..end].split(' ').collect();
    if list.len() < 2 {
        list.push("1");
    }
    list.reverse();
    let broken = format!("{}{}{}", &xml[..at], list.join(" "), &xml[end..]);
    let e = abi::parse_model_description(&broken).unwrap_err().to_string();
    assert!(e.contains("ascending"), "{e}");
}
