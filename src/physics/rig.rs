//! The seed-000 single-magnet rig: magnet, coil and track coupled, with contact.
//!
//! State `x = [z_m, v_m, w, w', B, w2, w2']` (positions down-positive, see [`crate::physics`]):
//! - magnet (notes, eq 1 corrected): `(m1 + m_p) z_m'' = (m1 + m_p) g − F + F_magnet`,
//! - track at the magnet (eq 14): `w'' = (F + F_track)/M − ω1² w − 2 ζ ω1 w'`,
//! - an optional second track mode `w2` of the same form (off by default: `w2 = 0`),
//! - coil and flux (eq 5, 6): `N S B' = u_c − R i`, `i = 2 δ B / (μ0 N)`, `u_c` the voltage at
//!   the coil (the command `u`, or with an amplifier lag its output, below),
//! - force `F = F(B, δ)` by the chosen law (eq 2, 16, 19, 21), `δ = z_m − w − w2`.
//!
//! The candidate effects of the diagnosis workflow are switchable parts of this model, all off
//! by default (then every expression below reduces exactly to the one above):
//! core reluctance `l_core` and saturation `B_sat` change the current of eq (5)
//! ([`coil::current_with_core`], [`coil::saturation_factor`]); eddy currents `R_eddy` add a
//! branch to the coil equation ([`coil::flux_rate_with_eddy`]); a payload `m_p` adds to the
//! magnet's inertia and weight; `mode2` is a track mode the one-mode model lacks; an amplifier
//! lag `τ_a u_c' = u − u_c` (`amp_tau`) puts a first-order lag between the command and the
//! coil ([`crate::physics::amplifier`]: its state `u_c` is [`RigState::u_coil`], advanced by
//! its exact response, not a component of `x`). (The sensors' errors act on the plant's
//! outputs, see [`crate::physics::sensor`].)
//!
//! Contact: the pole faces touch the track at `δ = gap_min`; unlevitated, the magnet rests
//! on its landing skids on the track at `δ = gap_land` (as an EMS vehicle does, so the
//! track carries the magnet's weight through them). Impacts are perfectly plastic (momentum
//! kept, relative velocity removed); while held, magnet and track move together and the
//! contact force is whatever keeps them together. A contact is released when the free
//! relative acceleration points away from it.

use super::force::ForceLaw;
use super::integrate::{rk4_step, rk4_step_forced, substeps};
use super::track::{Track, TrackMode};
use super::G;
use super::{amplifier, coil};
use serde::{Deserialize, Serialize};

pub const Z_M: usize = 0;
pub const V_M: usize = 1;
pub const W: usize = 2;
pub const W_DOT: usize = 3;
pub const B: usize = 4;
pub const W2: usize = 5;
pub const W2_DOT: usize = 6;
/// Length of the state vector.
pub const NX: usize = 7;

/// Smallest gap [m] used inside the force and current relations (guards δ → 0).
pub(crate) const GAP_FLOOR: f64 = 1e-6;
/// Tolerance [m, m/s] of the contact tests.
pub(crate) const CONTACT_EPS: f64 = 1e-12;

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RigParams {
    pub m1: f64,
    pub n_turns: f64,
    pub r_ohm: f64,
    pub s_m2: f64,
    pub force: ForceLaw,
    pub track: Track,
    pub gap_min: f64,
    pub gap_land: f64,
    pub fix_magnet: bool,
    pub h_max: f64,
    /// Core reluctance as an equivalent iron path length [m] (0 = off).
    pub l_core: f64,
    /// Saturation flux density [T] (0 = off).
    pub b_sat: f64,
    /// Eddy-current resistance referred to the coil [Ω] (0 = off).
    pub r_eddy: f64,
    /// Payload on the magnet [kg] (mass offset; 0 = off).
    pub m_payload: f64,
    /// A second track mode (None = off).
    pub mode2: Option<TrackMode>,
    /// Amplifier lag `τ_a` [s] between the command `u` and the coil voltage (0 = off: the
    /// coil gets `u`).
    pub amp_tau: f64,
}

