//! `fmu_driver`: drives every packaged FMU through its C ABI (dlopen of the `.so` inside the
//! `.fmu`), for memory checking and profiling under valgrind:
//!
//! ```text
//! fmu_driver cycle [ROUNDS] [FMU...]   instantiate / setup / init / set / step / get /
//!                                       FMU state get-set-serialize-deserialize-free /
//!                                       bad calls / reset / terminate / free, ROUNDS times
//! fmu_driver steps N [FMU...]           N communication steps of 1e-4 s (profiling)
//! fmu_driver loop N A.fmu B.fmu         N steps of the closed loop of A and B, wired by
//!                                       name (profiling)
//! ```
//!
//! Without FMU paths: every `.fmu` in `target/fmu`. Exit status 1 on any unexpected status.
//! `scripts/memcheck.sh` runs `cycle` under `valgrind --leak-check=full --error-exitcode=1`.

use anyhow::Context;
use maglev_cli::abi::{self, Causality, Loaded, Slave, Ty};
use std::path::PathBuf;
use std::process::ExitCode;
use std::ptr::null_mut;

fn expect(s: u32, want: u32, what: &str, id: &str) -> anyhow::Result<()> {
    if s == want {
        Ok(())
    } else {
        Err(anyhow::anyhow!("{id}: {what} returned {s}, expected {want}"))
    }
}

/// One full life of an instance, with every kind of call a master makes (and some it must not).
fn cycle(lib: &Loaded, round: usize) -> anyhow::Result<()> {
    let id = lib.id().to_string();
    let s = Slave::new(lib, &format!("{id}-{round}"), round.is_multiple_of(2))?;
    let b = &lib.b;
    let ins: Vec<u32> = lib.md.select(Ty::Real, Causality::Input).iter().map(|v| v.vr).collect();
    let xin: Vec<f64> = lib.md.select(Ty::Real, Causality::Input).iter().map(|v| v.start_f64().unwrap_or(0.0)).collect();
    let outs: Vec<u32> = lib.md.select(Ty::Real, Causality::Output).iter().map(|v| v.vr).collect();
    let ints: Vec<u32> = lib.md.variables.iter().filter(|v| v.ty == Ty::Integer).map(|v| v.vr).collect();
    let bools: Vec<u32> = lib.md.variables.iter().filter(|v| v.ty == Ty::Boolean).map(|v| v.vr).collect();
    let mut y = vec![0.0; outs.len()];
    let mut yi = vec![0; ints.len()];
    let mut yb = vec![0; bools.len()];
    unsafe {
        if round.is_multiple_of(3) {
            let cats: Vec<std::ffi::CString> = lib.md.log_categories.iter().map(|c| std::ffi::CString::new(c.as_str()).unwrap()).collect();
            let p: Vec<*const i8> = cats.iter().map(|c| c.as_ptr()).collect();
            expect(b.fmi2SetDebugLogging(s.c, 1, p.len(), p.as_ptr()), abi::OK, "fmi2SetDebugLogging", &id)?;
        }
        // A call in the wrong state: error, logged; then reset.
        expect(b.fmi2DoStep(s.c, 0.0, 1e-4, 1), abi::ERROR, "fmi2DoStep before init", &id)?;
        expect(b.fmi2Reset(s.c), abi::OK, "fmi2Reset", &id)?;
        expect(b.fmi2SetupExperiment(s.c, 1, 1e-6, 0.0, 1, 10.0), abi::OK, "fmi2SetupExperiment", &id)?;
        expect(b.fmi2EnterInitializationMode(s.c), abi::OK, "fmi2EnterInitializationMode", &id)?;
        expect(s.set_real(&ins, &xin), abi::OK, "fmi2SetReal(inputs)", &id)?;
        expect(s.get_real(&outs, &mut y), abi::OK, "fmi2GetReal(outputs)", &id)?;
        expect(b.fmi2ExitInitializationMode(s.c), abi::OK, "fmi2ExitInitializationMode", &id)?;
        let mut t = 0.0;
        let mut saved = null_mut();
        for k in 0..200 {
            expect(s.set_real(&ins, &xin), abi::OK, "fmi2SetReal", &id)?;
            expect(s.do_step(t, 1e-4), abi::OK, "fmi2DoStep", &id)?;
            t += 1e-4;
            expect(s.get_real(&outs, &mut y), abi::OK, "fmi2GetReal", &id)?;
            expect(b.fmi2GetInteger(s.c, ints.as_ptr(), ints.len(), yi.as_mut_ptr()), abi::OK, "fmi2GetInteger", &id)?;
            expect(b.fmi2GetBoolean(s.c, bools.as_ptr(), bools.len(), yb.as_mut_ptr()), abi::OK, "fmi2GetBoolean", &id)?;
            if k == 50 {
                expect(b.fmi2GetFMUstate(s.c, &mut saved), abi::OK, "fmi2GetFMUstate", &id)?;
            }
            if k == 100 {
                // Overwrite the saved state in place, serialize, deserialize into a new one.
                expect(b.fmi2GetFMUstate(s.c, &mut saved), abi::OK, "fmi2GetFMUstate (overwrite)", &id)?;
                let mut size = 0usize;
                expect(b.fmi2SerializedFMUstateSize(s.c, saved, &mut size), abi::OK, "fmi2SerializedFMUstateSize", &id)?;
                let mut buf = vec![0i8; size];
                expect(b.fmi2SerializeFMUstate(s.c, saved, buf.as_mut_ptr(), size), abi::OK, "fmi2SerializeFMUstate", &id)?;
                let mut copy = null_mut();
                expect(b.fmi2DeSerializeFMUstate(s.c, buf.as_ptr(), size, &mut copy), abi::OK, "fmi2DeSerializeFMUstate", &id)?;
                // Corrupted bytes are refused (and put the instance in the error state).
                buf[size / 2] ^= 0x55;
                let mut bad = null_mut();
                expect(b.fmi2DeSerializeFMUstate(s.c, buf.as_ptr(), size, &mut bad), abi::ERROR, "fmi2DeSerializeFMUstate(corrupt)", &id)?;
                expect(b.fmi2SetFMUstate(s.c, copy), abi::OK, "fmi2SetFMUstate (from error)", &id)?;
                expect(b.fmi2FreeFMUstate(s.c, &mut copy), abi::OK, "fmi2FreeFMUstate", &id)?;
            }
            if k == 150 {
                expect(b.fmi2SetFMUstate(s.c, saved), abi::OK, "fmi2SetFMUstate", &id)?;
                t = 101.0 * 1e-4;
            }
        }
        // Bad values: NaN input, unknown value reference.
        if let Some(&vr) = ins.first() {
            expect(s.set_real(&[vr], &[f64::NAN]), abi::ERROR, "fmi2SetReal(NaN)", &id)?;
            expect(b.fmi2Reset(s.c), abi::OK, "fmi2Reset after error", &id)?;
        }
        expect(s.get_real(&[u32::MAX], &mut [0.0]), abi::ERROR, "fmi2GetReal(unknown vr)", &id)?;
        // Leave one FMU state for fmi2FreeInstance to free when the round is odd.
        if round.is_multiple_of(2) {
            expect(b.fmi2FreeFMUstate(s.c, &mut saved), abi::OK, "fmi2FreeFMUstate", &id)?;
        }
        if round % 4 == 1 {
            expect(b.fmi2Reset(s.c), abi::OK, "fmi2Reset", &id)?;
            s.initialize(0.0)?;
            expect(s.do_step(0.0, 1e-4), abi::OK, "fmi2DoStep after reset", &id)?;
            expect(b.fmi2Terminate(s.c), abi::OK, "fmi2Terminate", &id)?;
        }
    }
    Ok(())
}

