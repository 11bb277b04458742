//! The outputs of `maglev diagnose`: `report.json` ([`json`]), `report.md` ([`markdown`])
//! with PNG plots ([`plots`]), the updated `MaglevPlant.fmu` (re-packaged with the effect
//! switched on and the fitted parameters as start values) and its parameter file. Everything
//! is written to a temporary directory next to DIR and renamed into place at the end, so a
//! failed run leaves nothing half-written.

pub mod json;
pub mod markdown;
pub mod plots;

pub use json::{report, Report};
pub use markdown::markdown;
pub use plots::plots;

use super::shoot::Data;
use super::{DiagnoseError, Diagnosis};
use std::path::{Path, PathBuf};

/// Where the updated FMU's binary comes from.
pub enum FmuSource {
    /// The release cdylib of the plant as it is (built first if missing).
    Existing,
    /// The release cdylib of the plant, once the build started before the diagnosis
    /// ([`crate::package::start_build`] of [`plant_spec`]) has finished.
    Started(crate::package::PendingBuild),
    /// Do not write an FMU.
    Skip,
}

/// The plant the diagnosis updates.
pub fn plant_spec() -> &'static maglev_fmu::models::FmuSpec {
    maglev_fmu::models::ALL.iter().find(|s| s.model_identifier == "MaglevPlant").expect("MaglevPlant spec")
}

/// A temporary directory beside `out`, renamed to `out` by [`commit`].
pub fn staging_dir(out: &Path) -> Result<PathBuf, DiagnoseError> {
    let parent = out.parent().filter(|p| !p.as_os_str().is_empty()).map(Path::to_path_buf).unwrap_or_else(|| PathBuf::from("."));
    std::fs::create_dir_all(&parent).map_err(DiagnoseError::io(&parent))?;
    let name = out.file_name().map(|n| n.to_string_lossy().to_string()).unwrap_or_else(|| "diagnosis".into());
    let tmp = parent.join(format!(".{name}.partial-{}", std::process::id()));
    if tmp.exists() {
        std::fs::remove_dir_all(&tmp).map_err(DiagnoseError::io(&tmp))?;
    }
    std::fs::create_dir(&tmp).map_err(DiagnoseError::io(&tmp))?;
    Ok(tmp)
}

/// Move the finished staging directory to `out` (replacing an earlier result).
pub fn commit(tmp: &Path, out: &Path) -> Result<(), DiagnoseError> {
    if out.exists() {
        let old = tmp.with_file_name(format!("{}.old", tmp.file_name().unwrap().to_string_lossy()));
        std::fs::rename(out, &old).map_err(|error| DiagnoseError::Replace { path: out.to_path_buf(), error })?;
        std::fs::rename(tmp, out).map_err(DiagnoseError::io(out))?;
        let _ = std::fs::remove_dir_all(&old);
    } else {
        std::fs::rename(tmp, out).map_err(DiagnoseError::io(out))?;
    }
    Ok(())
}

/// Write every output into `out` (atomically, see the module doc).
pub fn write_all(diag: &Diagnosis, d: &Data, base_label: &str, out: &Path, fmu: FmuSource) -> Result<Vec<PathBuf>, DiagnoseError> {
    let tmp = staging_dir(out)?;
    let write = |name: &str, text: String| std::fs::write(tmp.join(name), text).map_err(DiagnoseError::io(tmp.join(name)));
    let r = (|| -> Result<bool, DiagnoseError> {
        let j = report(diag, d, base_label);
        write("report.json", serde_json::to_string_pretty(&j).map_err(DiagnoseError::Json)? + "\n")?;
        let comment = format!(
            "MaglevPlant parameters written by maglev diagnose\ndata: {}\nbase: {base_label}\neffect: {}",
            d.rec.source.display(),
            diag.effect
        );
        write("params.toml", diag.updated.to_toml(&comment))?;
        // The plots and the FMU at the same time (independent files).
        let (drawn, wrote_fmu) = rayon::join(
            || plots(diag, d, &tmp),
            || -> Result<bool, DiagnoseError> {
                let spec = plant_spec();
                let so = crate::package::cdylib_path(spec);
                let built = match fmu {
                    FmuSource::Skip => return Ok(false),
                    FmuSource::Existing if !so.exists() => crate::package::build_cdylibs(&[spec]),
                    FmuSource::Existing => Ok(()),
                    FmuSource::Started(b) => b.wait(),
                };
                built.map_err(|e| DiagnoseError::Package(e.to_string()))?;
                crate::package::write_fmu(spec, &so, &tmp.join("MaglevPlant.fmu"), &diag.updated.start_overrides())
                    .map_err(|e| DiagnoseError::Package(e.to_string()))?;
                Ok(true)
            },
        );
        drawn?;
        let wrote_fmu = wrote_fmu?;
        write("report.md", markdown(diag, d, base_label, wrote_fmu))?;
        Ok(wrote_fmu)
    })();
    match r {
        Ok(_) => {
            commit(&tmp, out)?;
            let mut files: Vec<PathBuf> =
                std::fs::read_dir(out).map_err(DiagnoseError::io(out))?.filter_map(|e| e.ok().map(|e| e.path())).collect();
            files.sort();
            Ok(files)
        }
        Err(e) => {
            let _ = std::fs::remove_dir_all(&tmp);
            Err(e)
        }
    }
}
