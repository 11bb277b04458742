//! What may be set when: the standard's table of when a variable can be set
//! ([`settable`]), the one-mask-two-compares rule fmi2SetReal checks on the step path
//! ([`RealSetRule`]), ranges, and the messages of a refused value.

use super::{State, R};
use crate::calls::Call;
use crate::{Causality, Initial, VarInfo, VarType, Variability};

/// Everything fmi2SetReal checks of one variable, as one mask and two compares: the states in
/// which it may be set ([`super::Instance::check_settable`] within the states of fmi2SetReal's row of
/// the table, one bit per [`State`]) and its range, `min`/`max` or `∓f64::MAX` without, so that NaN and ±inf fail the
/// same compares. Non-Real value references allow no state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct RealSetRule {
    pub(crate) states: u16,
    pub(crate) lo: f64,
    pub(crate) hi: f64,
}

#[cold]
#[inline(never)]
pub(super) fn bad_vr(call: &str, vr: u32, ty: VarType, info: Option<&VarInfo>, n: usize) -> String {
    match info {
        Some(i) => format!("{call}: value reference {vr} is '{}', a {:?}, not a {:?}", i.name, i.ty, ty),
        None => format!("{call}: unknown value reference {vr} (this FMU has {n} variables)"),
    }
}

#[cold]
#[inline(never)]
pub(super) fn not_settable(info: &VarInfo, call: &str, state: State) -> String {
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
pub fn settable(info: &VarInfo, state: State) -> bool {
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
pub(crate) fn real_set_rule(info: &VarInfo) -> RealSetRule {
    let states = if info.ty == VarType::Real {
        State::ALL.iter().filter(|&&s| s.allows(Call::SetReal) && settable(info, s)).fold(0, |m, s| m | s.bit())
    } else {
        0
    };
    RealSetRule { states, lo: info.min.unwrap_or(f64::MIN).max(f64::MIN), hi: info.max.unwrap_or(f64::MAX).min(f64::MAX) }
}

#[inline]
pub(crate) fn check_range(info: &VarInfo, v: f64, call: &str) -> R {
    if info.min.is_some_and(|lo| v < lo) || info.max.is_some_and(|hi| v > hi) {
        return Err(out_of_range(info, v, call));
    }
    Ok(())
}

#[cold]
#[inline(never)]
fn out_of_range(info: &VarInfo, v: f64, call: &str) -> String {
    format!(
        "{call}: value {v} for '{}' is outside [{}, {}]",
        info.name,
        info.min.map_or("-inf".into(), |x| x.to_string()),
        info.max.map_or("inf".into(), |x| x.to_string())
    )
}
