//! A built-in FMI 2.0 Co-Simulation master over the `fmi` crate's import side.
//!
//! Algorithm (fixed, so that other masters can reproduce it call for call):
//! 1. instantiate every FMU in the order added and set its parameters (instantiated state);
//!    then `fmi2SetupExperiment(t0, t_end)` and `fmi2EnterInitializationMode` on each;
//! 2. apply the stimulus at `t0`, exchange every connection once (get the output, set the
//!    input, in the order connections were made; a run of consecutive Real connections
//!    between the same two FMUs is one `fmi2GetReal` and one `fmi2SetReal` of all of them,
//!    which gives the same values: a set into one FMU cannot change another's outputs),
//!    `fmi2ExitInitializationMode`;
//! 3. for k = 0, 1, …: `t = t0 + k h`; apply the stimulus at t; exchange all connections
//!    (Jacobi: every output is read before any FMU steps); record a row; `fmi2DoStep(t, h)`
//!    on every FMU in order. After the last step: stimulus, exchange and a final row at t_end.
//!
//! Recorded rows hold the values at the communication point (inputs as they were set for
//! the step that follows; the Real ones read with one `fmi2GetReal` per FMU). Results are
//! written as CSV with a first column `time`.
//!
//! That is the default ordering, [`Ordering::Jacobi`]. With [`Ordering::GaussSeidel`]
//! (set by [`System::set_ordering`]) steps 1–3 are the same except that in step 3, just
//! before `fmi2DoStep` on the second and every later FMU, every connection *into* that FMU
//! is exchanged again (get the output, set the input, in connection order): an FMU then
//! steps with the outputs of the FMUs before it at `t + h` and of those after it at `t`.
//! (For the first FMU that exchange would repeat the one just done.) The order of the FMUs
//! is the order they were added.

pub mod csv_table;
mod error;

use fmi::fmi2::import::Fmi2Import;
use fmi::fmi2::instance::{CoSimulation, Common, InstanceCS};
use fmi::schema::fmi2::{Causality, ScalarVariableElement};
use fmi::traits::FmiImport;
use std::collections::HashMap;
use std::path::Path;

pub use csv_table::Table;
pub use error::MasterError;
/// The error status of a failed fmi2 call (`Discard`, `Error`, `Fatal`, …).
pub use fmi::fmi2::Fmi2Error as Status;

type Result<T, E = MasterError> = std::result::Result<T, E>;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    Real,
    Integer,
    Boolean,
}

#[derive(Debug, Clone)]
pub struct VarRef {
    pub slave: usize,
    pub vr: u32,
    pub kind: Kind,
    pub name: String,
}

struct Slave {
    name: String,
    // Keep the import alive as long as the instance (it owns the unpacked directory).
    _import: Fmi2Import,
    inst: InstanceCS,
    vars: HashMap<String, (u32, Kind, Role)>,
}

/// Causality as far as connecting goes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    Input,
    Output,
    Other,
}

#[derive(Debug, Clone, Copy)]
pub struct Connection {
    pub from: (usize, u32, Kind),
    pub to: (usize, u32, Kind),
}

/// How a fixed step orders the FMUs (see the module documentation).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Ordering {
    /// Every FMU steps with the outputs at `t` (the default).
    #[default]
    Jacobi,
    /// FMUs step in the order added, each with the latest outputs of those before it.
    GaussSeidel,
}

impl Ordering {
    pub fn name(self) -> &'static str {
        match self {
            Ordering::Jacobi => "Jacobi",
            Ordering::GaussSeidel => "Gauss-Seidel",
        }
    }
}

/// How a recording reads a row: per slave, the value references of its Real variables and
/// their columns; then the columns of the other variables, one by one.
type RecordingPlan = (Vec<(usize, Vec<u32>, Vec<usize>)>, Vec<usize>);

/// Consecutive connections between the same two slaves, exchanged together: Real ones with
/// one get and one set of all their value references, others one by one.
#[derive(Debug, Clone)]
struct Batch {
    from: usize,
    to: usize,
    kind: Kind,
    from_vrs: Vec<u32>,
    to_vrs: Vec<u32>,
    buf: Vec<f64>,
}

