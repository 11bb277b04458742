//! `modelDescription.xml` (FMI 2.0), written with quick-xml, one function per element.

use crate::{format_real, format_start, Causality, Initial, Interface, InterfaceError, VarType, Variable};
use quick_xml::events::{BytesDecl, BytesEnd, BytesStart, Event};
use std::collections::BTreeMap;

type Writer = quick_xml::Writer<Vec<u8>>;
type R = Result<(), InterfaceError>;

/// Write one event.
fn put(w: &mut Writer, event: Event) -> R {
    w.write_event(event).map_err(InterfaceError::Xml)
}

fn start(w: &mut Writer, name: &str) -> R {
    put(w, Event::Start(BytesStart::new(name)))
}

fn end(w: &mut Writer, name: &str) -> R {
    put(w, Event::End(BytesEnd::new(name)))
}

/// `<name>` around one element per item (written by `item`), or nothing for no items.
fn optional_list<T>(w: &mut Writer, name: &str, items: &[T], mut item: impl FnMut(&mut Writer, &T) -> R) -> R {
    if items.is_empty() {
        return Ok(());
    }
    start(w, name)?;
    for x in items {
        item(w, x)?;
    }
    end(w, name)
}

impl Interface {
    /// The FMI 2.0 `modelDescription.xml`. `start_overrides` replaces start values by name
    /// (used when a workflow re-packages the FMU with fitted parameters).
    pub fn model_description_xml(&self, start_overrides: &BTreeMap<String, toml::Value>) -> Result<String, InterfaceError> {
        self.check_start_overrides(start_overrides)?;
        let mut w = Writer::new_with_indent(Vec::new(), b' ', 2);
        put(&mut w, Event::Decl(BytesDecl::new("1.0", Some("UTF-8"), None)))?;
        self.xml_root_start(&mut w)?;
        self.xml_co_simulation(&mut w)?;
        self.xml_unit_definitions(&mut w)?;
        self.xml_log_categories(&mut w)?;
        self.xml_default_experiment(&mut w)?;
        self.xml_model_variables(&mut w, start_overrides)?;
        self.xml_model_structure(&mut w)?;
        end(&mut w, "fmiModelDescription")?;
        let mut out = String::from_utf8(w.into_inner()).map_err(InterfaceError::Utf8)?;
        out.push('\n');
        Ok(out)
    }

    /// Every override names a variable that has a start value.
    fn check_start_overrides(&self, start_overrides: &BTreeMap<String, toml::Value>) -> R {
        for k in start_overrides.keys() {
            match self.variables.iter().find(|v| &v.name == k) {
                Some(v) if v.has_start() => {}
                Some(_) => return Err(InterfaceError::NoStartToOverride(k.clone())),
                None => return Err(InterfaceError::NoVariable(k.clone())),
            }
        }
        Ok(())
    }

    /// `<fmiModelDescription ...>`: the model's attributes and the GUID.
    fn xml_root_start(&self, w: &mut Writer) -> R {
        let guid = self.guid();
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
        put(w, Event::Start(root))
    }

    /// `<CoSimulation/>`: the model identifier and the capabilities.
    fn xml_co_simulation(&self, w: &mut Writer) -> R {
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
        put(w, Event::Empty(cs))
    }

    /// `<UnitDefinitions>`, when the table declares units: each with its SI exponents.
    fn xml_unit_definitions(&self, w: &mut Writer) -> R {
        optional_list(w, "UnitDefinitions", &self.units, |w, u| {
            let mut ue = BytesStart::new("Unit");
            ue.push_attribute(("name", u.name.as_str()));
            put(w, Event::Start(ue))?;
            let mut b = BytesStart::new("BaseUnit");
            for (k, x) in [("kg", u.kg), ("m", u.m), ("s", u.s), ("A", u.a), ("K", u.k), ("mol", u.mol), ("cd", u.cd), ("rad", u.rad)] {
                if x != 0 {
                    b.push_attribute((k, x.to_string().as_str()));
                }
            }
            put(w, Event::Empty(b))?;
            end(w, "Unit")
        })
    }

    /// `<LogCategories>`.
    fn xml_log_categories(&self, w: &mut Writer) -> R {
        optional_list(w, "LogCategories", &self.log_categories, |w, c| {
            let mut ce = BytesStart::new("Category");
            ce.push_attribute(("name", c.name.as_str()));
            ce.push_attribute(("description", c.description.as_str()));
            put(w, Event::Empty(ce))
        })
    }

