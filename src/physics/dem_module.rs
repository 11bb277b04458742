//! Seed 001: the double-electromagnet (DEM) module, a rigid bracket in heave and pitch carried
//! by two electromagnets (eq 1–9).
//!
//! **Sign convention (seed 001, stated once):** gaps are distances from the rail, positive
//! downward: `d1`, `d2` are the sensor gaps at points A and B, at `±L` from the centre `O`;
//! `δ1`, `δ2` are the magnet gaps at `±l` (eq 5). Heave `d = (d1 + d2)/2` and pitch
//! `θ = (d1 − d2)/(2L)` (eq 2) are positive downward and "end A down". The magnet forces
//! `F1, F2 ≥ 0` pull the bracket up toward the rail; the loads `N1, N2` (at A and B, at `±L`)
//! push it down. Point A, sensor 1, magnet 1 and load N1 are on the same side.
//!
//! State of the plant: `q = [d1, d1', d2, d2']` and the coil currents `[i1, i2]`.
//! Derivations (checked in the tests below and against the model notes):
//! - eq (1) with (2) gives eq (3)–(4): `d1'' = −A F1 − B F2 + C N1 + D N2 + g` and the mirror,
//!   `A = 1/m + Ll/I`, `B = 1/m − Ll/I`, `C = 1/m + L²/I`, `D = 1/m − L²/I`;
//! - eq (5): `δ1 = P d1 + Q d2`, `δ2 = Q d1 + P d2`, `P = (L+l)/(2L)`, `Q = (L−l)/(2L)`;
//! - eq (6): `F = K i²/δ²` with `K = μ0 N² S / 4` (two pole faces of area S in series, flux
//!   `B = μ0 N i/(2δ)`, force `B² S/μ0`), so that the inductance is `2K/δ` (eq 7);
//! - eq (7)–(8), the second line of eq (8) corrected (model notes erratum 2):
//!   `u = R i + (2K/δ) i' − (2K i/δ²) δ'`, i.e. `i' = δ (u − R i)/(2K) + i δ'/δ`.
//!
//! Contact (as for the seed-000 plant): each magnet's pole faces touch the rail at
//! `δ = gap_min`; unlevitated, the bracket rests on landing skids at the magnets at
//! `δ = gap_land`. Contact forces act at the magnets like (negative or positive) extra magnet
//! forces; impacts are perfectly plastic; the gap never leaves `[gap_min, gap_land]`.

use super::integrate::{rk4_step, substeps};
use super::{G, MU0};
use serde::{Deserialize, Serialize};

/// Smallest magnet gap [m] used inside the force and coil relations (guards δ → 0).
const GAP_FLOOR: f64 = 1e-6;

/// Geometry and inertia of the module (seed 001 Table 1 and Fig. 2), with the constants of
/// eq (4), (5) and the magnets' mobility derived once by [`DemGeometry::new`] (they are used
/// in every right-hand side; the fields are private so they cannot go stale).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DemGeometry {
    /// Mass of the suspended bracket with both magnets [kg].
    m: f64,
    /// Pitch inertia about the centre O [kg m²].
    i_pitch: f64,
    /// Distance O → sensors and load points [m].
    l_sensor: f64,
    /// Distance O → magnets (force action points) [m].
    l_magnet: f64,
    coef: Coefficients,
    p: f64,
    q: f64,
    mobility: (f64, f64),
}

impl DemGeometry {
    /// Seed 001 Table 1: m = 14.852 kg, I = 0.5648 kg m², L = 0.3 m, l = 0.168 m.
    pub const TABLE1: DemGeometry = DemGeometry::new(14.852, 0.5648, 0.3, 0.168);

    /// Mass `m` [kg], pitch inertia `I` [kg m²], sensor and load distance `L` [m], magnet
    /// distance `l` [m] from the centre O.
    pub const fn new(m: f64, i_pitch: f64, l_sensor: f64, l_magnet: f64) -> DemGeometry {
        let (big_l, l) = (l_sensor, l_magnet);
        DemGeometry {
            m,
            i_pitch,
            l_sensor,
            l_magnet,
            // Eq (4).
            coef: Coefficients {
                a: 1.0 / m + big_l * l / i_pitch,
                b: 1.0 / m - big_l * l / i_pitch,
                c: 1.0 / m + big_l * big_l / i_pitch,
                d: 1.0 / m - big_l * big_l / i_pitch,
            },
            // Eq (5).
            p: (big_l + l) / (2.0 * big_l),
            q: (big_l - l) / (2.0 * big_l),
            mobility: (1.0 / m + l * l / i_pitch, 1.0 / m - l * l / i_pitch),
        }
    }

