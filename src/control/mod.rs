//! Levitation control of seed 000: feedback linearization (section 4.1), the flux loop
//! (section 4.2), the track-state estimate (section 4.3) and the conventional PD baseline.
//! [`dem`] holds the seed-001 double-electromagnet laws (decoupling, outer loops, PID
//! reference, current loop).
//! Pure functions of measurements and controller state; sign convention as in
//! [`crate::physics`] (down-positive, gap `δ = z_m − w`).

pub mod dem_control;
pub mod feedback_linearization;
pub mod flux_loop;
pub mod moving_load;
pub mod observer;
pub mod pd;
