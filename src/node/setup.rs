//! What the node needs to start (parameters, name, namespace, remaps, domain) and the QoS of
//! its topics and services.

use crate::config::Params;
use crate::rosargs::RosArgs;
use crate::sros2;
use crate::topics::NodeTopic;
use ros2_client::QosProfile;
use ros2_client::qos::{Durability, History, Reliability, WhenFull};
use std::path::PathBuf;

/// Everything the node needs to start.
#[derive(Debug, Clone)]
pub struct NodeSetup {
    pub params: Params,
    /// Directory of the parameter file (relative mesh paths are also looked up there).
    pub params_dir: Option<PathBuf>,
    pub name: String,
    pub namespace: String,
    pub domain_id: u16,
    pub remaps: Vec<(String, String)>,
    /// SROS2 security, when the environment turns it on (see [`crate::sros2`]).
    pub security: Option<crate::sros2::Security>,
}

/// `ROS_DOMAIN_ID` (unset or empty = 0).
pub fn domain_id_from_env() -> anyhow::Result<u16> {
    match std::env::var("ROS_DOMAIN_ID") {
        Err(_) => Ok(0),
        Ok(s) if s.trim().is_empty() => Ok(0),
        Ok(s) => {
            let id: u16 = s
                .trim()
                .parse()
                .map_err(|_| anyhow::anyhow!("ROS_DOMAIN_ID = '{s}' is not a number in 0..=232"))?;
            anyhow::ensure!(id <= 232, "ROS_DOMAIN_ID = {id} is out of range 0..=232");
            Ok(id)
        }
    }
}

impl NodeSetup {
    /// Defaults, the parameter files and `-p` overrides of the ROS arguments, node name and
    /// namespace remaps, `ROS_DOMAIN_ID`, and SROS2 security from `ROS_SECURITY_*` and
    /// `--enclave`.
    pub fn from_ros_args(ros: &RosArgs) -> anyhow::Result<Self> {
        let name = ros.node_name.clone().unwrap_or_else(|| "ductile".into());
        let namespace = ros.namespace.clone().unwrap_or_else(|| "/".into());
        let fqn = format!("{}/{name}", namespace.trim_end_matches('/'));
        let mut params = Params::defaults();
        for f in &ros.params_files {
            params = params.with_file(f, &fqn)?;
        }
        for o in &ros.overrides {
            params.apply_override(o)?;
        }
        Ok(NodeSetup {
            params,
            params_dir: ros
                .params_files
                .last()
                .and_then(|f| f.parent().map(|p| p.to_path_buf())),
            name,
            namespace,
            domain_id: domain_id_from_env()?,
            remaps: ros.remaps.clone(),
            security: match sros2::decide(&sros2::ProcessEnv, ros.enclave.as_deref())? {
                sros2::Decision::Off => None,
                sros2::Decision::On(s) => Some(s),
                sros2::Decision::Unsecured(warning) => {
                    tracing::warn!("{warning}");
                    None
                }
            },
        })
    }
}

/// A keep-last QoS profile; a reliable writer fails fast rather than block when its window is full.
pub fn qos(reliable: bool, transient_local: bool, depth: usize) -> QosProfile {
    QosProfile {
        reliability: if reliable {
            // Never block the simulation loop on a slow subscriber: a full window is counted.
            Reliability::Reliable {
                when_full: WhenFull::Fail,
            }
        } else {
            Reliability::BestEffort
        },
        durability: if transient_local {
            Durability::TransientLocal
        } else {
            Durability::Volatile
        },
        history: History::KeepLast { depth },
        ..QosProfile::publisher_default()
    }
}

/// The rmw default for services: reliable, volatile, depth 10.
pub(super) fn service_qos() -> QosProfile {
    QosProfile {
        reliability: Reliability::Reliable {
            when_full: WhenFull::DEFAULT,
        },
        ..qos(true, false, 10)
    }
}

/// QoS profile of a topic of the table.
pub(super) fn topic_qos(t: NodeTopic) -> QosProfile {
    let q = t.qos();
    qos(q.reliable, q.transient_local, q.depth)
}
