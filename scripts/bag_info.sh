#!/usr/bin/env bash
# Summary of a bag like `ros2 bag info`: topics, types, counts, duration, start/end, size.
# usage: scripts/bag_info.sh BAG [--recover NEW_BAG_DIR]
#   A bag cut short (kill -9) is summarized as far as it is readable; --recover copies
#   every readable message into a new bag (the source is never changed).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
source scripts/env.sh
cd - >/dev/null
exec python -m sim_bridge.bag.info "$@"