#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct RigInputs {
    /// Coil voltage command [V] (the coil voltage itself without an amplifier lag; the
    /// right-hand side [`RigParams::rhs`] takes it as the voltage at the coil).
    pub u: f64,
    /// External force on the track [N], down-positive.
    pub f_track: f64,
    /// External force on the magnet [N], down-positive.
    pub f_magnet: f64,
    /// External track mode: track displacement [m] and velocity [m/s] at the magnet.
    pub z_track_in: f64,
    pub v_track_in: f64,
    /// External track mode: track acceleration [m/s²] at the magnet at the start of the
    /// step (the track's displacement is extrapolated quadratically over the step).
    pub a_track_in: f64,
}

/// Which constraint holds the magnet.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Contact {
    Free = 0,
    /// Pole faces on the track (δ = gap_min).
    Track = 1,
    /// Resting on the landing skids (δ = gap_land).
    Landed = 2,
    /// Clamped by `fix_magnet`.
    Clamped = 3,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RigState {
    pub x: [f64; NX],
    pub contact: Contact,
    /// Voltage at the coil [V] at the end of the last step: the amplifier's state with an
    /// amplifier lag (`amp_tau > 0`), else the command held over the step. Starts at the
    /// voltage that holds the initial flux, `R i` (0 without flux).
    pub u_coil: f64,
}

impl RigParams {
    pub fn validate(&self) -> Result<(), String> {
        let p = self;
        if !(p.m1 > 0.0 && p.n_turns > 0.0 && p.s_m2 > 0.0 && p.r_ohm >= 0.0) {
            return Err(format!(
                "need m1 > 0, N > 0, S > 0, R >= 0 (got m1 = {}, N = {}, S = {}, R = {})",
                p.m1, p.n_turns, p.s_m2, p.r_ohm
            ));
        }
        if !(p.gap_min > 0.0 && p.gap_min < p.gap_land) {
            return Err(format!("need 0 < gap_min < gap_land (got gap_min = {}, gap_land = {})", p.gap_min, p.gap_land));
        }
        if !(p.h_max > 0.0) {
            return Err(format!("h_max = {} must be > 0", p.h_max));
        }
        if !(p.l_core >= 0.0 && p.b_sat >= 0.0 && p.r_eddy >= 0.0) {
            return Err(format!("need l_core >= 0, B_sat >= 0, R_eddy >= 0 (got {}, {}, {})", p.l_core, p.b_sat, p.r_eddy));
        }
        if !(p.m1 + p.m_payload > 0.0) {
            return Err(format!("the magnet's mass m1 + m_payload = {} kg must be > 0", p.m1 + p.m_payload));
        }
        if !(p.amp_tau >= 0.0 && p.amp_tau.is_finite()) {
            return Err(format!("amp_tau = {} s must be finite and >= 0", p.amp_tau));
        }
        if p.mode2.is_some() && p.track == Track::External {
            return Err("a second track mode (f_mode2 > 0) needs track_model 0 or 1, not 2 (external)".into());
        }
        match p.force {
            ForceLaw::Fitted { k1, k2 } if !(k1 > 0.0 && k2 > -p.gap_min) => {
                Err(format!("eq (21) needs k1 > 0 and k2 > -gap_min (got k1 = {k1}, k2 = {k2})"))
            }
            ForceLaw::GapSquared { k } | ForceLaw::GapInverse { k } if !(k > 0.0) => {
                Err(format!("the force coefficient must be > 0 (got {k})"))
            }
            _ => Ok(()),
        }
    }

    /// Magnet mass with payload, `m1 + m_p` [kg].
    #[inline]
    pub fn magnet_mass(&self) -> f64 {
        self.m1 + self.m_payload
    }

