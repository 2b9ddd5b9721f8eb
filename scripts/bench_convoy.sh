#!/usr/bin/env bash
# Benchmark: string stability of the convoy scenarios, one run per chain_reference
# option and scenario (lockstep, no recording, all nodes in one process); writes
# bench/convoy.md with the peak and RMS errors per robot along the chain and the
# amplification ratios. Not a test.
#   scripts/bench_convoy.sh [--scenarios convoy6,convoy6_rough] [--options odom,path]
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
source scripts/env.sh
exec python -m sim_bridge.tools.bench_convoy "$@"
