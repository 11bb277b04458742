//! `maglev bench`: how fast the FMUs are, against what a maglev researcher would otherwise use.
//!
//! Everything is measured, nothing is asserted (a benchmark never fails on time):
//! 1. for every `.fmu` in `target/fmu`: ns per communication step at `h = 1e-4 s` through the
//!    C ABI of the packaged binary, `fmi2SetReal` of every Real input + `fmi2DoStep` +
//!    `fmi2GetReal` of every Real output (inputs at their start values);
//! 2. for every pair of FMUs wired output→input by name in both directions (a plant and its
//!    controller): the closed loop through the C ABI and through the built-in master, as a
//!    real-time factor (simulated seconds per wall-clock second, one core);
//! 3. MaglevPlant: the cost of one right-hand-side evaluation and doStep ÷ (RHS evaluations
//!    per step × RHS cost);
//! 4. the alternatives, implemented in `benches/alternatives/` for this benchmark only: the
//!    same plant written in Python, exported with pythonfmu and driven from fmpy (our plant
//!    driven by the same fmpy script beside it), and the same closed loop with scipy's
//!    `solve_ivp`; printed as ratios;
//! 5. wall time of `maglev diagnose` on a 12 s, 10 kHz record and of the seed-000 stability
//!    sweep (`maglev sweep`), when this build has those commands ("not available" otherwise).

use crate::abi::{self, Causality, Loaded, Slave, Ty};
use anyhow::Context;
use std::hint::black_box;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

/// Communication step of every measurement.
pub const H: f64 = 1e-4;

pub struct Options {
    /// Communication steps per C-ABI measurement.
    pub steps: usize,
    /// Simulated seconds of the built-in-master closed loop.
    pub master_seconds: f64,
    /// Python of a venv with fmpy, pythonfmu, scipy (None: skip the alternatives).
    pub python: Option<PathBuf>,
    /// Simulated seconds for the Python alternatives (they are slow).
    pub python_seconds: f64,
    /// The `maglev` executable (for diagnose and sweep).
    pub maglev: Option<PathBuf>,
    pub fmu_dir: PathBuf,
    /// Skip diagnose and sweep.
    pub skip_commands: bool,
    /// Count instructions per step with callgrind (needs valgrind and fmu_driver).
    pub instructions: bool,
}

/// Steps per C-ABI measurement by default, and with [`Options::quick`].
pub const STEPS: usize = 200_000;
pub const QUICK_STEPS: usize = 20_000;

impl Options {
    /// A short run (`maglev bench --quick`): fewer steps, 2 s of master, 0.2 s of Python, no
    /// diagnose/sweep timing, no callgrind.
    pub fn quick(self) -> Options {
        Options { steps: QUICK_STEPS, master_seconds: 2.0, python_seconds: 0.2, skip_commands: true, instructions: false, ..self }
    }
}

impl Default for Options {
    fn default() -> Self {
        Options {
            steps: STEPS,
            master_seconds: 20.0,
            python: default_python(),
            python_seconds: 2.0,
            // `$MAGLEV_BENCH_MAGLEV`: another `maglev` to time diagnose/sweep of (e.g. a build
            // of another branch).
            maglev: std::env::var_os("MAGLEV_BENCH_MAGLEV").map(PathBuf::from).or_else(|| std::env::current_exe().ok()),
            fmu_dir: crate::package::fmu_dir(),
            skip_commands: false,
            instructions: true,
        }
    }
}

/// `$MAGLEV_PYTHON`, else `.venv/bin/python` of the workspace.
pub fn default_python() -> Option<PathBuf> {
    if let Some(p) = std::env::var_os("MAGLEV_PYTHON") {
        return Some(PathBuf::from(p));
    }
    let p = crate::package::workspace_root().join(".venv/bin/python");
    p.exists().then_some(p)
}

fn min_of<T: PartialOrd + Copy>(v: &[T]) -> T {
    v.iter().copied().fold(v[0], |a, b| if b < a { b } else { a })
}

/// Best of `reps` timings of `f` (the minimum is the least disturbed by other load).
fn best(reps: usize, mut f: impl FnMut() -> anyhow::Result<Duration>) -> anyhow::Result<Duration> {
    let mut t = Vec::with_capacity(reps);
    for _ in 0..reps {
        t.push(f()?);
    }
    Ok(min_of(&t))
}

/// Real inputs with their start values, Real outputs.
/// Value references of the Real inputs, their start values, and the Real outputs.
pub fn io(lib: &Loaded) -> (Vec<u32>, Vec<f64>, Vec<u32>) {
    let ins: Vec<_> = lib.md.select(Ty::Real, Causality::Input);
    let outs: Vec<_> = lib.md.select(Ty::Real, Causality::Output);
    (ins.iter().map(|v| v.vr).collect(), ins.iter().map(|v| v.start_f64().unwrap_or(0.0)).collect(), outs.iter().map(|v| v.vr).collect())
}

