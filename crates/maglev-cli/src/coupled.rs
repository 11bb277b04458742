//! Coupled systems of the packaged FMUs, described once: plant + controller, optionally with
//! an external guideway (`GuidewayBeam`). A [`SystemSpec`] runs in the built-in master and is
//! what `maglev ssp` writes as an SSP archive, so that both run the same components,
//! parameters and connections.
//!
//! Wiring an external guideway (the plant's `track_model = 2`):
//! `plant.F_load → beam.F`, `beam.z_load → plant.z_track_in`, `beam.v_load → plant.v_track_in`,
//! `beam.a_load → plant.a_track_in`. None of them has direct feedthrough (ModelStructure says so), so any ordering works
//! without an algebraic loop. In initialization mode they are exchanged in that order, before
//! the plant's sensor outputs go to the controller: the girder deflects statically under the
//! plant's initial load, and the plant takes that deflection as its initial track position.
//!
//! Where the external track differs from the internal one (`track_model = 1`): the equations
//! are the same (one girder mode at the magnet is eq 14, see [`maglev_fmu::physics::beam`]), but
//! over a communication step `h` the girder sees the plant's load held at its value at the
//! step's start (a lag of about `h/2`, first order in `h`), and the plant sees the girder's
//! motion extrapolated linearly from the step's start (second order in `h`). That is the
//! coupling error [`coupling_error`] measures. (In contact the internal model moves magnet
//! and track together; the external girder gets the magnet's weight but not its inertia.)

use crate::master::{MasterError, Ordering, System, Table};
use crate::scenarios::{self, Scenario, Stimulus};
use maglev_fmu::models::ALL;
use maglev_fmu::physics::track::{beam_mode_frequency, beam_mode_shape};
use std::path::Path;

/// One FMU instance of a system: its instance name, model identifier and parameters (set
/// in order; a later value of the same parameter replaces an earlier one).
#[derive(Debug, Clone, PartialEq)]
pub struct Component {
    pub name: String,
    pub model: String,
    pub params: Vec<(String, f64)>,
}

impl Component {
    pub fn new(name: &str, model: &str) -> Component {
        Component { name: name.into(), model: model.into(), params: Vec::new() }
    }

    /// Set (or replace) a parameter.
    pub fn set(&mut self, name: &str, value: f64) {
        match self.params.iter_mut().find(|(n, _)| n == name) {
            Some(p) => p.1 = value,
            None => self.params.push((name.into(), value)),
        }
    }

    pub fn get(&self, name: &str) -> Option<f64> {
        self.params.iter().find(|(n, _)| n == name).map(|p| p.1)
    }
}

/// Components, parameters, connections (`"a.out" → "b.in"`, exchanged in this order) and the
/// default experiment of a coupled system.
#[derive(Debug, Clone, PartialEq)]
pub struct SystemSpec {
    pub name: String,
    pub description: String,
    pub components: Vec<Component>,
    pub connections: Vec<(String, String)>,
    pub t_end: f64,
    pub h: f64,
}