    /// Mass of the suspended bracket with both magnets [kg].
    pub fn m(&self) -> f64 {
        self.m
    }

    /// Pitch inertia about the centre O [kg m²].
    pub fn i_pitch(&self) -> f64 {
        self.i_pitch
    }

    /// Distance O → sensors and load points `L` [m].
    pub fn l_sensor(&self) -> f64 {
        self.l_sensor
    }

    /// Distance O → magnets `l` [m].
    pub fn l_magnet(&self) -> f64 {
        self.l_magnet
    }

    pub fn validate(&self) -> Result<(), String> {
        let g = self;
        if !(g.m > 0.0 && g.i_pitch > 0.0 && g.l_sensor > 0.0 && g.l_magnet > 0.0) {
            return Err(format!(
                "need m > 0, I > 0, L > 0, l > 0 (got m = {}, I = {}, L = {}, l = {})",
                g.m, g.i_pitch, g.l_sensor, g.l_magnet
            ));
        }
        if !(g.l_magnet < g.l_sensor) {
            // P, Q of eq (5) need l < L for Q > 0; l = L makes the sensors sit on the magnets.
            return Err(format!("need l < L (magnets between the sensors; got l = {}, L = {})", g.l_magnet, g.l_sensor));
        }
        if (self.coefficients().a.powi(2) - self.coefficients().b.powi(2)).abs() < 1e-300 {
            return Err("A_K^2 = B_K^2: the decoupling matrix E(x) of eq (13) is singular".into());
        }
        Ok(())
    }

    /// Eq (4): the coefficients `A_K, B_K, C_K, D_K`.
    #[inline]
    pub fn coefficients(&self) -> Coefficients {
        self.coef
    }

    /// Eq (5): `P = (L + l)/(2L)`, `Q = (L − l)/(2L)`.
    #[inline]
    pub fn pq(&self) -> (f64, f64) {
        (self.p, self.q)
    }

    /// Eq (5): magnet gaps `(δ1, δ2)` from sensor gaps `(d1, d2)` (also maps rates).
    #[inline]
    pub fn magnet_gaps(&self, d1: f64, d2: f64) -> (f64, f64) {
        let (p, q) = self.pq();
        (p * d1 + q * d2, q * d1 + p * d2)
    }

    /// Eq (5) inverted: sensor gaps from magnet gaps.
    pub fn sensor_gaps(&self, delta1: f64, delta2: f64) -> (f64, f64) {
        let (p, q) = self.pq();
        let det = p * p - q * q; // = l/L
        ((p * delta1 - q * delta2) / det, (p * delta2 - q * delta1) / det)
    }

    /// Eq (3): sensor-gap accelerations `(d1'', d2'')` [m/s²] from magnet forces and loads [N].
    #[inline]
    pub fn accelerations(&self, f1: f64, f2: f64, n1: f64, n2: f64) -> (f64, f64) {
        let k = self.coefficients();
        (-k.a * f1 - k.b * f2 + k.c * n1 + k.d * n2 + G, -k.b * f1 - k.a * f2 + k.d * n1 + k.c * n2 + G)
    }

    /// Eq (1) directly: heave and pitch accelerations `(d'', θ'')` (for cross-checks).
    pub fn heave_pitch_accelerations(&self, f1: f64, f2: f64, n1: f64, n2: f64) -> (f64, f64) {
        let (big_l, l) = (self.l_sensor, self.l_magnet);
        ((-f1 - f2 + n1 + n2 + self.m * G) / self.m, (n1 * big_l - n2 * big_l - f1 * l + f2 * l) / self.i_pitch)
    }

    /// Inverse mass matrix at the magnets, `δ'' = −[[a, b], [b, a]] [F1, F2]` + …:
    /// `a = 1/m + l²/I`, `b = 1/m − l²/I` (contact impulses and forces act through it).
    #[inline]
    pub fn magnet_mobility(&self) -> (f64, f64) {
        self.mobility
    }

