#!/usr/bin/env python3
"""Faults a deployment meets, played against the node binary with Eclipse Cyclone DDS and a
WebSocket client, each checked from outside the node:

  1. the node is paused (SIGSTOP, as Ctrl-Z, `docker pause` or a debugger do) for 1 s and
     continued: it then publishes new meshes, answers a service and reports `dds: running`
     on /diagnostics (its DDS threads once ended on the interrupted poll, for good);
  2. 50 live-view (Foxglove WebSocket) clients subscribe to the meshes and markers and stop
     reading: at most 8 are served, the rest refused and counted, messages dropped for the
     stalled ones are counted, and the node's memory stays within the live view's bound;
  3. at the highest rates in range (real_time_factor 0, publish_rate 1e4) a Cyclone reader of
     the meshes and markers is stopped (SIGSTOP: it acknowledges nothing): the node's memory
     stays bounded (each writer keeps its history's depth), and another reader still gets
     /diagnostics every second and new meshes.

usage: cyclone_faults.py --node target/release/ductile [--domain N]
"""

import argparse
import json
import os
import pathlib
import signal
import socket
import subprocess
import sys
import time

sys.path.insert(0, str(pathlib.Path(__file__).parent))
from dds_peer import fail, reader as dds_reader, services, stop, wait  # noqa: E402
from cyclone_peer import SERVICES, idl_type, service_type  # noqa: E402

# The live view's bounds (src/node/live.rs): clients served at once, bytes queued per client.
MAX_CLIENTS = 8
BACKLOG_BYTES = 4 << 20
MIB = 1 << 20


def rss(pid):
    """Resident memory of process `pid` [bytes]."""
    for line in pathlib.Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) * 1024
    fail(f"no VmRSS for process {pid}")


def slow_reader(domain, fqn):
    """Reads the meshes and markers reliably, says when matched, then reads one a second (the
    parent stops this process: then it acknowledges nothing at all)."""
    from cyclonedds.domain import DomainParticipant
    dp = DomainParticipant(domain)
    meshes = dds_reader(dp, f"{fqn}/mesh", idl_type("ductile_msgs", "DeformedMesh"), 1)
    markers = dds_reader(dp, f"{fqn}/stress_markers", idl_type("visualization_msgs", "MarkerArray"), 1)
    wait("a mesh and markers", lambda: True if meshes.take(N=1) and markers.take(N=1) else None)
    print("matched", flush=True)
    while True:
        time.sleep(1.0)
        meshes.take(N=1)
        markers.take(N=1)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--node")
    ap.add_argument("--domain", type=int, default=int(os.environ.get("DUCTILE_TEST_DOMAIN", "79")))
    ap.add_argument("--slow-reader", metavar="FQN")
    args = ap.parse_args()
    if args.slow_reader:
        return slow_reader(args.domain, args.slow_reader)
    ns = f"cyclone_faults_{os.getpid()}"
    fqn = f"/{ns}/ductile"
    with socket.socket() as sock:  # a free TCP port for the live view
        sock.bind(("127.0.0.1", 0))
        live_port = sock.getsockname()[1]
    env = dict(os.environ, ROS_DOMAIN_ID=str(args.domain), RUST_LOG="warn")
    node = subprocess.Popen(
        [args.node, "--ros-args", "-r", f"__ns:=/{ns}", "-p", f"foxglove_port:={live_port}"], env=env)
    try:
        run(node, args, fqn, live_port)
    finally:
        if node.poll() is None:
            os.kill(node.pid, signal.SIGCONT)
        stop(node)
    print("cyclone faults: all checks passed")


