//! maglev-fmu, the FMU side: the physics and control of EMS maglev suspension (seed papers
//! 000 and 001, see docs/model-notes.md) bound to their interface tables, one model per FMU.
//!
//! - [`physics`]: force laws, coil and flux, track and girder, the single-magnet rig, the
//!   double-electromagnet module: the papers' relations as plain functions.
//! - [`control`]: feedback linearization, flux loop, observer, PD; the DEM decoupling law.
//! - [`models`]: one struct per FMU binding physics or control to its table
//!   (`modelDescription/<Model>.toml`; build.rs generates the variable structs and the list).
//!
//! The generic FMI 2.0 export is the crate `fmi2-export`; the master side (built-in master,
//! scenarios, diagnosis, CLI) is `maglev-cli`; each FMU's shared library is a two-line crate
//! in `fmus/`.

// `!(x > 0.0)` is how NaN is refused throughout (a NaN fails every comparison); index loops
// over several arrays read like the equations they implement.
#![allow(clippy::neg_cmp_op_on_partial_ord, clippy::needless_range_loop)]

pub mod control;
pub mod models;
pub mod physics;

/// The export macro, so that a cdylib crate needs only this crate:
/// `maglev_fmu::export_fmi2!(maglev_fmu::models::MaglevPlant);`
pub use fmi2_export::export_fmi2;

/// The generated interface of one model, declared in its file as
/// `crate::interface_table!(MaglevPlant);`: the module `iface` (GUID, model identifier, log
/// categories, value references `vr`, the variable struct), `Vars`, `vr`, the table's text
/// and the generated modelDescription.xml.
#[macro_export]
macro_rules! interface_table {
    ($model:ident) => {
        #[allow(clippy::all)]
        pub mod iface {
            include!(concat!(env!("OUT_DIR"), "/", stringify!($model), ".rs"));
        }
        pub use iface::{vr, Vars};
        /// The interface table `modelDescription/<Model>.toml`.
        pub const INTERFACE_TOML: &str =
            include_str!(concat!(env!("CARGO_MANIFEST_DIR"), "/modelDescription/", stringify!($model), ".toml"));
        /// The modelDescription.xml generated from it.
        pub const MODEL_DESCRIPTION_XML: &str = include_str!(concat!(env!("OUT_DIR"), "/", stringify!($model), ".xml"));
    };
}
