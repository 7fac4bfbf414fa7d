//! Scene parameters: the ROS 2 parameter file (`ductile: ros__parameters: …`) shared by the
//! node and the headless commands, `-p name:=value` overrides, and the typed parameter table
//! (names, types, defaults, units, ranges) that both check against.

use crate::msgs::{self, Point, Pose, Quaternion, SolidPrimitive};
use ductile_core::{
    CgParams, Collider, ContactParams, Fracture, Integrator, LoadedMesh, Material, ModelKind, NewtonParams, Plasticity,
    Rayleigh, ShapeKind, SimParams, TetMesh, load_mesh,
};
use nalgebra::Vector3;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The built-in default scene (`config/default.yaml`).
pub const DEFAULT_PARAMS: &str = include_str!("../config/default.yaml");

/// A parameter value (the ROS 2 parameter types used here).
#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    Bool(bool),
    Int(i64),
    Double(f64),
    String(String),
    IntArray(Vec<i64>),
    DoubleArray(Vec<f64>),
    StringArray(Vec<String>),
}

/// The type a parameter must have.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    Bool,
    Int,
    Double,
    String,
    IntArray,
    DoubleArray,
    StringArray,
}

impl Kind {
    pub fn name(self) -> &'static str {
        match self {
            Kind::Bool => "bool",
            Kind::Int => "integer",
            Kind::Double => "double",
            Kind::String => "string",
            Kind::IntArray => "integer array",
            Kind::DoubleArray => "double array",
            Kind::StringArray => "string array",
        }
    }
}

/// One declared parameter.
#[derive(Debug, Clone)]
pub struct ParamSpec {
    pub name: &'static str,
    pub kind: Kind,
    pub description: &'static str,
    /// Inclusive numeric range for numbers and every element of numeric arrays.
    pub range: Option<(f64, f64)>,
    /// Required array length (None = any).
    pub len: Option<usize>,
    /// Allowed strings (empty = any).
    pub choices: &'static [&'static str],
    /// The running node accepts a new value between steps; the others need a restart.
    pub runtime: bool,
}

const fn spec(name: &'static str, kind: Kind, description: &'static str) -> ParamSpec {
    ParamSpec {
        name,
        kind,
        description,
        range: None,
        len: None,
        choices: &[],
        runtime: false,
    }
}

/// Parameters the running node accepts changes of (between steps).
const RUNTIME: &[&str] = &[
    "material.youngs_modulus",
    "material.poisson_ratio",
    "material.density",
    "damping.mass",
    "damping.stiffness",
    "plasticity.yield",
    "plasticity.creep",
    "plasticity.max",
    "fracture.enabled",
    "fracture.toughness",
    "fracture.max_splits_per_step",
    "gravity",
    "solver.cg_tolerance",
    "solver.cg_max_iterations",
    "solver.newton_tolerance",
    "solver.newton_max_iterations",
    "publish_rate",
    "real_time_factor",
    "paused",
    "markers.stress_min",
    "markers.stress_max",
    "input.max_force",
    "contact.stiffness",
    "contact.damping",
    "contact.friction",
];

const BIG: f64 = 1e300;

/// Every parameter the scene understands (built once).
pub fn param_specs() -> &'static [ParamSpec] {
    static SPECS: std::sync::LazyLock<Vec<ParamSpec>> = std::sync::LazyLock::new(build_specs);
    &SPECS
}

