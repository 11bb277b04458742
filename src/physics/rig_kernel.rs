//! The rig's equations compiled for the step path.
//!
//! [`RigParams`] is the reference: one readable function per relation, parameters looked up
//! and combined on every evaluation. [`RigKernel`] evaluates the same relations with every
//! parameter-derived constant computed once when the FMU is initialized — reciprocal masses,
//! `ω²` and `2 ζ ω` of the track modes, `1/(μ0 N)`, `1/(N S (1 + R/R_e))`, `1/B_sat²` — so a
//! right-hand side costs one division (the force law's) plus one more with saturation on.
//! The candidate effects (core reluctance, saturation, eddy currents, payload, second mode,
//! external track, amplifier lag) are all in it; the amplifier lag takes a step path of its
//! own ([`RigKernel::step_lagged`]), so that without it the step is what it was. While the
//! magnet is free (the step path almost always) the contact test is two compares; held
//! contact is compiled too; the contact test at a stop, impacts and projections (a few per
//! lift) go through the reference functions unchanged.
//!
//! It agrees with the reference to rounding: the multiplications by reciprocals differ from
//! the reference's divisions in the last bits (≤ 1e-14 relative per evaluation and over
//! closed-loop trajectories with every effect, every track and contact; tests below).

use super::force::ForceLaw;
use super::integrate::{rk4_step, rk4_step_forced, substeps};
use super::rig::{Contact, RigInputs, RigParams, RigState, B, CONTACT_EPS, GAP_FLOOR, NX, V_M, W, W2, W2_DOT, W_DOT, Z_M};
use super::track::Track;
use super::{amplifier, coil, G, MU0};
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RigKernel {
    /// The reference the kernel was compiled from (contact, impacts, projections, outputs).
    pub p: RigParams,
    /// `1 / (m1 + m_p)` [1/kg].
    inv_mass: f64,
    /// Track mode 1: `1/M` [1/kg], `ω1²` [1/s²], `2 ζ ω1` [1/s] (zeros when rigid/external).
    inv_m1: f64,
    w1_sq: f64,
    c1: f64,
    /// Second track mode (zeros when off; then `w2 = w2' = 0` stay exactly zero).
    inv_m2: f64,
    w2_sq: f64,
    c2: f64,
    /// Eq (5) with core reluctance: `i = B (2 δ + l_core) / (μ0 N)`; this is `1/(μ0 N)` [A/(T m)].
    inv_mu0_n: f64,
    /// `1 / B_sat²` [1/T²] (saturation on when `> 0`).
    inv_bsat_sq: f64,
    /// Eq (6) with the eddy branch: `B' = (u − R i_m) / (N S (1 + R/R_e))`; this is the reciprocal.
    inv_ns_eff: f64,
    /// Eddy branch of the terminal current `i_e = N S B' / R_e`: this is `N S / R_e` [A s/T] (0 = off).
    ns_over_re: f64,
    /// An amplifier lag is on (`amp_tau > 0`): the step takes [`RigKernel::step_lagged`].
    lagged: bool,
}

/// What the plant reports at a communication point, from [`RigKernel::outputs`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigOutputs {
    /// Electromagnetic force F [N].
    pub force: f64,
    /// Magnet acceleration [m/s²] (down-positive).
    pub a_magnet: f64,
    /// Terminal current of the coil [A].
    pub current: f64,
    /// Downward force of the magnet on the track [N] ([`RigParams::load_on_track`]).
    pub load: f64,
}

impl RigParams {
    /// Compile the parameters for the step path (validate them first).
    pub fn compile(&self) -> RigKernel {
        let (inv_m1, w1_sq, c1) = match self.track {
            Track::OneMode { modal_mass, omega, zeta } => (1.0 / modal_mass, omega * omega, 2.0 * zeta * omega),
            Track::Rigid | Track::External => (0.0, 0.0, 0.0),
        };
        let (inv_m2, w2_sq, c2) = match self.mode2 {
            Some(m) => (1.0 / m.modal_mass, m.omega * m.omega, 2.0 * m.zeta * m.omega),
            None => (0.0, 0.0, 0.0),
        };
        let eddy = if self.r_eddy == 0.0 { 1.0 } else { 1.0 + self.r_ohm / self.r_eddy };
        RigKernel {
            p: *self,
            inv_mass: 1.0 / self.magnet_mass(),
            inv_m1,
            w1_sq,
            c1,
            inv_m2,
            w2_sq,
            c2,
            inv_mu0_n: 1.0 / (MU0 * self.n_turns),
            inv_bsat_sq: if self.b_sat > 0.0 { 1.0 / (self.b_sat * self.b_sat) } else { 0.0 },
            inv_ns_eff: 1.0 / (self.n_turns * self.s_m2 * eddy),
            ns_over_re: if self.r_eddy == 0.0 { 0.0 } else { self.n_turns * self.s_m2 / self.r_eddy },
            lagged: self.amp_tau > 0.0,
        }
    }
}

