//! SROS2: which security files the node runs with, read from the environment as ROS 2 reads it.
//!
//! - `ROS_SECURITY_ENABLE=true` turns security on (any other value or none: off).
//! - `ROS_SECURITY_STRATEGY=Enforce` makes missing or unusable security files an error; any
//!   other value is permissive: the node then runs without security, with a warning.
//! - `ROS_SECURITY_KEYSTORE` is the keystore; the node's files are in
//!   `<keystore>/enclaves/<enclave>`, where the enclave is `ROS_SECURITY_ENCLAVE_OVERRIDE`, else
//!   `--ros-args --enclave E`, else `/`.
//!
//! The enclave directory holds the SROS2 file names: `identity_ca.cert.pem`, `cert.pem`,
//! `key.pem`, `permissions_ca.cert.pem`, `governance.p7s` and `permissions.p7s`.

use std::path::{Path, PathBuf};

/// The files of an enclave, by their SROS2 names.
pub const ENCLAVE_FILES: [&str; 6] = [
    "identity_ca.cert.pem",
    "cert.pem",
    "key.pem",
    "permissions_ca.cert.pem",
    "governance.p7s",
    "permissions.p7s",
];

/// The environment variables SROS2 reads, by name.
pub trait Env {
    fn get(&self, name: &str) -> Option<String>;
}

/// The process environment.
pub struct ProcessEnv;

impl Env for ProcessEnv {
    fn get(&self, name: &str) -> Option<String> {
        std::env::var(name).ok()
    }
}

/// The security the node runs with.
#[derive(Debug, Clone, PartialEq)]
pub struct Security {
    /// The enclave's name, e.g. `/ductile`.
    pub enclave: String,
    /// `<keystore>/enclaves/<enclave>`, holding [`ENCLAVE_FILES`].
    pub dir: PathBuf,
    /// `ROS_SECURITY_STRATEGY=Enforce`.
    pub enforce: bool,
}

/// What the environment asks for.
#[derive(Debug, Clone, PartialEq)]
pub enum Decision {
    /// Security is off (`ROS_SECURITY_ENABLE` is not `true`).
    Off,
    /// Security is on, from these files.
    On(Security),
    /// Permissive and the files are not usable: run without security, warning with this text.
    Unsecured(String),
}

/// True when `name` is an absolute ROS name (`/`, `/a`, `/a/b_2`), as enclave names are.
pub fn valid_enclave(name: &str) -> bool {
    name == "/"
        || (name.starts_with('/')
            && name[1..].split('/').all(|t| {
                let mut c = t.chars();
                c.next().is_some_and(|c| c.is_ascii_alphabetic() || c == '_')
                    && t.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
                    && !t.contains("__")
            }))
}

/// Decides the node's security from `env` and the `--enclave` argument.
pub fn decide(env: &dyn Env, enclave_arg: Option<&str>) -> anyhow::Result<Decision> {
    if env.get("ROS_SECURITY_ENABLE").as_deref() != Some("true") {
        return Ok(Decision::Off);
    }
    let enforce = env.get("ROS_SECURITY_STRATEGY").as_deref() == Some("Enforce");
    let unusable = |why: String| -> anyhow::Result<Decision> {
        if enforce {
            anyhow::bail!("SROS2 (ROS_SECURITY_STRATEGY=Enforce): {why}")
        }
        Ok(Decision::Unsecured(format!(
            "SROS2: {why}; running WITHOUT security (ROS_SECURITY_STRATEGY is not Enforce)"
        )))
    };
    let enclave = match env.get("ROS_SECURITY_ENCLAVE_OVERRIDE").filter(|e| !e.is_empty()) {
        Some(e) => e,
        None => enclave_arg.unwrap_or("/").to_string(),
    };
    if !valid_enclave(&enclave) {
        // A bad name is an error in either strategy: it is a mistake, not a missing keystore.
        anyhow::bail!("SROS2: enclave '{enclave}' is not an absolute ROS name like /ductile");
    }
    let keystore = match env.get("ROS_SECURITY_KEYSTORE").filter(|k| !k.is_empty()) {
        Some(k) => PathBuf::from(k),
        None => return unusable("ROS_SECURITY_KEYSTORE is not set".into()),
    };
    let dir = keystore.join("enclaves").join(enclave.trim_start_matches('/'));
    if !dir.is_dir() {
        return unusable(format!(
            "no enclave '{enclave}' in the keystore: {} is not a directory",
            dir.display()
        ));
    }
    let missing = missing_files(&dir);
    if !missing.is_empty() {
        return unusable(format!("{} lacks {}", dir.display(), missing.join(", ")));
    }
    if !cfg!(feature = "sros2") {
        return unusable("this ductile was built without SROS2 support (build it with `--features sros2`)".into());
    }
    Ok(Decision::On(Security { enclave, dir, enforce }))
}

