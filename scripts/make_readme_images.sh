#!/usr/bin/env bash
# Regenerate the README's images:
# - docs/images/animation_frame.png: a short lockstep quick run (two robots, flat ground),
#   then plot_bag --animate to one PNG frame at its end;
# - docs/images/live_window.png: simulation 2 with --gui on a virtual X display (Xvfb,
#   installed with apt-get when missing and run as root), the window at t = 22 s, as the
#   three robots drive through the canyon (sim_bridge.tools.live_window; a few minutes:
#   the window is rendered in software there).
#   scripts/make_readme_images.sh                 # both
#   scripts/make_readme_images.sh --bag runs/X/bag [--frame-at 5]   # the frame from a bag
#   scripts/make_readme_images.sh --only animation|live_window
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh >/dev/null
source scripts/env.sh
export MPLBACKEND=Agg
bag="" frame_at="" duration=6 only=
while [ $# -gt 0 ]; do
    case "$1" in
        --bag) bag="$2"; shift 2 ;;
        --frame-at) frame_at="$2"; shift 2 ;;
        --duration) duration="$2"; shift 2 ;;
        --only) only="$2"; shift 2 ;;
        *) echo "make_readme_images: unknown option $1 (--bag BAG, --frame-at T, --duration S, --only animation|live_window)" >&2
           exit 2 ;;
    esac
done
mkdir -p docs/images
if [ "$only" != "animation" ]; then
    python -m sim_bridge.tools.live_window --out docs/images/live_window.png \
        --scenario sim2_canyon --at 22 --duration 23
fi
[ "$only" = "live_window" ] && exit 0
if [ -z "$bag" ]; then
    run_dir="$(mktemp -d /tmp/readme_images.XXXXXX)"
    trap 'rm -rf "$run_dir"' EXIT
    python -m sim_bridge.run.launcher quick --duration "$duration" --no-plots --quiet \
        --run-dir "$run_dir/run" >/dev/null
    bag="$run_dir/run/bag"
fi
python -m sim_bridge.analysis.plot_cli "$bag" --animate docs/images/animation_frame.png \
    --force ${frame_at:+--frame-at "$frame_at"}
