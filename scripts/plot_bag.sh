#!/usr/bin/env bash
# Paper-style figures (formation paths, position/angle errors, inner-loop tracking,
# identified f1/f2/g0, load mass) and metrics.csv/metrics.md from recorded bags.
# usage: scripts/plot_bag.sh BAG [BAG2 ...] --out DIR [--labels cm,pid] [--switch-times 60]
#        [--leader r1] [--wheelbase 1.9] [--wheel-radius 0.4]
# A top-view animation of one bag (GIF; MP4 needs ffmpeg; PNG: one frame):
#        scripts/plot_bag.sh BAG --animate out.gif [--speed 4] [--fps 15] [--size 800x600]
#        [--frame-at T] [--force]
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh >/dev/null
source scripts/env.sh
cd - >/dev/null
export MPLBACKEND=Agg
exec python -m sim_bridge.analysis.plot_cli "$@"
