#!/usr/bin/env python3
"""A robot stack played with Eclipse Cyclone DDS, as robot_state_publisher and a controller
would be: the node builds its colliders from the robot's URDF and moves them with TF.

The peer plays robot_state_publisher for the two-finger gripper of data/robots/ (QoS as it
sets them: /robot_description reliable + transient local, depth 1; /tf_static reliable +
transient local; /tf reliable + volatile, depth 100; stamps in wall-clock ROS time, the node
running with `clock: wall`), on topics remapped into its own namespace (`-r /tf:=...`), and
  1. publishes a first URDF (one box finger) before the node starts: the node takes it as a
     late joiner (transient local) and reports one robot collider;
  2. publishes the demo URDF after the node started: three colliders replace it;
  3. streams the reach-close-lift-carry path at 100 Hz: the block rises with the fingers, and
     each finger link reports its wrench in ~/contacts (squeezed from both sides);
  4. sends a gripper pose in a frame nobody publishes: held for tf.wait, then refused and
     counted; and a force stamped 60 s in the past: refused at once as an extrapolation;
  5. publishes a URDF whose mesh does not exist: refused, and the three colliders stay;
  6. calls ~/attach as rmw_cyclonedds frames it: the block's middle held by the hand frame,
     which then moves back 2 cm: the held vertices keep within 1 mm of their places, and the
     attachment's wrench is in ~/contacts; then ~/detach frees them;
  7. stops the node, replays its recording with `ductile replay` and finds the last mesh the
     node published among the replayed ones, bit for bit.

usage: cyclone_robot.py --node target/release/ductile [--domain N]
"""

import argparse
import os
import pathlib
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, str(pathlib.Path(__file__).parent))
from cyclone_peer import default, idl_type, service_type  # noqa: E402
from dds_peer import fail, reader as dds_reader, services, stop, wait, writer as dds_writer  # noqa: E402
import cyclonedds.idl.types as idl_t  # noqa: E402

from cyclonedds.domain import DomainParticipant  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parents[2]
URDF = (ROOT / "data/robots/two_finger_gripper.urdf").read_text()
# The first URDF: the hand with its left finger only.
FIRST_URDF = """<?xml version="1.0"?><robot name="one_finger"><link name="hand"/>
<link name="left_finger"><collision><geometry><box size="0.02 0.03 0.03"/></geometry></collision></link>
</robot>"""
LEFT_HALF, RIGHT_HALF = 0.01, 0.008325  # ductile::robot::demo


def ramp(t, t0, t1):
    return min(max((t - t0) / (t1 - t0), 0.0), 1.0)


