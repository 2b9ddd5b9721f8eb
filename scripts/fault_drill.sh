#!/usr/bin/env bash
# Fault drill (not a test): real-time runs of the quick scenario under supervision respawn,
# one fault each (kill -9 of every kind of node, SIGSTOP of an inner loop for 2 s, kill of
# the recorder and of the plant); prints and writes the fault table (detected, braked,
# rejoined after; formation recovered; data lost) to <out>/fault_drill.md.
#   scripts/fault_drill.sh [--faults 'kill inner_loop,kill recorder'] [--duration 40]
#                          [--fault-at 10] [--out DIR]
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
source scripts/env.sh
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-$(( (RANDOM % 90) + 10 ))}"
exec python -m sim_bridge.tools.fault_drill "$@"