    /// Magnet forces `(F1, F2)` that hold the bracket at rest under loads `N1, N2`
    /// (eq 3 with `d'' = 0`; the moment balance gives `F1 = N1 (L+l)/(2l) + N2 (l−L)/(2l) + m g/2`).
    pub fn static_forces(&self, n1: f64, n2: f64) -> (f64, f64) {
        let k = self.coefficients();
        let (b1, b2) = (k.c * n1 + k.d * n2 + G, k.d * n1 + k.c * n2 + G);
        let det = k.a * k.a - k.b * k.b;
        ((k.a * b1 - k.b * b2) / det, (k.a * b2 - k.b * b1) / det)
    }
}

/// Eq (4).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Coefficients {
    pub a: f64,
    pub b: f64,
    pub c: f64,
    pub d: f64,
}

/// `K = μ0 N² S / 4` [N m²/A²] of eq (6) (model notes; not printed in the paper).
#[inline]
pub fn force_constant(n_turns: f64, s_m2: f64) -> f64 {
    MU0 * n_turns * n_turns * s_m2 / 4.0
}

/// Eq (6): `F = K i²/δ²` [N].
#[inline]
pub fn force(k: f64, i: f64, delta: f64) -> f64 {
    let d = delta.max(GAP_FLOOR);
    k * i * i / (d * d)
}

/// Eq (6) inverted: the current `i = δ √(F/K)` [A] that gives force `F ≥ 0`.
#[inline]
pub fn current_for_force(k: f64, f: f64, delta: f64) -> f64 {
    delta * (f.max(0.0) / k).sqrt()
}

/// Coil inductance `2K/δ` [H] (eq 7).
#[inline]
pub fn inductance(k: f64, delta: f64) -> f64 {
    2.0 * k / delta.max(GAP_FLOOR)
}

/// Eq (7)/(8) solved for the current rate: `i' = δ (u − R i)/(2K) + i δ'/δ` [A/s].
#[inline]
pub fn current_rate(k: f64, r: f64, u: f64, i: f64, delta: f64, delta_rate: f64) -> f64 {
    let d = delta.max(GAP_FLOOR);
    d * (u - r * i) / (2.0 * k) + i * delta_rate / d
}

/// Eq (7): the voltage that gives current rate `i'` at gap `δ` moving at `δ'` [V].
#[inline]
pub fn voltage(k: f64, r: f64, i: f64, i_rate: f64, delta: f64, delta_rate: f64) -> f64 {
    let d = delta.max(GAP_FLOOR);
    r * i + 2.0 * k * i_rate / d - 2.0 * k * i * delta_rate / (d * d)
}

// ---------------------------------------------------------------------------------------
// The plant: bracket + two coils, with contact.

pub const D1: usize = 0;
pub const D1_DOT: usize = 1;
pub const D2: usize = 2;
pub const D2_DOT: usize = 3;
pub const I1: usize = 4;
pub const I2: usize = 5;

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DemParams {
    pub geo: DemGeometry,
    /// `K` of eq (6) [N m²/A²].
    pub k: f64,
    /// Coil resistance [Ω] (the same for both coils).
    pub r: f64,
    /// Currents are inputs (ideal current loop) instead of states driven by voltages.
    pub ideal_current: bool,
    /// Bracket clamped at its initial position (coil tests).
    pub fix_bracket: bool,
    pub gap_min: f64,
    pub gap_land: f64,
    pub h_max: f64,
}

#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct DemInputs {
    /// Coil voltages [V].
    pub u1: f64,
    pub u2: f64,
    /// Loads at A and B [N], downward positive.
    pub n1: f64,
    pub n2: f64,
    /// Current commands [A] (used when `ideal_current`).
    pub i1_cmd: f64,
    pub i2_cmd: f64,
}

/// Contact state of one magnet.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum MagnetContact {
    Free = 0,
    /// Pole faces on the rail (δ = gap_min).
    Rail = 1,
    /// Resting on the landing skids (δ = gap_land).
    Skids = 2,
    /// Bracket clamped (`fix_bracket`).
    Clamped = 3,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DemState {
    pub x: [f64; 6],
    pub contact: [MagnetContact; 2],
}

