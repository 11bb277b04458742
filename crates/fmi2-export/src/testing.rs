//! Checks a model crate runs on its own models (each one is a test of this crate's
//! machinery on that model's interface table): `fmi2_export::testing::check_all::<V>()` in a
//! unit test of the crate that owns the generated variable struct `V`.

use crate::calls::{Call, State};
use crate::instance::{check_range, real_set_rule, settable};
use crate::{VarType, Variables};

/// Every check of this module on one interface; returns the number of cases checked.
pub fn check_all<V: Variables + std::fmt::Debug>() -> usize {
    real_set_rule_agrees_with_the_full_checks::<V>() + accessors_reach_the_named_field::<V>()
}

/// fmi2SetReal's one-mask-two-compares rule accepts exactly what the checks one by one
/// accept (the table's state row, settable, finite, min/max), for every variable of `V`, in
/// every state, at values inside, at and beyond the bounds, and non-finite.
pub fn real_set_rule_agrees_with_the_full_checks<V: Variables>() -> usize {
    let mut checked = 0;
    for info in V::INFO {
        let rule = real_set_rule(info);
        let mut values = vec![0.0, 1.0, -1.0, 1e300, -1e300, f64::MAX, f64::MIN, 5e-324, f64::NAN, f64::INFINITY, f64::NEG_INFINITY];
        for b in [info.min, info.max].into_iter().flatten() {
            values.extend([b, b.next_up(), b.next_down()]);
        }
        for state in State::ALL {
            for &v in &values {
                let full = info.ty == VarType::Real
                    && Call::SetReal.check(state).is_ok()
                    && settable(info, state)
                    && v.is_finite()
                    && check_range(info, v, "test").is_ok();
                let fast = rule.states & state.bit() != 0 && v >= rule.lo && v <= rule.hi;
                assert_eq!(fast, full, "{}: '{}' in state {} at {v}", V::MODEL_IDENTIFIER, info.name, state.name());
                checked += 1;
            }
        }
    }
    checked
}

/// The Real accessors (a table of field offsets) reach the field of the variable's own name
/// and no other: set each Real to a marker, read it back, and find it under that name in the
/// struct's Debug text while every other Real keeps its value. Value references past the
/// table are refused.
pub fn accessors_reach_the_named_field<V: Variables + std::fmt::Debug>() -> usize {
    let base = V::default();
    let mut n = 0;
    for (vr, info) in V::INFO.iter().enumerate() {
        let vr = vr as u32;
        let mut v = base.clone();
        if info.ty != VarType::Real {
            assert!(!v.set_real(vr, 1.0) && v.get_real(vr).is_none(), "'{}' is not a Real", info.name);
            continue;
        }
        let marker = 12345.678 + vr as f64;
        assert!(v.set_real(vr, marker));
        assert_eq!(v.get_real(vr), Some(marker), "'{}'", info.name);
        let text = format!("{v:?}");
        assert!(
            text.contains(&format!(" {}: {marker:?},", info.name)) || text.contains(&format!(" {}: {marker:?} }}", info.name)),
            "'{}' not set by name",
            info.name
        );
        for (other, oi) in V::INFO.iter().enumerate() {
            if oi.ty == VarType::Real && other as u32 != vr {
                assert_eq!(
                    v.get_real(other as u32).map(f64::to_bits),
                    base.get_real(other as u32).map(f64::to_bits),
                    "setting '{}' changed '{}'",
                    info.name,
                    oi.name
                );
            }
        }
        n += 1;
    }
    let mut v = V::default();
    let past = V::INFO.len() as u32;
    assert!(v.get_real(past).is_none() && v.get_real(u32::MAX).is_none() && !v.set_real(past, 1.0) && !v.set_real(u32::MAX, 1.0));
    n
}