/// A set of FMUs, their connections and a fixed-step stepping loop (Jacobi by default).
pub struct System {
    slaves: Vec<Slave>,
    connections: Vec<Connection>,
    /// The connections grouped for the exchange (rebuilt whenever one is added).
    batches: Vec<Batch>,
    pub time: f64,
    initialized: bool,
    ordering: Ordering,
}

/// Install a `log` backend once so FMU log messages (routed by the `fmi` crate) reach stderr.
pub fn init_logging() {
    struct Stderr;
    impl log::Log for Stderr {
        fn enabled(&self, m: &log::Metadata) -> bool {
            m.level() <= log::Level::Warn
        }
        fn log(&self, r: &log::Record) {
            if self.enabled(r.metadata()) {
                eprintln!("[{}] {}", r.level(), r.args());
            }
        }
        fn flush(&self) {}
    }
    static LOGGER: Stderr = Stderr;
    let _ = log::set_logger(&LOGGER).map(|_| log::set_max_level(log::LevelFilter::Warn));
}

/// An fmi2 call's result: an error status becomes [`MasterError::Call`] with the slave, the
/// function, the master's time and `what` (the message's words, formatted only on failure).
fn status<T>(r: Result<T, Status>, slave: &str, function: &'static str, time: f64, what: impl FnOnce() -> String) -> Result<T> {
    r.map_err(|status| MasterError::Call { slave: slave.to_string(), function, time, what: what(), status })
}

impl Default for System {
    fn default() -> Self {
        Self::new()
    }
}

impl System {
    pub fn new() -> System {
        init_logging();
        System {
            slaves: Vec::new(),
            connections: Vec::new(),
            batches: Vec::new(),
            time: 0.0,
            initialized: false,
            ordering: Ordering::Jacobi,
        }
    }

    /// Choose Jacobi (default) or Gauss–Seidel stepping (before `simulate`).
    pub fn set_ordering(&mut self, ordering: Ordering) {
        self.ordering = ordering;
    }

    pub fn ordering(&self) -> Ordering {
        self.ordering
    }

    /// Load an FMU and instantiate it as a Co-Simulation slave called `name`.
    pub fn add(&mut self, name: &str, path: &Path) -> Result<usize> {
        if self.slaves.iter().any(|s| s.name == name) {
            return Err(MasterError::DuplicateSlave(name.to_string()));
        }
        let import: Fmi2Import = fmi::import::from_path(path).map_err(|error| MasterError::Load { path: path.to_path_buf(), error })?;
        let md = import.model_description();
        let mut vars = HashMap::new();
        for v in &md.model_variables.variables {
            let kind = match v.elem {
                ScalarVariableElement::Real(_) => Kind::Real,
                ScalarVariableElement::Integer(_) | ScalarVariableElement::Enumeration => Kind::Integer,
                ScalarVariableElement::Boolean(_) => Kind::Boolean,
                ScalarVariableElement::String => continue,
            };
            let role = match v.causality {
                Causality::Input => Role::Input,
                Causality::Output => Role::Output,
                _ => Role::Other,
            };
            vars.insert(v.name.clone(), (v.value_reference, kind, role));
        }
        // loggingOn = false: errors and warnings still reach the log (the FMUs always report
        // them), but debug categories such as logFmi2Call would format a message on every
        // call and dominate the run time.
        let inst = import.instantiate_cs(name, false, false).map_err(|error| MasterError::Instantiate {
            path: path.to_path_buf(),
            name: name.to_string(),
            error,
        })?;
        self.slaves.push(Slave { name: name.to_string(), _import: import, inst, vars });
        Ok(self.slaves.len() - 1)
    }

    pub fn slave_index(&self, name: &str) -> Result<usize> {
        self.slaves.iter().position(|s| s.name == name).ok_or_else(|| MasterError::NoSlave(name.to_string()))
    }

