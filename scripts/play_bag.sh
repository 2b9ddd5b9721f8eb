#!/usr/bin/env bash
# Play a rosbag2 MCAP bag (directory or .mcap file) with its recorded timing.
# usage: scripts/play_bag.sh BAG [--rate R] [--clock] [--loop] [--start-offset S]
#                            [--topics T ...] [--remap FROM:=TO ...] [-- EXTRA ROS ARGS]
set -euo pipefail
if [ $# -lt 1 ]; then
    echo "usage: $0 BAG [--rate R] [--clock] [--loop] [--start-offset S] [--topics T ...] [--remap FROM:=TO ...] [-- ROS ARGS]" >&2
    exit 2
fi
# ROS double parameters reject integers ("2"): pass "2.0".
as_float() { case "$1" in *[.eE]*) echo "$1" ;; *) echo "$1.0" ;; esac; }
bag="$(realpath -m "$1")"; shift
args=(-p "bag:=$bag")
topics=(); remaps=()
while [ $# -gt 0 ] && [ "$1" != "--" ]; do
    case "$1" in
        --rate) args+=(-p "rate:=$(as_float "$2")"); shift 2 ;;
        --clock) args+=(-p clock:=true); shift ;;
        --loop) args+=(-p loop:=true); shift ;;
        --start-offset) args+=(-p "start_offset:=$(as_float "$2")"); shift 2 ;;
        --topics) shift; while [ $# -gt 0 ] && [ "${1#--}" = "$1" ]; do topics+=("\"$1\""); shift; done ;;
        --remap) shift; while [ $# -gt 0 ] && [ "${1#--}" = "$1" ]; do remaps+=("\"$1\""); shift; done ;;
        *) echo "play_bag.sh: unknown option $1" >&2; exit 2 ;;
    esac
done
[ "${1:-}" = "--" ] && shift
[ ${#topics[@]} -gt 0 ] && args+=(-p "topics:=[$(IFS=,; echo "${topics[*]}")]")
[ ${#remaps[@]} -gt 0 ] && args+=(-p "remap:=[$(IFS=,; echo "${remaps[*]}")]")
cd "$(dirname "$0")/.."
scripts/setup.sh
source scripts/env.sh
exec player --ros-args "${args[@]}" "$@"