/// Length of the state without the second track mode: its first five entries. While the
/// mode is off `w2 = w2' = 0` stay exactly zero, and the step carries only these.
const NX1: usize = 5;

/// Entry `i` of a state of length `N` (the full state or its first [`NX1`] entries); the
/// second mode's entries read as zero from the short state.
#[inline(always)]
fn at<const N: usize>(x: &[f64; N], i: usize) -> f64 {
    if i < N {
        x[i]
    } else {
        0.0
    }
}

impl RigKernel {
    /// Magnetizing current [A]: eq (5) with core reluctance and saturation.
    #[inline(always)]
    fn current(&self, b: f64, gap: f64) -> f64 {
        let i = b * (2.0 * gap + self.p.l_core) * self.inv_mu0_n;
        if self.inv_bsat_sq > 0.0 {
            i / (1.0 - (b * b * self.inv_bsat_sq).min(coil::SATURATION_CLAMP))
        } else {
            i
        }
    }

    /// Force [N] by the chosen law at flux density `b` and a gap already floored.
    #[inline(always)]
    fn force(&self, b: f64, gap: f64) -> f64 {
        match self.p.force {
            ForceLaw::Fitted { k1, k2 } => k1 * b * b / (gap + k2),
            law => law.force(b, gap),
        }
    }

    /// Floored gap [m], force [N] and the unconstrained accelerations (magnet, track mode 1,
    /// track mode 2) [m/s²]: eq (1), (14) and the second mode.
    #[inline(always)]
    fn free<const N: usize>(&self, x: &[f64; N], inp: &RigInputs) -> (f64, f64, f64, f64, f64) {
        let gap = (x[Z_M] - x[W] - at(x, W2)).max(GAP_FLOOR);
        let f = self.force(x[B], gap);
        let a_m = G + (inp.f_magnet - f) * self.inv_mass;
        let load = f + inp.f_track;
        let a_w = match self.p.track {
            Track::External => inp.a_track_in,
            _ => load * self.inv_m1 - self.w1_sq * x[W] - self.c1 * x[W_DOT],
        };
        let a_w2 = if N == NX { load * self.inv_m2 - self.w2_sq * at(x, W2) - self.c2 * at(x, W2_DOT) } else { 0.0 };
        (gap, f, a_m, a_w, a_w2)
    }

    /// Accelerations while held on the track (pole faces or skids): what
    /// [`RigParams::accelerations`] gives for `Contact::Track | Contact::Landed`.
    #[inline(always)]
    fn held<const N: usize>(&self, x: &[f64; N], inp: &RigInputs, a_m: f64, a_w: f64, a_w2: f64) -> (f64, f64, f64) {
        match (self.p.track, self.p.mode2) {
            (Track::OneMode { modal_mass, .. }, None) => {
                // Magnet and track move together; the magnetic force is internal.
                let mt = self.p.magnet_mass();
                let a = (mt * G + inp.f_magnet + inp.f_track - modal_mass * (self.w1_sq * x[W] + self.c1 * x[W_DOT])) / (mt + modal_mass);
                (a, a, 0.0)
            }
            (Track::Rigid | Track::External, None) => (a_w, a_w, 0.0),
            (_, Some(_)) => {
                // Contact force P such that the magnet moves with the track.
                let p = (a_m - a_w - a_w2) / (self.inv_mass + self.inv_m1 + self.inv_m2);
                (a_m - p * self.inv_mass, a_w + p * self.inv_m1, a_w2 + p * self.inv_m2)
            }
        }
    }

    /// Right-hand side `x'` under the given contact mode: the equations of [`RigParams::rhs`]
    /// (`inp.u` the voltage at the coil).
    #[inline(always)]
    pub fn rhs(&self, x: &[f64; NX], inp: &RigInputs, contact: Contact) -> [f64; NX] {
        self.rhs_n(x, inp, inp.u, contact)
    }