    /// Air gap `δ = z_m − w − w2` [m] (the physical gap, not the sensor reading).
    #[inline]
    pub fn gap(&self, x: &[f64; NX]) -> f64 {
        x[Z_M] - x[W] - x[W2]
    }

    /// Track displacement at the magnet `w + w2` [m].
    #[inline]
    pub fn track_displacement(&self, x: &[f64; NX]) -> f64 {
        x[W] + x[W2]
    }

    /// Track velocity at the magnet `w' + w2'` [m/s].
    #[inline]
    pub fn track_velocity(&self, x: &[f64; NX]) -> f64 {
        x[W_DOT] + x[W2_DOT]
    }

    /// Force [N] at state x.
    #[inline]
    pub fn force(&self, x: &[f64; NX]) -> f64 {
        self.force.force(x[B], self.gap(x).max(GAP_FLOOR))
    }

    /// Magnetizing current [A] at flux density `b` and gap: eq (5), with core reluctance and
    /// saturation when they are on.
    #[inline]
    pub fn magnetizing_current(&self, b: f64, gap: f64) -> f64 {
        let gap = gap.max(GAP_FLOOR);
        let i = if self.l_core == 0.0 {
            coil::current(b, gap, self.n_turns)
        } else {
            coil::current_with_core(b, gap, self.n_turns, self.l_core)
        };
        if self.b_sat > 0.0 {
            i * coil::saturation_factor(b, self.b_sat)
        } else {
            i
        }
    }

    /// Magnetizing current [A] at state x (eq 5; the coil current when there are no eddy currents).
    #[inline]
    pub fn current(&self, x: &[f64; NX]) -> f64 {
        self.magnetizing_current(x[B], self.gap(x))
    }

    /// True when the flux density has reached the clamp of the saturation law.
    pub fn saturation_clamped(&self, x: &[f64; NX]) -> bool {
        self.b_sat > 0.0 && (x[B] / self.b_sat).powi(2) >= coil::SATURATION_CLAMP
    }

    /// `B'` [T/s] from the terminal voltage and the magnetizing current: eq (6), or with the
    /// eddy-current branch.
    #[inline]
    pub fn flux_rate(&self, u: f64, i_m: f64) -> f64 {
        if self.r_eddy == 0.0 {
            coil::flux_rate(u, i_m, self.r_ohm, self.n_turns, self.s_m2)
        } else {
            coil::flux_rate_with_eddy(u, i_m, self.r_ohm, self.n_turns, self.s_m2, self.r_eddy)
        }
    }

    /// The coil's terminal current [A] (what an ammeter reads): the magnetizing current plus
    /// the eddy-current branch `N S B' / R_e`.
    #[inline]
    pub fn terminal_current(&self, x: &[f64; NX], u: f64) -> f64 {
        let i_m = self.current(x);
        if self.r_eddy == 0.0 {
            i_m
        } else {
            i_m + coil::eddy_current(self.flux_rate(u, i_m), self.n_turns, self.s_m2, self.r_eddy)
        }
    }

    /// Unconstrained accelerations (magnet, track mode 1, track mode 2) [m/s²].
    #[inline]
    fn free_accelerations(&self, x: &[f64; NX], inp: &RigInputs, f: f64) -> (f64, f64, f64) {
        let a_m = G + (inp.f_magnet - f) / self.magnet_mass();
        // An external track moves with the acceleration it was given at the start of the step.
        let a_w = match self.track {
            Track::External => inp.a_track_in,
            t => t.acceleration(x[W], x[W_DOT], f + inp.f_track),
        };
        let a_w2 = match self.mode2 {
            Some(m) => m.acceleration(x[W2], x[W2_DOT], f + inp.f_track),
            None => 0.0,
        };
        (a_m, a_w, a_w2)
    }

