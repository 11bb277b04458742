//! maglev-fmu: the physics and control of EMS maglev suspension (seed papers 000 and 001)
//! as standard FMI 2.0 Co-Simulation units.
//!
//! - [`fmi2`]: generic FMI 2.0 CS export (C ABI, state machine, logging, FMU state).
//! - [`physics`]: force laws, coil and flux, track, the single-magnet rig.
//! - [`control`]: feedback linearization, flux loop, observer, PD baseline.
//! - [`models`]: one struct per FMU binding physics/control to its interface table.
//! - `master` (feature `master`): load `.fmu` files, connect, step, record CSV.
//! - `scenarios`, `dem_scenarios` (feature `master`): the papers' scenarios (seed 000, seed 001).
//! - `coupled`, `ssp`, `crossing` (feature `master`): plant + controller (+ external girder)
//!   systems, their SSP archives, the vehicle-crossing scenario.
//! - `diagnose` (feature `master`): compare a rig record with a model, name the missing
//!   effect, add it and show the gap shrink (`maglev diagnose`).

// `!(x > 0.0)` is how NaN is refused throughout (a NaN fails every comparison); index loops
// over several arrays read like the equations they implement; plot data are local tuples.
#![allow(clippy::neg_cmp_op_on_partial_ord, clippy::needless_range_loop, clippy::type_complexity)]

pub mod control;
pub mod fmi2;
pub mod models;
pub mod physics;

/// The master side (feature `master`): loading and running FMUs, the papers' scenarios,
/// packaging, plots, the diagnosis. The FMU crates build without it.
macro_rules! master_side {
    ($($m:ident),* $(,)?) => { $( #[cfg(feature = "master")] pub mod $m; )* };
}
master_side!(abi, analysis, bench, coupled, crossing, dem_scenarios, diagnose, master, package, plot, scenarios, ssp);
