//! The table checked against the FMI 2.0 rules (section 2.2.7, the table of causality,
//! variability and initial combinations); every message names the variable at fault.

use crate::{Causality as C, Initial as I, Interface, InterfaceError, VarType, Variability as V, Variable};
use std::collections::HashSet;

type R = Result<(), InterfaceError>;

impl Interface {
    /// Check the table against the FMI 2.0 rules; the message names the variable at fault.
    pub fn validate(&self) -> R {
        if !is_identifier(&self.model.model_identifier) {
            return Err(InterfaceError::ModelIdentifier(self.model.model_identifier.clone()));
        }
        let mut names = HashSet::new();
        let unit_names: HashSet<&str> = self.units.iter().map(|u| u.name.as_str()).collect();
        for v in &self.variables {
            if !is_identifier(&v.name) {
                return fail(v, "name must be a Rust/C identifier (letters, digits, '_')");
            }
            if !names.insert(v.name.as_str()) {
                return fail(v, "declared twice");
            }
            check_variable(v, &unit_names)?;
        }
        for v in &self.variables {
            self.check_dependencies(v)?;
        }
        if !self.variables.iter().any(|v| v.causality == C::Output) {
            return Err(InterfaceError::NoOutput);
        }
        Ok(())
    }

    /// `depends_on`: each an input of the table, each once.
    fn check_dependencies(&self, v: &Variable) -> R {
        for (k, d) in v.depends_on.iter().enumerate() {
            if v.depends_on[..k].contains(d) {
                return fail(v, &format!("depends_on lists '{d}' twice"));
            }
            match self.variables.iter().find(|w| &w.name == d) {
                Some(w) if w.causality == C::Input => {}
                _ => return fail(v, &format!("depends_on '{d}' is not an input")),
            }
        }
        Ok(())
    }
}

fn fail(v: &Variable, m: &str) -> R {
    Err(InterfaceError::rule(&v.name, m))
}

/// Every rule on one variable by itself, in the order the messages take precedence.
fn check_variable(v: &Variable, unit_names: &HashSet<&str>) -> R {
    check_combination(v)?;
    check_initial(v)?;
    check_start_present(v)?;
    check_unit(v, unit_names)?;
    check_bounds(v)?;
    if !v.depends_on.is_empty() && v.causality != C::Output {
        return fail(v, "depends_on is only for outputs");
    }
    Ok(())
}

/// FMI 2.0 table of causality x variability combinations.
fn check_combination(v: &Variable) -> R {
    let var = v.variability();
    let c = v.causality;
    let allowed = match (var, c) {
        (V::Constant, C::Output | C::Local) => true,
        (V::Constant, _) => false,
        (V::Fixed | V::Tunable, C::Parameter | C::CalculatedParameter | C::Local) => true,
        (V::Fixed | V::Tunable, _) => false,
        (V::Discrete, C::Input | C::Output | C::Local) => true,
        (V::Discrete, _) => false,
        (V::Continuous, C::Input | C::Output | C::Local) => v.ty == VarType::Real,
        (V::Continuous, C::Independent) => v.ty == VarType::Real,
        (V::Continuous, _) => false,
    };
    if !allowed {
        return fail(
            v,
            &format!(
                "causality '{}' with variability '{}' is not allowed for a {} (FMI 2.0 2.2.7)",
                c.as_str(),
                var.as_str(),
                v.ty.as_str()
            ),
        );
    }
    if var == V::Continuous && v.ty != VarType::Real {
        return fail(v, "only Real variables can be continuous");
    }
    Ok(())
}

/// initial: which values are allowed for this combination.
fn check_initial(v: &Variable) -> R {
    let Some(init) = v.initial else { return Ok(()) };
    let (c, var) = (v.causality, v.variability());
    let ok = match (c, var) {
        (C::Input | C::Independent, _) => false,
        (_, V::Constant) => init == I::Exact,
        (C::Parameter, _) => init == I::Exact,
        (C::CalculatedParameter, _) => matches!(init, I::Approx | I::Calculated),
        (C::Local, V::Fixed | V::Tunable) => matches!(init, I::Approx | I::Calculated),
        (C::Output | C::Local, _) => true,
    };
    if !ok {
        return fail(
            v,
            &format!("initial '{}' is not allowed with causality '{}' and variability '{}'", init.as_str(), c.as_str(), var.as_str()),
        );
    }
    Ok(())
}

/// A start value where the XML carries one (of the variable's type), none elsewhere.
fn check_start_present(v: &Variable) -> R {
    if v.has_start() {
        v.start_string()?;
    } else if v.start.is_some() {
        return fail(v, "a start value is not allowed here (initial = calculated or causality = independent)");
    }
    Ok(())
}

fn check_unit(v: &Variable, unit_names: &HashSet<&str>) -> R {
    if let Some(u) = &v.unit {
        if v.ty != VarType::Real {
            return fail(v, "only Real variables carry a unit");
        }
        if !unit_names.contains(u.as_str()) {
            return fail(v, &format!("unit '{u}' is not declared in [[units]]"));
        }
    }
    Ok(())
}

/// min/max (Real and Integer only, min <= max) and a finite start value within them.
fn check_bounds(v: &Variable) -> R {
    if (v.min.is_some() || v.max.is_some()) && !matches!(v.ty, VarType::Real | VarType::Integer) {
        return fail(v, "min/max only for Real and Integer");
    }
    if let (Some(lo), Some(hi)) = (v.min, v.max) {
        if lo > hi {
            return fail(v, "min > max");
        }
    }
    if let (Some(start), true) = (&v.start, v.has_start()) {
        let x = match start {
            toml::Value::Float(f) => Some(*f),
            toml::Value::Integer(i) => Some(*i as f64),
            _ => None,
        };
        if let Some(x) = x {
            if !x.is_finite() {
                return fail(v, "start must be finite");
            }
            if v.min.is_some_and(|lo| x < lo) || v.max.is_some_and(|hi| x > hi) {
                return fail(v, "start value outside [min, max]");
            }
        }
    }
    Ok(())
}

fn is_identifier(s: &str) -> bool {
    let mut c = s.chars();
    matches!(c.next(), Some(ch) if ch.is_ascii_alphabetic() || ch == '_') && c.all(|ch| ch.is_ascii_alphanumeric() || ch == '_')
}