/// The [`ENCLAVE_FILES`] that are not readable files in `dir`.
fn missing_files(dir: &Path) -> Vec<&'static str> {
    ENCLAVE_FILES
        .iter()
        .copied()
        .filter(|f| {
            std::fs::File::open(dir.join(f))
                .and_then(|h| h.metadata())
                .map(|m| !m.is_file())
                .unwrap_or(true)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::HashMap;

    struct Vars(HashMap<&'static str, String>);
    impl Env for Vars {
        fn get(&self, name: &str) -> Option<String> {
            self.0.get(name).cloned()
        }
    }
    fn vars(v: &[(&'static str, &str)]) -> Vars {
        Vars(v.iter().map(|(k, v)| (*k, v.to_string())).collect())
    }

    /// A keystore with an enclave `/lab/ductile` holding all the files but `without`.
    fn keystore(without: &[&str]) -> tempfile::TempDir {
        let ks = tempfile::tempdir().unwrap();
        let dir = ks.path().join("enclaves/lab/ductile");
        std::fs::create_dir_all(&dir).unwrap();
        for f in ENCLAVE_FILES.iter().filter(|f| !without.contains(f)) {
            std::fs::write(dir.join(f), "x").unwrap();
        }
        ks
    }

    #[test]
    fn off_unless_enable_is_true() {
        for v in [None, Some("false"), Some("True"), Some("1"), Some("")] {
            let env = vars(&v.map(|v| vec![("ROS_SECURITY_ENABLE", v)]).unwrap_or_default());
            assert_eq!(decide(&env, Some("/x")).unwrap(), Decision::Off, "{v:?}");
        }
    }

    #[test]
    fn finds_the_enclave_from_the_argument_or_the_override() {
        let ks = keystore(&[]);
        let k = ks.path().to_str().unwrap();
        let base = [
            ("ROS_SECURITY_ENABLE", "true"),
            ("ROS_SECURITY_STRATEGY", "Enforce"),
            ("ROS_SECURITY_KEYSTORE", k),
        ];
        let d = decide(&vars(&base), Some("/lab/ductile"));
        if cfg!(feature = "sros2") {
            let Decision::On(s) = d.unwrap() else { panic!("not on") };
            assert_eq!(s.enclave, "/lab/ductile");
            assert_eq!(s.dir, ks.path().join("enclaves/lab/ductile"));
            assert!(s.enforce);
            let mut over = base.to_vec();
            over.push(("ROS_SECURITY_ENCLAVE_OVERRIDE", "/lab/ductile"));
            let Decision::On(s) = decide(&vars(&over), Some("/elsewhere")).unwrap() else {
                panic!("not on")
            };
            assert_eq!(s.enclave, "/lab/ductile");
        } else {
            let e = d.unwrap_err().to_string();
            assert!(e.contains("--features sros2"), "{e}");
        }
    }

    #[test]
    fn enforce_refuses_what_permissive_runs_without() {
        let ks = keystore(&["permissions.p7s", "key.pem"]);
        let k = ks.path().to_str().unwrap();
        for (enclave, keystore, expect) in [
            (Some("/lab/ductile"), Some(k), "lacks key.pem, permissions.p7s"),
            (Some("/lab/other"), Some(k), "no enclave '/lab/other' in the keystore"),
            // The root enclave `/` is `enclaves/` itself, which holds no files here.
            (None, Some(k), "lacks identity_ca.cert.pem, cert.pem"),
            (Some("/lab/ductile"), None, "ROS_SECURITY_KEYSTORE is not set"),
        ] {
            let mut v = vec![("ROS_SECURITY_ENABLE", "true")];
            if let Some(k) = keystore {
                v.push(("ROS_SECURITY_KEYSTORE", k));
            }
            let Decision::Unsecured(w) = decide(&vars(&v), enclave).unwrap() else {
                panic!("{expect}")
            };
            assert!(w.contains(expect) && w.contains("WITHOUT security"), "{w}");
            v.push(("ROS_SECURITY_STRATEGY", "Enforce"));
            let e = decide(&vars(&v), enclave).unwrap_err().to_string();
            assert!(e.contains(expect) && e.contains("Enforce"), "{e}");
        }
    }

    #[test]
    fn refuses_bad_enclave_names_in_either_strategy() {
        let ks = keystore(&[]);
        let k = ks.path().to_str().unwrap();
        for bad in ["ductile", "/a/../b", "/a//b", "/a/", "/9a", "/a b"] {
            let env = vars(&[("ROS_SECURITY_ENABLE", "true"), ("ROS_SECURITY_KEYSTORE", k)]);
            let e = decide(&env, Some(bad)).unwrap_err().to_string();
            assert!(e.contains("not an absolute ROS name"), "{bad}: {e}");
        }
        assert!(valid_enclave("/") && valid_enclave("/a/b_2") && valid_enclave("/_x"));
    }
}