def run(node, args, fqn, live_port):
    from cyclonedds.domain import DomainParticipant
    Mesh = idl_type("ductile_msgs", "DeformedMesh")
    DiagArray = idl_type("diagnostic_msgs", "DiagnosticArray")
    dp = DomainParticipant(args.domain)
    meshes = dds_reader(dp, f"{fqn}/mesh", Mesh, 1)
    diags = dds_reader(dp, "/diagnostics", DiagArray, 10)
    call = services(dp, fqn, {name: (service_type(f"{ty}_Request_", **req), service_type(f"{ty}_Response_", **resp))
                              for name, (ty, req, resp) in SERVICES.items()
                              if name in ("get_parameters", "set_parameters")}, 0x0FEDCBA987654321)

    def stamp(m):
        return m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec

    def latest_mesh():
        s = meshes.take(N=100)
        return s[-1] if s else None

    def diag_values():
        last = None
        for d in diags.take(N=100):
            for s in d.status:
                if s.hardware_id == fqn:
                    last = {kv.key: kv.value for kv in s.values}
        return last

    # 1. Paused for 1 s, then continued.
    before = stamp(wait("a first mesh", latest_mesh))
    os.kill(node.pid, signal.SIGSTOP)
    time.sleep(1.0)
    os.kill(node.pid, signal.SIGCONT)
    after = wait("a mesh after the pause", lambda: (lambda m: m if m and stamp(m) > before + 0.5 else None)(latest_mesh()))
    got = call("get_parameters", names=["publish_rate"])
    if got.values[0].double_value != 30.0:
        fail(f"get_parameters after the pause: {got.values}")
    v = wait("/diagnostics after the pause", diag_values)
    if v["dds"] != "running":
        fail(f"after SIGSTOP/SIGCONT /diagnostics says dds: {v['dds']}")
    print(f"cyclone faults: paused 1 s and continued: meshes go on (t = {stamp(after):.2f} s), a service "
          f"answers, dds {v['dds']}")

    # 2. 50 stalled live-view clients.
    check_stalled_clients(node, live_port, fqn, diag_values)

    # 3. A stopped DDS reader at the highest rates.
    from cyclone_peer import Parameter, ParameterValue
    double = lambda x: ParameterValue(3, False, 0, x, "", [], [], [], [], [])  # noqa: E731
    r = call("set_parameters", parameters=[Parameter("real_time_factor", double(0.0)),
                                           Parameter("publish_rate", double(1e4))])
    if not all(x.successful for x in r.results):
        fail(f"set_parameters: {r.results}")
    reader = subprocess.Popen([sys.executable, __file__, "--domain", str(args.domain), "--slow-reader", fqn],
                              stdout=subprocess.PIPE, text=True)
    try:
        if reader.stdout.readline().strip() != "matched":
            fail("the slow reader never matched")
        os.kill(reader.pid, signal.SIGSTOP)
        base = rss(node.pid)
        gaps, last_diag, peak, seen = [], time.time(), base, 0
        end = time.time() + 10.0
        while time.time() < end:
            time.sleep(0.1)
            peak = max(peak, rss(node.pid))
            if diag_values() is not None:
                gaps.append(time.time() - last_diag)
                last_diag = time.time()
            seen += 1 if latest_mesh() else 0
        gaps.append(time.time() - last_diag)
    finally:
        os.kill(reader.pid, signal.SIGCONT)
        reader.kill()
        reader.wait()
    # Each writer keeps at most its history's depth (1 for the mesh and the markers): the
    # growth allowed is a few meshes and the allocator's slack, against 700-800 MB once.
    if peak - base > 64 * MIB:
        fail(f"with a stopped DDS reader the node grew {(peak - base) / MIB:.0f} MB in 10 s")
    # /diagnostics once a second; 3 s leaves room for a busy machine (it once stopped for 20-60 s).
    if max(gaps) > 3.0:
        fail(f"with a stopped DDS reader /diagnostics paused {max(gaps):.1f} s")
    if seen < 10:
        fail(f"with a stopped DDS reader another reader got meshes in only {seen} of 100 looks")
    print(f"cyclone faults: a stopped DDS reader at real_time_factor 0, 1e4 Hz for 10 s: the node grew "
          f"{(peak - base) / MIB:.1f} MB, /diagnostics at most {max(gaps):.2f} s apart, meshes in {seen} of 100 looks")


def check_stalled_clients(node, port, fqn, diag_values):
    from websockets.exceptions import WebSocketException
    from websockets.sync.client import connect
    base = rss(node.pid)
    clients, refused = [], 0
    for _ in range(50):
        try:
            ws = connect(f"ws://127.0.0.1:{port}", subprotocols=["foxglove.sdk.v1"], open_timeout=5,
                         close_timeout=0.2)
        except (OSError, EOFError, WebSocketException, TimeoutError):
            refused += 1
            continue
        channels = {}
        try:
            end = time.time() + 5
            while time.time() < end and f"{fqn}/stress_markers" not in channels:
                m = ws.recv(timeout=5)
                if isinstance(m, str) and json.loads(m)["op"] == "advertise":
                    channels.update({c["topic"]: c for c in json.loads(m)["channels"]})
            subs = [{"id": i, "channelId": channels[f"{fqn}/{t}"]["id"]}
                    for i, t in enumerate(("mesh", "stress_markers"))]
            ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
        except (OSError, EOFError, WebSocketException, TimeoutError, KeyError):
            refused += 1
            ws.close()
            continue
        clients.append(ws)  # and never read again
    if len(clients) > MAX_CLIENTS or refused < 50 - MAX_CLIENTS:
        fail(f"live view: {len(clients)} clients served, {refused} refused (at most {MAX_CLIENTS} are served)")
    peak = base
    for _ in range(50):
        time.sleep(0.1)
        peak = max(peak, rss(node.pid))
    v = wait("/diagnostics with stalled clients", diag_values)
    # The bound the README states: MAX_CLIENTS x (BACKLOG_BYTES + 2 x the largest message); the
    # built-in beam's mesh and markers are under 1 MB each. 50 such clients once took 520 MB.
    bound = MAX_CLIENTS * (BACKLOG_BYTES + 2 * MIB)
    if peak - base > bound:
        fail(f"live view: {len(clients)} stalled clients grew the node {(peak - base) / MIB:.0f} MB, over the "
             f"bound of {bound / MIB:.0f} MB")
    if int(v["live_clients_refused"]) < refused or int(v["live_messages_dropped"]) == 0:
        fail(f"live view figures: {v['live_clients']} clients, {v['live_clients_refused']} refused, "
             f"{v['live_messages_dropped']} dropped")
    for ws in clients:
        ws.close()
    time.sleep(3.0)
    left = rss(node.pid) - base
    print(f"cyclone faults: 50 stalled live-view clients: {len(clients)} served, {refused} refused, "
          f"{v['live_messages_dropped']} messages dropped; the node grew {(peak - base) / MIB:.1f} MB "
          f"(bound {bound / MIB:.0f} MB), {left / MIB:.1f} MB once they closed")
    # Within the bound after they close too (what they held is freed; how much of it the
    # allocator returns to the system varies: 16-28 MB of 37 stayed resident here).
    if left > bound:
        fail(f"live view: {left / MIB:.0f} MB still held 3 s after the stalled clients closed")

if __name__ == "__main__":
    main()