fn build_specs() -> Vec<ParamSpec> {
    use Kind::*;
    let r = |mut s: ParamSpec, lo: f64, hi: f64| {
        s.range = Some((lo, hi));
        s
    };
    let l = |mut s: ParamSpec, n: usize| {
        s.len = Some(n);
        s
    };
    let c = |mut s: ParamSpec, choices: &'static [&'static str]| {
        s.choices = choices;
        s
    };
    let mut specs = vec![
        spec("world_frame", String, "frame of every input and output"),
        spec(
            "mesh.file",
            String,
            ".msh (Gmsh ASCII 2.2/4.1) or .node (TetGen) path; empty = generate a box",
        ),
        l(
            r(spec("mesh.box_size", DoubleArray, "generated box size [m]"), 1e-9, BIG),
            3,
        ),
        l(
            r(
                spec(
                    "mesh.box_cells",
                    IntArray,
                    "generated box hex cells per axis (6 tets each)",
                ),
                1.0,
                1000.0,
            ),
            3,
        ),
        l(
            spec("mesh.box_origin", DoubleArray, "min corner of the generated box [m]"),
            3,
        ),
        r(spec("mesh.scale", Double, "scale applied to a loaded mesh"), 1e-12, BIG),
        spec(
            "mesh.fixed_group",
            String,
            "Gmsh physical group whose vertices are fixed (empty = none)",
        ),
        spec(
            "mesh.fixed_box_min",
            DoubleArray,
            "vertices inside [min, max] are fixed [m] (empty = none)",
        ),
        spec("mesh.fixed_box_max", DoubleArray, "max corner of the fixed box [m]"),
        r(
            spec("material.youngs_modulus", Double, "Young's modulus E [Pa]"),
            1e-300,
            BIG,
        ),
        r(
            spec("material.poisson_ratio", Double, "Poisson ratio nu, -1 < nu < 0.5"),
            -0.999_999,
            0.499_999,
        ),
        r(spec("material.density", Double, "density rho [kg/m^3]"), 1e-300, BIG),
        r(
            spec("damping.mass", Double, "Rayleigh mass damping alpha [1/s]"),
            0.0,
            BIG,
        ),
        r(
            spec("damping.stiffness", Double, "Rayleigh stiffness damping beta [s]"),
            0.0,
            BIG,
        ),
        l(spec("gravity", DoubleArray, "gravity [m/s^2]"), 3),
        r(
            spec(
                "plasticity.yield",
                Double,
                "elastic strain norm above which the material flows [-]; 0 = no plasticity",
            ),
            0.0,
            BIG,
        ),
        r(
            spec(
                "plasticity.creep",
                Double,
                "rate at which plastic strain follows the elastic strain [1/s]",
            ),
            0.0,
            BIG,
        ),
        r(
            spec("plasticity.max", Double, "largest plastic strain norm [-]"),
            0.0,
            BIG,
        ),
        spec(
            "fracture.enabled",
            Bool,
            "brittle fracture: tets above the toughness split a vertex",
        ),
        r(
            spec(
                "fracture.toughness",
                Double,
                "largest principal stress a tet bears before it cracks [Pa]",
            ),
            1e-300,
            BIG,
        ),
        r(
            spec("fracture.max_splits_per_step", Int, "most vertex splits per time step"),
            0.0,
            1e6,
        ),
        r(
            spec(
                "fracture.seed",
                Int,
                "seed of the split-vertex choice where no crack tip decides",
            ),
            0.0,
            9.0e15,
        ),
        c(
            spec("solver.model", String, "element model: corotated, linear or stvk"),
            &["corotated", "linear", "stvk"],
        ),
        c(
            spec(
                "solver.integrator",
                String,
                "time integrator: implicit_euler or explicit_euler",
            ),
            &["implicit_euler", "explicit_euler"],
        ),
        r(spec("solver.time_step", Double, "fixed time step h [s]"), 1e-9, 1.0),
        r(
            spec("solver.cg_tolerance", Double, "CG relative residual tolerance"),
            1e-16,
            1.0,
        ),
        r(
            spec("solver.cg_max_iterations", Int, "CG iteration cap per solve"),
            1.0,
            1e7,
        ),
        spec(
            "solver.two_level",
            Bool,
            "add the two-level (aggregate rigid-motion) coarse correction to the implicit step's CG",
        ),
        r(
            spec(
                "solver.newton_tolerance",
                Double,
                "Newton relative residual tolerance (statics)",
            ),
            1e-16,
            1.0,
        ),
        r(
            spec("solver.newton_max_iterations", Int, "Newton iteration cap (statics)"),
            1.0,
            1e4,
        ),
        r(
            spec(
                "publish_rate",
                Double,
                "rate of ~/mesh and ~/stress_markers [Hz of simulation time]",
            ),
            0.01,
            1e4,
        ),
        r(
            spec(
                "real_time_factor",
                Double,
                "simulated seconds per wall-clock second (1 = real time, 0 = as fast as possible)",
            ),
            0.0,
            1e6,
        ),
        spec(
            "publish_clock",
            Bool,
            "publish simulation time on /clock (for use_sim_time nodes)",
        ),
        spec(
            "paused",
            Bool,
            "stop stepping (inputs are still validated; outputs still published)",
        ),
        r(
            spec(
                "markers.stress_min",
                Double,
                "von Mises stress [Pa] at the low end of the marker colormap",
            ),
            0.0,
            BIG,
        ),
        r(
            spec(
                "markers.stress_max",
                Double,
                "von Mises stress [Pa] at the high end of the colormap; <= stress_min = automatic (0 to the current maximum)",
            ),
            0.0,
            BIG,
        ),
        r(
            spec("input.max_force", Double, "largest accepted AppliedForce magnitude [N]"),
            0.0,
            BIG,
        ),
        r(
            spec(
                "contact.stiffness",
                Double,
                "penalty stiffness per contact vertex, normal and tangential (stick) [N/m]",
            ),
            1e-300,
            BIG,
        ),
        r(
            spec(
                "contact.damping",
                Double,
                "contact damping per contact vertex, on the velocity relative to the collider [N s/m]",
            ),
            0.0,
            BIG,
        ),
        r(
            spec(
                "contact.friction",
                Double,
                "Coulomb friction coefficient of colliders that give a negative one [-]",
            ),
            0.0,
            BIG,
        ),
        spec(
            "static_colliders.names",
            StringArray,
            "names of colliders that never move (e.g. a table); one entry per collider",
        ),
        spec(
            "static_colliders.shapes",
            StringArray,
            "per static collider: box, sphere or cylinder",
        ),
        spec(
            "static_colliders.dimensions",
            DoubleArray,
            "per static collider, in order [m]: box x y z (full sizes), sphere radius, cylinder height radius (along its z)",
        ),
        spec(
            "static_colliders.poses",
            DoubleArray,
            "per static collider, 7 values: x y z [m] qx qy qz qw (centre and unit quaternion, world frame)",
        ),
        spec(
            "static_colliders.friction",
            DoubleArray,
            "per static collider: Coulomb friction coefficient (negative = contact.friction); [] = all contact.friction",
        ),
        spec(
            "record",
            String,
            "rosbag2 directory to record to (must not exist); empty = no recording",
        ),
        spec(
            "record_topics",
            StringArray,
            "topics to record (e.g. mesh, ~/applied_force, /diagnostics); empty = every input and output",
        ),
    ];
    for s in &mut specs {
        s.runtime = RUNTIME.contains(&s.name);
    }
    assert!(
        RUNTIME.iter().all(|n| specs.iter().any(|s| s.name == *n)),
        "a run-time parameter is not declared"
    );
    specs
}

