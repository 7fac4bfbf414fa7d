//! A reader of ROS 2 `.msg` interface definitions (the `ductile_msgs` package in `msg/` and the
//! standard definitions), for checking message types against their source of truth.

use std::fmt;

/// Primitive field types of the ROS 2 interface definition language.
pub const PRIMITIVES: [&str; 15] = [
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32", "uint32", "int64",
    "uint64", "string", "wstring",
];

/// Array suffix of a field type.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Array {
    None,
    /// `T[]`
    Unbounded,
    /// `T[N]`
    Fixed(usize),
    /// `T[<=N]`
    Bounded(usize),
}

/// A field or constant type: a primitive (`float64`, `string<=N`) or `package/Type` (a bare
/// `Type` names a type of the same package).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FieldType {
    /// `None` for primitives and for types of the defining package written bare.
    pub package: Option<String>,
    pub name: String,
    /// Upper bound of a bounded string (`string<=N`).
    pub string_bound: Option<usize>,
    pub array: Array,
}

impl FieldType {
    pub fn is_primitive(&self) -> bool {
        self.package.is_none() && PRIMITIVES.contains(&self.name.as_str())
    }
}

impl fmt::Display for FieldType {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if let Some(p) = &self.package {
            write!(f, "{p}/")?;
        }
        write!(f, "{}", self.name)?;
        if let Some(b) = self.string_bound {
            write!(f, "<={b}")?;
        }
        match self.array {
            Array::None => Ok(()),
            Array::Unbounded => write!(f, "[]"),
            Array::Fixed(n) => write!(f, "[{n}]"),
            Array::Bounded(n) => write!(f, "[<={n}]"),
        }
    }
}

/// One line of a definition: a field (with optional default) or a constant.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Member {
    Field {
        ty: FieldType,
        name: String,
        default: Option<String>,
    },
    Constant {
        ty: FieldType,
        name: String,
        value: String,
    },
}

/// A parsed `.msg` definition.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MsgDef {
    pub members: Vec<Member>,
}

impl MsgDef {
    /// The fields in order (constants left out).
    pub fn fields(&self) -> impl Iterator<Item = (&FieldType, &str)> {
        self.members.iter().filter_map(|m| match m {
            Member::Field { ty, name, .. } => Some((ty, name.as_str())),
            Member::Constant { .. } => None,
        })
    }
}

#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("line {line}: {message}")]
pub struct MsgDefError {
    pub line: usize,
    pub message: String,
}

fn parse_type(s: &str) -> Result<FieldType, String> {
    let (base, array) = match s.find('[') {
        None => (s, Array::None),
        Some(i) => {
            let inner = s[i + 1..]
                .strip_suffix(']')
                .ok_or_else(|| format!("unclosed array bracket in '{s}'"))?;
            let array = if inner.is_empty() {
                Array::Unbounded
            } else if let Some(n) = inner.strip_prefix("<=") {
                Array::Bounded(n.parse().map_err(|_| format!("bad array bound in '{s}'"))?)
            } else {
                Array::Fixed(inner.parse().map_err(|_| format!("bad array size in '{s}'"))?)
            };
            (&s[..i], array)
        }
    };
    let (base, string_bound) = match base.split_once("<=") {
        Some((b, n)) if b == "string" || b == "wstring" => {
            (b, Some(n.parse().map_err(|_| format!("bad string bound in '{s}'"))?))
        }
        Some(_) => return Err(format!("only strings take a '<=' bound: '{s}'")),
        None => (base, None),
    };
    let (package, name) = match base.split_once('/') {
        Some((p, n)) => (Some(p.to_string()), n.to_string()),
        None => (None, base.to_string()),
    };
    let valid_pkg = package.as_deref().is_none_or(|p| {
        !p.is_empty()
            && p.chars()
                .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_')
    });
    let valid_name = !name.is_empty() && name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_');
    if !valid_pkg || !valid_name {
        return Err(format!("bad type name '{s}'"));
    }
    if package.is_none() && !PRIMITIVES.contains(&name.as_str()) && !name.starts_with(|c: char| c.is_ascii_uppercase())
    {
        return Err(format!("unknown primitive type '{name}'"));
    }
    Ok(FieldType {
        package,
        name,
        string_bound,
        array,
    })
}

