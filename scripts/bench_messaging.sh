#!/usr/bin/env bash
# Benchmark (not a test): the messaging floor of a lockstep step, every node in one process
# (--hosting all, as --compose all) or one process per node (--hosting node, as the default
# launch), with physics and control taken out (stand-in plant and relays; the same topics,
# messages, QoS and executor). Prints a table of steps per second per robot count.
#   scripts/bench_messaging.sh [--robots 2,10] [--seconds 10] [--hosting all,node]
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
source scripts/env.sh
exec python -m sim_bridge.tools.bench_messaging "$@"
