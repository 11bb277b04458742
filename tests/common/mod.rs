//! Shared by the integration tests: package the FMUs once per test process.
#![allow(dead_code)]

pub mod log_capture;

use std::path::PathBuf;
use std::sync::OnceLock;

/// Paths of the packaged FMUs (built and packaged on first use, as `maglev fmu` does).
pub struct Fmus {
    pub plant: PathBuf,
    pub controller: PathBuf,
    /// Seed 001: DemPlant.fmu and DemController.fmu.
    pub dem_plant: PathBuf,
    pub dem_controller: PathBuf,
    pub beam: PathBuf,
    /// Where they are (target/fmu).
    pub dir: PathBuf,
}

pub fn fmus() -> &'static Fmus {
    static F: OnceLock<Fmus> = OnceLock::new();
    F.get_or_init(|| {
        maglev_cli::package::package_all().expect("packaging the FMUs");
        Fmus {
            plant: maglev_cli::package::fmu_path("MaglevPlant"),
            controller: maglev_cli::package::fmu_path("LevitationController"),
            dem_plant: maglev_cli::package::fmu_path("DemPlant"),
            dem_controller: maglev_cli::package::fmu_path("DemController"),
            beam: maglev_cli::package::fmu_path("GuidewayBeam"),
            dir: maglev_cli::package::fmu_dir(),
        }
    })
}

/// The `maglev` command of maglev-cli, built (release) once per test process, as the README's
/// commands build it.
pub fn maglev_bin() -> &'static std::path::Path {
    static B: OnceLock<PathBuf> = OnceLock::new();
    B.get_or_init(|| {
        let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
        let st = std::process::Command::new(cargo)
            .current_dir(maglev_cli::package::workspace_root())
            .args(["build", "--release", "--quiet", "-p", "maglev-cli", "--bin", "maglev"])
            .status()
            .expect("run cargo");
        assert!(st.success(), "building the maglev command failed");
        maglev_cli::package::target_dir().join("release/maglev")
    })
}
