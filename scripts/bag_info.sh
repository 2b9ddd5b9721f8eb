#!/usr/bin/env bash
# Summary of a bag like `ros2 bag info`: topics, types, counts, duration, start/end, size.
# usage: scripts/bag_info.sh BAG [--allow-truncated] [--recover NEW_BAG_DIR]
#   --recover copies every readable message of a bag cut short (kill -9) into a new bag.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
source scripts/env.sh
cd - >/dev/null
exec python -m sim_bridge.bag.info "$@"
