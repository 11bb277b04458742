//! SSP 1.0 archives of a coupled system (`maglev ssp`).
//!
//! An archive (a zip) holds:
//! - `SystemStructure.ssd`: one `ssd:System` with a `ssd:Component` per FMU
//!   (`source="resources/<Model>.fmu"`), its connectors typed (`ssc:Real unit=…`,
//!   `ssc:Integer`, `ssc:Boolean`) with the units declared in `ssd:Units`, the connections,
//!   and `ssd:DefaultExperiment` (start, stop and, as an OSP annotation libcosim reads, the
//!   fixed step);
//! - `resources/<Model>.fmu`: the packaged FMUs, unchanged;
//! - `resources/<component>.ssv`: the parameter set, one `ssv:ParameterSet` per component
//!   (bound to it by `ssd:ParameterBinding source=…`), typed values, names relative to the
//!   component (as SSP 1.0 and libcosim read them).
//!
//! Connectors are declared for the connected variables and a few outputs worth recording,
//! never for an unconnected input: fmpy's `simulate_ssp` sets every input connector from its
//! connection on each step (and to 0 on the first), which would override the FMU's start
//! value. Readers: `fmpy.ssp.simulation.simulate_ssp` (validates against the SSP 1.0 schema;
//! it applies a parameter set only when given one) and
//! `libcosimpy.CosimExecution.from_ssp_file` (applies the first parameter set of every
//! component).

use crate::coupled::{interface, SystemError, SystemSpec};
use fmi2_interface::VarType;
use quick_xml::events::{BytesDecl, BytesEnd, BytesStart, Event};
use quick_xml::Writer;
use std::collections::BTreeSet;
use std::io::Write;
use std::path::{Path, PathBuf};

