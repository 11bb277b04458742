//! One source of truth for an FMI 2.0 Co-Simulation interface.
//!
//! An interface is a TOML table (`modelDescription/<Model>.toml`) listing the variables once.
//! From it this crate derives, without any other input:
//! - the value references (position in the table),
//! - a GUID that changes whenever the interface (names, types, causalities, variabilities,
//!   value references) changes,
//! - Rust source with value-reference constants, a typed variable struct with the start values
//!   and accessors by value reference ([`Interface::rust_code`]),
//! - the `modelDescription.xml` written with quick-xml ([`Interface::model_description_xml`]),
//! - an HTML page documenting the variables ([`Interface::documentation_html`]).
//!
//! Illegal causality/variability/initial combinations (FMI 2.0 section 2.2.7, table of
//! combinations) are rejected by [`Interface::validate`] with a message naming the variable.

use quick_xml::events::{BytesDecl, BytesEnd, BytesStart, Event};
use quick_xml::Writer;
use serde::Deserialize;
use std::collections::BTreeMap;
use std::fmt::Write as _;
pub use toml;

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Interface {
    pub model: ModelInfo,
    #[serde(default)]
    pub default_experiment: Option<DefaultExperiment>,
    #[serde(default)]
    pub capabilities: Capabilities,
    #[serde(default)]
    pub log_categories: Vec<LogCategory>,
    #[serde(default)]
    pub units: Vec<Unit>,
    pub variables: Vec<Variable>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelInfo {
    pub name: String,
    pub model_identifier: String,
    pub description: String,
    #[serde(default = "default_version")]
    pub version: String,
    #[serde(default)]
    pub author: String,
}

fn default_version() -> String {
    "0.1.0".into()
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DefaultExperiment {
    pub start_time: f64,
    pub stop_time: f64,
    pub step_size: f64,
    #[serde(default)]
    pub tolerance: Option<f64>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Capabilities {
    #[serde(default = "yes")]
    pub can_handle_variable_communication_step_size: bool,
    #[serde(default = "yes")]
    pub can_get_and_set_fmu_state: bool,
    #[serde(default = "yes")]
    pub can_serialize_fmu_state: bool,
    #[serde(default)]
    pub provides_directional_derivative: bool,
    #[serde(default = "yes")]
    pub can_be_instantiated_only_once_per_process_is_false: bool,
}

fn yes() -> bool {
    true
}

impl Default for Capabilities {
    fn default() -> Self {
        Capabilities {
            can_handle_variable_communication_step_size: true,
            can_get_and_set_fmu_state: true,
            can_serialize_fmu_state: true,
            provides_directional_derivative: false,
            can_be_instantiated_only_once_per_process_is_false: true,
        }
    }
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LogCategory {
    pub name: String,
    pub description: String,
}

/// A unit and its exponents of the SI base units (FMI 2.0 `BaseUnit`).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Unit {
    pub name: String,
    #[serde(default)]
    pub kg: i32,
    #[serde(default)]
    pub m: i32,
    #[serde(default)]
    pub s: i32,
    #[serde(default, rename = "A")]
    pub a: i32,
    #[serde(default, rename = "K")]
    pub k: i32,
    #[serde(default)]
    pub mol: i32,
    #[serde(default)]
    pub cd: i32,
    #[serde(default)]
    pub rad: i32,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
pub enum VarType {
    Real,
    Integer,
    Boolean,
    String,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "camelCase")]
pub enum Causality {
    Parameter,
    CalculatedParameter,
    Input,
    Output,
    Local,
    Independent,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "camelCase")]
pub enum Variability {
    Constant,
    Fixed,
    Tunable,
    Discrete,
    Continuous,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "camelCase")]
pub enum Initial {
    Exact,
    Approx,
    Calculated,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Variable {
    pub name: String,
    #[serde(rename = "type")]
    pub ty: VarType,
    pub causality: Causality,
    pub variability: Option<Variability>,
    pub initial: Option<Initial>,
    pub start: Option<toml::Value>,
    pub unit: Option<String>,
    pub min: Option<f64>,
    pub max: Option<f64>,
    pub description: String,
    /// Outputs only: the inputs this output depends on directly (feedthrough within a
    /// communication point). Empty: depends on the FMU's internal state only.
    #[serde(default)]
    pub depends_on: Vec<String>,
}

impl Causality {
    pub fn as_str(self) -> &'static str {
        match self {
            Causality::Parameter => "parameter",
            Causality::CalculatedParameter => "calculatedParameter",
            Causality::Input => "input",
            Causality::Output => "output",
            Causality::Local => "local",
            Causality::Independent => "independent",
        }
    }
    fn rust(self) -> &'static str {
        match self {
            Causality::Parameter => "Parameter",
            Causality::CalculatedParameter => "CalculatedParameter",
            Causality::Input => "Input",
            Causality::Output => "Output",
            Causality::Local => "Local",
            Causality::Independent => "Independent",
        }
    }
}

