#!/usr/bin/env python3
"""Installs ductile the ways a ROS 2 user does, with the real tools, and checks each:

  1. both package.xml files parse and validate with catkin_pkg (what colcon and rosdep read),
     and every dependency they name is a ROS 2 Jazzy package (or ductile_msgs);
  2. `colcon build` (colcon-core with colcon-cargo and colcon-ros-cargo, cargo-ament-build) of
     a workspace holding this repository installs the binary at lib/ductile/ductile, config/,
     data/ and launch/ under share/ductile/, package.xml, and the ament index marker; the build
     reuses the repository's target/ (its build folder is a link to it) and feature set;
  3. the installed binary prints its version and runs its built-in scene from
     install/share/ductile/config/default.yaml;
  4. each launch file is read by the matching parser available (XML: ElementTree; YAML: PyYAML;
     Python: imported against stand-ins of launch, launch_ros and ament_index_python that
     record its actions), and the node it describes is started from the installed tree with
     exactly its name, namespace and parameter file, as ros2 launch passes them;
  5. a parameter file for another node is ignored (as rcl ignores it), a malformed one stops
     the node naming the file and the line;
  6. `cargo install --path .` puts a binary that runs the built-in scene and reads a
     parameter file named by path.

What only a real ROS 2 install shows (ros2 run and ros2 launch themselves, ductile_msgs built
by ament_cmake and rosidl) is said in the README.

usage: check_install.py --repo DIR --features sros2
"""

import argparse
import os
import pathlib
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import xml.etree.ElementTree as ET

import yaml
from catkin_pkg.package import parse_package

# The ROS 2 Jazzy packages the package.xml files may name (ros2/rosdistro jazzy/distribution.yaml).
JAZZY = {
    "ament_cmake", "ament_cargo", "builtin_interfaces", "geometry_msgs", "shape_msgs", "std_msgs",
    "rosidl_default_generators", "rosidl_default_runtime", "rosidl_interface_packages",
    "tf2_msgs", "visualization_msgs", "diagnostic_msgs", "sensor_msgs", "rosgraph_msgs",
}


def fail(msg):
    print(f"FAIL: {msg}", file=sys.stderr)
    sys.exit(1)


def check_packages(repo):
    for where, name, build_type in [(repo, "ductile", "ament_cargo"), (repo / "msg", "ductile_msgs", "ament_cmake")]:
        warnings = []
        pkg = parse_package(str(where), warnings=warnings)  # validates, raising InvalidPackage
        if warnings:
            fail(f"{where}/package.xml: {warnings}")
        if pkg.name != name or pkg.package_format != 3 or pkg.get_build_type() != build_type:
            fail(f"{where}/package.xml: {pkg.name}, format {pkg.package_format}, {pkg.get_build_type()}")
        deps = sorted({d.name for d in pkg.build_depends + pkg.buildtool_depends + pkg.exec_depends
                       + pkg.build_export_depends + pkg.test_depends} | {g.name for g in pkg.member_of_groups})
        unknown = [d for d in deps if d not in JAZZY and d != "ductile_msgs"]
        if unknown:
            fail(f"{where}/package.xml names packages that are not ROS 2 Jazzy's: {unknown}")
        rel = (where / "package.xml").relative_to(repo)
        print(f"install: {rel} is a valid format 3 {build_type} package; it names {', '.join(deps)}")


def colcon_build(repo, ws, features):
    (ws / "build").mkdir(parents=True)
    # colcon-ros-cargo builds with --target-dir build/ductile: the repository's own target/.
    (ws / "build" / "ductile").symlink_to(repo / "target")
    args = ["colcon", "build", "--base-paths", str(repo), "--packages-select", "ductile",
            "--cargo-args", "--release", "--locked", "--features", features]
    r = subprocess.run(args, cwd=ws, capture_output=True, text=True)
    if r.returncode != 0:
        fail(f"colcon build: {r.stdout[-3000:]}\n{r.stderr[-3000:]}")
    install = ws / "install" / "ductile"
    for rel in ["lib/ductile/ductile", "share/ductile/package.xml", "share/ductile/config/default.yaml",
                "share/ductile/config/robot_demo.yaml", "share/ductile/data/robots/two_finger_gripper.urdf",
                "share/ductile/data/surfaces/l_finger.stl", "share/ductile/launch/ductile.launch.py",
                "share/ament_index/resource_index/packages/ductile"]:
        if not (install / rel).exists():
            fail(f"colcon build installed no {rel}")
    if not os.access(install / "lib/ductile/ductile", os.X_OK):
        fail("lib/ductile/ductile is not executable")
    print("install: colcon build put lib/ductile/ductile, share/ductile/{config,data,launch}, package.xml "
          "and the ament index marker in place")
    return install


def start(binary, ros_args, env, expect, seconds=2.0):
    """Runs the node for a while; the log must say `expect` (its full name and domain), and
    SIGINT must stop it cleanly."""
    p = subprocess.Popen([str(binary), "--ros-args", *ros_args], env=env, stdout=subprocess.PIPE,
                         stderr=subprocess.STDOUT, text=True)
    time.sleep(seconds)
    p.send_signal(signal.SIGINT)
    try:
        out, _ = p.communicate(timeout=20)
    except subprocess.TimeoutExpired:
        p.kill()
        fail(f"{binary} {ros_args} did not stop on SIGINT")
    if p.returncode != 0 or expect not in out:
        fail(f"{binary} {ros_args}: exit {p.returncode}; no '{expect}' in:\n{out[-2000:]}")
    return out


