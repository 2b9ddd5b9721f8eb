#!/usr/bin/env bash
# Soak run (not a test): a long real-time run with every process's memory sampled, then
# how long the stop takes (by itself or --stop ctrl-c). Writes <out>/soak.md.
#   scripts/soak.sh [--scenario quick | --robots 10] [--duration 1800] [--stop ctrl-c]
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
source scripts/env.sh
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-$(( (RANDOM % 90) + 10 ))}"
exec python -m sim_bridge.tools.soak "$@"