impl Variability {
    pub fn as_str(self) -> &'static str {
        match self {
            Variability::Constant => "constant",
            Variability::Fixed => "fixed",
            Variability::Tunable => "tunable",
            Variability::Discrete => "discrete",
            Variability::Continuous => "continuous",
        }
    }
    fn rust(self) -> &'static str {
        match self {
            Variability::Constant => "Constant",
            Variability::Fixed => "Fixed",
            Variability::Tunable => "Tunable",
            Variability::Discrete => "Discrete",
            Variability::Continuous => "Continuous",
        }
    }
}

impl Initial {
    pub fn as_str(self) -> &'static str {
        match self {
            Initial::Exact => "exact",
            Initial::Approx => "approx",
            Initial::Calculated => "calculated",
        }
    }
    fn rust(self) -> &'static str {
        match self {
            Initial::Exact => "Exact",
            Initial::Approx => "Approx",
            Initial::Calculated => "Calculated",
        }
    }
}

impl VarType {
    pub fn as_str(self) -> &'static str {
        match self {
            VarType::Real => "Real",
            VarType::Integer => "Integer",
            VarType::Boolean => "Boolean",
            VarType::String => "String",
        }
    }
    fn rust_ty(self) -> &'static str {
        match self {
            VarType::Real => "f64",
            VarType::Integer => "i32",
            VarType::Boolean => "bool",
            VarType::String => "String",
        }
    }
}

impl Variable {
    /// Variability after applying the FMI 2.0 default (continuous for Real, discrete otherwise).
    pub fn variability(&self) -> Variability {
        self.variability.unwrap_or(match (self.causality, self.ty) {
            (Causality::Parameter | Causality::CalculatedParameter, _) => Variability::Fixed,
            (_, VarType::Real) => Variability::Continuous,
            _ => Variability::Discrete,
        })
    }

    /// `initial` after applying the FMI 2.0 defaults; `None` where the attribute is not allowed.
    pub fn initial(&self) -> Option<Initial> {
        if let Some(i) = self.initial {
            return Some(i);
        }
        use Causality as C;
        use Variability as V;
        match (self.causality, self.variability()) {
            (C::Input, _) | (C::Independent, _) => None,
            (_, V::Constant) => Some(Initial::Exact),
            (C::Parameter, _) => Some(Initial::Exact),
            (C::CalculatedParameter, _) => Some(Initial::Calculated),
            (C::Output, _) | (C::Local, _) => Some(Initial::Calculated),
        }
    }

    /// True when the XML carries a start value for this variable.
    pub fn has_start(&self) -> bool {
        self.causality == Causality::Input || matches!(self.initial(), Some(Initial::Exact | Initial::Approx))
    }

    fn start_string(&self) -> Result<String, String> {
        let v = self.start.as_ref().ok_or_else(|| format!("variable '{}' needs a start value", self.name))?;
        format_start(self.ty, v).map_err(|e| format!("variable '{}': {e}", self.name))
    }
}

/// Render a start value as the XML attribute text of its type.
pub fn format_start(ty: VarType, v: &toml::Value) -> Result<String, String> {
    Ok(match (ty, v) {
        (VarType::Real, toml::Value::Float(f)) => format_real(*f),
        (VarType::Real, toml::Value::Integer(i)) => format_real(*i as f64),
        (VarType::Integer, toml::Value::Integer(i)) => {
            i32::try_from(*i).map_err(|_| format!("integer start {i} does not fit in 32 bits"))?.to_string()
        }
        (VarType::Boolean, toml::Value::Boolean(b)) => b.to_string(),
        (VarType::String, toml::Value::String(s)) => s.clone(),
        (t, v) => return Err(format!("start value {v} does not match type {}", t.as_str())),
    })
}

/// Shortest text that parses back to the same f64 (Rust's `{:?}` is round-trip exact).
pub fn format_real(f: f64) -> String {
    let s = format!("{f:?}");
    s
}

fn rust_real_literal(f: f64) -> String {
    if f.is_finite() {
        let s = format!("{f:?}");
        if s.contains('.') || s.contains('e') || s.contains("inf") || s.contains("NaN") {
            s
        } else {
            format!("{s}.0")
        }
    } else {
        panic!("non-finite start value")
    }
}

impl Interface {
    pub fn from_toml(text: &str) -> Result<Interface, String> {
        let mut i: Interface = toml::from_str(text).map_err(|e| format!("interface table: {e}"))?;
        i.add_standard_log_categories();
        i.validate()?;
        Ok(i)
    }

    /// The categories every FMU of the generic layer logs to (FMI 2.0 section 2.2.4 names the
    /// `logStatus*` ones): the status categories first, the model's own next, the call trace
    /// last. A table declares only its own; one it declares itself keeps its description.
    fn add_standard_log_categories(&mut self) {
        let std = |name: &str, description: &str| LogCategory { name: name.into(), description: description.into() };
        let mut all = vec![
            std("logStatusError", "Errors: bad input, bad call sequence, bad parameters"),
            std("logStatusWarning", "Warnings"),
            std("logStatusDiscard", "Discarded steps"),
        ];
        let mut trace = std("logFmi2Call", "Every fmi2 function call");
        for c in self.log_categories.drain(..) {
            if c.name == trace.name {
                trace = c;
            } else if let Some(d) = all.iter_mut().find(|d| d.name == c.name) {
                *d = c;
            } else {
                all.push(c);
            }
        }
        all.push(trace);
        self.log_categories = all;
    }