    /// Resolve "slave.variable" or (slave, variable).
    pub fn var(&self, slave: &str, var: &str) -> Result<VarRef> {
        let i = self.slave_index(slave)?;
        let (vr, kind, _) =
            *self.slaves[i].vars.get(var).ok_or_else(|| MasterError::NoVariable { slave: slave.to_string(), var: var.to_string() })?;
        Ok(VarRef { slave: i, vr, kind, name: format!("{slave}.{var}") })
    }

    pub fn parse_var(&self, dotted: &str) -> Result<VarRef> {
        let (s, v) = dotted.split_once('.').ok_or_else(|| MasterError::NotDotted(dotted.to_string()))?;
        self.var(s, v)
    }

    pub fn connect(&mut self, from: &str, to: &str) -> Result<()> {
        let a = self.parse_var(from)?;
        let b = self.parse_var(to)?;
        if a.kind != b.kind {
            return Err(MasterError::KindMismatch { from: from.to_string(), from_kind: a.kind, to: to.to_string(), to_kind: b.kind });
        }
        self.connections.push(Connection { from: (a.slave, a.vr, a.kind), to: (b.slave, b.vr, b.kind) });
        self.rebuild_batches();
        Ok(())
    }

    /// Group runs of consecutive Real connections between the same two slaves.
    fn rebuild_batches(&mut self) {
        self.batches.clear();
        for c in &self.connections {
            let (from, to, kind) = (c.from.0, c.to.0, c.from.2);
            match self.batches.last_mut() {
                Some(b) if kind == Kind::Real && b.kind == Kind::Real && b.from == from && b.to == to => {
                    b.from_vrs.push(c.from.1);
                    b.to_vrs.push(c.to.1);
                    b.buf.push(0.0);
                }
                _ => self.batches.push(Batch { from, to, kind, from_vrs: vec![c.from.1], to_vrs: vec![c.to.1], buf: vec![0.0] }),
            }
        }
    }

    /// Connect every output to every same-named input of another slave: source slaves in
    /// order, then target slaves in order, then variables sorted by name, so the order is
    /// deterministic and the connections between two slaves are consecutive.
    pub fn auto_connect(&mut self) -> Result<usize> {
        let mut n = 0;
        for (i, s) in self.slaves.iter().enumerate() {
            let mut outs: Vec<(&String, &(u32, Kind, Role))> = s.vars.iter().filter(|(_, v)| v.2 == Role::Output).collect();
            outs.sort_by(|a, b| a.0.cmp(b.0));
            for (j, t) in self.slaves.iter().enumerate() {
                if i == j {
                    continue;
                }
                for &(name, &(vr, kind, _)) in &outs {
                    if let Some(&(vr2, kind2, Role::Input)) = t.vars.get(name) {
                        if kind2 == kind {
                            self.connections.push(Connection { from: (i, vr, kind), to: (j, vr2, kind2) });
                            n += 1;
                        }
                    }
                }
            }
        }
        self.rebuild_batches();
        Ok(n)
    }

    pub fn connections(&self) -> &[Connection] {
        &self.connections
    }

    pub fn set_real(&mut self, v: &VarRef, x: f64) -> Result<()> {
        let s = &mut self.slaves[v.slave];
        status(s.inst.set_real(&[v.vr], &[x]), &s.name, "fmi2SetReal", self.time, || format!("fmi2SetReal {} = {x}", v.name)).map(|_| ())
    }

    pub fn set_integer(&mut self, v: &VarRef, x: i32) -> Result<()> {
        let s = &mut self.slaves[v.slave];
        status(s.inst.set_integer(&[v.vr], &[x]), &s.name, "fmi2SetInteger", self.time, || format!("fmi2SetInteger {} = {x}", v.name))
            .map(|_| ())
    }

    pub fn set_boolean(&mut self, v: &VarRef, x: bool) -> Result<()> {
        let s = &mut self.slaves[v.slave];
        status(s.inst.set_boolean(&[v.vr], &[x as i32]), &s.name, "fmi2SetBoolean", self.time, || {
            format!("fmi2SetBoolean {} = {x}", v.name)
        })
        .map(|_| ())
    }