pub struct StepCost {
    pub id: String,
    pub n_in: usize,
    pub n_out: usize,
    /// set inputs + doStep + get outputs.
    pub ns_per_step: f64,
    /// doStep alone.
    pub ns_do_step: f64,
}

/// ns per (SetReal inputs + DoStep + GetReal outputs) and per DoStep alone, through the C ABI.
pub fn step_cost(lib: &Loaded, steps: usize) -> anyhow::Result<StepCost> {
    let (vin, xin, vout) = io(lib);
    let mut y = vec![0.0; vout.len()];
    let run = |with_io: bool, y: &mut [f64]| -> anyhow::Result<Duration> {
        let s = Slave::new(lib, "bench", false)?;
        s.initialize(0.0)?;
        let t0 = Instant::now();
        for k in 0..steps {
            if with_io && s.set_real(&vin, &xin) != abi::OK {
                anyhow::bail!("{}: fmi2SetReal failed", lib.id());
            }
            if s.do_step(k as f64 * H, H) != abi::OK {
                anyhow::bail!("{}: fmi2DoStep failed at step {k}", lib.id());
            }
            if with_io && s.get_real(&vout, y) != abi::OK {
                anyhow::bail!("{}: fmi2GetReal failed", lib.id());
            }
        }
        let d = t0.elapsed();
        black_box(&y);
        Ok(d)
    };
    let with = best(3, || run(true, &mut y))?;
    let without = best(3, || run(false, &mut y))?;
    Ok(StepCost {
        id: lib.id().to_string(),
        n_in: vin.len(),
        n_out: vout.len(),
        ns_per_step: with.as_nanos() as f64 / steps as f64,
        ns_do_step: without.as_nanos() as f64 / steps as f64,
    })
}

/// MaglevPlant levitating, the state a closed loop spends its time in: ns per `fmi2DoStep`
/// alone with `u` held at the equilibrium voltage `R i(0)`. Open loop the magnet is unstable,
/// so every 500 steps (0.05 s, rounding grows ~e^3) the instance starts again from the
/// equilibrium; only the steps are timed, and each block must end with the magnet free.
pub fn plant_levitating_cost(lib: &Loaded, steps: usize) -> anyhow::Result<f64> {
    let u_vr = lib.md.var("u").context("no input u")?.vr;
    let block = 500;
    let blocks = (steps / block).max(1);
    let d = best(3, || {
        let mut total = Duration::ZERO;
        for _ in 0..blocks {
            let s = Slave::new(lib, "bench-levitating", false)?;
            s.initialize(0.0)?;
            let u = s.real("R")? * s.real("i")?;
            if s.set_real(&[u_vr], &[u]) != abi::OK {
                anyhow::bail!("fmi2SetReal(u) failed");
            }
            let t0 = Instant::now();
            for k in 0..block {
                if s.do_step(k as f64 * H, H) != abi::OK {
                    anyhow::bail!("fmi2DoStep failed at step {k}");
                }
            }
            total += t0.elapsed();
            if s.integer("contact")? != 0 {
                anyhow::bail!("the magnet did not stay free over a block");
            }
        }
        Ok(total)
    })?;
    Ok(d.as_nanos() as f64 / (blocks * block) as f64)
}

/// Connections (from, to) between a and b by equal names, Real outputs to Real inputs.
pub fn wires(a: &Loaded, b: &Loaded) -> Vec<(u32, u32)> {
    let mut w = Vec::new();
    for o in a.md.select(Ty::Real, Causality::Output) {
        if let Some(i) = b.md.variables.iter().find(|v| v.name == o.name && v.ty == Ty::Real && v.causality == Causality::Input) {
            w.push((o.vr, i.vr));
        }
    }
    w
}

/// Pairs of FMUs that feed each other (a plant and its controller), by index.
pub fn closed_loop_pairs(libs: &[Loaded]) -> Vec<(usize, usize)> {
    let mut p = Vec::new();
    for i in 0..libs.len() {
        for j in 0..libs.len() {
            if i != j && !wires(&libs[i], &libs[j]).is_empty() && !wires(&libs[j], &libs[i]).is_empty() {
                // The one with more outputs wired to the other first: the plant.
                if wires(&libs[i], &libs[j]).len() >= wires(&libs[j], &libs[i]).len() && !p.contains(&(j, i)) {
                    p.push((i, j));
                }
            }
        }
    }
    p
}

/// Closed loop through the C ABI, Jacobi at `H`: ns per communication step of the pair.
pub fn closed_loop_abi(a: &Loaded, b: &Loaded, steps: usize) -> anyhow::Result<f64> {
    closed_loop_abi_with(a, b, steps, &[]).map(|(ns, _)| ns)
}

