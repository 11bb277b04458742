//! The track (guideway) at the magnet, seed 000 section 2.2.
//!
//! One beam mode written for the displacement at the magnet (model-notes):
//! `w'' = (F + F_ext)/M − ω1² w − 2 ζ ω1 w'` with modal mass `M = m2 / (2 φ1²)` (eq 14).
//! For the rig (a rigid plate on springs) `φ1 = 1/√2`, so `M = m2`, and `ω1² = k_t / m2`.

use serde::{Deserialize, Serialize};

/// Eq (14): modal mass at the magnet `M = m2 / (2 φ1(x)²)` [kg].
#[inline]
pub fn modal_mass(m2_kg: f64, phi1: f64) -> f64 {
    m2_kg / (2.0 * phi1 * phi1)
}

/// Static compliance of the one-mode track at the magnet, `1/(M ω1²)` [m/N]: eq (14) at rest,
/// `w = F/(M ω1²)`.
#[inline]
pub fn static_compliance(modal_mass: f64, omega: f64) -> f64 {
    1.0 / (modal_mass * omega * omega)
}

/// Track displacement and velocity at the magnet from the magnet's absolute motion and the
/// gap, by the definition of the gap `δ = z_m − w`: `w = z_m − δ`, `w' = z_m' − δ'`. No track
/// model: every mode of the real track is in it.
#[inline]
pub fn kinematic_states(z_m: f64, v_m: f64, gap: f64, gap_rate: f64) -> (f64, f64) {
    (z_m - gap, v_m - gap_rate)
}

/// Eq (10) for a simply supported Euler–Bernoulli beam: `ω_i = (iπ/L)² √(EI/ρA)` [rad/s].
#[inline]
pub fn beam_mode_frequency(i: u32, span_m: f64, ei_nm2: f64, rho_a_kg_per_m: f64) -> f64 {
    let k = i as f64 * std::f64::consts::PI / span_m;
    k * k * (ei_nm2 / rho_a_kg_per_m).sqrt()
}

/// Eq (11): mode shape `φ_i(x) = sin(iπx/L)`.
#[inline]
pub fn beam_mode_shape(i: u32, x_m: f64, span_m: f64) -> f64 {
    (i as f64 * std::f64::consts::PI * x_m / span_m).sin()
}

/// The track model a plant uses (the Integer parameter `track_model`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Track {
    /// 0: rigid, `w = 0`.
    Rigid,
    /// 1: one mode / spring rig.
    OneMode { modal_mass: f64, omega: f64, zeta: f64 },
    /// 2: external: the track's motion comes from inputs (`z_track_in`, `v_track_in`).
    External,
}

impl Track {
    pub fn from_code(code: i32, m2: f64, k_t: f64, zeta_t: f64, phi1: f64) -> Result<Track, String> {
        match code {
            0 => Ok(Track::Rigid),
            1 => {
                if !(m2 > 0.0 && k_t > 0.0 && phi1 != 0.0 && zeta_t >= 0.0) {
                    return Err(format!(
                        "track_model = 1 needs m2 > 0, k_t > 0, phi1 != 0, zeta_t >= 0 (got m2 = {m2}, k_t = {k_t}, phi1 = {phi1}, zeta_t = {zeta_t})"
                    ));
                }
                Ok(Track::OneMode { modal_mass: modal_mass(m2, phi1), omega: (k_t / m2).sqrt(), zeta: zeta_t })
            }
            2 => Ok(Track::External),
            c => Err(format!("track_model = {c}: expected 0 (rigid), 1 (one mode / spring rig) or 2 (external)")),
        }
    }

    /// Track acceleration [m/s²] from the force on it (`F + F_ext`, downward positive).
    #[inline]
    pub fn acceleration(&self, w: f64, w_dot: f64, force_n: f64) -> f64 {
        match *self {
            Track::OneMode { modal_mass, omega, zeta } => force_n / modal_mass - omega * omega * w - 2.0 * zeta * omega * w_dot,
            Track::Rigid | Track::External => 0.0,
        }
    }

    /// Static deflection [m] under a constant force: `w = F / (M ω1²)` (model-notes, item 5).
    pub fn static_deflection(&self, force_n: f64) -> f64 {
        match *self {
            Track::OneMode { modal_mass, omega, .. } => force_n / (modal_mass * omega * omega),
            _ => 0.0,
        }
    }
}

/// A further track mode at the magnet (effect `track_flexibility`: a mode the one-mode model
/// lacks), written like eq (14) for its displacement at the magnet:
/// `w2'' = (F + F_ext)/M2 − ω2² w2 − 2 ζ2 ω2 w2'`; the track at the magnet moves by `w + w2`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TrackMode {
    /// Modal mass at the magnet M2 [kg].
    pub modal_mass: f64,
    /// ω2 [rad/s].
    pub omega: f64,
    pub zeta: f64,
}

impl TrackMode {
    /// From the parameters `f_mode2` [Hz] (0 = no second mode), `m_mode2` [kg], `zeta_mode2`.
    pub fn from_params(f_hz: f64, modal_mass: f64, zeta: f64) -> Result<Option<TrackMode>, String> {
        if f_hz == 0.0 {
            return Ok(None);
        }
        if !(f_hz > 0.0 && modal_mass > 0.0 && zeta >= 0.0) {
            return Err(format!("a second track mode needs f_mode2 > 0, m_mode2 > 0, zeta_mode2 >= 0 (got {f_hz}, {modal_mass}, {zeta})"));
        }
        Ok(Some(TrackMode { modal_mass, omega: 2.0 * std::f64::consts::PI * f_hz, zeta }))
    }

    /// Modal acceleration [m/s²] under the force on the track [N].
    #[inline]
    pub fn acceleration(&self, w: f64, w_dot: f64, force_n: f64) -> f64 {
        force_n / self.modal_mass - self.omega * self.omega * w - 2.0 * self.zeta * self.omega * w_dot
    }

    /// Static deflection [m] of this mode under a constant force.
    pub fn static_deflection(&self, force_n: f64) -> f64 {
        force_n / (self.modal_mass * self.omega * self.omega)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn rig_static_deflection_and_frequency() {
        let t = Track::from_code(1, 2.66, 20000.0, 0.02, std::f64::consts::FRAC_1_SQRT_2).unwrap();
        // model-notes: 13.8 Hz, static deflection 3.6 mm under m1 g.
        if let Track::OneMode { omega, modal_mass, .. } = t {
            assert!((omega / (2.0 * std::f64::consts::PI) - 13.8).abs() < 0.05);
            assert!((modal_mass - 2.66).abs() < 1e-12);
        }
        assert!((t.static_deflection(7.4 * 9.81) - 3.63e-3).abs() < 1e-5);
    }
}
