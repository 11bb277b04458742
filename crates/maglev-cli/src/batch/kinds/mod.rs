//! The kinds of batch: what one task does and how the outputs are gathered.
//!
//! - [`sweep`]: the `maglev sweep` stability chart, one task per cell.
//! - [`crossing`]: the crossing grid (speeds × controllers), one task per crossing.
//! - [`montecarlo`]: a seeded Monte Carlo set over plant parameters, loop delay and
//!   guideway irregularity ([`crate::analysis::montecarlo`]), one task per sample.
//! - [`diagnose`]: batch diagnosis, one task per record.

pub mod crossing;
pub mod diagnose;
pub mod montecarlo;
pub mod sweep;
