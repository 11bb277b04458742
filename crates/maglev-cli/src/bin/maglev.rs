//! `maglev`: package the FMUs and run the papers' scenarios and analyses through the
//! built-in master. The subcommands, their options and the function that runs each are in
//! `maglev_cli::cli` (one module per subcommand); `maglev help` lists them.

use maglev_cli::cli::{self, Command};
use std::process::ExitCode;

fn main() -> ExitCode {
    // Output piped into `head` and the like: end quietly when the reader goes away, as Unix
    // tools do, instead of panicking on the failed print (Rust ignores SIGPIPE by default).
    // SAFETY: restoring a signal's default disposition at start-up, before any thread exists.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    // The allocator keeps what is freed for reuse instead of handing it back to the kernel
    // and faulting it in again: a diagnosis frees and refills gigabytes of window buffers on a
    // long record (7 million page faults, a quarter of the CPU time in the kernel, before).
    // SAFETY: glibc's allocator options, set at start-up before any thread exists.
    #[cfg(target_env = "gnu")]
    unsafe {
        libc::mallopt(libc::M_TRIM_THRESHOLD, i32::MAX);
        libc::mallopt(libc::M_MMAP_THRESHOLD, 32 << 20);
    }
    let result = match cli::parse_or_exit(std::env::args_os()).command {
        Command::Fmu(a) => cli::fmu::run(a),
        Command::Simulate(a) => cli::simulate::run(a),
        Command::Poles(a) => cli::poles::run(a),
        Command::Sweep(a) => cli::sweep::run(a),
        Command::BridgePoles(a) => cli::bridge_poles::run(a),
        Command::BridgeSweep(a) => cli::bridge_sweep::run(a),
        Command::FitForce(a) => cli::fit_force::run(a),
        Command::StaticData(a) => cli::static_data::run(a),
        Command::Interface(a) => cli::interface::run(a),
        Command::Ssp(a) => cli::ssp::run(a),
        Command::Coupling(a) => cli::coupling::run(a),
        Command::Bench(a) => cli::bench::run(a),
        Command::Diagnose(a) => cli::diagnose::run(a),
        Command::SynthRecord(a) => cli::synth_record::run(a),
        Command::Crossing(a) => cli::crossing::run(a),
        Command::Montecarlo(a) => cli::montecarlo::run(a),
        Command::Task(a) => cli::task::run(a),
        Command::Gather(a) => cli::gather::run(a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            cli::report(&e);
            ExitCode::FAILURE
        }
    }
}
