#!/usr/bin/env python3
"""Interoperability test against a third-party DDS: Eclipse Cyclone DDS (the DDS of
rmw_cyclonedds) talks to the ductile node with IDL types made from the .msg files, the way
rosidl makes them: ROS 2 type names (pkg::msg::dds_::Type_), final structs, XCDR1, topics rt/<name>.

The peer starts the node binary in its own namespace, then
  1. reads ~/mesh and checks its layout against the default scene,
  2. publishes a GripperState and sees /diagnostics count its collider,
  3. publishes an AppliedForce and sees the mesh move the way it pushed,
  4. publishes a NaN force and sees it rejected and counted,
  5. reads ~/stress_markers (a TRIANGLE_LIST over the surface, opaque colours),
     then presses its finger onto the beam and reads the wrench on it from ~/contacts,
  6. calls every service as rmw_cyclonedds_cpp frames it (a 16-byte header before request and
     reply): set_parameters with 200 unknown names (all 200 refusals back in one ~10 kB reply,
     larger than one RTPS fragment), then set, get, get types, set atomically, list and describe
     parameters, pause, resume and reset, each reply matched by its header,
  7. connects to the node's live view (Foxglove WebSocket, parameter foxglove_port), sees its
     topics advertised with their schemas, subscribes to ~/mesh and decodes the pushed beam,
  8. stops the node with SIGINT and checks that it exits cleanly,
  9. opens the session the node recorded (parameter `record`) with the Python MCAP and rosbags
     readers and finds there the force it sent, the NaN force it sent (inputs are recorded as
     received) and the very mesh it received.

usage: cyclone_peer.py --node target/release/ductile [--domain N]
"""

import argparse
import dataclasses
import tempfile
import math
import os
import pathlib
import re
import socket
import subprocess
import sys
import time
import types

from cyclonedds.domain import DomainParticipant
from cyclonedds.idl import IdlStruct, annotations
import cyclonedds.idl.types as t

sys.path.insert(0, str(pathlib.Path(__file__).parent))
from dds_peer import fail, reader as dds_reader, services, stop, wait, writer as dds_writer  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parents[2]
SEARCH = [ROOT / "msg", ROOT / "interfaces"]
PRIMITIVES = {
    "bool": bool, "byte": t.byte, "char": t.uint8, "int8": t.int8, "uint8": t.uint8, "int16": t.int16,
    "uint16": t.uint16, "int32": t.int32, "uint32": t.uint32, "int64": t.int64, "uint64": t.uint64,
    "float32": t.float32, "float64": t.float64, "string": str,
}
_types = {}


# Service types as rmw_cyclonedds_cpp puts them on the wire: rosidl's request and response
# structures (rcl_interfaces and std_srvs of ROS 2 Jazzy) after a 16-byte header
# `uint64 guid; int64 seq` (rmw_cyclonedds' cdds_request_header), which the reply carries back.
@dataclasses.dataclass
@annotations.final
class ParameterValue(IdlStruct, typename="rcl_interfaces::msg::dds_::ParameterValue_"):
    type: t.uint8
    bool_value: bool
    integer_value: t.int64
    double_value: t.float64
    string_value: str
    byte_array_value: t.sequence[t.byte]
    bool_array_value: t.sequence[bool]
    integer_array_value: t.sequence[t.int64]
    double_array_value: t.sequence[t.float64]
    string_array_value: t.sequence[str]


@dataclasses.dataclass
@annotations.final
class Parameter(IdlStruct, typename="rcl_interfaces::msg::dds_::Parameter_"):
    name: str
    value: ParameterValue


@dataclasses.dataclass
@annotations.final
class SetParametersResult(IdlStruct, typename="rcl_interfaces::msg::dds_::SetParametersResult_"):
    successful: bool
    reason: str


@dataclasses.dataclass
@annotations.final
class FloatingPointRange(IdlStruct, typename="rcl_interfaces::msg::dds_::FloatingPointRange_"):
    from_value: t.float64
    to_value: t.float64
    step: t.float64


@dataclasses.dataclass
@annotations.final
class IntegerRange(IdlStruct, typename="rcl_interfaces::msg::dds_::IntegerRange_"):
    from_value: t.int64
    to_value: t.int64
    step: t.uint64