    /// Check the table against the FMI 2.0 rules; the message names the variable at fault.
    pub fn validate(&self) -> Result<(), String> {
        use Causality as C;
        use Initial as I;
        use Variability as V;
        if !is_identifier(&self.model.model_identifier) {
            return Err(format!("modelIdentifier '{}' is not a C identifier", self.model.model_identifier));
        }
        let mut names = std::collections::HashSet::new();
        let unit_names: std::collections::HashSet<&str> = self.units.iter().map(|u| u.name.as_str()).collect();
        for v in &self.variables {
            let err = |m: &str| Err(format!("variable '{}': {m}", v.name));
            if !is_identifier(&v.name) {
                return err("name must be a Rust/C identifier (letters, digits, '_')");
            }
            if !names.insert(v.name.as_str()) {
                return err("declared twice");
            }
            let var = v.variability();
            let c = v.causality;
            // FMI 2.0 table of causality x variability combinations.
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
                return err(&format!(
                    "causality '{}' with variability '{}' is not allowed for a {} (FMI 2.0 2.2.7)",
                    c.as_str(),
                    var.as_str(),
                    v.ty.as_str()
                ));
            }
            if var == V::Continuous && v.ty != VarType::Real {
                return err("only Real variables can be continuous");
            }
            // initial: which values are allowed for this combination.
            if let Some(init) = v.initial {
                let ok = match (c, var) {
                    (C::Input | C::Independent, _) => false,
                    (_, V::Constant) => init == I::Exact,
                    (C::Parameter, _) => init == I::Exact,
                    (C::CalculatedParameter, _) => matches!(init, I::Approx | I::Calculated),
                    (C::Local, V::Fixed | V::Tunable) => matches!(init, I::Approx | I::Calculated),
                    (C::Output | C::Local, _) => true,
                };
                if !ok {
                    return err(&format!(
                        "initial '{}' is not allowed with causality '{}' and variability '{}'",
                        init.as_str(),
                        c.as_str(),
                        var.as_str()
                    ));
                }
            }
            if v.has_start() {
                v.start_string()?;
            } else if v.start.is_some() {
                return err("a start value is not allowed here (initial = calculated or causality = independent)");
            }
            if let Some(u) = &v.unit {
                if v.ty != VarType::Real {
                    return err("only Real variables carry a unit");
                }
                if !unit_names.contains(u.as_str()) {
                    return err(&format!("unit '{u}' is not declared in [[units]]"));
                }
            }
            if (v.min.is_some() || v.max.is_some()) && !matches!(v.ty, VarType::Real | VarType::Integer) {
                return err("min/max only for Real and Integer");
            }
            if let (Some(lo), Some(hi)) = (v.min, v.max) {
                if lo > hi {
                    return err("min > max");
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
                        return err("start must be finite");
                    }
                    if v.min.is_some_and(|lo| x < lo) || v.max.is_some_and(|hi| x > hi) {
                        return err("start value outside [min, max]");
                    }
                }
            }
            if !v.depends_on.is_empty() && c != C::Output {
                return err("depends_on is only for outputs");
            }
        }
        for v in &self.variables {
            for (k, d) in v.depends_on.iter().enumerate() {
                if v.depends_on[..k].contains(d) {
                    return Err(format!("variable '{}': depends_on lists '{d}' twice", v.name));
                }
                match self.variables.iter().find(|w| &w.name == d) {
                    Some(w) if w.causality == C::Input => {}
                    _ => return Err(format!("variable '{}': depends_on '{d}' is not an input", v.name)),
                }
            }
        }
        if !self.variables.iter().any(|v| v.causality == C::Output) {
            return Err("an FMU needs at least one output".into());
        }
        Ok(())
    }

    /// Value reference of each variable: its position in the table.
    pub fn value_reference(&self, name: &str) -> Option<u32> {
        self.variables.iter().position(|v| v.name == name).map(|p| p as u32)
    }

    /// GUID derived from the interface: model identifier and, for every variable, its name,
    /// type, causality, variability and value reference. Start values, units and descriptions
    /// do not enter, so re-packaging with other start values keeps the binary's GUID valid.
    pub fn guid(&self) -> String {
        let mut text = String::new();
        let _ = write!(text, "fmi2|{}|{}", self.model.model_identifier, self.model.version);
        for (vr, v) in self.variables.iter().enumerate() {
            let _ = write!(text, "|{vr}:{}:{}:{}:{}", v.name, v.ty.as_str(), v.causality.as_str(), v.variability().as_str());
        }
        let a = fnv1a64(text.as_bytes(), 0xcbf29ce484222325);
        let b = fnv1a64(text.as_bytes(), 0x84222325cbf29ce4 ^ a.rotate_left(17));
        let h = ((a as u128) << 64) | b as u128;
        let hex = format!("{h:032x}");
        format!("{{{}-{}-{}-{}-{}}}", &hex[0..8], &hex[8..12], &hex[12..16], &hex[16..20], &hex[20..32])
    }

    /// Rust source: `GUID`, `MODEL_IDENTIFIER`, value references in `mod vr`, a variable struct
    /// `<Name>Vars` whose `Default` holds the start values, and the `Variables` impl.
    /// Paths to the runtime types are given by `rt` (for example `crate::fmi2`).
    pub fn rust_code(&self, rt: &str) -> String {
        let name = &self.model.name;
        let mut s = String::new();
        let _ = writeln!(s, "// Generated by fmi2-interface from modelDescription/{name}.toml. Do not edit.");
        let _ = writeln!(s, "pub const GUID: &str = {:?};", self.guid());
        let _ = writeln!(s, "pub const MODEL_IDENTIFIER: &str = {:?};", self.model.model_identifier);
        let _ = writeln!(s, "pub const MODEL_NAME: &str = {:?};", self.model.name);
        let cats: Vec<String> = self.log_categories.iter().map(|c| format!("{:?}", c.name)).collect();
        let _ = writeln!(s, "pub const LOG_CATEGORIES: &[&str] = &[{}];", cats.join(", "));
        let _ = writeln!(s, "/// Value references, one constant per variable.");
        let _ = writeln!(s, "#[allow(non_upper_case_globals, dead_code)]\npub mod vr {{");
        for (i, v) in self.variables.iter().enumerate() {
            let _ = writeln!(s, "    /// {} ({}, {})", v.description, v.causality.as_str(), v.unit.as_deref().unwrap_or("-"));
            let _ = writeln!(s, "    pub const {}: u32 = {i};", v.name);
        }
        let _ = writeln!(s, "}}");
        let _ = writeln!(s, "/// Every variable of the interface, with its start value as default.");
        let _ = writeln!(s, "#[allow(non_snake_case)]\n#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]");
        let _ = writeln!(s, "pub struct {name}Vars {{");
        for v in &self.variables {
            let _ = writeln!(s, "    /// {} [{}]", v.description, v.unit.as_deref().unwrap_or("-"));
            let _ = writeln!(s, "    pub {}: {},", v.name, v.ty.rust_ty());
        }
        let _ = writeln!(s, "}}");
        let _ = writeln!(s, "/// The model's variable struct under the name every model uses.");
        let _ = writeln!(s, "pub type Vars = {name}Vars;");
        let _ = writeln!(s, "impl Default for {name}Vars {{\n    fn default() -> Self {{\n        Self {{");
        for v in &self.variables {
            let val = match (&v.start, v.has_start()) {
                (Some(st), true) => match (v.ty, st) {
                    (VarType::Real, toml::Value::Float(f)) => rust_real_literal(*f),
                    (VarType::Real, toml::Value::Integer(i)) => rust_real_literal(*i as f64),
                    (VarType::Integer, toml::Value::Integer(i)) => format!("{i}"),
                    (VarType::Boolean, toml::Value::Boolean(b)) => format!("{b}"),
                    (VarType::String, toml::Value::String(t)) => format!("String::from({t:?})"),
                    _ => unreachable!("validated"),
                },
                _ => match v.ty {
                    VarType::Real => "0.0".into(),
                    VarType::Integer => "0".into(),
                    VarType::Boolean => "false".into(),
                    VarType::String => "String::new()".into(),
                },
            };
            let _ = writeln!(s, "            {}: {val},", v.name);
        }
        let _ = writeln!(s, "        }}\n    }}\n}}");
        // Variable table.
        let _ = writeln!(s, "pub const VARIABLES: &[{rt}::VarInfo] = &[");
        for v in &self.variables {
            let initial = match v.initial() {
                Some(i) => format!("Some({rt}::Initial::{})", i.rust()),
                None => "None".into(),
            };
            let _ = writeln!(
                s,
                "    {rt}::VarInfo {{ name: {:?}, ty: {rt}::VarType::{}, causality: {rt}::Causality::{}, variability: {rt}::Variability::{}, initial: {initial}, min: {}, max: {} }},",
                v.name,
                v.ty.as_str(),
                v.causality.rust(),
                v.variability().rust(),
                opt_f64(v.min),
                opt_f64(v.max),
            );
        }
        let _ = writeln!(s, "];");
        // Byte offsets of the Real fields by value reference (u32::MAX: not a Real).
        let _ = writeln!(s, "/// Byte offset of each Real variable in [`{name}Vars`], by value reference (`u32::MAX`: not a Real).");
        let _ = writeln!(s, "const REAL_OFFSETS: [u32; {}] = [", self.variables.len());
        for v in &self.variables {
            if v.ty == VarType::Real {
                let _ = writeln!(s, "    std::mem::offset_of!({name}Vars, {}) as u32,", v.name);
            } else {
                let _ = writeln!(s, "    u32::MAX,");
            }
        }
        let _ = writeln!(s, "];");
        // Accessors.
        let _ = writeln!(s, "impl {rt}::Variables for {name}Vars {{");
        let _ = writeln!(s, "    const MODEL_IDENTIFIER: &'static str = MODEL_IDENTIFIER;");
        let _ = writeln!(s, "    const GUID: &'static str = GUID;");
        let _ = writeln!(s, "    const LOG_CATEGORIES: &'static [&'static str] = LOG_CATEGORIES;");
        let _ = writeln!(s, "    const INFO: &'static [{rt}::VarInfo] = VARIABLES;");
        for (ty, fname, rty, by_ref) in [
            (VarType::Real, "real", "f64", false),
            (VarType::Integer, "integer", "i32", false),
            (VarType::Boolean, "boolean", "bool", false),
            (VarType::String, "string", "&str", true),
        ] {
            let vars: Vec<(usize, &Variable)> = self.variables.iter().enumerate().filter(|(_, v)| v.ty == ty).collect();
            let ret = if by_ref { "Option<&str>".to_string() } else { format!("Option<{rty}>") };
            if ty == VarType::Real {
                // The step path of fmi2GetReal/fmi2SetReal: one table lookup and one load or
                // store, as C FMUs index their variable arrays.
                let _ = writeln!(
                    s,
                    "    #[inline(always)]\n    fn get_real(&self, vr: u32) -> Option<f64> {{\n        match REAL_OFFSETS.get(vr as usize) {{\n            // SAFETY: the offset is `offset_of!` of an f64 field of this struct.\n            Some(&o) if o != u32::MAX => Some(unsafe {{ *(self as *const Self).cast::<u8>().add(o as usize).cast::<f64>() }}),\n            _ => None,\n        }}\n    }}"
                );
                let _ = writeln!(
                    s,
                    "    #[inline(always)]\n    fn set_real(&mut self, vr: u32, value: f64) -> bool {{\n        match REAL_OFFSETS.get(vr as usize) {{\n            // SAFETY: as in get_real; `&mut self` is exclusive.\n            Some(&o) if o != u32::MAX => {{\n                unsafe {{ *(self as *mut Self).cast::<u8>().add(o as usize).cast::<f64>() = value }};\n                true\n            }}\n            _ => false,\n        }}\n    }}"
                );
                continue;
            }
            let inline = "#[inline]";
            let _ = writeln!(
                s,
                "    {inline}\n    #[allow(unused_variables)]\n    fn get_{fname}(&self, vr: u32) -> {ret} {{\n        match vr {{"
            );
            for (i, v) in &vars {
                if by_ref {
                    let _ = writeln!(s, "            {i} => Some(self.{}.as_str()),", v.name);
                } else {
                    let _ = writeln!(s, "            {i} => Some(self.{}),", v.name);
                }
            }
            let _ = writeln!(s, "            _ => None,\n        }}\n    }}");
            let _ = writeln!(s, "    {inline}\n    #[allow(unused_variables)]\n    fn set_{fname}(&mut self, vr: u32, value: {rty}) -> bool {{\n        match vr {{");
            for (i, v) in &vars {
                if by_ref {
                    let _ = writeln!(s, "            {i} => {{ self.{} = value.to_owned(); true }}", v.name);
                } else {
                    let _ = writeln!(s, "            {i} => {{ self.{} = value; true }}", v.name);
                }
            }
            let _ = writeln!(s, "            _ => false,\n        }}\n    }}");
        }
        // Every Real output finite, straight-line on the fields (x * 0 is 0 for finite x,
        // NaN for ±inf and NaN), summed as a balanced tree: a short dependency chain after
        // the step instead of one add per output.
        let mut terms: Vec<String> = self
            .variables
            .iter()
            .filter(|v| v.ty == VarType::Real && v.causality == Causality::Output)
            .map(|v| format!("self.{} * 0.0", v.name))
            .collect();
        while terms.len() > 1 {
            terms = terms.chunks(2).map(|p| if p.len() == 2 { format!("({} + {})", p[0], p[1]) } else { p[0].clone() }).collect();
        }
        let sum = terms.pop().unwrap_or_else(|| "0.0".into());
        let _ = writeln!(s, "    #[inline]\n    fn real_outputs_finite(&self) -> bool {{\n        {sum} == 0.0\n    }}");
        let _ = writeln!(s, "}}");
        s
    }

    /// The FMI 2.0 `modelDescription.xml`. `start_overrides` replaces start values by name
    /// (used when a workflow re-packages the FMU with fitted parameters).
    pub fn model_description_xml(&self, start_overrides: &BTreeMap<String, toml::Value>) -> Result<String, String> {
        for k in start_overrides.keys() {
            match self.variables.iter().find(|v| &v.name == k) {
                Some(v) if v.has_start() => {}
                Some(_) => return Err(format!("variable '{k}' has no start value to override")),
                None => return Err(format!("no variable named '{k}'")),
            }
        }
        let mut w = Writer::new_with_indent(Vec::new(), b' ', 2);
        let e = |r: Result<(), std::io::Error>| r.map_err(|e| e.to_string());
        e(w.write_event(Event::Decl(BytesDecl::new("1.0", Some("UTF-8"), None))))?;
        let guid = self.guid();
        let n_vars = self.variables.len().to_string();
        let mut root = BytesStart::new("fmiModelDescription");
        root.push_attribute(("fmiVersion", "2.0"));
        root.push_attribute(("modelName", self.model.name.as_str()));
        root.push_attribute(("guid", guid.as_str()));
        root.push_attribute(("description", self.model.description.as_str()));
        if !self.model.author.is_empty() {
            root.push_attribute(("author", self.model.author.as_str()));
        }
        root.push_attribute(("version", self.model.version.as_str()));
        root.push_attribute(("generationTool", concat!("maglev-fmu fmi2-interface ", env!("CARGO_PKG_VERSION"))));
        root.push_attribute(("variableNamingConvention", "flat"));
        root.push_attribute(("numberOfEventIndicators", "0"));
        e(w.write_event(Event::Start(root)))?;
        let _ = n_vars;

        let caps = &self.capabilities;
        let mut cs = BytesStart::new("CoSimulation");
        cs.push_attribute(("modelIdentifier", self.model.model_identifier.as_str()));
        cs.push_attribute(("needsExecutionTool", "false"));
        cs.push_attribute(("canHandleVariableCommunicationStepSize", bool_str(caps.can_handle_variable_communication_step_size)));
        cs.push_attribute(("canInterpolateInputs", "false"));
        cs.push_attribute(("maxOutputDerivativeOrder", "0"));
        cs.push_attribute(("canRunAsynchronuously", "false"));
        cs.push_attribute(("canBeInstantiatedOnlyOncePerProcess", "false"));
        cs.push_attribute(("canNotUseMemoryManagementFunctions", "true"));
        cs.push_attribute(("canGetAndSetFMUstate", bool_str(caps.can_get_and_set_fmu_state)));
        cs.push_attribute(("canSerializeFMUstate", bool_str(caps.can_serialize_fmu_state)));
        cs.push_attribute(("providesDirectionalDerivative", bool_str(caps.provides_directional_derivative)));
        e(w.write_event(Event::Empty(cs)))?;

        if !self.units.is_empty() {
            e(w.write_event(Event::Start(BytesStart::new("UnitDefinitions"))))?;
            for u in &self.units {
                let mut ue = BytesStart::new("Unit");
                ue.push_attribute(("name", u.name.as_str()));
                e(w.write_event(Event::Start(ue)))?;
                let mut b = BytesStart::new("BaseUnit");
                for (k, x) in [("kg", u.kg), ("m", u.m), ("s", u.s), ("A", u.a), ("K", u.k), ("mol", u.mol), ("cd", u.cd), ("rad", u.rad)] {
                    if x != 0 {
                        b.push_attribute((k, x.to_string().as_str()));
                    }
                }
                e(w.write_event(Event::Empty(b)))?;
                e(w.write_event(Event::End(BytesEnd::new("Unit"))))?;
            }
            e(w.write_event(Event::End(BytesEnd::new("UnitDefinitions"))))?;
        }

        if !self.log_categories.is_empty() {
            e(w.write_event(Event::Start(BytesStart::new("LogCategories"))))?;
            for c in &self.log_categories {
                let mut ce = BytesStart::new("Category");
                ce.push_attribute(("name", c.name.as_str()));
                ce.push_attribute(("description", c.description.as_str()));
                e(w.write_event(Event::Empty(ce)))?;
            }
            e(w.write_event(Event::End(BytesEnd::new("LogCategories"))))?;
        }

        if let Some(d) = &self.default_experiment {
            let mut de = BytesStart::new("DefaultExperiment");
            de.push_attribute(("startTime", format_real(d.start_time).as_str()));
            de.push_attribute(("stopTime", format_real(d.stop_time).as_str()));
            de.push_attribute(("stepSize", format_real(d.step_size).as_str()));
            if let Some(t) = d.tolerance {
                de.push_attribute(("tolerance", format_real(t).as_str()));
            }
            e(w.write_event(Event::Empty(de)))?;
        }

        e(w.write_event(Event::Start(BytesStart::new("ModelVariables"))))?;
        for (vr, v) in self.variables.iter().enumerate() {
            let mut sv = BytesStart::new("ScalarVariable");
            sv.push_attribute(("name", v.name.as_str()));
            sv.push_attribute(("valueReference", vr.to_string().as_str()));
            sv.push_attribute(("description", v.description.as_str()));
            sv.push_attribute(("causality", v.causality.as_str()));
            sv.push_attribute(("variability", v.variability().as_str()));
            if let Some(i) = v.initial {
                sv.push_attribute(("initial", i.as_str()));
            }
            e(w.write_event(Event::Start(sv)))?;
            let mut te = BytesStart::new(v.ty.as_str());
            if let Some(u) = &v.unit {
                te.push_attribute(("unit", u.as_str()));
            }
            if let Some(x) = v.min {
                te.push_attribute(("min", fmt_bound(v.ty, x).as_str()));
            }
            if let Some(x) = v.max {
                te.push_attribute(("max", fmt_bound(v.ty, x).as_str()));
            }
            if v.has_start() {
                let st = match start_overrides.get(&v.name) {
                    Some(o) => format_start(v.ty, o).map_err(|m| format!("override of '{}': {m}", v.name))?,
                    None => v.start_string()?,
                };
                te.push_attribute(("start", st.as_str()));
            }
            e(w.write_event(Event::Empty(te)))?;
            e(w.write_event(Event::End(BytesEnd::new("ScalarVariable"))))?;
        }
        e(w.write_event(Event::End(BytesEnd::new("ModelVariables"))))?;

        // ModelStructure: every output in <Outputs>; <InitialUnknowns> holds the outputs with
        // initial = approx or calculated and the calculated parameters (FMI 2.0 2.2.8).
        let index_of = |name: &str| self.variables.iter().position(|v| v.name == name).unwrap() + 1;
        e(w.write_event(Event::Start(BytesStart::new("ModelStructure"))))?;
        let outputs: Vec<(usize, &Variable)> =
            self.variables.iter().enumerate().filter(|(_, v)| v.causality == Causality::Output).collect();
        e(w.write_event(Event::Start(BytesStart::new("Outputs"))))?;
        for (i, v) in &outputs {
            let mut u = BytesStart::new("Unknown");
            u.push_attribute(("index", (i + 1).to_string().as_str()));
            u.push_attribute(("dependencies", dependency_list(v.depends_on.iter().map(|d| index_of(d))).as_str()));
            e(w.write_event(Event::Empty(u)))?;
        }
        e(w.write_event(Event::End(BytesEnd::new("Outputs"))))?;
        let initial_unknowns: Vec<(usize, &Variable)> = self
            .variables
            .iter()
            .enumerate()
            .filter(|(_, v)| {
                (v.causality == Causality::Output && matches!(v.initial(), Some(Initial::Approx | Initial::Calculated)))
                    || v.causality == Causality::CalculatedParameter
            })
            .collect();
        if !initial_unknowns.is_empty() {
            e(w.write_event(Event::Start(BytesStart::new("InitialUnknowns"))))?;
            for (i, _) in &initial_unknowns {
                // No `dependencies` attribute: the initial value may depend on every known
                // (parameters, inputs), which is what an equilibrium start does.
                let mut u = BytesStart::new("Unknown");
                u.push_attribute(("index", (i + 1).to_string().as_str()));
                e(w.write_event(Event::Empty(u)))?;
            }
            e(w.write_event(Event::End(BytesEnd::new("InitialUnknowns"))))?;
        }
        e(w.write_event(Event::End(BytesEnd::new("ModelStructure"))))?;
        e(w.write_event(Event::End(BytesEnd::new("fmiModelDescription"))))?;
        let mut out = String::from_utf8(w.into_inner()).map_err(|e| e.to_string())?;
        out.push('\n');
        Ok(out)
    }

    /// `documentation/index.html`: the variables with causality, units and start values.
    pub fn documentation_html(&self) -> String {
        let esc = |t: &str| t.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;");
        let mut s = String::new();
        let _ = write!(
            s,
            "<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>{0}</title>\n<style>body{{font-family:sans-serif;max-width:60em;margin:2em auto}}table{{border-collapse:collapse}}td,th{{border:1px solid #aaa;padding:.2em .5em;text-align:left}}</style></head><body>\n<h1>{0}</h1>\n<p>{1}</p>\n<p>FMI 2.0 Co-Simulation, modelIdentifier <code>{2}</code>, GUID <code>{3}</code>.</p>\n",
            esc(&self.model.name),
            esc(&self.model.description),
            esc(&self.model.model_identifier),
            self.guid()
        );
        for (title, pred) in [
            ("Inputs", Causality::Input),
            ("Outputs", Causality::Output),
            ("Parameters", Causality::Parameter),
            ("Calculated parameters", Causality::CalculatedParameter),
            ("Local variables", Causality::Local),
        ] {
            let rows: Vec<(usize, &Variable)> = self.variables.iter().enumerate().filter(|(_, v)| v.causality == pred).collect();
            if rows.is_empty() {
                continue;
            }
            let _ = writeln!(s, "<h2>{title}</h2>\n<table><tr><th>name</th><th>vr</th><th>type</th><th>variability</th><th>unit</th><th>start</th><th>min</th><th>max</th><th>description</th></tr>");
            for (vr, v) in rows {
                let start = if v.has_start() { v.start_string().unwrap_or_default() } else { String::new() };
                let _ = writeln!(
                    s,
                    "<tr><td><code>{}</code></td><td>{vr}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
                    esc(&v.name),
                    v.ty.as_str(),
                    v.variability().as_str(),
                    esc(v.unit.as_deref().unwrap_or("")),
                    esc(&start),
                    v.min.map(format_real).unwrap_or_default(),
                    v.max.map(format_real).unwrap_or_default(),
                    esc(&v.description)
                );
            }
            let _ = writeln!(s, "</table>");
        }
        s.push_str("</body></html>\n");
        s
    }

    /// A Markdown table of the variables (for the README).
    pub fn markdown_table(&self) -> String {
        let mut s = String::from("| name | causality | type | unit | start | description |\n|---|---|---|---|---|---|\n");
        for v in &self.variables {
            let start = if v.has_start() { v.start_string().unwrap_or_default() } else { String::new() };
            let _ = writeln!(
                s,
                "| `{}` | {} | {} | {} | {} | {} |",
                v.name,
                v.causality.as_str(),
                v.ty.as_str(),
                v.unit.as_deref().unwrap_or(""),
                start,
                v.description.replace('|', "\\|")
            );
        }
        s
    }
}