    /// Set a parameter or input from text or number by the variable's type.
    pub fn set(&mut self, v: &VarRef, x: f64) -> Result<()> {
        match v.kind {
            Kind::Real => self.set_real(v, x),
            Kind::Integer => self.set_integer(v, x.round() as i32),
            Kind::Boolean => self.set_boolean(v, x != 0.0),
        }
    }

    /// Read any variable as f64 (Integer and Boolean converted).
    pub fn get(&mut self, v: &VarRef) -> Result<f64> {
        let s = &mut self.slaves[v.slave];
        let time = self.time;
        match v.kind {
            Kind::Real => {
                let mut out = [0.0];
                status(s.inst.get_real(&[v.vr], &mut out), &s.name, "fmi2GetReal", time, || format!("fmi2GetReal {}", v.name))?;
                Ok(out[0])
            }
            Kind::Integer => {
                let mut out = [0];
                status(s.inst.get_integer(&[v.vr], &mut out), &s.name, "fmi2GetInteger", time, || format!("fmi2GetInteger {}", v.name))?;
                Ok(out[0] as f64)
            }
            Kind::Boolean => {
                let mut out = [0];
                status(s.inst.get_boolean(&[v.vr], &mut out), &s.name, "fmi2GetBoolean", time, || format!("fmi2GetBoolean {}", v.name))?;
                Ok(out[0] as f64)
            }
        }
    }

    /// Read a connected output as f64 (no allocation unless it fails).
    fn get_raw(&mut self, (slave, vr, kind): (usize, u32, Kind)) -> Result<f64> {
        let s = &mut self.slaves[slave];
        let (ok, function) = match kind {
            Kind::Real => {
                let mut out = [0.0];
                (s.inst.get_real(&[vr], &mut out).map(|_| out[0]), "fmi2GetReal")
            }
            Kind::Integer => {
                let mut out = [0];
                (s.inst.get_integer(&[vr], &mut out).map(|_| out[0] as f64), "fmi2GetInteger")
            }
            Kind::Boolean => {
                let mut out = [0];
                (s.inst.get_boolean(&[vr], &mut out).map(|_| out[0] as f64), "fmi2GetBoolean")
            }
        };
        status(ok, &s.name, function, self.time, || format!("get {}#{vr}", s.name))
    }

    fn set_raw(&mut self, (slave, vr, kind): (usize, u32, Kind), x: f64) -> Result<()> {
        let s = &mut self.slaves[slave];
        let (r, function) = match kind {
            Kind::Real => (s.inst.set_real(&[vr], &[x]).map(|_| ()), "fmi2SetReal"),
            Kind::Integer => (s.inst.set_integer(&[vr], &[x.round() as i32]).map(|_| ()), "fmi2SetInteger"),
            Kind::Boolean => (s.inst.set_boolean(&[vr], &[(x != 0.0) as i32]).map(|_| ()), "fmi2SetBoolean"),
        };
        status(r, &s.name, function, self.time, || format!("set {}#{vr} = {x}", s.name))
    }

    /// Every connection once, in order: on the step path, so no names are formatted (and
    /// nothing is allocated) unless a call fails.
    fn exchange(&mut self) -> Result<()> {
        self.exchange_into(None)
    }

    /// Exchange every connection (`None`) or those into one slave, in connection order.
    fn exchange_into(&mut self, target: Option<usize>) -> Result<()> {
        for k in 0..self.batches.len() {
            let (from, to, kind) = (self.batches[k].from, self.batches[k].to, self.batches[k].kind);
            if target.is_some_and(|t| t != to) {
                continue;
            }
            if kind != Kind::Real {
                let (fv, tv) = (self.batches[k].from_vrs[0], self.batches[k].to_vrs[0]);
                let x = self.get_raw((from, fv, kind))?;
                self.set_raw((to, tv, kind), x)?;
                continue;
            }
            // Disjoint fields: the batch's buffers and the slaves (`from == to` works too).
            let b = &mut self.batches[k];
            let time = self.time;
            let src = &mut self.slaves[from];
            status(src.inst.get_real(&b.from_vrs, &mut b.buf), &src.name, "fmi2GetReal", time, || {
                format!("get {}#{:?}", src.name, b.from_vrs)
            })?;
            let dst = &mut self.slaves[to];
            status(dst.inst.set_real(&b.to_vrs, &b.buf), &dst.name, "fmi2SetReal", time, || {
                format!("set {}#{:?} = {:?}", dst.name, b.to_vrs, b.buf)
            })?;
        }
        Ok(())
    }