#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error("{path}: {message}")]
    Yaml { path: String, message: String },
    #[error("{path}: {message}")]
    Layout { path: String, message: String },
    #[error("unknown parameter '{key}'{}", suggestion.as_ref().map(|s| format!(" (did you mean '{s}'?)")).unwrap_or_default())]
    Unknown { key: String, suggestion: Option<String> },
    #[error("parameter '{key}' must be a {expected}, got {found}")]
    Type {
        key: String,
        expected: &'static str,
        found: String,
    },
    #[error("parameter '{key}' = {value} is out of range [{lo}, {hi}]")]
    Range { key: String, value: f64, lo: f64, hi: f64 },
    #[error("parameter '{key}' must have {expected} elements, got {got}")]
    Length { key: String, expected: usize, got: usize },
    #[error("parameter '{key}' = '{value}' is not one of {choices:?}")]
    Choice {
        key: String,
        value: String,
        choices: &'static [&'static str],
    },
    #[error("parameter '{key}': {message}")]
    Invalid { key: String, message: String },
    #[error("override '{arg}' must have the form name:=value")]
    Override { arg: String },
    #[error("cannot read parameter file {path}: {source}")]
    Io { path: PathBuf, source: std::io::Error },
    #[error("mesh.file: {0}")]
    Mesh(#[from] ductile_core::MeshFileError),
}

/// The declared parameter `key`, or an error naming the closest declared name.
pub fn spec_of(key: &str) -> Result<&'static ParamSpec, ConfigError> {
    let specs = param_specs();
    specs.iter().find(|s| s.name == key).ok_or_else(|| {
        let suggestion = specs
            .iter()
            .map(|s| (edit_distance(key, s.name), s.name))
            .min()
            .filter(|(d, _)| *d <= 4)
            .map(|(_, n)| n.to_string());
        ConfigError::Unknown {
            key: key.into(),
            suggestion,
        }
    })
}

/// Typed parameter values by dotted name.
#[derive(Debug, Clone, PartialEq)]
pub struct Params {
    values: BTreeMap<String, Value>,
}

fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut cur = vec![i + 1];
        for (j, cb) in b.iter().enumerate() {
            cur.push((prev[j] + usize::from(ca != *cb)).min(prev[j + 1] + 1).min(cur[j] + 1));
        }
        prev = cur;
    }
    prev[b.len()]
}

fn describe(v: &serde_yaml::Value) -> String {
    serde_yaml::to_string(v)
        .map(|s| s.trim().to_string())
        .unwrap_or_else(|_| "?".into())
}

/// Converts a YAML value to the declared kind (an integer is accepted for a double).
fn convert(key: &str, spec: &ParamSpec, v: &serde_yaml::Value) -> Result<Value, ConfigError> {
    use serde_yaml::Value as Y;
    let type_err = || ConfigError::Type {
        key: key.into(),
        expected: spec.kind.name(),
        found: describe(v),
    };
    let num = |y: &Y| -> Option<f64> { y.as_f64().or_else(|| y.as_i64().map(|i| i as f64)) };
    let seq = || v.as_sequence().ok_or_else(type_err);
    let value = match spec.kind {
        Kind::Bool => Value::Bool(v.as_bool().ok_or_else(type_err)?),
        Kind::Int => Value::Int(v.as_i64().ok_or_else(type_err)?),
        Kind::Double => Value::Double(num(v).ok_or_else(type_err)?),
        Kind::String => Value::String(v.as_str().ok_or_else(type_err)?.to_string()),
        Kind::IntArray => Value::IntArray(
            seq()?
                .iter()
                .map(|e| e.as_i64().ok_or_else(type_err))
                .collect::<Result<_, _>>()?,
        ),
        Kind::DoubleArray => Value::DoubleArray(
            seq()?
                .iter()
                .map(|e| num(e).ok_or_else(type_err))
                .collect::<Result<_, _>>()?,
        ),
        Kind::StringArray => Value::StringArray(
            seq()?
                .iter()
                .map(|e| e.as_str().map(str::to_string).ok_or_else(type_err))
                .collect::<Result<_, _>>()?,
        ),
    };
    check(key, spec, &value)?;
    Ok(value)
}

/// Range, length and choice checks of a typed value.
pub fn check(key: &str, spec: &ParamSpec, value: &Value) -> Result<(), ConfigError> {
    let in_range = |x: f64| -> Result<(), ConfigError> {
        if !x.is_finite() {
            return Err(ConfigError::Invalid {
                key: key.into(),
                message: format!("{x} is not a finite number"),
            });
        }
        if let Some((lo, hi)) = spec.range
            && (x < lo || x > hi)
        {
            return Err(ConfigError::Range {
                key: key.into(),
                value: x,
                lo,
                hi,
            });
        }
        Ok(())
    };
    let len = |n: usize| -> Result<(), ConfigError> {
        match spec.len {
            Some(e) if e != n => Err(ConfigError::Length {
                key: key.into(),
                expected: e,
                got: n,
            }),
            _ => Ok(()),
        }
    };
    match value {
        Value::Int(i) => in_range(*i as f64),
        Value::Double(d) => in_range(*d),
        Value::IntArray(a) => {
            len(a.len())?;
            a.iter().try_for_each(|&x| in_range(x as f64))
        }
        Value::DoubleArray(a) => {
            len(a.len())?;
            a.iter().try_for_each(|&x| in_range(x))
        }
        Value::StringArray(a) => len(a.len()),
        Value::String(s) if !spec.choices.is_empty() && !spec.choices.contains(&s.as_str()) => {
            Err(ConfigError::Choice {
                key: key.into(),
                value: s.clone(),
                choices: spec.choices,
            })
        }
        _ => Ok(()),
    }
}

fn flatten(prefix: &str, v: &serde_yaml::Value, out: &mut Vec<(String, serde_yaml::Value)>) {
    match v {
        serde_yaml::Value::Mapping(m) => {
            for (k, v) in m {
                let k = match k {
                    serde_yaml::Value::String(s) => s.clone(),
                    other => describe(other),
                };
                let name = if prefix.is_empty() { k } else { format!("{prefix}.{k}") };
                flatten(&name, v, out);
            }
        }
        other => out.push((prefix.to_string(), other.clone())),
    }
}

