//! Which FMI 2.0 Co-Simulation function may be called in which state: the table of the
//! standard's section 4.2.4, one bit mask per function, checked once when the call enters
//! (as `MASK_fmi2*` in the Reference FMUs and the FMU SDK). No other list of states exists.

use serde::{Deserialize, Serialize};

/// States of the Co-Simulation state machine (FMI 2.0 section 4.2.4) that an instance can be
/// in. `stepInProgress` and `stepCanceled` are never entered (fmi2DoStep is synchronous) but
/// keep their columns so that the table reads like the standard's.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum State {
    Instantiated,
    InitializationMode,
    StepComplete,
    StepInProgress,
    StepFailed,
    StepCanceled,
    Terminated,
    Error,
    Fatal,
}

impl State {
    pub const ALL: [State; 9] = [
        State::Instantiated,
        State::InitializationMode,
        State::StepComplete,
        State::StepInProgress,
        State::StepFailed,
        State::StepCanceled,
        State::Terminated,
        State::Error,
        State::Fatal,
    ];

    pub fn name(self) -> &'static str {
        match self {
            State::Instantiated => "instantiated",
            State::InitializationMode => "initializationMode",
            State::StepComplete => "stepComplete",
            State::StepInProgress => "stepInProgress",
            State::StepFailed => "stepFailed",
            State::StepCanceled => "stepCanceled",
            State::Terminated => "terminated",
            State::Error => "error",
            State::Fatal => "fatal",
        }
    }

    /// This state's bit in a [`Call`]'s mask.
    #[inline(always)]
    pub const fn bit(self) -> u16 {
        1 << self as u16
    }

    #[inline(always)]
    pub fn allows(self, call: Call) -> bool {
        call.mask() & self.bit() != 0
    }
}

const INST: u16 = State::Instantiated.bit();
const INIT: u16 = State::InitializationMode.bit();
const DONE: u16 = State::StepComplete.bit();
const BUSY: u16 = State::StepInProgress.bit();
const FAIL: u16 = State::StepFailed.bit();
const CANC: u16 = State::StepCanceled.bit();
const TERM: u16 = State::Terminated.bit();
const ERR: u16 = State::Error.bit();

/// Every state but `fatal` (after fmi2Fatal nothing may be called, section 2.1.3).
const LIVE: u16 = INST | INIT | DONE | BUSY | FAIL | CANC | TERM | ERR;
/// fmi2FreeInstance, fmi2Reset, the FMU-state functions: every live state but stepInProgress.
const ANY_BUT_BUSY: u16 = LIVE & !BUSY;

/// The table: one row per function that takes an instance (fmi2GetTypesPlatform,
/// fmi2GetVersion and fmi2Instantiate take none). Columns, as in the standard: instantiated,
/// initializationMode, stepComplete, stepInProgress, stepFailed, stepCanceled, terminated,
/// error. Footnotes of the fmi2Get/Set rows (which variables, in which state) are
/// [`crate::instance`]'s `settable`.
macro_rules! calls {
    ($($call:ident $name:literal $mask:expr;)*) => {
        /// An FMI 2.0 function that takes an `fmi2Component`.
        #[derive(Debug, Clone, Copy, PartialEq, Eq)]
        pub enum Call { $($call),* }

        impl Call {
            pub const ALL: &'static [Call] = &[$(Call::$call),*];

            /// The C name, for messages and the call trace.
            pub const fn name(self) -> &'static str {
                match self { $(Call::$call => $name),* }
            }

            /// The states in which the standard allows the call, one bit per [`State`].
            #[inline(always)]
            pub const fn mask(self) -> u16 {
                match self { $(Call::$call => $mask),* }
            }
        }
    };
}

calls! {
    SetDebugLogging            "fmi2SetDebugLogging"            LIVE;
    FreeInstance               "fmi2FreeInstance"               ANY_BUT_BUSY;
    SetupExperiment            "fmi2SetupExperiment"            INST;
    EnterInitializationMode    "fmi2EnterInitializationMode"    INST;
    ExitInitializationMode     "fmi2ExitInitializationMode"     INIT;
    Terminate                  "fmi2Terminate"                  DONE | FAIL;
    Reset                      "fmi2Reset"                      ANY_BUT_BUSY;
    GetReal                    "fmi2GetReal"                    INIT | DONE | FAIL | CANC | TERM | ERR;
    GetInteger                 "fmi2GetInteger"                 INIT | DONE | FAIL | CANC | TERM | ERR;
    GetBoolean                 "fmi2GetBoolean"                 INIT | DONE | FAIL | CANC | TERM | ERR;
    GetString                  "fmi2GetString"                  INIT | DONE | FAIL | CANC | TERM | ERR;
    SetReal                    "fmi2SetReal"                    INST | INIT | DONE;
    SetInteger                 "fmi2SetInteger"                 INST | INIT | DONE;
    SetBoolean                 "fmi2SetBoolean"                 INST | INIT | DONE;
    SetString                  "fmi2SetString"                  INST | INIT | DONE;
    GetFMUstate                "fmi2GetFMUstate"                ANY_BUT_BUSY;
    SetFMUstate                "fmi2SetFMUstate"                ANY_BUT_BUSY;
    FreeFMUstate               "fmi2FreeFMUstate"               ANY_BUT_BUSY;
    SerializedFMUstateSize     "fmi2SerializedFMUstateSize"     ANY_BUT_BUSY;
    SerializeFMUstate          "fmi2SerializeFMUstate"          ANY_BUT_BUSY;
    DeSerializeFMUstate        "fmi2DeSerializeFMUstate"        ANY_BUT_BUSY;
    GetDirectionalDerivative   "fmi2GetDirectionalDerivative"   INIT | DONE | FAIL | CANC | TERM | ERR;
    SetRealInputDerivatives    "fmi2SetRealInputDerivatives"    INST | INIT | DONE;
    GetRealOutputDerivatives   "fmi2GetRealOutputDerivatives"   DONE | FAIL | CANC | TERM | ERR;
    DoStep                     "fmi2DoStep"                     DONE;
    CancelStep                 "fmi2CancelStep"                 BUSY;
    GetStatus                  "fmi2GetStatus"                  DONE | BUSY | FAIL | TERM;
    GetRealStatus              "fmi2GetRealStatus"              DONE | BUSY | FAIL | TERM;
    GetIntegerStatus           "fmi2GetIntegerStatus"           DONE | BUSY | FAIL | TERM;
    GetBooleanStatus           "fmi2GetBooleanStatus"           DONE | BUSY | FAIL | TERM;
    GetStringStatus            "fmi2GetStringStatus"            DONE | BUSY | FAIL | TERM;
}

