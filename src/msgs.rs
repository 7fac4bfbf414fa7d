//! Rust types of every message the node sends or receives: `ductile_msgs` (defined in `msg/`)
//! and the standard ROS 2 messages it uses. Field names, types and order are the `.msg` files';
//! each type lists its fields as ROS types ([`RosMessage::fields`]) and a test compares that
//! list with the parsed `.msg` file, so a mismatch fails the build's tests.
//!
//! The types serialize with serde into the ROS 2 wire layout (CDR, in field order).

use serde::{Deserialize, Serialize};

/// The ROS interface type of a Rust field type (`float64`, `uint32[]`, `std_msgs/Header`).
pub trait RosType {
    fn ros_type() -> String;
}

macro_rules! primitive {
    ($($t:ty => $n:literal),*) => {
        $(impl RosType for $t {
            fn ros_type() -> String { $n.to_string() }
        })*
    };
}
primitive!(bool => "bool", i8 => "int8", u8 => "uint8", i16 => "int16", u16 => "uint16", i32 => "int32",
    u32 => "uint32", i64 => "int64", u64 => "uint64", f32 => "float32", f64 => "float64", String => "string");

impl<T: RosType> RosType for Vec<T> {
    fn ros_type() -> String {
        format!("{}[]", T::ros_type())
    }
}