    /// [`RigKernel::rhs`] on the full state (`N = NX`) or, with the second mode off, on its
    /// first [`NX1`] entries, with the coil voltage `u_c` [V] (the command `inp.u`, or the
    /// amplifier's output).
    #[inline(always)]
    fn rhs_n<const N: usize>(&self, x: &[f64; N], inp: &RigInputs, u_c: f64, contact: Contact) -> [f64; N] {
        let (gap, _, a_m, a_w, a_w2) = self.free(x, inp);
        let b_dot = (u_c - self.p.r_ohm * self.current(x[B], gap)) * self.inv_ns_eff;
        let (v_m, a_m, a_w, a_w2) = match contact {
            Contact::Free => (x[V_M], a_m, a_w, a_w2),
            Contact::Clamped => (0.0, 0.0, a_w, a_w2),
            Contact::Track | Contact::Landed => {
                let (am, aw, aw2) = self.held(x, inp, a_m, a_w, a_w2);
                (x[V_M], am, aw, aw2)
            }
        };
        let mut d = [0.0; N];
        (d[Z_M], d[V_M], d[W], d[W_DOT], d[B]) = (v_m, a_m, x[W_DOT], a_w, b_dot);
        if N == NX {
            (d[W2], d[W2_DOT]) = (at(x, W2_DOT), a_w2);
        }
        d
    }

    /// Force, magnet acceleration, terminal current and load on the track under the given
    /// contact mode: what [`RigParams::force`], [`RigParams::accelerations`],
    /// [`RigParams::terminal_current`] and [`RigParams::load_on_track`] give, the voltage at
    /// the coil (for the eddy branch of the current) the amplifier's output `u_coil` [V] with
    /// an amplifier lag, else the command `inp.u`.
    #[inline]
    pub fn outputs(&self, x: &[f64; NX], inp: &RigInputs, u_coil: f64, contact: Contact) -> RigOutputs {
        let (gap, f, a_free, a_w, a_w2) = self.free(x, inp);
        let i_m = self.current(x[B], gap);
        let current = if self.ns_over_re == 0.0 {
            i_m
        } else {
            let u_c = if self.lagged { u_coil } else { inp.u };
            let b_dot = (u_c - self.p.r_ohm * i_m) * self.inv_ns_eff;
            i_m + b_dot * self.ns_over_re
        };
        let mt = self.p.magnet_mass();
        let (a_magnet, load) = match contact {
            Contact::Free => (a_free, f),
            Contact::Clamped => (0.0, f),
            Contact::Track | Contact::Landed => {
                let a = self.held(x, inp, a_free, a_w, a_w2).0;
                let load = if self.p.track == Track::External { mt * G + inp.f_magnet } else { mt * (G - a) + inp.f_magnet };
                (a, load)
            }
        };
        RigOutputs { force: f, a_magnet, current, load }
    }

    /// Contact mode at the start of a substep: free strictly between the stops (two
    /// compares, the step path), otherwise [`RigParams`]'s test.
    #[inline(always)]
    fn contact_mode(&self, x: &[f64; NX], inp: &RigInputs) -> Contact {
        let (p, gap) = (&self.p, x[Z_M] - x[W] - x[W2]);
        if !p.fix_magnet && gap > p.gap_min + CONTACT_EPS && gap < p.gap_land - CONTACT_EPS {
            Contact::Free
        } else {
            p.contact_mode(x, inp)
        }
    }

    /// One substep: contact mode at its start, RK4 on the states that move, the stops.
    #[inline(always)]
    fn substep(&self, x: &mut [f64; NX], inp: &RigInputs, dt: f64) {
        let mode = self.contact_mode(x, inp);
        if self.p.mode2.is_none() {
            let mut y: [f64; NX1] = std::array::from_fn(|j| x[j]);
            self.rk4(&mut y, inp, mode, dt);
            x[..NX1].copy_from_slice(&y);
        } else {
            self.rk4(x, inp, mode, dt);
        }
        self.p.enforce_stops(x);
    }

    /// One RK4 substep under a contact mode fixed over it.
    #[inline(always)]
    fn rk4<const N: usize>(&self, x: &mut [f64; N], inp: &RigInputs, mode: Contact, dt: f64) {
        match mode {
            // Free flight, the common case, with its own copy of the stages.
            Contact::Free => rk4_step(x, dt, |x| self.rhs_n(x, inp, inp.u, Contact::Free)),
            mode => rk4_step(x, dt, |x| self.rhs_n(x, inp, inp.u, mode)),
        }
    }

