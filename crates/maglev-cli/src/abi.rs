//! Any packaged `.fmu` driven through its C ABI, knowing nothing but its
//! `modelDescription.xml`: the benchmark (`maglev bench`), the memory-check driver
//! (`fmu_driver`) and the fuzz and fault tests use this, so that every FMU in `target/fmu`
//! (those of other branches included) is covered without naming it.
//!
//! The XML is read here with quick-xml, independently of the interface tables that
//! generated it and of the `fmi` crate's schema (which drops `min`/`max`); the shared
//! library is unpacked and `dlopen`ed by the `fmi` crate (`Fmi2Import::binding`).

use fmi::fmi2::binding as b;
use fmi::fmi2::import::Fmi2Import;
use fmi::traits::FmiImport;
use quick_xml::events::Event;
use std::ffi::CString;
use std::path::{Path, PathBuf};
use std::ptr::null_mut;

/// A modelDescription.xml refused: not XML, or missing or breaking what FMI 2.0
/// Co-Simulation requires (the message says which element).
#[derive(Debug, thiserror::Error)]
pub enum DescriptionError {
    #[error("modelDescription.xml: {0}")]
    Xml(quick_xml::Error),
    /// An attribute that does not parse (quick-xml's message).
    #[error("{0}")]
    Attribute(String),
    /// An element or attribute missing or invalid, in words.
    #[error("{0}")]
    Invalid(String),
}

/// What can go wrong loading a packaged FMU through its C ABI or calling it.
#[derive(Debug, thiserror::Error)]
pub enum AbiError {
    #[error("{}: {error}", path.display())]
    Load { path: PathBuf, error: fmi::Error },
    #[error("{}: {error}", path.display())]
    Read { path: PathBuf, error: std::io::Error },
    #[error("{}: {error}", path.display())]
    Description { path: PathBuf, error: DescriptionError },
    #[error("{}: cannot load binaries/linux64/{model_identifier}.so: {error}", path.display())]
    Library { path: PathBuf, model_identifier: String, error: fmi::Error },
    /// A name, GUID or URI with a NUL byte.
    #[error("{0}")]
    Nul(std::ffi::NulError),
    /// `id`: the FMU's model identifier.
    #[error("{0}: fmi2Instantiate returned NULL")]
    Instantiate(String),
    #[error("{id}: {what} returned status {status}")]
    Status { id: String, what: String, status: b::fmi2Status },
    #[error("{id}: no variable '{name}'")]
    NoVariable { id: String, name: String },
    #[error("{0} is a String")]
    StringVariable(String),
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Ty {
    Real,
    Integer,
    Boolean,
    String,
    Enumeration,
}

// The causality/variability/initial enums of the export layer, read back from the XML.
pub use fmi2_export::{Causality, Initial, Variability};

/// One `ScalarVariable` of a modelDescription.xml.
#[derive(Debug, Clone)]
pub struct Var {
    pub name: String,
    pub vr: u32,
    pub ty: Ty,
    pub causality: Causality,
    pub variability: Variability,
    /// As written in the XML (None: the default of FMI 2.0 table 2.2.7 applies).
    pub initial_attr: Option<Initial>,
    /// The start attribute as text.
    pub start: Option<String>,
    pub min: Option<f64>,
    pub max: Option<f64>,
}

impl Var {
    /// `initial` with the defaults of FMI 2.0 section 2.2.7 (None where it is not defined:
    /// inputs and the independent variable).
    pub fn initial(&self) -> Option<Initial> {
        if self.initial_attr.is_some() {
            return self.initial_attr;
        }
        use Causality as C;
        use Variability as V;
        match (self.causality, self.variability) {
            (_, V::Constant) => Some(Initial::Exact),
            (C::Parameter, _) => Some(Initial::Exact),
            (C::CalculatedParameter, _) => Some(Initial::Calculated),
            (C::Output | C::Local, _) => Some(Initial::Calculated),
            (C::Input | C::Independent, _) => None,
        }
    }