/// What the plant reports at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DemOutputs {
    pub d1: f64,
    pub d2: f64,
    pub d1_dot: f64,
    pub d2_dot: f64,
    pub d1_ddot: f64,
    pub d2_ddot: f64,
    pub i1: f64,
    pub i2: f64,
    pub f1: f64,
    pub f2: f64,
    pub delta1: f64,
    pub delta2: f64,
}

impl DemParams {
    pub fn validate(&self) -> Result<(), String> {
        self.geo.validate()?;
        if !(self.k > 0.0 && self.r >= 0.0) {
            return Err(format!("need K > 0 (N > 0, S > 0) and R >= 0 (got K = {}, R = {})", self.k, self.r));
        }
        if !(self.gap_min > 0.0 && self.gap_min < self.gap_land) {
            return Err(format!("need 0 < gap_min < gap_land (got gap_min = {}, gap_land = {})", self.gap_min, self.gap_land));
        }
        if !(self.h_max > 0.0) {
            return Err(format!("h_max = {} must be > 0", self.h_max));
        }
        Ok(())
    }

    /// Currents in use: the states, or the commands with an ideal current loop.
    #[inline]
    fn currents(&self, x: &[f64; 6], inp: &DemInputs) -> (f64, f64) {
        if self.ideal_current {
            (inp.i1_cmd, inp.i2_cmd)
        } else {
            (x[I1], x[I2])
        }
    }

    /// Magnet forces (eq 5, 6).
    #[inline]
    pub fn forces(&self, x: &[f64; 6], inp: &DemInputs) -> (f64, f64) {
        let (i1, i2) = self.currents(x, inp);
        let (g1, g2) = self.geo.magnet_gaps(x[D1], x[D2]);
        (force(self.k, i1, g1), force(self.k, i2, g2))
    }

    /// Sensor-gap accelerations under the given contact state (contact forces solved so
    /// that held magnets do not move relative to the rail).
    #[inline]
    pub fn accelerations(&self, x: &[f64; 6], inp: &DemInputs, contact: [MagnetContact; 2]) -> (f64, f64) {
        if contact.contains(&MagnetContact::Clamped) {
            return (0.0, 0.0);
        }
        let (f1, f2) = self.forces(x, inp);
        let (a1, a2) = self.geo.accelerations(f1, f2, inp.n1, inp.n2);
        let held = [contact[0] != MagnetContact::Free, contact[1] != MagnetContact::Free];
        if !held[0] && !held[1] {
            return (a1, a2);
        }
        let lam = self.contact_forces(a1, a2, held);
        let k = self.geo.coefficients();
        // A contact force λ_j acts at magnet j like an extra magnet force (upward positive).
        (a1 - k.a * lam[0] - k.b * lam[1], a2 - k.b * lam[0] - k.a * lam[1])
    }

    /// Contact forces `λ` (upward positive, at the magnets) that make the held magnets'
    /// gap acceleration zero, given the free sensor-gap accelerations.
    #[inline]
    fn contact_forces(&self, a1: f64, a2: f64, held: [bool; 2]) -> [f64; 2] {
        let (e1, e2) = self.geo.magnet_gaps(a1, a2); // free magnet-gap accelerations
        let (ma, mb) = self.geo.magnet_mobility(); // δ'' = e − [[ma, mb], [mb, ma]] λ
        match held {
            [true, true] => {
                let det = ma * ma - mb * mb;
                [(ma * e1 - mb * e2) / det, (ma * e2 - mb * e1) / det]
            }
            [true, false] => [e1 / ma, 0.0],
            [false, true] => [0.0, e2 / ma],
            [false, false] => [0.0, 0.0],
        }
    }

    /// Right-hand side of the state equations (the one place they are evaluated).
    #[inline]
    pub fn rhs(&self, x: &[f64; 6], inp: &DemInputs, contact: [MagnetContact; 2]) -> [f64; 6] {
        let (a1, a2) = self.accelerations(x, inp, contact);
        let clamped = contact.contains(&MagnetContact::Clamped);
        let (v1, v2) = if clamped { (0.0, 0.0) } else { (x[D1_DOT], x[D2_DOT]) };
        let (di1, di2) = if self.ideal_current {
            (0.0, 0.0)
        } else {
            let (g1, g2) = self.geo.magnet_gaps(x[D1], x[D2]);
            let (r1, r2) = self.geo.magnet_gaps(v1, v2);
            (current_rate(self.k, self.r, inp.u1, x[I1], g1, r1), current_rate(self.k, self.r, inp.u2, x[I2], g2, r2))
        };
        [v1, a1, v2, a2, di1, di2]
    }