fn steps(lib: &Loaded, n: usize) -> anyhow::Result<()> {
    let s = Slave::new(lib, "steps", false)?;
    let ins: Vec<u32> = lib.md.select(Ty::Real, Causality::Input).iter().map(|v| v.vr).collect();
    let xin: Vec<f64> = lib.md.select(Ty::Real, Causality::Input).iter().map(|v| v.start_f64().unwrap_or(0.0)).collect();
    let outs: Vec<u32> = lib.md.select(Ty::Real, Causality::Output).iter().map(|v| v.vr).collect();
    let mut y = vec![0.0; outs.len()];
    s.initialize(0.0)?;
    for k in 0..n {
        expect(s.set_real(&ins, &xin), abi::OK, "fmi2SetReal", lib.id())?;
        expect(s.do_step(k as f64 * 1e-4, 1e-4), abi::OK, "fmi2DoStep", lib.id())?;
        expect(s.get_real(&outs, &mut y), abi::OK, "fmi2GetReal", lib.id())?;
    }
    Ok(())
}

fn run(args: &[String]) -> anyhow::Result<()> {
    let mode = args.first().map(String::as_str).unwrap_or("cycle");
    if mode == "loop" {
        let n: usize = args.get(1).and_then(|s| s.parse().ok()).context("usage: fmu_driver loop N A.fmu B.fmu")?;
        let (Some(a), Some(b)) = (args.get(2), args.get(3)) else {
            anyhow::bail!("usage: fmu_driver loop N A.fmu B.fmu");
        };
        let (a, b) = (abi::load(std::path::Path::new(a))?, abi::load(std::path::Path::new(b))?);
        let mut traj = vec![0.0; n];
        maglev_cli::bench::closed_loop_run(&a, &b, &[], &mut traj)?;
        println!("{} + {}: {n} closed-loop steps ok", a.id(), b.id());
        return Ok(());
    }
    let n: usize = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(if mode == "steps" { 100_000 } else { 20 });
    let mut paths: Vec<PathBuf> = args.iter().skip(2).map(PathBuf::from).collect();
    if paths.is_empty() {
        paths = abi::packaged_fmus(&maglev_cli::package::fmu_dir());
    }
    if paths.is_empty() {
        anyhow::bail!("no .fmu found (run `maglev fmu`)");
    }
    // No `log` backend: the FMUs' messages (bad calls on purpose) are dropped.
    for p in &paths {
        let lib = abi::load(p)?;
        match mode {
            "cycle" => {
                for r in 0..n {
                    cycle(&lib, r)?;
                }
                println!("{}: {n} instantiate/step/state/free cycles ok", lib.id());
            }
            "steps" => {
                steps(&lib, n)?;
                println!("{}: {n} steps ok", lib.id());
            }
            m => anyhow::bail!("unknown mode '{m}' (cycle, steps or loop)"),
        }
    }
    // Load the same FMU twice more (a fresh dlopen each) and free everything again.
    if mode == "cycle" {
        for p in &paths {
            for _ in 0..2 {
                let lib = abi::load(p)?;
                cycle(&lib, 1)?;
            }
        }
    }
    Ok(())
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    match run(&args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("fmu_driver: {e:#}");
            ExitCode::FAILURE
        }
    }
}
