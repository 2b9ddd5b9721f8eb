#!/usr/bin/env bash
# Recorder throughput: messages/s recorded with zero loss (Float64 and Odometry, one topic).
# Not a test: numbers depend on the machine's load. Extra arguments go to the benchmark,
# e.g. scripts/bench_recorder.sh --seconds 2 --rates 1000 5000 --types odom
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
source scripts/env.sh
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-$(( (RANDOM % 90) + 10 ))}"
exec python -m sim_bridge.tools.bench_recorder "$@"