/// A message type: its full ROS name and its fields in order, as ROS types.
pub trait RosMessage: RosType {
    /// `package/Type`.
    const NAME: &'static str;
    /// `(field name, ROS type)` in definition order.
    fn fields() -> Vec<(&'static str, String)>;
}

macro_rules! ros_msg {
    ($(#[$m:meta])* $name:ident = $full:literal { $($(#[$fm:meta])* $field:ident : $ty:ty $(as $ros:literal)?),* $(,)? }) => {
        $(#[$m])*
        #[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
        pub struct $name { $($(#[$fm])* pub $field: $ty),* }
        impl RosType for $name {
            fn ros_type() -> String { $full.to_string() }
        }
        impl RosMessage for $name {
            const NAME: &'static str = $full;
            fn fields() -> Vec<(&'static str, String)> {
                vec![$((stringify!($field).trim_start_matches("r#"), ros_msg!(@ty $ty $(, $ros)?))),*]
            }
        }
    };
    (@ty $ty:ty) => { <$ty as RosType>::ros_type() };
    (@ty $ty:ty, $ros:literal) => { $ros.to_string() };
}

// ---- builtin_interfaces, std_msgs -------------------------------------------------------------

ros_msg!(
    /// `builtin_interfaces/Time`.
    Time = "builtin_interfaces/Time" { sec: i32, nanosec: u32 }
);
ros_msg!(
    /// `builtin_interfaces/Duration`.
    Duration = "builtin_interfaces/Duration" { sec: i32, nanosec: u32 }
);
ros_msg!(
    /// `std_msgs/Header`.
    Header = "std_msgs/Header" { stamp: Time, frame_id: String }
);
ros_msg!(
    /// `std_msgs/ColorRGBA`.
    ColorRGBA = "std_msgs/ColorRGBA" { r: f32, g: f32, b: f32, a: f32 }
);

impl Time {
    /// Whole nanoseconds of `seconds` ≥ 0 (saturating at the `int32` range).
    pub fn from_seconds(seconds: f64) -> Self {
        let ns = (seconds.max(0.0) * 1e9).round();
        let sec = (ns / 1e9).floor();
        Time {
            sec: sec.min(i32::MAX as f64) as i32,
            nanosec: (ns - sec * 1e9).clamp(0.0, 999_999_999.0) as u32,
        }
    }
    pub fn seconds(&self) -> f64 {
        self.sec as f64 + self.nanosec as f64 * 1e-9
    }
}

impl Duration {
    /// Whole nanoseconds of `seconds` ≥ 0 (saturating at the `int32` range).
    pub fn from_seconds(seconds: f64) -> Self {
        let t = Time::from_seconds(seconds);
        Duration {
            sec: t.sec,
            nanosec: t.nanosec,
        }
    }

    /// `None` if `nanosec` is not below 1e9 (not a normalised duration).
    pub fn seconds(&self) -> Option<f64> {
        (self.nanosec < 1_000_000_000).then_some(self.sec as f64 + self.nanosec as f64 * 1e-9)
    }
}

// ---- geometry_msgs, shape_msgs ---------------------------------------------------------------

ros_msg!(
    /// `geometry_msgs/Point` [m].
    Point = "geometry_msgs/Point" { x: f64, y: f64, z: f64 }
);
ros_msg!(
    /// `geometry_msgs/Vector3`.
    Vector3 = "geometry_msgs/Vector3" { x: f64, y: f64, z: f64 }
);
ros_msg!(
    /// `geometry_msgs/Quaternion`.
    Quaternion = "geometry_msgs/Quaternion" { x: f64, y: f64, z: f64, w: f64 }
);
ros_msg!(
    /// `geometry_msgs/Pose`.
    Pose = "geometry_msgs/Pose" { position: Point, orientation: Quaternion }
);
ros_msg!(
    /// `geometry_msgs/Wrench`.
    Wrench = "geometry_msgs/Wrench" { force: Vector3, torque: Vector3 }
);
ros_msg!(
    /// `geometry_msgs/Point32`.
    Point32 = "geometry_msgs/Point32" { x: f32, y: f32, z: f32 }
);
ros_msg!(
    /// `geometry_msgs/Polygon`.
    Polygon = "geometry_msgs/Polygon" { points: Vec<Point32> }
);
ros_msg!(
    /// `shape_msgs/SolidPrimitive`.
    SolidPrimitive = "shape_msgs/SolidPrimitive" {
        r#type: u8,
        dimensions: Vec<f64> as "float64[<=3]",
        polygon: Polygon,
    }
);

impl SolidPrimitive {
    pub const BOX: u8 = 1;
    pub const SPHERE: u8 = 2;
    pub const CYLINDER: u8 = 3;
    pub const CONE: u8 = 4;
    pub const PRISM: u8 = 5;
}

// ---- ductile_msgs ------------------------------------------------------------------------------

ros_msg!(
    /// `ductile_msgs/AppliedForce`: a force held in slot `id` until replaced, removed or expired.
    AppliedForce = "ductile_msgs/AppliedForce" {
        header: Header,
        id: u32,
        vertex: i32,
        point: Point,
        radius: f64,
        force: Vector3,
        duration: Duration,
        object: String,
    }
);

ros_msg!(
    /// `ductile_msgs/AppliedForce` as bags of earlier versions hold it, before `object`: it
    /// replays as an `AppliedForce` on the first object.
    AppliedForceV1 = "ductile_msgs/AppliedForce" {
        header: Header,
        id: u32,
        vertex: i32,
        point: Point,
        radius: f64,
        force: Vector3,
        duration: Duration,
    }
);

impl From<AppliedForceV1> for AppliedForce {
    fn from(f: AppliedForceV1) -> Self {
        AppliedForce {
            header: f.header,
            id: f.id,
            vertex: f.vertex,
            point: f.point,
            radius: f.radius,
            force: f.force,
            duration: f.duration,
            object: String::new(),
        }
    }
}

impl AppliedForce {
    /// A force `force` [N] in slot `id` on `vertex` (or, with `vertex` −1, on the surface vertices
    /// within `radius` of `point`), for `duration` [s] (0 = until replaced), in the world frame.
    pub fn new(id: u32, vertex: i32, point: [f64; 3], radius: f64, force: [f64; 3], duration: f64) -> Self {
        AppliedForce {
            header: Header::default(),
            id,
            vertex,
            point: Point {
                x: point[0],
                y: point[1],
                z: point[2],
            },
            radius,
            force: Vector3 {
                x: force[0],
                y: force[1],
                z: force[2],
            },
            duration: Duration::from_seconds(duration),
            object: String::new(),
        }
    }

    /// The same force on object `name` (its vertex ids and surface vertices).
    pub fn on(mut self, name: &str) -> Self {
        self.object = name.to_string();
        self
    }
}

ros_msg!(
    /// `ductile_msgs/Collider`: one kinematic shape.
    Collider = "ductile_msgs/Collider" {
        name: String,
        shape: SolidPrimitive,
        pose: Pose,
        friction: f64,
    }
);
ros_msg!(
    /// `ductile_msgs/GripperState`: poses of the colliders at one instant.
    GripperState = "ductile_msgs/GripperState" { header: Header, colliders: Vec<Collider> }
);
ros_msg!(
    /// `ductile_msgs/DeformedMesh`.
    DeformedMesh = "ductile_msgs/DeformedMesh" {
        header: Header,
        topology_version: u32,
        positions: Vec<f32>,
        surface_triangles: Vec<u32>,
        tets: Vec<u32>,
        von_mises: Vec<f32>,
    }
);
ros_msg!(
    /// `ductile_msgs/FractureEvent`.
    FractureEvent = "ductile_msgs/FractureEvent" {
        header: Header,
        tet: u32,
        split_vertex: u32,
        new_vertex: u32,
        plane_point: Point,
        plane_normal: Vector3,
        principal_stress: f64,
        topology_version: u32,
        pieces: u32,
    }
);
ros_msg!(
    /// `ductile_msgs/ColliderContact`.
    ColliderContact = "ductile_msgs/ColliderContact" {
        name: String,
        wrench: Wrench,
        contact_count: u32,
        max_penetration: f64,
    }
);
ros_msg!(
    /// `ductile_msgs/ContactState`.
    ContactState = "ductile_msgs/ContactState" { header: Header, colliders: Vec<ColliderContact> }
);

// ---- visualization_msgs ------------------------------------------------------------------------

ros_msg!(
    /// `sensor_msgs/CompressedImage` (only as the empty texture of a marker).
    CompressedImage = "sensor_msgs/CompressedImage" { header: Header, format: String, data: Vec<u8> }
);
ros_msg!(
    /// `visualization_msgs/UVCoordinate`.
    UVCoordinate = "visualization_msgs/UVCoordinate" { u: f32, v: f32 }
);
ros_msg!(
    /// `visualization_msgs/MeshFile`.
    MeshFile = "visualization_msgs/MeshFile" { filename: String, data: Vec<u8> }
);
ros_msg!(
    /// `visualization_msgs/Marker` (Jazzy layout).
    Marker = "visualization_msgs/Marker" {
        header: Header,
        ns: String,
        id: i32,
        r#type: i32,
        action: i32,
        pose: Pose,
        scale: Vector3,
        color: ColorRGBA,
        lifetime: Duration,
        frame_locked: bool,
        points: Vec<Point>,
        colors: Vec<ColorRGBA>,
        texture_resource: String,
        texture: CompressedImage,
        uv_coordinates: Vec<UVCoordinate>,
        text: String,
        mesh_resource: String,
        mesh_file: MeshFile,
        mesh_use_embedded_materials: bool,
    }
);
ros_msg!(
    /// `visualization_msgs/MarkerArray`.
    MarkerArray = "visualization_msgs/MarkerArray" { markers: Vec<Marker> }
);

impl Marker {
    pub const CUBE: i32 = 1;
    pub const SPHERE: i32 = 2;
    pub const CYLINDER: i32 = 3;
    pub const TRIANGLE_LIST: i32 = 11;
    pub const ADD: i32 = 0;
    pub const DELETE: i32 = 2;
    pub const DELETEALL: i32 = 3;
}

// ---- diagnostic_msgs, rosgraph_msgs --------------------------------------------------------------

ros_msg!(
    /// `diagnostic_msgs/KeyValue`.
    KeyValue = "diagnostic_msgs/KeyValue" { key: String, value: String }
);
ros_msg!(
    /// `diagnostic_msgs/DiagnosticStatus`.
    DiagnosticStatus = "diagnostic_msgs/DiagnosticStatus" {
        level: u8 as "byte",
        name: String,
        message: String,
        hardware_id: String,
        values: Vec<KeyValue>,
    }
);
ros_msg!(
    /// `diagnostic_msgs/DiagnosticArray`.
    DiagnosticArray = "diagnostic_msgs/DiagnosticArray" { header: Header, status: Vec<DiagnosticStatus> }
);
ros_msg!(
    /// `rosgraph_msgs/Clock`.
    Clock = "rosgraph_msgs/Clock" { clock: Time }
);

ros_msg!(
    /// `ductile_msgs/Attachment`: vertices of an object held by a moving frame.
    Attachment = "ductile_msgs/Attachment" {
        name: String,
        object: String,
        frame: String,
        region: u8,
        pose: Pose,
        dimensions: Vec<f64>,
        vertices: Vec<i32>,
        stiffness: f64,
        damping: f64,
    }
);

impl Attachment {
    pub const BOX: u8 = 0;
    pub const SPHERE: u8 = 1;
    pub const VERTICES: u8 = 2;
}

ros_msg!(
    /// `ductile_msgs/Attach` request.
    AttachRequest = "ductile_msgs/Attach_Request" { attachment: Attachment }
);
ros_msg!(
    /// `ductile_msgs/Attach` response.
    AttachResponse = "ductile_msgs/Attach_Response" { success: bool, message: String, vertices: u32 }
);
ros_msg!(
    /// `ductile_msgs/Detach` request.
    DetachRequest = "ductile_msgs/Detach_Request" { name: String }
);
ros_msg!(
    /// `ductile_msgs/Detach` response.
    DetachResponse = "ductile_msgs/Detach_Response" { success: bool, message: String }
);

// ---- std_msgs/String, tf2_msgs: what robot_state_publisher sends ----------------------------------

ros_msg!(
    /// `std_msgs/String` (`/robot_description`: the robot's URDF).
    StringMsg = "std_msgs/String" { data: String }
);
ros_msg!(
    /// `geometry_msgs/Transform` [m]: the child frame's pose in the parent's.
    Transform = "geometry_msgs/Transform" { translation: Vector3, rotation: Quaternion }
);
ros_msg!(
    /// `geometry_msgs/TransformStamped`: `header.frame_id` is the parent frame.
    TransformStamped = "geometry_msgs/TransformStamped" {
        header: Header,
        child_frame_id: String,
        transform: Transform,
    }
);
ros_msg!(
    /// `tf2_msgs/TFMessage` (`/tf`, `/tf_static`).
    TFMessage = "tf2_msgs/TFMessage" { transforms: Vec<TransformStamped> }
);

impl DiagnosticStatus {
    pub const OK: u8 = 0;
    pub const WARN: u8 = 1;
    pub const ERROR: u8 = 2;
}

// ---- std_srvs ------------------------------------------------------------------------------------

ros_msg!(
    /// `std_srvs/Trigger` request (an empty ROS structure carries one placeholder byte).
    TriggerRequest = "std_srvs/Trigger_Request" { structure_needs_at_least_one_member: u8 }
);
ros_msg!(
    /// `std_srvs/Trigger` response.
    TriggerResponse = "std_srvs/Trigger_Response" { success: bool, message: String }
);
ros_msg!(
    /// `std_srvs/SetBool` request.
    SetBoolRequest = "std_srvs/SetBool_Request" { data: bool }
);
ros_msg!(
    /// `std_srvs/SetBool` response.
    SetBoolResponse = "std_srvs/SetBool_Response" { success: bool, message: String }
);

/// One entry per message type above: full name and field list (for the consistency test).
pub fn all_types() -> Vec<(&'static str, Vec<(&'static str, String)>)> {
    macro_rules! list {
        ($($t:ty),*) => { vec![$((<$t>::NAME, <$t>::fields())),*] };
    }
    list!(
        Time,
        Duration,
        Header,
        ColorRGBA,
        Point,
        Vector3,
        Quaternion,
        Pose,
        Wrench,
        Point32,
        Polygon,
        SolidPrimitive,
        AppliedForce,
        Collider,
        GripperState,
        DeformedMesh,
        FractureEvent,
        ColliderContact,
        ContactState,
        CompressedImage,
        UVCoordinate,
        MeshFile,
        Marker,
        MarkerArray,
        KeyValue,
        DiagnosticStatus,
        DiagnosticArray,
        Clock,
        Attachment,
        AttachRequest,
        AttachResponse,
        DetachRequest,
        DetachResponse,
        StringMsg,
        Transform,
        TransformStamped,
        TFMessage,
        TriggerRequest,
        TriggerResponse,
        SetBoolRequest,
        SetBoolResponse
    )
}

/// Constants used by the node, with the type and constant name of their definition.
pub fn used_constants() -> Vec<(&'static str, &'static str, i64)> {
    vec![
        ("shape_msgs/SolidPrimitive", "BOX", SolidPrimitive::BOX as i64),
        ("shape_msgs/SolidPrimitive", "SPHERE", SolidPrimitive::SPHERE as i64),
        ("shape_msgs/SolidPrimitive", "CYLINDER", SolidPrimitive::CYLINDER as i64),
        ("shape_msgs/SolidPrimitive", "CONE", SolidPrimitive::CONE as i64),
        ("shape_msgs/SolidPrimitive", "PRISM", SolidPrimitive::PRISM as i64),
        (
            "visualization_msgs/Marker",
            "TRIANGLE_LIST",
            Marker::TRIANGLE_LIST as i64,
        ),
        ("visualization_msgs/Marker", "ADD", Marker::ADD as i64),
        ("visualization_msgs/Marker", "DELETEALL", Marker::DELETEALL as i64),
        ("ductile_msgs/Attachment", "BOX", Attachment::BOX as i64),
        ("ductile_msgs/Attachment", "SPHERE", Attachment::SPHERE as i64),
        ("ductile_msgs/Attachment", "VERTICES", Attachment::VERTICES as i64),
        ("diagnostic_msgs/DiagnosticStatus", "OK", DiagnosticStatus::OK as i64),
        (
            "diagnostic_msgs/DiagnosticStatus",
            "WARN",
            DiagnosticStatus::WARN as i64,
        ),
        (
            "diagnostic_msgs/DiagnosticStatus",
            "ERROR",
            DiagnosticStatus::ERROR as i64,
        ),
    ]
}