/// The same with parameters of `a` set before initialization; also returns the first
/// output of `a` wired to `b` at every communication point.
pub fn closed_loop_abi_with(a: &Loaded, b: &Loaded, steps: usize, a_params: &[(&str, f64)]) -> anyhow::Result<(f64, Vec<f64>)> {
    let mut traj = vec![0.0; steps];
    let d = best(3, || closed_loop_run(a, b, a_params, &mut traj))?;
    Ok((d.as_nanos() as f64 / steps as f64, traj))
}

/// Two FMUs wired to each other by name (Real outputs to same-named Real inputs), stepped
/// as a Jacobi master does through the C ABI.
pub struct ClosedLoop<'a> {
    pub a: Slave<'a>,
    pub b: Slave<'a>,
    ao: Vec<u32>,
    bi: Vec<u32>,
    bo: Vec<u32>,
    ai: Vec<u32>,
    /// The outputs of `a` wired to `b`, as read at the last step.
    pub xa: Vec<f64>,
    xb: Vec<f64>,
}

impl<'a> ClosedLoop<'a> {
    /// Instantiate both, set `a_params` on `a`, initialize both at t = 0.
    pub fn new(a: &'a Loaded, b: &'a Loaded, a_params: &[(&str, f64)]) -> anyhow::Result<ClosedLoop<'a>> {
        let (ao, bi): (Vec<u32>, Vec<u32>) = wires(a, b).into_iter().unzip();
        let (bo, ai): (Vec<u32>, Vec<u32>) = wires(b, a).into_iter().unzip();
        let sa = Slave::new(a, "loop-a", false)?;
        let sb = Slave::new(b, "loop-b", false)?;
        for &(n, x) in a_params {
            sa.set(n, x)?;
        }
        sa.initialize(0.0)?;
        sb.initialize(0.0)?;
        let (xa, xb) = (vec![0.0; ao.len()], vec![0.0; bo.len()]);
        Ok(ClosedLoop { a: sa, b: sb, ao, bi, bo, ai, xa, xb })
    }

    /// One communication step from `t`: 2 × fmi2GetReal, 2 × fmi2SetReal, 2 × fmi2DoStep.
    #[inline]
    pub fn step(&mut self, t: f64, h: f64) -> bool {
        self.a.get_real(&self.ao, &mut self.xa) == abi::OK
            && self.b.get_real(&self.bo, &mut self.xb) == abi::OK
            && self.b.set_real(&self.bi, &self.xa) == abi::OK
            && self.a.set_real(&self.ai, &self.xb) == abi::OK
            && self.a.do_step(t, h) == abi::OK
            && self.b.do_step(t, h) == abi::OK
    }
}

/// One run of the Jacobi closed loop through the C ABI for `traj.len()` steps of `H`.
/// Writes the first wired output of `a` into `traj`; returns the time of the loop alone.
pub fn closed_loop_run(a: &Loaded, b: &Loaded, a_params: &[(&str, f64)], traj: &mut [f64]) -> anyhow::Result<Duration> {
    let mut cl = ClosedLoop::new(a, b, a_params)?;
    let t0 = Instant::now();
    for (k, out) in traj.iter_mut().enumerate() {
        if !cl.step(k as f64 * H, H) {
            anyhow::bail!("closed loop {} + {} failed at step {k}", a.id(), b.id());
        }
        *out = cl.xa.first().copied().unwrap_or(0.0);
    }
    Ok(t0.elapsed())
}

/// The same pair in the built-in master (`System`, auto-connected, recording every output
/// of the first): wall time per simulated second.
pub fn closed_loop_master(a: &Loaded, b: &Loaded, seconds: f64) -> anyhow::Result<f64> {
    let d = best(2, || {
        let mut sys = crate::master::System::new();
        sys.add("a", &a.path)?;
        sys.add("b", &b.path)?;
        sys.auto_connect()?;
        let rec: Vec<String> = a.md.select(Ty::Real, Causality::Output).iter().map(|v| format!("a.{}", v.name)).collect();
        let rec: Vec<&str> = rec.iter().map(String::as_str).collect();
        let t0 = Instant::now();
        let table = sys.simulate(0.0, seconds, H, &rec, &mut |_, _| Ok(()))?;
        let d = t0.elapsed();
        black_box(table);
        Ok(d)
    })?;
    Ok(d.as_secs_f64() / seconds)
}

