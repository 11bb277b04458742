//! Random FMI 2.0 call sequences through the C ABI of every packaged FMU (`target/fmu/*.fmu`,
//! so FMUs added later are fuzzed without touching this file), checked call by call against
//! an independent reference model of the Co-Simulation state machine.
//!
//! The reference model is written from the standard, not from the FMU's code:
//! - which functions are allowed in which state: the table of FMI 2.0 section 4.2.4;
//! - which variables may be set in which state: its footnotes, with causality, variability
//!   and `initial` read from the FMU's modelDescription.xml (defaults of section 2.2.7);
//! - after fmi2Error the instance is in the error state (section 2.1.3): from there only the
//!   functions the table allows for it are expected to work (get, FMU state, reset, free);
//!   anything else must keep returning fmi2Error; fmi2Reset brings it back to instantiated.
//!
//! Where the standard leaves the answer to the FMU, the reference encodes this project's
//! documented behaviour (docs/conventions.md, "Bad input"): NaN/inf or out-of-[min, max] values,
//! zero/negative/NaN step sizes, a communication point other than the FMU's time, a step past
//! stopTime, unknown value references and unknown log categories are fmi2Error; a rejected
//! call changes no value; FMU-state bytes that were not produced by this FMU (truncated,
//! corrupted, foreign) are refused.
//!
//! Physics-dependent answers: with every variable at its start value ("untainted") a step of
//! at most 10 ms, initialization and every get must succeed; once a hostile but legal value
//! was set (huge, subnormal, random) initialization and steps may answer fmi2OK, fmi2Discard
//! or fmi2Error (all documented), never anything else, never crash or hang; a get that has to
//! recompute outputs from hostile inputs may answer fmi2Error too. Every fmi2Error on a live
//! instance must come with an error message through the logger. Every output an FMU hands
//! out with fmi2OK outside the error state is finite and within its [min, max]: after every
//! successful step or initialization all outputs are read and checked, and so is every
//! output any get returns.
//!
//! 100 000 calls per FMU by default; `MAGLEV_FUZZ_CALLS` for longer runs, `MAGLEV_FUZZ_SEED`
//! for another sequence (the seed is printed, and every failure names the seed and the call).
//! A watchdog aborts the process with the seed and the call if one call hangs for 120 s.

mod common;

use fmi::fmi2::binding as b;
use maglev_cli::abi::{self, Causality, Initial, Loaded, Ty, Var, Variability};
use std::collections::{HashMap, VecDeque};
use std::ffi::{c_char, CString};
use std::ptr::{null, null_mut};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Mutex, Once, PoisonError};

type Status = b::fmi2Status;
const OK: Status = abi::OK;
const DISCARD: Status = abi::DISCARD;
const ERROR: Status = abi::ERROR;

// ---------------------------------------------------------------------------------------------
// Seeded random numbers (xorshift64*), no dependency
// ---------------------------------------------------------------------------------------------

struct Rng(u64);

impl Rng {
    fn new(seed: u64) -> Rng {
        Rng(seed.wrapping_mul(0x9e37_79b9_7f4a_7c15) | 1)
    }
    fn next(&mut self) -> u64 {
        let mut x = self.0;
        x ^= x >> 12;
        x ^= x << 25;
        x ^= x >> 27;
        self.0 = x;
        x.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }
    fn below(&mut self, n: u64) -> u64 {
        self.next() % n
    }
    fn chance(&mut self, percent: u64) -> bool {
        self.below(100) < percent
    }
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
    fn pick<'a, T>(&mut self, v: &'a [T]) -> &'a T {
        &v[self.below(v.len() as u64) as usize]
    }
}

// ---------------------------------------------------------------------------------------------
// Error messages per instance (the fmi crate's logger forwards to `log`, target = instance)
// ---------------------------------------------------------------------------------------------

static ERRORS: Mutex<Option<HashMap<String, (u64, String)>>> = Mutex::new(None);

struct Capture;
static CAPTURE: Capture = Capture;

impl log::Log for Capture {
    fn enabled(&self, m: &log::Metadata) -> bool {
        m.level() == log::Level::Error
    }
    fn log(&self, r: &log::Record) {
        if r.level() == log::Level::Error && r.module_path() == Some("logger") {
            let mut g = ERRORS.lock().unwrap_or_else(PoisonError::into_inner);
            let e = g.get_or_insert_with(HashMap::new).entry(r.target().to_string()).or_default();
            e.0 += 1;
            e.1 = r.args().to_string();
        }
    }
    fn flush(&self) {}
}

fn install_logger() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        log::set_logger(&CAPTURE).expect("no other logger in this test binary");
        log::set_max_level(log::LevelFilter::Error);
    });
}

fn errors_logged(name: &str) -> (u64, String) {
    ERRORS.lock().unwrap_or_else(PoisonError::into_inner).as_ref().and_then(|m| m.get(name).cloned()).unwrap_or_default()
}

// ---------------------------------------------------------------------------------------------
// The reference model
// ---------------------------------------------------------------------------------------------

/// Co-Simulation states (FMI 2.0 figure of section 4.2.4) that a synchronous FMU reaches.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum St {
    Instantiated,
    Init,
    StepComplete,
    StepFailed,
    Terminated,
    Error,
}

use St::*;