fn is_field_name(s: &str) -> bool {
    s.starts_with(|c: char| c.is_ascii_lowercase())
        && s.chars()
            .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_')
        && !s.ends_with('_')
        && !s.contains("__")
}

fn is_constant_name(s: &str) -> bool {
    s.starts_with(|c: char| c.is_ascii_uppercase())
        && s.chars()
            .all(|c| c.is_ascii_uppercase() || c.is_ascii_digit() || c == '_')
}

/// Parses the text of a `.msg` file.
pub fn parse_msg(text: &str) -> Result<MsgDef, MsgDefError> {
    let mut members = Vec::new();
    for (i, raw) in text.lines().enumerate() {
        let err = |message: String| MsgDefError { line: i + 1, message };
        // Comments start at '#' (string constants here contain none).
        let line = raw.split('#').next().unwrap_or("").trim();
        if line.is_empty() {
            continue;
        }
        let (ty, rest) = line
            .split_once(char::is_whitespace)
            .ok_or_else(|| err(format!("expected '<type> <name>', found '{line}'")))?;
        let ty = parse_type(ty).map_err(err)?;
        let rest = rest.trim();
        if let Some((name, value)) = rest.split_once('=') {
            let (name, value) = (name.trim(), value.trim());
            if !is_constant_name(name) {
                return Err(err(format!("constant name '{name}' must be UPPER_CASE")));
            }
            if !ty.is_primitive() || ty.array != Array::None {
                return Err(err(format!("constant '{name}' must have a primitive, non-array type")));
            }
            members.push(Member::Constant {
                ty,
                name: name.into(),
                value: value.into(),
            });
        } else {
            let (name, default) = match rest.split_once(char::is_whitespace) {
                Some((n, d)) => (n, Some(d.trim().to_string())),
                None => (rest, None),
            };
            if !is_field_name(name) {
                return Err(err(format!("field name '{name}' must be lower_snake_case")));
            }
            members.push(Member::Field {
                ty,
                name: name.into(),
                default,
            });
        }
    }
    Ok(MsgDef { members })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_fields_constants_and_arrays() {
        let d = parse_msg("uint8 BOX=1  # a box\nuint8 type\nfloat64[<=3] dimensions\nstd_msgs/Header header\nCollider[] colliders\nstring<=8 tag \"x\"\nint32[4] ids\n").unwrap();
        assert_eq!(d.members.len(), 7);
        let f: Vec<String> = d.fields().map(|(t, n)| format!("{t} {n}")).collect();
        assert_eq!(
            f,
            [
                "uint8 type",
                "float64[<=3] dimensions",
                "std_msgs/Header header",
                "Collider[] colliders",
                "string<=8 tag",
                "int32[4] ids"
            ]
        );
        assert!(matches!(&d.members[0], Member::Constant { value, .. } if value == "1"));
    }

    #[test]
    fn rejects_bad_lines_with_the_line_number() {
        for (text, line) in [
            ("uint8 type\nfloat63 x\n", 2),
            ("uint8 Type\n", 1),
            ("float64[ x\n", 1),
            ("std_msgs/Header h\nuint8 lower=1\n", 2),
            ("justonetoken\n", 1),
        ] {
            assert_eq!(parse_msg(text).unwrap_err().line, line, "{text:?}");
        }
    }
}

mod embedded {
    include!(concat!(env!("OUT_DIR"), "/definitions.rs"));
}

/// Every embedded definition: `("package/Type", text)`, sorted by name (`msg/` and the
/// standard definitions copied into `interfaces/`).
pub fn definitions() -> &'static [(&'static str, &'static str)] {
    embedded::DEFINITIONS
}