    /// Contact state that holds at the start of a substep: for every magnet at a stop and
    /// not separating, try the combinations of held magnets (both, either, none) and take
    /// the first whose contact forces push the right way and whose free magnets do not
    /// move into their stops.
    fn contact_mode(&self, x: &[f64; 6], inp: &DemInputs) -> [MagnetContact; 2] {
        if self.fix_bracket {
            return [MagnetContact::Clamped; 2];
        }
        let eps = 1e-12;
        let (g1, g2) = self.geo.magnet_gaps(x[D1], x[D2]);
        let (r1, r2) = self.geo.magnet_gaps(x[D1_DOT], x[D2_DOT]);
        let touching = |g: f64, r: f64| {
            if g <= self.gap_min + eps && r <= eps {
                MagnetContact::Rail
            } else if g >= self.gap_land - eps && r >= -eps {
                MagnetContact::Skids
            } else {
                MagnetContact::Free
            }
        };
        let t = [touching(g1, r1), touching(g2, r2)];
        if t == [MagnetContact::Free; 2] {
            return t;
        }
        let (f1, f2) = self.forces(x, inp);
        let (a1, a2) = self.geo.accelerations(f1, f2, inp.n1, inp.n2);
        let candidates: [[bool; 2]; 4] = [[true, true], [true, false], [false, true], [false, false]];
        for held in candidates {
            if (held[0] && t[0] == MagnetContact::Free) || (held[1] && t[1] == MagnetContact::Free) {
                continue;
            }
            let lam = self.contact_forces(a1, a2, held);
            let mode = [if held[0] { t[0] } else { MagnetContact::Free }, if held[1] { t[1] } else { MagnetContact::Free }];
            let (b1, b2) = self.accelerations(x, inp, mode);
            let (e1, e2) = self.geo.magnet_gaps(b1, b2);
            let ok = |j: usize, lam: f64, e: f64| match (t[j], held[j]) {
                // The rail can only push the magnet away (down): λ ≤ 0. Skids only up: λ ≥ 0.
                (MagnetContact::Rail, true) => lam <= 0.0,
                (MagnetContact::Skids, true) => lam >= 0.0,
                // A magnet at a stop left free must not accelerate into it.
                (MagnetContact::Rail, false) => e >= 0.0,
                (MagnetContact::Skids, false) => e <= 0.0,
                _ => true,
            };
            if ok(0, lam[0], e1) && ok(1, lam[1], e2) {
                return mode;
            }
        }
        [MagnetContact::Free; 2]
    }