@dataclasses.dataclass
@annotations.final
class ParameterDescriptor(IdlStruct, typename="rcl_interfaces::msg::dds_::ParameterDescriptor_"):
    name: str
    type: t.uint8
    description: str
    additional_constraints: str
    read_only: bool
    dynamic_typing: bool
    floating_point_range: t.sequence[FloatingPointRange, 1]
    integer_range: t.sequence[IntegerRange, 1]


@dataclasses.dataclass
@annotations.final
class ListParametersResult(IdlStruct, typename="rcl_interfaces::msg::dds_::ListParametersResult_"):
    names: t.sequence[str]
    prefixes: t.sequence[str]


def service_type(typename, /, **fields):
    """An IDL class `typename` with the rmw_cyclonedds header before `fields`."""
    ann = {"header_guid": t.uint64, "header_seq": t.int64, **fields}
    cls = types.new_class(typename.rsplit("::", 1)[1], (IdlStruct,), {"typename": typename},
                          lambda ns: ns.update({"__annotations__": ann}))
    return dataclasses.dataclass(annotations.final(cls))


SERVICES = {
    # service: (package/Type, request fields, response fields)
    "reset": ("std_srvs::srv::dds_::Trigger", {"structure_needs_at_least_one_member": t.uint8},
              {"success": bool, "message": str}),
    "pause": ("std_srvs::srv::dds_::SetBool", {"data": bool}, {"success": bool, "message": str}),
    "get_parameters": ("rcl_interfaces::srv::dds_::GetParameters", {"names": t.sequence[str]},
                       {"values": t.sequence[ParameterValue]}),
    "set_parameters": ("rcl_interfaces::srv::dds_::SetParameters", {"parameters": t.sequence[Parameter]},
                       {"results": t.sequence[SetParametersResult]}),
    "get_parameter_types": ("rcl_interfaces::srv::dds_::GetParameterTypes", {"names": t.sequence[str]},
                            {"types": t.sequence[t.uint8]}),
    "set_parameters_atomically": ("rcl_interfaces::srv::dds_::SetParametersAtomically",
                                  {"parameters": t.sequence[Parameter]}, {"result": SetParametersResult}),
    "list_parameters": ("rcl_interfaces::srv::dds_::ListParameters",
                        {"prefixes": t.sequence[str], "depth": t.uint64}, {"result": ListParametersResult}),
    "describe_parameters": ("rcl_interfaces::srv::dds_::DescribeParameters", {"names": t.sequence[str]},
                            {"descriptors": t.sequence[ParameterDescriptor]}),
}


def msg_file(pkg, name):
    for base in SEARCH:
        for p in (base / "msg" / f"{name}.msg", base / pkg / "msg" / f"{name}.msg"):
            if p.exists() and (base.name != "msg" or pkg == "ductile_msgs"):
                return p
    raise FileNotFoundError(f"{pkg}/{name}")


def idl_type(pkg, full):
    """The Cyclone IDL class of `pkg/Type`, built from its .msg file (constants skipped)."""
    key = f"{pkg}/{full}"
    if key in _types:
        return _types[key]
    ann = {}
    for line in msg_file(pkg, full).read_text().splitlines():
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        if re.match(r"^\S+\s+[A-Za-z_]\w*\s*=", line):
            continue  # a constant
        ty, name = line.split()[:2]
        m = re.fullmatch(r"([\w/]+)(<=\d+)?(\[(<=)?(\d*)\])?", ty)
        base, _, arr, bounded, n = m.groups()
        if base in PRIMITIVES:
            elem = PRIMITIVES[base]
        else:
            p, b = base.split("/") if "/" in base else (pkg, base)
            elem = idl_type(p, b)
        if arr is None:
            ann[name] = elem
        elif n and not bounded:
            ann[name] = t.array[elem, int(n)]
        elif n:
            ann[name] = t.sequence[elem, int(n)]
        else:
            ann[name] = t.sequence[elem]
    if not ann:
        ann["structure_needs_at_least_one_member"] = t.uint8
    cls = types.new_class(full, (IdlStruct,), {"typename": f"{pkg}::msg::dds_::{full}_"},
                          lambda ns: ns.update({"__annotations__": ann}))
    cls = dataclasses.dataclass(annotations.final(cls))
    _types[key] = cls
    return cls


