//! The seeds' equations as plain functions. SI units throughout.
//!
//! **Sign convention (seed 000, stated once):** vertical quantities are positive downward.
//! `z_m` is the magnet's position, `w` the track's displacement at the magnet (0 = unloaded
//! track), and the air gap is `delta = z_m - w`. The electromagnetic force `F >= 0` pulls the
//! magnet up (toward the track) and the track down.

pub mod amplifier;
pub mod beam;
pub mod coil;
pub mod dem_module;
pub mod force;
pub mod integrate;
pub mod rig;
pub mod rig_kernel;
pub mod sensor;
pub mod track;

/// Vacuum permeability μ0 [H/m].
pub const MU0: f64 = 4.0e-7 * std::f64::consts::PI;
/// Gravitational acceleration g [m/s²].
pub const G: f64 = 9.81;
