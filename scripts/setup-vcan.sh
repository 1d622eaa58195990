#!/usr/bin/env bash
# Create a virtual SocketCAN interface (Linux with the vcan module), for
#   handeye valve serve --interface socketcan --channel vcan0 --lockstep
# Usage: sudo scripts/setup-vcan.sh [name]      (default vcan0)
set -euo pipefail
name=${1:-vcan0}
if ip link show "$name" >/dev/null 2>&1; then
  echo "$name exists"
  exit 0
fi
modprobe vcan 2>/dev/null || true
if ! ip link add dev "$name" type vcan; then
  echo "this kernel cannot create vcan devices (no vcan module); use the 'virtual' or" >&2
  echo "'udp_multicast' python-can interface instead (see docs/can-protocol.md)" >&2
  exit 1
fi
ip link set up "$name"
echo "$name is up"