def node_command(node, share):
    """The ROS arguments ros2 launch passes for a node: its name, namespace and parameter files."""
    ns = node.get("namespace") or ""
    args = ["-r", f"__node:={node['name']}"]
    if ns:
        args += ["-r", f"__ns:=/{ns.strip('/')}"]
    for f in node["params"]:
        args += ["--params-file", f.replace("$(find-pkg-share ductile)", str(share))]
    fqn = f"/{ns.strip('/')}/{node['name']}" if ns.strip("/") else f"/{node['name']}"
    return args, fqn


def launch_nodes(path, share, env):
    """What the launch file at `path` starts: [{name, namespace, params}], read by its parser."""
    if path.suffix == ".xml":
        root = ET.parse(path).getroot()
        if root.tag != "launch":
            fail(f"{path}: root <{root.tag}>")
        return [{"pkg": n.get("pkg"), "exec": n.get("exec"), "name": n.get("name"), "namespace": n.get("namespace"),
                 "params": [p.get("from") for p in n.findall("param")]} for n in root.findall("node")]
    if path.suffix == ".yaml":
        doc = yaml.safe_load(path.read_text())
        return [{"pkg": a["node"]["pkg"], "exec": a["node"]["exec"], "name": a["node"]["name"],
                 "namespace": a["node"].get("namespace"), "params": [p["from"] for p in a["node"].get("param", [])]}
                for a in doc["launch"] if "node" in a]
    stubs = str(pathlib.Path(__file__).parent / "stubs")
    probe = ("import importlib.util, json, sys\n"
             f"spec = importlib.util.spec_from_file_location('l', {str(path)!r})\n"
             "m = importlib.util.module_from_spec(spec); spec.loader.exec_module(m)\n"
             "d = m.generate_launch_description()\n"
             "print(json.dumps([a.kwargs for a in d.actions]))\n")
    r = subprocess.run([sys.executable, "-c", probe], env=dict(env, PYTHONPATH=stubs), capture_output=True, text=True)
    if r.returncode != 0:
        fail(f"{path}: {r.stderr[-2000:]}")
    import json
    return [{"pkg": k["package"], "exec": k["executable"], "name": k["name"], "namespace": k.get("namespace"),
             "params": list(k.get("parameters", []))} for k in json.loads(r.stdout)]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repo", required=True)
    ap.add_argument("--features", default="sros2")
    ap.add_argument("--domain", type=int, default=int(os.environ.get("DUCTILE_TEST_DOMAIN", "74")) + 3)
    args = ap.parse_args()
    repo = pathlib.Path(args.repo).resolve()
    check_packages(repo)
    tmp = pathlib.Path(tempfile.mkdtemp(prefix="ductile_install_"))
    try:
        install = colcon_build(repo, tmp / "ws", args.features)
        binary = install / "lib/ductile/ductile"
        env = dict(os.environ, ROS_DOMAIN_ID=str(args.domain), RUST_LOG="info",
                   AMENT_PREFIX_PATH=str(install))
        v = subprocess.run([str(binary), "--version"], capture_output=True, text=True)
        if v.returncode != 0 or not v.stdout.startswith("ductile "):
            fail(f"--version: {v.stdout} {v.stderr}")
        share = install / "share/ductile"
        start(binary, ["--params-file", str(share / "config/default.yaml")], env, f"/ductile on ROS domain {args.domain}")
        print(f"install: the installed {v.stdout.strip()} ran its built-in scene from share/ductile/config/default.yaml")
        for f in sorted((share / "launch").iterdir()):
            nodes = launch_nodes(f, share, env)
            if len(nodes) != 1 or nodes[0]["pkg"] != "ductile" or nodes[0]["exec"] != "ductile" or not nodes[0]["params"]:
                fail(f"{f.name}: {nodes}")
            ros_args, fqn = node_command(nodes[0], share)
            start(binary, ros_args, env, f"{fqn} on ROS domain {args.domain}")
            print(f"install: {f.name} starts {fqn} with {pathlib.Path(nodes[0]['params'][0]).name}: started from the installed tree")
        # Parameter files as ros2 launch writes them: one for another node is ignored, as rcl
        # ignores it; a malformed one stops the node, naming the file and the line.
        other = tmp / "launch_params_other.yaml"
        other.write_text("/camera_driver:\n  ros__parameters:\n    exposure: 3\n")
        start(binary, ["--params-file", str(other)], env, f"/ductile on ROS domain {args.domain}")
        bad = tmp / "launch_params_bad.yaml"
        bad.write_text("/**:\n  ros__parameters:\n    use_sim_time: [true\n")
        r = subprocess.run([str(binary), "--ros-args", "--params-file", str(bad)], env=env,
                           capture_output=True, text=True, timeout=30)
        if r.returncode == 0 or str(bad) not in r.stderr or "line 3" not in r.stderr:
            fail(f"a malformed parameter file: exit {r.returncode}, {r.stderr[-500:]}")
        print(f"install: a parameter file for another node is ignored; a malformed one stops the node: "
              f"{r.stderr.strip().splitlines()[-1][:120]}")
        # cargo install, into a root of its own, reusing target/ and the feature set.
        root = tmp / "cargo-root"
        r = subprocess.run(["cargo", "install", "--path", str(repo), "--locked", "--features", args.features,
                            "--target-dir", str(repo / "target"), "--root", str(root), "--bin", "ductile"],
                           capture_output=True, text=True)
        if r.returncode != 0:
            fail(f"cargo install: {r.stderr[-3000:]}")
        installed = root / "bin/ductile"
        start(installed, ["--params-file", str(repo / "config/grasp_demo.yaml")], dict(env, AMENT_PREFIX_PATH=""),
              f"/ductile on ROS domain {args.domain}")
        print("install: cargo install --path . gave a binary that runs a parameter file named by path")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    print("install: all checks passed")


if __name__ == "__main__":
    main()
