//! The interface table: its TOML schema (the serde types), the FMI 2.0 defaults of a
//! variable's attributes, and how start values are written.

use crate::InterfaceError;
use serde::Deserialize;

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
}

impl Initial {
    pub fn as_str(self) -> &'static str {
        match self {
            Initial::Exact => "exact",
            Initial::Approx => "approx",
            Initial::Calculated => "calculated",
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

    pub(crate) fn start_string(&self) -> Result<String, InterfaceError> {
        let v = self.start.as_ref().ok_or_else(|| InterfaceError::MissingStart(self.name.clone()))?;
        format_start(self.ty, v).map_err(|e| InterfaceError::Start { variable: self.name.clone(), error: Box::new(e) })
    }
}

/// Render a start value as the XML attribute text of its type.
pub fn format_start(ty: VarType, v: &toml::Value) -> Result<String, InterfaceError> {
    Ok(match (ty, v) {
        (VarType::Real, toml::Value::Float(f)) => format_real(*f),
        (VarType::Real, toml::Value::Integer(i)) => format_real(*i as f64),
        (VarType::Integer, toml::Value::Integer(i)) => i32::try_from(*i).map_err(|_| InterfaceError::IntegerRange(*i))?.to_string(),
        (VarType::Boolean, toml::Value::Boolean(b)) => b.to_string(),
        (VarType::String, toml::Value::String(s)) => s.clone(),
        (t, v) => return Err(InterfaceError::StartType { value: v.clone(), ty: t.as_str() }),
    })
}

/// Shortest text that parses back to the same f64 (Rust's `{:?}` is round-trip exact).
pub fn format_real(f: f64) -> String {
    format!("{f:?}")
}

impl Interface {
    pub fn from_toml(text: &str) -> Result<Interface, InterfaceError> {
        let mut i: Interface = toml::from_str(text).map_err(InterfaceError::Toml)?;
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

    /// Value reference of each variable: its position in the table.
    pub fn value_reference(&self, name: &str) -> Option<u32> {
        self.variables.iter().position(|v| v.name == name).map(|p| p as u32)
    }
}
