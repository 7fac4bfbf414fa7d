"""What the Cyclone DDS peers share: readers and writers as rmw_cyclonedds makes them (topics
rt/<name>, reliable, XCDR1), waiting for a condition, services called with rmw_cyclonedds's
16-byte request header (each reply matched by it), and stopping the node under test."""

import signal
import subprocess
import sys
import time

from cyclonedds.core import Policy, Qos
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic

XCDR1 = Policy.DataRepresentation(use_cdrv0_representation=True)
RELIABLE = Policy.Reliability.Reliable(max_blocking_time=1_000_000_000)


def fail(msg):
    print(f"FAIL: {msg}", file=sys.stderr)
    sys.exit(1)


def wait(what, fn, timeout=30.0):
    """The first value of `fn()` that is not None, polled every 5 ms; a failure after `timeout`."""
    end = time.time() + timeout
    while time.time() < end:
        v = fn()
        if v is not None:
            return v
        time.sleep(0.005)
    fail(f"timed out waiting for {what}")


def reader(dp, name, ty, depth, durable=False):
    q = [RELIABLE, Policy.History.KeepLast(depth), XCDR1] + ([Policy.Durability.TransientLocal] if durable else [])
    return DataReader(dp, Topic(dp, f"rt{name}", ty), qos=Qos(*q))


def writer(dp, name, ty, depth, durable=False):
    q = [RELIABLE, Policy.History.KeepLast(depth), XCDR1] + ([Policy.Durability.TransientLocal] if durable else [])
    return DataWriter(dp, Topic(dp, f"rt{name}", ty), qos=Qos(*q))


def services(dp, fqn, types, guid):
    """A `call(service, **fields)` for the node's services `types` ({name: (Request, Response)},
    IDL classes with the header fields), once each request reader and reply writer matched."""
    svc_qos = Qos(RELIABLE, Policy.History.KeepLast(10), XCDR1)
    ends = {n: (Req, DataWriter(dp, Topic(dp, f"rq{fqn}/{n}Request", Req), qos=svc_qos),
                DataReader(dp, Topic(dp, f"rr{fqn}/{n}Reply", Resp), qos=svc_qos))
            for n, (Req, Resp) in types.items()}
    for n, (_, w, r) in ends.items():
        wait(f"the node's {n} request reader and reply writer",
             lambda: True if w.get_matched_subscriptions() and r.get_matched_publications() else None)
    time.sleep(0.5)  # the reply writers must also have matched our readers
    seq = [0]

    def call(service, /, **fields):
        Req, w, r = ends[service]
        seq[0] += 1
        w.write(Req(header_guid=guid, header_seq=seq[0], **fields))
        got = wait(f"the reply to {service}", lambda: (r.take(N=1) or [None])[0], timeout=10.0)
        if (got.header_guid, got.header_seq) != (guid, seq[0]):
            fail(f"{service}: reply header {got.header_guid:#x}/{got.header_seq}, sent {guid:#x}/{seq[0]}")
        return got

    return call


def stop(node):
    """Stops the node with SIGINT; a failure unless it exits with 0 within 20 s."""
    if node.poll() is None:
        node.send_signal(signal.SIGINT)
    try:
        code = node.wait(timeout=20)
    except subprocess.TimeoutExpired:
        node.kill()
        fail("the node did not stop within 20 s of SIGINT")
    if code != 0:
        fail(f"the node exited with status {code} after SIGINT")