    /// One RK4 step over `dt` under a contact mode fixed over it, the coil voltage `v` at the
    /// stage times ([`rk4_step_forced`]). Without the second mode only the first [`NX1`]
    /// entries are integrated.
    #[inline(always)]
    fn rk4_forced(&self, x: &mut [f64; NX], inp: &RigInputs, v: [f64; 3], dt: f64, mode: Contact) {
        if self.p.mode2.is_none() {
            let mut y: [f64; NX1] = std::array::from_fn(|j| x[j]);
            rk4_step_forced(&mut y, dt, v, |y, u| self.rhs_n(y, inp, u, mode));
            x[..NX1].copy_from_slice(&y);
        } else {
            rk4_step_forced(x, dt, v, |x, u| self.rhs_n(x, inp, u, mode));
        }
    }

    /// One RK4 step of free flight over `dt`, the coil voltage `v` at the stage times (`[u; 3]`
    /// for a voltage held), with no contact test and no stops: a prediction that ends where
    /// the gap leaves the free range (the diagnosis's windows).
    #[inline(always)]
    pub fn step_free(&self, x: &mut [f64; NX], inp: &RigInputs, v: [f64; 3], dt: f64) {
        self.rk4_forced(x, inp, v, dt, Contact::Free);
    }

    /// One substep with the amplifier lag: the coil voltages `v` at the RK4 stage times
    /// ([`amplifier::stage_voltages`]) drive the flux equation.
    #[inline(always)]
    fn substep_lagged(&self, x: &mut [f64; NX], inp: &RigInputs, v: [f64; 3], dt: f64) {
        let mode = self.contact_mode(x, inp);
        self.rk4_forced(x, inp, v, dt, mode);
        self.p.enforce_stops(x);
    }

    /// [`RigKernel::step`] with the amplifier lag (off the default step path): per substep
    /// the amplifier advances by its exact response `u_c ← u + (u_c − u) e^(−Δt/τ_a)`, the
    /// rig by RK4 driven by it.
    #[inline(never)]
    fn step_lagged(&self, s: &mut RigState, inp: &RigInputs, h: f64) -> Result<(), String> {
        let p = &self.p;
        let n = substeps(h, p.h_max)?;
        let dt = h / n as f64;
        if p.track == Track::External {
            s.x[W] = inp.z_track_in;
            s.x[W_DOT] = inp.v_track_in;
        }
        let d_half = amplifier::decay(0.5 * dt, p.amp_tau);
        for _ in 0..n {
            let v = amplifier::stage_voltages(s.u_coil, inp.u, d_half);
            self.substep_lagged(&mut s.x, inp, v, dt);
            s.u_coil = v[2];
        }
        self.finish_step(s, inp)
    }

    /// Contact mode at the end of a step; a non-finite state is an error.
    #[inline(always)]
    fn finish_step(&self, s: &mut RigState, inp: &RigInputs) -> Result<(), String> {
        s.contact = self.contact_mode(&s.x, inp);
        if !s.x.iter().all(|v| v.is_finite()) {
            return Err(super::rig::non_finite(&s.x));
        }
        Ok(())
    }