/// The rows of the table of section 4.2.4 for the functions fuzzed here (columns of the
/// states above; stepInProgress/stepCanceled are never reached, fatal never returned).
mod table {
    use super::St::{self, *};
    pub const ALL: &[St] = &[Instantiated, Init, StepComplete, StepFailed, Terminated, Error];
    pub const SET_DEBUG_LOGGING: &[St] = ALL;
    pub const RESET: &[St] = ALL;
    pub const SETUP_EXPERIMENT: &[St] = &[Instantiated];
    pub const ENTER_INIT: &[St] = &[Instantiated];
    pub const EXIT_INIT: &[St] = &[Init];
    pub const TERMINATE: &[St] = &[StepComplete, StepFailed];
    pub const GET: &[St] = &[Init, StepComplete, StepFailed, Terminated, Error];
    pub const SET: &[St] = &[Instantiated, Init, StepComplete];
    pub const FMU_STATE: &[St] = ALL;
    pub const DO_STEP: &[St] = &[StepComplete];
    /// fmi2Get*Status: stepComplete, stepInProgress, stepFailed, terminated; not in error.
    pub const STATUS: &[St] = &[StepComplete, StepFailed, Terminated];
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Val {
    R(f64),
    I(i32),
    B(bool),
}

/// What the reference knows of an instance (and what an FMU state saves).
#[derive(Debug, Clone)]
struct Model {
    st: St,
    time: f64,
    start: f64,
    stop: Option<f64>,
    /// Current values of every variable that has a start value (inputs, parameters).
    values: HashMap<(Ty, u32), Val>,
    /// A value other than the start value was set: physics may refuse.
    tainted: bool,
}

fn start_values(lib: &Loaded) -> HashMap<(Ty, u32), Val> {
    let mut m = HashMap::new();
    for v in &lib.md.variables {
        let val = match v.ty {
            Ty::Real => v.start_f64().map(Val::R),
            Ty::Integer | Ty::Enumeration => v.start_i32().map(Val::I),
            Ty::Boolean => v.start_bool().map(Val::B),
            Ty::String => None,
        };
        if let (Some(val), true) = (val, v.causality != Causality::Output) {
            m.insert((v.ty, v.vr), val);
        }
    }
    m
}

impl Model {
    fn fresh(lib: &Loaded) -> Model {
        Model { st: Instantiated, time: 0.0, start: 0.0, stop: None, values: start_values(lib), tainted: false }
    }
}

/// An output value handed out with fmi2OK: finite (Real) and within the declared [min, max].
/// Variables that are not outputs pass (their values are checked against what was set).
fn output_ok(v: &Var, ty: Ty, r: f64, i: i32) -> bool {
    if v.causality != Causality::Output {
        return true;
    }
    let x = if ty == Ty::Real { r } else { i as f64 };
    x.is_finite() && v.min.is_none_or(|lo| x >= lo) && v.max.is_none_or(|hi| x <= hi)
}

/// May `v` be set in state `st`? (Footnotes of the fmi2SetXXX row of the table in 4.2.4.)
fn settable(v: &Var, st: St) -> bool {
    let input = v.causality == Causality::Input;
    match st {
        // (1) variability != constant and initial = exact or approx; inputs (which have no
        // initial attribute) are settable before initialization, as every master does.
        Instantiated => v.variability != Variability::Constant && (matches!(v.initial(), Some(Initial::Exact | Initial::Approx)) || input),
        // (2) variability != constant and initial = exact, or causality = input.
        Init => v.variability != Variability::Constant && (v.initial() == Some(Initial::Exact) || input),
        // (3) causality = parameter and variability = tunable, or causality = input.
        StepComplete => input || (v.causality == Causality::Parameter && v.variability == Variability::Tunable),
        _ => false,
    }
}

// ---------------------------------------------------------------------------------------------
// One live instance
// ---------------------------------------------------------------------------------------------

struct Inst {
    c: b::fmi2Component,
    name: String,
    m: Model,
    /// Live FMU states of this instance and what they hold.
    states: Vec<(b::fmi2FMUstate, Model)>,
    /// Pointers of states freed already (dangling: must be refused).
    freed: Vec<b::fmi2FMUstate>,
    _cb: Box<b::fmi2CallbackFunctions>,
    _cname: CString,
}

/// Everything one fuzz run of one FMU holds.
struct Fuzz<'a> {
    lib: &'a Loaded,
    /// A live component of another FMU (must be refused).
    foreign: Option<b::fmi2Component>,
    rng: Rng,
    seed: u64,
    insts: Vec<Inst>,
    /// Serialized states: bytes and, for this FMU's, the model they hold.
    blobs: Vec<(Vec<u8>, Option<Model>)>,
    history: VecDeque<String>,
    call: u64,
    serial: u64,
    counts: HashMap<&'static str, [u64; 4]>,
}

static PROGRESS: AtomicU64 = AtomicU64::new(0);
static CURRENT_SEED: AtomicU64 = AtomicU64::new(0);
static WATCHDOG: Once = Once::new();
static IN_CALL: AtomicBool = AtomicBool::new(false);

/// Abort (with the seed) if no call finishes for 120 s: a hang must fail the test, not stall it.
fn start_watchdog() {
    WATCHDOG.call_once(|| {
        std::thread::spawn(|| {
            let mut last = u64::MAX;
            let mut still = 0;
            loop {
                std::thread::sleep(std::time::Duration::from_secs(10));
                let now = PROGRESS.load(Ordering::Relaxed);
                if now == last && IN_CALL.load(Ordering::Relaxed) {
                    still += 1;
                    if still >= 12 {
                        eprintln!(
                            "fuzz_fmi: call {now} has not returned for 120 s (seed {:#x}): an FMI call hangs",
                            CURRENT_SEED.load(Ordering::Relaxed)
                        );
                        std::process::abort();
                    }
                } else {
                    still = 0;
                }
                last = now;
            }
        });
    });
}

fn class(s: Status) -> usize {
    match s {
        OK => 0,
        DISCARD => 1,
        ERROR => 2,
        _ => 3,
    }
}

impl<'a> Fuzz<'a> {
    fn fail(&self, what: &str) -> ! {
        panic!(
            "fuzz {} (seed {:#x}, call {}): {what}\nlast calls:\n  {}\nrerun: MAGLEV_FUZZ_SEED={:#x} cargo test --release --test fuzz_fmi (base seed; this FMU's is derived from it)",
            self.lib.id(),
            self.seed,
            self.call,
            self.history.iter().cloned().collect::<Vec<_>>().join("\n  "),
            base_seed()
        );
    }

    fn note(&mut self, s: String) {
        if self.history.len() == 24 {
            self.history.pop_front();
        }
        self.history.push_back(s);
    }

    /// Check a status against the allowed set; track Error → error state and its message.
    fn expect(&mut self, k: usize, name: &'static str, got: Status, allowed: &[Status], before_errors: u64) {
        self.counts.entry(name).or_default()[class(got)] += 1;
        if !allowed.contains(&got) {
            let (_, msg) = errors_logged(&self.insts[k].name);
            self.fail(&format!("{name} returned {got}, expected one of {allowed:?}; last error logged: {msg}"));
        }
        if got == ERROR {
            let (n, _) = errors_logged(&self.insts[k].name);
            if n <= before_errors {
                self.fail(&format!("{name} returned fmi2Error without logging an error message"));
            }
            self.insts[k].m.st = Error;
        }
    }

    // --- random arguments -----------------------------------------------------------------