    pub fn start_f64(&self) -> Option<f64> {
        self.start.as_deref().and_then(|s| s.trim().parse().ok())
    }
    pub fn start_i32(&self) -> Option<i32> {
        self.start.as_deref().and_then(|s| s.trim().parse().ok())
    }
    pub fn start_bool(&self) -> Option<bool> {
        match self.start.as_deref().map(str::trim) {
            Some("true" | "1") => Some(true),
            Some("false" | "0") => Some(false),
            _ => None,
        }
    }
}

/// What a master needs from a modelDescription.xml.
#[derive(Debug, Clone, Default)]
pub struct Description {
    pub model_name: String,
    pub guid: String,
    /// Co-Simulation model identifier.
    pub model_identifier: String,
    pub can_get_and_set_fmu_state: bool,
    pub can_serialize_fmu_state: bool,
    pub provides_directional_derivative: bool,
    pub can_interpolate_inputs: bool,
    pub max_output_derivative_order: u32,
    pub log_categories: Vec<String>,
    pub default_step: Option<f64>,
    pub variables: Vec<Var>,
    /// ModelStructure: (section, 1-based index, dependencies) of every `<Unknown>`, in XML
    /// order; `None` where the attribute is absent (depends on every known).
    pub unknowns: Vec<(String, usize, Option<Vec<usize>>)>,
}

impl Description {
    pub fn var(&self, name: &str) -> Option<&Var> {
        self.variables.iter().find(|v| v.name == name)
    }
    pub fn by_vr(&self, ty: Ty, vr: u32) -> Option<&Var> {
        self.variables.iter().find(|v| v.vr == vr && v.ty == ty)
    }
    /// Variables of one type and causality, in XML order.
    pub fn select(&self, ty: Ty, causality: Causality) -> Vec<&Var> {
        self.variables.iter().filter(|v| v.ty == ty && v.causality == causality).collect()
    }
}

fn attrs(e: &quick_xml::events::BytesStart) -> Result<Vec<(String, String)>, DescriptionError> {
    let mut out = Vec::new();
    for a in e.attributes() {
        let a = a.map_err(|e| DescriptionError::Attribute(e.to_string()))?;
        let k = String::from_utf8_lossy(a.key.as_ref()).into_owned();
        let v = a.unescape_value().map_err(|e| DescriptionError::Attribute(e.to_string()))?.into_owned();
        out.push((k, v));
    }
    Ok(out)
}

fn get<'a>(a: &'a [(String, String)], k: &str) -> Option<&'a str> {
    a.iter().find(|(n, _)| n == k).map(|(_, v)| v.as_str())
}