def default(cls):
    """An instance with zero/empty values everywhere."""
    vals = {}
    for f in dataclasses.fields(cls):
        ty = f.type
        if isinstance(ty, type) and issubclass(ty, IdlStruct):
            vals[f.name] = default(ty)
        elif ty is str:
            vals[f.name] = ""
        elif ty is bool:
            vals[f.name] = False
        elif "sequence" in repr(ty) or "array" in repr(ty):
            vals[f.name] = []
        elif "float" in repr(ty):
            vals[f.name] = 0.0
        else:
            vals[f.name] = 0
    return cls(**vals)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--node", required=True)
    ap.add_argument("--domain", type=int, default=int(os.environ.get("DUCTILE_TEST_DOMAIN", "74")))
    args = ap.parse_args()
    ns = f"cyclone_peer_{os.getpid()}"
    with socket.socket() as sock:  # a free TCP port for the live view
        sock.bind(("127.0.0.1", 0))
        live_port = sock.getsockname()[1]
    fqn = f"/{ns}/ductile"
    env = dict(os.environ, ROS_DOMAIN_ID=str(args.domain), RUST_LOG="warn")
    tmp = tempfile.mkdtemp(prefix="ductile_peer_")
    bag = os.path.join(tmp, "session")
    node = subprocess.Popen(
        [args.node, "--ros-args", "-r", f"__ns:=/{ns}",
         "-p", "gravity:=[0.0, 0.0, 0.0]", "-p", "damping.mass:=30.0", "-p", "publish_rate:=100.0",
         "-p", f"record:={bag}", "-p", f"foxglove_port:={live_port}"],
        env=env)
    try:
        seen = run(args.domain, fqn, live_port)
    finally:
        stop(node)
    check_recording(bag, fqn, seen)
    print("cyclone peer: all checks passed")


def check_recording(bag, fqn, seen):
    sys.path.insert(0, str(pathlib.Path(__file__).parent))
    import read_bag
    summary, messages = read_bag.read(bag)
    forces = [m for _, m in messages.get(f"{fqn}/applied_force", [])]
    pushed = [f for f in forces if f.id == 5 and f.force.y == 0.5 and f.radius == 0.03]
    nan = [f for f in forces if f.id == 6 and math.isnan(f.force.x)]
    if len(pushed) != 1 or len(nan) != 1:
        fail(f"recorded forces: {[(f.id, f.force.x, f.force.y) for f in forces]}")
    stamp, positions = seen
    meshes = [m for _, m in messages[f"{fqn}/mesh"]
              if (m.header.stamp.sec, m.header.stamp.nanosec) == stamp]
    if len(meshes) != 1 or list(meshes[0].positions) != positions:
        fail(f"the mesh received at {stamp} is not in the recording ({len(meshes)} with its stamp)")
    for topic in (f"{fqn}/stress_markers", "/diagnostics"):
        if summary.get(topic, {}).get("count", 0) == 0:
            fail(f"nothing recorded on {topic}")
    print(f"cyclone peer: recording holds {sum(t['count'] for t in summary.values())} messages, "
          "read alike by mcap-ros2-support and rosbags, type hashes as rosbags computes them")