/// MaglevPlant: ns per right-hand-side evaluation of the compiled kernel (what the FMU
/// steps with) and of the reference [`maglev_fmu::physics::rig::RigParams::rhs`], and RHS
/// evaluations per communication step.
pub fn plant_rhs_cost() -> anyhow::Result<(f64, f64, u64)> {
    use maglev_fmu::models::maglev_plant::{MaglevPlant, Vars};
    use maglev_fmu::physics::rig::{Contact, RigInputs, NX};
    let v = Vars::default();
    let p = MaglevPlant::params_from(&v).map_err(anyhow::Error::msg)?;
    let k = p.compile();
    let s = p.initial_state(v.gap0, true, &RigInputs::default()).map_err(anyhow::Error::msg)?;
    let inp = RigInputs { u: p.r_ohm * p.current(&s.x), ..Default::default() };
    let n = 20_000_000u64;
    let time = |f: &dyn Fn(&[f64; NX]) -> [f64; NX]| {
        best(3, || {
            let mut x = s.x;
            let t0 = Instant::now();
            for _ in 0..n {
                let d = f(black_box(&x));
                // Feed the result back so the evaluations cannot be hoisted or merged.
                x[4] += 1e-300 * d[4];
            }
            let e = t0.elapsed();
            black_box(x);
            Ok(e)
        })
    };
    let compiled = time(&|x| k.rhs(x, black_box(&inp), Contact::Free))?;
    let reference = time(&|x| p.rhs(x, black_box(&inp), Contact::Free))?;
    let per_step = 4 * maglev_fmu::physics::integrate::substeps(H, v.h_max).map_err(anyhow::Error::msg)?;
    Ok((compiled.as_nanos() as f64 / n as f64, reference.as_nanos() as f64 / n as f64, per_step))
}

/// Instructions per communication step (SetReal + DoStep + GetReal) of one FMU, counted by
/// callgrind on `fmu_driver steps N`: the difference of two runs (N1, N2 steps) cancels
/// loading and initialization. Independent of the machine's load, unlike the times.
pub fn instructions_per_step(driver: &Path, fmu: &Path) -> anyhow::Result<f64> {
    instructions_per(driver, "steps", &[fmu])
}

/// Instructions per communication step of the closed loop of two FMUs through the C ABI
/// (`fmu_driver loop N A B`: 2 × GetReal, 2 × SetReal, 2 × DoStep), counted like
/// [`instructions_per_step`].
pub fn instructions_per_loop_step(driver: &Path, a: &Path, b: &Path) -> anyhow::Result<f64> {
    instructions_per(driver, "loop", &[a, b])
}

/// Callgrind's instruction count of `fmu_driver MODE N FMU...` per step, from runs of 2000 and
/// 12 000 steps.
fn instructions_per(driver: &Path, mode: &str, fmus: &[&Path]) -> anyhow::Result<f64> {
    let count = |n: u32| -> anyhow::Result<f64> {
        let out = Command::new("valgrind")
            .args(["--tool=callgrind", "--callgrind-out-file=/dev/null"])
            .arg(driver)
            .args([mode, &n.to_string()])
            .args(fmus)
            .output()
            .context("valgrind")?;
        let err = String::from_utf8_lossy(&out.stderr);
        if !out.status.success() {
            anyhow::bail!("fmu_driver {mode} failed: {}", err.lines().last().unwrap_or(""));
        }
        let line = err.lines().find(|l| l.contains("Collected :")).context("no callgrind summary")?;
        line.rsplit(':').next().and_then(|x| x.trim().replace(',', "").parse().ok()).with_context(|| format!("cannot parse '{line}'"))
    };
    let (a, b) = (count(2_000)?, count(12_000)?);
    Ok((b - a) / 10_000.0)
}

/// Output of a Python alternative: `key value` lines.
fn python(py: &Path, script: &Path, args: &[String]) -> anyhow::Result<Vec<(String, f64)>> {
    let out = Command::new(py).arg(script).args(args).output().with_context(|| py.display().to_string())?;
    if !out.status.success() {
        anyhow::bail!("{} failed: {}", script.display(), String::from_utf8_lossy(&out.stderr).lines().last().unwrap_or(""));
    }
    Ok(String::from_utf8_lossy(&out.stdout)
        .lines()
        .filter_map(|l| {
            let (k, v) = l.split_once(' ')?;
            Some((k.to_string(), v.trim().parse().ok()?))
        })
        .collect())
}

fn value(kv: &[(String, f64)], k: &str) -> anyhow::Result<f64> {
    kv.iter().find(|(n, _)| n == k).map(|(_, v)| *v).with_context(|| format!("the script printed no '{k}'"))
}

/// Does this `maglev` have the subcommand? (`maglev <cmd> --help` succeeds, or `maglev help`
/// lists it.)
fn has_command(maglev: &Path, cmd: &str) -> bool {
    let ok = Command::new(maglev).args([cmd, "--help"]).output().map(|o| o.status.success()).unwrap_or(false);
    ok || Command::new(maglev)
        .arg("help")
        .output()
        .map(|o| String::from_utf8_lossy(&o.stdout).contains(&format!("maglev {cmd} ")))
        .unwrap_or(false)
}

