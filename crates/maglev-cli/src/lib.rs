//! maglev-cli, the master side of maglev-fmu: everything that runs, packages or studies the
//! FMUs from outside, and the `maglev` command.
//!
//! - [`master`]: a co-simulation master over the `fmi` crate (Jacobi or Gauss–Seidel, FMU
//!   state save/restore), CSV tables.
//! - [`package`]: build the cdylib crates and write `target/fmu/<Model>.fmu`.
//! - [`scenarios`], [`dem_scenarios`], [`crossing`]: the papers' scenarios (seed 000, seed
//!   001) and the vehicle crossing.
//! - [`bridge`]: the controller on a multi-mode girder (issue 14, docs/bridges.md).
//! - [`coupled`], [`ssp`]: plant + controller (+ girder) systems and their SSP archives.
//! - [`analysis`]: poles (ERA), stability sweep, force-model fit, response metrics.
//! - [`diagnose`]: compare a rig record with a model, name the missing effect, add it and
//!   show the gap shrink (`maglev diagnose`).
//! - [`abi`]: any packaged `.fmu` through its C ABI, known only from its modelDescription.xml.
//! - [`batch`]: batches as plans of independent tasks, run on the local pool or as a Slurm
//!   job array, and gathered (sweep, crossing grid, Monte Carlo, batch diagnosis).
//! - [`bench`], [`plot`]: benchmarks and PNG plots.
//! - [`cli`]: the `maglev` command, one module per subcommand (clap).

// `!(x > 0.0)` is how NaN is refused throughout (a NaN fails every comparison); index loops
// over several arrays read like the equations they implement; plot data are local tuples.
#![allow(clippy::neg_cmp_op_on_partial_ord, clippy::needless_range_loop, clippy::type_complexity)]

pub mod abi;
pub mod analysis;
pub mod batch;
pub mod bench;
pub mod bridge;
pub mod cli;
pub mod coupled;
pub mod crossing;
pub mod dem_scenarios;
pub mod diagnose;
pub mod master;
pub mod package;
pub mod plot;
pub mod scenarios;
pub mod ssp;
