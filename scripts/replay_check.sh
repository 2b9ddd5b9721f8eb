#!/usr/bin/env bash
# Regression check: replay a recorded lockstep run's plant topics (/clock, /ri/odom,
# /ri/joint_states) into fresh controller nodes and compare their answers (cmd_vel,
# formation_error, cmd_effort / cmd_drive, virtual_odom, cm_state) with the recorded ones.
# Exit 0: all equal (same stamps, every field to the last bit); 1: mismatch; 2: setup error.
# usage: scripts/replay_check.sh BAG --scenario NAME [--robots r1,r2] [--params-file F ...]
#            [--set r2/inner_loop:speed.kp=5000.0 ...] [--until S] [--topics cmd_vel,...]
#   e.g.  scripts/launch_formation.sh quick --duration 4 --mode pid --run-dir /tmp/run
#         scripts/replay_check.sh /tmp/run/bag --scenario quick
# The run's launch_overrides.yaml next to the bag is read after the scenario's params.
# See python -m sim_bridge.run.replay --help for every option.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
source scripts/env.sh
cd - >/dev/null
exec python -m sim_bridge.run.replay "$@"
