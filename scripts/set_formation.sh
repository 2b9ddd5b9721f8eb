#!/usr/bin/env bash
# Switch the formation of a running system (same ROS_DOMAIN_ID), e.g.
#   scripts/set_formation.sh r2 --rho 5 --phi-deg -90
#   scripts/set_formation.sh --formation line_abreast
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
source scripts/env.sh
cd - >/dev/null
exec python -m formation_kinematics.formation_cli "$@"