/// The `.msg` text of `package/Type` (a `package/msg/Type` name is accepted too).
pub fn definition(name: &str) -> Option<&'static str> {
    let name = name.replacen("/msg/", "/", 1);
    let defs = definitions();
    defs.binary_search_by(|(n, _)| (*n).cmp(name.as_str()))
        .ok()
        .map(|i| defs[i].1)
}

/// The message types `name`'s fields use, as `package/Type`, sorted.
fn dependencies(name: &str, text: &str) -> Result<std::collections::BTreeSet<String>, String> {
    let pkg = name.split('/').next().unwrap_or_default();
    let def = parse_msg(text).map_err(|e| format!("{name}: {e}"))?;
    Ok(def
        .fields()
        .filter(|(ty, _)| !ty.is_primitive())
        .map(|(ty, _)| format!("{}/{}", ty.package.as_deref().unwrap_or(pkg), ty.name))
        .collect())
}

/// The full definition text of `package/Type` as rosbag2 stores it in an MCAP schema
/// (encoding `ros2msg`): the type's own text, then for each dependency not yet written, in
/// depth-first order with each message's dependencies sorted, a line of 80 `=`, a line
/// `MSG: package/Type` and that type's text.
pub fn full_definition(name: &str) -> Result<String, String> {
    fn append(name: &str, seen: &mut std::collections::BTreeSet<String>, out: &mut String) -> Result<(), String> {
        let text = definition(name).ok_or_else(|| format!("no definition of {name} is embedded"))?;
        out.push_str(text);
        for dep in dependencies(name, text)? {
            if seen.insert(dep.clone()) {
                out.push('\n');
                out.push_str(&"=".repeat(80));
                out.push_str("\nMSG: ");
                out.push_str(&dep);
                out.push('\n');
                append(&dep, seen, out)?;
            }
        }
        Ok(())
    }
    let name = name.replacen("/msg/", "/", 1);
    let mut out = String::new();
    append(&name, &mut std::collections::BTreeSet::new(), &mut out)?;
    Ok(out)
}

/// The `type_id` of a field in the ROS 2 type description (`type_description_interfaces/msg/
/// FieldType`): the element type, plus 48 for a fixed array, 96 for a bounded sequence and 144
/// for an unbounded one.
fn field_type_id(ty: &FieldType) -> u32 {
    let element = match (ty.is_primitive(), ty.name.as_str()) {
        (false, _) => 1, // NESTED_TYPE
        (true, "int8") => 2,
        // `char` is `uint8` in the interface definition language, `byte` an octet.
        (true, "uint8" | "char") => 3,
        (true, "int16") => 4,
        (true, "uint16") => 5,
        (true, "int32") => 6,
        (true, "uint32") => 7,
        (true, "int64") => 8,
        (true, "uint64") => 9,
        (true, "float32") => 10,
        (true, "float64") => 11,
        (true, "bool") => 15,
        (true, "byte") => 16,
        (true, "string") if ty.string_bound.is_some() => 21,
        (true, "string") => 17,
        (true, "wstring") if ty.string_bound.is_some() => 22,
        (true, _) => 18, // wstring
    };
    element
        + match ty.array {
            Array::None => 0,
            Array::Fixed(_) => 48,
            Array::Bounded(_) => 96,
            Array::Unbounded => 144,
        }
}