fn time_command(maglev: &Path, args: &[String]) -> anyhow::Result<Duration> {
    let t0 = Instant::now();
    let out = Command::new(maglev).args(args).output().with_context(|| maglev.display().to_string())?;
    let d = t0.elapsed();
    if !out.status.success() {
        let err = String::from_utf8_lossy(&out.stderr);
        anyhow::bail!("`maglev {}` failed: {}", args.join(" "), err.lines().next().unwrap_or(""));
    }
    Ok(d)
}

/// A rig record of `seconds` at 10 kHz in the measured-data format with a hidden effect
/// (`maglev synth-record`, not timed), and the `maglev diagnose` command that analyses it.
fn diagnose_run(maglev: &Path, dir: &Path, seconds: f64) -> anyhow::Result<(Duration, Option<u64>)> {
    let record = dir.join("record.csv");
    let duration = seconds.to_string();
    let synth: Vec<String> =
        ["synth-record", "--effect", "flux_leakage", "--seed", "1", "--duration", &duration, "--base", "rig-fitted", "--out"]
            .iter()
            .map(|s| s.to_string())
            .chain([record.display().to_string()])
            .collect();
    time_command(maglev, &synth)?;
    let diagnose: Vec<String> = ["diagnose", "--base", "rig-fitted", "--data"]
        .iter()
        .map(|s| s.to_string())
        .chain([record.display().to_string(), "--out".into(), dir.join("out").display().to_string()])
        .collect();
    // The best of 3 for a short record (the machines are shared), one run of a long one.
    let runs = if seconds <= 60.0 { 3 } else { 1 };
    let mut best = Duration::MAX;
    for _ in 0..runs {
        best = best.min(time_command(maglev, &diagnose)?);
    }
    // The work done, from the report (the same in every run).
    let report: Option<serde_json::Value> =
        std::fs::read_to_string(dir.join("out").join("report.json")).ok().and_then(|t| serde_json::from_str(&t).ok());
    Ok((best, report.and_then(|r| r["window_predictions"].as_u64())))
}

fn fmt_ns(ns: f64) -> String {
    if ns >= 1e6 {
        format!("{:.2} ms", ns / 1e6)
    } else if ns >= 1e3 {
        format!("{:.2} µs", ns / 1e3)
    } else {
        format!("{ns:.0} ns")
    }
}

/// The Markdown table, printed row by row as it is measured.
struct Table {
    md: String,
}

impl Table {
    fn new(steps: usize) -> Table {
        println!("maglev bench: h = {H} s, {steps} steps per C-ABI measurement, best of 3; one core\n");
        let head = "| measurement | ours | alternative | ours ÷ theirs |\n|---|---|---|---|";
        println!("{head}");
        Table { md: format!("{head}\n") }
    }

    fn row(&mut self, what: &str, ours: String, theirs: String, ratio: String) {
        println!("| {what} | {ours} | {theirs} | {ratio} |");
        self.md.push_str(&format!("| {what} | {ours} | {theirs} | {ratio} |\n"));
    }

    /// A row of ours alone: no alternative, no ratio.
    fn ours(&mut self, what: &str, ours: String) {
        self.row(what, ours, "—".into(), "—".into());
    }

    /// A row of the alternative alone.
    fn theirs(&mut self, what: &str, theirs: String) {
        self.row(what, "—".into(), theirs, "—".into());
    }
}

/// Run everything, printing the table as it goes; returns the Markdown table.
pub fn run(o: &Options) -> anyhow::Result<String> {
    crate::master::init_logging();
    let paths = abi::packaged_fmus(&o.fmu_dir);
    if paths.is_empty() {
        anyhow::bail!("no .fmu in {} (run `maglev fmu`)", o.fmu_dir.display());
    }
    let libs: Vec<Loaded> = paths.iter().map(|p| abi::load(p)).collect::<Result<_, _>>()?;
    let mut t = Table::new(o.steps);
    let costs = step_rows(&mut t, &libs, o.steps);
    let driver = callgrind_driver(o);
    if let Some(driver) = &driver {
        instruction_rows(&mut t, driver, &libs);
    }
    plant_rhs_rows(&mut t, &libs, o.steps)?;
    let loops = closed_loop_rows(&mut t, &libs, o, driver.as_deref())?;
    python_rows(&mut t, &libs, &costs, &loops, o)?;
    if !o.skip_commands {
        command_rows(&mut t, o)?;
    }
    Ok(t.md)
}

