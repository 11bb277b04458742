//! Packaging: build every FMU cdylib in release and zip it into `target/fmu/<id>.fmu`
//! (`modelDescription.xml`, `binaries/linux64/<id>.so`, `documentation/index.html`).

use maglev_fmu::models::{FmuSpec, ALL};
use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};

/// What can go wrong building and packaging an FMU.
#[derive(Debug, thiserror::Error)]
pub enum PackageError {
    #[error("cannot run cargo: {0}")]
    Cargo(std::io::Error),
    #[error("cargo build of the FMU crates failed ({0})")]
    Build(std::process::ExitStatus),
    /// The FMU's interface table, or the start values it is re-packaged with.
    #[error(transparent)]
    Interface(#[from] fmi2_interface::InterfaceError),
    #[error("{}: {error} (build the FMU crates first: maglev fmu)", path.display())]
    Binary { path: PathBuf, error: std::io::Error },
    /// A start override names no variable of the FMU.
    #[error("no variable '{0}'")]
    NoVariable(String),
    #[error("{}: {error}", path.display())]
    Io { path: PathBuf, error: std::io::Error },
    #[error("{}: {error}", path.display())]
    Zip { path: PathBuf, error: zip::result::ZipError },
}

/// Workspace root (two levels above this crate, crates/maglev-cli).
pub fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .canonicalize()
        .unwrap_or_else(|_| PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../..")))
}

/// The cargo target directory (honours CARGO_TARGET_DIR).
pub fn target_dir() -> PathBuf {
    std::env::var_os("CARGO_TARGET_DIR").map(PathBuf::from).unwrap_or_else(|| workspace_root().join("target"))
}

/// Where packaged FMUs go.
pub fn fmu_dir() -> PathBuf {
    target_dir().join("fmu")
}

/// Path of a packaged FMU by model identifier.
pub fn fmu_path(model_identifier: &str) -> PathBuf {
    fmu_dir().join(format!("{model_identifier}.fmu"))
}

/// Build the cdylib crates in release mode.
pub fn build_cdylibs(specs: &[&FmuSpec]) -> Result<(), PackageError> {
    spawn_build(specs, None)?.wait()
}

/// A release build of cdylib crates running in the background ([`start_build`]), stopped if
/// dropped before [`PendingBuild::wait`].
pub struct PendingBuild(Option<std::process::Child>);

/// The niceness of a build started beside other work: about a tenth of a core's share against
/// a busy thread at the normal priority (19, the lowest, would starve it on a machine busy with
/// other work, and the work waits for the build at its end).
pub const BUILD_NICE: i32 = 10;

/// Start [`build_cdylibs`] without waiting for it (cargo's check of an up-to-date build
/// takes a few tenths of a second of CPU: beside other work, at a lower scheduling priority,
/// [`BUILD_NICE`], so that it takes mostly the CPU the work leaves idle).
pub fn start_build(specs: &[&FmuSpec]) -> Result<PendingBuild, PackageError> {
    spawn_build(specs, Some(BUILD_NICE))
}

/// The release build of `specs`' crates started, at niceness `nice` if given (else the
/// caller's priority: a build waited for at once).
fn spawn_build(specs: &[&FmuSpec], nice: Option<i32>) -> Result<PendingBuild, PackageError> {
    use std::os::unix::process::CommandExt;
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let mut cmd = std::process::Command::new(cargo);
    cmd.current_dir(workspace_root()).args(["build", "--release", "--quiet"]);
    for s in specs {
        cmd.args(["-p", s.crate_name]);
    }
    if let Some(nice) = nice {
        // SAFETY: between fork and exec only setpriority(2), a system call
        // (async-signal-safe); its failure leaves the build at the normal priority.
        unsafe {
            cmd.pre_exec(move || {
                libc::setpriority(libc::PRIO_PROCESS, 0, nice);
                Ok(())
            });
        }
    }
    Ok(PendingBuild(Some(cmd.spawn().map_err(PackageError::Cargo)?)))
}

impl PendingBuild {
    /// Wait for the build; an error if it failed.
    pub fn wait(mut self) -> Result<(), PackageError> {
        let status = self.0.take().expect("waited once").wait().map_err(PackageError::Cargo)?;
        if !status.success() {
            return Err(PackageError::Build(status));
        }
        Ok(())
    }
}

impl Drop for PendingBuild {
    fn drop(&mut self) {
        if let Some(mut child) = self.0.take() {
            let _ = child.kill();
            let _ = child.wait();
        }
    }
}

/// Write one `.fmu`. `start_overrides` re-packages with other start values: they go into
/// modelDescription.xml and into `resources/start_values.txt`, which the binary reads in
/// fmi2Instantiate, so that the binary's defaults and the XML agree.
pub fn write_fmu(
    spec: &FmuSpec,
    so: &Path,
    out: &Path,
    start_overrides: &BTreeMap<String, fmi2_interface::toml::Value>,
) -> Result<(), PackageError> {
    let iface = fmi2_interface::Interface::from_toml(spec.interface_toml)?;
    let xml =
        if start_overrides.is_empty() { spec.model_description_xml.to_string() } else { iface.model_description_xml(start_overrides)? };
    let binary = std::fs::read(so).map_err(|error| PackageError::Binary { path: so.to_path_buf(), error })?;
    if let Some(dir) = out.parent() {
        std::fs::create_dir_all(dir).map_err(|error| PackageError::Io { path: dir.to_path_buf(), error })?;
    }
    // Write to a temporary file and rename, so a failed write never leaves half an FMU.
    let tmp = out.with_extension(format!("fmu.{}.{:?}.part", std::process::id(), std::thread::current().id()).replace(['(', ')'], ""));
    let file = std::fs::File::create(&tmp).map_err(|error| PackageError::Io { path: tmp.clone(), error })?;
    let mut zip = zip::ZipWriter::new(file);
    let opts = zip::write::SimpleFileOptions::default().compression_method(zip::CompressionMethod::Deflated).unix_permissions(0o644);
    let z = |error: zip::result::ZipError| PackageError::Zip { path: tmp.clone(), error };
    let io = |error: std::io::Error| PackageError::Io { path: tmp.clone(), error };
    zip.start_file("modelDescription.xml", opts).map_err(z)?;
    zip.write_all(xml.as_bytes()).map_err(io)?;
    zip.start_file(format!("binaries/linux64/{}.so", spec.model_identifier), opts.unix_permissions(0o755)).map_err(z)?;
    zip.write_all(&binary).map_err(io)?;
    zip.start_file("documentation/index.html", opts).map_err(z)?;
    zip.write_all(iface.documentation_html().as_bytes()).map_err(io)?;
    if !start_overrides.is_empty() {
        let mut txt = String::from("# Start values this FMU was re-packaged with (read by fmi2Instantiate).\n");
        for (k, v) in start_overrides {
            let var = iface.variables.iter().find(|x| &x.name == k).ok_or_else(|| PackageError::NoVariable(k.clone()))?;
            txt.push_str(&format!("{k} = {}\n", fmi2_interface::format_start(var.ty, v)?));
        }
        zip.start_file("resources/start_values.txt", opts).map_err(z)?;
        zip.write_all(txt.as_bytes()).map_err(io)?;
    }
    zip.finish().map_err(z)?;
    std::fs::rename(&tmp, out).map_err(|error| PackageError::Io { path: out.to_path_buf(), error })?;
    Ok(())
}

/// The release shared library of a cdylib crate.
pub fn cdylib_path(spec: &FmuSpec) -> PathBuf {
    target_dir().join("release").join(format!("lib{}.so", spec.crate_name))
}

/// Build and package every FMU; returns the written paths.
pub fn package_all() -> Result<Vec<PathBuf>, PackageError> {
    let specs: Vec<&FmuSpec> = ALL.iter().collect();
    build_cdylibs(&specs)?;
    let mut out = Vec::new();
    for s in specs {
        let path = fmu_path(s.model_identifier);
        write_fmu(s, &cdylib_path(s), &path, &BTreeMap::new())?;
        out.push(path);
    }
    Ok(out)
}
