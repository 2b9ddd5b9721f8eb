#!/usr/bin/env bash
# Regenerate the README's animation frame, docs/images/animation_frame.png: a short
# lockstep quick run (two robots, flat ground), then plot_bag --animate to one PNG frame
# at its end.
#   scripts/make_readme_images.sh                 # run quick for 6 s, draw its last frame
#   scripts/make_readme_images.sh --bag runs/X/bag [--frame-at 5]   # from a recorded bag
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh >/dev/null
source scripts/env.sh
export MPLBACKEND=Agg
bag="" frame_at="" duration=6
while [ $# -gt 0 ]; do
    case "$1" in
        --bag) bag="$2"; shift 2 ;;
        --frame-at) frame_at="$2"; shift 2 ;;
        --duration) duration="$2"; shift 2 ;;
        *) echo "make_readme_images: unknown option $1 (--bag BAG, --frame-at T, --duration S)" >&2
           exit 2 ;;
    esac
done
if [ -z "$bag" ]; then
    run_dir="$(mktemp -d /tmp/readme_images.XXXXXX)"
    trap 'rm -rf "$run_dir"' EXIT
    python -m sim_bridge.run.launcher quick --duration "$duration" --no-plots --quiet \
        --run-dir "$run_dir/run" >/dev/null
    bag="$run_dir/run/bag"
fi
mkdir -p docs/images
python -m sim_bridge.analysis.plot_cli "$bag" --animate docs/images/animation_frame.png \
    --force ${frame_at:+--frame-at "$frame_at"}