/// Group 1 (numbered as in the module docs): every FMU through its C ABI.
fn step_rows(t: &mut Table, libs: &[Loaded], steps: usize) -> Vec<StepCost> {
    let mut costs = Vec::new();
    for lib in libs {
        // One FMU that cannot run with its start values must not hide the others.
        let c = match step_cost(lib, steps) {
            Ok(c) => c,
            Err(e) => {
                t.ours(&format!("{}: step with start values", lib.id()), format!("failed: {e:#}"));
                continue;
            }
        };
        t.ours(
            &format!("{}: SetReal({} in) + DoStep + GetReal({} out), C ABI", c.id, c.n_in, c.n_out),
            format!("{} /step (DoStep alone {})", fmt_ns(c.ns_per_step), fmt_ns(c.ns_do_step)),
        );
        costs.push(c);
    }
    costs
}

/// `fmu_driver` beside this executable, when instruction counts are asked for and valgrind
/// and the driver are there.
fn callgrind_driver(o: &Options) -> Option<PathBuf> {
    let driver = std::env::current_exe().ok().and_then(|m| m.parent().map(|d| d.join("fmu_driver")))?;
    let have_valgrind = Command::new("valgrind").arg("--version").output().map(|o| o.status.success()).unwrap_or(false);
    (have_valgrind && o.instructions && driver.exists()).then_some(driver)
}

/// Instruction counts per step of every FMU (callgrind).
fn instruction_rows(t: &mut Table, driver: &Path, libs: &[Loaded]) {
    for lib in libs {
        match instructions_per_step(driver, &lib.path) {
            Ok(n) => t.ours(
                &format!("{}: instructions per SetReal + DoStep + GetReal (callgrind, load-independent)", lib.id()),
                format!("{n:.0}"),
            ),
            Err(e) => t.ours(&format!("{}: instructions per step", lib.id()), format!("failed: {e:#}")),
        }
    }
}

/// Group 3: the plant's RHS cost and its levitating DoStep.
fn plant_rhs_rows(t: &mut Table, libs: &[Loaded], steps: usize) -> anyhow::Result<()> {
    let Some(lib) = libs.iter().find(|l| l.id() == "MaglevPlant") else { return Ok(()) };
    let (rhs, rhs_ref, n) = plant_rhs_cost()?;
    let lev = plant_levitating_cost(lib, steps)?;
    t.ours("MaglevPlant: DoStep alone while levitating (u = R i_eq, magnet free), C ABI", fmt_ns(lev));
    t.row(
        &format!(
            "MaglevPlant: one RHS evaluation, compiled kernel (reference RigParams::rhs beside it); {n} per DoStep (RK4, 4 × {} substeps)",
            n / 4
        ),
        format!("{rhs:.1} ns ({rhs_ref:.1} ns); {n} × = {}", fmt_ns(rhs * n as f64)),
        "—".into(),
        format!("levitating DoStep ÷ RHS work = {:.2}", lev / (rhs * n as f64)),
    );
    Ok(())
}

/// What the closed loops leave for the comparison with the alternatives.
struct LoopResults {
    /// ns per step of the MaglevPlant loop through the C ABI.
    loop_ns: Option<f64>,
    /// The 6 mm → 5 mm transient of MaglevPlant + LevitationController (ns/step, trajectory).
    transient: Option<(f64, Vec<f64>)>,
}

/// Group 2, the closed loops: every pair through the C ABI and in the built-in master, its instruction
/// count, and for the plant the internal step's accuracy/speed.
fn closed_loop_rows(t: &mut Table, libs: &[Loaded], o: &Options, driver: Option<&Path>) -> anyhow::Result<LoopResults> {
    let mut r = LoopResults { loop_ns: None, transient: None };
    for (i, j) in closed_loop_pairs(libs) {
        let (a, b) = (&libs[i], &libs[j]);
        let ns = match closed_loop_abi(a, b, o.steps) {
            Ok(ns) => ns,
            Err(e) => {
                t.ours(&format!("{} + {} closed loop", a.id(), b.id()), format!("failed: {e:#}"));
                continue;
            }
        };
        t.ours(
            &format!("{} + {} closed loop, C ABI (Jacobi, 2 × get/set + 2 × DoStep)", a.id(), b.id()),
            format!("{} /step = {:.0}× real time", fmt_ns(ns), H / (ns * 1e-9)),
        );
        master_row(t, a, b, o.master_seconds);
        if a.id() == "MaglevPlant" {
            r.loop_ns = Some(ns);
        }
        // Instructions of the closed loop (callgrind), independent of the machine's load.
        if let Some(driver) = driver {
            loop_instruction_row(t, driver, a, b);
        }
        if a.id() == "MaglevPlant" && a.md.var("h_max").is_some() && a.md.var("gap0").is_some() {
            r.transient = Some(plant_substeps_row(t, a, b, o.steps)?);
        }
    }
    Ok(r)
}