    /// Inverse modal mass [1/kg] and spring + damper acceleration [m/s²] of the first mode.
    #[inline]
    fn mode1_terms(&self, x: &[f64; NX]) -> (f64, f64) {
        match self.track {
            Track::OneMode { modal_mass, omega, zeta } => (1.0 / modal_mass, omega * omega * x[W] + 2.0 * zeta * omega * x[W_DOT]),
            Track::Rigid | Track::External => (0.0, 0.0),
        }
    }

    /// Accelerations (magnet, track mode 1, track mode 2) under the given contact mode.
    #[inline]
    pub fn accelerations(&self, x: &[f64; NX], inp: &RigInputs, contact: Contact, f: f64) -> (f64, f64, f64) {
        let (a_m, a_w, a_w2) = self.free_accelerations(x, inp, f);
        match contact {
            Contact::Free => (a_m, a_w, a_w2),
            Contact::Clamped => (0.0, a_w, a_w2),
            Contact::Track | Contact::Landed => match (self.track, self.mode2) {
                // Magnet and track move together; the magnetic force is internal.
                (Track::OneMode { modal_mass, omega, zeta }, None) => {
                    let mt = self.magnet_mass();
                    let a = (mt * G + inp.f_magnet + inp.f_track - modal_mass * (omega * omega * x[W] + 2.0 * zeta * omega * x[W_DOT]))
                        / (mt + modal_mass);
                    (a, a, 0.0)
                }
                (Track::Rigid | Track::External, None) => (a_w, a_w, 0.0),
                (_, Some(m2)) => {
                    // Contact force P (down on the track, up on the magnet) such that the
                    // magnet moves with the track: a_m = a_w + a_w2.
                    let (inv1, _) = self.mode1_terms(x);
                    let inv2 = 1.0 / m2.modal_mass;
                    let p = (a_m - a_w - a_w2) / (1.0 / self.magnet_mass() + inv1 + inv2);
                    let am = a_m - p / self.magnet_mass();
                    (am, a_w + p * inv1, a_w2 + p * inv2)
                }
            },
        }
    }

    /// Downward force the magnet exerts on the track [N] (what an external guideway model
    /// takes as its load): the electromagnetic pull `F` while the magnet is free (or clamped
    /// by `fix_magnet`, which holds it from elsewhere); held on the track (pole faces or
    /// skids) the contact force `N` adds to it. From the magnet's equation
    /// `m a = m g + F_magnet − F − N` (`m = m1 + m_payload`), the load is
    /// `F + N = m (g − a) + F_magnet`: its weight, payload and inertia go into the track. With
    /// an external track the inertia is left out (`m g + F_magnet`): fed back through the
    /// girder's acceleration, `m a` would make the explicit coupling unstable wherever the
    /// girder's modal mass at the magnet is smaller than `m` (the added-mass instability of
    /// partitioned schemes). `F_track` is not included: it acts on the track directly.
    #[inline]
    pub fn load_on_track(&self, x: &[f64; NX], inp: &RigInputs, contact: Contact, f: f64) -> f64 {
        let m = self.magnet_mass();
        match (contact, self.track) {
            (Contact::Free | Contact::Clamped, _) => f,
            (Contact::Track | Contact::Landed, Track::External) => m * G + inp.f_magnet,
            (Contact::Track | Contact::Landed, _) => {
                let (a_m, _, _) = self.accelerations(x, inp, contact, f);
                m * (G - a_m) + inp.f_magnet
            }
        }
    }

    /// Right-hand side `x'` (the one place the equations of motion are evaluated), `inp.u`
    /// the voltage at the coil (with an amplifier lag the amplifier's output, not the command).
    #[inline]
    pub fn rhs(&self, x: &[f64; NX], inp: &RigInputs, contact: Contact) -> [f64; NX] {
        let f = self.force(x);
        let (a_m, a_w, a_w2) = self.accelerations(x, inp, contact, f);
        let i = self.current(x);
        let v_m = if contact == Contact::Clamped { 0.0 } else { x[V_M] };
        [v_m, a_m, x[W_DOT], a_w, self.flux_rate(inp.u, i), x[W2_DOT], a_w2]
    }