impl Params {
    /// The built-in defaults (`config/default.yaml`).
    pub fn defaults() -> Self {
        Self::parse_file_text(DEFAULT_PARAMS, "config/default.yaml", "ductile", None)
            .expect("the embedded default.yaml is valid")
    }

    /// Parses a ROS 2 parameter file for node `node` (sections `node`, `/node` and `/**` apply,
    /// in that order of precedence) on top of `base` (or of nothing).
    pub fn parse_file_text(text: &str, path: &str, node: &str, base: Option<&Params>) -> Result<Self, ConfigError> {
        let doc: serde_yaml::Value = serde_yaml::from_str(text).map_err(|e| ConfigError::Yaml {
            path: path.into(),
            message: e.to_string(),
        })?;
        let layout = |m: &str| ConfigError::Layout {
            path: path.into(),
            message: m.into(),
        };
        let top = doc
            .as_mapping()
            .ok_or_else(|| layout("expected a mapping `<node name>: ros__parameters: …`"))?;
        let mut out = base.cloned().unwrap_or(Params {
            values: BTreeMap::new(),
        });
        let node_trim = node.trim_start_matches('/');
        let mut matched = false;
        for section in ["/**".to_string(), format!("/{node_trim}"), node_trim.to_string()] {
            let Some(body) = top.get(serde_yaml::Value::String(section.clone())) else {
                continue;
            };
            matched = true;
            let params = body
                .as_mapping()
                .and_then(|m| m.get(serde_yaml::Value::String("ros__parameters".into())))
                .ok_or_else(|| layout(&format!("section '{section}' has no 'ros__parameters' mapping")))?;
            let mut flat = Vec::new();
            flatten("", params, &mut flat);
            for (k, v) in flat {
                out.set_yaml(&k, &v)?;
            }
        }
        if !matched {
            let names: Vec<String> = top.keys().map(describe).collect();
            return Err(layout(&format!(
                "no section for node '{node_trim}' (found {names:?}; expected '{node_trim}' or '/**')"
            )));
        }
        Ok(out)
    }