impl Call {
    /// `Err(message)` unless the standard allows this call in `state`.
    #[inline(always)]
    pub fn check(self, state: State) -> Result<(), String> {
        if state.allows(self) {
            Ok(())
        } else {
            Err(self.not_allowed(state))
        }
    }

    #[cold]
    #[inline(never)]
    fn not_allowed(self, state: State) -> String {
        let allowed: Vec<&str> = State::ALL.iter().filter(|s| s.allows(self)).map(|s| s.name()).collect();
        format!("{} is not allowed in state '{}' (allowed in: {})", self.name(), state.name(), allowed.join(", "))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Rows of the standard's table written out as text (x = allowed), column by column in
    /// the order instantiated, initializationMode, stepComplete, stepInProgress, stepFailed,
    /// stepCanceled, terminated, error, fatal, and compared with the masks.
    #[test]
    fn masks_are_the_rows_of_the_standards_table() {
        let rows: &[(&str, &str)] = &[
            ("fmi2SetDebugLogging", "xxxxxxxx."),
            ("fmi2FreeInstance", "xxx.xxxx."),
            ("fmi2SetupExperiment", "x........"),
            ("fmi2EnterInitializationMode", "x........"),
            ("fmi2ExitInitializationMode", ".x......."),
            ("fmi2Terminate", "..x.x...."),
            ("fmi2Reset", "xxx.xxxx."),
            ("fmi2GetReal", ".xx.xxxx."),
            ("fmi2SetReal", "xxx......"),
            ("fmi2GetFMUstate", "xxx.xxxx."),
            ("fmi2DeSerializeFMUstate", "xxx.xxxx."),
            ("fmi2GetDirectionalDerivative", ".xx.xxxx."),
            ("fmi2SetRealInputDerivatives", "xxx......"),
            ("fmi2GetRealOutputDerivatives", "..x.xxxx."),
            ("fmi2DoStep", "..x......"),
            ("fmi2CancelStep", "...x....."),
            ("fmi2GetStatus", "..xxx.x.."),
            ("fmi2GetRealStatus", "..xxx.x.."),
            ("fmi2GetStringStatus", "..xxx.x.."),
        ];
        for (name, row) in rows {
            let call = Call::ALL.iter().find(|c| c.name() == *name).unwrap_or_else(|| panic!("{name}"));
            let got: String = State::ALL.iter().map(|s| if s.allows(*call) { 'x' } else { '.' }).collect();
            assert_eq!(&got, row, "{name}");
        }
        // Rows that the standard gives identically to another.
        for (a, b) in [
            (Call::GetInteger, Call::GetReal),
            (Call::GetBoolean, Call::GetReal),
            (Call::GetString, Call::GetReal),
            (Call::SetInteger, Call::SetReal),
            (Call::SetBoolean, Call::SetReal),
            (Call::SetString, Call::SetReal),
            (Call::SetFMUstate, Call::GetFMUstate),
            (Call::FreeFMUstate, Call::GetFMUstate),
            (Call::SerializedFMUstateSize, Call::GetFMUstate),
            (Call::SerializeFMUstate, Call::GetFMUstate),
            (Call::GetIntegerStatus, Call::GetStatus),
            (Call::GetBooleanStatus, Call::GetStatus),
        ] {
            assert_eq!(a.mask(), b.mask(), "{} and {}", a.name(), b.name());
        }
        // Nothing is allowed in the fatal state.
        assert!(Call::ALL.iter().all(|c| !State::Fatal.allows(*c)));
    }

    #[test]
    fn a_refused_call_names_the_state_and_where_it_is_allowed() {
        let e = Call::GetRealStatus.check(State::Error).unwrap_err();
        assert_eq!(
            e,
            "fmi2GetRealStatus is not allowed in state 'error' (allowed in: stepComplete, stepInProgress, stepFailed, terminated)"
        );
        assert!(Call::DoStep.check(State::StepComplete).is_ok());
    }
}