    /// `<DefaultExperiment/>`, when the table has one.
    fn xml_default_experiment(&self, w: &mut Writer) -> R {
        let Some(d) = &self.default_experiment else { return Ok(()) };
        let mut de = BytesStart::new("DefaultExperiment");
        de.push_attribute(("startTime", format_real(d.start_time).as_str()));
        de.push_attribute(("stopTime", format_real(d.stop_time).as_str()));
        de.push_attribute(("stepSize", format_real(d.step_size).as_str()));
        if let Some(t) = d.tolerance {
            de.push_attribute(("tolerance", format_real(t).as_str()));
        }
        put(w, Event::Empty(de))
    }

    /// `<ModelVariables>`: one `<ScalarVariable>` per variable, in value-reference order.
    fn xml_model_variables(&self, w: &mut Writer, start_overrides: &BTreeMap<String, toml::Value>) -> R {
        start(w, "ModelVariables")?;
        for (vr, v) in self.variables.iter().enumerate() {
            xml_scalar_variable(w, vr, v, start_overrides.get(&v.name))?;
        }
        end(w, "ModelVariables")
    }

    /// `<ModelStructure>`: every output in `<Outputs>`; `<InitialUnknowns>` holds the outputs
    /// with initial = approx or calculated and the calculated parameters (FMI 2.0 2.2.8).
    fn xml_model_structure(&self, w: &mut Writer) -> R {
        let index_of = |name: &str| self.variables.iter().position(|v| v.name == name).unwrap() + 1;
        start(w, "ModelStructure")?;
        let outputs: Vec<(usize, &Variable)> =
            self.variables.iter().enumerate().filter(|(_, v)| v.causality == Causality::Output).collect();
        start(w, "Outputs")?;
        for (i, v) in &outputs {
            let mut u = BytesStart::new("Unknown");
            u.push_attribute(("index", (i + 1).to_string().as_str()));
            u.push_attribute(("dependencies", dependency_list(v.depends_on.iter().map(|d| index_of(d))).as_str()));
            put(w, Event::Empty(u))?;
        }
        end(w, "Outputs")?;
        let initial_unknowns: Vec<(usize, &Variable)> = self
            .variables
            .iter()
            .enumerate()
            .filter(|(_, v)| {
                (v.causality == Causality::Output && matches!(v.initial(), Some(Initial::Approx | Initial::Calculated)))
                    || v.causality == Causality::CalculatedParameter
            })
            .collect();
        optional_list(w, "InitialUnknowns", &initial_unknowns, |w, (i, _)| {
            // No `dependencies` attribute: the initial value may depend on every known
            // (parameters, inputs), which is what an equilibrium start does.
            let mut u = BytesStart::new("Unknown");
            u.push_attribute(("index", (i + 1).to_string().as_str()));
            put(w, Event::Empty(u))
        })?;
        end(w, "ModelStructure")
    }
}

/// One `<ScalarVariable>` and its type element; `start_override` replaces the table's start.
fn xml_scalar_variable(w: &mut Writer, vr: usize, v: &Variable, start_override: Option<&toml::Value>) -> R {
    let mut sv = BytesStart::new("ScalarVariable");
    sv.push_attribute(("name", v.name.as_str()));
    sv.push_attribute(("valueReference", vr.to_string().as_str()));
    sv.push_attribute(("description", v.description.as_str()));
    sv.push_attribute(("causality", v.causality.as_str()));
    sv.push_attribute(("variability", v.variability().as_str()));
    if let Some(i) = v.initial {
        sv.push_attribute(("initial", i.as_str()));
    }
    put(w, Event::Start(sv))?;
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
        let st = match start_override {
            Some(o) => format_start(v.ty, o).map_err(|e| InterfaceError::Override { variable: v.name.clone(), error: Box::new(e) })?,
            None => v.start_string()?,
        };
        te.push_attribute(("start", st.as_str()));
    }
    put(w, Event::Empty(te))?;
    end(w, "ScalarVariable")
}

fn fmt_bound(ty: VarType, x: f64) -> String {
    match ty {
        VarType::Integer => format!("{}", x as i64),
        _ => format_real(x),
    }
}

fn bool_str(b: bool) -> &'static str {
    if b {
        "true"
    } else {
        "false"
    }
}

/// A ModelStructure `dependencies` attribute: the 1-based indices "ordered according to size,
/// starting with the smallest index" (FMI 2.0 section 2.2.8), each once, space separated.
pub fn dependency_list(indices: impl IntoIterator<Item = usize>) -> String {
    let mut v: Vec<usize> = indices.into_iter().collect();
    v.sort_unstable();
    v.dedup();
    v.iter().map(|i| i.to_string()).collect::<Vec<_>>().join(" ")
}
