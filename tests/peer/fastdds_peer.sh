#!/usr/bin/env bash
# Runs the Fast DDS peer (tests/peer/fastdds, built by scripts/test) against the node: starts the
# node binary in its own namespace (gravity off, as the peer expects), runs the peer, then stops
# the node with SIGINT and checks that it exits 0.
# usage: fastdds_peer.sh <ductile binary> <fastdds_peer binary>
set -euo pipefail
node=$1
peer=$2
domain=${DUCTILE_TEST_DOMAIN_FASTDDS:-79}
ns=fastdds_peer_$$
ROS_DOMAIN_ID=$domain RUST_LOG=error "$node" --ros-args -r "__ns:=/$ns" \
    -p 'gravity:=[0.0, 0.0, 0.0]' -p damping.mass:=30.0 -p publish_rate:=100.0 &
pid=$!
trap 'kill -INT "$pid" 2>/dev/null || true' EXIT
status=0
timeout 120 "$peer" "$domain" "/$ns/ductile" || status=$?
kill -INT "$pid"
if ! wait "$pid"; then
    echo "FAIL: the node did not exit cleanly after SIGINT" >&2
    exit 1
fi
trap - EXIT
exit "$status"
