#!/usr/bin/env bash
# Run a formation scenario headless: every node its own process, a bag, figures, a summary.
#   scripts/launch_formation.sh                      # simulation 1 of the paper (default)
#   scripts/launch_formation.sh sim2_canyon --mode passthrough
#   scripts/launch_formation.sh quick --duration 10 --no-record
# Options: --mode M  --duration S  --realtime  --record DIR  --no-record  --run-dir DIR
#          --no-plots  --quiet        (python -m sim_bridge.run.launcher --help for all)
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
source scripts/env.sh
cd - >/dev/null
exec python -m sim_bridge.run.launcher "$@"