    /// Plastic impact and position projection after a substep that crossed a stop: the
    /// corrections act through the magnets' mobility (mass-weighted, as contact impulses).
    /// A magnet already resting at a stop takes part in the impact: it lifts off if the
    /// impulse makes it separate faster than gravity can bring it back within a few substeps
    /// (`4 g dt`), otherwise it stays (without this the two magnets take turns bouncing on
    /// their skids with the velocity one substep of free fall gives).
    fn enforce_stops(&self, x: &mut [f64; 6], dt: f64) {
        if self.fix_bracket {
            return;
        }
        let eps = 1e-12;
        let (g1, g2) = self.geo.magnet_gaps(x[D1], x[D2]);
        let violated = |g: f64| g < self.gap_min || g > self.gap_land;
        if !violated(g1) && !violated(g2) {
            return;
        }
        let stop = |g: f64| {
            if g <= self.gap_min + eps {
                Some(MagnetContact::Rail)
            } else if g >= self.gap_land - eps {
                Some(MagnetContact::Skids)
            } else {
                None
            }
        };
        let at = [stop(g1), stop(g2)];
        let k = self.geo.coefficients();
        // Sensor-gap change produced by magnet "impulses" λ (upward positive):
        // Δq = −[[A, B], [B, A]] λ, magnet-gap change Δδ = −[[ma, mb], [mb, ma]] λ.
        let apply = |x: &mut [f64; 6], i: usize, j: usize, lam: [f64; 2]| {
            x[i] -= k.a * lam[0] + k.b * lam[1];
            x[j] -= k.b * lam[0] + k.a * lam[1];
        };
        let target = |c: Option<MagnetContact>| if c == Some(MagnetContact::Rail) { self.gap_min } else { self.gap_land };
        // Positions: violated magnets land exactly on their stops, one resting stays put.
        let held = [at[0].is_some(), at[1].is_some()];
        let want = [if held[0] { target(at[0]) - g1 } else { 0.0 }, if held[1] { target(at[1]) - g2 } else { 0.0 }];
        apply(x, D1, D2, self.solve_held(want, held));
        // Velocities: the plastic impulse that stops the closing motion at the stops, found
        // among the combinations of magnets at a stop (rail impulses push down, skid ones up).
        let (r1, r2) = self.geo.magnet_gaps(x[D1_DOT], x[D2_DOT]);
        let closing = |c: Option<MagnetContact>, r: f64| match c {
            Some(MagnetContact::Rail) => r < 0.0,
            Some(_) => r > 0.0,
            None => false,
        };
        if !closing(at[0], r1) && !closing(at[1], r2) {
            return;
        }
        let (ma, mb) = self.geo.magnet_mobility();
        for held in [[true, true], [true, false], [false, true]] {
            if (held[0] && at[0].is_none()) || (held[1] && at[1].is_none()) {
                continue;
            }
            let want = [if held[0] { -r1 } else { 0.0 }, if held[1] { -r2 } else { 0.0 }];
            let p = self.solve_held(want, held);
            let sign_ok = |j: usize| match (held[j], at[j]) {
                (true, Some(MagnetContact::Rail)) => p[j] <= 0.0,
                (true, _) => p[j] >= 0.0,
                (false, _) => true,
            };
            let (n1, n2) = (r1 - ma * p[0] - mb * p[1], r2 - mb * p[0] - ma * p[1]);
            let free_ok = |j: usize, r: f64| held[j] || !closing(at[j], r);
            if sign_ok(0) && sign_ok(1) && free_ok(0, n1) && free_ok(1, n2) {
                let v_stick = 4.0 * G * dt;
                let sticks = |j: usize, r: f64| !held[j] && at[j].is_some() && r.abs() < v_stick;
                if sticks(0, n1) || sticks(1, n2) {
                    // Both stay on their stops: zero both rates.
                    apply(x, D1_DOT, D2_DOT, self.solve_held([-r1, -r2], [true, true]));
                } else {
                    apply(x, D1_DOT, D2_DOT, p);
                }
                return;
            }
        }
    }

    /// `λ` on the held magnets such that `−[[ma, mb], [mb, ma]] λ = want` there.
    fn solve_held(&self, want: [f64; 2], held: [bool; 2]) -> [f64; 2] {
        let (ma, mb) = self.geo.magnet_mobility();
        match held {
            [true, true] => {
                let det = ma * ma - mb * mb;
                [-(ma * want[0] - mb * want[1]) / det, -(ma * want[1] - mb * want[0]) / det]
            }
            [true, false] => [-want[0] / ma, 0.0],
            [false, true] => [0.0, -want[1] / ma],
            [false, false] => [0.0, 0.0],
        }
    }

    /// Advance the state over a communication step `h` [s] with the inputs held constant.
    pub fn step(&self, s: &mut DemState, inp: &DemInputs, h: f64) -> Result<(), String> {
        let n = substeps(h, self.h_max)?;
        let dt = h / n as f64;
        if self.ideal_current {
            s.x[I1] = inp.i1_cmd;
            s.x[I2] = inp.i2_cmd;
        }
        for _ in 0..n {
            let mode = self.contact_mode(&s.x, inp);
            rk4_step(&mut s.x, dt, |x| self.rhs(x, inp, mode));
            self.enforce_stops(&mut s.x, dt);
        }
        s.contact = self.contact_mode(&s.x, inp);
        if s.x.iter().any(|v| !v.is_finite()) {
            return Err(format!("the state became non-finite ({:?}); the inputs are extreme or h_max too large", s.x));
        }
        Ok(())
    }