    fn vars_of(&self, ty: Ty) -> Vec<&'a Var> {
        self.lib.md.variables.iter().filter(|v| v.ty == ty || (ty == Ty::Integer && v.ty == Ty::Enumeration)).collect()
    }

    /// A value reference: mostly a valid one of the type, sometimes of another type or unknown.
    fn vr(&mut self, ty: Ty) -> u32 {
        let of_type = self.vars_of(ty);
        match self.rng.below(20) {
            0 => u32::MAX,
            1 => self.lib.md.variables.len() as u32 + self.rng.below(3) as u32,
            2 | 3 => self.lib.md.variables[self.rng.below(self.lib.md.variables.len() as u64) as usize].vr,
            _ if !of_type.is_empty() => self.rng.pick(&of_type).vr,
            _ => 7777,
        }
    }

    /// A value reference of the type that may be set in `st` (the inputs and tunable
    /// parameters in stepComplete): sets that pass, so that hostile but legal values reach
    /// the model between steps. Falls back to [`Self::vr`] where none is settable.
    fn settable_vr(&mut self, ty: Ty, st: St) -> u32 {
        let ok: Vec<u32> = self.vars_of(ty).iter().filter(|v| settable(v, st)).map(|v| v.vr).collect();
        if ok.is_empty() {
            self.vr(ty)
        } else {
            *self.rng.pick(&ok)
        }
    }

    fn real_value(&mut self, v: Option<&Var>) -> f64 {
        let start = v.and_then(|v| v.start_f64()).unwrap_or(0.0);
        match self.rng.below(24) {
            0..=9 => start,
            10 => f64::NAN,
            11 => f64::INFINITY,
            12 => f64::NEG_INFINITY,
            13 => {
                if self.rng.chance(50) {
                    f64::MAX
                } else {
                    -f64::MAX
                }
            }
            14 => 5e-324 * (1 + self.rng.below(1000)) as f64,
            15 => f64::MIN_POSITIVE / 3.0,
            16 => {
                if self.rng.chance(50) {
                    1e300
                } else {
                    -1e300
                }
            }
            17 => -0.0,
            18 => start * (1.0 + self.rng.uniform(-1e-3, 1e-3)),
            19 => v.and_then(|v| v.min).unwrap_or(-1.0),
            20 => v.and_then(|v| v.max).unwrap_or(1.0),
            21 => v.and_then(|v| v.min).map_or(-1e6, |m| m - 1e-9 * m.abs().max(1.0)),
            _ => self.rng.uniform(-10.0, 10.0),
        }
    }

    fn int_value(&mut self, v: Option<&Var>) -> i32 {
        let start = v.and_then(|v| v.start_i32()).unwrap_or(0);
        match self.rng.below(10) {
            0..=4 => start,
            5 => i32::MIN,
            6 => i32::MAX,
            7 => v.and_then(|v| v.max).map_or(3, |m| m as i32 + 1),
            _ => self.rng.below(8) as i32 - 3,
        }
    }

    /// h for fmi2DoStep: mostly ordinary, some hostile.
    fn step_size(&mut self) -> f64 {
        match self.rng.below(40) {
            0..=24 => *self.rng.pick(&[1e-4, 5e-5, 2.5e-4, 1e-3, 3e-4]),
            25..=27 => self.rng.uniform(1e-6, 2e-3),
            28 => 5e-324,
            29 => 1e-310,
            30 => 1e-12,
            31 => {
                if self.rng.chance(50) {
                    0.0
                } else {
                    -0.0
                }
            }
            32 => -self.rng.uniform(1e-6, 1.0),
            33 => *self.rng.pick(&[f64::NAN, f64::INFINITY, f64::NEG_INFINITY]),
            34 | 35 => *self.rng.pick(&[1e6, 1e10, 1e100, 1e300, f64::MAX]),
            36 => self.rng.uniform(0.01, 0.1),
            _ => 1e-2,
        }
    }

    // --- the calls --------------------------------------------------------------------------

    fn instantiate(&mut self) {
        let lib = self.lib;
        self.serial += 1;
        let name = format!("{}-fuzz-{:x}-{}", lib.id(), self.seed, self.serial);
        let cname = CString::new(name.clone()).unwrap();
        let cb = abi::callbacks();
        let wrong_guid = CString::new("{00000000-0000-0000-0000-000000000000}").unwrap();
        let empty = CString::new("").unwrap();
        let (name_p, ty, guid_p, cb_p, valid, what): (
            *const c_char,
            b::fmi2Type,
            *const c_char,
            *const b::fmi2CallbackFunctions,
            bool,
            &str,
        ) = match self.rng.below(12) {
            0 => (null(), b::fmi2Type_fmi2CoSimulation, lib.guid.as_ptr(), &*cb, false, "name NULL"),
            1 => (empty.as_ptr(), b::fmi2Type_fmi2CoSimulation, lib.guid.as_ptr(), &*cb, false, "name empty"),
            2 => (cname.as_ptr(), b::fmi2Type_fmi2ModelExchange, lib.guid.as_ptr(), &*cb, false, "ModelExchange"),
            3 => (cname.as_ptr(), 7, lib.guid.as_ptr(), &*cb, false, "type 7"),
            4 => (cname.as_ptr(), b::fmi2Type_fmi2CoSimulation, wrong_guid.as_ptr(), &*cb, false, "wrong GUID"),
            5 => (cname.as_ptr(), b::fmi2Type_fmi2CoSimulation, null(), &*cb, false, "GUID NULL"),
            6 => (cname.as_ptr(), b::fmi2Type_fmi2CoSimulation, lib.guid.as_ptr(), null(), false, "callbacks NULL"),
            _ => (cname.as_ptr(), b::fmi2Type_fmi2CoSimulation, lib.guid.as_ptr(), &*cb, true, "valid"),
        };
        let logging = self.rng.chance(30) as i32;
        let res = if self.rng.chance(50) { lib.resource_uri.as_ptr() } else { null() };
        self.note(format!("fmi2Instantiate({what}, loggingOn = {logging})"));
        let c = unsafe { lib.b.fmi2Instantiate(name_p, ty, guid_p, res, cb_p, 0, logging) };
        let counts = self.counts.entry("fmi2Instantiate").or_default();
        counts[if c.is_null() { 2 } else { 0 }] += 1;
        match (valid, c.is_null()) {
            (true, false) => {
                self.insts.push(Inst { c, name, m: Model::fresh(lib), states: Vec::new(), freed: Vec::new(), _cb: cb, _cname: cname })
            }
            (false, true) => {}
            (true, true) => self.fail("fmi2Instantiate with valid arguments returned NULL"),
            (false, false) => {
                unsafe { lib.b.fmi2FreeInstance(c) };
                self.fail(&format!("fmi2Instantiate({what}) returned an instance, expected NULL"));
            }
        }
    }

    fn free_instance(&mut self, k: usize) {
        self.note(format!("fmi2FreeInstance(#{k}) in {:?}", self.insts[k].m.st));
        let inst = self.insts.swap_remove(k);
        unsafe { self.lib.b.fmi2FreeInstance(inst.c) };
        self.counts.entry("fmi2FreeInstance").or_default()[0] += 1;
    }

    /// One random call on instance k.
    fn call_on(&mut self, k: usize) {
        let lib = self.lib;
        let api = &lib.b;
        let c = self.insts[k].c;
        let st = self.insts[k].m.st;
        let before = errors_logged(&self.insts[k].name).0;
        // In the error state a master calls what the standard allows there; now and then
        // something else, which must keep failing.
        if st == StepComplete && self.rng.chance(60) {
            // A master mostly exchanges values and steps.
            if self.rng.chance(30) {
                self.exchange(k, before);
            } else {
                self.do_step(k, st, before);
            }
            return;
        }
        let choice = if st == Error && !self.rng.chance(10) {
            *self.rng.pick(&[0u64, 1, 2, 3, 9, 10, 11, 12, 13, 14, 15, 16, 20, 21])
        } else if false {
            0
        } else if st == Error && !self.rng.chance(10) {
            *self.rng.pick(&[0u64, 1, 2, 3, 9, 10, 11, 12, 13, 14, 15, 16, 20, 21])
        } else {
            self.rng.below(26)
        };
        let allowed_in = |t: &[St]| t.contains(&st);
        match choice {
            // ---- get ----
            0..=3 => {
                let ty = [Ty::Real, Ty::Integer, Ty::Boolean, Ty::String][choice as usize];
                let n = self.rng.below(5) as usize;
                let vrs: Vec<u32> = (0..n).map(|_| self.vr(ty)).collect();
                let null_vr = n > 0 && self.rng.chance(3);
                let null_val = n > 0 && self.rng.chance(3);
                let valid_vrs =
                    vrs.iter().all(|&r| lib.md.by_vr(ty, r).is_some() || (ty == Ty::Integer && lib.md.by_vr(Ty::Enumeration, r).is_some()));
                let mut rv = vec![f64::NAN; n];
                let mut iv = vec![i32::MIN; n];
                let mut sv: Vec<*const c_char> = vec![null(); n];
                self.note(format!(
                    "fmi2Get{ty:?}({vrs:?}{}{}) in {st:?}",
                    if null_vr { ", vr NULL" } else { "" },
                    if null_val { ", value NULL" } else { "" }
                ));
                let vp = if null_vr { null() } else { vrs.as_ptr() };
                let s = unsafe {
                    match ty {
                        Ty::Real => api.fmi2GetReal(c, vp, n, if null_val { null_mut() } else { rv.as_mut_ptr() }),
                        Ty::Integer => api.fmi2GetInteger(c, vp, n, if null_val { null_mut() } else { iv.as_mut_ptr() }),
                        Ty::Boolean => api.fmi2GetBoolean(c, vp, n, if null_val { null_mut() } else { iv.as_mut_ptr() }),
                        _ => api.fmi2GetString(c, vp, n, if null_val { null_mut() } else { sv.as_mut_ptr() }),
                    }
                };
                let ok_possible = allowed_in(table::GET) && valid_vrs && !null_vr && !null_val;
                let m = &self.insts[k].m;
                // In initialization mode and after a set in stepComplete a get computes the
                // outputs from the values set: with hostile values that may fail (an output
                // would leave its domain).
                let may_fail = matches!(m.st, Init | StepComplete) && m.tainted;
                let allowed: &[Status] = if !ok_possible {
                    &[ERROR]
                } else if may_fail {
                    &[OK, ERROR]
                } else {
                    &[OK]
                };
                self.expect(k, ["fmi2GetReal", "fmi2GetInteger", "fmi2GetBoolean", "fmi2GetString"][choice as usize], s, allowed, before);
                if s == OK {
                    self.check_values(k, ty, &vrs, &rv, &iv);
                }
            }
            // ---- set ----
            4..=7 => {
                let ty = [Ty::Real, Ty::Integer, Ty::Boolean, Ty::String][(choice - 4) as usize];
                let n = self.rng.below(5) as usize;
                let only_settable = self.rng.chance(50);
                let vrs: Vec<u32> = (0..n).map(|_| if only_settable { self.settable_vr(ty, st) } else { self.vr(ty) }).collect();
                let vars: Vec<Option<&Var>> = vrs
                    .iter()
                    .map(|&r| lib.md.by_vr(ty, r).or_else(|| if ty == Ty::Integer { lib.md.by_vr(Ty::Enumeration, r) } else { None }))
                    .collect();
                let rv: Vec<f64> = vars.iter().map(|v| self.real_value(*v)).collect();
                let iv: Vec<i32> = vars
                    .iter()
                    .map(|v| if ty == Ty::Boolean { *self.rng.pick(&[0, 1, 1, 0, 2, -1]) } else { self.int_value(*v) })
                    .collect();
                let strings: Vec<CString> = (0..n).map(|_| CString::new("x").unwrap()).collect();
                let sp: Vec<*const c_char> = strings.iter().map(|s| s.as_ptr()).collect();
                let null_vr = n > 0 && self.rng.chance(3);
                let null_val = n > 0 && self.rng.chance(3);
                self.note(format!(
                    "fmi2Set{ty:?}({vrs:?} = {}) in {st:?}{}",
                    if ty == Ty::Real { format!("{rv:?}") } else { format!("{iv:?}") },
                    if null_vr || null_val { " (NULL array)" } else { "" }
                ));
                let vp = if null_vr { null() } else { vrs.as_ptr() };
                let s = unsafe {
                    match ty {
                        Ty::Real => api.fmi2SetReal(c, vp, n, if null_val { null() } else { rv.as_ptr() }),
                        Ty::Integer => api.fmi2SetInteger(c, vp, n, if null_val { null() } else { iv.as_ptr() }),
                        Ty::Boolean => api.fmi2SetBoolean(c, vp, n, if null_val { null() } else { iv.as_ptr() }),
                        _ => api.fmi2SetString(c, vp, n, if null_val { null() } else { sp.as_ptr() }),
                    }
                };
                // Every element must be a known variable of the type, settable now, and for
                // Real finite; Real and Integer within [min, max].
                let mut ok = allowed_in(table::SET) && !null_vr && !null_val;
                for (j, v) in vars.iter().enumerate() {
                    ok &= match v {
                        None => false,
                        Some(v) => {
                            settable(v, st)
                                && match ty {
                                    Ty::Real => {
                                        rv[j].is_finite() && v.min.is_none_or(|lo| rv[j] >= lo) && v.max.is_none_or(|hi| rv[j] <= hi)
                                    }
                                    Ty::Integer => v.min.is_none_or(|lo| iv[j] as f64 >= lo) && v.max.is_none_or(|hi| iv[j] as f64 <= hi),
                                    _ => true,
                                }
                        }
                    };
                }
                self.expect(
                    k,
                    ["fmi2SetReal", "fmi2SetInteger", "fmi2SetBoolean", "fmi2SetString"][(choice - 4) as usize],
                    s,
                    if ok { &[OK] } else { &[ERROR] },
                    before,
                );
                if s == OK {
                    let m = &mut self.insts[k].m;
                    for (j, v) in vars.iter().enumerate() {
                        let v = v.expect("checked");
                        let new = match ty {
                            Ty::Real => Val::R(rv[j]),
                            Ty::Boolean => Val::B(iv[j] != 0),
                            _ => Val::I(iv[j]),
                        };
                        let start = start_values(lib).get(&(v.ty, v.vr)).copied();
                        let same = match (start, new) {
                            (Some(Val::R(a)), Val::R(b)) => a == b,
                            (Some(a), b) => a == b,
                            (None, _) => false,
                        };
                        m.tainted |= !same;
                        m.values.insert((v.ty, v.vr), new);
                    }
                    // A master reads the outputs after setting the inputs: they are computed
                    // from the values set (an fmi2Error if one would leave its domain), and
                    // any value handed out with fmi2OK is finite and in range.
                    if matches!(st, Init | StepComplete) && n > 0 {
                        let tainted = self.insts[k].m.tainted;
                        self.read_outputs(k, "after a set", tainted);
                    }
                }
            }
            // ---- life cycle ----
            8 => {
                let tol_def = self.rng.chance(50);
                let tol = *self.rng.pick(&[1e-6, 0.0, -1.0, f64::NAN, f64::INFINITY]);
                let start = match self.rng.below(10) {
                    0..=5 => 0.0,
                    6 => self.rng.uniform(-10.0, 10.0),
                    7 => *self.rng.pick(&[1e300, -1e300, 5e-324, 1e9]),
                    _ => *self.rng.pick(&[f64::NAN, f64::INFINITY, f64::NEG_INFINITY]),
                };
                let stop_def = self.rng.chance(40);
                let stop = match self.rng.below(8) {
                    0 => start + 1e-3,
                    1 => start + 0.05,
                    2 => start + 10.0,
                    3 => f64::INFINITY,
                    4 => start - 1.0,
                    5 => f64::NAN,
                    _ => start + 1e6,
                };
                self.note(format!(
                    "fmi2SetupExperiment(tol {}{tol}, start {start}, stop {}{stop}) in {st:?}",
                    if tol_def { "" } else { "undef " },
                    if stop_def { "" } else { "undef " }
                ));
                let s = unsafe { api.fmi2SetupExperiment(c, tol_def as i32, tol, start, stop_def as i32, stop) };
                let ok = allowed_in(table::SETUP_EXPERIMENT)
                    && start.is_finite()
                    && (!tol_def || (tol.is_finite() && tol >= 0.0))
                    && (!stop_def || (!stop.is_nan() && stop >= start));
                self.expect(k, "fmi2SetupExperiment", s, if ok { &[OK] } else { &[ERROR] }, before);
                if s == OK {
                    let m = &mut self.insts[k].m;
                    m.start = start;
                    m.time = start;
                    m.stop = stop_def.then_some(stop);
                }
            }
            9 => {
                self.note(format!("fmi2Reset in {st:?}"));
                let s = unsafe { api.fmi2Reset(c) };
                self.expect(k, "fmi2Reset", s, if allowed_in(table::RESET) { &[OK] } else { &[ERROR] }, before);
                if s == OK {
                    self.insts[k].m = Model::fresh(lib);
                }
            }
            10 => self.get_state(k, st, before),
            11 => self.set_state(k, st, before),
            12 => self.free_state(k, st, before),
            13 => self.serialize(k, st, before),
            14 => self.deserialize(k, st, before),
            15 => self.debug_logging(k, before),
            16 => self.status(k, st, before),
            17 => {
                self.note(format!("fmi2EnterInitializationMode in {st:?}"));
                let s = unsafe { api.fmi2EnterInitializationMode(c) };
                let allowed: &[Status] = if !allowed_in(table::ENTER_INIT) {
                    &[ERROR]
                } else if self.insts[k].m.tainted {
                    &[OK, ERROR]
                } else {
                    &[OK]
                };
                self.expect(k, "fmi2EnterInitializationMode", s, allowed, before);
                if s == OK {
                    let m = &mut self.insts[k].m;
                    m.st = Init;
                    m.time = m.start;
                    self.check_outputs_finite(k, "after fmi2EnterInitializationMode");
                }
            }
            18 => {
                self.note(format!("fmi2ExitInitializationMode in {st:?}"));
                let s = unsafe { api.fmi2ExitInitializationMode(c) };
                let allowed: &[Status] = if !allowed_in(table::EXIT_INIT) {
                    &[ERROR]
                } else if self.insts[k].m.tainted {
                    &[OK, ERROR]
                } else {
                    &[OK]
                };
                self.expect(k, "fmi2ExitInitializationMode", s, allowed, before);
                if s == OK {
                    self.insts[k].m.st = StepComplete;
                    self.check_outputs_finite(k, "after fmi2ExitInitializationMode");
                }
            }
            19 => {
                self.note(format!("fmi2Terminate in {st:?}"));
                let s = unsafe { api.fmi2Terminate(c) };
                self.expect(k, "fmi2Terminate", s, if allowed_in(table::TERMINATE) { &[OK] } else { &[ERROR] }, before);
                if s == OK {
                    self.insts[k].m.st = Terminated;
                }
            }
            // ---- functions whose capability flag is false, and the asynchronous ones ----
            20 | 21 => {
                let which = self.rng.below(4);
                self.note(format!("unsupported function #{which} in {st:?}"));
                let vr = [0u32];
                let order = [1i32];
                let mut v = [0.0f64];
                let (name, s) = unsafe {
                    match which {
                        0 => (
                            "fmi2GetDirectionalDerivative",
                            api.fmi2GetDirectionalDerivative(c, vr.as_ptr(), 1, vr.as_ptr(), 1, v.as_ptr(), v.as_mut_ptr()),
                        ),
                        1 => {
                            ("fmi2SetRealInputDerivatives", api.fmi2SetRealInputDerivatives(c, vr.as_ptr(), 1, order.as_ptr(), v.as_ptr()))
                        }
                        2 => (
                            "fmi2GetRealOutputDerivatives",
                            api.fmi2GetRealOutputDerivatives(c, vr.as_ptr(), 1, order.as_ptr(), v.as_mut_ptr()),
                        ),
                        _ => ("fmi2CancelStep", api.fmi2CancelStep(c)),
                    }
                };
                // providesDirectionalDerivative = false, canInterpolateInputs = false,
                // maxOutputDerivativeOrder = 0 in the XML; fmi2CancelStep only in stepInProgress.
                let md = &lib.md;
                let supported = match which {
                    0 => md.provides_directional_derivative,
                    1 => md.can_interpolate_inputs,
                    2 => md.max_output_derivative_order > 0,
                    _ => false,
                };
                if supported {
                    // Not fuzzed: only the FMUs of this project, which support none, are.
                    self.counts.entry(name).or_default()[class(s)] += 1;
                    if s == ERROR {
                        self.insts[k].m.st = Error;
                    }
                } else {
                    self.expect(k, name, s, &[ERROR], before);
                }
            }
            // ---- doStep (most calls) ----
            _ => self.do_step(k, st, before),
        }
    }

    /// Set every Real input (to its start value, or now and then to another finite value) and
    /// read every Real output, as a master does between steps.
    fn exchange(&mut self, k: usize, before: u64) {
        let ins: Vec<&Var> = self.lib.md.select(Ty::Real, Causality::Input);
        let vrs: Vec<u32> = ins.iter().map(|v| v.vr).collect();
        let xs: Vec<f64> = ins
            .iter()
            .map(|v| {
                let s0 = v.start_f64().unwrap_or(0.0);
                if self.rng.chance(90) {
                    s0
                } else {
                    s0 + self.rng.uniform(-1e-3, 1e-3) * s0.abs().max(1e-3)
                }
            })
            .collect();
        self.note(format!("exchange: fmi2SetReal(inputs = {xs:?})"));
        let s = unsafe { self.lib.b.fmi2SetReal(self.insts[k].c, vrs.as_ptr(), vrs.len(), xs.as_ptr()) };
        let ok = ins.iter().zip(&xs).all(|(v, &x)| v.min.is_none_or(|lo| x >= lo) && v.max.is_none_or(|hi| x <= hi));
        self.expect(k, "fmi2SetReal", s, if ok { &[OK] } else { &[ERROR] }, before);
        if s == OK {
            let m = &mut self.insts[k].m;
            for (v, &x) in ins.iter().zip(&xs) {
                m.tainted |= Some(x) != v.start_f64();
                m.values.insert((Ty::Real, v.vr), Val::R(x));
            }
            let untainted = !self.insts[k].m.tainted;
            if untainted {
                self.check_outputs_finite(k, "with every input at its start value");
            }
        }
    }

    fn do_step(&mut self, k: usize, st: St, before: u64) {
        let m = self.insts[k].m.clone();
        let h = self.step_size();
        let t = match self.rng.below(20) {
            0 => m.time + 1e-3 * m.time.abs().max(1.0) + 1.0,
            1 => m.time - 1e-3 * m.time.abs().max(1.0) - 1.0,
            2 => *self.rng.pick(&[f64::NAN, f64::INFINITY]),
            _ => m.time,
        };
        self.note(format!("fmi2DoStep(t = {t:e}, h = {h:e}) in {st:?} (time {:e}, stop {:?}, tainted {})", m.time, m.stop, m.tainted));
        IN_CALL.store(true, Ordering::Relaxed);
        let s = unsafe { self.lib.b.fmi2DoStep(self.insts[k].c, t, h, 1) };
        IN_CALL.store(false, Ordering::Relaxed);
        let end = t + h;
        let past_stop = m.stop.map(|s| end > s + 1e-6 * s.abs().max(1.0));
        let near_stop = m.stop.is_some_and(|s| end > s && past_stop == Some(false));
        let legal = allowed_in_tbl(table::DO_STEP, st) && t.is_finite() && h.is_finite() && h > 0.0 && t == m.time;
        let allowed: &[Status] = if !legal || past_stop == Some(true) {
            &[ERROR]
        } else if near_stop {
            &[OK, ERROR]
        } else if !m.tainted && h <= 1e-2 {
            &[OK]
        } else {
            // Hostile but legal: enormous steps or extreme values: documented OK/Discard/Error.
            &[OK, DISCARD, ERROR]
        };
        self.expect(k, "fmi2DoStep", s, allowed, before);
        match s {
            OK => {
                self.insts[k].m.time = end;
                self.check_outputs_finite(k, "after fmi2DoStep returned fmi2OK");
            }
            DISCARD => self.insts[k].m.st = StepFailed,
            _ => {}
        }
    }

    /// Every output, Real and Integer, finite and within its [min, max] (the FMU promises it
    /// after a successful step or initialization).
    fn check_outputs_finite(&mut self, k: usize, when: &str) {
        self.read_outputs(k, when, false);
    }

    /// Read every output; with `may_fail` the FMU may refuse (fmi2Error: the instance is then
    /// in the error state), else it must answer fmi2OK. Whatever it hands out with fmi2OK must
    /// pass [`output_ok`].
    fn read_outputs(&mut self, k: usize, when: &str, may_fail: bool) {
        let allowed: &[Status] = if may_fail { &[OK, ERROR] } else { &[OK] };
        let reals: Vec<&Var> = self.lib.md.select(Ty::Real, Causality::Output);
        let ints: Vec<&Var> = [Ty::Integer, Ty::Enumeration].iter().flat_map(|&t| self.lib.md.select(t, Causality::Output)).collect();
        let (rvr, ivr): (Vec<u32>, Vec<u32>) = (reals.iter().map(|v| v.vr).collect(), ints.iter().map(|v| v.vr).collect());
        let mut y = vec![0.0; rvr.len()];
        let mut n = vec![0i32; ivr.len()];
        let before = errors_logged(&self.insts[k].name).0;
        let s = unsafe { self.lib.b.fmi2GetReal(self.insts[k].c, rvr.as_ptr(), rvr.len(), y.as_mut_ptr()) };
        self.expect(k, "fmi2GetReal", s, allowed, before);
        if s != OK {
            return;
        }
        let s = unsafe { self.lib.b.fmi2GetInteger(self.insts[k].c, ivr.as_ptr(), ivr.len(), n.as_mut_ptr()) };
        self.expect(k, "fmi2GetInteger", s, &[OK], before);
        let bad = reals.iter().zip(&y).find(|(v, &x)| !output_ok(v, Ty::Real, x, 0)).map(|(v, x)| format!("{} = {x}", v.name));
        let bad = bad
            .or_else(|| ints.iter().zip(&n).find(|(v, &i)| !output_ok(v, Ty::Integer, 0.0, i)).map(|(v, i)| format!("{} = {i}", v.name)));
        if let Some(what) = bad {
            self.fail(&format!("{when}: output {what}"));
        }
    }

    /// Values read back equal the values set (or the start values); outputs finite while untainted.
    fn check_values(&mut self, k: usize, ty: Ty, vrs: &[u32], rv: &[f64], iv: &[i32]) {
        for (j, &r) in vrs.iter().enumerate() {
            let var = self
                .lib
                .md
                .by_vr(ty, r)
                .or_else(|| if ty == Ty::Integer { self.lib.md.by_vr(Ty::Enumeration, r) } else { None })
                .expect("valid vr");
            let got = match ty {
                Ty::Real => Val::R(rv[j]),
                Ty::Boolean => Val::B(iv[j] != 0),
                _ => Val::I(iv[j]),
            };
            if let Some(&want) = self.insts[k].m.values.get(&(var.ty, r)) {
                let same = match (want, got) {
                    (Val::R(a), Val::R(b)) => a.to_bits() == b.to_bits(),
                    (a, b) => a == b,
                };
                if !same {
                    self.fail(&format!("{} read back as {got:?}, expected {want:?}", var.name));
                }
            } else if self.insts[k].m.st != Error && !output_ok(var, ty, rv[j], iv[j]) {
                let v = if ty == Ty::Real { rv[j].to_string() } else { iv[j].to_string() };
                self.fail(&format!("{} = {v} handed out with fmi2OK (tainted: {})", var.name, self.insts[k].m.tainted));
            }
        }
    }

    /// A pointer for an FMU-state argument: a live state of this instance, of another
    /// instance, a freed one, garbage, or NULL.
    fn state_ptr(&mut self, k: usize) -> b::fmi2FMUstate {
        let mine = &self.insts[k].states;
        match self.rng.below(10) {
            0..=5 if !mine.is_empty() => mine[self.rng.below(mine.len() as u64) as usize].0,
            6 if !self.insts[k].freed.is_empty() => *self.rng.pick(&self.insts[k].freed),
            7 => {
                let others: Vec<b::fmi2FMUstate> =
                    self.insts.iter().enumerate().filter(|(j, _)| *j != k).flat_map(|(_, i)| i.states.iter().map(|s| s.0)).collect();
                if others.is_empty() {
                    null_mut()
                } else {
                    *self.rng.pick(&others)
                }
            }
            8 => 0x10 as b::fmi2FMUstate,
            _ => null_mut(),
        }
    }

    fn is_live(&self, k: usize, p: b::fmi2FMUstate) -> Option<usize> {
        if p.is_null() {
            return None;
        }
        self.insts[k].states.iter().position(|s| s.0 == p)
    }

    fn adopt(&mut self, k: usize, p: b::fmi2FMUstate, m: Model) {
        for other in self.insts.iter_mut() {
            other.freed.retain(|&q| q != p);
        }
        let inst = &mut self.insts[k];
        match inst.states.iter().position(|s| s.0 == p) {
            Some(i) => inst.states[i].1 = m,
            None => inst.states.push((p, m)),
        }
    }

    fn get_state(&mut self, k: usize, st: St, before: u64) {
        let null_arg = self.rng.chance(5);
        let mut p = if self.rng.chance(60) { null_mut() } else { self.state_ptr(k) };
        self.note(format!("fmi2GetFMUstate(*state = {p:?}{}) in {st:?}", if null_arg { ", state NULL" } else { "" }));
        let ok = allowed_in_tbl(table::FMU_STATE, st) && !null_arg && (p.is_null() || self.is_live(k, p).is_some());
        let was = p;
        let s = unsafe { self.lib.b.fmi2GetFMUstate(self.insts[k].c, if null_arg { null_mut() } else { &mut p }) };
        self.expect(k, "fmi2GetFMUstate", s, if ok { &[OK] } else { &[ERROR] }, before);
        if s == OK {
            if p.is_null() || (!was.is_null() && p != was) {
                self.fail("fmi2GetFMUstate returned NULL, or not the live state it was given");
            }
            let m = self.insts[k].m.clone();
            // m.st is still the state before the call (OK: unchanged).
            self.adopt(k, p, m);
        }
    }

    fn set_state(&mut self, k: usize, st: St, before: u64) {
        let p = self.state_ptr(k);
        self.note(format!("fmi2SetFMUstate({p:?}) in {st:?}"));
        let s = unsafe { self.lib.b.fmi2SetFMUstate(self.insts[k].c, p) };
        let live = self.is_live(k, p);
        let _ = &live;
        self.expect(k, "fmi2SetFMUstate", s, if allowed_in_tbl(table::FMU_STATE, st) && live.is_some() { &[OK] } else { &[ERROR] }, before);
        if s == OK {
            self.insts[k].m = self.insts[k].states[live.unwrap()].1.clone();
        }
    }

    fn free_state(&mut self, k: usize, st: St, before: u64) {
        let null_arg = self.rng.chance(5);
        let mut p = self.state_ptr(k);
        let was = p;
        self.note(format!("fmi2FreeFMUstate({p:?}) in {st:?}"));
        let s = unsafe { self.lib.b.fmi2FreeFMUstate(self.insts[k].c, if null_arg { null_mut() } else { &mut p }) };
        // *FMUstate == NULL: nothing to do (standard); else it must be a live state of ours.
        let ok = allowed_in_tbl(table::FMU_STATE, st) && !null_arg && (was.is_null() || self.is_live(k, was).is_some());
        self.expect(k, "fmi2FreeFMUstate", s, if ok { &[OK] } else { &[ERROR] }, before);
        if s == OK && !was.is_null() {
            if !p.is_null() {
                self.fail("fmi2FreeFMUstate did not set *FMUstate to NULL");
            }
            let i = self.is_live(k, was).unwrap();
            self.insts[k].states.swap_remove(i);
            self.insts[k].freed.push(was);
        }
    }

    fn serialize(&mut self, k: usize, st: St, before: u64) {
        let p = self.state_ptr(k);
        let live = self.is_live(k, p);
        let null_size = self.rng.chance(5);
        let mut size = 0usize;
        self.note(format!("fmi2SerializedFMUstateSize({p:?}) in {st:?}"));
        let api = &self.lib.b;
        let s = unsafe { api.fmi2SerializedFMUstateSize(self.insts[k].c, p, if null_size { null_mut() } else { &mut size }) };
        let ok = allowed_in_tbl(table::FMU_STATE, st) && live.is_some() && !null_size;
        self.expect(k, "fmi2SerializedFMUstateSize", s, if ok { &[OK] } else { &[ERROR] }, before);
        if s != OK {
            return;
        }
        let before = errors_logged(&self.insts[k].name).0;
        let st = self.insts[k].m.st;
        let short = self.rng.chance(10) && size > 0;
        let give = if short { self.rng.below(size as u64) as usize } else { size + self.rng.below(3) as usize };
        let mut buf = vec![0 as c_char; give.max(1)];
        self.note(format!("fmi2SerializeFMUstate({p:?}, size {give} of {size}) in {st:?}"));
        let s = unsafe { self.lib.b.fmi2SerializeFMUstate(self.insts[k].c, p, buf.as_mut_ptr(), give) };
        self.expect(k, "fmi2SerializeFMUstate", s, if allowed_in_tbl(table::FMU_STATE, st) && !short { &[OK] } else { &[ERROR] }, before);
        if s == OK {
            let bytes: Vec<u8> = buf[..size].iter().map(|&c| c as u8).collect();
            let m = self.insts[k].states[live.unwrap()].1.clone();
            if self.blobs.len() >= 32 {
                self.blobs.swap_remove(self.rng.below(32) as usize);
            }
            self.blobs.push((bytes, Some(m)));
        }
    }

    fn deserialize(&mut self, k: usize, st: St, before: u64) {
        // Bytes: a valid blob (of any instance), or one mangled, or garbage.
        let (bytes, model, what) = if self.blobs.is_empty() || self.rng.chance(15) {
            let n = self.rng.below(64) as usize;
            ((0..n).map(|_| self.rng.next() as u8).collect::<Vec<u8>>(), None, "garbage")
        } else {
            let (b0, m) = self.blobs[self.rng.below(self.blobs.len() as u64) as usize].clone();
            match self.rng.below(8) {
                0 if b0.len() > 1 => (b0[..self.rng.below(b0.len() as u64) as usize].to_vec(), None, "truncated"),
                1 => {
                    let mut b = b0.clone();
                    let i = self.rng.below(b.len() as u64) as usize;
                    b[i] ^= 1 << self.rng.below(8);
                    (b, None, "bit flipped")
                }
                2 => {
                    let mut b = b0.clone();
                    b.extend_from_slice(&[0xde, 0xad]);
                    (b, None, "extended")
                }
                _ => (b0, m, "valid"),
            }
        };
        let null_data = self.rng.chance(3) && !bytes.is_empty();
        let null_arg = self.rng.chance(3);
        let mut p = if self.rng.chance(70) { null_mut() } else { self.state_ptr(k) };
        let was = p;
        self.note(format!("fmi2DeSerializeFMUstate({what}, {} bytes, *state = {p:?}) in {st:?}", bytes.len()));
        let data = if null_data { null() } else { bytes.as_ptr() as *const c_char };
        let s =
            unsafe { self.lib.b.fmi2DeSerializeFMUstate(self.insts[k].c, data, bytes.len(), if null_arg { null_mut() } else { &mut p }) };
        let ok = allowed_in_tbl(table::FMU_STATE, st) && !null_data && !null_arg && model.is_some();
        self.expect(k, "fmi2DeSerializeFMUstate", s, if ok { &[OK] } else { &[ERROR] }, before);
        if s == OK {
            if self.is_live(k, was).is_some() && p != was {
                self.fail("fmi2DeSerializeFMUstate did not overwrite the live state it was given");
            }
            self.adopt(k, p, model.unwrap());
        }
    }

    fn debug_logging(&mut self, k: usize, before: u64) {
        let cats = &self.lib.md.log_categories;
        let n = self.rng.below(3) as usize;
        let names: Vec<CString> = (0..n)
            .map(|_| {
                if self.rng.chance(85) && !cats.is_empty() {
                    CString::new(self.rng.pick(cats).as_str()).unwrap()
                } else {
                    CString::new("noSuchCategory").unwrap()
                }
            })
            .collect();
        let ptrs: Vec<*const c_char> = names.iter().map(|c| c.as_ptr()).collect();
        let on = self.rng.chance(50);
        let null_arr = n > 0 && self.rng.chance(5);
        let st = self.insts[k].m.st;
        self.note(format!("fmi2SetDebugLogging({on}, {names:?}) in {st:?}"));
        let s = unsafe { self.lib.b.fmi2SetDebugLogging(self.insts[k].c, on as i32, n, if null_arr { null() } else { ptrs.as_ptr() }) };
        let known = names.iter().all(|c| cats.iter().any(|k| k.as_str() == c.to_str().unwrap()));
        self.expect(
            k,
            "fmi2SetDebugLogging",
            s,
            if allowed_in_tbl(table::SET_DEBUG_LOGGING, st) && known && !null_arr { &[OK] } else { &[ERROR] },
            before,
        );
    }

    fn status(&mut self, k: usize, st: St, before: u64) {
        let which = self.rng.below(5);
        let kind = if self.rng.chance(75) { [0, 2, 0, 3, 1][which as usize] } else { self.rng.below(6) as i32 };
        let null_v = self.rng.chance(5);
        let c = self.insts[k].c;
        let api = &self.lib.b;
        let mut r = f64::NAN;
        let mut i = -7i32;
        let mut su: b::fmi2Status = 77;
        let mut sp: *const c_char = null();
        let kind = kind as b::fmi2StatusKind;
        self.note(format!("fmi2Get{}Status(kind {kind}) in {st:?}", ["", "Real", "Integer", "Boolean", "String"][which as usize]));
        let s = unsafe {
            match which {
                0 => api.fmi2GetStatus(c, kind, if null_v { null_mut() } else { &mut su }),
                1 => api.fmi2GetRealStatus(c, kind, if null_v { null_mut() } else { &mut r }),
                2 => api.fmi2GetIntegerStatus(c, kind, if null_v { null_mut() } else { &mut i }),
                3 => api.fmi2GetBooleanStatus(c, kind, if null_v { null_mut() } else { &mut i }),
                _ => api.fmi2GetStringStatus(c, kind, if null_v { null_mut() } else { &mut sp }),
            }
        };
        // fmi2StatusKind: 0 DoStepStatus, 1 PendingStatus, 2 LastSuccessfulTime, 3 Terminated.
        // DoStepStatus/PendingStatus only mean something while a step is pending (never here):
        // GetStatus(DoStepStatus) is an error, GetStringStatus(PendingStatus) answers "".
        let defined = matches!((which, kind), (1, 2) | (3, 3) | (4, 1));
        let ok = allowed_in_tbl(table::STATUS, st) && defined && !null_v;
        let name =
            ["fmi2GetStatus", "fmi2GetRealStatus", "fmi2GetIntegerStatus", "fmi2GetBooleanStatus", "fmi2GetStringStatus"][which as usize];
        self.expect(k, name, s, if ok { &[OK] } else { &[ERROR] }, before);
        if s == OK && which == 1 && r.to_bits() != self.insts[k].m.time.to_bits() {
            let t = self.insts[k].m.time;
            self.fail(&format!("fmi2LastSuccessfulTime = {r}, expected {t}"));
        }
        if s == OK && which == 3 && i != 0 {
            self.fail("fmi2Terminated = true, but the FMU never asks to terminate");
        }
    }

    /// A call with a NULL or a foreign component: fmi2Error, nothing changes.
    fn bad_component(&mut self) {
        let c = match self.foreign {
            Some(f) if !self.rng.chance(50) => f,
            _ => null_mut(),
        };
        let api = &self.lib.b;
        let vr = [0u32];
        let mut v = [0.0];
        let mut st = null_mut();
        self.note(format!("call with component {c:?}"));
        let s = unsafe {
            match self.rng.below(6) {
                0 => api.fmi2DoStep(c, 0.0, 1e-4, 1),
                1 => api.fmi2GetReal(c, vr.as_ptr(), 1, v.as_mut_ptr()),
                2 => api.fmi2SetReal(c, vr.as_ptr(), 1, v.as_ptr()),
                3 => api.fmi2Reset(c),
                4 => api.fmi2GetFMUstate(c, &mut st),
                _ => api.fmi2EnterInitializationMode(c),
            }
        };
        self.counts.entry("foreign/NULL component").or_default()[class(s)] += 1;
        if s != ERROR {
            self.fail(&format!("a call with component {c:?} (NULL or another FMU's) returned {s}"));
        }
        if self.rng.chance(10) {
            // fmi2FreeInstance(NULL) is ignored.
            unsafe { self.lib.b.fmi2FreeInstance(null_mut()) };
        }
    }

    fn run(&mut self, calls: u64) {
        while self.call < calls {
            self.call += 1;
            PROGRESS.fetch_add(1, Ordering::Relaxed);
            let r = self.rng.below(1000);
            if self.insts.is_empty() || (r < 8 && self.insts.len() < 3) {
                self.instantiate();
            } else if r < 12 {
                let k = self.rng.below(self.insts.len() as u64) as usize;
                self.free_instance(k);
            } else if r < 20 {
                self.bad_component();
            } else {
                let k = self.rng.below(self.insts.len() as u64) as usize;
                // Keep instances mostly in a useful state: a master sets up and initializes.
                let st = self.insts[k].m.st;
                if st == Error && self.rng.chance(20) {
                    // What a master does after an error: reset (checked like any call).
                    IN_CALL.store(true, Ordering::Relaxed);
                    let before = errors_logged(&self.insts[k].name).0;
                    self.note("fmi2Reset after the error".into());
                    let s = unsafe { self.lib.b.fmi2Reset(self.insts[k].c) };
                    self.expect(k, "fmi2Reset", s, &[OK], before);
                    self.insts[k].m = Model::fresh(self.lib);
                    IN_CALL.store(false, Ordering::Relaxed);
                } else if st == Instantiated && self.rng.chance(30) && !self.insts[k].m.tainted {
                    self.drive_to_step_mode(k);
                } else {
                    IN_CALL.store(true, Ordering::Relaxed);
                    self.call_on(k);
                    IN_CALL.store(false, Ordering::Relaxed);
                }
            }
        }
    }

    /// setupExperiment(0) + enter + exit: the usual way into step mode (checked as well).
    fn drive_to_step_mode(&mut self, k: usize) {
        let api = &self.lib.b;
        let c = self.insts[k].c;
        self.note("setup + enter + exit initialization".into());
        for (name, f) in [
            ("fmi2SetupExperiment", &(|| unsafe { api.fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0) }) as &dyn Fn() -> Status),
            ("fmi2EnterInitializationMode", &|| unsafe { api.fmi2EnterInitializationMode(c) }),
            ("fmi2ExitInitializationMode", &|| unsafe { api.fmi2ExitInitializationMode(c) }),
        ] {
            let before = errors_logged(&self.insts[k].name).0;
            let s = f();
            self.expect(k, name, s, &[OK], before);
        }
        let m = &mut self.insts[k].m;
        m.start = 0.0;
        m.time = 0.0;
        m.stop = None;
        m.st = StepComplete;
    }
}

