#!/usr/bin/env bash
# Runs the Fast DDS peer (tests/peer/fastdds, built by scripts/test) against the node: starts the
# node binary in its own namespace (gravity off, as the peer expects), runs the peer, then stops
# the node with SIGINT and checks that it exits 0. The node starts while another process holds
# its well-known user-traffic port (participant 0: 7411 + 250 * domain), as a participant started
# alongside it may: it then listens on another port, which every endpoint it announces must name,
# or the peer's acknowledgements go astray and reliable samples never complete.
# usage: fastdds_peer.sh <ductile binary> <fastdds_peer binary>
set -euo pipefail
node=$1
peer=$2
domain=${DUCTILE_TEST_DOMAIN_FASTDDS:-79}
ns=fastdds_peer_$$
port=$((7411 + 250 * domain))
python3 -c 'import socket, sys, time
s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
s.bind(("0.0.0.0", int(sys.argv[1])))
time.sleep(3)' "$port" &
holder=$!
sleep 0.3
ROS_DOMAIN_ID=$domain RUST_LOG=error "$node" --ros-args -r "__ns:=/$ns" \
    -p 'gravity:=[0.0, 0.0, 0.0]' -p damping.mass:=30.0 -p publish_rate:=100.0 &
pid=$!
trap 'kill -INT "$pid" 2>/dev/null || true' EXIT
status=0
wait "$holder" || { echo "FAIL: could not hold port $port for the test" >&2; status=1; }
timeout 120 "$peer" "$domain" "/$ns/ductile" || status=$?
kill -INT "$pid"
if ! wait "$pid"; then
    echo "FAIL: the node did not exit cleanly after SIGINT" >&2
    exit 1
fi
trap - EXIT
exit "$status"
