#!/usr/bin/env bash
# Benchmark of the PyBullet plant (not a test): raw physics rate, control periods per wall
# second and real-time factor for 1, 3 and 10 robots on flat and rough ground.
# Writes bench/plant_physics.md. Extra arguments go to the module, e.g. --steps 400.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
source scripts/env.sh
exec python -m sim_bridge.tools.bench_physics "$@"