fn allowed_in_tbl(t: &[St], st: St) -> bool {
    t.contains(&st)
}

fn calls_per_fmu() -> u64 {
    std::env::var("MAGLEV_FUZZ_CALLS").ok().and_then(|s| s.parse().ok()).unwrap_or(100_000)
}

fn base_seed() -> u64 {
    std::env::var("MAGLEV_FUZZ_SEED")
        .ok()
        .and_then(|s| s.strip_prefix("0x").map_or_else(|| s.parse().ok(), |h| u64::from_str_radix(h, 16).ok()))
        .unwrap_or(0x5eed_0007)
}

#[test]
fn random_fmi_call_sequences_follow_the_standard_for_every_fmu() {
    install_logger();
    start_watchdog();
    common::fmus(); // build and package
    let paths = abi::packaged_fmus(&maglev_cli::package::fmu_dir());
    assert!(paths.len() >= 2, "expected the packaged FMUs in {}", maglev_cli::package::fmu_dir().display());
    let libs: Vec<Loaded> = paths.iter().map(|p| abi::load(p).unwrap_or_else(|e| panic!("{e}"))).collect();
    let calls = calls_per_fmu();
    let seed0 = base_seed();
    for (i, lib) in libs.iter().enumerate() {
        // A live instance of another FMU, to pass where a component of this one belongs.
        let other = &libs[(i + 1) % libs.len()];
        let foreign = abi::Slave::new(other, &format!("foreign-of-{}", lib.id()), false).ok();
        let seed = seed0 ^ (i as u64 + 1).wrapping_mul(0x1000_0001);
        CURRENT_SEED.store(seed, Ordering::Relaxed);
        eprintln!("fuzz {}: {calls} calls, seed {seed:#x}", lib.id());
        let t0 = std::time::Instant::now();
        let mut f = Fuzz {
            lib,
            foreign: foreign.as_ref().map(|s| s.c),
            rng: Rng::new(seed),
            seed,
            insts: Vec::new(),
            blobs: Vec::new(),
            history: VecDeque::new(),
            call: 0,
            serial: 0,
            counts: HashMap::new(),
        };
        f.run(calls);
        for inst in std::mem::take(&mut f.insts) {
            unsafe { lib.b.fmi2FreeInstance(inst.c) };
        }
        let mut rows: Vec<_> = f.counts.iter().collect();
        rows.sort_by_key(|(k, _)| *k);
        let total: u64 = rows.iter().map(|(_, c)| c.iter().sum::<u64>()).sum();
        eprintln!("fuzz {}: {total} FMI calls checked in {:.1} s (ok/discard/error/other):", lib.id(), t0.elapsed().as_secs_f64());
        for (k, c) in rows {
            eprintln!("  {k:<30} {:>7} {:>5} {:>7} {:>3}", c[0], c[1], c[2], c[3]);
        }
        // Every kind of call was exercised, and both outcomes of the important ones.
        for name in [
            "fmi2DoStep",
            "fmi2SetReal",
            "fmi2GetReal",
            "fmi2SetFMUstate",
            "fmi2DeSerializeFMUstate",
            "fmi2SetupExperiment",
            "fmi2Terminate",
        ] {
            let c = f.counts.get(name).copied().unwrap_or_default();
            assert!(c[0] > 0 && c[2] > 0, "{}: {name} was not exercised with both fmi2OK and fmi2Error: {c:?}", lib.id());
        }
        let resets = f.counts.get("fmi2Reset").copied().unwrap_or_default();
        assert!(resets[0] > 0 && resets[2] == 0, "{}: fmi2Reset must always succeed: {resets:?}", lib.id());
        assert_eq!(total, f.counts.values().map(|c| c.iter().sum::<u64>()).sum::<u64>());
        assert!(total >= calls, "{}: only {total} calls made", lib.id());
        drop(foreign);
    }
}