/// What can be wrong with a coupled system: its description (models, variables,
/// connections, steps), its FMUs, the master's calls, or the comparison of two runs.
#[derive(Debug, thiserror::Error)]
pub enum SystemError {
    #[error("unknown model '{0}'")]
    UnknownModel(String),
    #[error(transparent)]
    Interface(#[from] fmi2_interface::InterfaceError),
    #[error("'{0}': expected component.variable")]
    NotDotted(String),
    #[error("'{dotted}': no component '{component}'")]
    NoComponent { dotted: String, component: String },
    #[error("'{dotted}': {model} has no variable '{var}'")]
    NoConnector { dotted: String, model: String, var: String },
    #[error("{component}: {model} has no variable '{var}'")]
    NoParameter { component: String, model: String, var: String },
    #[error("{component}.{var} is not a parameter or input")]
    NotParameter { component: String, var: String },
    #[error("connection {from} -> {to}: needs an output to an input")]
    Direction { from: String, to: String },
    #[error("connection {from} -> {to}: types differ")]
    Types { from: String, to: String },
    #[error("need 0 < h < t_end (got h = {h}, t_end = {t_end})")]
    Steps { h: f64, t_end: f64 },
    #[error("{} is missing: run `maglev fmu` first", .0.display())]
    MissingFmu(std::path::PathBuf),
    #[error(transparent)]
    Master(#[from] MasterError),
    #[error("no scenario '{0}'")]
    NoScenario(String),
    #[error("time grids differ ({0} and {1} rows)")]
    TimeGrids(usize, usize),
    #[error("the coupling error compares with the internal one-mode track: the girder needs n_modes = 1 (got {0})")]
    NotOneMode(u32),
}

/// Does model `model` have a variable `var`? (From its interface table.)
pub fn has_variable(model: &str, var: &str) -> bool {
    interface(model).map(|i| i.variables.iter().any(|v| v.name == var)).unwrap_or(false)
}

/// The interface table of a model this project builds.
pub fn interface(model: &str) -> Result<fmi2_interface::Interface, SystemError> {
    let spec = ALL.iter().find(|s| s.model_identifier == model).ok_or_else(|| SystemError::UnknownModel(model.to_string()))?;
    Ok(fmi2_interface::Interface::from_toml(spec.interface_toml)?)
}

/// A simply supported girder as the plant's external track (the parameters of GuidewayBeam).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Girder {
    pub ei: f64,
    pub rho_a: f64,
    pub span: f64,
    pub n_modes: u32,
    pub zeta: f64,
    pub x0: f64,
    pub speed: f64,
    /// GuidewayBeam's `F_hold`: 0 held, 1 extrapolated, 2 interpolated (see
    /// [`maglev_fmu::physics::beam::LoadHold`]).
    pub f_hold: i32,
}

impl Girder {
    /// The seed-000 rig as a girder (GuidewayBeam's defaults): L = 1 m, ρA = 2.66 kg/m,
    /// EI = 20000/π⁴ N m² (ω1 = √(20000/2.66) rad/s), ζ = 0.02, load fixed at L/4, where the
    /// first mode is exactly the plant's default spring rig; `F_hold = 1` (the load
    /// extrapolated, for the built-in master's default Jacobi ordering; GuidewayBeam's own
    /// default is 0, the plain hold).
    pub fn rig(n_modes: u32) -> Girder {
        Girder { ei: 20000.0 / std::f64::consts::PI.powi(4), rho_a: 2.66, span: 1.0, n_modes, zeta: 0.02, x0: 0.25, speed: 0.0, f_hold: 1 }
    }

    pub fn mass(&self) -> f64 {
        self.rho_a * self.span
    }

    /// Eq (10), first mode [rad/s].
    pub fn omega1(&self) -> f64 {
        beam_mode_frequency(1, self.span, self.ei, self.rho_a)
    }

    /// The plant's (and controller's) one-mode track at position `x` with the girder's first
    /// mode: `m2 = ρA L`, `k_t = m2 ω1²`, `phi1 = sin(πx/L)`, `zeta_t = ζ` (eq 14).
    pub fn one_mode_params(&self, x: f64) -> Vec<(&'static str, f64)> {
        let m2 = self.mass();
        vec![("m2", m2), ("k_t", m2 * self.omega1().powi(2)), ("phi1", beam_mode_shape(1, x, self.span)), ("zeta_t", self.zeta)]
    }

    /// GuidewayBeam's parameters.
    pub fn beam_params(&self) -> Vec<(&'static str, f64)> {
        vec![
            ("EI", self.ei),
            ("rhoA", self.rho_a),
            ("L", self.span),
            ("n_modes", self.n_modes as f64),
            ("zeta", self.zeta),
            ("x0", self.x0),
            ("V", self.speed),
            ("F_hold", self.f_hold as f64),
        ]
    }
}

impl SystemSpec {
    /// Plant + controller of a scenario, exactly as `scenarios::build_system` makes them:
    /// shared parameters on every FMU that has them, then the plant's, then the controller's;
    /// connections as `System::auto_connect` makes them for these two FMUs.
    pub fn from_scenario(s: &Scenario) -> SystemSpec {
        let mut plant = Component::new("plant", "MaglevPlant");
        let mut ctrl = Component::new("controller", "LevitationController");
        for (k, v) in s.shared {
            for c in [&mut plant, &mut ctrl] {
                if has_variable(&c.model, k) {
                    c.set(k, *v);
                }
            }
        }
        for (k, v) in s.plant {
            plant.set(k, *v);
        }
        for (k, v) in s.controller {
            ctrl.set(k, *v);
        }
        let connections = [
            ("plant.B", "controller.B"),
            ("plant.a_magnet", "controller.a_magnet"),
            ("plant.gap", "controller.gap"),
            ("plant.v_track", "controller.v_track"),
            ("plant.z_track", "controller.z_track"),
            ("controller.u", "plant.u"),
        ]
        .iter()
        .map(|(a, b)| (a.to_string(), b.to_string()))
        .collect();
        SystemSpec {
            name: s.name.to_string(),
            description: s.description.to_string(),
            components: vec![plant, ctrl],
            connections,
            t_end: s.t_end,
            h: scenarios::H,
        }
    }

