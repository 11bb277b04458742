//! `DemController.fmu`: the seed-001 controllers ([`crate::control::dem_control`]) bound to their
//! interface table `modelDescription/DemController.toml`.
//!
//! The law is evaluated on the inputs at every communication point (the paper's controller is
//! continuous; the communication step is the sample period): outputs have direct feedthrough
//! from the measured gaps, rates, loads and set-points (and the voltages from the measured
//! currents). Integral states (PID, optional outer-loop integral) advance over each step with
//! the inputs the master set for it (zero-order hold). No output depends on a plant output that
//! depends on a controller output, so there is no algebraic loop with `DemPlant`.

use crate::control::dem_control::{current_loop, outer_loop, Decoupling, OuterGains, Pid};
use fmi2_export::{Logger, Model, StepError};
use crate::physics::dem_module::{self, DemGeometry};
use serde::{Deserialize, Serialize};

// The generated interface: `iface` (GUID, value references `vr`, the variable struct
// `Vars`), the table and its modelDescription.xml.
crate::interface_table!(DemController);

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Law {
    Decoupling,
    Pid,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
struct Config {
    law: Law,
    geo: DemGeometry,
    /// Current commands go to an ideal current loop in the plant (no voltages).
    ideal_current: bool,
    dec: Decoupling,
    outer: OuterGains,
    pid: Pid,
    k_c: f64,
    r_ff: f64,
    u_max: f64,
}

/// What the law produces at one instant.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct Command {
    v: [f64; 2],
    /// Force commands before the limit F ≥ 0.
    f_raw: [f64; 2],
    f: [f64; 2],
    i: [f64; 2],
    u: [f64; 2],
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct DemController {
    cfg: Option<Config>,
    /// PID integral states [N].
    f_int: [f64; 2],
    /// Outer-loop integrals ∫(r − d) dt [m s].
    z: [f64; 2],
}

impl DemController {
    fn config(v: &Vars) -> Result<Config, String> {
        let geo = DemGeometry::new(v.m, v.I, v.L, v.l);
        geo.validate()?;
        let k = dem_module::force_constant(v.N, v.S);
        let (law, ideal_current) = match v.mode {
            0 => (Law::Decoupling, false),
            1 => (Law::Pid, false),
            2 => (Law::Decoupling, true),
            3 => (Law::Pid, true),
            m => {
                return Err(format!(
                    "mode = {m}: expected 0 (decoupling), 1 (PID), 2 (decoupling, ideal current loop) or 3 (PID, ideal current loop)"
                ))
            }
        };
        let outer = OuterGains { k11: v.k11, k12: v.k12, r1: v.R1, k_int: v.k_int };
        if law == Law::Decoupling && !outer.stable() {
            return Err(format!(
                "outer-loop gains k11 = {}, k12 = {}, k_int = {} do not give a stable loop (need k11 > 0, k12 > 0, 0 <= k_int < k12 k11)",
                v.k11, v.k12, v.k_int
            ));
        }
        let pid = Pid { m_s: v.m / 2.0, kp: v.kp, ki: v.ki, kd: v.kd, k };
        if law == Law::Pid && !pid.stable() {
            return Err(format!(
                "PID gains kp = {}, ki = {}, kd = {} do not give a stable single-magnet loop s^3 + kd s^2 + kp s + ki (need kp > 0, kd > 0, 0 <= ki < kd kp)",
                v.kp, v.ki, v.kd
            ));
        }
        if !ideal_current && !(v.k_c + v.R > 0.0) {
            return Err(format!("current loop: k_c + R = {} must be > 0 (with k_c = R = 0 the voltage is always zero)", v.k_c + v.R));
        }
        Ok(Config { law, geo, ideal_current, dec: Decoupling::new(&geo, k), outer, pid, k_c: v.k_c, r_ff: v.R, u_max: v.u_max })
    }

    fn command(&self, c: &Config, v: &Vars) -> Command {
        let d = [v.d1, v.d2];
        let dd = [v.d1_dot, v.d2_dot];
        let r = [v.d1_ref, v.d2_ref];
        let mut out = Command::default();
        match c.law {
            Law::Decoupling => {
                for j in 0..2 {
                    out.v[j] = outer_loop(&c.outer, r[j], d[j], dd[j], self.z[j]);
                }
                let (f1, f2) = c.dec.forces(v.N1, v.N2, out.v[0], out.v[1]);
                out.f_raw = [f1, f2];
                out.f = [f1.max(0.0), f2.max(0.0)];
                let (g1, g2) = (c.dec.p * d[0] + c.dec.q * d[1], c.dec.q * d[0] + c.dec.p * d[1]);
                out.i = [dem_module::current_for_force(c.dec.k, out.f[0], g1), dem_module::current_for_force(c.dec.k, out.f[1], g2)];
            }
            Law::Pid => {
                for j in 0..2 {
                    out.f_raw[j] = c.pid.force(d[j], dd[j], r[j], self.f_int[j]);
                    out.f[j] = out.f_raw[j].max(0.0);
                    out.i[j] = c.pid.current(out.f[j], d[j]);
                    out.v[j] = c.pid.acceleration(out.f[j]);
                }
            }
        }
        let i_meas = [v.i1, v.i2];
        for j in 0..2 {
            out.u[j] = if c.ideal_current { 0.0 } else { current_loop(c.k_c, c.r_ff, c.u_max, out.i[j], i_meas[j]) };
        }
        out
    }

    fn write_outputs(&self, c: &Config, v: &mut Vars) {
        let o = self.command(c, v);
        v.u1 = o.u[0];
        v.u2 = o.u[1];
        v.i1_cmd = o.i[0];
        v.i2_cmd = o.i[1];
        v.v1 = o.v[0];
        v.v2 = o.v[1];
        v.F1_cmd = o.f[0];
        v.F2_cmd = o.f[1];
        v.K = c.dec.k;
    }
}

impl Model for DemController {
    type Vars = Vars;
    fn new(_v: &Vars) -> Self {
        DemController { cfg: None, f_int: [0.0; 2], z: [0.0; 2] }
    }

    fn initialize(&mut self, v: &mut Vars, _log: &Logger) -> Result<(), String> {
        let c = Self::config(v).map_err(|e| format!("DemController parameters: {e}"))?;
        self.cfg = Some(c);
        self.z = [0.0; 2];
        // The PID starts from the steady state (as the scenarios do): its integrals hold the
        // forces that carry the loads measured now (moment balance, eq 3 with d'' = 0), so
        // that the force command equals them at the current error and rate.
        let (f1, f2) = c.geo.static_forces(v.N1, v.N2);
        let d = [v.d1, v.d2];
        let dd = [v.d1_dot, v.d2_dot];
        let r = [v.d1_ref, v.d2_ref];
        for (j, f0) in [f1, f2].into_iter().enumerate() {
            self.f_int[j] = f0 - c.pid.force(d[j], dd[j], r[j], 0.0);
        }
        self.write_outputs(&c, v);
        Ok(())
    }

    fn update_outputs(&mut self, v: &mut Vars) {
        if let Some(c) = self.cfg {
            self.write_outputs(&c, v);
        }
    }

    fn do_step(&mut self, v: &mut Vars, _t: f64, h: f64, _log: &Logger) -> Result<(), StepError> {
        let c = self.cfg.ok_or_else(|| StepError::Error("not initialized".into()))?;
        let o = self.command(&c, v);
        let d = [v.d1, v.d2];
        let r = [v.d1_ref, v.d2_ref];
        match c.law {
            Law::Pid => {
                for j in 0..2 {
                    let rate = c.pid.integral_rate(d[j], r[j]);
                    // Anti-windup: no integration further below the limit F >= 0.
                    if !(o.f_raw[j] < 0.0 && rate < 0.0) {
                        self.f_int[j] += rate * h;
                    }
                }
            }
            Law::Decoupling => {
                if c.outer.k_int != 0.0 && o.f_raw.iter().all(|f| *f >= 0.0) {
                    for j in 0..2 {
                        self.z[j] += (r[j] - d[j]) * h;
                    }
                }
            }
        }
        self.write_outputs(&c, v);
        Ok(())
    }
}
