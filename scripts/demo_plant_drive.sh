#!/usr/bin/env bash
# Drives the PyBullet plant without ROS: two robots around a circle (one through its own
# drive modules, one by torques), then two through a narrow canyon on rough ground, and
# prints what happened. Extra arguments go to the module, e.g. --radius 15 --speed 3.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
source scripts/env.sh
exec python -m sim_bridge.tools.demo_plant_drive "$@"
