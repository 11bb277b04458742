//! What can be wrong with an interface table, its start values or the XML written from it.
//! `Display` is the message; each names the variable at fault where there is one.

/// An interface table refused, or a start value or `modelDescription.xml` not written.
#[derive(Debug, thiserror::Error)]
pub enum InterfaceError {
    /// The TOML does not parse, or does not fit the table's schema.
    #[error("interface table: {0}")]
    Toml(toml::de::Error),
    #[error("modelIdentifier '{0}' is not a C identifier")]
    ModelIdentifier(String),
    #[error("an FMU needs at least one output")]
    NoOutput,
    /// A rule of FMI 2.0 (or of the table) that one variable breaks, in words.
    #[error("variable '{variable}': {rule}")]
    Rule { variable: String, rule: String },
    #[error("variable '{0}' needs a start value")]
    MissingStart(String),
    /// The variable's start value cannot be written (see [`InterfaceError::StartType`]).
    #[error("variable '{variable}': {error}")]
    Start { variable: String, error: Box<InterfaceError> },
    /// A start value (from the table or an override) of another type than the variable's.
    #[error("start value {value} does not match type {ty}")]
    StartType { value: toml::Value, ty: &'static str },
    #[error("integer start {0} does not fit in 32 bits")]
    IntegerRange(i64),
    /// A start override names no variable.
    #[error("no variable named '{0}'")]
    NoVariable(String),
    /// A start override names a variable without a start value.
    #[error("variable '{0}' has no start value to override")]
    NoStartToOverride(String),
    #[error("override of '{variable}': {error}")]
    Override { variable: String, error: Box<InterfaceError> },
    /// Writing the XML failed.
    #[error("{0}")]
    Xml(std::io::Error),
    #[error("{0}")]
    Utf8(std::string::FromUtf8Error),
}

impl InterfaceError {
    /// A rule broken by `variable`.
    pub(crate) fn rule(variable: &str, rule: impl Into<String>) -> InterfaceError {
        InterfaceError::Rule { variable: variable.to_string(), rule: rule.into() }
    }
}
