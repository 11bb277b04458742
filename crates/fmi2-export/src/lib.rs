//! Generic FMI 2.0 Co-Simulation export: knows no model.
//!
//! A model implements [`Model`] (plain Rust: initialize, step, compute outputs) on top of the
//! variable struct that `fmi2-interface` generates from its interface table (a build script
//! calls it; the generated struct implements [`Variables`], with the model's identifier, GUID
//! and log categories). The [`export_fmi2!`] macro then emits every `fmi2*` C function of
//! the Co-Simulation interface; those functions live in [`export`], check each call against
//! the standard's table ([`calls`]) and drive an [`Instance`], which holds the model, the
//! logger, the FMU states and the value checks.
//!
//! Split as in the Reference FMUs: `model.c` ~ a [`Model`] impl, `config.h` ~ the interface
//! table, `fmi2Functions.c` ~ this crate. `tests/lag/` is a complete tiny model.

pub mod calls;
pub mod export;
pub mod instance;
pub mod logger;
pub mod testing;

pub use calls::{Call, State};
pub use instance::Instance;
pub use logger::{Logger, Status};

/// Variable type of the FMI 2.0 interface.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum VarType {
    Real,
    Integer,
    Boolean,
    String,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Causality {
    Parameter,
    CalculatedParameter,
    Input,
    Output,
    Local,
    Independent,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Variability {
    Constant,
    Fixed,
    Tunable,
    Discrete,
    Continuous,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Initial {
    Exact,
    Approx,
    Calculated,
}

/// Static description of one variable, generated from the interface table.
#[derive(Debug, Clone, Copy)]
pub struct VarInfo {
    pub name: &'static str,
    pub ty: VarType,
    pub causality: Causality,
    pub variability: Variability,
    pub initial: Option<Initial>,
    pub min: Option<f64>,
    pub max: Option<f64>,
}

/// The generated variable struct: every variable of the interface, addressed by value reference.
pub trait Variables: Clone + Default + Send + serde::Serialize + serde::de::DeserializeOwned + 'static {
    /// `modelIdentifier` of the Co-Simulation element (the shared library's name).
    const MODEL_IDENTIFIER: &'static str;
    /// The GUID of the interface (a hash of it: it changes when the interface does).
    const GUID: &'static str;
    /// The log categories of modelDescription.xml (the standard ones and the model's own).
    const LOG_CATEGORIES: &'static [&'static str];
    /// One entry per value reference (the value reference is the index).
    const INFO: &'static [VarInfo];
    fn get_real(&self, vr: u32) -> Option<f64>;
    fn set_real(&mut self, vr: u32, value: f64) -> bool;
    fn get_integer(&self, vr: u32) -> Option<i32>;
    fn set_integer(&mut self, vr: u32, value: i32) -> bool;
    fn get_boolean(&self, vr: u32) -> Option<bool>;
    fn set_boolean(&mut self, vr: u32, value: bool) -> bool;
    fn get_string(&self, vr: u32) -> Option<&str>;
    fn set_string(&mut self, vr: u32, value: &str) -> bool;
    /// True when every Real output is finite (the cheap check after each step; the generic
    /// layer names the offending variable only when it fails).
    fn real_outputs_finite(&self) -> bool;
}

/// What a model tells the master after a step it could not complete.
#[derive(Debug, Clone, PartialEq)]
pub enum StepError {
    /// fmi2Discard: the step was not taken (the model returns it before changing its state);
    /// the master may retry with a smaller step.
    Discard(String),
    /// fmi2Error: the instance cannot go on (reset or free it).
    Error(String),
}

/// A model behind an FMI 2.0 Co-Simulation interface.
///
/// The generic layer guarantees: every input and parameter the model sees is finite and
/// within the table's min/max; `initialize` runs before the first `do_step`; `do_step`
/// gets `h > 0` and the current time `t`.
pub trait Model: Clone + Send + serde::Serialize + serde::de::DeserializeOwned + 'static {
    /// The generated variable struct of the model's interface table.
    type Vars: Variables;

    /// A model before its parameters are known.
    fn new(vars: &Self::Vars) -> Self;

    /// Derive the internal state from parameters and inputs and compute every output.
    /// Called on entering and exiting initialization mode and whenever an output is read
    /// in initialization mode after a value was set. Returns a message on bad parameters.
    fn initialize(&mut self, vars: &mut Self::Vars, log: &Logger) -> Result<(), String>;

    /// Recompute outputs that depend directly on inputs after the master set new inputs
    /// (step mode). The default does nothing: outputs depend on the state only.
    fn update_outputs(&mut self, _vars: &mut Self::Vars) {}

    /// Advance from `t` to `t + h` with the inputs in `vars`, leaving outputs at `t + h`.
    fn do_step(&mut self, vars: &mut Self::Vars, t: f64, h: f64, log: &Logger) -> Result<(), StepError>;
}
