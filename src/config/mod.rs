//! Scene parameters: the ROS 2 parameter file (`ductile: ros__parameters: …`) shared by the
//! node and the headless commands, and `-p name:=value` overrides, checked against the one
//! table of declared parameters ([`PARAMS`]); and the [`Scene`] they describe.

mod params;
mod scene;
mod surface;
mod table;

pub use params::PARAMS;
pub use scene::{BuiltMesh, BuiltScene, MeshSpec, ObjectSpec, Scene, object_params, sim_params, static_colliders};
pub use surface::{AUTO_CELLS_ACROSS, EmbeddedSurface, MAX_CONTACT_SAMPLES, MAX_MARKER_TRIANGLES, MAX_PLACED};
pub use table::{Init, Kind, MAX_OBJECTS, ParamSpec, Target, default_text, markdown_table, number_text, per_object};

use nalgebra::Vector3;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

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

#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error("{path}: {message}")]
    Yaml { path: String, message: String },
    #[error("{path}: {message}")]
    Layout { path: String, message: String },
    #[error("unknown parameter '{key}'{}", suggestion.as_ref().map(|s| format!(" (did you mean '{s}'?)")).unwrap_or_default())]
    Unknown { key: String, suggestion: Option<String> },
    #[error("parameter '{key}' must be of type {expected}, got {found}")]
    Type {
        key: String,
        expected: &'static str,
        found: String,
    },
    #[error("parameter '{key}' = {} is out of range [{}, {}]{}", number_text(*value), number_text(*lo), number_text(*hi), if *or_zero { " (or 0)" } else { "" })]
    Range {
        key: String,
        value: f64,
        lo: f64,
        hi: f64,
        or_zero: bool,
    },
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
    #[error("parameter '{key}' was removed: {why}; delete it")]
    Removed { key: String, why: &'static str },
    #[error("override '{arg}' must have the form name:=value")]
    Override { arg: String },
    #[error("parameter '{key}' = '{value}': {why}")]
    OverrideValue { key: String, value: String, why: String },
    #[error("cannot read parameter file {path}: {source}")]
    Io { path: PathBuf, source: std::io::Error },
    #[error("mesh.file: {0}")]
    Mesh(#[from] ductile_core::MeshFileError),
    #[error("object '{name}': {source}")]
    Object { name: String, source: Box<ConfigError> },
}

/// Parameters of earlier versions, and why they went.
const REMOVED: &[(&str, &str)] = &[(
    "fracture.seed",
    "the crack criterion (stress averaged around each vertex) makes no random choice",
)];

/// Whether `name` is the first part of a declared parameter's name (a section such as `mesh`,
/// or a top-level parameter): it cannot name an object.
pub fn is_section(name: &str) -> bool {
    PARAMS
        .iter()
        .any(|s| s.name == name || s.name.strip_prefix(name).is_some_and(|r| r.starts_with('.')))
}

/// `NAME.rest` of an object's key, when `NAME` is not a section and `rest` is a parameter an
/// object may set (see [`per_object`]).
pub fn object_key(key: &str) -> Option<(&str, &str)> {
    let (name, rest) = key.split_once('.')?;
    (!is_section(name) && per_object(rest)).then_some((name, rest))
}

/// The declared parameter `key` (an object's `NAME.<parameter>` has the parameter's
/// declaration), or an error naming the closest declared name.
pub fn spec_of(key: &str) -> Result<&'static ParamSpec, ConfigError> {
    if let Some(&(_, why)) = REMOVED.iter().find(|(k, _)| *k == key) {
        return Err(ConfigError::Removed { key: key.into(), why });
    }
    if let Some((_, rest)) = object_key(key) {
        return spec_of(rest);
    }
    if let Some((name, rest)) = key.split_once('.')
        && !is_section(name)
        && PARAMS.iter().any(|s| s.name == rest)
    {
        return Err(ConfigError::Invalid {
            key: key.into(),
            message: format!(
                "'{rest}' is one for the whole scene, not per object (objects set only mesh.*, material.*, damping.*, plasticity.*, fracture.enabled and fracture.toughness); set '{rest}'"
            ),
        });
    }
    let specs = PARAMS;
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

use crate::yaml::{self, Value as Yaml, describe};

/// Converts a YAML value to the declared kind (an integer is accepted for a double).
fn convert(key: &str, spec: &ParamSpec, v: &Yaml) -> Result<Value, ConfigError> {
    let type_err = || ConfigError::Type {
        key: key.into(),
        expected: spec.kind().name(),
        found: describe(v),
    };
    let num = |y: &Yaml| -> Option<f64> { y.as_f64().or_else(|| y.as_i64().map(|i| i as f64)) };
    let seq = || v.as_array().ok_or_else(type_err);
    let value = match spec.kind() {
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
            && !(spec.or_zero && x == 0.0)
        {
            return Err(ConfigError::Range {
                key: key.into(),
                value: x,
                lo,
                hi,
                or_zero: spec.or_zero,
            });
        }
        Ok(())
    };
    let len = |n: usize| -> Result<(), ConfigError> {
        match (spec.len, spec.max_len) {
            (Some(e), _) if e != n => Err(ConfigError::Length {
                key: key.into(),
                expected: e,
                got: n,
            }),
            (_, Some(most)) if n > most => Err(ConfigError::Invalid {
                key: key.into(),
                message: format!("{n} elements, more than {most}"),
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

/// What is wrong with the value text of an override, in words (YAML's message otherwise).
fn value_error(text: &str, yaml_error: &str) -> String {
    let t = text.trim().trim_start_matches(['+', '-']).to_ascii_lowercase();
    if matches!(t.as_str(), ".nan" | ".inf" | "nan" | "inf" | "infinity") {
        "not a finite number (parameters are finite)".into()
    } else {
        format!("not a value in YAML syntax (write 2.0e6, [1, 2, 3], true or text): {yaml_error}")
    }
}

fn flatten(prefix: &str, v: &Yaml, out: &mut Vec<(String, Yaml)>) {
    match v {
        Yaml::Object(m) => {
            for (k, v) in m {
                let name = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{k}")
                };
                flatten(&name, v, out);
            }
        }
        other => out.push((prefix.to_string(), other.clone())),
    }
}

impl Params {
    /// The declared defaults of every parameter (what `config/default.yaml` lists).
    pub fn defaults() -> Self {
        Params {
            values: PARAMS.iter().map(|s| (s.name.to_string(), s.default.value())).collect(),
        }
    }

    /// Parses a ROS 2 parameter file for the node whose fully qualified name is `node`
    /// (`/lab/soft`; a bare `soft` is `/soft`) on top of `base` (or of nothing). Every section
    /// whose key matches the name applies, as rcl matches them: the name itself (with or
    /// without its leading `/`), `*` for one name token, `**` for any number (`/**`,
    /// `/**/soft`, `/lab/*`). Where several set the same parameter, the most specific section
    /// wins (see [`section_rank`]). A file with no section for the node sets nothing, as rcl
    /// reads it (a launch file's parameter file may be for other nodes): it is logged.
    pub fn parse_file_text(text: &str, path: &str, node: &str, base: Option<&Params>) -> Result<Self, ConfigError> {
        let doc = yaml::parse(text).map_err(|message| ConfigError::Yaml {
            path: path.into(),
            message,
        })?;
        let layout = |m: &str| ConfigError::Layout {
            path: path.into(),
            message: m.into(),
        };
        let top = doc
            .as_object()
            .ok_or_else(|| layout("expected a mapping `<node name>: ros__parameters: …`"))?;
        let mut out = base.cloned().unwrap_or(Params {
            values: BTreeMap::new(),
        });
        let fqn = format!("/{}", node.trim_start_matches('/'));
        let mut sections = Vec::new();
        for (key, body) in top {
            let pattern = format!("/{}", key.trim_start_matches('/'));
            if !node_pattern_matches(&pattern, &fqn).map_err(|m| layout(&format!("section '{key}': {m}")))? {
                continue;
            }
            let params = body
                .as_object()
                .and_then(|m| m.get("ros__parameters"))
                .ok_or_else(|| layout(&format!("section '{key}' has no 'ros__parameters' mapping")))?;
            sections.push((section_rank(&pattern), key, params));
        }
        if sections.is_empty() {
            let names: Vec<&String> = top.keys().collect();
            tracing::warn!(
                "{path}: no section for node '{fqn}' (found {names:?}; a section applies when named '{fqn}', '{}', '/**' or a pattern such as '/**/{}'); nothing set from it",
                fqn.rsplit('/').next().unwrap_or_default(),
                fqn.rsplit('/').next().unwrap_or_default()
            );
        }
        sections.sort_by_key(|(rank, _, _)| *rank);
        for (_, _, params) in sections {
            let mut flat = Vec::new();
            flatten("", params, &mut flat);
            for (k, v) in flat {
                out.set_yaml(&k, &v)?;
            }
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
        let v = yaml::parse(v).map_err(|e| ConfigError::OverrideValue {
            key: k.trim().into(),
            value: v.into(),
            why: value_error(v, &e),
        })?;
        // An empty value (`name:=`) is YAML null: treat it as an empty string or list.
        let v = if v.is_null() { Yaml::String(String::new()) } else { v };
        self.set_yaml(k.trim(), &v)
    }

    fn set_yaml(&mut self, key: &str, v: &Yaml) -> Result<(), ConfigError> {
        let spec = spec_of(key)?;
        // An empty string where an array is expected is an empty array.
        let empty_seq = Yaml::Array(vec![]);
        let v = if matches!(spec.kind(), Kind::IntArray | Kind::DoubleArray | Kind::StringArray)
            && v.as_str() == Some("")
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

    /// The parameters as object `name` reads them: its own `name.<key>` values in place of the
    /// top-level ones.
    pub fn for_object(&self, name: &str) -> Params {
        let mut out = self.clone();
        for (key, v) in &self.values {
            if let Some((n, rest)) = object_key(key)
                && n == name
            {
                out.values.insert(rest.to_string(), v.clone());
            }
        }
        out
    }

    /// Every value, by name.
    pub fn iter(&self) -> impl Iterator<Item = (&str, &Value)> {
        self.values.iter().map(|(k, v)| (k.as_str(), v))
    }

    /// Sets a typed value after the declared type, range, length and choice checks (an
    /// integer is accepted for a double).
    pub fn set_value(&mut self, key: &str, value: Value) -> Result<(), ConfigError> {
        let spec = spec_of(key)?;
        let value = match (spec.kind(), value) {
            (Kind::Double, Value::Int(i)) => Value::Double(i as f64),
            (Kind::DoubleArray, Value::IntArray(a)) => Value::DoubleArray(a.into_iter().map(|i| i as f64).collect()),
            (_, v) => v,
        };
        let kind_ok = matches!(
            (spec.kind(), &value),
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
                expected: spec.kind().name(),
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
    pub(crate) fn vec3(&self, key: &str) -> Result<Vector3<f64>, ConfigError> {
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

/// Whether the node-name pattern `pattern` of a parameter file (`/`-separated tokens, `*` =
/// one token, `**` = any number of tokens) matches the fully qualified node name `fqn`, as
/// rcl's parameter parser matches them. A token with `*` beside other characters is refused.
pub fn node_pattern_matches(pattern: &str, fqn: &str) -> Result<bool, String> {
    let pat: Vec<&str> = pattern.split('/').filter(|t| !t.is_empty()).collect();
    let name: Vec<&str> = fqn.split('/').filter(|t| !t.is_empty()).collect();
    if let Some(t) = pat.iter().find(|t| t.contains('*') && **t != "*" && **t != "**") {
        return Err(format!(
            "'{t}': a wildcard is a whole name token, '*' (one token) or '**' (any number)"
        ));
    }
    if pat.len() > 64 {
        return Err(format!("{} name tokens; at most 64", pat.len()));
    }
    // matches[i][j]: pat[i..] matches name[j..] (tables of at most 65 × 65).
    let (np, nn) = (pat.len(), name.len());
    let mut m = vec![vec![false; nn + 1]; np + 1];
    m[np][nn] = true;
    for i in (0..np).rev() {
        for j in (0..=nn).rev() {
            m[i][j] = match pat[i] {
                "**" => m[i + 1][j] || (j < nn && m[i][j + 1]),
                "*" => j < nn && m[i + 1][j + 1],
                lit => j < nn && lit == name[j] && m[i + 1][j + 1],
            };
        }
    }
    Ok(m[0][0])
}

/// The order in which the matching sections of one file apply (later ones win): `/**` first,
/// then other patterns with wildcards by their number of literal tokens, then the node's own
/// name. (rcl applies them in file order; the two agree for a file that lists the general
/// sections first, as launch files and the examples here do.)
pub fn section_rank(pattern: &str) -> (u8, usize) {
    let tokens: Vec<&str> = pattern.split('/').filter(|t| !t.is_empty()).collect();
    let literal = tokens.iter().filter(|t| !t.contains('*')).count();
    match () {
        _ if tokens == ["**"] => (0, 0),
        _ if literal < tokens.len() => (1, literal),
        _ => (2, literal),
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
