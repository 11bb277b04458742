//! Analyses of seed 000 run through the packaged FMUs in the built-in master (feature
//! `master`): closed-loop poles and Bode by system identification of the co-simulation
//! ([`poles`], [`era`]), the stability chart over track stiffness and loop delay ([`sweep`]),
//! the bridge loop and its chart over girder frequency and magnet position ([`bridge_poles`],
//! [`bridge_sweep`]), the force-model least squares of section 3 ([`fit_force`]), the response
//! figures the paper quotes ([`metrics`]), and a Monte Carlo set over the plant, the loop delay
//! and the guideway's irregularity ([`montecarlo`]).

pub mod bridge_poles;
pub mod bridge_sweep;
pub mod era;
pub mod fit_force;
pub mod metrics;
pub mod montecarlo;
pub mod poles;
pub mod sweep;
