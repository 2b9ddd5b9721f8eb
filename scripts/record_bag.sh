#!/usr/bin/env bash
# Record topics into a rosbag2 MCAP bag directory, like `ros2 bag record -s mcap`.
# usage: scripts/record_bag.sh OUT [TOPIC ...] [-- EXTRA ROS ARGS]
#   no TOPIC: record all topics. Stop with Ctrl-C (the bag is finalized).
#   e.g. scripts/record_bag.sh runs/a /clock /r1/odom -- -p compression:=lz4 -p use_sim_time:=true
set -euo pipefail
if [ $# -lt 1 ]; then
    echo "usage: $0 OUT [TOPIC ...] [-- EXTRA ROS ARGS]" >&2
    exit 2
fi
out="$(realpath -m "$1")"; shift
topics=()
while [ $# -gt 0 ] && [ "$1" != "--" ]; do topics+=("\"$1\""); shift; done
[ "${1:-}" = "--" ] && shift
cd "$(dirname "$0")/.."
scripts/setup.sh
source scripts/env.sh
list="$(IFS=,; echo "${topics[*]:-}")"
args=(-p "output:=$out")
[ -n "$list" ] && args+=(-p "topics:=[$list]")
exec recorder --ros-args "${args[@]}" "$@"