    pub fn component(&self, name: &str) -> Option<&Component> {
        self.components.iter().find(|c| c.name == name)
    }

    pub fn component_mut(&mut self, name: &str) -> Option<&mut Component> {
        self.components.iter_mut().find(|c| c.name == name)
    }

    /// Replace the plant's track by the girder: `plant.track_model = 2`, a `beam` component
    /// (added after the plant and before the controller, so that a Gauss–Seidel master steps
    /// plant, girder, controller), and the three guideway connections first.
    pub fn with_girder(mut self, g: &Girder) -> SystemSpec {
        if let Some(p) = self.component_mut("plant") {
            p.set("track_model", 2.0);
        }
        let mut beam = Component::new("beam", "GuidewayBeam");
        for (k, v) in g.beam_params() {
            beam.set(k, v);
        }
        let at = self.components.iter().position(|c| c.name == "plant").map(|i| i + 1).unwrap_or(self.components.len());
        self.components.insert(at, beam);
        let mut conns: Vec<(String, String)> = [
            ("plant.F_load", "beam.F"),
            ("beam.z_load", "plant.z_track_in"),
            ("beam.v_load", "plant.v_track_in"),
            ("beam.a_load", "plant.a_track_in"),
        ]
        .iter()
        .map(|(a, b)| (a.to_string(), b.to_string()))
        .collect();
        conns.append(&mut self.connections);
        self.connections = conns;
        self
    }

    /// Check that every component's model exists and has the parameters and connected
    /// variables named, with the right causalities.
    pub fn validate(&self) -> Result<(), SystemError> {
        use fmi2_interface::Causality as C;
        let find = |dotted: &str| -> Result<(String, fmi2_interface::Variable), SystemError> {
            let (c, v) = dotted.split_once('.').ok_or_else(|| SystemError::NotDotted(dotted.to_string()))?;
            let comp =
                self.component(c).ok_or_else(|| SystemError::NoComponent { dotted: dotted.to_string(), component: c.to_string() })?;
            let iface = interface(&comp.model)?;
            let var = iface.variables.iter().find(|x| x.name == v).ok_or_else(|| SystemError::NoConnector {
                dotted: dotted.to_string(),
                model: comp.model.clone(),
                var: v.to_string(),
            })?;
            Ok((comp.model.clone(), var.clone()))
        };
        for c in &self.components {
            let iface = interface(&c.model)?;
            for (k, _) in &c.params {
                let v = iface.variables.iter().find(|x| &x.name == k).ok_or_else(|| SystemError::NoParameter {
                    component: c.name.clone(),
                    model: c.model.clone(),
                    var: k.clone(),
                })?;
                if !matches!(v.causality, C::Parameter | C::Input) {
                    return Err(SystemError::NotParameter { component: c.name.clone(), var: k.clone() });
                }
            }
        }
        for (a, b) in &self.connections {
            let (_, va) = find(a)?;
            let (_, vb) = find(b)?;
            if va.causality != C::Output || vb.causality != C::Input {
                return Err(SystemError::Direction { from: a.clone(), to: b.clone() });
            }
            if va.ty != vb.ty {
                return Err(SystemError::Types { from: a.clone(), to: b.clone() });
            }
        }
        if !(self.h > 0.0 && self.t_end > self.h) {
            return Err(SystemError::Steps { h: self.h, t_end: self.t_end });
        }
        Ok(())
    }

    /// Load the packaged FMUs from `fmu_dir`, set the parameters and make the connections.
    pub fn build(&self, fmu_dir: &Path) -> Result<System, SystemError> {
        self.validate()?;
        let mut sys = System::new();
        for c in &self.components {
            let path = fmu_dir.join(format!("{}.fmu", c.model));
            if !path.exists() {
                return Err(SystemError::MissingFmu(path));
            }
            sys.add(&c.name, &path)?;
        }
        for c in &self.components {
            for (k, v) in &c.params {
                sys.set_parameter(&format!("{}.{k}", c.name), *v)?;
            }
        }
        for (a, b) in &self.connections {
            sys.connect(a, b)?;
        }
        Ok(sys)
    }