def check_live_view(port, fqn, rest, tip_dy, diag_values):
    """The node's Foxglove WebSocket server: advertises its topics with their ros2msg schemas,
    and a subscriber to ~/mesh gets CDR that rosbags decodes from the advertised schema, with
    the beam as it is now (pushed, not at rest)."""
    import json
    import struct
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore
    from websockets.sync.client import connect
    with connect(f"ws://127.0.0.1:{port}", subprotocols=["foxglove.sdk.v1"], open_timeout=10) as ws:
        channels = {}
        end = time.time() + 10
        while time.time() < end and f"{fqn}/mesh" not in channels:
            m = ws.recv(timeout=10)
            if isinstance(m, str) and json.loads(m)["op"] == "advertise":
                channels.update({c["topic"]: c for c in json.loads(m)["channels"]})
        for topic in (f"{fqn}/mesh", f"{fqn}/stress_markers", "/diagnostics", f"{fqn}/applied_force"):
            c = channels.get(topic)
            if c is None or c["encoding"] != "cdr" or c["schemaEncoding"] != "ros2msg":
                fail(f"live view: {topic} advertised as {c}")
        mesh = channels[f"{fqn}/mesh"]
        store = get_typestore(Stores.EMPTY)
        parts = mesh["schema"].split("=" * 80 + "\n")
        add = get_types_from_msg(parts[0], mesh["schemaName"])
        for part in parts[1:]:
            head, body = part.split("\n", 1)
            add.update(get_types_from_msg(body, head.removeprefix("MSG: ")))
        store.register(add)
        ws.send(json.dumps({"op": "subscribe", "subscriptions": [{"id": 7, "channelId": mesh["id"]}]}))
        while True:
            m = ws.recv(timeout=10)
            if isinstance(m, bytes) and m[0] == 1:
                sub, stamp = struct.unpack_from("<IQ", m, 1)
                if sub != 7:
                    fail(f"live view: a message for subscription {sub}")
                msg = store.deserialize_cdr(m[13:], mesh["schemaName"])
                break
    if len(msg.positions) != len(rest.positions) or abs(tip_dy(msg) - tip_dy(rest)) < 1e-4:
        fail(f"live view: mesh of {len(msg.positions) // 3} vertices, tip moved {tip_dy(msg)} m")
    print(f"cyclone peer: live view (Foxglove WebSocket) advertised {len(channels)} channels; a mesh at "
          f"t = {stamp * 1e-9:.3f} s decoded from its schema, tip moved {tip_dy(msg) * 1e3:.3f} mm")

    # A client that subscribes to the meshes and markers (~2 MB/s) and then reads nothing: its
    # queue fills and drops, and the simulation keeps its pace (real-time factor 1 requested;
    # 0.8 leaves room for this machine's load).
    stalled = connect(f"ws://127.0.0.1:{port}", subprotocols=["foxglove.sdk.v1"], open_timeout=10)
    subs = [{"id": i, "channelId": channels[f"{fqn}/{t}"]["id"]} for i, t in enumerate(("mesh", "stress_markers"))]
    stalled.send(json.dumps({"op": "subscribe", "subscriptions": subs}))

    def latest_rtf():
        # The last report on /diagnostics: its real-time factor over the second before it.
        end, last = time.time() + 5, None
        while time.time() < end and last is None:
            for v in iter(diag_values, None):
                last = v
            time.sleep(0.05)
        if last is None:
            fail("no /diagnostics")
        return float(last["real_time_factor"])

    latest_rtf()  # what was queued before the stall
    time.sleep(3.0)
    first = latest_rtf()
    time.sleep(1.1)
    rtf = min(first, latest_rtf())
    stalled.close()
    if rtf < 0.8:
        fail(f"with a stalled live-view client the real-time factor fell to {rtf:.2f}")
    print(f"cyclone peer: with a stalled live-view client subscribed to the meshes, real-time factor {rtf:.2f}")