    /// Contact mode that holds at the start of a substep.
    pub(crate) fn contact_mode(&self, x: &[f64; NX], inp: &RigInputs) -> Contact {
        if self.fix_magnet {
            return Contact::Clamped;
        }
        let gap = self.gap(x);
        let eps = CONTACT_EPS;
        let f = self.force(x);
        let (a_m, a_w, a_w2) = self.free_accelerations(x, inp, f);
        let v_rel = x[V_M] - x[W_DOT] - x[W2_DOT];
        let a_rel = a_m - a_w - a_w2;
        if gap <= self.gap_min + eps && v_rel <= eps && a_rel <= 0.0 {
            return Contact::Track;
        }
        if gap >= self.gap_land - eps && v_rel >= -eps && a_rel >= 0.0 {
            return Contact::Landed;
        }
        Contact::Free
    }

    /// Plastic impact and position projection after a substep that crossed a stop.
    #[inline]
    pub(crate) fn enforce_stops(&self, x: &mut [f64; NX]) {
        if self.fix_magnet {
            return;
        }
        let gap = self.gap(x);
        let v_rel = x[V_M] - x[W_DOT] - x[W2_DOT];
        let (target, closing) = if gap < self.gap_min {
            (self.gap_min, v_rel < 0.0)
        } else if gap > self.gap_land {
            (self.gap_land, v_rel > 0.0)
        } else {
            return;
        };
        let d = target - gap;
        match (self.track, self.mode2) {
            (Track::OneMode { modal_mass, .. }, None) => {
                // Shift both bodies about their common centre of mass; plastic impact.
                let (m1, m2) = (self.magnet_mass(), modal_mass);
                x[Z_M] += d * m2 / (m1 + m2);
                x[W] -= d * m1 / (m1 + m2);
                if closing {
                    let v = (m1 * x[V_M] + m2 * x[W_DOT]) / (m1 + m2);
                    x[V_M] = v;
                    x[W_DOT] = v;
                }
            }
            (Track::Rigid | Track::External, None) => {
                x[Z_M] = x[W] + target;
                if closing {
                    x[V_M] = x[W_DOT];
                }
            }
            (_, Some(m2)) => {
                // Inverse-mass weighting: the same shift and impulse rule with three bodies.
                let (inv1, _) = self.mode1_terms(x);
                let (invm, inv2) = (1.0 / self.magnet_mass(), 1.0 / m2.modal_mass);
                let sum = invm + inv1 + inv2;
                x[Z_M] += d * invm / sum;
                x[W] -= d * inv1 / sum;
                x[W2] -= d * inv2 / sum;
                if closing {
                    let j = v_rel / sum;
                    x[V_M] -= j * invm;
                    x[W_DOT] += j * inv1;
                    x[W2_DOT] += j * inv2;
                }
            }
        }
    }

    /// Advance the state over a communication step `h` [s] with inputs held constant
    /// (the reference; the FMU steps with the compiled [`super::rig_kernel::RigKernel`]);
    /// an external track starts from `z_track_in`, `v_track_in`, moving with `a_track_in`:
    /// its displacement extrapolated quadratically over the step). With an amplifier lag the
    /// coil voltage `u_c` follows the command by its exact response, and the flux equation
    /// gets `u_c` at the RK4 stage times ([`amplifier::stage_voltages`]).
    pub fn step(&self, s: &mut RigState, inp: &RigInputs, h: f64) -> Result<(), String> {
        let n = substeps(h, self.h_max)?;
        let dt = h / n as f64;
        if self.track == Track::External {
            s.x[W] = inp.z_track_in;
            s.x[W_DOT] = inp.v_track_in;
        }
        for _ in 0..n {
            let mode = self.contact_mode(&s.x, inp);
            if self.amp_tau > 0.0 {
                let v = amplifier::stage_voltages(s.u_coil, inp.u, amplifier::decay(dt / 2.0, self.amp_tau));
                rk4_step_forced(&mut s.x, dt, v, |x, u| self.rhs(x, &RigInputs { u, ..*inp }, mode));
                s.u_coil = v[2];
            } else {
                rk4_step(&mut s.x, dt, |x| self.rhs(x, inp, mode));
            }
            self.enforce_stops(&mut s.x);
        }
        if self.amp_tau == 0.0 {
            s.u_coil = inp.u;
        }
        s.contact = self.contact_mode(&s.x, inp);
        if s.x.iter().any(|v| !v.is_finite()) {
            return Err(non_finite(&s.x));
        }
        Ok(())
    }