    /// The Real variables of a recording grouped by slave (value references, columns), and
    /// the others one by one, so that a row costs one fmi2GetReal per slave.
    fn recording_plan(rec: &[VarRef]) -> RecordingPlan {
        let mut real: Vec<(usize, Vec<u32>, Vec<usize>)> = Vec::new();
        let mut other = Vec::new();
        for (j, r) in rec.iter().enumerate() {
            if r.kind != Kind::Real {
                other.push(j);
                continue;
            }
            match real.iter_mut().find(|g| g.0 == r.slave) {
                Some(g) => {
                    g.1.push(r.vr);
                    g.2.push(j);
                }
                None => real.push((r.slave, vec![r.vr], vec![j])),
            }
        }
        (real, other)
    }

    /// One recorded row: time, then the variables of `rec` (grouped by [`Self::recording_plan`]).
    fn record_row(&mut self, t: f64, rec: &[VarRef], plan: &RecordingPlan, buf: &mut Vec<f64>, row: &mut [f64]) -> Result<()> {
        row[0] = t;
        for (slave, vrs, cols) in &plan.0 {
            buf.resize(vrs.len(), 0.0);
            let s = &mut self.slaves[*slave];
            status(s.inst.get_real(vrs, buf), &s.name, "fmi2GetReal", t, || format!("fmi2GetReal {}#{vrs:?}", s.name))?;
            for (c, x) in cols.iter().zip(buf.iter()) {
                row[c + 1] = *x;
            }
        }
        for &j in &plan.1 {
            row[j + 1] = self.get(&rec[j])?;
        }
        Ok(())
    }

    /// Steps 1–2 of the algorithm: setup, parameters (already set), initialization.
    pub fn initialize(&mut self, t0: f64, t_end: f64, stimulus: &mut dyn FnMut(f64, &mut System) -> Result<()>) -> Result<()> {
        for s in &mut self.slaves {
            status(s.inst.setup_experiment(None, t0, Some(t_end)), &s.name, "fmi2SetupExperiment", t0, || {
                format!("{}: fmi2SetupExperiment", s.name)
            })?;
        }
        for s in &mut self.slaves {
            status(s.inst.enter_initialization_mode(), &s.name, "fmi2EnterInitializationMode", t0, || {
                format!("{}: fmi2EnterInitializationMode", s.name)
            })?;
        }
        stimulus(t0, self)?;
        self.exchange()?;
        for s in &mut self.slaves {
            status(s.inst.exit_initialization_mode(), &s.name, "fmi2ExitInitializationMode", t0, || {
                format!("{}: fmi2ExitInitializationMode", s.name)
            })?;
        }
        self.time = t0;
        self.initialized = true;
        Ok(())
    }

    /// Parameters must be set before `initialize` (in the instantiated state).
    pub fn set_parameter(&mut self, dotted: &str, x: f64) -> Result<()> {
        let v = self.parse_var(dotted)?;
        self.set(&v, x)
    }

    fn do_step_all(&mut self, t: f64, h: f64) -> Result<()> {
        for i in 0..self.slaves.len() {
            if self.ordering == Ordering::GaussSeidel && i > 0 {
                self.exchange_into(Some(i))?;
            }
            let s = &mut self.slaves[i];
            match s.inst.do_step(t, h, true) {
                Ok(_) => {}
                Err(status) => return Err(MasterError::DoStep { slave: s.name.clone(), t, h, status }),
            }
        }
        Ok(())
    }

