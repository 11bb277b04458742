//! `MaglevPlant.fmu`: binds the seed-000 rig ([`crate::physics::rig`]) to its interface
//! table `modelDescription/MaglevPlant.toml`.

use fmi2_export::{Logger, Model, StepError};
use crate::physics::force::ForceLaw;
use crate::physics::rig::{self, Contact, RigInputs, RigParams, RigState};
use crate::physics::rig_kernel::RigKernel;
use crate::physics::sensor::{Accelerometer, DelayLine, GapSensor, HallSensor, Sensors};
use crate::physics::track::{Track, TrackMode};
use serde::{Deserialize, Serialize};

// The generated interface: `iface` (GUID, value references `vr`, the variable struct
// `Vars`), the table and its modelDescription.xml.
crate::interface_table!(MaglevPlant);

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct MaglevPlant {
    /// The parameters compiled for the step path (set on initialization).
    kernel: Option<RigKernel>,
    state: RigState,
    /// Gap sensor, Hall sensor, accelerometer.
    sensors: Sensors,
    /// History of the true gap at communication points (only with a sensor delay).
    gap_history: DelayLine,
    /// Current time (the last communication point reached).
    time: f64,
    /// A saturation clamp was reported already.
    saturation_reported: bool,
}

impl MaglevPlant {
    pub fn params_from(v: &Vars) -> Result<RigParams, String> {
        let p = RigParams {
            m1: v.m1,
            n_turns: v.N,
            r_ohm: v.R,
            s_m2: v.S,
            force: ForceLaw::from_code(v.force_model, v.S, v.k_eq16, v.k_eq19, v.k1, v.k2)?,
            track: Track::from_code(v.track_model, v.m2, v.k_t, v.zeta_t, v.phi1)?,
            gap_min: v.gap_min,
            gap_land: v.gap_land,
            fix_magnet: v.fix_magnet,
            h_max: v.h_max,
            l_core: v.l_core,
            b_sat: v.B_sat,
            r_eddy: v.R_eddy,
            m_payload: v.m_payload,
            mode2: TrackMode::from_params(v.f_mode2, v.m_mode2, v.zeta_mode2)?,
            amp_tau: v.amp_tau,
        };
        p.validate()?;
        Ok(p)
    }

    /// The gap sensor of the parameters (effects sensor_bias, sensor_delay, its gain).
    pub fn sensor_from(v: &Vars) -> Result<GapSensor, String> {
        let s = GapSensor { gain: v.gap_sensor_gain, bias: v.gap_sensor_bias, delay: v.gap_sensor_delay };
        s.validate()?;
        Ok(s)
    }

    /// The Hall sensor of the parameters (its gain and offset).
    pub fn hall_from(v: &Vars) -> Result<HallSensor, String> {
        let s = HallSensor { gain: v.hall_gain, offset: v.hall_offset };
        s.validate()?;
        Ok(s)
    }

    /// The accelerometer of the parameters (its gain and bias).
    pub fn accelerometer_from(v: &Vars) -> Result<Accelerometer, String> {
        let s = Accelerometer { gain: v.accel_gain, bias: v.accel_bias };
        s.validate()?;
        Ok(s)
    }

    /// The three sensors of the parameters.
    pub fn sensors_from(v: &Vars) -> Result<Sensors, String> {
        Sensors::new(Self::sensor_from(v)?, Self::hall_from(v)?, Self::accelerometer_from(v)?)
    }

    pub fn inputs(v: &Vars) -> RigInputs {
        RigInputs {
            u: v.u,
            f_track: v.F_track,
            f_magnet: v.F_magnet,
            z_track_in: v.z_track_in,
            v_track_in: v.v_track_in,
            a_track_in: v.a_track_in,
        }
    }

    /// The sensor outputs with a gain, a Hall offset or a gap-sensor delay (out of line: off
    /// the default step path): the readings of the true gap of `gap_sensor_delay` earlier (the
    /// current one before the history reaches back that far), the true flux density and the
    /// true acceleration.
    #[inline(never)]
    fn write_readings(&self, v: &mut Vars, gap: f64, b: f64, a: f64) {
        let delay = self.sensors.gap().delay;
        let delayed = if delay > 0.0 { self.gap_history.value_at(self.time - delay).unwrap_or(gap) } else { gap };
        (v.gap, v.B, v.a_magnet) = self.sensors.readings(delayed, b, a);
    }