    /// Initial state. In equilibrium: magnet levitating at `gap0` with `F = m1 g + F_magnet`,
    /// track statically deflected. Otherwise: magnet at rest at `gap0` with no flux; when
    /// `gap0 = gap_land` it sits on its skids and the track carries its weight, otherwise it
    /// starts falling and the track is loaded by `F_track` only. The coil voltage `u_coil`
    /// starts at the equilibrium voltage `R i` of that flux (0 without flux), so that an
    /// amplifier lag starts in equilibrium too.
    pub fn initial_state(&self, gap0: f64, in_equilibrium: bool, inp: &RigInputs) -> Result<RigState, String> {
        if !(gap0 >= self.gap_min && gap0 <= self.gap_land) {
            return Err(format!("gap0 = {gap0} m must lie in [gap_min, gap_land] = [{}, {}] m", self.gap_min, self.gap_land));
        }
        let mut x = [0.0; NX];
        if in_equilibrium {
            let f = self.magnet_mass() * G + inp.f_magnet;
            if f < 0.0 {
                return Err(format!("no levitation equilibrium: m1 g + F_magnet = {f} N < 0"));
            }
            x[W] = match self.track {
                Track::External => inp.z_track_in,
                t => t.static_deflection(f + inp.f_track),
            };
            x[W_DOT] = if self.track == Track::External { inp.v_track_in } else { 0.0 };
            if let Some(m2) = self.mode2 {
                x[W2] = m2.static_deflection(f + inp.f_track);
            }
            x[Z_M] = gap0 + x[W] + x[W2];
            x[B] = self.force.flux_for_force(f, gap0);
        } else {
            let on_skids = gap0 >= self.gap_land * (1.0 - 1e-12);
            let load = if on_skids { self.magnet_mass() * G + inp.f_magnet + inp.f_track } else { inp.f_track };
            x[W] = match self.track {
                Track::External => inp.z_track_in,
                t => t.static_deflection(load),
            };
            x[W_DOT] = if self.track == Track::External { inp.v_track_in } else { 0.0 };
            if let Some(m2) = self.mode2 {
                x[W2] = m2.static_deflection(load);
            }
            x[Z_M] = gap0 + x[W] + x[W2];
        }
        // The amplifier (if any) holds the flux: B' = 0 at u_c = R i (0 without flux).
        let u_coil = self.r_ohm * self.current(&x);
        let mut s = RigState { x, contact: Contact::Free, u_coil };
        s.contact = self.contact_mode(&s.x, inp);
        Ok(s)
    }
}

/// The error of a step whose state became non-finite.
#[cold]
pub(crate) fn non_finite(x: &[f64; NX]) -> String {
    format!("the state became non-finite ({x:?}); the step is too large for h_max or the inputs are extreme")
}

