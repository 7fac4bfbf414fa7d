#!/usr/bin/env bash
# Runs the node under SROS2 (ROS_SECURITY_ENABLE=true, Enforce, enclave /ductile) from a keystore
# made here by scripts/sros2-keystore, and the Fast DDS peer (tests/peer/fastdds) three times:
#   1. without security: shut out (no mesh, no match, no reply to a set_parameters),
#   2. with an identity and permissions signed by another CA: shut out the same way,
#   3. with its own enclave of the node's keystore: every check of the unsecured run passes,
#      starting with publish_rate still at the 100 Hz the node started with (1 and 2 set none).
# Then stops the node with SIGINT and checks that it exits 0, that it logged refusing the other
# CA's certificate, and no other error.
# usage: fastdds_sros2.sh <ductile binary built with --features sros2> <fastdds_peer binary>
set -euo pipefail
node=$1
peer=$2
domain=${DUCTILE_TEST_DOMAIN_SROS2:-83}
ns=sros2_peer_$$
dir=$(mktemp -d)
log=$dir/node.log
here=$(cd "$(dirname "$0")/../.." && pwd)
"$here/scripts/sros2-keystore" --domain "$domain" "$dir/keystore" /ductile /fastdds_peer >/dev/null
"$here/scripts/sros2-keystore" --domain "$domain" "$dir/other_ca" /fastdds_peer >/dev/null

ROS_DOMAIN_ID=$domain ROS_SECURITY_ENABLE=true ROS_SECURITY_STRATEGY=Enforce \
    ROS_SECURITY_KEYSTORE="$dir/keystore" "$node" --ros-args --enclave /ductile -r "__ns:=/$ns" \
    -p 'gravity:=[0.0, 0.0, 0.0]' -p damping.mass:=30.0 -p publish_rate:=100.0 2>"$log" &
pid=$!
trap 'kill -INT "$pid" 2>/dev/null || true; rm -rf "$dir"' EXIT
status=0
echo "-- without security"
timeout 60 "$peer" "$domain" "/$ns/ductile" --expect-silence 4 || status=$?
echo "-- with another CA's identity and permissions"
timeout 60 "$peer" "$domain" "/$ns/ductile" --security "$dir/other_ca/enclaves/fastdds_peer" \
    --expect-silence 4 || status=$?
echo "-- with an enclave of the node's keystore"
timeout 120 "$peer" "$domain" "/$ns/ductile" --security "$dir/keystore/enclaves/fastdds_peer" || status=$?
kill -INT "$pid"
if ! wait "$pid"; then
    echo "FAIL: the secured node did not exit cleanly after SIGINT" >&2
    cat "$log" >&2
    exit 1
fi
trap 'rm -rf "$dir"' EXIT
if ! grep -q "SROS2: enclave /ductile" "$log"; then
    echo "FAIL: the node did not report running in enclave /ductile" >&2
    status=1
fi
# The node refuses the other CA's peer at the handshake, and says so; nothing else is an error.
rejected="Replying to a handshake request failed: Security exception: Certificate signature verification failure"
if ! grep -q "$rejected" "$log"; then
    echo "FAIL: the node did not report refusing the other CA's certificate" >&2
    status=1
fi
if grep " ERROR " "$log" | grep -qv "$rejected"; then
    echo "FAIL: the secured node logged errors:" >&2
    grep " ERROR " "$log" | grep -v "$rejected" | head -20 >&2
    status=1
fi
echo "sros2: the node refused the other CA's certificate $(grep -c "$rejected" "$log") times"
exit "$status"
