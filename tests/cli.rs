//! The `maglev` command line: bad use is an error naming the problem, and output piped into
//! a reader that stops early (`maglev help | head -1`) ends quietly.

mod common;

use std::process::{Command, Stdio};

fn maglev() -> Command {
    Command::new(common::maglev_bin())
}

#[test]
fn unknown_commands_and_arguments_are_errors_that_name_them() {
    let out = maglev().arg("levitate").output().unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("unknown command 'levitate'"));
    let out = maglev().args(["bench", "--steps", "many"]).output().unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--steps needs a number"));
    // --set cannot reach the crossing's fixed configuration: refused, not silently ignored.
    let out = maglev().args(["simulate", "crossing", "--set", "controller.k_t=1e4", "--out", "/nonexistent-maglev-out"]).output().unwrap();
    assert!(!out.status.success());
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("--set does not apply to scenario 'crossing'"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn a_reader_that_closes_the_pipe_early_ends_the_output_without_a_panic() {
    // A pipe whose read end is closed before `maglev` starts: its first print fails (EPIPE).
    let mut fds = [0i32; 2];
    assert_eq!(unsafe { libc::pipe(fds.as_mut_ptr()) }, 0);
    unsafe { libc::close(fds[0]) };
    let write_end = unsafe { <std::os::fd::OwnedFd as std::os::fd::FromRawFd>::from_raw_fd(fds[1]) };
    let out = maglev().arg("help").stdout(Stdio::from(write_end)).stderr(Stdio::piped()).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!err.contains("panicked"), "maglev panicked on a closed pipe: {err}");
    // Ended by SIGPIPE, as `head`'s writers are, not by an error exit of its own.
    use std::os::unix::process::ExitStatusExt;
    assert_eq!(out.status.signal(), Some(libc::SIGPIPE), "{:?}", out.status);
}

/// `maglev help` lists every command exactly once (it once listed `ssp` and `coupling` twice).
#[test]
fn help_lists_every_command_once() {
    let out = maglev().arg("help").output().unwrap();
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    let listed: Vec<&str> = text
        .lines()
        .filter_map(|l| l.trim_start().strip_prefix("maglev "))
        .filter_map(|l| l.split_whitespace().next())
        .filter(|c| c.starts_with(|ch: char| ch.is_ascii_lowercase()))
        .collect();
    let commands = [
        "fmu",
        "simulate",
        "poles",
        "sweep",
        "bridge-poles",
        "bridge-sweep",
        "fit-force",
        "static-data",
        "ssp",
        "coupling",
        "interface",
        "bench",
        "diagnose",
        "synth-record",
        "crossing",
        "montecarlo",
        "task",
        "gather",
        "help",
    ];
    for cmd in commands {
        assert_eq!(listed.iter().filter(|&&c| c == cmd).count(), 1, "'{cmd}' in:\n{text}");
    }
    assert_eq!(listed.len(), commands.len(), "{listed:?}");
}

/// `maglev fmu` takes no arguments: a stray one is refused before anything is built.
#[test]
fn fmu_refuses_arguments() {
    let out = maglev().args(["fmu", "--release"]).output().unwrap();
    assert!(!out.status.success());
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("fmu: unexpected argument '--release'"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}
