//! `GuidewayBeam.fmu`: binds the modal girder ([`crate::physics::beam`]) to its interface
//! table `modelDescription/GuidewayBeam.toml`.
//!
//! A row of `n_spans` identical simply supported spans: the load acts on the span it is on
//! (see [`crate::physics::beam`]); `span` says which.
//!
//! The load `F` over each communication step is held, extrapolated or interpolated as the
//! parameter `F_hold` says ([`LoadHold`]). The load position is `x0 + V (t − t_start)`, `t_start` being the first communication point.
//! `F_ext` (another load at the load point, e.g. a dropped weight) is held over each step.
//! In initialization mode, with `start_in_equilibrium`, the girder is statically deflected
//! under the current inputs `F + F_ext` at `x0`, so a master that exchanges values in initialization
//! mode (plant `F_load` → girder `F`) starts the coupled system in equilibrium.

use fmi2_export::{Logger, Model, StepError};
use crate::physics::beam::{BeamParams, BeamState, LoadHold, StepCache};
use serde::{Deserialize, Serialize};

// The generated interface: `iface` (GUID, value references `vr`, the variable struct
// `Vars`), the table and its modelDescription.xml.
crate::interface_table!(GuidewayBeam);

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct GuidewayBeam {
    params: Option<BeamParams>,
    state: BeamState,
    /// Transition matrices reused while the step length stays the same (rebuilt on demand,
    /// so not part of the FMU state).
    #[serde(skip)]
    cache: StepCache,
    /// The state being stepped (kept so that a step allocates nothing; the committed state
    /// is only replaced when the step succeeds).
    #[serde(skip)]
    scratch: BeamState,
}

impl GuidewayBeam {
    pub fn params_from(v: &Vars) -> Result<BeamParams, String> {
        let p = BeamParams {
            ei: v.EI,
            rho_a: v.rhoA,
            span: v.L,
            n_modes: usize::try_from(v.n_modes).map_err(|_| format!("n_modes = {} must be 1 to 50", v.n_modes))?,
            n_spans: usize::try_from(v.n_spans).map_err(|_| format!("n_spans = {} must be 1 to 100", v.n_spans))?,
            zeta: v.zeta,
            x0: v.x0,
            speed: v.V,
            h_max: v.h_max,
            hold: LoadHold::from_code(v.F_hold)?,
        };
        p.validate()?;
        Ok(p)
    }

    fn write_outputs(p: &BeamParams, s: &BeamState, v: &mut Vars) {
        let o = p.outputs(s);
        v.x_load = o.x_load;
        v.z_load = o.z_load;
        v.v_load = o.v_load;
        v.z_mid = o.z_mid;
        v.v_mid = o.v_mid;
        v.a_load = o.a_load;
        v.span = o.span;
    }
}

impl Model for GuidewayBeam {
    type Vars = Vars;
    fn new(_vars: &Vars) -> Self {
        GuidewayBeam { params: None, state: BeamState::default(), cache: StepCache::default(), scratch: BeamState::default() }
    }

    fn initialize(&mut self, v: &mut Vars, _log: &Logger) -> Result<(), String> {
        let p = Self::params_from(v).map_err(|e| format!("GuidewayBeam parameters: {e}"))?;
        self.state = if v.start_in_equilibrium { p.static_state(v.F, v.F_ext) } else { p.rest(v.F, v.F_ext) };
        self.params = Some(p);
        Self::write_outputs(&p, &self.state, v);
        Ok(())
    }

    fn do_step(&mut self, v: &mut Vars, _t: f64, h: f64, log: &Logger) -> Result<(), StepError> {
        let p = self.params.ok_or_else(|| StepError::Error("not initialized".into()))?;
        let was = p.span_index(p.load_position(self.state.t));
        self.scratch.clone_from(&self.state);
        p.step_cached(&mut self.scratch, v.F, v.F_ext, h, &mut self.cache).map_err(StepError::Error)?;
        std::mem::swap(&mut self.state, &mut self.scratch);
        let x = p.load_position(self.state.t);
        let now = p.span_index(x);
        if now != was && log.enabled("logEvents") {
            let what = match (was, now) {
                (0, _) => format!("load entered span {now}"),
                (_, n) if n as usize > p.n_spans => "load left the last span".to_string(),
                _ => format!("load moved from span {was} to span {now}"),
            };
            log.info("logEvents", &format!("{what} at x = {x:.6} m"));
        }
        Self::write_outputs(&p, &self.state, v);
        Ok(())
    }
}
