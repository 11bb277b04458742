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
//!
//! One module per part: `schema` (the table's serde types, the FMI 2.0 defaults of its
//! attributes, start values as text), `validate` (the FMI 2.0 rules), `guid`, `rust_code`
//! (the generated Rust), `xml` (`modelDescription.xml`), `docs` (HTML and Markdown).

mod docs;
mod error;
mod guid;
mod rust_code;
mod schema;
mod validate;
mod xml;

pub use error::InterfaceError;
pub use schema::{
    format_real, format_start, Capabilities, Causality, DefaultExperiment, Initial, Interface, LogCategory, ModelInfo, Unit, VarType,
    Variability, Variable,
};
pub use toml;
pub use xml::dependency_list;

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::BTreeMap;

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
        let e = Interface::from_toml(&two.replace("depends_on = [\"x\"]", "depends_on = [\"x\", \"w\", \"x\"]")).unwrap_err().to_string();
        assert!(e.contains("'y'") && e.contains("'x' twice"), "{e}");
        assert_eq!(dependency_list([38, 3, 2]), "2 3 38");
    }

    /// The GUID of a table is pinned: a change of the hash (or of the text it hashes) would
    /// invalidate every packaged FMU's modelDescription.xml against its binary.
    #[test]
    fn guid_is_pinned() {
        assert_eq!(Interface::from_toml(BASE).unwrap().guid(), "{d867805d-ef05-6f4d-3992-65bfb9987697}");
    }

    #[test]
    fn illegal_combinations_fail_with_the_variable_named() {
        let bad = BASE.replace("causality = \"input\"", "causality = \"input\"\nvariability = \"fixed\"");
        let e = Interface::from_toml(&bad).unwrap_err().to_string();
        assert!(e.contains("'x'") && e.contains("not allowed"), "{e}");
        let bad2 = BASE.replace("description = \"out\"", "description = \"out\"\nstart = 1.0");
        let e2 = Interface::from_toml(&bad2).unwrap_err().to_string();
        assert!(e2.contains("'y'"), "{e2}");
        let bad3 = BASE.replace("unit = \"m\"", "unit = \"V\"");
        assert!(Interface::from_toml(&bad3).unwrap_err().to_string().contains("unit 'V'"));
        let bad4 = BASE.replace("causality = \"output\"", "causality = \"parameter\"\nvariability = \"continuous\"");
        assert!(Interface::from_toml(&bad4).is_err());
    }
}
