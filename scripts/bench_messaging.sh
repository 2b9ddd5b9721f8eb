#!/usr/bin/env bash
# Benchmark (not a test): the messaging floor of a lockstep step, every node in one process,
# with physics and control taken out (stand-in plant and relays; the same topics, messages,
# QoS and executor as --compose all). Prints a table of steps per second per robot count.
#   scripts/bench_messaging.sh [--robots 2,10] [--seconds 10]
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
source scripts/env.sh
exec python -m sim_bridge.tools.bench_messaging "$@"