def joints_at(t):
    """The demo path (ductile::robot::demo::joints_at): (parent, child, xyz) of each joint."""
    z = 0.12 - 0.10 * ramp(t, 0.0, 1.0) + 0.05 * ramp(t, 1.5, 2.5)
    y = 0.05 * ramp(t, 2.5, 3.5)
    gap = 0.07 - 0.0206 * ramp(t, 1.0, 1.5)
    return [("world", "hand", (0.0, y, z)),
            ("hand", "left_finger", (-(0.5 * gap + LEFT_HALF), 0.0, 0.0)),
            ("hand", "right_finger", (0.5 * gap + RIGHT_HALF, 0.0, 0.0))]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--node", required=True)
    ap.add_argument("--domain", type=int, default=int(os.environ.get("DUCTILE_TEST_DOMAIN", "74")))
    args = ap.parse_args()
    ns = f"robot_peer_{os.getpid()}"
    fqn = f"/{ns}/ductile"
    tmp = tempfile.mkdtemp(prefix="ductile_robot_")
    bag = os.path.join(tmp, "session")

    String = idl_type("std_msgs", "String")
    TFMessage = idl_type("tf2_msgs", "TFMessage")
    TransformStamped = idl_type("geometry_msgs", "TransformStamped")
    Mesh = idl_type("ductile_msgs", "DeformedMesh")
    ContactState = idl_type("ductile_msgs", "ContactState")
    DiagArray = idl_type("diagnostic_msgs", "DiagnosticArray")
    Gripper = idl_type("ductile_msgs", "GripperState")
    Collider = idl_type("ductile_msgs", "Collider")
    Force = idl_type("ductile_msgs", "AppliedForce")

    dp = DomainParticipant(args.domain)

    def writer(name, ty, depth, durable=False):
        return dds_writer(dp, name, ty, depth, durable)

    def reader(name, ty, depth):
        return dds_reader(dp, name, ty, depth)

    description = writer(f"/{ns}/robot_description", String, 1, durable=True)
    tf_static = writer(f"/{ns}/tf_static", TFMessage, 1, durable=True)
    tf = writer(f"/{ns}/tf", TFMessage, 100)
    grippers = writer(f"{fqn}/gripper", Gripper, 10)
    forces = writer(f"{fqn}/applied_force", Force, 100)
    meshes = reader(f"{fqn}/mesh", Mesh, 1)
    contacts = reader(f"{fqn}/contacts", ContactState, 10)
    diags = reader("/diagnostics", DiagArray, 10)

    def now_ns():
        return time.time_ns()

    def stamp(ns_, header):
        header.stamp.sec, header.stamp.nanosec = divmod(ns_, 1_000_000_000)

    def transform(parent, child, xyz, ns_):
        m = default(TransformStamped)
        stamp(ns_, m.header)
        m.header.frame_id, m.child_frame_id = parent, child
        m.transform.translation.x, m.transform.translation.y, m.transform.translation.z = xyz
        m.transform.rotation.w = 1.0
        return m

    last_diag = {}

    def diag():
        for d in diags.take(N=100):
            for s in d.status:
                if s.hardware_id == fqn:
                    last_diag.clear()
                    last_diag.update({kv.key: kv.value for kv in s.values})
        return last_diag or None

    def diag_when(what, ok, timeout=30.0):
        return wait(what, lambda: dict(last_diag) if diag() and ok(last_diag) else None, timeout)

    # 1. A URDF before the node starts, and the palm's fixed joint.
    first = default(String)
    first.data = FIRST_URDF
    description.write(first)
    tf_static.write(TFMessage(transforms=[transform("hand", "palm", (0.0, 0.0, 0.03), now_ns())]))
    env = dict(os.environ, ROS_DOMAIN_ID=str(args.domain), RUST_LOG="warn")
    node = subprocess.Popen(
        [args.node, "--ros-args", "--params-file", str(ROOT / "config/robot_demo.yaml"), "-r", f"__ns:=/{ns}",
         "-r", f"/tf:=/{ns}/tf", "-r", f"/tf_static:=/{ns}/tf_static",
         "-p", f"robot.description_topic:=/{ns}/robot_description", "-p", "publish_rate:=100.0",
         "-p", f"record:={bag}"],
        env=env)
    seen = seen_after = None
    try:
        diag_when("the first URDF (one collider)", lambda d: d.get("robot_colliders") == "1")
        print("cyclone robot: the URDF published before the node started was taken (1 collider)")
        # 2. The demo URDF after the start replaces it.
        full = default(String)
        full.data = URDF
        description.write(full)
        diag_when("the demo URDF (three colliders)", lambda d: d.get("robot_colliders") == "3")
        rest = wait("a mesh", lambda: (meshes.take(N=10) or [None])[-1])

        def mean(m, k):
            n = len(m.positions) // 3
            return sum(m.positions[3 * v + k] for v in range(n)) / n

        z0 = mean(rest, 2)
        # 3. The path at 100 Hz, wall-clock stamps.
        start = time.time()
        last_mesh, last_contacts = rest, None
        tick = start
        while time.time() - start < 4.5:
            t = time.time() - start
            tf.write(TFMessage(transforms=[transform(p, c, xyz, now_ns()) for p, c, xyz in joints_at(t)]))
            for m in meshes.take(N=10):
                last_mesh = m
            for c in contacts.take(N=10):
                last_contacts = c
            tick += 0.01
            time.sleep(max(0.0, tick - time.time()))
        rise, carry = mean(last_mesh, 2) - z0, mean(last_mesh, 1)
        if not (0.040 < rise < 0.052 and 0.040 < carry < 0.052):
            d = diag() or {}
            keys = ["real_time_factor", "tf_delay_s", "tf_lagging_steps", "tf_worst_lag_s", "tf_last_problem",
                    "robot_colliders_without_transform", "received_tf", "lost_tf", "dropped_tf", "contact_vertices"]
            fail(f"the block rose {rise:.4f} m and went {carry:.4f} m along y (the hand: 0.05, 0.05); "
                 f"node: {dict((k, d.get(k)) for k in keys)}")
        if last_contacts is None:
            fail("no ~/contacts")
        by_name = {c.name: c for c in last_contacts.colliders}
        if set(by_name) != {"palm", "left_finger", "right_finger", "table"}:
            fail(f"~/contacts names {sorted(by_name)}")
        left, right = by_name["left_finger"], by_name["right_finger"]
        if not (left.contact_count > 0 and right.contact_count > 0
                and left.wrench.force.x < -0.1 and right.wrench.force.x > 0.1):
            fail(f"finger wrenches: left {left.wrench.force} n={left.contact_count}, "
                 f"right {right.wrench.force} n={right.contact_count}")
        weight = 0.05 * 0.04 * 0.04 * 1000.0 * 9.81
        fz = left.wrench.force.z + right.wrench.force.z
        if abs(-fz - weight) > 0.05 * weight:
            fail(f"the fingers carry {-fz:.4f} N of the block's {weight:.4f} N")
        print(f"cyclone robot: the block rose {rise * 1e3:.1f} mm and went {carry * 1e3:.1f} mm with the hand; "
              f"finger wrenches left {left.wrench.force.x:+.3f} N, right {right.wrench.force.x:+.3f} N along x, "
              f"carrying {-fz:.4f} N of {weight:.4f} N")
        seen = ((last_mesh.header.stamp.sec, last_mesh.header.stamp.nanosec), list(last_mesh.positions))
        # 4. A pose in a frame nobody publishes, and a force 60 s in the past.
        before = diag_when("diagnostics", lambda d: "rejected_gripper" in d)
        g = default(Gripper)
        g.header.frame_id = "no_such_frame"
        c = default(Collider)
        c.name, c.shape.type, c.shape.dimensions = "probe", 2, [0.01]
        c.pose.orientation.w, c.friction = 1.0, -1.0
        g.colliders = [c]
        grippers.write(g)
        d = diag_when("the unknown frame refused", lambda d: int(d["rejected_gripper"]) > int(before["rejected_gripper"]))
        if "no_such_frame" not in d["last_rejection"] or "tf.wait" not in d["last_rejection"]:
            fail(f"the refusal says: {d['last_rejection']}")
        f = default(Force)
        stamp(now_ns() - 60_000_000_000, f.header)
        f.header.frame_id, f.id, f.vertex, f.force.z = "hand", 9, -1, 1.0
        f.point.z, f.radius = 0.0, 0.05
        forces.write(f)
        d = diag_when("the extrapolation refused", lambda d: int(d["rejected_applied_force"]) > int(before["rejected_applied_force"]))
        if "past" not in d["last_rejection"]:
            fail(f"the refusal says: {d['last_rejection']}")
        print(f"cyclone robot: refused and counted: {d['last_rejection'][:110]}…")
        # 5. A URDF with a mesh that does not exist: refused; the colliders stay.
        bad = default(String)
        bad.data = URDF.replace("../data/surfaces/l_finger.stl", "package://no_such_package/finger.stl")
        description.write(bad)
        d = diag_when("the bad URDF refused", lambda d: d.get("rejected_robot_description") == "1")
        if d["robot_colliders"] != "3" or "no_such_package" not in d["last_rejection"]:
            fail(f"after the bad URDF: {d['robot_colliders']} colliders; {d['last_rejection']}")
        print("cyclone robot: a URDF with an unknown mesh was refused; the three colliders stayed")
        # 6. An attachment over the services, as rmw_cyclonedds_cpp calls them.
        Attachment = idl_type("ductile_msgs", "Attachment")
        svc = {"attach": (service_type("ductile_msgs::srv::dds_::Attach_Request_", attachment=Attachment),
                          service_type("ductile_msgs::srv::dds_::Attach_Response_", success=bool, message=str,
                                       vertices=idl_t.uint32)),
               "detach": (service_type("ductile_msgs::srv::dds_::Detach_Request_", **{"name": str}),
                          service_type("ductile_msgs::srv::dds_::Detach_Response_", success=bool, message=str))}
        call = services(dp, fqn, svc, 0x0FEDCBA987654321)

        a = default(Attachment)
        a.name, a.frame, a.region, a.dimensions = "middle", "hand", 1, [0.012]
        a.pose.orientation.w, a.damping = 1.0, -1.0
        got = call("attach", attachment=a)
        if not got.success or got.vertices == 0:
            fail(f"attach: {got.message}")
        held = got.vertices
        start, tick, worst = time.time(), time.time(), None
        while time.time() - start < 1.5:
            back = 0.02 * min((time.time() - start) / 1.0, 1.0)
            joints = joints_at(10.0)
            joints[0] = ("world", "hand", (0.0, 0.05 - back, joints[0][2][2]))
            tf.write(TFMessage(transforms=[transform(p, c, xyz, now_ns()) for p, c, xyz in joints]))
            for c in contacts.take(N=10):
                for e in c.colliders:
                    if e.name == "attachment/middle":
                        worst = max(worst or 0.0, e.max_penetration)
                        last_att = e
            tick += 0.01
            time.sleep(max(0.0, tick - time.time()))
        if worst is None or worst > 1e-3 or last_att.contact_count != held:
            fail(f"the attachment: held {held}, reported {None if worst is None else last_att.contact_count}, "
                 f"farthest from its place {worst}")
        got = call("detach", name="middle")
        if not got.success:
            fail(f"detach: {got.message}")
        end = time.time() + 0.3
        while time.time() < end:
            for m in meshes.take(N=10):
                after = m
            time.sleep(0.01)
        seen_after = list(after.positions)
        print(f"cyclone robot: ~/attach held {held} vertices to the hand as it moved 2 cm, all within "
              f"{worst * 1e3:.3f} mm of their places (wrench {last_att.wrench.force.y:+.3f} N along y); ~/detach freed them")
    finally:
        stop(node)
    # 6. The recording replays to the same meshes.
    out = os.path.join(tmp, "replayed")
    subprocess.run([args.node, "replay", bag, "--params-file", str(ROOT / "config/robot_demo.yaml"),
                    "-p", "publish_rate:=100.0", "--out", out, "--fast"], check=True, env=env)
    import read_bag
    _, messages = read_bag.read(out)
    stamp_, positions = seen
    # The replay's stamps are those of the same simulation time (the clock anchors are inputs).
    found = [m for _, m in messages[f"{fqn}/mesh"] if list(m.positions) == positions]
    if not found:
        fail("the mesh the node published after the carry is not among the replayed meshes")
    if not any(list(m.positions) == seen_after for _, m in messages[f"{fqn}/mesh"]):
        fail("the mesh the node published after the attachment is not among the replayed meshes")
    print(f"cyclone robot: the recording replays to the meshes the node published after the carry "
          f"(stamp {stamp_}) and after the attachment, bit for bit")
    print("cyclone robot: all checks passed")


if __name__ == "__main__":
    main()
