#!/usr/bin/env bash
# Benchmark of the whole system (not a test): 1, 2, 3, 5 and 10 robots in a wedge (and 3 on
# rough ground) in every hosting mode (--compose none|robot|all): lockstep real-time factor
# against the plant's physics alone on the same world, start-up, memory; in real time (2
# and 10 robots, 60 s) late periods and odom -> command latency. Writes bench/system.md.
#   scripts/bench_system.sh [--robots 1,2,5] [--compose none,all] [--duration 10]
#                           [--skip-realtime] [--realtime-duration 20]
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
source scripts/env.sh
exec python -m sim_bridge.tools.bench_system "$@"