    fn write_outputs(&self, k: &RigKernel, v: &mut Vars) {
        let p = &k.p;
        let s = &self.state;
        let inp = Self::inputs(v);
        let x = &s.x;
        let o = k.outputs(x, &inp, s.u_coil, s.contact);
        let gap = p.gap(x);
        v.gap_true = gap;
        v.B_true = x[rig::B];
        v.u_coil = s.u_coil;
        v.i = o.current;
        v.z_track = p.track_displacement(x);
        v.v_track = p.track_velocity(x);
        v.F_em = o.force;
        v.z_magnet = x[rig::Z_M];
        v.v_magnet = if s.contact == Contact::Clamped { 0.0 } else { x[rig::V_M] };
        v.contact = s.contact as i32;
        v.F_load = o.load;
        // The sensors last: with gains or a delay a tail call, nothing kept across it.
        if self.sensors.is_plain() {
            (v.gap, v.B, v.a_magnet) = self.sensors.plain_readings(gap, x[rig::B], o.a_magnet);
        } else {
            self.write_readings(v, gap, x[rig::B], o.a_magnet);
        }
    }
}

impl Model for MaglevPlant {
    type Vars = Vars;
    fn new(_vars: &Vars) -> Self {
        MaglevPlant {
            kernel: None,
            state: RigState { x: [0.0; rig::NX], contact: Contact::Free, u_coil: 0.0 },
            sensors: Sensors::default(),
            gap_history: DelayLine::new(),
            time: 0.0,
            saturation_reported: false,
        }
    }

    fn initialize(&mut self, v: &mut Vars, _log: &Logger) -> Result<(), String> {
        let p = Self::params_from(v).map_err(|e| format!("MaglevPlant parameters: {e}"))?;
        self.sensors = Self::sensors_from(v).map_err(|e| format!("MaglevPlant parameters: {e}"))?;
        self.state = p.initial_state(v.gap0, v.start_in_equilibrium, &Self::inputs(v))?;
        let k = p.compile();
        self.kernel = Some(k);
        self.gap_history.clear();
        self.saturation_reported = false;
        self.write_outputs(&k, v);
        Ok(())
    }

    fn update_outputs(&mut self, v: &mut Vars) {
        if let Some(k) = &self.kernel {
            self.write_outputs(k, v);
        }
    }

    fn do_step(&mut self, v: &mut Vars, t: f64, h: f64, log: &Logger) -> Result<(), StepError> {
        // Borrowed, not copied: the compiled kernel is a few hundred bytes.
        let k = self.kernel.as_ref().ok_or_else(|| StepError::Error("not initialized".into()))?;
        let p = &k.p;
        let before = self.state.contact;
        let inp = Self::inputs(v);
        let mut s = self.state;
        if self.sensors.gap().delay > 0.0 && self.gap_history.is_empty() {
            self.gap_history.push(t, p.gap(&s.x), self.sensors.gap().delay);
        }
        k.step(&mut s, &inp, h).map_err(StepError::Error)?;
        self.state = s;
        self.time = t + h;
        if self.sensors.gap().delay > 0.0 {
            self.gap_history.push(self.time, p.gap(&s.x), self.sensors.gap().delay);
        }
        if s.contact != before && log.enabled("logEvents") {
            log.info("logEvents", &format!("contact changed {before:?} -> {:?} at gap {:.6e} m", s.contact, p.gap(&s.x)));
        }
        if !self.saturation_reported && p.saturation_clamped(&s.x) {
            self.saturation_reported = true;
            log.warning(&format!(
                "t = {:.6} s: |B| = {:.4} T reached the clamp of the saturation law (B_sat = {} T): the current is evaluated at (B/B_sat)^2 = 0.98",
                self.time, s.x[rig::B], p.b_sat
            ));
        }
        self.write_outputs(k, v);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The gap output is the true gap of `gap_sensor_delay` earlier (linear interpolation
    /// between communication points) plus `gap_sensor_bias`.
    #[test]
    fn gap_sensor_reads_the_delayed_biased_gap() {
        let log = Logger::silent();
        let mut v = Vars { gap_sensor_delay: 2.5e-4, gap_sensor_bias: 1e-4, ..Vars::default() };
        let mut m = MaglevPlant::new(&v);
        m.initialize(&mut v, &log).unwrap();
        v.u = 8.0; // more than the equilibrium voltage: the gap closes
        let h = 1e-4;
        let mut hist = vec![(0.0, v.gap_true)];
        for k in 0..200 {
            m.do_step(&mut v, k as f64 * h, h, &log).unwrap();
            let t = (k + 1) as f64 * h;
            hist.push((t, v.gap_true));
            let tr = t - 2.5e-4;
            let expect = if tr <= 0.0 {
                hist[0].1
            } else {
                let j = hist.iter().position(|p| p.0 >= tr - 1e-15).unwrap();
                let (t0, g0) = hist[j - 1];
                let (t1, g1) = hist[j];
                g0 + (g1 - g0) * (tr - t0) / (t1 - t0)
            };
            assert!((v.gap - 1e-4 - expect).abs() < 1e-12, "t = {t}: gap {} expected {}", v.gap, expect + 1e-4);
        }
        assert!(v.gap_true < 0.0049, "the gap should have closed: {}", v.gap_true);
    }
}
