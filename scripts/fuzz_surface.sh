#!/usr/bin/env bash
# Fuzzes a running formation's topics and parameter services with inputs every node must
# refuse, and prints a count table per target (tried, refused, accepted, not observable,
# crashes); exit 1 if a bad input was accepted or a node died. Start it next to a run:
#   scripts/launch_formation.sh quick --duration 20 & scripts/fuzz_surface.sh --seed 1
# Options: --seed N, --count N (topic inputs), --time-limit S, --robots r1,r2, --rate HZ.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
source scripts/env.sh
exec python -m sim_bridge.tools.fuzz_surface "$@"