    /// Advance over a communication step `h` [s]: what [`RigParams::step`] does.
    pub fn step(&self, s: &mut RigState, inp: &RigInputs, h: f64) -> Result<(), String> {
        if self.lagged {
            return self.step_lagged(s, inp, h);
        }
        let p = &self.p;
        let n = substeps(h, p.h_max)?;
        let dt = h / n as f64;
        if p.track == Track::External {
            s.x[W] = inp.z_track_in;
            s.x[W_DOT] = inp.v_track_in;
        }
        if n == 1 {
            // One substep, the default: its own copy, so that nothing of the loop's set-up
            // (constants hoisted for many substeps) is on the common path.
            self.substep(&mut s.x, inp, dt);
        } else {
            for _ in 0..n {
                self.substep(&mut s.x, inp, dt);
            }
        }
        // No amplifier: the coil had the command over the step.
        s.u_coil = inp.u;
        self.finish_step(s, inp)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::physics::track::TrackMode;

    fn base() -> RigParams {
        crate::physics::rig::test_rig()
    }

    /// Every combination the plant can be built with: force laws, tracks, effects.
    fn variants() -> Vec<RigParams> {
        let mut out = Vec::new();
        let laws = [
            ForceLaw::Fitted { k1: 19.955073, k2: 0.00135773 },
            ForceLaw::Empirical { s: 0.0019 },
            ForceLaw::GapSquared { k: 0.079 },
            ForceLaw::GapInverse { k: 15.7 },
        ];
        let tracks = [base().track, Track::Rigid, Track::External];
        for (li, law) in laws.iter().enumerate() {
            for (ti, track) in tracks.iter().enumerate() {
                for effects in 0..4 {
                    let mut p = base();
                    p.force = *law;
                    p.track = *track;
                    if effects >= 1 {
                        p.l_core = 6e-4;
                        p.b_sat = 1.6;
                        p.r_eddy = 15.0;
                    }
                    if effects >= 2 {
                        p.m_payload = 1.1;
                    }
                    if effects == 3 && *track != Track::External {
                        p.mode2 = Some(TrackMode { modal_mass: 4.0, omega: 2.0 * std::f64::consts::PI * 45.0, zeta: 0.03 });
                    }
                    if li == 1 && ti == 0 && effects == 0 {
                        p.fix_magnet = true;
                    }
                    p.validate().unwrap();
                    out.push(p);
                }
            }
        }
        out
    }

    /// Deterministic pseudo-random numbers in [0, 1).
    fn lcg(seed: &mut u64) -> f64 {
        *seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (*seed >> 11) as f64 / (1u64 << 53) as f64
    }

    #[test]
    fn rhs_agrees_with_the_reference_on_random_states() {
        let mut seed = 7u64;
        for p in variants() {
            let k = p.compile();
            for _ in 0..200 {
                let mut x = [0.0; NX];
                x[W] = (lcg(&mut seed) - 0.5) * 4e-3;
                x[W_DOT] = (lcg(&mut seed) - 0.5) * 0.1;
                if p.mode2.is_some() {
                    x[W2] = (lcg(&mut seed) - 0.5) * 1e-3;
                    x[W2_DOT] = (lcg(&mut seed) - 0.5) * 0.05;
                }
                if p.track == Track::Rigid {
                    x[W] = 0.0;
                    x[W_DOT] = 0.0;
                }
                x[Z_M] = x[W] + x[W2] + 6e-4 + lcg(&mut seed) * 7e-3;
                x[V_M] = (lcg(&mut seed) - 0.5) * 0.2;
                x[B] = (lcg(&mut seed) - 0.2) * 0.6;
                let inp = RigInputs {
                    u: (lcg(&mut seed) - 0.5) * 60.0,
                    f_track: (lcg(&mut seed) - 0.5) * 50.0,
                    f_magnet: (lcg(&mut seed) - 0.5) * 50.0,
                    z_track_in: 0.0,
                    v_track_in: 0.0,
                    a_track_in: (lcg(&mut seed) - 0.5) * 2.0,
                };
                let mode = [Contact::Free, Contact::Track, Contact::Landed, Contact::Clamped][(lcg(&mut seed) * 4.0) as usize];
                let f = p.force(&x);
                let o = k.outputs(&x, &inp, inp.u, mode);
                let reference =
                    [f, p.accelerations(&x, &inp, mode, f).0, p.terminal_current(&x, inp.u), p.load_on_track(&x, &inp, mode, f)];
                for (j, (got, want)) in [o.force, o.a_magnet, o.current, o.load].into_iter().zip(reference).enumerate() {
                    let scale = want.abs().max([1.0, G + f, 1.0, 100.0 + f][j]);
                    assert!((got - want).abs() <= 1e-14 * scale, "{p:?} {mode:?}: output {j}: {got} vs {want}");
                }
                let want = p.rhs(&x, &inp, mode);
                let got = k.rhs(&x, &inp, mode);
                for j in 0..NX {
                    // Relative to the entry or to the size of its terms (a_m = g − F/m cancels;
                    // in held contact with a second mode the contact force cancels F).
                    let f = p.force(&x).abs();
                    let scale = want[j].abs().max([0.1, G + f, 0.1, G + f, 10.0, 0.1, G + f][j]);
                    assert!((got[j] - want[j]).abs() <= 1e-14 * scale, "{p:?}\nx = {x:?}\nentry {j}: {} vs {}", got[j], want[j]);
                }
            }
        }
    }

    /// Open-loop trajectories of the kernel and of the reference step agree: from the
    /// levitation equilibrium at 5 mm a little more voltage pulls the magnet onto the pole
    /// faces, it is held there, demagnetized so that it falls onto its skids, pulled up
    /// again and dropped (free
    /// flight is open-loop unstable at ~57 rad/s, so each free phase is kept short; the
    /// contacts are absorbing, so rounding differences do not grow through them).
    #[test]
    fn trajectories_agree_with_the_reference_step() {
        for p in variants() {
            agrees_with_the_reference_step(p);
        }
    }

    /// The same with an amplifier lag, much faster than a substep (3 µs) and slower (0.4 ms):
    /// the kernel's own step path ([`RigKernel::step_lagged`]) against the reference's. (A
    /// lag of 1.5 ms lengthens the open-loop unstable free phases enough that, with the 1/δ²
    /// law, the rounding difference moves a contact instant by a substep.)
    #[test]
    fn lagged_trajectories_agree_with_the_reference_step() {
        for (k, p) in variants().into_iter().enumerate() {
            let mut p = p;
            p.amp_tau = [3e-6, 4e-4][k % 2];
            p.validate().unwrap();
            agrees_with_the_reference_step(p);
            // The outputs use the amplifier's output as the coil voltage.
            let k = p.compile();
            let s = p.initial_state(5e-3, true, &RigInputs::default()).unwrap();
            let inp = RigInputs { u: 30.0, ..Default::default() };
            let o = k.outputs(&s.x, &inp, 4.0, s.contact);
            let want = p.terminal_current(&s.x, 4.0);
            assert!((o.current - want).abs() <= 1e-14 * want.abs().max(1.0), "{p:?}: {} vs {want}", o.current);
        }
    }

    /// The scenario of [`trajectories_agree_with_the_reference_step`] for one rig, at
    /// `h_max` 1e-5 and 1e-4 s.
    fn agrees_with_the_reference_step(p: RigParams) {
        for h_max in [1e-5, 1e-4] {
            let mut p = p;
            p.h_max = h_max;
            let k = p.compile();
            let inp0 = RigInputs::default();
            let mut a = p.initial_state(5e-3, true, &inp0).unwrap();
            let u_eq = p.r_ohm * p.current(&a.x);
            assert_eq!(a.u_coil, u_eq, "the coil voltage starts at the equilibrium voltage");
            let mut b = a;
            let mut max_rel = 0.0f64;
            let mut contacts = [false; 4];
            for n in 0..6000 {
                let t = n as f64 * 1e-4;
                let u = match t {
                    t if t < 0.1 => u_eq + 0.5,
                    t if t < 0.2 => 0.6 * u_eq,
                    // Demagnetize (to 0.02 T), then the magnet falls onto its skids.
                    t if !(0.4..0.45).contains(&t) => {
                        if a.x[B] > 0.02 {
                            -40.0
                        } else {
                            0.0
                        }
                    }
                    _ => 60.0,
                };
                let inp = RigInputs {
                    u,
                    f_magnet: if t > 0.15 { 5.0 } else { 0.0 },
                    f_track: 3.0,
                    z_track_in: 1e-4 * (30.0 * t).sin(),
                    v_track_in: 3e-3 * (30.0 * t).cos(),
                    a_track_in: -0.09 * (30.0 * t).sin(),
                };
                p.step(&mut a, &inp, 1e-4).unwrap();
                k.step(&mut b, &inp, 1e-4).unwrap();
                assert_eq!(a.contact, b.contact, "{p:?} at t = {t}");
                contacts[a.contact as usize] = true;
                for j in 0..NX {
                    let scale = [1e-2, 1.0, 1e-2, 1.0, 1.0, 1e-2, 1.0][j];
                    max_rel = max_rel.max((a.x[j] - b.x[j]).abs() / scale);
                }
                max_rel = max_rel.max((a.u_coil - b.u_coil).abs() / 10.0);
                if p.amp_tau == 0.0 {
                    assert_eq!(b.u_coil, u, "without a lag the coil had the command");
                }
            }
            // Rounding (1e-16) grows through the open-loop unstable free phases (to
            // ≤ 3e-10 with the 1/δ² law, ≤ 1e-13 with the others).
            assert!(max_rel < 1e-9, "{p:?}: kernel differs from the reference by {max_rel:e}");
            if !p.fix_magnet {
                assert!(
                    contacts[Contact::Free as usize] && contacts[Contact::Track as usize] && contacts[Contact::Landed as usize],
                    "{p:?}: the scenario should visit free flight and track contact: {contacts:?}"
                );
            }
        }
    }
}