def run(domain, fqn, live_port):
    Mesh = idl_type("ductile_msgs", "DeformedMesh")
    Force = idl_type("ductile_msgs", "AppliedForce")
    Gripper = idl_type("ductile_msgs", "GripperState")
    Collider = idl_type("ductile_msgs", "Collider")
    MarkerArray = idl_type("visualization_msgs", "MarkerArray")
    DiagArray = idl_type("diagnostic_msgs", "DiagnosticArray")
    ContactState = idl_type("ductile_msgs", "ContactState")
    Point = idl_type("geometry_msgs", "Point")
    Vector3 = idl_type("geometry_msgs", "Vector3")

    dp = DomainParticipant(domain)

    def reader(name, ty, depth):
        return dds_reader(dp, name, ty, depth)

    def writer(name, ty, depth):
        return dds_writer(dp, name, ty, depth)

    meshes = reader(f"{fqn}/mesh", Mesh, 1)
    markers = reader(f"{fqn}/stress_markers", MarkerArray, 1)
    diags = reader("/diagnostics", DiagArray, 10)
    contacts = reader(f"{fqn}/contacts", ContactState, 10)
    forces = writer(f"{fqn}/applied_force", Force, 100)
    grippers = writer(f"{fqn}/gripper", Gripper, 10)

    def take_last(r):
        s = r.take(N=100)
        return s[-1] if s else None

    def diag_values():
        for d in diags.take(N=100):
            for s in d.status:
                if s.hardware_id == fqn:
                    return {kv.key: kv.value for kv in s.values}
        return None

    rest = wait("a first mesh", lambda: take_last(meshes))
    n = len(rest.positions) // 3
    if (n, len(rest.tets), len(rest.von_mises)) != (304, 4 * 972, 304):
        fail(f"mesh layout: {n} vertices, {len(rest.tets)} tet indices, {len(rest.von_mises)} stresses")
    if rest.header.frame_id != "world" or len(rest.surface_triangles) % 3:
        fail("mesh header or surface")
    tip = [v for v in range(n) if abs(rest.positions[3 * v] - 0.3) < 1e-6]

    def tip_dy(m):
        return sum(m.positions[3 * v + 1] - rest.positions[3 * v + 1] for v in tip) / len(tip)

    # The node's subscriptions must have matched before a volatile message is sent.
    wait("the node's force and gripper subscriptions",
         lambda: True if forces.get_matched_subscriptions() and grippers.get_matched_subscriptions() else None)

    c = default(Collider)
    c.name = "finger"
    c.shape.type = 1  # BOX
    c.shape.dimensions = [0.02, 0.02, 0.06]
    c.pose.position.x, c.pose.position.z = 0.15, 0.6
    c.pose.orientation.w = 1.0
    c.friction = 0.8
    g = default(Gripper)
    g.colliders = [c]
    grippers.write(g)
    wait("diagnostics counting the collider", lambda: (lambda v: v if v and v["colliders"] == "1" else None)(diag_values()))

    f = default(Force)
    f.id, f.vertex, f.radius = 5, -1, 0.03
    f.point = Point(x=0.3, y=0.0, z=0.525)
    f.force = Vector3(x=0.0, y=0.5, z=0.0)
    forces.write(f)
    moved = wait("the mesh to move along +y", lambda: (lambda m: m if m and tip_dy(m) > 2e-3 else None)(take_last(meshes)))
    dy = tip_dy(moved)
    dz = sum(moved.positions[3 * v + 2] - rest.positions[3 * v + 2] for v in tip) / len(tip)
    if abs(dz) > 0.05 * dy:
        fail(f"the tip moved off the push direction: dy {dy}, dz {dz}")
    if not all(math.isfinite(x) for x in moved.positions + moved.von_mises):
        fail("non-finite values in the mesh")
    if max(moved.von_mises) <= 0.0:
        fail("a bent beam must carry stress")

    bad = default(Force)
    bad.id, bad.vertex = 6, 10
    bad.force = Vector3(x=math.nan, y=0.0, z=0.0)
    forces.write(bad)
    v = wait("the NaN force to be rejected",
             lambda: (lambda v: v if v and v["rejected_applied_force"] == "1" else None)(diag_values()))
    if not v["last_rejection"].startswith("applied_force: force"):
        fail(f"last rejection: {v['last_rejection']}")
    for key in ("step_time_median_ms", "cg_iterations_mean", "real_time_factor", "kinetic_energy_J"):
        if not math.isfinite(float(v[key])):
            fail(f"diagnostics {key} = {v[key]}")
    if v.get("preconditioner") != "block_jacobi" or v.get("preconditioner_factored_steps") != "0":
        fail(f"diagnostics preconditioner {v.get('preconditioner')!r}, "
             f"factored steps {v.get('preconditioner_factored_steps')!r}")

    ma = wait("stress markers", lambda: take_last(markers))
    m = ma.markers[0]
    if m.type != 11 or m.header.frame_id != "world":
        fail(f"marker type {m.type} in frame '{m.header.frame_id}'")
    if len(m.points) != len(rest.surface_triangles) or len(m.colors) != len(m.points):
        fail(f"{len(m.points)} marker points, {len(m.colors)} colours for {len(rest.surface_triangles)} corners")
    if any(col.a != 1.0 for col in m.colors):
        fail("marker colours must be opaque")
    # The finger, 6 cm tall, lowered to 2.5 cm below the unloaded beam's top face (z = 0.55 m) at
    # x = 0.15 m, where the beam sags ~1.7 cm under gravity.
    # It moves there in 0.5 s of simulation time (a waypoint stamped ahead of the node's time).
    now = wait("a mesh", lambda: take_last(meshes)).header.stamp
    c.pose.position.z = 0.55 + 0.03 - 0.025
    g.header.stamp.sec, g.header.stamp.nanosec = now.sec + (now.nanosec + 500_000_000) // 10**9, \
        (now.nanosec + 500_000_000) % 10**9
    grippers.write(g)

    def pressed():
        for s in contacts.take(N=100):
            k = s.colliders[0] if s.colliders else None
            if k and k.name == "finger" and k.contact_count > 0 and k.wrench.force.z > 0.5:
                return k
        return None

    k = wait("~/contacts with the beam pushing the finger up", pressed)
    if not (0.0 < k.max_penetration < 0.025) or not all(
            math.isfinite(x) for x in (k.wrench.force.x, k.wrench.force.y, k.wrench.torque.x)):
        fail(f"contact: penetration {k.max_penetration}, wrench {k.wrench}")
    print(f"cyclone peer: tip moved {dy * 1e3:.3f} mm along +y; {len(m.points) // 3} marker triangles; "
          f"finger pressed with {k.wrench.force.z:.2f} N at {k.contact_count} contact points")

    check_live_view(live_port, fqn, rest, tip_dy, diag_values)

    # The services as rmw_cyclonedds_cpp calls them. A reply larger than one RTPS fragment
    # (~1,270 bytes on a 1,400-byte MTU) carries its related-sample identity as inline QoS in
    # every DATA_FRAG; it used to be written one byte off, so Cyclone dropped it ("parameter
    # length 6144 out of bounds") and later replies stalled.
    call = services(dp, fqn, {name: (service_type(f"{ty}_Request_", **req), service_type(f"{ty}_Response_", **resp))
                              for name, (ty, req, resp) in SERVICES.items()}, 0x0123456789ABCDEF)

    def set_parameters(names, value):
        got = call("set_parameters", parameters=[Parameter(nm, value) for nm in names])
        return got, len(got.serialize())

    double = lambda x: ParameterValue(3, False, 0, x, "", [], [], [], [], [])  # noqa: E731
    got, big = set_parameters([f"no_such_parameter_{i}" for i in range(200)], double(1.0))
    if len(got.results) != 200 or any(r.successful or f"no_such_parameter_{i}" not in r.reason
                                        for i, r in enumerate(got.results)):
        fail(f"set_parameters of 200 unknown names: {got.results[:3]} ...")
    got, small = set_parameters(["publish_rate"], double(50.0))
    if not got.results[0].successful:
        fail(f"set publish_rate: {got.results[0]}")
    got = call("get_parameters", names=["publish_rate", "material.youngs_modulus"])
    if [v.double_value for v in got.values] != [50.0, 1.0e6] or {v.type for v in got.values} != {3}:
        fail(f"get_parameters: {got.values}")
    if list(call("get_parameter_types", names=["publish_rate", "paused"]).types) != [3, 1]:
        fail("get_parameter_types")
    atomic = call("set_parameters_atomically", parameters=[Parameter("publish_rate", double(60.0)),
                                                           Parameter("no_such_parameter", double(1.0))])
    if atomic.result.successful or call("get_parameters", names=["publish_rate"]).values[0].double_value != 50.0:
        fail(f"set_parameters_atomically with one unknown name changed something: {atomic.result}")
    names = call("list_parameters", prefixes=[], depth=0).result.names
    if "material.youngs_modulus" not in names or "publish_rate" not in names:
        fail(f"list_parameters: {names[:5]} ... ({len(names)})")
    d = call("describe_parameters", names=["material.youngs_modulus"]).descriptors[0]
    if d.name != "material.youngs_modulus" or d.read_only or d.floating_point_range[0].to_value != 1e13:
        fail(f"describe_parameters: {d}")
    if call("pause", data=True).message != "paused":
        fail("pause")
    paused = call("get_parameters", names=["paused"]).values[0]
    if not paused.bool_value or call("pause", data=False).message != "running":
        fail(f"pause then resume: {paused}")
    reset = call("reset", structure_needs_at_least_one_member=0)
    if not reset.success or not reset.message.startswith("back to the rest shape"):
        fail(f"reset: {reset}")
    print(f"cyclone peer: all 8 services called as rmw_cyclonedds frames them (header, reply matched); "
          f"set_parameters replies of {big} bytes (200 results) and {small} bytes")
    return (moved.header.stamp.sec, moved.header.stamp.nanosec), list(moved.positions)


if __name__ == "__main__":
    main()
