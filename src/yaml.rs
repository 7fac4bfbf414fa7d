//! YAML documents (parameter files, `name:=value` overrides, rosbag2 `metadata.yaml`) read with
//! bounds: nesting at most [`MAX_DEPTH`] deep, at most [`MAX_NODES`] nodes, duplicate keys and
//! non-finite numbers refused. Parsing takes time linear in the text.

pub use serde_json::Value;

/// Deepest nesting of sequences and mappings a document may have (a parameter file needs 4).
pub const MAX_DEPTH: usize = 32;
/// Most nodes (scalars, sequences, mappings) in one document.
pub const MAX_NODES: usize = 100_000;

/// Parses one YAML document into a value; an empty document is null.
pub fn parse(text: &str) -> Result<Value, String> {
    if text.trim().is_empty() {
        return Ok(Value::Null);
    }
    let mut budget = serde_saphyr::Budget::default();
    budget.max_depth = MAX_DEPTH;
    budget.max_nodes = MAX_NODES;
    budget.flow_nesting_limit = MAX_DEPTH;
    let mut options = serde_saphyr::Options::default();
    options.budget = Some(budget);
    options.non_finite_float_policy = serde_saphyr::options::NonFiniteFloatPolicy::Reject;
    options.with_snippet = false;
    serde_saphyr::from_str_with_options(text, options).map_err(|e| e.to_string())
}

/// A value in YAML-like text for messages (`1.5`, `[1,2]`, `"text"`).
pub fn describe(v: &Value) -> String {
    v.to_string()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scalars_and_nesting() {
        let v = parse("a:\n  b: [1, 2.5e6, true, x]\n").unwrap();
        assert_eq!(v["a"]["b"][0].as_i64(), Some(1));
        assert_eq!(v["a"]["b"][1].as_f64(), Some(2.5e6));
        assert_eq!(v["a"]["b"][2].as_bool(), Some(true));
        assert_eq!(v["a"]["b"][3].as_str(), Some("x"));
        assert!(parse("").unwrap().is_null());
    }

    #[test]
    fn bounds() {
        // Deeper than MAX_DEPTH, whether in flow or block style, is an error, not a stack overflow.
        let deep = "[".repeat(MAX_DEPTH + 1) + &"]".repeat(MAX_DEPTH + 1);
        assert!(parse(&deep).is_err());
        let ok = "[".repeat(MAX_DEPTH - 1) + &"]".repeat(MAX_DEPTH - 1);
        assert!(parse(&ok).is_ok(), "{:?}", parse(&ok));
        assert!(parse(&"[".repeat(100_000)).is_err());
        assert!(parse("a: .nan").is_err());
        assert!(parse("a: 1\na: 2\n").is_err(), "a duplicate key is an error");
    }
}
