#!/usr/bin/env bash
# Benchmark: every scenario in every inner-loop mode (lockstep, no recording); writes
# bench/scenarios.md with wall time, real-time factor and formation errors. Not a test.
#   scripts/bench_scenarios.sh [--scenarios sim1_circle] [--modes pid,cm_dynamics]
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
source scripts/env.sh
exec python -m sim_bridge.tools.bench_scenarios "$@"
