//! Parameter sets of `MaglevPlant.fmu` as the diagnosis handles them: the named base models,
//! the parameter file (TOML, one `[MaglevPlant]` table of FMU parameter names), conversion to
//! the physics ([`RigParams`], [`GapSensor`], the comparison's [`Model`] with all three
//! sensors) through the plant binding itself, and the start
//! overrides a re-packaged FMU gets.

use super::shoot::Model;
use fmi2_export::{Causality, VarType, Variables};
use fmi2_interface::toml;
use maglev_fmu::models::maglev_plant::{MaglevPlant, Vars};
use maglev_fmu::physics::rig::RigParams;
use maglev_fmu::physics::sensor::GapSensor;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The named base models of the data README.
pub const BASES: [&str; 2] = ["rig-empirical", "rig-fitted"];

/// A parameter set that cannot be used: which parameter, entry or file, and what is wrong.
#[derive(Debug, thiserror::Error)]
pub enum ParamError {
    #[error("--base '{spec}': expected rig-empirical, rig-fitted or a parameter file PARAMS.toml")]
    UnknownBase { spec: String },
    #[error("MaglevPlant has no parameter '{name}'")]
    NoSuchParameter { name: String },
    #[error("{name} = {value} is below its minimum {min}")]
    BelowMinimum { name: &'static str, value: f64, min: f64 },
    #[error("{name} = {value} is above its maximum {max}")]
    AboveMaximum { name: &'static str, value: f64, max: f64 },
    /// Refused by the plant binding (`MaglevPlant::params_from`, `sensor_from`).
    #[error("{0}")]
    Plant(String),
    #[error("{}: cannot read: {error}", path.display())]
    CannotRead { path: PathBuf, error: std::io::Error },
    /// A parameter file's problem, with the file.
    #[error("{}: {error}", path.display())]
    File { path: PathBuf, error: Box<ParamError> },
    #[error("not a valid TOML file: {message}")]
    Toml { message: String },
    #[error("expected a [MaglevPlant] table of parameters")]
    NoTable,
    #[error("unexpected top-level entry '{key}' (expected only [MaglevPlant])")]
    UnexpectedEntry { key: String },
    #[error("[MaglevPlant] {key}: not a parameter of MaglevPlant")]
    NotAParameter { key: String },
    #[error("[MaglevPlant] {key} = {value}: expected a {expected}")]
    WrongType { key: String, value: String, expected: &'static str },
    #[error("[MaglevPlant] {key} = {value}: not finite")]
    NotFinite { key: String, value: String },
    /// The table's values together do not make a plant.
    #[error("[MaglevPlant]: {0}")]
    Table(Box<ParamError>),
}

/// For callers whose errors are still strings (the `maglev` command's glue).
impl From<ParamError> for String {
    fn from(e: ParamError) -> String {
        e.to_string()
    }
}

/// Values of the plant's parameters by FMU name (Integer and Boolean as f64).
#[derive(Debug, Clone, PartialEq)]
pub struct PlantParams {
    pub values: BTreeMap<String, f64>,
}

fn param_infos() -> impl Iterator<Item = (u32, &'static fmi2_export::VarInfo)> {
    <Vars as Variables>::INFO.iter().enumerate().filter(|(_, i)| i.causality == Causality::Parameter).map(|(k, i)| (k as u32, i))
}

impl PlantParams {
    /// The table's start values (the FMU's defaults: the `rig-fitted` rig).
    pub fn defaults() -> PlantParams {
        let v = Vars::default();
        let mut values = BTreeMap::new();
        for (vr, info) in param_infos() {
            let x = match info.ty {
                VarType::Real => v.get_real(vr).expect("real"),
                VarType::Integer => v.get_integer(vr).expect("integer") as f64,
                VarType::Boolean => v.get_boolean(vr).expect("boolean") as i32 as f64,
                VarType::String => continue,
            };
            values.insert(info.name.to_string(), x);
        }
        PlantParams { values }
    }

    /// `rig-empirical` (force law eq 2), `rig-fitted` (eq 21 with the paper's k1, k2), or a
    /// parameter file written by `maglev diagnose`.
    pub fn base(spec: &str) -> Result<PlantParams, ParamError> {
        let mut p = PlantParams::defaults();
        match spec {
            "rig-fitted" => Ok(p),
            "rig-empirical" => {
                p.set("force_model", 0.0)?;
                Ok(p)
            }
            path => {
                let path = Path::new(path);
                if path.extension().and_then(|e| e.to_str()) != Some("toml") && !path.exists() {
                    return Err(ParamError::UnknownBase { spec: spec.to_string() });
                }
                PlantParams::read_toml(path)
            }
        }
    }

    pub fn get(&self, name: &str) -> f64 {
        *self.values.get(name).unwrap_or_else(|| panic!("no MaglevPlant parameter '{name}'"))
    }

    pub fn set(&mut self, name: &str, v: f64) -> Result<(), ParamError> {
        match self.values.get_mut(name) {
            Some(x) => {
                *x = v;
                Ok(())
            }
            None => Err(ParamError::NoSuchParameter { name: name.to_string() }),
        }
    }

    /// The variable struct with these parameters (inputs and outputs at their start values).
    pub fn vars(&self) -> Result<Vars, ParamError> {
        let mut v = Vars::default();
        for (vr, info) in param_infos() {
            let x = self.values[info.name];
            let ok = match info.ty {
                VarType::Real => v.set_real(vr, x),
                VarType::Integer => v.set_integer(vr, x.round() as i32),
                VarType::Boolean => v.set_boolean(vr, x != 0.0),
                VarType::String => true,
            };
            debug_assert!(ok);
            if let (Some(lo), VarType::Real) = (info.min, info.ty) {
                if x < lo {
                    return Err(ParamError::BelowMinimum { name: info.name, value: x, min: lo });
                }
            }
            if let (Some(hi), VarType::Real) = (info.max, info.ty) {
                if x > hi {
                    return Err(ParamError::AboveMaximum { name: info.name, value: x, max: hi });
                }
            }
        }
        Ok(v)
    }

    /// The physics these parameters describe, exactly as the plant FMU builds it.
    pub fn physics(&self) -> Result<(RigParams, GapSensor), ParamError> {
        let v = self.vars()?;
        Ok((MaglevPlant::params_from(&v).map_err(ParamError::Plant)?, MaglevPlant::sensor_from(&v).map_err(ParamError::Plant)?))
    }

    /// The comparison's model: the physics and all three sensors, exactly as the plant FMU
    /// builds them.
    pub fn model(&self) -> Result<Model, ParamError> {
        let v = self.vars()?;
        Ok(Model {
            rig: MaglevPlant::params_from(&v).map_err(ParamError::Plant)?,
            sensor: MaglevPlant::sensor_from(&v).map_err(ParamError::Plant)?,
            hall: MaglevPlant::hall_from(&v).map_err(ParamError::Plant)?,
            accel: MaglevPlant::accelerometer_from(&v).map_err(ParamError::Plant)?,
        })
    }

    /// Parameters that differ from the FMU's defaults, typed for the interface table (the
    /// start overrides of a re-packaged FMU).
    pub fn start_overrides(&self) -> BTreeMap<String, toml::Value> {
        let d = PlantParams::defaults();
        let mut out = BTreeMap::new();
        for (_, info) in param_infos() {
            let (x, x0) = (self.values[info.name], d.values[info.name]);
            if x.to_bits() == x0.to_bits() {
                continue;
            }
            let v = match info.ty {
                VarType::Real => toml::Value::Float(x),
                VarType::Integer => toml::Value::Integer(x.round() as i64),
                VarType::Boolean => toml::Value::Boolean(x != 0.0),
                VarType::String => continue,
            };
            out.insert(info.name.to_string(), v);
        }
        out
    }

    /// The parameter file: every parameter, in table order, under `[MaglevPlant]`.
    pub fn to_toml(&self, comment: &str) -> String {
        let mut s = String::new();
        for line in comment.lines() {
            s.push_str(&format!("# {line}\n"));
        }
        s.push_str("[MaglevPlant]\n");
        for (_, info) in param_infos() {
            let x = self.values[info.name];
            let text = match info.ty {
                VarType::Real => fmi2_interface::format_real(x),
                VarType::Integer => format!("{}", x.round() as i64),
                VarType::Boolean => format!("{}", x != 0.0),
                VarType::String => continue,
            };
            let text = if info.ty == VarType::Real && !text.contains(['.', 'e', 'E']) { format!("{text}.0") } else { text };
            s.push_str(&format!("{} = {text}\n", info.name));
        }
        s
    }

    /// Read a parameter file (missing names keep the FMU's defaults; unknown names are errors).
    pub fn read_toml(path: &Path) -> Result<PlantParams, ParamError> {
        let text = std::fs::read_to_string(path).map_err(|error| ParamError::CannotRead { path: path.to_path_buf(), error })?;
        PlantParams::parse_toml(&text).map_err(|e| ParamError::File { path: path.to_path_buf(), error: Box::new(e) })
    }

    pub fn parse_toml(text: &str) -> Result<PlantParams, ParamError> {
        let doc: toml::Table = text.parse().map_err(|e: toml::de::Error| ParamError::Toml { message: e.message().to_string() })?;
        let table = doc.get("MaglevPlant").and_then(|t| t.as_table()).ok_or(ParamError::NoTable)?;
        if let Some(k) = doc.keys().find(|k| *k != "MaglevPlant") {
            return Err(ParamError::UnexpectedEntry { key: k.clone() });
        }
        let mut p = PlantParams::defaults();
        for (k, v) in table {
            let info =
                param_infos().find(|(_, i)| i.name == k).map(|(_, i)| i).ok_or_else(|| ParamError::NotAParameter { key: k.clone() })?;
            let x = match (info.ty, v) {
                (VarType::Real, toml::Value::Float(f)) => *f,
                (VarType::Real, toml::Value::Integer(i)) => *i as f64,
                (VarType::Integer, toml::Value::Integer(i)) => *i as f64,
                (VarType::Boolean, toml::Value::Boolean(b)) => *b as i32 as f64,
                (t, v) => return Err(ParamError::WrongType { key: k.clone(), value: v.to_string(), expected: t_name(t) }),
            };
            if !x.is_finite() {
                return Err(ParamError::NotFinite { key: k.clone(), value: v.to_string() });
            }
            p.set(k, x)?;
        }
        p.physics().map_err(|e| ParamError::Table(Box::new(e)))?;
        Ok(p)
    }
}

fn t_name(t: VarType) -> &'static str {
    match t {
        VarType::Real => "Real (a number)",
        VarType::Integer => "Integer",
        VarType::Boolean => "Boolean (true/false)",
        VarType::String => "String",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parameter_file_round_trips() {
        let mut p = PlantParams::base("rig-empirical").unwrap();
        p.set("gap_sensor_bias", 2.1e-4).unwrap();
        p.set("k1", 19.9).unwrap();
        let q = PlantParams::parse_toml(&p.to_toml("test")).unwrap();
        assert_eq!(p, q);
        let o = q.start_overrides();
        assert_eq!(o.len(), 3, "{o:?}");
        assert_eq!(o["force_model"], toml::Value::Integer(0));
        assert!(PlantParams::parse_toml("[MaglevPlant]\nnope = 1\n").unwrap_err().to_string().contains("nope"));
    }
}
