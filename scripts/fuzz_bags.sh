#!/usr/bin/env bash
# Seeded fuzz of the bag commands: corrupted copies of a valid bag (truncated, flipped
# bytes, bad or disagreeing metadata.yaml, empty, not a bag, missing) fed to bag_info.sh
# (and --recover), play_bag.sh, plot_bag.sh and replay_check.sh; prints per command and
# corruption: tried / clear error / recovered / crash. Exit 1 if anything crashed.
# usage: scripts/fuzz_bags.sh [--bag RUN/bag --scenario NAME] [--seed 1] [--count 2]
#            [--time-limit 900] [--timeout 90] [--kinds K ...] [--commands C ...] [--jobs 2]
#   Without --bag a 2 s run of the quick scenario is recorded first.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
source scripts/env.sh
cd - >/dev/null
exec python -m sim_bridge.tools.fuzz_bags "$@"