    /// Reads a parameter file on top of `self`.
    pub fn with_file(&self, path: &Path, node: &str) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::parse_file_text(&text, &path.display().to_string(), node, Some(self))
    }

    /// Applies one `name:=value` override (value in YAML syntax: `2.0e6`, `[1, 2, 3]`, `true`).
    pub fn apply_override(&mut self, arg: &str) -> Result<(), ConfigError> {
        let (k, v) = arg
            .split_once(":=")
            .ok_or_else(|| ConfigError::Override { arg: arg.into() })?;
        let v: serde_yaml::Value = serde_yaml::from_str(v).map_err(|_| ConfigError::Override { arg: arg.into() })?;
        // An empty value (`name:=`) is YAML null: treat it as an empty string or list.
        let v = if v.is_null() {
            serde_yaml::Value::String(String::new())
        } else {
            v
        };
        self.set_yaml(k.trim(), &v)
    }

    fn set_yaml(&mut self, key: &str, v: &serde_yaml::Value) -> Result<(), ConfigError> {
        let spec = spec_of(key)?;
        // An empty string where an array is expected is an empty array.
        let empty_seq = serde_yaml::Value::Sequence(vec![]);
        let v = if matches!(spec.kind, Kind::IntArray | Kind::DoubleArray | Kind::StringArray) && v.as_str() == Some("")
        {
            &empty_seq
        } else {
            v
        };
        let value = convert(key, spec, v)?;
        self.values.insert(key.to_string(), value);
        Ok(())
    }

    pub fn get(&self, key: &str) -> Option<&Value> {
        self.values.get(key)
    }

    /// Every value, by name.
    pub fn iter(&self) -> impl Iterator<Item = (&str, &Value)> {
        self.values.iter().map(|(k, v)| (k.as_str(), v))
    }

    /// Sets a typed value after the declared type, range, length and choice checks (an
    /// integer is accepted for a double).
    pub fn set_value(&mut self, key: &str, value: Value) -> Result<(), ConfigError> {
        let spec = spec_of(key)?;
        let value = match (spec.kind, value) {
            (Kind::Double, Value::Int(i)) => Value::Double(i as f64),
            (Kind::DoubleArray, Value::IntArray(a)) => Value::DoubleArray(a.into_iter().map(|i| i as f64).collect()),
            (_, v) => v,
        };
        let kind_ok = matches!(
            (spec.kind, &value),
            (Kind::Bool, Value::Bool(_))
                | (Kind::Int, Value::Int(_))
                | (Kind::Double, Value::Double(_))
                | (Kind::String, Value::String(_))
                | (Kind::IntArray, Value::IntArray(_))
                | (Kind::DoubleArray, Value::DoubleArray(_))
                | (Kind::StringArray, Value::StringArray(_))
        );
        if !kind_ok {
            return Err(ConfigError::Type {
                key: key.into(),
                expected: spec.kind.name(),
                found: format!("{value:?}"),
            });
        }
        check(key, spec, &value)?;
        self.values.insert(key.to_string(), value);
        Ok(())
    }

    fn missing(key: &str) -> ConfigError {
        ConfigError::Invalid {
            key: key.into(),
            message: "is required but not set".into(),
        }
    }

    pub fn bool(&self, key: &str) -> Result<bool, ConfigError> {
        match self.get(key) {
            Some(Value::Bool(b)) => Ok(*b),
            _ => Err(Self::missing(key)),
        }
    }
    pub fn f64(&self, key: &str) -> Result<f64, ConfigError> {
        match self.get(key) {
            Some(Value::Double(d)) => Ok(*d),
            _ => Err(Self::missing(key)),
        }
    }
    pub fn i64(&self, key: &str) -> Result<i64, ConfigError> {
        match self.get(key) {
            Some(Value::Int(i)) => Ok(*i),
            _ => Err(Self::missing(key)),
        }
    }
    pub fn string(&self, key: &str) -> Result<&str, ConfigError> {
        match self.get(key) {
            Some(Value::String(s)) => Ok(s),
            _ => Err(Self::missing(key)),
        }
    }
    pub fn string_array(&self, key: &str) -> Result<&[String], ConfigError> {
        match self.get(key) {
            Some(Value::StringArray(s)) => Ok(s),
            _ => Err(Self::missing(key)),
        }
    }
    pub fn f64s(&self, key: &str) -> Result<&[f64], ConfigError> {
        match self.get(key) {
            Some(Value::DoubleArray(a)) => Ok(a),
            _ => Err(Self::missing(key)),
        }
    }
    pub fn i64s(&self, key: &str) -> Result<&[i64], ConfigError> {
        match self.get(key) {
            Some(Value::IntArray(a)) => Ok(a),
            _ => Err(Self::missing(key)),
        }
    }
    fn vec3(&self, key: &str) -> Result<Vector3<f64>, ConfigError> {
        let a = self.f64s(key)?;
        if a.len() != 3 {
            return Err(ConfigError::Length {
                key: key.into(),
                expected: 3,
                got: a.len(),
            });
        }
        Ok(Vector3::new(a[0], a[1], a[2]))
    }
}

/// Where the mesh comes from and which vertices are fixed.
#[derive(Debug, Clone, PartialEq)]
pub struct MeshSpec {
    /// Mesh file ("" → generated box).
    pub file: String,
    pub box_size: Vector3<f64>,
    pub box_cells: [usize; 3],
    pub box_origin: Vector3<f64>,
    pub scale: f64,
    pub fixed_group: String,
    /// Fixed box `(min, max)`, if set.
    pub fixed_box: Option<(Vector3<f64>, Vector3<f64>)>,
}

/// A complete scene: world frame, mesh and simulation parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct Scene {
    pub world_frame: String,
    pub mesh: MeshSpec,
    pub sim: SimParams,
    /// Validated colliders that never move.
    pub static_colliders: Vec<Collider>,
}