/// The pair in the built-in master, as a real-time factor.
fn master_row(t: &mut Table, a: &Loaded, b: &Loaded, seconds: f64) {
    let what = format!(
        "{} + {} in the built-in master ({} s, recording {} outputs)",
        a.id(),
        b.id(),
        seconds,
        a.md.select(Ty::Real, Causality::Output).len()
    );
    match closed_loop_master(a, b, seconds) {
        Ok(wall_per_s) => t.ours(&what, format!("{:.0}× real time", 1.0 / wall_per_s)),
        Err(e) => t.ours(&what, format!("failed: {e:#}")),
    }
}

fn loop_instruction_row(t: &mut Table, driver: &Path, a: &Loaded, b: &Loaded) {
    match instructions_per_loop_step(driver, &a.path, &b.path) {
        Ok(n) => t.ours(&format!("{} + {} closed loop: instructions per step (callgrind)", a.id(), b.id()), format!("{n:.0}")),
        Err(e) => t.ours(&format!("{} + {} closed loop: instructions per step", a.id(), b.id()), format!("failed: {e:#}")),
    }
}

/// The plant's internal step h_max is the accuracy/speed knob: the default (one RK4 substep
/// per 1e-4 s communication step) against ten substeps (the old default 1e-5 s) on a
/// transient (levitating at 6 mm, controller set-point 5 mm). Returns the default's run.
fn plant_substeps_row(t: &mut Table, a: &Loaded, b: &Loaded, steps: usize) -> anyhow::Result<(f64, Vec<f64>)> {
    let coarse = closed_loop_abi_with(a, b, steps, &[("gap0", 0.006)])?;
    let fine = closed_loop_abi_with(a, b, steps, &[("gap0", 0.006), ("h_max", H / 10.0)])?;
    let name = &a.md.select(Ty::Real, Causality::Output)[0].name;
    let err = fine.1.iter().zip(&coarse.1).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max);
    let span = fine.1.iter().fold(f64::MIN, |m, &x| m.max(x)) - fine.1.iter().fold(f64::MAX, |m, &x| m.min(x));
    t.row(
        &format!(
            "same, plant h_max = 1e-5 s (10 RK4 substeps instead of the default 1); max \\|Δ{name}\\| over a {:.0} mm transient",
            span * 1e3
        ),
        format!("{} /step = {:.0}× real time", fmt_ns(fine.0), H / (fine.0 * 1e-9)),
        "—".into(),
        format!("Δ{name} ≤ {err:.1e} m"),
    );
    Ok(coarse)
}

/// Group 4, the alternatives (Python venv with fmpy, pythonfmu, scipy).
fn python_rows(t: &mut Table, libs: &[Loaded], costs: &[StepCost], loops: &LoopResults, o: &Options) -> anyhow::Result<()> {
    let Some(py) = &o.python else {
        t.theirs("Python alternatives", "not available (no Python venv: set MAGLEV_PYTHON or run scripts/setup-venv.sh)".into());
        return Ok(());
    };
    let alt = crate::package::workspace_root().join("crates/maglev-cli/benches/alternatives");
    let plant = libs.iter().find(|l| l.id() == "MaglevPlant");
    let tmp = std::env::temp_dir().join(format!("maglev-bench-{}", std::process::id()));
    std::fs::create_dir_all(&tmp).with_context(|| format!("creating {}", tmp.display()))?;
    if let (Some(plant), Some(c)) = (plant, costs.iter().find(|c| c.id == "MaglevPlant")) {
        pythonfmu_rows(t, py, &alt, &tmp, plant, c, o.python_seconds);
    }
    if let (Some(_), Some((ns, traj))) = (loops.loop_ns, &loops.transient) {
        scipy_row(t, py, &alt, *ns, traj, o.python_seconds)?;
    }
    let _ = std::fs::remove_dir_all(&tmp);
    Ok(())
}

/// The same plant in Python (pythonfmu) driven from fmpy, against ours through the C ABI and
/// driven by the same fmpy script.
fn pythonfmu_rows(t: &mut Table, py: &Path, alt: &Path, tmp: &Path, plant: &Loaded, c: &StepCost, seconds: f64) {
    let n_py = ((seconds / H) as usize).max(100).to_string();
    let res = python(py, &alt.join("plant_pythonfmu.py"), &["--build".into(), tmp.display().to_string()]).and_then(|_| {
        let fmu = tmp.join("PyMaglevPlant.fmu");
        let theirs = python(py, &alt.join("drive_fmpy.py"), &[fmu.display().to_string(), n_py.clone()])?;
        let ours = python(py, &alt.join("drive_fmpy.py"), &[plant.path.display().to_string(), n_py.clone()])?;
        Ok((value(&theirs, "ns_per_step")?, value(&ours, "ns_per_step")?, value(&theirs, "gap_end")?, value(&ours, "gap_end")?))
    });
    match res {
        Ok((theirs, ours_fmpy, g_theirs, g_ours)) => {
            t.row(
                "Plant step, ours (C ABI) vs the same plant in Python (pythonfmu) driven from fmpy",
                fmt_ns(c.ns_per_step),
                fmt_ns(theirs),
                format!("1/{:.0}", theirs / c.ns_per_step),
            );
            t.row(
                &format!(
                    "Plant step, both driven by the same fmpy loop (gap after 30 ms at 4 V: {:.9} vs {:.9} mm)",
                    g_ours * 1e3,
                    g_theirs * 1e3
                ),
                fmt_ns(ours_fmpy),
                fmt_ns(theirs),
                format!("1/{:.1}", theirs / ours_fmpy),
            );
        }
        Err(e) => t.theirs("pythonfmu plant in fmpy", format!("failed: {e:#}")),
    }
}