    /// Run in the built-in master with `ordering`, the stimulus applied at every
    /// communication point (see [`scenarios::apply`]), recording `record`.
    pub fn simulate(
        &self,
        fmu_dir: &Path,
        ordering: Ordering,
        record: &[&str],
        stimulus: fn(f64) -> Stimulus,
    ) -> Result<Table, SystemError> {
        let mut sys = self.build(fmu_dir)?;
        sys.set_ordering(ordering);
        let beam = self.component("beam").is_some();
        Ok(sys.simulate(0.0, self.t_end, self.h, record, &mut |t, sys| apply(sys, stimulus(t), beam))?)
    }
}

/// Apply a stimulus: as [`scenarios::apply`] does and, with an external girder, its
/// `F_track` (a force on the track at the magnet) to the girder's `F_ext` as well (the plant
/// with `track_model = 2` has no track to put it on).
pub fn apply(sys: &mut System, st: Stimulus, beam: bool) -> Result<(), MasterError> {
    scenarios::apply(sys, st)?;
    if beam {
        let f = sys.var("beam", "F_ext")?;
        sys.set_real(&f, st.f_track)?;
    }
    Ok(())
}

/// Largest |gap difference| [m] between two tables with the same time grid.
pub fn max_gap_difference(a: &Table, b: &Table) -> Result<f64, SystemError> {
    let (ta, tb) = (a.col("time"), b.col("time"));
    if ta.len() != tb.len() || ta.iter().zip(&tb).any(|(x, y)| (x - y).abs() > 1e-9) {
        return Err(SystemError::TimeGrids(ta.len(), tb.len()));
    }
    let (ga, gb) = (a.col("plant.gap"), b.col("plant.gap"));
    Ok(ga.iter().zip(&gb).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max))
}

/// The internal-track reference of a coupling comparison: the scenario's plant + controller
/// with the plant's one-mode track set to the girder's first mode at `x0`
/// ([`Girder::one_mode_params`], also given to the controller), communication step `h`.
pub fn internal_reference(s: &Scenario, girder: &Girder, h: f64) -> SystemSpec {
    let mut internal = SystemSpec::from_scenario(s);
    for c in internal.components.iter_mut() {
        for (k, v) in girder.one_mode_params(girder.x0) {
            if has_variable(&c.model, k) {
                c.set(k, v);
            }
        }
    }
    internal.h = h;
    internal
}

/// The coupling error of one scenario: the largest gap difference [m] between the plant with
/// its internal one-mode track and the plant with the external one-mode `girder`, both with
/// the communication step `h` and `ordering` (so that only the plant–girder coupling differs).
pub fn coupling_error(s: &Scenario, girder: &Girder, h: f64, ordering: Ordering, fmu_dir: &Path) -> Result<f64, SystemError> {
    if girder.n_modes != 1 {
        return Err(SystemError::NotOneMode(girder.n_modes));
    }
    let internal = internal_reference(s, girder, h);
    let external = internal.clone().with_girder(girder);
    let rec = ["plant.gap"];
    let a = internal.simulate(fmu_dir, ordering, &rec, s.stimulus)?;
    let b = external.simulate(fmu_dir, ordering, &rec, s.stimulus)?;
    max_gap_difference(&a, &b)
}

/// Communication steps of the coupling-error table [s].
pub const TABLE_STEPS: &[f64] = &[1e-5, 2e-5, 5e-5, 1e-4, 2e-4, 5e-4, 1e-3];
/// Scenarios of the coupling-error table.
pub const TABLE_SCENARIOS: &[&str] = &["lift-elastic", "weight-drop"];
/// Columns of the coupling-error table: ordering and the girder's `F_hold`.
pub const TABLE_CONFIGS: &[(Ordering, i32)] =
    &[(Ordering::Jacobi, 0), (Ordering::Jacobi, 1), (Ordering::GaussSeidel, 0), (Ordering::GaussSeidel, 2)];

/// Column title of a configuration.
pub fn config_name(c: (Ordering, i32)) -> String {
    let hold = match c.1 {
        0 => "F held",
        1 => "F extrapolated",
        2 => "F interpolated",
        _ => "F_hold ?",
    };
    format!("{}, {hold} (F_hold = {})", c.0.name(), c.1)
}