/// Parse a modelDescription.xml (FMI 2.0, Co-Simulation).
pub fn parse_model_description(xml: &str) -> Result<Description, DescriptionError> {
    let invalid = |m: &str| DescriptionError::Invalid(m.to_string());
    let mut r = quick_xml::Reader::from_str(xml);
    let mut d = Description::default();
    let mut in_log_categories = false;
    let mut current: Option<Var> = None;
    let mut section = String::new();
    loop {
        let ev = r.read_event().map_err(DescriptionError::Xml)?;
        let (e, empty) = match &ev {
            Event::Start(e) => (e, false),
            Event::Empty(e) => (e, true),
            Event::End(e) => {
                match e.name().as_ref() {
                    b"ScalarVariable" => {
                        if let Some(v) = current.take() {
                            d.variables.push(v);
                        }
                    }
                    b"LogCategories" => in_log_categories = false,
                    _ => {}
                }
                continue;
            }
            Event::Eof => break,
            _ => continue,
        };
        let a = attrs(e)?;
        match e.name().as_ref() {
            b"fmiModelDescription" => {
                d.model_name = get(&a, "modelName").unwrap_or_default().to_string();
                d.guid = get(&a, "guid").ok_or_else(|| invalid("modelDescription.xml: no guid"))?.to_string();
            }
            b"CoSimulation" => {
                let flag = |k: &str| get(&a, k) == Some("true");
                d.model_identifier = get(&a, "modelIdentifier").ok_or_else(|| invalid("CoSimulation without modelIdentifier"))?.to_string();
                d.can_get_and_set_fmu_state = flag("canGetAndSetFMUstate");
                d.can_serialize_fmu_state = flag("canSerializeFMUstate");
                d.provides_directional_derivative = flag("providesDirectionalDerivative");
                d.can_interpolate_inputs = flag("canInterpolateInputs");
                d.max_output_derivative_order = get(&a, "maxOutputDerivativeOrder").and_then(|s| s.parse().ok()).unwrap_or(0);
            }
            b"LogCategories" => in_log_categories = !empty,
            b"Category" if in_log_categories => {
                if let Some(n) = get(&a, "name") {
                    d.log_categories.push(n.to_string());
                }
            }
            b"DefaultExperiment" => d.default_step = get(&a, "stepSize").and_then(|s| s.parse().ok()),
            tag @ (b"Outputs" | b"Derivatives" | b"InitialUnknowns") => section = String::from_utf8_lossy(tag).into_owned(),
            b"Unknown" => {
                let index = get(&a, "index")
                    .and_then(|s| s.parse().ok())
                    .ok_or_else(|| invalid(&format!("ModelStructure/{section}: Unknown without a valid index")))?;
                let deps = match get(&a, "dependencies") {
                    None => None,
                    Some(list) => Some(
                        list.split_whitespace()
                            .map(|t| {
                                t.parse::<usize>().map_err(|_| {
                                    invalid(&format!("ModelStructure/{section}: Unknown {index}: dependency '{t}' is not an index"))
                                })
                            })
                            .collect::<Result<Vec<_>, _>>()?,
                    ),
                };
                d.unknowns.push((section.clone(), index, deps));
            }
            b"ScalarVariable" => {
                let causality = match get(&a, "causality").unwrap_or("local") {
                    "parameter" => Causality::Parameter,
                    "calculatedParameter" => Causality::CalculatedParameter,
                    "input" => Causality::Input,
                    "output" => Causality::Output,
                    "independent" => Causality::Independent,
                    _ => Causality::Local,
                };
                let variability = match get(&a, "variability").unwrap_or("continuous") {
                    "constant" => Variability::Constant,
                    "fixed" => Variability::Fixed,
                    "tunable" => Variability::Tunable,
                    "discrete" => Variability::Discrete,
                    _ => Variability::Continuous,
                };
                let initial_attr = match get(&a, "initial") {
                    Some("exact") => Some(Initial::Exact),
                    Some("approx") => Some(Initial::Approx),
                    Some("calculated") => Some(Initial::Calculated),
                    _ => None,
                };
                let name = get(&a, "name").ok_or_else(|| invalid("ScalarVariable without name"))?.to_string();
                let vr = get(&a, "valueReference")
                    .and_then(|s| s.parse().ok())
                    .ok_or_else(|| invalid(&format!("{name}: bad valueReference")))?;
                current = Some(Var { name, vr, ty: Ty::Real, causality, variability, initial_attr, start: None, min: None, max: None });
            }
            tag @ (b"Real" | b"Integer" | b"Boolean" | b"String" | b"Enumeration") => {
                if let Some(v) = current.as_mut() {
                    v.ty = match tag {
                        b"Real" => Ty::Real,
                        b"Integer" => Ty::Integer,
                        b"Boolean" => Ty::Boolean,
                        b"String" => Ty::String,
                        _ => Ty::Enumeration,
                    };
                    v.start = get(&a, "start").map(str::to_string);
                    v.min = get(&a, "min").and_then(|s| s.parse().ok());
                    v.max = get(&a, "max").and_then(|s| s.parse().ok());
                }
            }
            _ => {}
        }
    }
    if d.model_identifier.is_empty() {
        return Err(invalid("modelDescription.xml has no CoSimulation element"));
    }
    check_model_structure(&d)?;
    Ok(d)
}