/// The closed loop 6 → 5 mm, ours through the C ABI (`ns` per step, trajectory `traj`)
/// against scipy's solve_ivp with a Python controller.
fn scipy_row(t: &mut Table, py: &Path, alt: &Path, ns: f64, traj: &[f64], seconds: f64) -> anyhow::Result<()> {
    match python(py, &alt.join("closed_loop_scipy.py"), &[seconds.to_string()]) {
        Ok(kv) => {
            let wall = value(&kv, "wall_s")?;
            let rtf = seconds / wall;
            let ours_rtf = H / (ns * 1e-9);
            let n = (seconds / H).round() as usize;
            let ours_gap = traj.get(n).copied().unwrap_or(f64::NAN);
            t.row(
                &format!(
                    "Closed loop 6 → 5 mm, ours (C ABI) vs scipy solve_ivp (RK45, rtol 1e-8, per sample; Python controller; {:.0} RHS/sample); gap at {} s: {:.6} vs {:.6} mm",
                    value(&kv, "rhs_evals")? / n as f64,
                    seconds,
                    ours_gap * 1e3,
                    value(&kv, "gap_end")? * 1e3
                ),
                format!("{ours_rtf:.0}× real time"),
                format!("{rtf:.2}× real time"),
                format!("1/{:.0} (time)", ours_rtf / rtf),
            );
        }
        Err(e) => t.theirs("scipy closed loop", format!("failed: {e:#}")),
    }
    Ok(())
}

/// Group 5: the wall time of diagnose and sweep.
fn command_rows(t: &mut Table, o: &Options) -> anyhow::Result<()> {
    match &o.maglev {
        Some(m) if has_command(m, "diagnose") => {
            let tmp = std::env::temp_dir().join(format!("maglev-bench-diag-{}", std::process::id()));
            std::fs::create_dir_all(&tmp).with_context(|| format!("creating {}", tmp.display()))?;
            // The wall time, and the diagnosis time per second of record (a ratio: below 1,
            // faster than the record).
            for seconds in [12.0, 600.0] {
                match diagnose_run(m, &tmp, seconds) {
                    Ok((d, predictions)) => t.ours(
                        &format!("`maglev diagnose --base rig-fitted`, {seconds} s record at 10 kHz (synth-record, flux leakage): wall time (with the report, plots and FMU), and per second of record (aim: at most 0.1); window predictions run (20 ms each), per second of record"),
                        format!(
                            "{:.2} s, {:.3} s/s; {}",
                            d.as_secs_f64(),
                            d.as_secs_f64() / seconds,
                            predictions.map_or("-".into(), |p| format!("{p} predictions, {:.0}/s", p as f64 / seconds))
                        ),
                    ),
                    Err(e) => t.ours(&format!("`maglev diagnose`, {seconds} s record at 10 kHz"), format!("failed: {e:#}")),
                }
            }
            let _ = std::fs::remove_dir_all(&tmp);
        }
        _ => t.ours("`maglev diagnose`, 12 s record at 10 kHz", "not available in this build".into()),
    }
    match &o.maglev {
        Some(m) if has_command(m, "sweep") => {
            let tmp = std::env::temp_dir().join(format!("maglev-bench-sweep-{}", std::process::id()));
            let args: Vec<String> =
                ["sweep", "--no-build", "--out"].iter().map(|s| s.to_string()).chain([tmp.display().to_string()]).collect();
            match time_command(m, &args) {
                Ok(d) => t.ours("`maglev sweep` (seed-000 stability sweep, default grid)", format!("{:.2} s", d.as_secs_f64())),
                Err(e) => t.ours("`maglev sweep`", format!("failed: {e:#}")),
            }
            let _ = std::fs::remove_dir_all(&tmp);
        }
        _ => t.ours("`maglev sweep` (seed-000 stability sweep)", "not available in this build".into()),
    }
    Ok(())
}