    /// Run from t0 to t_end with communication step h, recording `record` (slave.var names).
    pub fn simulate(
        &mut self,
        t0: f64,
        t_end: f64,
        h: f64,
        record: &[&str],
        stimulus: &mut dyn FnMut(f64, &mut System) -> Result<()>,
    ) -> Result<Table> {
        if !(h > 0.0 && h.is_finite()) {
            return Err(MasterError::Step(h));
        }
        if !(t_end > t0) {
            return Err(MasterError::Interval { t0, t_end });
        }
        let rec: Vec<VarRef> = record.iter().map(|r| self.parse_var(r)).collect::<Result<_, _>>()?;
        self.initialize(t0, t_end, stimulus)?;
        let n = ((t_end - t0) / h).round() as u64;
        let mut table = Table::new(std::iter::once("time".to_string()).chain(rec.iter().map(|r| r.name.clone())).collect());
        table.reserve(n as usize + 1);
        let mut row = vec![0.0; rec.len() + 1];
        let plan = Self::recording_plan(&rec);
        let mut buf = Vec::new();
        for k in 0..=n {
            let t = t0 + k as f64 * h;
            if k > 0 {
                stimulus(t, self)?;
                self.exchange()?;
            }
            self.record_row(t, &rec, &plan, &mut buf, &mut row)?;
            table.push(&row);
            if k < n {
                self.do_step_all(t, h)?;
                self.time = t0 + (k + 1) as f64 * h;
            }
        }
        for s in &mut self.slaves {
            let _ = s.inst.terminate();
        }
        Ok(table)
    }

    /// Continue an initialized system for `n` communication steps of `h` from `self.time`,
    /// with the same per-point algorithm as [`System::simulate`] (stimulus, exchange, record,
    /// step) except that the first point also gets a stimulus and an exchange (idempotent
    /// right after `initialize`). Records `n + 1` rows (both ends) and does not terminate,
    /// so the run can be continued, or rewound with [`System::restore`].
    pub fn advance(
        &mut self,
        n: u64,
        h: f64,
        record: &[VarRef],
        stimulus: &mut dyn FnMut(f64, &mut System) -> Result<()>,
    ) -> Result<Table> {
        if !self.initialized {
            return Err(MasterError::NotInitialized);
        }
        if !(h > 0.0 && h.is_finite()) {
            return Err(MasterError::Step(h));
        }
        let t0 = self.time;
        let mut table = Table::new(std::iter::once("time".to_string()).chain(record.iter().map(|r| r.name.clone())).collect());
        table.reserve(n as usize + 1);
        let mut row = vec![0.0; record.len() + 1];
        let plan = Self::recording_plan(record);
        let mut buf = Vec::new();
        for k in 0..=n {
            let t = t0 + k as f64 * h;
            stimulus(t, self)?;
            self.exchange()?;
            self.record_row(t, record, &plan, &mut buf, &mut row)?;
            table.push(&row);
            if k < n {
                self.do_step_all(t, h)?;
                self.time = t0 + (k + 1) as f64 * h;
            }
        }
        Ok(table)
    }

    /// Save the state of every slave (fmi2GetFMUstate) and the master's time.
    pub fn snapshot(&mut self) -> Result<Snapshot> {
        let mut states = Vec::with_capacity(self.slaves.len());
        for s in &mut self.slaves {
            states.push(status(s.inst.get_fmu_state(), &s.name, "fmi2GetFMUstate", self.time, || format!("{}: fmi2GetFMUstate", s.name))?);
        }
        Ok(Snapshot { states, time: self.time })
    }

    /// Rewind every slave to a snapshot taken from this system (fmi2SetFMUstate).
    pub fn restore(&mut self, snap: &Snapshot) -> Result<()> {
        if snap.states.len() != self.slaves.len() {
            return Err(MasterError::ForeignSnapshot);
        }
        for (s, st) in self.slaves.iter_mut().zip(&snap.states) {
            let r: Result<fmi::fmi2::Fmi2Res, Status> = s.inst.set_fmu_state(st).into();
            status(r, &s.name, "fmi2SetFMUstate", snap.time, || format!("{}: fmi2SetFMUstate", s.name))?;
        }
        self.time = snap.time;
        Ok(())
    }
}

/// The saved states of every slave of a [`System`] and the master's time.
pub struct Snapshot {
    states: Vec<fmi::fmi2::instance::FmuState>,
    time: f64,
}
