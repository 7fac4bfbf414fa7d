//! What a parameter declaration is — name, default (which gives its type), unit, range,
//! description, whether the running node takes a new value, and what it sets — and the
//! parameter table in Markdown; the declarations themselves are in `params.rs`.
//!
//! From this table come the built-in defaults ([`super::Params::defaults`]), the checks of
//! every value (file, `-p`, remote `set_parameters`), the ROS parameter descriptors, the
//! `ductile parameters` listing and the README's parameter table; `config/default.yaml` is
//! checked against it by a test.

use super::Value;
use super::params::PARAMS;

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

/// A parameter's default value, as a constant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Init {
    Bool(bool),
    Int(i64),
    Double(f64),
    Str(&'static str),
    Ints(&'static [i64]),
    Doubles(&'static [f64]),
    Strs(&'static [&'static str]),
}

impl Init {
    pub fn kind(&self) -> Kind {
        match self {
            Init::Bool(_) => Kind::Bool,
            Init::Int(_) => Kind::Int,
            Init::Double(_) => Kind::Double,
            Init::Str(_) => Kind::String,
            Init::Ints(_) => Kind::IntArray,
            Init::Doubles(_) => Kind::DoubleArray,
            Init::Strs(_) => Kind::StringArray,
        }
    }

    pub fn value(&self) -> Value {
        match *self {
            Init::Bool(b) => Value::Bool(b),
            Init::Int(i) => Value::Int(i),
            Init::Double(d) => Value::Double(d),
            Init::Str(s) => Value::String(s.into()),
            Init::Ints(a) => Value::IntArray(a.to_vec()),
            Init::Doubles(a) => Value::DoubleArray(a.to_vec()),
            Init::Strs(a) => Value::StringArray(a.iter().map(|s| s.to_string()).collect()),
        }
    }
}

/// What a parameter sets.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Target {
    /// The body: its mesh and fixed vertices (read once, at start).
    Body,
    /// The simulation core's parameters ([`ductile_core::SimParams`]).
    Simulation,
    /// The static colliders of the scene.
    Colliders,
    /// The node: frames, publishing, pacing, input limits.
    Node,
    /// The recording.
    Recording,
}

impl Target {
    pub fn name(self) -> &'static str {
        match self {
            Target::Body => "body",
            Target::Simulation => "simulation",
            Target::Colliders => "colliders",
            Target::Node => "node",
            Target::Recording => "recording",
        }
    }
}

/// One declared parameter.
#[derive(Debug, Clone, Copy)]
pub struct ParamSpec {
    pub name: &'static str,
    pub default: Init,
    /// SI unit (`""` for a number without one, or a string, flag or name).
    pub unit: &'static str,
    /// Inclusive range of a number and of every element of a numeric array.
    pub range: Option<(f64, f64)>,
    /// 0 is allowed too, below the range (a switch: `real_time_factor` 0 = as fast as possible).
    pub or_zero: bool,
    /// Required array length (None = any).
    pub len: Option<usize>,
    /// Largest array length (None = any).
    pub max_len: Option<usize>,
    /// Allowed strings (empty = any).
    pub choices: &'static [&'static str],
    /// The running node accepts a new value between steps; the others need a restart.
    pub runtime: bool,
    pub target: Target,
    pub description: &'static str,
}

impl ParamSpec {
    pub fn kind(&self) -> Kind {
        self.default.kind()
    }

    /// The description with the unit, as the ROS descriptor gives it.
    pub fn described(&self) -> String {
        if self.unit.is_empty() {
            self.description.to_string()
        } else {
            format!("{} [{}]", self.description, self.unit)
        }
    }
}

pub(super) const fn p(name: &'static str, default: Init, target: Target, description: &'static str) -> ParamSpec {
    ParamSpec {
        name,
        default,
        unit: "",
        range: None,
        or_zero: false,
        len: None,
        max_len: None,
        choices: &[],
        runtime: false,
        target,
        description,
    }
}

impl ParamSpec {
    pub(super) const fn unit(mut self, unit: &'static str) -> Self {
        self.unit = unit;
        self
    }
    pub(super) const fn range(mut self, lo: f64, hi: f64) -> Self {
        self.range = Some((lo, hi));
        self
    }
    /// Allows 0 besides the range.
    pub(super) const fn or_zero(mut self) -> Self {
        self.or_zero = true;
        self
    }
    pub(super) const fn len(mut self, n: usize) -> Self {
        self.len = Some(n);
        self
    }
    pub(super) const fn len_at_most(mut self, n: usize) -> Self {
        self.max_len = Some(n);
        self
    }
    pub(super) const fn choices(mut self, choices: &'static [&'static str]) -> Self {
        self.choices = choices;
        self
    }
    /// Takes effect between two steps of the running node.
    pub(super) const fn runtime(mut self) -> Self {
        self.runtime = true;
        self
    }
}

use Init::*;

/// Most objects a scene may have.
pub const MAX_OBJECTS: usize = 64;

/// Whether an object of a named scene may set its own value of `name` (`NAME.<name>`).
pub fn per_object(name: &str) -> bool {
    ["mesh.", "material.", "damping.", "plasticity."]
        .iter()
        .any(|p| name.starts_with(p))
        || name == "fracture.enabled"
        || name == "fracture.toughness"
}

/// The parameter table in Markdown, one row per parameter (the README's table).
pub fn markdown_table() -> String {
    let mut out = String::from(
        "| name | type | default | unit | range | at run time | sets | meaning |\n|---|---|---|---|---|---|---|---|\n",
    );
    for s in PARAMS {
        let range = match (s.range, s.choices) {
            (Some((lo, hi)), _) if s.or_zero => format!("0, or {} … {}", number_text(lo), number_text(hi)),
            (Some((lo, hi)), _) => format!("{} … {}", number_text(lo), number_text(hi)),
            (_, c) if !c.is_empty() => c.join(", "),
            _ => String::new(),
        };
        let kind = match s.len {
            Some(n) => format!("{}[{n}]", s.kind().name()),
            None => s.kind().name().to_string(),
        };
        out.push_str(&format!(
            "| `{}` | {kind} | `{}` | {} | {range} | {} | {} | {} |\n",
            s.name,
            default_text(&s.default),
            s.unit,
            if s.runtime { "yes" } else { "restart" },
            s.target.name(),
            s.description.replace('|', "\\|"),
        ));
    }
    out
}

/// A number as a reader writes it: `1e-300`, `0.5`, `1000`, `9e15`.
pub fn number_text(x: f64) -> String {
    if x != 0.0 && (x.abs() >= 1e6 || x.abs() < 1e-3) {
        format!("{x:e}")
    } else {
        format!("{x}")
    }
}

/// The default as it reads in a parameter file.
pub fn default_text(d: &Init) -> String {
    let list = |items: Vec<String>| format!("[{}]", items.join(", "));
    match *d {
        Bool(b) => b.to_string(),
        Int(i) => i.to_string(),
        Double(x) => number_text(x),
        Str(s) => format!("{s:?}"),
        Ints(a) => list(a.iter().map(|i| i.to_string()).collect()),
        Doubles(a) => list(a.iter().map(|&x| number_text(x)).collect()),
        Strs(a) => list(a.iter().map(|s| format!("{s:?}")).collect()),
    }
}