/// The seed-000 rig on its spring track, every effect off, `h_max = 1e-5 s` (test fixture).
#[cfg(test)]
pub(crate) fn test_rig() -> RigParams {
    RigParams {
        m1: 7.4,
        n_turns: 830.0,
        r_ohm: 3.3,
        s_m2: 0.0019,
        force: ForceLaw::Fitted { k1: 19.955073, k2: 0.00135773 },
        track: Track::from_code(1, 2.66, 20000.0, 0.02, std::f64::consts::FRAC_1_SQRT_2).unwrap(),
        gap_min: 5e-4,
        gap_land: 8e-3,
        fix_magnet: false,
        h_max: 1e-5,
        l_core: 0.0,
        b_sat: 0.0,
        r_eddy: 0.0,
        m_payload: 0.0,
        mode2: None,
        amp_tau: 0.0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rig() -> RigParams {
        test_rig()
    }

    #[test]
    fn equilibrium_is_an_equilibrium() {
        let p = rig();
        let inp0 = RigInputs::default();
        let s0 = p.initial_state(0.005, true, &inp0).unwrap();
        let i = p.current(&s0.x);
        let inp = RigInputs { u: p.r_ohm * i, ..inp0 };
        let d = p.rhs(&s0.x, &inp, Contact::Free);
        for v in d {
            assert!(v.abs() < 1e-9, "{d:?}");
        }
    }

    #[test]
    fn effects_keep_the_equilibrium_and_the_terminal_equation() {
        // Payload and a second mode: still an equilibrium, F = (m1 + m_p) g, the track at
        // the magnet deflected by both modes' static deflections.
        let mut p = rig();
        p.m_payload = 0.8;
        p.mode2 = Some(TrackMode { modal_mass: 5.0, omega: 2.0 * std::f64::consts::PI * 40.0, zeta: 0.03 });
        p.l_core = 5e-4;
        p.b_sat = 0.6;
        p.r_eddy = 12.0;
        let s0 = p.initial_state(0.005, true, &RigInputs::default()).unwrap();
        let f = p.force(&s0.x);
        assert!((f - 8.2 * G).abs() < 1e-9);
        let w_static = f / 20000.0 + f / (5.0 * (2.0 * std::f64::consts::PI * 40.0f64).powi(2));
        assert!((p.track_displacement(&s0.x) - w_static).abs() < 1e-12);
        let inp = RigInputs { u: p.r_ohm * p.current(&s0.x), ..Default::default() };
        for v in p.rhs(&s0.x, &inp, Contact::Free) {
            assert!(v.abs() < 1e-9);
        }
        // Off equilibrium the terminal equation u = R i + N S B' holds with the eddy branch.
        let inp = RigInputs { u: 9.0, ..Default::default() };
        let bdot = p.rhs(&s0.x, &inp, Contact::Free)[B];
        let i = p.terminal_current(&s0.x, inp.u);
        assert!((p.r_ohm * i + p.n_turns * p.s_m2 * bdot - 9.0).abs() < 1e-12);
        assert!(i > p.current(&s0.x));
    }

    #[test]
    fn magnet_without_current_falls_onto_its_skids() {
        let p = rig();
        let mut s = p.initial_state(0.005, false, &RigInputs::default()).unwrap();
        for _ in 0..3000 {
            p.step(&mut s, &RigInputs::default(), 1e-3).unwrap();
        }
        assert_eq!(s.contact, Contact::Landed);
        assert!((s.x[Z_M] - s.x[W] - 0.008).abs() < 1e-9);
        // The track ends up carrying the magnet's weight (damped spring, 3 s).
        assert!((s.x[W] - 7.4 * G / 20000.0).abs() < 2e-4, "w = {}", s.x[W]);
    }

    #[test]
    fn strong_current_pulls_the_magnet_onto_the_track_without_nan() {
        let p = rig();
        let mut s = p.initial_state(0.005, true, &RigInputs::default()).unwrap();
        let inp = RigInputs { u: 60.0, ..Default::default() };
        for _ in 0..2000 {
            p.step(&mut s, &inp, 1e-4).unwrap();
        }
        assert_eq!(s.contact, Contact::Track);
        assert!((s.x[Z_M] - s.x[W] - 5e-4).abs() < 1e-9);
        assert!(s.x.iter().all(|v| v.is_finite()));
    }
}