/// Reads `static_colliders.*` (parallel lists) into checked colliders.
pub fn static_colliders(p: &Params) -> Result<Vec<Collider>, ConfigError> {
    let names = p.string_array("static_colliders.names")?;
    let shapes = p.string_array("static_colliders.shapes")?;
    let dims = p.f64s("static_colliders.dimensions")?;
    let poses = p.f64s("static_colliders.poses")?;
    let friction = p.f64s("static_colliders.friction")?;
    let invalid = |key: &str, message: String| ConfigError::Invalid {
        key: key.into(),
        message,
    };
    let n = names.len();
    if shapes.len() != n {
        return Err(invalid(
            "static_colliders.shapes",
            format!("{} shapes for {n} names", shapes.len()),
        ));
    }
    if poses.len() != 7 * n {
        return Err(invalid(
            "static_colliders.poses",
            format!("{} values for {n} colliders; 7 each (x y z qx qy qz qw)", poses.len()),
        ));
    }
    if !(friction.is_empty() || friction.len() == n) {
        return Err(invalid(
            "static_colliders.friction",
            format!("{} values for {n} colliders; one each, or none", friction.len()),
        ));
    }
    let mut colliders = Vec::with_capacity(n);
    let mut at = 0;
    for (i, (name, shape)) in names.iter().zip(shapes).enumerate() {
        let Some(kind) = ShapeKind::parse(shape) else {
            return Err(invalid(
                "static_colliders.shapes",
                format!("[{i}] '{shape}' is not box, sphere or cylinder"),
            ));
        };
        let (r#type, count) = (crate::colliders::primitive_type(kind), kind.dimensions());
        let Some(d) = dims.get(at..at + count) else {
            return Err(invalid(
                "static_colliders.dimensions",
                format!(
                    "{} values are too few: collider {i} ('{name}', {shape}) needs {count} from index {at}",
                    dims.len()
                ),
            ));
        };
        at += count;
        let q = &poses[7 * i..7 * i + 7];
        colliders.push(msgs::Collider {
            name: name.clone(),
            shape: SolidPrimitive {
                r#type,
                dimensions: d.to_vec(),
                ..Default::default()
            },
            pose: Pose {
                position: Point {
                    x: q[0],
                    y: q[1],
                    z: q[2],
                },
                orientation: Quaternion {
                    x: q[3],
                    y: q[4],
                    z: q[5],
                    w: q[6],
                },
            },
            friction: friction.get(i).copied().unwrap_or(-1.0),
        });
    }
    if at != dims.len() {
        return Err(invalid(
            "static_colliders.dimensions",
            format!("{} values, but the shapes use {at}", dims.len()),
        ));
    }
    let in_field = |field: String, reason: String| invalid(&format!("static_colliders ({field})"), reason);
    let colliders = crate::colliders::from_msgs(&colliders).map_err(|e| in_field(e.field, e.reason))?;
    Collider::validate(&colliders).map_err(|e| in_field(e.field, e.reason))?;
    Ok(colliders)
}

/// Reads the simulation parameters (material, model, integrator, solver, damping, gravity).
pub fn sim_params(p: &Params) -> Result<SimParams, ConfigError> {
    let invalid = |key: &str, message: String| ConfigError::Invalid {
        key: key.into(),
        message,
    };
    let model =
        ModelKind::parse(p.string("solver.model")?).ok_or_else(|| invalid("solver.model", "unknown model".into()))?;
    let integrator = Integrator::parse(p.string("solver.integrator")?)
        .ok_or_else(|| invalid("solver.integrator", "unknown integrator".into()))?;
    let sim = SimParams {
        fracture: Fracture {
            enabled: p.bool("fracture.enabled")?,
            toughness: p.f64("fracture.toughness")?,
            max_splits_per_step: p.i64("fracture.max_splits_per_step")? as usize,
            seed: p.i64("fracture.seed")? as u64,
        },
        plasticity: Plasticity {
            yield_strain: p.f64("plasticity.yield")?,
            creep: p.f64("plasticity.creep")?,
            max: p.f64("plasticity.max")?,
        },
        material: Material {
            youngs_modulus: p.f64("material.youngs_modulus")?,
            poisson_ratio: p.f64("material.poisson_ratio")?,
            density: p.f64("material.density")?,
        },
        model,
        integrator,
        time_step: p.f64("solver.time_step")?,
        gravity: p.vec3("gravity")?,
        damping: Rayleigh {
            mass: p.f64("damping.mass")?,
            stiffness: p.f64("damping.stiffness")?,
        },
        cg: CgParams {
            tolerance: p.f64("solver.cg_tolerance")?,
            max_iterations: p.i64("solver.cg_max_iterations")? as usize,
            two_level: p.bool("solver.two_level")?,
            ..CgParams::default()
        },
        newton: NewtonParams {
            tolerance: p.f64("solver.newton_tolerance")?,
            max_iterations: p.i64("solver.newton_max_iterations")? as usize,
        },
        contact: ContactParams {
            stiffness: p.f64("contact.stiffness")?,
            damping: p.f64("contact.damping")?,
            friction: p.f64("contact.friction")?,
        },
    };
    sim.validate()
        .map_err(|e| invalid(e.parameter().unwrap_or("solver"), e.to_string()))?;
    Ok(sim)
}

impl Scene {
    pub fn from_params(p: &Params) -> Result<Self, ConfigError> {
        let cells = p.i64s("mesh.box_cells")?;
        let (min, max) = (p.f64s("mesh.fixed_box_min")?, p.f64s("mesh.fixed_box_max")?);
        let fixed_box = match (min.len(), max.len()) {
            (0, 0) => None,
            (3, 3) => {
                let (lo, hi) = (
                    Vector3::new(min[0], min[1], min[2]),
                    Vector3::new(max[0], max[1], max[2]),
                );
                if (0..3).any(|a| lo[a] > hi[a]) {
                    return Err(ConfigError::Invalid {
                        key: "mesh.fixed_box_min".into(),
                        message: format!("{min:?} must not exceed mesh.fixed_box_max {max:?}"),
                    });
                }
                Some((lo, hi))
            }
            (a, b) => {
                let key = if a != 0 && a != 3 {
                    "mesh.fixed_box_min"
                } else {
                    "mesh.fixed_box_max"
                };
                return Err(ConfigError::Invalid {
                    key: key.into(),
                    message: format!("both corners need 3 values, or both none (got {a} and {b})"),
                });
            }
        };
        Ok(Scene {
            world_frame: p.string("world_frame")?.to_string(),
            mesh: MeshSpec {
                file: p.string("mesh.file")?.to_string(),
                box_size: p.vec3("mesh.box_size")?,
                box_cells: [cells[0] as usize, cells[1] as usize, cells[2] as usize],
                box_origin: p.vec3("mesh.box_origin")?,
                scale: p.f64("mesh.scale")?,
                fixed_group: p.string("mesh.fixed_group")?.to_string(),
                fixed_box,
            },
            sim: sim_params(p)?,
            static_colliders: static_colliders(p)?,
        })
    }

    /// Loads or generates the mesh and collects the fixed vertices (group ∪ box, ascending).
    /// A relative `mesh.file` is looked up in the working directory, then beside `params_dir`.
    pub fn build_mesh(&self, params_dir: Option<&Path>) -> Result<(TetMesh, Vec<usize>), ConfigError> {
        let m = &self.mesh;
        let loaded = if m.file.is_empty() {
            let mesh =
                TetMesh::generate_box(m.box_origin, m.box_size, m.box_cells).map_err(|e| ConfigError::Invalid {
                    key: "mesh.box_size".into(),
                    message: e.to_string(),
                })?;
            LoadedMesh {
                mesh,
                groups: BTreeMap::new(),
            }
        } else {
            let mut path = PathBuf::from(&m.file);
            if path.is_relative()
                && !path.exists()
                && let Some(dir) = params_dir
                && dir.join(&path).exists()
            {
                path = dir.join(&path);
            }
            let mut l = load_mesh(&path)?;
            if m.scale != 1.0 {
                l.mesh = l.mesh.scaled(m.scale).map_err(|e| ConfigError::Invalid {
                    key: "mesh.scale".into(),
                    message: e.to_string(),
                })?;
            }
            l
        };
        let mut fixed = Vec::new();
        if !m.fixed_group.is_empty() {
            let g = loaded.groups.get(&m.fixed_group).ok_or_else(|| ConfigError::Invalid {
                key: "mesh.fixed_group".into(),
                message: format!(
                    "no physical group '{}' in the mesh (groups: {:?})",
                    m.fixed_group,
                    loaded.groups.keys().collect::<Vec<_>>()
                ),
            })?;
            fixed.extend_from_slice(g);
        }
        if let Some((lo, hi)) = &m.fixed_box {
            fixed.extend(loaded.mesh.vertices_in_box(lo, hi));
        }
        fixed.sort_unstable();
        fixed.dedup();
        if fixed.len() == loaded.mesh.num_vertices() {
            return Err(ConfigError::Invalid {
                key: "mesh.fixed_box_min".into(),
                message: "every vertex is fixed; nothing would move".into(),
            });
        }
        Ok((loaded.mesh, fixed))
    }
}

/// Defaults, then an optional parameter file, then `-p` overrides.
pub fn load_params(file: Option<&Path>, overrides: &[String], node: &str) -> Result<Params, ConfigError> {
    let mut p = Params::defaults();
    if let Some(f) = file {
        p = p.with_file(f, node)?;
    }
    for o in overrides {
        p.apply_override(o)?;
    }
    Ok(p)
}