fn fmt_bound(ty: VarType, x: f64) -> String {
    match ty {
        VarType::Integer => format!("{}", x as i64),
        _ => format_real(x),
    }
}

fn opt_f64(x: Option<f64>) -> String {
    match x {
        Some(v) => format!("Some({})", rust_real_literal(v)),
        None => "None".into(),
    }
}

fn bool_str(b: bool) -> &'static str {
    if b {
        "true"
    } else {
        "false"
    }
}

fn is_identifier(s: &str) -> bool {
    let mut c = s.chars();
    matches!(c.next(), Some(ch) if ch.is_ascii_alphabetic() || ch == '_') && c.all(|ch| ch.is_ascii_alphanumeric() || ch == '_')
}

fn fnv1a64(bytes: &[u8], seed: u64) -> u64 {
    let mut h = seed;
    for b in bytes {
        h ^= *b as u64;
        h = h.wrapping_mul(0x100000001b3);
    }
    h
}

/// A ModelStructure `dependencies` attribute: the 1-based indices "ordered according to size,
/// starting with the smallest index" (FMI 2.0 section 2.2.8), each once, space separated.
pub fn dependency_list(indices: impl IntoIterator<Item = usize>) -> String {
    let mut v: Vec<usize> = indices.into_iter().collect();
    v.sort_unstable();
    v.dedup();
    v.iter().map(|i| i.to_string()).collect::<Vec<_>>().join(" ")
}

