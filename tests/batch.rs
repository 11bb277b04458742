//! Batches as plans (crate maglev_cli::batch), without a Slurm: the plan/run/gather route gives
//! what the local pool gives, a failed task is named with its parameters while the others
//! complete, nothing but a whole result file of the plan is taken, and bad input is an error
//! naming the problem. (tests/slurm.rs runs the same through a real Slurm.)

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn maglev(args: &[&str]) -> Output {
    common::fmus();
    Command::new(common::maglev_bin()).args(args).output().unwrap()
}

fn ok(out: &Output, what: &str) {
    assert!(out.status.success(), "{what}: {}\n{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("maglev-batch-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

const SMALL: [&str; 8] = ["--nk", "3", "--nd", "2", "--k-max", "3e4", "--t-end", "2.5"];

/// A small sweep grid through a plan, its chunks run one by one with `maglev task` and
/// gathered, gives the sweep.csv and sweep.png of the local pool byte for byte; the plan is
/// JSON lines with each task's parameters.
#[test]
fn plan_run_gather_gives_what_the_local_pool_gives() {
    let d = tmp("route");
    let (local, planned) = (d.join("local"), d.join("plan"));
    let mut a = vec!["sweep", "--no-build", "--out", s(&local)];
    a.extend(SMALL);
    ok(&maglev(&a), "sweep local");
    let mut a = vec!["sweep", "--no-build", "--out", s(&planned), "--engine", "plan", "--chunk", "5"];
    a.extend(SMALL);
    let out = maglev(&a);
    ok(&out, "sweep --engine plan");
    let plan = planned.join("sweep.batch/plan.jsonl");
    let text = std::fs::read_to_string(&plan).unwrap();
    let lines: Vec<serde_json::Value> = text.lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    assert_eq!(lines.len(), 1 + 12, "a header and 2 x 3 x 2 tasks:\n{text}");
    assert_eq!(lines[0]["tasks"], 12);
    assert_eq!(lines[0]["chunk"], 5);
    assert_eq!(lines[0]["spec"]["kind"], "sweep");
    assert_eq!(lines[3]["task"], 2);
    assert_eq!(lines[3]["params"]["k_t"].as_f64(), Some(2e3 * 15f64.sqrt()));
    assert!(lines[3]["params"]["T_delay"].is_number());
    assert!(!planned.join("sweep.csv").exists(), "a plan alone writes no output");
    let script = std::fs::read_to_string(planned.join("sweep.batch/job.sh")).unwrap();
    assert!(script.contains("#SBATCH --array=0-2") && script.contains("--chunk \"$SLURM_ARRAY_TASK_ID\""), "{script}");
    for c in ["0", "1", "2"] {
        ok(&maglev(&["task", s(&plan), "--chunk", c]), "task --chunk");
    }
    // A chunk run again finds its results and runs nothing.
    let again = maglev(&["task", s(&plan), "--chunk", "1"]);
    ok(&again, "task --chunk again");
    assert!(
        String::from_utf8_lossy(&again.stderr).contains("0 of 5 tasks run (5 had a result already)"),
        "{}",
        String::from_utf8_lossy(&again.stderr)
    );
    let g = maglev(&["gather", s(&plan)]);
    ok(&g, "gather");
    for f in ["sweep.csv", "sweep.png"] {
        assert_eq!(std::fs::read(local.join(f)).unwrap(), std::fs::read(planned.join(f)).unwrap(), "{f} differs from the local run's");
    }
    let _ = std::fs::remove_dir_all(&d);
}

/// One crossing with an impossible speed fails, named with its parameters; the other runs,
/// its trajectory and plot are written, the gathered outputs say what is missing, and the
/// command ends with an error.
#[test]
fn a_failed_task_is_named_with_its_parameters_and_the_others_complete() {
    let d = tmp("failed");
    let out = maglev(&["crossing", "--no-build", "--out", s(&d), "--speeds", "20,-5", "--controllers", "fl"]);
    assert!(!out.status.success(), "a batch with a failed task must end with an error");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("task 1 (speed = -5 m/s, controller fl): failed: crossing speed -5 m/s must be > 0"), "{err}");
    assert!(err.contains("1 of 2 tasks have no result"), "{err}");
    assert!(d.join("crossing-fl-20ms.csv").exists() && d.join("crossing-fl.png").exists());
    assert!(!d.join("crossing-fl--5ms.csv").exists());
    let missing = std::fs::read_to_string(d.join("crossing.missing.txt")).unwrap();
    assert!(missing.contains("task 1 (speed = -5 m/s, controller fl)"), "{missing}");
    // All good the next time: the stale list goes.
    ok(&maglev(&["crossing", "--no-build", "--out", s(&d), "--speeds", "20", "--controllers", "fl"]), "crossing");
    assert!(!d.join("crossing.missing.txt").exists());
    let _ = std::fs::remove_dir_all(&d);
}

/// A result file that is not whole, or of another plan, is no result: the gather names the
/// task as missing instead of taking it; a temporary file of a writer is not counted.
#[test]
fn only_whole_result_files_of_the_plan_are_taken() {
    let d = tmp("partial");
    let out = maglev(&["montecarlo", "--no-build", "--out", s(&d), "--samples", "3", "--engine", "plan"]);
    ok(&out, "montecarlo --engine plan");
    let plan = d.join("montecarlo.batch/plan.jsonl");
    ok(&maglev(&["task", s(&plan), "--chunk", "0"]), "task");
    let tasks = d.join("montecarlo.batch/tasks");
    let whole = std::fs::read_to_string(tasks.join("000001.json")).unwrap();
    std::fs::write(tasks.join("000001.json"), &whole[..whole.len() / 2]).unwrap();
    let other = whole.replacen("\"plan\":\"", "\"plan\":\"x", 1);
    std::fs::write(tasks.join("000002.json"), other).unwrap();
    std::fs::write(tasks.join(".000002.json.1234.part"), &whole[..10]).unwrap();
    let g = maglev(&["gather", s(&plan)]);
    assert!(!g.status.success());
    let err = String::from_utf8_lossy(&g.stderr);
    assert!(err.contains("task 1 (sample 1, seed 1000001") && err.contains("unreadable result file"), "{err}");
    assert!(err.contains("task 2 (sample 2, seed 1000002") && err.contains("of another plan"), "{err}");
    assert!(err.contains("2 of 3 tasks have no result"), "{err}");
    let csv = std::fs::read_to_string(d.join("montecarlo.csv")).unwrap();
    let rows: Vec<&str> = csv.lines().skip(1).collect();
    assert_eq!(rows.len(), 3, "{csv}");
    assert!(rows[0].ends_with(",\"\""), "{csv}");
    assert!(rows[1].contains("missing: no result: unreadable result file") && rows[2].contains("missing"), "{csv}");
    let _ = std::fs::remove_dir_all(&d);
}

/// A malformed plan, a task or chunk out of range, a pattern matching nothing: an error that
/// names the problem, nothing run.
#[test]
fn bad_plans_indices_and_patterns_are_errors_naming_them() {
    let d = tmp("bad");
    let bad = d.join("plan.jsonl");
    std::fs::write(&bad, "{\"not\": \"a plan\"}\n").unwrap();
    let out = maglev(&["task", s(&bad), "--task", "0"]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("plan.jsonl:1: not a plan header"), "{err}");

    let mut a = vec!["sweep", "--no-build", "--out", s(&d), "--engine", "plan", "--chunk", "4"];
    a.extend(SMALL);
    ok(&maglev(&a), "sweep --engine plan");
    let plan = d.join("sweep.batch/plan.jsonl");
    let out = maglev(&["task", s(&plan), "--task", "12"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("task 12 is out of range: the plan"), "{}", String::from_utf8_lossy(&out.stderr));
    let out = maglev(&["task", s(&plan), "--chunk", "3"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("chunk 3 is out of range"), "{}", String::from_utf8_lossy(&out.stderr));
    // A task line edited into nonsense.
    let text = std::fs::read_to_string(&plan).unwrap();
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    lines[2] = "{\"task\":1,\"params\":{\"k_t\":\"stiff\"}}".into();
    std::fs::write(&plan, lines.join("\n") + "\n").unwrap();
    let out = maglev(&["task", s(&plan), "--task", "1"]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("task 1") && err.contains("stiff"), "{err}");
    lines.truncate(5);
    std::fs::write(&plan, lines.join("\n") + "\n").unwrap();
    let out = maglev(&["gather", s(&plan)]);
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("the header says 12 tasks, the file has 4"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );

    let out = maglev(&["diagnose", "--data", &format!("{}/*.csv", d.display()), "--base", "rig-fitted", "--out", s(&d)]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("the pattern matches no file"), "{}", String::from_utf8_lossy(&out.stderr));
    let _ = std::fs::remove_dir_all(&d);
}
