//! `DemPlant.fmu`: the seed-001 double-electromagnet module ([`crate::physics::dem_module`]) bound to
//! its interface table `modelDescription/DemPlant.toml`.
//!
//! Outputs depend on the state, except the sensor-gap accelerations (on the loads and, with
//! `ideal_current`, on the current inputs) and, with `ideal_current`, currents and forces.

use fmi2_export::{Logger, Model, StepError};
use crate::physics::dem_module::{self, DemGeometry, DemInputs, DemParams, DemState, MagnetContact};
use serde::{Deserialize, Serialize};

// The generated interface: `iface` (GUID, value references `vr`, the variable struct
// `Vars`), the table and its modelDescription.xml.
crate::interface_table!(DemPlant);

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct DemPlant {
    params: Option<DemParams>,
    state: DemState,
}

impl DemPlant {
    pub fn params_from(v: &Vars) -> Result<DemParams, String> {
        let p = DemParams {
            geo: DemGeometry::new(v.m, v.I, v.L, v.l),
            k: dem_module::force_constant(v.N, v.S),
            r: v.R,
            ideal_current: v.ideal_current,
            fix_bracket: v.fix_bracket,
            gap_min: v.gap_min,
            gap_land: v.gap_land,
            h_max: v.h_max,
        };
        p.validate()?;
        Ok(p)
    }

    pub fn inputs(v: &Vars) -> DemInputs {
        DemInputs { u1: v.u1, u2: v.u2, n1: v.N1, n2: v.N2, i1_cmd: v.i1_cmd, i2_cmd: v.i2_cmd }
    }

    fn write_outputs(p: &DemParams, s: &DemState, v: &mut Vars) {
        let o = p.outputs(s, &Self::inputs(v));
        v.d1 = o.d1;
        v.d2 = o.d2;
        v.d1_dot = o.d1_dot;
        v.d2_dot = o.d2_dot;
        v.d1_ddot = o.d1_ddot;
        v.d2_ddot = o.d2_ddot;
        v.i1 = o.i1;
        v.i2 = o.i2;
        v.F1 = o.f1;
        v.F2 = o.f2;
        v.delta1 = o.delta1;
        v.delta2 = o.delta2;
        v.contact1 = s.contact[0] as i32;
        v.contact2 = s.contact[1] as i32;
        v.K = p.k;
    }
}

impl Model for DemPlant {
    type Vars = Vars;
    fn new(_vars: &Vars) -> Self {
        DemPlant { params: None, state: DemState { x: [0.0; 6], contact: [MagnetContact::Free; 2] } }
    }

    fn initialize(&mut self, v: &mut Vars, _log: &Logger) -> Result<(), String> {
        let p = Self::params_from(v).map_err(|e| format!("DemPlant parameters: {e}"))?;
        self.state = p.initial_state(v.d1_0, v.d2_0, v.start_in_equilibrium, &Self::inputs(v)).map_err(|e| format!("DemPlant: {e}"))?;
        self.params = Some(p);
        Self::write_outputs(&p, &self.state, v);
        Ok(())
    }

    fn update_outputs(&mut self, v: &mut Vars) {
        if let Some(p) = &self.params {
            Self::write_outputs(p, &self.state, v);
        }
    }

    fn do_step(&mut self, v: &mut Vars, _t: f64, h: f64, log: &Logger) -> Result<(), StepError> {
        let p = self.params.ok_or_else(|| StepError::Error("not initialized".into()))?;
        let before = self.state.contact;
        let mut s = self.state;
        p.step(&mut s, &Self::inputs(v), h).map_err(StepError::Error)?;
        self.state = s;
        if s.contact != before && log.enabled("logEvents") {
            let (g1, g2) = p.geo.magnet_gaps(s.x[dem_module::D1], s.x[dem_module::D2]);
            log.info("logEvents", &format!("contact changed {before:?} -> {:?} at magnet gaps {g1:.6e} m, {g2:.6e} m", s.contact));
        }
        Self::write_outputs(&p, &self.state, v);
        Ok(())
    }
}
