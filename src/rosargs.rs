//! The ROS 2 command-line conventions: everything between `--ros-args` and `--` (or the end)
//! is ROS arguments — `--params-file F`, `-p/--param name:=value`, `-r/--remap from:=to`
//! (`__node`, `__name`, `__ns` or a topic/service name), `--log-level L`, `-e/--enclave E`
//! (the SROS2 enclave).

use std::path::PathBuf;

/// ROS arguments of one command line.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RosArgs {
    pub params_files: Vec<PathBuf>,
    /// `name:=value` overrides, in order.
    pub overrides: Vec<String>,
    pub node_name: Option<String>,
    pub namespace: Option<String>,
    /// Topic and service remaps `(from, to)`.
    pub remaps: Vec<(String, String)>,
    pub log_level: Option<String>,
    /// The SROS2 enclave (`--enclave /ductile`), an absolute ROS name.
    pub enclave: Option<String>,
}

/// A malformed ROS argument.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("--ros-args: {0}")]
pub struct RosArgsError(pub String);

fn valid_token(s: &str) -> bool {
    let mut chars = s.chars();
    chars.next().is_some_and(|c| c.is_ascii_alphabetic() || c == '_')
        && s.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
        && !s.contains("__")
}

/// Splits `args` (without the program name) into the other arguments and the ROS arguments.
pub fn split(args: &[String]) -> Result<(Vec<String>, RosArgs), RosArgsError> {
    let mut rest = Vec::new();
    let mut ros = RosArgs::default();
    let mut i = 0;
    let mut in_ros = false;
    let value = |i: usize, flag: &str| -> Result<String, RosArgsError> {
        args.get(i + 1)
            .cloned()
            .ok_or_else(|| RosArgsError(format!("{flag} needs a value")))
    };
    while i < args.len() {
        let a = args[i].as_str();
        if !in_ros {
            if a == "--ros-args" {
                in_ros = true;
            } else {
                rest.push(args[i].clone());
            }
            i += 1;
            continue;
        }
        match a {
            "--" => in_ros = false,
            "--ros-args" => {}
            "--params-file" => {
                ros.params_files.push(PathBuf::from(value(i, a)?));
                i += 1;
            }
            "-p" | "--param" => {
                let v = value(i, a)?;
                if !v.contains(":=") {
                    return Err(RosArgsError(format!("{a} '{v}' must have the form name:=value")));
                }
                ros.overrides.push(v);
                i += 1;
            }
            "-r" | "--remap" => {
                let v = value(i, a)?;
                let (from, to) = v
                    .split_once(":=")
                    .ok_or_else(|| RosArgsError(format!("{a} '{v}' must have the form from:=to")))?;
                match from {
                    "__node" | "__name" => {
                        if !valid_token(to) {
                            return Err(RosArgsError(format!("node name '{to}' is not a valid ROS name")));
                        }
                        ros.node_name = Some(to.to_string());
                    }
                    "__ns" => {
                        let ns = if to.starts_with('/') {
                            to.to_string()
                        } else {
                            format!("/{to}")
                        };
                        let ns = if ns.len() > 1 {
                            ns.trim_end_matches('/').to_string()
                        } else {
                            ns
                        };
                        if ns != "/" && !ns[1..].split('/').all(valid_token) {
                            return Err(RosArgsError(format!("namespace '{to}' is not a valid ROS namespace")));
                        }
                        ros.namespace = Some(ns);
                    }
                    _ if from.is_empty() || to.is_empty() => {
                        return Err(RosArgsError(format!("remap '{v}' has an empty side")));
                    }
                    _ => ros.remaps.push((from.to_string(), to.to_string())),
                }
                i += 1;
            }
            "--log-level" => {
                ros.log_level = Some(value(i, a)?);
                i += 1;
            }
            "-e" | "--enclave" => {
                let v = value(i, a)?;
                if !crate::sros2::valid_enclave(&v) {
                    return Err(RosArgsError(format!(
                        "enclave '{v}' is not an absolute ROS name like /ductile"
                    )));
                }
                ros.enclave = Some(v);
                i += 1;
            }
            other => {
                return Err(RosArgsError(format!(
                    "unsupported argument '{other}' (supported: --params-file F, -p name:=value, -r from:=to, --log-level L, --enclave E)"
                )));
            }
        }
        i += 1;
    }
    Ok((rest, ros))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn s(v: &[&str]) -> Vec<String> {
        v.iter().map(|s| s.to_string()).collect()
    }

    #[test]
    fn parses_the_ros_conventions() {
        let (rest, ros) = split(&s(&[
            "--ros-args",
            "--params-file",
            "a.yaml",
            "-p",
            "material.density:=900.0",
            "-r",
            "__node:=soft",
            "-r",
            "__ns:=/lab/",
            "-r",
            "~/mesh:=/viz/mesh",
            "--enclave",
            "/lab/ductile",
            "--",
            "extra",
        ]))
        .unwrap();
        assert_eq!(rest, s(&["extra"]));
        assert_eq!(ros.params_files, vec![PathBuf::from("a.yaml")]);
        assert_eq!(ros.overrides, s(&["material.density:=900.0"]));
        assert_eq!(ros.node_name.as_deref(), Some("soft"));
        assert_eq!(ros.namespace.as_deref(), Some("/lab"));
        assert_eq!(ros.remaps, vec![("~/mesh".to_string(), "/viz/mesh".to_string())]);
        assert_eq!(ros.enclave.as_deref(), Some("/lab/ductile"));
    }

    #[test]
    fn rejects_malformed_arguments() {
        for bad in [
            &["--ros-args", "-p"][..],
            &["--ros-args", "-p", "noequals"],
            &["--ros-args", "-r", "__node:=bad name"],
            &["--ros-args", "-r", "__ns:=/a//b"],
            &["--ros-args", "--enclave", "x"],
            &["--ros-args", "--enclave", "/a/../b"],
            &["--ros-args", "--enclave"],
            &["--ros-args", "--security", "/x"],
        ] {
            assert!(split(&s(bad)).is_err(), "{bad:?} should be refused");
        }
    }
}