/// The schema's rules for ModelStructure (FMI 2.0 section 2.2.8): every index names a
/// variable, and a `dependencies` list is "ordered according to size, starting with the
/// smallest index" (strictly ascending: an index twice is not a list ordered by size either).
fn check_model_structure(d: &Description) -> Result<(), DescriptionError> {
    let n = d.variables.len();
    for (section, index, deps) in &d.unknowns {
        let at = || format!("modelDescription.xml: ModelStructure/{section}/Unknown index {index}");
        if *index == 0 || *index > n {
            return Err(DescriptionError::Invalid(format!("{}: there are {n} variables", at())));
        }
        for (k, &j) in deps.iter().flatten().enumerate() {
            if j == 0 || j > n {
                return Err(DescriptionError::Invalid(format!("{}: dependency {j} names no variable (there are {n})", at())));
            }
            if k > 0 && deps.as_ref().is_some_and(|l| l[k - 1] >= j) {
                let deps = deps.as_ref().unwrap();
                return Err(DescriptionError::Invalid(format!("{}: dependencies {deps:?} are not in ascending index order", at())));
            }
        }
    }
    Ok(())
}

/// Every `.fmu` in `dir`, sorted by file name.
pub fn packaged_fmus(dir: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .map(|rd| rd.flatten().map(|e| e.path()).filter(|p| p.extension().is_some_and(|e| e == "fmu")).collect())
        .unwrap_or_default();
    v.sort();
    v
}

/// An unpacked FMU with its shared library loaded.
pub struct Loaded {
    pub path: PathBuf,
    pub md: Description,
    pub guid: CString,
    /// `file://` URI of the unpacked `resources/` directory.
    pub resource_uri: CString,
    pub b: b::Fmi2Binding,
    // Keeps the unpacked directory (and so the resources) alive as long as the library.
    _import: Fmi2Import,
}

impl Loaded {
    pub fn id(&self) -> &str {
        &self.md.model_identifier
    }
}

/// Unpack `path` into a fresh temporary directory and `dlopen` its binary (a separate copy
/// of the library for every call, since the path differs).
pub fn load(path: &Path) -> Result<Loaded, AbiError> {
    let import: Fmi2Import = fmi::import::from_path(path).map_err(|error| AbiError::Load { path: path.to_path_buf(), error })?;
    let xml_path = import.archive_path().join("modelDescription.xml");
    let xml = std::fs::read_to_string(&xml_path).map_err(|error| AbiError::Read { path: xml_path.clone(), error })?;
    let md = parse_model_description(&xml).map_err(|error| AbiError::Description { path: path.to_path_buf(), error })?;
    let b = import.binding(&md.model_identifier).map_err(|error| AbiError::Library {
        path: path.to_path_buf(),
        model_identifier: md.model_identifier.clone(),
        error,
    })?;
    let resource_uri = CString::new(import.canonical_resource_path_string()).map_err(AbiError::Nul)?;
    let guid = CString::new(md.guid.clone()).map_err(AbiError::Nul)?;
    Ok(Loaded { path: path.to_path_buf(), md, guid, resource_uri, b, _import: import })
}

/// Callback functions with the `fmi` crate's logger (messages reach the `log` crate with the
/// instance name as target).
pub fn callbacks() -> Box<b::fmi2CallbackFunctions> {
    Box::new(b::fmi2CallbackFunctions {
        logger: Some(b::logger::callback_logger_handler),
        allocateMemory: Some(libc::calloc),
        freeMemory: Some(libc::free),
        stepFinished: None,
        componentEnvironment: null_mut(),
    })
}

pub const OK: b::fmi2Status = b::fmi2Status_fmi2OK;
pub const WARNING: b::fmi2Status = b::fmi2Status_fmi2Warning;
pub const DISCARD: b::fmi2Status = b::fmi2Status_fmi2Discard;
pub const ERROR: b::fmi2Status = b::fmi2Status_fmi2Error;
pub const FATAL: b::fmi2Status = b::fmi2Status_fmi2Fatal;

/// One Co-Simulation instance of a [`Loaded`] FMU: thin wrappers returning the raw status.
pub struct Slave<'a> {
    pub lib: &'a Loaded,
    pub c: b::fmi2Component,
    pub name: CString,
    _cb: Box<b::fmi2CallbackFunctions>,
}

impl Drop for Slave<'_> {
    fn drop(&mut self) {
        if !self.c.is_null() {
            unsafe { self.lib.b.fmi2FreeInstance(self.c) };
        }
    }
}