/// The RIHS01 type hash of `package/Type` (or `package/msg/Type`) as rosidl computes it: the
/// SHA-256 of its type description (the type's fields and every type it references, sorted by
/// name, without default values) as canonical JSON, written `RIHS01_<64 hex digits>`. rosbag2
/// stores it per topic (`type_description_hash`); Jazzy's rmw announces it in discovery.
pub fn type_hash(name: &str) -> Result<String, String> {
    use sha2::Digest;
    use std::collections::BTreeMap;
    use std::fmt::Write;
    let quote = |s: &str| serde_json::to_string(s).expect("a string serialises");
    let ros_name = |n: &str| n.replacen('/', "/msg/", 1);
    /// `{"type_name": …, "fields": […]}` of `name` (`package/Type`), and its references in `all`.
    fn describe(
        name: &str,
        all: &mut BTreeMap<String, String>,
        quote: &dyn Fn(&str) -> String,
        ros_name: &dyn Fn(&str) -> String,
    ) -> Result<String, String> {
        let text = definition(name).ok_or_else(|| format!("no definition of {name} is embedded"))?;
        let def = parse_msg(text).map_err(|e| format!("{name}: {e}"))?;
        let pkg = name.split('/').next().unwrap_or_default();
        let mut fields = Vec::new();
        for (ty, field) in def.fields() {
            let nested = if ty.is_primitive() {
                String::new()
            } else {
                let dep = format!("{}/{}", ty.package.as_deref().unwrap_or(pkg), ty.name);
                if !all.contains_key(&dep) {
                    // Mark before recursing: a type that refers to itself ends here.
                    all.insert(dep.clone(), String::new());
                    let d = describe(&dep, all, quote, ros_name)?;
                    all.insert(dep.clone(), d);
                }
                ros_name(&dep)
            };
            let capacity = match ty.array {
                Array::Fixed(n) | Array::Bounded(n) => n,
                Array::None | Array::Unbounded => 0,
            };
            fields.push(format!(
                "{{\"name\": {}, \"type\": {{\"type_id\": {}, \"capacity\": {capacity}, \"string_capacity\": {}, \"nested_type_name\": {}}}}}",
                quote(field),
                field_type_id(ty),
                ty.string_bound.unwrap_or(0),
                quote(&nested)
            ));
        }
        if fields.is_empty() {
            // An empty structure gets the member rosidl gives it.
            fields.push(
                "{\"name\": \"structure_needs_at_least_one_member\", \"type\": {\"type_id\": 3, \"capacity\": 0, \"string_capacity\": 0, \"nested_type_name\": \"\"}}"
                    .into(),
            );
        }
        Ok(format!(
            "{{\"type_name\": {}, \"fields\": [{}]}}",
            quote(&ros_name(name)),
            fields.join(", ")
        ))
    }
    let name = name.replacen("/msg/", "/", 1);
    let mut all = BTreeMap::new();
    all.insert(name.clone(), String::new());
    let own = describe(&name, &mut all, &quote, &ros_name)?;
    all.remove(&name);
    // Sorted by the full name `package/msg/Type`, as `package/Type` sorts the same way.
    let refs: Vec<&str> = all.values().map(String::as_str).collect();
    let json = format!(
        "{{\"type_description\": {own}, \"referenced_type_descriptions\": [{}]}}",
        refs.join(", ")
    );
    let digest = sha2::Sha256::digest(json.as_bytes());
    let mut out = String::from("RIHS01_");
    for b in digest {
        let _ = write!(out, "{b:02x}");
    }
    Ok(out)
}

#[cfg(test)]
mod hash_tests {
    use super::*;

    /// The hash ROS 2 Jazzy's rosidl gives `std_msgs/msg/Header`: an independent computation
    /// (the Cyclone peer test checks every recorded type against rosbags' computation too).
    #[test]
    fn known_jazzy_type_hashes() {
        assert_eq!(
            type_hash("std_msgs/msg/Header").unwrap(),
            "RIHS01_f49fb3ae2cf070f793645ff749683ac6b06203e41c891e17701b1cb597ce6a01"
        );
    }

    #[test]
    fn every_embedded_type_has_a_hash() {
        for (name, _) in definitions() {
            let h = type_hash(name).unwrap();
            assert!(h.len() == 7 + 64 && h.starts_with("RIHS01_"), "{name}: {h}");
        }
        assert!(type_hash("nope/Nothing").is_err());
    }
}
