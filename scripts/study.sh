#!/usr/bin/env bash
# Runs a study (config/studies/NAME.yaml): seeds x inner-loop modes x variants, in
# parallel up to the number of CPUs, resumable; writes study/NAME/report.md and figures.
# usage: scripts/study.sh NAME [--seeds N] [--jobs J] [--duration S] [--out DIR]
#        [--report-only]        scripts/study.sh --list
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh >/dev/null
source scripts/env.sh
cd - >/dev/null
export MPLBACKEND=Agg
exec python -m sim_bridge.study.cli "$@"
