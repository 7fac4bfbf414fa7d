#!/usr/bin/env python3
"""Opens a rosbag2 directory written by ductile with two independent readers — `mcap` with
`mcap-ros2-support` (decoding from the embedded schemas) and `rosbags` (reading metadata.yaml
and the MCAP storage, decoding with types registered from the embedded schemas) — decodes every
message, checks that both readers agree, and prints a JSON summary per topic: message count,
and for ~/mesh the first and last positions and stamps, so a caller can compare them with what
the node published.

usage: read_bag.py BAG_DIR
"""

import json
import pathlib
import sys

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_types_from_msg, get_typestore


def fail(msg):
    print(f"FAIL: {msg}", file=sys.stderr)
    sys.exit(1)


def read(bag):
    """Checks the bag with both readers; returns ({topic: summary}, {topic: [(log_time, msg)]})
    with the messages as mcap-ros2-support decoded them."""
    bag = pathlib.Path(bag)
    messages = {}
    mcap_files = sorted(bag.glob("*.mcap"))
    if len(mcap_files) != 1:
        fail(f"expected one .mcap file in {bag}, found {mcap_files}")

    # Reader 1: mcap + mcap-ros2-support.
    summary = {}
    first = {}
    channel_hash = {}
    with mcap_files[0].open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        header = reader.get_header()
        if header.profile != "ros2":
            fail(f"profile '{header.profile}'")
        s = reader.get_summary()
        if s is None or s.statistics is None:
            fail("no summary section")
        for sch in s.schemas.values():
            if sch.encoding != "ros2msg":
                fail(f"schema {sch.name}: encoding {sch.encoding}")
        for ch in s.channels.values():
            if ch.message_encoding != "cdr" or "offered_qos_profiles" not in ch.metadata:
                fail(f"channel {ch.topic}: encoding {ch.message_encoding}, metadata {ch.metadata}")
            channel_hash[ch.topic] = ch.metadata.get("topic_type_hash")
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            t = summary.setdefault(channel.topic, {"count": 0, "type": schema.name})
            t["count"] += 1
            if channel.topic.endswith("/mesh"):
                # Log time is simulation time; the stamp is the ROS time of it: the same under
                # the node's own clock, a constant origin later under clock: wall.
                stamp_ns = decoded.header.stamp.sec * 1_000_000_000 + decoded.header.stamp.nanosec
                stamp = stamp_ns * 1e-9
                # It moves only forward, where a clock input re-anchored simulation time (a
                # node that fell behind the wall clock), and only in a bag that records them.
                origin = stamp_ns - message.log_time
                last = t.setdefault("origin", origin)
                if origin < last - 1 or (origin > last + 1 and "/clock" not in channel_hash):
                    fail(f"mesh log time {message.log_time} vs stamp {stamp}: the origin moved "
                         f"from {last} to {origin} ns")
                t["origin"] = origin
                t.setdefault("first_stamp", stamp)
                t["last_stamp"] = stamp
                t.setdefault("first_positions", list(decoded.positions[:6]))
                t["last_positions"] = list(decoded.positions[:6])
            first.setdefault(channel.topic, message.data)
            messages.setdefault(channel.topic, []).append((message.log_time, decoded))
        if s.statistics.message_count != sum(t["count"] for t in summary.values()):
            fail("statistics disagree with the messages")

    # Reader 2: rosbags, with the types taken from the embedded schemas.
    store = get_typestore(Stores.EMPTY)
    with Reader(bag) as r:
        for c in r.connections:
            add = {}
            text = c.msgdef.data
            parts = text.split("=" * 80 + "\n")
            add.update(get_types_from_msg(parts[0], c.msgtype))
            for part in parts[1:]:
                head, body = part.split("\n", 1)
                add.update(get_types_from_msg(body, head.removeprefix("MSG: ")))
            store.register(add)
        # The RIHS01 type hash in metadata.yaml, against rosbags' own computation from the
        # embedded schema.
        for c in r.connections:
            if c.digest != store.hash_rihs01(c.msgtype) or channel_hash.get(c.topic) != c.digest:
                fail(f"{c.topic}: type_description_hash {c.digest!r}, in the MCAP channel "
                     f"{channel_hash.get(c.topic)!r}, rosbags computes "
                     f"{store.hash_rihs01(c.msgtype)}")
        counts = {}
        for c, timestamp, raw in r.messages():
            msg = store.deserialize_cdr(raw, c.msgtype)
            counts[c.topic] = counts.get(c.topic, 0) + 1
            if c.topic.endswith("/mesh"):
                summary[c.topic].setdefault("rosbags_last_positions", [float(x) for x in msg.positions[:6]])
                summary[c.topic]["rosbags_last_positions"] = [float(x) for x in msg.positions[:6]]
        for topic, t in summary.items():
            if counts.get(topic) != t["count"]:
                fail(f"{topic}: rosbags read {counts.get(topic)} messages, mcap {t['count']}")
            declared = [x for x in r.connections if x.topic == topic][0].msgcount
            if declared != t["count"]:
                fail(f"{topic}: metadata.yaml says {declared} messages, the file has {t['count']}")
    for topic, t in summary.items():
        if "rosbags_last_positions" in t and t["rosbags_last_positions"] != t["last_positions"]:
            fail(f"{topic}: the readers decode different positions")
    return summary, messages


def main():
    summary, _ = read(sys.argv[1])
    print(json.dumps(summary))


if __name__ == "__main__":
    main()