    /// Outputs at state `s` with inputs `inp` (accelerations and, with an ideal current
    /// loop, currents and forces depend directly on the inputs).
    pub fn outputs(&self, s: &DemState, inp: &DemInputs) -> DemOutputs {
        let x = &s.x;
        let (i1, i2) = self.currents(x, inp);
        let (f1, f2) = self.forces(x, inp);
        let (a1, a2) = self.accelerations(x, inp, s.contact);
        let clamped = s.contact.contains(&MagnetContact::Clamped);
        let (g1, g2) = self.geo.magnet_gaps(x[D1], x[D2]);
        DemOutputs {
            d1: x[D1],
            d2: x[D2],
            d1_dot: if clamped { 0.0 } else { x[D1_DOT] },
            d2_dot: if clamped { 0.0 } else { x[D2_DOT] },
            d1_ddot: a1,
            d2_ddot: a2,
            i1,
            i2,
            f1,
            f2,
            delta1: g1,
            delta2: g2,
        }
    }

    /// Initial state at sensor gaps `(d1_0, d2_0)`. In equilibrium: at rest, levitating,
    /// the currents those of [`DemGeometry::static_forces`] under the loads at start.
    /// Otherwise: at rest with no current (at `gap_land` on both magnets: on the skids).
    pub fn initial_state(&self, d1_0: f64, d2_0: f64, in_equilibrium: bool, inp: &DemInputs) -> Result<DemState, String> {
        let (g1, g2) = self.geo.magnet_gaps(d1_0, d2_0);
        let tol = 1e-12;
        for (j, g) in [(1, g1), (2, g2)] {
            if !(g >= self.gap_min - tol && g <= self.gap_land + tol) {
                return Err(format!(
                    "initial sensor gaps d1_0 = {d1_0} m, d2_0 = {d2_0} m put magnet {j} at gap {g} m, outside [gap_min, gap_land] = [{}, {}] m (eq 5)",
                    self.gap_min, self.gap_land
                ));
            }
        }
        let mut x = [d1_0, 0.0, d2_0, 0.0, 0.0, 0.0];
        if in_equilibrium {
            let (f1, f2) = self.geo.static_forces(inp.n1, inp.n2);
            if f1 < 0.0 || f2 < 0.0 {
                return Err(format!(
                    "no levitation equilibrium under loads N1 = {} N, N2 = {} N: it needs magnet forces F1 = {f1:.3} N, F2 = {f2:.3} N, and a magnet can only pull",
                    inp.n1, inp.n2
                ));
            }
            x[I1] = current_for_force(self.k, f1, g1);
            x[I2] = current_for_force(self.k, f2, g2);
        }
        if self.ideal_current {
            x[I1] = inp.i1_cmd;
            x[I2] = inp.i2_cmd;
        }
        let mut s = DemState { x, contact: [MagnetContact::Free; 2] };
        s.contact = self.contact_mode(&s.x, inp);
        Ok(s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plant() -> DemParams {
        DemParams {
            geo: DemGeometry::TABLE1,
            k: force_constant(663.0, 0.0015),
            r: 2.0,
            ideal_current: false,
            fix_bracket: false,
            gap_min: 5e-4,
            gap_land: 0.01,
            h_max: 1e-5,
        }
    }

    #[test]
    fn eq3_agrees_with_eq1_through_eq2() {
        let g = DemGeometry::TABLE1;
        for &(f1, f2, n1, n2) in &[(100.0, 80.0, 36.5, 36.5), (10.0, 200.0, 0.0, 50.0), (0.0, 0.0, 5.0, -3.0)] {
            let (a1, a2) = g.accelerations(f1, f2, n1, n2);
            let (dd, th) = g.heave_pitch_accelerations(f1, f2, n1, n2);
            // d1 = d + L θ, d2 = d − L θ (eq 2)
            assert!((a1 - (dd + g.l_sensor() * th)).abs() < 1e-12);
            assert!((a2 - (dd - g.l_sensor() * th)).abs() < 1e-12);
        }
    }

    #[test]
    fn eq5_is_the_rigid_body_at_the_magnets() {
        let g = DemGeometry::TABLE1;
        let (d1, d2) = (0.004, 0.0065);
        let (d, th) = ((d1 + d2) / 2.0, (d1 - d2) / (2.0 * g.l_sensor()));
        let (g1, g2) = g.magnet_gaps(d1, d2);
        assert!((g1 - (d + th * g.l_magnet())).abs() < 1e-15);
        assert!((g2 - (d - th * g.l_magnet())).abs() < 1e-15);
        let (s1, s2) = g.sensor_gaps(g1, g2);
        assert!((s1 - d1).abs() < 1e-15 && (s2 - d2).abs() < 1e-15);
    }

    #[test]
    fn static_forces_balance_moments_as_in_the_notes() {
        // A load N1 at the end needs F1 = N1 (L+l)/(2l), F2 = N1 (l−L)/(2l) (model notes).
        let g = DemGeometry::TABLE1;
        let (big_l, l) = (g.l_sensor(), g.l_magnet());
        let (f1, f2) = g.static_forces(10.0, 0.0);
        let w = g.m() * G / 2.0;
        assert!((f1 - w - 10.0 * (big_l + l) / (2.0 * l)).abs() < 1e-9);
        assert!((f2 - w - 10.0 * (l - big_l) / (2.0 * l)).abs() < 1e-9);
        let (a1, a2) = g.accelerations(f1, f2, 10.0, 0.0);
        assert!(a1.abs() < 1e-12 && a2.abs() < 1e-12);
    }

    #[test]
    fn eq7_inductance_and_k_from_table1() {
        let k = force_constant(663.0, 0.0015);
        assert!((k - 2.0714e-4).abs() < 1e-7, "K = {k}");
        // Inductance at 5 mm: 2K/δ = 82.9 mH.
        assert!((inductance(k, 0.005) - 0.08286).abs() < 1e-4);
        // current_rate inverts voltage (eq 7 ⇔ eq 8).
        let (i, di, d, dd) = (3.2, 40.0, 0.0047, -0.01);
        let u = voltage(k, 2.0, i, di, d, dd);
        assert!((current_rate(k, 2.0, u, i, d, dd) - di).abs() < 1e-9);
    }

    #[test]
    fn equilibrium_is_an_equilibrium() {
        let p = plant();
        let inp0 = DemInputs { n1: 36.5, n2: 36.5, ..Default::default() };
        let s = p.initial_state(0.005, 0.005, true, &inp0).unwrap();
        let inp = DemInputs { u1: p.r * s.x[I1], u2: p.r * s.x[I2], ..inp0 };
        for v in p.rhs(&s.x, &inp, s.contact) {
            assert!(v.abs() < 1e-9);
        }
        // Each magnet carries half of m g + N1 + N2: i = δ √(F/K) ≈ 3.63 A.
        let f = (14.852 * G + 73.0) / 2.0;
        assert!((s.x[I1] - 0.005 * (f / p.k).sqrt()).abs() < 1e-12);
    }

    #[test]
    fn without_current_the_bracket_lands_on_both_skids() {
        let p = plant();
        let inp = DemInputs { n1: 36.5, n2: 0.0, ..Default::default() };
        let mut s = p.initial_state(0.005, 0.005, false, &inp).unwrap();
        for _ in 0..1000 {
            p.step(&mut s, &inp, 1e-3).unwrap();
        }
        assert_eq!(s.contact, [MagnetContact::Skids; 2], "{:?}", s.x);
        assert!(s.x[D1_DOT].abs() < 1e-12 && s.x[D2_DOT].abs() < 1e-12, "at rest: {:?}", s.x);
        let (g1, g2) = p.geo.magnet_gaps(s.x[D1], s.x[D2]);
        assert!((g1 - 0.01).abs() < 1e-12 && (g2 - 0.01).abs() < 1e-12);
    }

    #[test]
    fn one_strong_magnet_pulls_its_end_onto_the_rail_and_pivots() {
        let p = plant();
        let inp0 = DemInputs { n1: 36.5, n2: 36.5, ..Default::default() };
        let mut s = p.initial_state(0.005, 0.005, true, &inp0).unwrap();
        let inp = DemInputs { u1: 60.0, u2: p.r * s.x[I2], ..inp0 };
        for _ in 0..3000 {
            p.step(&mut s, &inp, 1e-4).unwrap();
            let (g1, g2) = p.geo.magnet_gaps(s.x[D1], s.x[D2]);
            assert!(g1 >= p.gap_min - 1e-12 && g2 >= p.gap_min - 1e-12 && g1 <= p.gap_land + 1e-12 && g2 <= p.gap_land + 1e-12);
        }
        assert_eq!(s.contact[0], MagnetContact::Rail);
        assert!(s.x.iter().all(|v| v.is_finite()));
    }
}
