//! The node's topics: one table of name, type and QoS, from which the node creates its
//! publishers and subscriptions, the recorder its channels, and replay its output channels.

/// The QoS a topic is offered with, as rosbag2 writes it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Qos {
    pub reliable: bool,
    pub transient_local: bool,
    pub depth: usize,
}

impl Qos {
    /// `offered_qos_profiles` of rosbag2 version 8: a YAML list as a string, with the rmw
    /// enum values (history 1 = keep last; reliability 1 = reliable, 2 = best effort;
    /// durability 1 = transient local, 2 = volatile; liveliness 1 = automatic) and infinite
    /// durations as rmw writes them.
    pub fn offered_qos_profiles(&self) -> String {
        let inf = "\n    sec: 9223372036\n    nsec: 854775807";
        format!(
            "- history: 1\n  depth: {}\n  reliability: {}\n  durability: {}\n  deadline:{inf}\n  lifespan:{inf}\n  liveliness: 1\n  liveliness_lease_duration:{inf}\n  avoid_ros_namespace_conventions: false",
            self.depth,
            if self.reliable { 1 } else { 2 },
            if self.transient_local { 1 } else { 2 },
        )
    }
}

/// The node's topics, in recording order: name relative to the node, type, QoS.
/// The node creates them from this table, records them, and replay writes its outputs under them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NodeTopic {
    Force,
    Gripper,
    Mesh,
    Markers,
    Fracture,
    Contacts,
    Diagnostics,
    Clock,
    /// The user's surface, when the body was meshed from one (after the others: older bags
    /// number them as before).
    Surface,
    /// The robot's transforms, as robot_state_publisher and every TF broadcaster send them.
    Tf,
    TfStatic,
    /// The robot's URDF (the name is `robot.description_topic`'s default).
    RobotDescription,
    /// The requests of the `~/attach` and `~/detach` services, recorded as inputs.
    Attach,
    Detach,
}

impl NodeTopic {
    pub const ALL: [NodeTopic; 14] = [
        NodeTopic::Force,
        NodeTopic::Gripper,
        NodeTopic::Mesh,
        NodeTopic::Markers,
        NodeTopic::Fracture,
        NodeTopic::Contacts,
        NodeTopic::Diagnostics,
        NodeTopic::Clock,
        NodeTopic::Surface,
        NodeTopic::Tf,
        NodeTopic::TfStatic,
        NodeTopic::RobotDescription,
        NodeTopic::Attach,
        NodeTopic::Detach,
    ];

    /// `~/name` (relative to the node) or `/name`.
    pub const fn name(self) -> &'static str {
        match self {
            NodeTopic::Force => "~/applied_force",
            NodeTopic::Gripper => "~/gripper",
            NodeTopic::Mesh => "~/mesh",
            NodeTopic::Markers => "~/stress_markers",
            NodeTopic::Fracture => "~/fracture",
            NodeTopic::Contacts => "~/contacts",
            NodeTopic::Diagnostics => "/diagnostics",
            NodeTopic::Clock => "/clock",
            NodeTopic::Surface => "~/surface",
            NodeTopic::Tf => "/tf",
            NodeTopic::TfStatic => "/tf_static",
            NodeTopic::RobotDescription => "/robot_description",
            NodeTopic::Attach => "~/attach",
            NodeTopic::Detach => "~/detach",
        }
    }

    /// `package/msg/Type`.
    pub const fn type_name(self) -> &'static str {
        match self {
            NodeTopic::Force => "ductile_msgs/msg/AppliedForce",
            NodeTopic::Gripper => "ductile_msgs/msg/GripperState",
            NodeTopic::Mesh | NodeTopic::Surface => "ductile_msgs/msg/DeformedMesh",
            NodeTopic::Markers => "visualization_msgs/msg/MarkerArray",
            NodeTopic::Fracture => "ductile_msgs/msg/FractureEvent",
            NodeTopic::Contacts => "ductile_msgs/msg/ContactState",
            NodeTopic::Diagnostics => "diagnostic_msgs/msg/DiagnosticArray",
            NodeTopic::Clock => "rosgraph_msgs/msg/Clock",
            NodeTopic::Tf | NodeTopic::TfStatic => "tf2_msgs/msg/TFMessage",
            NodeTopic::RobotDescription | NodeTopic::Detach => "std_msgs/msg/String",
            NodeTopic::Attach => "ductile_msgs/msg/Attachment",
        }
    }

    /// `(package, Type)`.
    pub fn package_and_type(self) -> (&'static str, &'static str) {
        let (pkg, rest) = self.type_name().split_once("/msg/").expect("package/msg/Type");
        (pkg, rest)
    }

    pub const fn qos(self) -> Qos {
        let (reliable, transient_local, depth) = match self {
            NodeTopic::Force => (true, false, 1000),
            NodeTopic::Gripper => (true, false, 10),
            NodeTopic::Mesh | NodeTopic::Markers | NodeTopic::Surface => (true, false, 1),
            NodeTopic::Fracture => (true, true, 100),
            NodeTopic::Contacts | NodeTopic::Diagnostics => (true, false, 10),
            NodeTopic::Clock => (false, false, 1),
            // tf2_ros's listener QoS, and robot_state_publisher's for the description.
            NodeTopic::Tf => (true, false, 100),
            NodeTopic::TfStatic => (true, true, 100),
            NodeTopic::RobotDescription => (true, true, 1),
            NodeTopic::Attach | NodeTopic::Detach => (true, false, 10),
        };
        Qos {
            reliable,
            transient_local,
            depth,
        }
    }
}

// `NodeTopic::ALL[i] as usize == i`: a topic's index in the table is its discriminant
// (checked at compile time; replay numbers its channels so).
const _: () = {
    let mut i = 0;
    while i < NodeTopic::ALL.len() {
        assert!(NodeTopic::ALL[i] as usize == i);
        i += 1;
    }
};

impl NodeTopic {
    /// Whether a scene of named objects has this topic once per object (`~/NAME/mesh`).
    pub const fn per_object(self) -> bool {
        matches!(self, NodeTopic::Mesh | NodeTopic::Surface | NodeTopic::Fracture)
    }
}

/// One topic of a scene: its kind, the object it is about (0 for the others), and its name
/// relative to the node (`~/mesh`, or `~/NAME/mesh` for object NAME of a scene of named objects).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Topic {
    pub kind: NodeTopic,
    pub object: usize,
    pub name: String,
}

/// The topics of a scene whose objects are `objects` (name, has a user's surface), in
/// recording order: [`NodeTopic::ALL`], a per-object kind once per object when the objects are
/// named (`~/NAME/surface` only for an object with a user's surface). A scene of one unnamed
/// object has exactly the topics of [`NodeTopic::ALL`].
pub fn scene_topics(objects: &[(&str, bool)]) -> Vec<Topic> {
    let named = objects.iter().any(|(n, _)| !n.is_empty());
    let mut out = Vec::new();
    for kind in NodeTopic::ALL {
        if named && kind.per_object() {
            for (k, &(name, surface)) in objects.iter().enumerate() {
                if kind != NodeTopic::Surface || surface {
                    out.push(Topic {
                        kind,
                        object: k,
                        name: format!("~/{name}/{}", kind.name().trim_start_matches("~/")),
                    });
                }
            }
        } else {
            out.push(Topic {
                kind,
                object: 0,
                name: kind.name().to_string(),
            });
        }
    }
    out
}

/// The index in `topics` of `kind` for `object`.
pub fn topic_index(topics: &[Topic], kind: NodeTopic, object: usize) -> Option<usize> {
    topics.iter().position(|t| t.kind == kind && t.object == object)
}
