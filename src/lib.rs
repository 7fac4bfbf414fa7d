//! ductile: soft, elasto-plastic, breakable objects for robotics stacks, as a ROS 2 node.
//!
//! This is the shell around the simulation core ([`ductile_core`]): [`config`] reads the ROS 2
//! parameter file shared by the node and the headless commands; [`session`] turns messages into
//! inputs of the core and its state into messages, one [`session::Session::tick`] at a time;
//! [`input`] names an input message and why one was rejected; [`colliders`] converts collider
//! messages; [`node`] serves it over DDS; [`rosargs`] reads ROS 2 arguments and [`sros2`] the security environment; [`record`] and
//! [`replay`] write and replay rosbag2 (MCAP) recordings, under the [`topics`] table; [`vtk`]
//! writes results for ParaView; [`msgdef`] reads the `.msg` interface definitions of `msg/`
//! (package `ductile_msgs`).

// Index loops over small fixed ranges (vertices of a tet, components) read like the formulas.
#![allow(clippy::needless_range_loop)]

pub mod collada;
pub mod colliders;
pub mod config;
pub mod input;
pub mod msgdef;
pub mod msgs;
#[cfg(feature = "ros")]
pub mod node;
#[cfg(feature = "record")]
pub mod record;
#[cfg(feature = "record")]
pub mod render;
#[cfg(feature = "record")]
pub mod replay;
pub mod robot;
pub mod rosargs;
pub mod session;
pub mod sros2;
pub mod tf;
pub mod topics;
pub mod vtk;
pub mod yaml;

/// Events that the DDS stack reports at warning or error level although nothing is wrong, as
/// `(target, message start)`: the node's default log filter drops exactly these.
pub const BENIGN_LOG_EVENTS: &[(&str, &str)] = &[
    // Node::drop signals a spinner that stop_spinner() has already stopped.
    ("ros2_client::node", "Cannot notify spin task to stop"),
    // Every service has a server per request layout; the rmw_fastrtps-layout one sees each
    // rmw_cyclonedds request too (which carries its id in the payload) and warns of it.
    (
        "ros2_client::service::wrappers",
        "RequestWrapper::unwrap: related_sample_identity missing",
    ),
    // Without a sourced ROS 2 environment there is no distribution to compare with (a sourced
    // one of another distribution is still reported, at error level).
    ("ros2_client::distributions", "ROS_DISTRO is not set"),
    // Under SROS2, the endpoints of a peer are matched before their keys arrive: the first
    // samples to and from it cannot be encoded yet, and keys that come before the endpoint are
    // kept and set when it is matched. Reliable delivery resends what was not encoded.
    (
        "rustdds::security::security_plugins",
        "Could not find a remote EndpointCryptoHandle for the",
    ),
    (
        "rustdds::rtps::writer",
        "Failed to send message to readers. Encoding failed: SecurityError { msg: \"Could not find a remote EndpointCryptoHandle for the",
    ),
    (
        "rustdds::rtps::reader",
        "Failed to send message to writers. Encoding failed: SecurityError { msg: \"Could not find a remote EndpointCryptoHandle for the",
    ),
    (
        "rustdds::discovery::secure_discovery",
        "Failed to set remote writer GUID",
    ),
    (
        "rustdds::discovery::secure_discovery",
        "Failed to set remote reader GUID",
    ),
    // Under SROS2, a participant without security sent a submessage to one of the node's
    // protected endpoints: it is dropped, as it should be (the refusal is the point).
    (
        "rustdds::rtps::message_receiver",
        "No reader with unprotected submessages found for the",
    ),
];