#[cfg(test)]
mod tests {
    use super::*;

    const BASE: &str = r#"
[model]
name = "T"
model_identifier = "T"
description = "test"
[[units]]
name = "m"
m = 1
[[variables]]
name = "x"
type = "Real"
causality = "input"
start = 0.0
unit = "m"
description = "in"
[[variables]]
name = "y"
type = "Real"
causality = "output"
description = "out"
depends_on = ["x"]
"#;

    #[test]
    fn valid_table_passes_and_guid_tracks_interface() {
        let i = Interface::from_toml(BASE).unwrap();
        let g1 = i.guid();
        let changed = BASE.replace("name = \"y\"", "name = \"z\"");
        let j = Interface::from_toml(&changed).unwrap();
        assert_ne!(g1, j.guid());
        let desc_only = BASE.replace("description = \"out\"", "description = \"other\"");
        assert_eq!(g1, Interface::from_toml(&desc_only).unwrap().guid());
        let xml = i.model_description_xml(&BTreeMap::new()).unwrap();
        assert!(xml.contains("<Unknown index=\"2\" dependencies=\"1\"/>"), "{xml}");
    }

    /// The schema's rule for `dependencies` (FMI 2.0 section 2.2.8): ascending indices,
    /// whatever order the table lists the inputs in; an input listed twice is refused.
    #[test]
    fn dependencies_are_written_in_ascending_index_order() {
        let extra = "[[variables]]\nname = \"w\"\ntype = \"Real\"\ncausality = \"input\"\nstart = 0.0\ndescription = \"in 2\"\n";
        let two = BASE.replace("[[variables]]\nname = \"y\"", &format!("{extra}[[variables]]\nname = \"y\""));
        let i = Interface::from_toml(&two.replace("depends_on = [\"x\"]", "depends_on = [\"w\", \"x\"]")).unwrap();
        let xml = i.model_description_xml(&BTreeMap::new()).unwrap();
        assert!(xml.contains("<Unknown index=\"3\" dependencies=\"1 2\"/>"), "{xml}");
        let e = Interface::from_toml(&two.replace("depends_on = [\"x\"]", "depends_on = [\"x\", \"w\", \"x\"]")).unwrap_err();
        assert!(e.contains("'y'") && e.contains("'x' twice"), "{e}");
        assert_eq!(dependency_list([38, 3, 2]), "2 3 38");
    }

    #[test]
    fn illegal_combinations_fail_with_the_variable_named() {
        let bad = BASE.replace("causality = \"input\"", "causality = \"input\"\nvariability = \"fixed\"");
        let e = Interface::from_toml(&bad).unwrap_err();
        assert!(e.contains("'x'") && e.contains("not allowed"), "{e}");
        let bad2 = BASE.replace("description = \"out\"", "description = \"out\"\nstart = 1.0");
        let e2 = Interface::from_toml(&bad2).unwrap_err();
        assert!(e2.contains("'y'"), "{e2}");
        let bad3 = BASE.replace("unit = \"m\"", "unit = \"V\"");
        assert!(Interface::from_toml(&bad3).unwrap_err().contains("unit 'V'"));
        let bad4 = BASE.replace("causality = \"output\"", "causality = \"parameter\"\nvariability = \"continuous\"");
        assert!(Interface::from_toml(&bad4).is_err());
    }
}