/// One cell of the coupling-error table.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cell {
    /// Largest |gap difference| [m] (`f64::INFINITY` where the external run failed).
    pub error: f64,
    /// The magnet touched a stop (pole faces on the track or back on its skids) once it had
    /// levitated, in the internal-track reference run.
    pub reference_hit: bool,
    /// ... in the run with the external girder.
    pub external_hit: bool,
}

/// One row of the coupling-error table: `h` and a cell per scenario and configuration
/// (`cells[scenario][config]`).
#[derive(Debug, Clone, PartialEq)]
pub struct TableRow {
    pub h: f64,
    pub cells: Vec<Vec<Cell>>,
}

/// Did the magnet touch a stop (pole faces on the track, or back on its skids) once it
/// had levitated?
fn touched_a_stop(t: &Table) -> bool {
    let c = t.col("plant.contact");
    match c.iter().position(|x| *x == 0.0) {
        Some(first_free) => c[first_free..].iter().any(|x| *x == 1.0 || *x == 2.0),
        None => true,
    }
}

/// The coupling-error table for the one-mode rig girder at L/4 (a_load connected).
pub fn coupling_table(fmu_dir: &Path, steps: &[f64]) -> Result<Vec<TableRow>, SystemError> {
    let mut rows = Vec::new();
    let rec = ["plant.gap", "plant.contact"];
    for &h in steps {
        let mut cells = Vec::new();
        for name in TABLE_SCENARIOS {
            let s = scenarios::find(name).ok_or_else(|| SystemError::NoScenario(name.to_string()))?;
            let mut per = Vec::new();
            let mut reference: Vec<(Ordering, Table)> = Vec::new();
            for &(ordering, hold) in TABLE_CONFIGS {
                let mut g = Girder::rig(1);
                g.f_hold = hold;
                let internal = internal_reference(s, &g, h);
                if !reference.iter().any(|(o, _)| *o == ordering) {
                    reference.push((ordering, internal.simulate(fmu_dir, ordering, &rec, s.stimulus)?));
                }
                let a = &reference.iter().find(|(o, _)| *o == ordering).unwrap().1;
                let cell = match internal.clone().with_girder(&g).simulate(fmu_dir, ordering, &rec, s.stimulus) {
                    Ok(b) => {
                        let e = max_gap_difference(a, &b)?;
                        Cell {
                            error: if e.is_finite() { e } else { f64::INFINITY },
                            reference_hit: touched_a_stop(a),
                            external_hit: touched_a_stop(&b),
                        }
                    }
                    Err(_) => Cell { error: f64::INFINITY, reference_hit: touched_a_stop(a), external_hit: true },
                };
                per.push(cell);
            }
            cells.push(per);
        }
        rows.push(TableRow { h, cells });
    }
    Ok(rows)
}

/// The table in Markdown, one block per scenario (errors in µm, three significant digits;
/// `*`: the magnet hit a stop in the run with the girder, `†`: in the internal-track
/// reference run too).
pub fn coupling_table_markdown(rows: &[TableRow]) -> String {
    let mut s = String::new();
    for (j, name) in TABLE_SCENARIOS.iter().enumerate() {
        s.push_str(&format!("{name}: largest |gap difference| [µm]\n\n| h [s] |"));
        for c in TABLE_CONFIGS {
            s.push_str(&format!(" {} |", config_name(*c)));
        }
        s.push_str("\n|---|");
        for _ in TABLE_CONFIGS {
            s.push_str("---|");
        }
        s.push('\n');
        for r in rows {
            s.push_str(&format!("| {:e} |", r.h));
            for c in &r.cells[j] {
                let mark = if c.reference_hit {
                    " †"
                } else if c.external_hit {
                    " *"
                } else {
                    ""
                };
                let v = if c.error.is_finite() { sig3(c.error * 1e6) } else { "failed".into() };
                s.push_str(&format!(" {v}{mark} |"));
            }
            s.push('\n');
        }
        s.push('\n');
    }
    s.push_str("`*`: the magnet hit a stop (pole faces on the track, or back on its skids) with the external girder; `†`: in the internal-track reference run as well (the loop itself fails at this step).\n");
    s
}

/// Three significant digits, plain decimal.
pub fn sig3(x: f64) -> String {
    if x == 0.0 || !x.is_finite() {
        return format!("{x}");
    }
    let digits = (2 - x.abs().log10().floor() as i32).max(0) as usize;
    format!("{x:.digits$}")
}
