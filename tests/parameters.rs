//! Each parameter is declared once (`ductile::config::PARAMS`): the built-in defaults, the
//! shipped `config/default.yaml`, the core's own defaults and the README's parameter table
//! all agree with that declaration.

use ductile::config::{PARAMS, Params, Value, markdown_table, sim_params};
use ductile_core::SimParams;

/// `config/default.yaml` sets every declared parameter, to its declared default, and nothing else.
#[test]
fn default_yaml_sets_every_parameter_to_its_declared_default() {
    let text = std::fs::read_to_string("config/default.yaml").unwrap();
    let file = Params::parse_file_text(&text, "config/default.yaml", "ductile", None).unwrap();
    let declared = Params::defaults();
    for s in PARAMS {
        assert_eq!(
            file.get(s.name),
            declared.get(s.name),
            "config/default.yaml and the declaration of '{}' differ",
            s.name
        );
    }
    assert_eq!(
        file.iter().count(),
        PARAMS.len(),
        "config/default.yaml sets undeclared names"
    );
    // In the declared order, so the file reads like the table.
    let order: Vec<&str> = text
        .lines()
        .filter_map(|l| l.split('#').next())
        .filter_map(|l| l.split_once(':'))
        .map(|(k, _)| k.trim())
        .filter(|k| !k.is_empty())
        .collect();
    let mut last = 0;
    for s in PARAMS {
        let leaf = s.name.rsplit('.').next().unwrap();
        let at = order[last..].iter().position(|k| *k == leaf);
        assert!(
            at.is_some(),
            "'{}' is out of the declared order in config/default.yaml",
            s.name
        );
        last += at.unwrap();
    }
}

/// The core's `Default`s are the declared defaults (one default per parameter, not two).
#[test]
fn core_defaults_are_the_declared_defaults() {
    let declared = sim_params(&Params::defaults()).unwrap();
    assert_eq!(declared, SimParams::default());
    // The Rayleigh mass damping that once differed (0 in the core, 0.5 in the file).
    assert_eq!(SimParams::default().damping.mass, 0.5);
}

/// Every declared default passes its own checks (type, range, length, choices).
#[test]
fn declared_defaults_pass_their_checks() {
    let mut p = Params::defaults();
    for s in PARAMS {
        let v: Value = s.default.value();
        p.set_value(s.name, v).unwrap_or_else(|e| panic!("{}: {e}", s.name));
    }
}

/// The README's parameter table is the declaration's (`ductile parameters --markdown`).
#[test]
fn readme_table_is_the_declared_table() {
    let readme = std::fs::read_to_string("README.md").unwrap();
    let (start, end) = ("<!-- parameters: begin -->\n", "<!-- parameters: end -->");
    let from = readme.find(start).expect("README has the parameter table markers") + start.len();
    let to = readme[from..].find(end).expect("end marker") + from;
    assert_eq!(
        &readme[from..to],
        markdown_table(),
        "README's parameter table is out of date: replace it with `cargo run -- parameters --markdown`"
    );
}

/// Every numeric parameter has a physical range (no 1e300 reaches the simulation), and a range
/// error prints its bounds as a reader writes them, not as 300 digits.
#[test]
fn every_number_is_bounded() {
    use ductile::config::Kind;
    for s in PARAMS {
        let numeric = matches!(s.kind(), Kind::Int | Kind::Double | Kind::IntArray | Kind::DoubleArray);
        let (lo, hi) = s.range.unwrap_or((f64::NEG_INFINITY, f64::INFINITY));
        assert!(
            !numeric || (lo >= -1e13 && hi <= 1e16),
            "'{}' is not bounded: [{lo:e}, {hi:e}]",
            s.name
        );
    }
    let mut p = Params::defaults();
    let e = p.apply_override("contact.stiffness:=1e300").unwrap_err().to_string();
    assert_eq!(e, "parameter 'contact.stiffness' = 1e300 is out of range [0.001, 1e12]");
}
