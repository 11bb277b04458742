//! The Lag model: its interface is `Lag.toml` (generated into `LagVars` by build.rs).

use fmi2_export::{Logger, Model, StepError};
use serde::{Deserialize, Serialize};

#[allow(clippy::all, dead_code)]
pub mod iface {
    include!(concat!(env!("OUT_DIR"), "/Lag.rs"));
}
pub use iface::{vr, LagVars};

#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct Lag {
    y: f64,
    steps: i32,
}

/// y(t + h) for y' = (k u − y)/τ with u held: exact.
pub fn lag_step(y: f64, target: f64, tau: f64, h: f64) -> f64 {
    target + (y - target) * (-h / tau).exp()
}

impl Lag {
    fn write(&self, v: &mut LagVars) {
        v.y = self.y;
        v.ku = v.k * v.u;
        v.steps = self.steps;
    }
}

impl Model for Lag {
    type Vars = LagVars;

    fn new(_v: &LagVars) -> Self {
        Lag::default()
    }

    fn initialize(&mut self, v: &mut LagVars, _log: &Logger) -> Result<(), String> {
        *self = Lag { y: v.y0, steps: 0 };
        self.write(v);
        Ok(())
    }

    fn update_outputs(&mut self, v: &mut LagVars) {
        self.write(v);
    }

    fn do_step(&mut self, v: &mut LagVars, _t: f64, h: f64, _log: &Logger) -> Result<(), StepError> {
        if !v.frozen {
            self.y = lag_step(self.y, v.k * v.u, v.tau, h);
        }
        self.steps += 1;
        self.write(v);
        Ok(())
    }
}
