//! Batches through a real Slurm (`--engine slurm`): the single-node Slurm that
//! `bash scripts/slurm-test.sh` starts (scripts/test.sh calls it). Without a Slurm these tests
//! are not run: cargo lists them as ignored, with the command that runs them.
//!
//! - the default `maglev sweep` grid gives the sweep.csv (and sweep.png) of `--engine local`,
//!   byte for byte;
//! - a batch diagnosis of the example records gives the reports of the local batch (timing
//!   fields aside) and the same summary table;
//! - a task with an impossible parameter fails, is resubmitted once, and is named with its
//!   parameters; the others complete and the outputs say what is missing.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const WHY: &str = "needs a running Slurm: bash scripts/slurm-test.sh starts a single-node one and runs these";

fn require_slurm() {
    let out = Command::new("sinfo").args(["-h", "-o", "%t"]).output();
    match out {
        Ok(o) if o.status.success() && !String::from_utf8_lossy(&o.stdout).trim().is_empty() => {}
        _ => panic!("no Slurm answers here (sinfo failed): {WHY}"),
    }
}

fn maglev(args: &[&str]) -> Output {
    common::fmus();
    Command::new(common::maglev_bin()).args(args).output().unwrap()
}

fn ok(out: &Output, what: &str) {
    assert!(out.status.success(), "{what}: {}\n{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
}

fn tmp(name: &str) -> PathBuf {
    // Under the workspace's target/ (on the file system the Slurm node sees, as a cluster's
    // shared one), not a private /tmp.
    let d = maglev_cli::package::target_dir().join("slurm-tests").join(format!("{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
#[ignore = "needs a running Slurm: bash scripts/slurm-test.sh starts a single-node one and runs these"]
fn the_default_sweep_on_slurm_is_byte_for_byte_the_local_one() {
    require_slurm();
    let d = tmp("sweep");
    let (local, slurm) = (d.join("local"), d.join("slurm"));
    ok(&maglev(&["sweep", "--no-build", "--out", s(&local)]), "sweep --engine local");
    // 540 cells in 6 array elements (the default chunk would put the whole grid in one).
    let out = maglev(&["sweep", "--no-build", "--out", s(&slurm), "--engine", "slurm", "--chunk", "90", "--poll", "1"]);
    ok(&out, "sweep --engine slurm");
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("submitted job") && text.contains("in 6 array elements"), "{text}");
    for f in ["sweep.csv", "sweep.png"] {
        assert!(std::fs::read(local.join(f)).unwrap() == std::fs::read(slurm.join(f)).unwrap(), "{f}: Slurm and local differ");
    }
    let jobs: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(slurm.join("sweep.batch/jobs.json")).unwrap()).unwrap();
    assert_eq!(jobs["list"].as_array().unwrap().len(), 1, "nothing failed, nothing resubmitted: {jobs}");
    let _ = std::fs::remove_dir_all(&d);
}

/// report.json without its timing fields (`timing_s`, and every candidate's `seconds`: in
/// `candidates`, the forward selection's rounds and its stop).
fn without_timing(text: &str) -> serde_json::Value {
    fn strip(v: &mut serde_json::Value) {
        match v {
            serde_json::Value::Object(m) => {
                m.remove("timing_s");
                m.remove("seconds");
                m.values_mut().for_each(strip);
            }
            serde_json::Value::Array(a) => a.iter_mut().for_each(strip),
            _ => {}
        }
    }
    let mut v: serde_json::Value = serde_json::from_str(text).unwrap();
    strip(&mut v);
    v
}

/// report.md without its timing (the line "Run time: ...").
fn md_without_timing(text: &str) -> String {
    text.lines().filter(|l| !l.starts_with("Run time:")).collect::<Vec<_>>().join("\n")
}

#[test]
#[ignore = "needs a running Slurm: bash scripts/slurm-test.sh starts a single-node one and runs these"]
fn a_batch_diagnosis_on_slurm_gives_the_local_reports() {
    require_slurm();
    let d = tmp("diagnose");
    // The example records against the bases their truth files name.
    let batches = [("rig-fitted", "examples/records/rig_[ps]*.csv.gz", 2), ("rig-empirical", "examples/records/rig_f*.csv.gz", 1)];
    let root = maglev_cli::package::workspace_root();
    for (base, pattern, n) in batches {
        let pattern = root.join(pattern).display().to_string();
        let (local, slurm) = (d.join(format!("{base}-local")), d.join(format!("{base}-slurm")));
        ok(&maglev(&["diagnose", "--no-build", "--quiet", "--data", &pattern, "--base", base, "--out", s(&local)]), "diagnose local");
        let out = maglev(&[
            "diagnose",
            "--no-build",
            "--quiet",
            "--data",
            &pattern,
            "--base",
            base,
            "--out",
            s(&slurm),
            "--engine",
            "slurm",
            "--chunk",
            "1",
            "--poll",
            "1",
        ]);
        ok(&out, "diagnose --engine slurm");
        for f in ["summary.md", "summary.csv"] {
            assert_eq!(std::fs::read_to_string(local.join(f)).unwrap(), std::fs::read_to_string(slurm.join(f)).unwrap(), "{base}: {f}");
        }
        let records: Vec<PathBuf> =
            std::fs::read_dir(&local).unwrap().map(|e| e.unwrap().path()).filter(|p| p.join("report.json").exists()).collect();
        assert_eq!(records.len(), n, "{base}: {records:?}");
        for r in records {
            let name = r.file_name().unwrap();
            let other = slurm.join(name);
            let read = |p: &Path| std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
            assert_eq!(
                without_timing(&read(&r.join("report.json"))),
                without_timing(&read(&other.join("report.json"))),
                "{name:?}: report.json"
            );
            assert_eq!(
                md_without_timing(&read(&r.join("report.md"))),
                md_without_timing(&read(&other.join("report.md"))),
                "{name:?}: report.md"
            );
            assert_eq!(read(&r.join("params.toml")), read(&other.join("params.toml")), "{name:?}: params.toml");
            for png in ["compare.png", "residual_time.png"] {
                assert!(std::fs::read(r.join(png)).unwrap() == std::fs::read(other.join(png)).unwrap(), "{name:?}: {png}");
            }
            assert!(other.join("MaglevPlant.fmu").exists(), "{name:?}: the updated FMU");
        }
    }
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
#[ignore = "needs a running Slurm: bash scripts/slurm-test.sh starts a single-node one and runs these"]
fn a_failed_task_on_slurm_is_resubmitted_once_and_named_with_its_parameters() {
    require_slurm();
    let d = tmp("failed");
    let out = maglev(&[
        "crossing",
        "--no-build",
        "--out",
        s(&d),
        "--speeds",
        "20,-5,40",
        "--controllers",
        "fl",
        "--engine",
        "slurm",
        "--chunk",
        "1",
        "--poll",
        "1",
    ]);
    assert!(!out.status.success(), "a batch with a failed task must end with an error");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("task 1 (speed = -5 m/s, controller fl): failed: crossing speed -5 m/s must be > 0"), "{err}");
    assert!(err.contains("resubmitted once") && err.contains("--array=1)"), "{err}");
    assert!(err.contains("1 of 3 tasks have no result"), "{err}");
    for f in ["crossing-fl-20ms.csv", "crossing-fl-40ms.csv", "crossing-fl.png"] {
        assert!(d.join(f).exists(), "{f} missing");
    }
    let missing = std::fs::read_to_string(d.join("crossing.missing.txt")).unwrap();
    assert!(missing.contains("task 1 (speed = -5 m/s, controller fl): failed"), "{missing}");
    let jobs: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(d.join("crossing.batch/jobs.json")).unwrap()).unwrap();
    let list = jobs["list"].as_array().unwrap();
    assert_eq!(list.len(), 2, "one submission and one resubmission: {jobs}");
    assert_eq!(list[1]["array"], "1");
    // The element's log says why.
    let log = d.join(format!("crossing.batch/logs/{}_1.out", list[1]["job"].as_str().unwrap()));
    assert!(std::fs::read_to_string(&log).unwrap().contains("must be > 0"), "{}", log.display());
    // --no-wait, then gather: the same outputs, the failure named again.
    let d2 = tmp("nowait");
    let out =
        maglev(&["crossing", "--no-build", "--out", s(&d2), "--speeds", "20", "--controllers", "fl,pd", "--engine", "slurm", "--no-wait"]);
    ok(&out, "crossing --no-wait");
    assert!(String::from_utf8_lossy(&out.stdout).contains("maglev gather"), "{}", String::from_utf8_lossy(&out.stdout));
    ok(&maglev(&["gather", s(&d2.join("crossing.batch")), "--poll", "1"]), "gather");
    for f in ["crossing-fl-20ms.csv", "crossing-pd-20ms.csv", "crossing-fl.png", "crossing-pd.png"] {
        assert!(d2.join(f).exists(), "{f} missing after gather");
    }
    let _ = std::fs::remove_dir_all(&d);
    let _ = std::fs::remove_dir_all(&d2);
}
