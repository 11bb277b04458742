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
        maglev_fmu::package::package_all().expect("packaging the FMUs");
        Fmus {
            plant: maglev_fmu::package::fmu_path("MaglevPlant"),
            controller: maglev_fmu::package::fmu_path("LevitationController"),
            dem_plant: maglev_fmu::package::fmu_path("DemPlant"),
            dem_controller: maglev_fmu::package::fmu_path("DemController"),
            beam: maglev_fmu::package::fmu_path("GuidewayBeam"),
            dir: maglev_fmu::package::fmu_dir(),
        }
    })
}