impl<'a> Slave<'a> {
    pub fn new(lib: &'a Loaded, name: &str, logging_on: bool) -> Result<Slave<'a>, AbiError> {
        let cb = callbacks();
        let cname = CString::new(name).map_err(AbiError::Nul)?;
        let c = unsafe {
            lib.b.fmi2Instantiate(
                cname.as_ptr(),
                b::fmi2Type_fmi2CoSimulation,
                lib.guid.as_ptr(),
                lib.resource_uri.as_ptr(),
                &*cb,
                0,
                logging_on as i32,
            )
        };
        if c.is_null() {
            return Err(AbiError::Instantiate(lib.id().to_string()));
        }
        Ok(Slave { lib, c, name: cname, _cb: cb })
    }

    fn check(&self, s: b::fmi2Status, what: &str) -> Result<(), AbiError> {
        if s == OK {
            Ok(())
        } else {
            Err(AbiError::Status { id: self.lib.id().to_string(), what: what.to_string(), status: s })
        }
    }

    fn no_variable(&self, name: &str) -> AbiError {
        AbiError::NoVariable { id: self.lib.id().to_string(), name: name.to_string() }
    }

    /// setupExperiment(start, no stop), enter and exit initialization mode.
    pub fn initialize(&self, start: f64) -> Result<(), AbiError> {
        unsafe {
            self.check(self.lib.b.fmi2SetupExperiment(self.c, 0, 0.0, start, 0, 0.0), "fmi2SetupExperiment")?;
            self.check(self.lib.b.fmi2EnterInitializationMode(self.c), "fmi2EnterInitializationMode")?;
            self.check(self.lib.b.fmi2ExitInitializationMode(self.c), "fmi2ExitInitializationMode")
        }
    }

    #[inline]
    pub fn set_real(&self, vr: &[u32], v: &[f64]) -> b::fmi2Status {
        debug_assert_eq!(vr.len(), v.len());
        unsafe { self.lib.b.fmi2SetReal(self.c, vr.as_ptr(), vr.len(), v.as_ptr()) }
    }

    #[inline]
    pub fn get_real(&self, vr: &[u32], v: &mut [f64]) -> b::fmi2Status {
        debug_assert_eq!(vr.len(), v.len());
        unsafe { self.lib.b.fmi2GetReal(self.c, vr.as_ptr(), vr.len(), v.as_mut_ptr()) }
    }

    #[inline]
    pub fn do_step(&self, t: f64, h: f64) -> b::fmi2Status {
        unsafe { self.lib.b.fmi2DoStep(self.c, t, h, 1) }
    }

    pub fn real(&self, name: &str) -> Result<f64, AbiError> {
        let v = self.lib.md.var(name).ok_or_else(|| self.no_variable(name))?;
        let mut x = [0.0];
        self.check(self.get_real(&[v.vr], &mut x), &format!("fmi2GetReal({name})"))?;
        Ok(x[0])
    }

    pub fn set(&self, name: &str, x: f64) -> Result<(), AbiError> {
        let v = self.lib.md.var(name).ok_or_else(|| self.no_variable(name))?;
        let s = unsafe {
            match v.ty {
                Ty::Real => self.lib.b.fmi2SetReal(self.c, &v.vr, 1, &x),
                Ty::Integer | Ty::Enumeration => self.lib.b.fmi2SetInteger(self.c, &v.vr, 1, &(x.round() as i32)),
                Ty::Boolean => self.lib.b.fmi2SetBoolean(self.c, &v.vr, 1, &((x != 0.0) as i32)),
                Ty::String => return Err(AbiError::StringVariable(name.to_string())),
            }
        };
        self.check(s, &format!("fmi2Set({name} = {x})"))
    }

    pub fn integer(&self, name: &str) -> Result<i32, AbiError> {
        let v = self.lib.md.var(name).ok_or_else(|| self.no_variable(name))?;
        let mut x = [0];
        self.check(unsafe { self.lib.b.fmi2GetInteger(self.c, &v.vr, 1, x.as_mut_ptr()) }, &format!("fmi2GetInteger({name})"))?;
        Ok(x[0])
    }
}