/// What can go wrong writing an SSP archive: the system refused, a parameter or unit that
/// SSP cannot carry, the packaged FMUs missing, or the files not written.
#[derive(Debug, thiserror::Error)]
pub enum SspError {
    /// The system description (models, variables, connections) is refused.
    #[error(transparent)]
    System(#[from] SystemError),
    #[error("connection '{0}'")]
    Connection(String),
    #[error("unit '{0}' is not declared by any component")]
    UndeclaredUnit(String),
    #[error("no component '{0}'")]
    NoComponent(String),
    #[error("{component}: {model} has no variable '{var}'")]
    NoVariable { component: String, model: String, var: String },
    #[error("{component}.{var} = {value}: an Integer parameter needs a whole number")]
    NotWhole { component: String, var: String, value: f64 },
    #[error("{component}.{var}: String parameters are not supported")]
    StringParameter { component: String, var: String },
    /// A part of the system `maglev ssp` writes that this build does not have.
    #[error("no {0}")]
    Missing(&'static str),
    #[error("{}: {error} (package the FMUs first: maglev fmu)", path.display())]
    Fmu { path: PathBuf, error: std::io::Error },
    /// Writing the XML.
    #[error("{0}")]
    Xml(std::io::Error),
    #[error("{0}")]
    Utf8(std::string::FromUtf8Error),
    #[error("{}: {error}", path.display())]
    Io { path: PathBuf, error: std::io::Error },
    #[error("{}: {error}", path.display())]
    Zip { path: PathBuf, error: zip::result::ZipError },
}

type Result<T, E = SspError> = std::result::Result<T, E>;

const NS_SSD: &str = "http://ssp-standard.org/SSP1/SystemStructureDescription";
const NS_SSC: &str = "http://ssp-standard.org/SSP1/SystemStructureCommon";
const NS_SSV: &str = "http://ssp-standard.org/SSP1/SystemStructureParameterValues";
const NS_OSP: &str = "http://opensimulationplatform.com/SSP/OSPAnnotations";

/// Outputs declared as connectors (for recording) besides the connected ones.
const RECORDED_OUTPUTS: &[(&str, &str)] = &[
    ("MaglevPlant", "z_track"),
    ("MaglevPlant", "F_load"),
    ("MaglevPlant", "contact"),
    ("GuidewayBeam", "z_mid"),
    ("GuidewayBeam", "x_load"),
];

/// A number as SSP writes it (`xs:double`: shortest text that reads back exactly).
fn real_text(x: f64) -> String {
    format!("{x:?}")
}

fn type_name(t: VarType) -> &'static str {
    match t {
        VarType::Real => "Real",
        VarType::Integer => "Integer",
        VarType::Boolean => "Boolean",
        VarType::String => "String",
    }
}

type Xml = Writer<Vec<u8>>;

fn x<T>(r: Result<T, std::io::Error>) -> Result<T> {
    r.map_err(SspError::Xml)
}

fn start(w: &mut Xml, name: &str, attrs: &[(&str, &str)]) -> Result<()> {
    let mut e = BytesStart::new(name);
    for a in attrs {
        e.push_attribute(*a);
    }
    x(w.write_event(Event::Start(e)))
}

fn empty(w: &mut Xml, name: &str, attrs: &[(&str, &str)]) -> Result<()> {
    let mut e = BytesStart::new(name);
    for a in attrs {
        e.push_attribute(*a);
    }
    x(w.write_event(Event::Empty(e)))
}

fn end(w: &mut Xml, name: &str) -> Result<()> {
    x(w.write_event(Event::End(BytesEnd::new(name))))
}

fn new_writer() -> Result<Xml> {
    let mut w = Writer::new_with_indent(Vec::new(), b' ', 2);
    x(w.write_event(Event::Decl(BytesDecl::new("1.0", Some("UTF-8"), None))))?;
    Ok(w)
}

fn finish(w: Xml) -> Result<String> {
    let mut s = String::from_utf8(w.into_inner()).map_err(SspError::Utf8)?;
    s.push('\n');
    Ok(s)
}

/// `SystemStructure.ssd` of a system.
pub fn ssd(spec: &SystemSpec) -> Result<String> {
    spec.validate()?;
    let mut w = new_writer()?;
    let generation = format!("maglev-fmu {}", env!("CARGO_PKG_VERSION"));
    start(
        &mut w,
        "ssd:SystemStructureDescription",
        &[
            ("xmlns:ssd", NS_SSD),
            ("xmlns:ssc", NS_SSC),
            ("xmlns:ssv", NS_SSV),
            ("xmlns:osp", NS_OSP),
            ("version", "1.0"),
            ("name", &spec.name),
            ("generationTool", &generation),
        ],
    )?;
    start(&mut w, "ssd:System", &[("name", &spec.name), ("description", &spec.description)])?;
    start(&mut w, "ssd:Elements", &[])?;
    let mut units = BTreeSet::new();
    for c in &spec.components {
        let iface = interface(&c.model)?;
        let source = format!("resources/{}.fmu", c.model);
        start(
            &mut w,
            "ssd:Component",
            &[("name", &c.name), ("type", "application/x-fmu-sharedlibrary"), ("source", &source), ("implementation", "CoSimulation")],
        )?;
        // Connectors: connected variables, then outputs worth recording, in table order.
        let connected = |v: &str| spec.connections.iter().any(|(a, b)| a == &format!("{}.{v}", c.name) || b == &format!("{}.{v}", c.name));
        let recorded = |v: &str| RECORDED_OUTPUTS.contains(&(c.model.as_str(), v));
        let vars: Vec<_> = iface
            .variables
            .iter()
            .filter(|v| connected(&v.name) || (recorded(&v.name) && v.causality == fmi2_interface::Causality::Output))
            .collect();
        if !vars.is_empty() {
            start(&mut w, "ssd:Connectors", &[])?;
            for v in vars {
                start(&mut w, "ssd:Connector", &[("name", &v.name), ("kind", v.causality.as_str())])?;
                let ty = format!("ssc:{}", type_name(v.ty));
                match (&v.unit, v.ty) {
                    (Some(u), VarType::Real) => {
                        units.insert(u.clone());
                        empty(&mut w, &ty, &[("unit", u)])?;
                    }
                    _ => empty(&mut w, &ty, &[])?,
                }
                end(&mut w, "ssd:Connector")?;
            }
            end(&mut w, "ssd:Connectors")?;
        }
        if !c.params.is_empty() {
            start(&mut w, "ssd:ParameterBindings", &[])?;
            empty(
                &mut w,
                "ssd:ParameterBinding",
                &[("type", "application/x-ssp-parameter-set"), ("source", &format!("resources/{}.ssv", c.name))],
            )?;
            end(&mut w, "ssd:ParameterBindings")?;
        }
        end(&mut w, "ssd:Component")?;
    }
    end(&mut w, "ssd:Elements")?;
    start(&mut w, "ssd:Connections", &[])?;
    for (a, b) in &spec.connections {
        let (ae, ac) = a.split_once('.').ok_or_else(|| SspError::Connection(a.clone()))?;
        let (be, bc) = b.split_once('.').ok_or_else(|| SspError::Connection(b.clone()))?;
        empty(&mut w, "ssd:Connection", &[("startElement", ae), ("startConnector", ac), ("endElement", be), ("endConnector", bc)])?;
    }
    end(&mut w, "ssd:Connections")?;
    end(&mut w, "ssd:System")?;
    // Units of the typed connectors, from the FMUs' unit definitions.
    if !units.is_empty() {
        start(&mut w, "ssd:Units", &[])?;
        for u in &units {
            let def = spec
                .components
                .iter()
                .filter_map(|c| interface(&c.model).ok())
                .find_map(|i| i.units.iter().find(|x| &x.name == u).cloned())
                .ok_or_else(|| SspError::UndeclaredUnit(u.to_string()))?;
            start(&mut w, "ssc:Unit", &[("name", u)])?;
            let exps = [
                ("kg", def.kg),
                ("m", def.m),
                ("s", def.s),
                ("A", def.a),
                ("K", def.k),
                ("mol", def.mol),
                ("cd", def.cd),
                ("rad", def.rad),
            ];
            let texts: Vec<(&str, String)> = exps.iter().filter(|(_, e)| *e != 0).map(|(n, e)| (*n, e.to_string())).collect();
            let attrs: Vec<(&str, &str)> = texts.iter().map(|(n, e)| (*n, e.as_str())).collect();
            empty(&mut w, "ssc:BaseUnit", &attrs)?;
            end(&mut w, "ssc:Unit")?;
        }
        end(&mut w, "ssd:Units")?;
    }
    start(&mut w, "ssd:DefaultExperiment", &[("startTime", "0.0"), ("stopTime", &real_text(spec.t_end))])?;
    start(&mut w, "ssd:Annotations", &[])?;
    start(&mut w, "ssc:Annotation", &[("type", "com.opensimulationplatform")])?;
    start(&mut w, "osp:Algorithm", &[])?;
    empty(&mut w, "osp:FixedStepAlgorithm", &[("baseStepSize", &real_text(spec.h))])?;
    end(&mut w, "osp:Algorithm")?;
    end(&mut w, "ssc:Annotation")?;
    end(&mut w, "ssd:Annotations")?;
    end(&mut w, "ssd:DefaultExperiment")?;
    end(&mut w, "ssd:SystemStructureDescription")?;
    finish(w)
}

/// `resources/<component>.ssv`: the component's parameters, typed by its interface table.
pub fn ssv(spec: &SystemSpec, component: &str) -> Result<String> {
    let c = spec.component(component).ok_or_else(|| SspError::NoComponent(component.to_string()))?;
    let iface = interface(&c.model)?;
    let mut w = new_writer()?;
    start(&mut w, "ssv:ParameterSet", &[("xmlns:ssv", NS_SSV), ("xmlns:ssc", NS_SSC), ("version", "1.0"), ("name", &spec.name)])?;
    start(&mut w, "ssv:Parameters", &[])?;
    for (k, val) in &c.params {
        let v = iface.variables.iter().find(|x| &x.name == k).ok_or_else(|| SspError::NoVariable {
            component: c.name.clone(),
            model: c.model.clone(),
            var: k.clone(),
        })?;
        let text = match v.ty {
            VarType::Real => real_text(*val),
            VarType::Integer => {
                if val.fract() != 0.0 {
                    return Err(SspError::NotWhole { component: c.name.clone(), var: k.clone(), value: *val });
                }
                format!("{}", *val as i64)
            }
            VarType::Boolean => (if *val != 0.0 { "true" } else { "false" }).to_string(),
            VarType::String => return Err(SspError::StringParameter { component: c.name.clone(), var: k.clone() }),
        };
        start(&mut w, "ssv:Parameter", &[("name", k)])?;
        empty(&mut w, &format!("ssv:{}", type_name(v.ty)), &[("value", &text)])?;
        end(&mut w, "ssv:Parameter")?;
    }
    end(&mut w, "ssv:Parameters")?;
    end(&mut w, "ssv:ParameterSet")?;
    finish(w)
}

/// Write the archive `out` for `spec`, taking the FMUs from `fmu_dir`.
pub fn write(spec: &SystemSpec, fmu_dir: &Path, out: &Path) -> Result<()> {
    let ssd_text = ssd(spec)?;
    let mut models: Vec<&str> = spec.components.iter().map(|c| c.model.as_str()).collect();
    models.sort();
    models.dedup();
    let mut fmus = Vec::new();
    for m in models {
        let p = fmu_dir.join(format!("{m}.fmu"));
        let bytes = std::fs::read(&p).map_err(|error| SspError::Fmu { path: p.clone(), error })?;
        fmus.push((m, bytes));
    }
    if let Some(d) = out.parent() {
        if !d.as_os_str().is_empty() {
            std::fs::create_dir_all(d).map_err(|error| SspError::Io { path: d.to_path_buf(), error })?;
        }
    }
    let tmp = out.with_extension(format!("ssp.{}.part", std::process::id()));
    let file = std::fs::File::create(&tmp).map_err(|error| SspError::Io { path: tmp.clone(), error })?;
    let mut zip = zip::ZipWriter::new(file);
    let opts = zip::write::SimpleFileOptions::default().compression_method(zip::CompressionMethod::Deflated).unix_permissions(0o644);
    let z = |error: zip::result::ZipError| SspError::Zip { path: tmp.clone(), error };
    let io = |error: std::io::Error| SspError::Io { path: tmp.clone(), error };
    zip.start_file("SystemStructure.ssd", opts).map_err(z)?;
    zip.write_all(ssd_text.as_bytes()).map_err(io)?;
    for (m, bytes) in &fmus {
        // FMUs are zips already: store them.
        zip.start_file(format!("resources/{m}.fmu"), opts.compression_method(zip::CompressionMethod::Stored)).map_err(z)?;
        zip.write_all(bytes).map_err(io)?;
    }
    for c in &spec.components {
        if !c.params.is_empty() {
            zip.start_file(format!("resources/{}.ssv", c.name), opts).map_err(z)?;
            zip.write_all(ssv(spec, &c.name)?.as_bytes()).map_err(io)?;
        }
    }
    zip.finish().map_err(z)?;
    std::fs::rename(&tmp, out).map_err(|error| SspError::Io { path: out.to_path_buf(), error })
}

/// The plant + controller system `maglev ssp` writes: the spring-rig lift from the skids
/// (scenario `lift-elastic`) with levitation switched on at `t_on` = 10 ms, so that a master
/// sending zeros on its first step (fmpy) sees the true values.
pub fn plant_controller_system() -> Result<SystemSpec> {
    let base = crate::scenarios::find("lift-elastic").ok_or(SspError::Missing("lift-elastic scenario"))?;
    let mut s = SystemSpec::from_scenario(base);
    s.name = "maglev-lift".into();
    s.description = "Seed-000 spring rig (k_t = 20000 N/m): the magnet lifts off its skids at 8 mm to 5 mm, levitation switched on at t = 10 ms (feedback linearization)".into();
    s.component_mut("controller").ok_or(SspError::Missing("controller"))?.set("t_on", crate::crossing::T_ON);
    Ok(s)
}
