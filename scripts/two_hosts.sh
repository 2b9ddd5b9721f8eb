#!/usr/bin/env bash
# A run split over two "computers" on this one: the plant (launcher --part plant) in one
# network namespace, the robots' chain nodes (--part robots) in another, joined only by a
# veth pair (10.231.0.1/24 plant <-> 10.231.0.2/24 robots). Each namespace has its own
# loopback and its own /dev/shm, and DDS is held to UDPv4 (FASTDDS_BUILTIN_TRANSPORTS), so
# everything between the parts crosses the veth, as it would cross a network. Needs root.
#   scripts/two_hosts.sh quick --duration 3 --no-record     # any launcher options
#   scripts/two_hosts.sh quick --run-dir /tmp/split         # /tmp/split/{plant,robots}
#   scripts/two_hosts.sh quick --link-down                  # a check: must fail (no link)
# Environment: TWO_HOSTS_PREFIX  name prefix of the namespaces and veth ends (default fh:
#                                fh_plant, fh_robots), unique per concurrent run
#              TWO_HOSTS_DISCOVERY  static (default: ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
#                                and ROS_STATIC_PEERS=the other end) or subnet (multicast)
#              ROS_DOMAIN_ID     as for any run (default 0)
# Writes <run dir>/veth_packets.txt: the packets that crossed the veth. Exit code: 0 when
# both parts exited 0; the namespaces are removed whatever happens.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
source scripts/env.sh

prefix="${TWO_HOSTS_PREFIX:-fh}"
plant_ns="${prefix}_plant" robots_ns="${prefix}_robots"
plant_if="${prefix}_vp" robots_if="${prefix}_vr"       # interface names: 15 characters at most
plant_ip=10.231.0.1 robots_ip=10.231.0.2
run_dir="" link_down=0 args=()
while [ $# -gt 0 ]; do
    case "$1" in
        --run-dir) run_dir="$2"; shift 2 ;;
        --run-dir=*) run_dir="${1#--run-dir=}"; shift ;;
        --link-down) link_down=1; shift ;;
        *) args+=("$1"); shift ;;
    esac
done
run_dir="${run_dir:-runs/two_hosts-$(date +%Y%m%d-%H%M%S)}"
mkdir -p "$run_dir"
run_dir="$(cd "$run_dir" && pwd)"

if [ "$(id -u)" != 0 ]; then
    echo "two_hosts.sh: needs root (ip netns)" >&2; exit 2
fi
for ns in "$plant_ns" "$robots_ns"; do
    if ip netns list | grep -qw "$ns"; then
        echo "two_hosts.sh: network namespace $ns exists (another run? else: ip netns del $ns)" >&2
        exit 2
    fi
done

robots_pid="" plant_pid=""
stop_part() {   # SIGINT (the launcher stops its nodes in order), then SIGKILL after 30 s
    local pid="$1"
    [ -n "$pid" ] && kill -0 "$pid" 2>/dev/null || return 0
    kill -INT "$pid" 2>/dev/null || true
    for _ in $(seq 300); do kill -0 "$pid" 2>/dev/null || return 0; sleep 0.1; done
    kill -KILL "$pid" 2>/dev/null || true
}
teardown() {
    stop_part "$plant_pid"
    stop_part "$robots_pid"
    ip netns del "$plant_ns" 2>/dev/null || true      # takes the veth pair with it
    ip netns del "$robots_ns" 2>/dev/null || true
}
trap teardown EXIT
trap 'exit 130' INT TERM

link_carries() {   # link_carries IP: a UDP datagram from the plant's side reaches IP (5 s)
    ip netns exec "$robots_ns" python -c '
import socket, sys
s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM); s.bind((sys.argv[1], 7399))
s.settimeout(5); s.recv(16)' "$1" &
    local listener=$!
    for _ in $(seq 50); do
        kill -0 "$listener" 2>/dev/null || break
        ip netns exec "$plant_ns" python -c '
import socket, sys
socket.socket(socket.AF_INET, socket.SOCK_DGRAM).sendto(b"x", (sys.argv[1], 7399))' "$1" \
            2>/dev/null || true
        sleep 0.1
    done
    wait "$listener"
}

ip netns add "$plant_ns"
ip netns add "$robots_ns"
ip link add "$plant_if" netns "$plant_ns" type veth peer name "$robots_if" netns "$robots_ns"
ip -n "$plant_ns" addr add "$plant_ip/24" dev "$plant_if"
ip -n "$robots_ns" addr add "$robots_ip/24" dev "$robots_if"
for ns in "$plant_ns" "$robots_ns"; do ip -n "$ns" link set lo up; done
# A process whose first DDS participant is made while a new link is still settling may
# never discover the other side (measured 2026-12-22: the robots' monitor, made first,
# missed the plant in 10 of 41 runs, also when it made itself a new participant; the
# chain nodes, started a second later, never did). A computer's network is up before ROS
# starts; here the veth gets no IPv6 (its address stays tentative for about 1 s: without
# it 17 of 18 runs ended as they should), a datagram must cross, and then 1 s more
# (a 2 s wait alone: 8 of 8; both: 10 of 10).
for pair in "$plant_ns:$plant_if" "$robots_ns:$robots_if"; do
    ip netns exec "${pair%%:*}" sysctl -qw "net.ipv6.conf.${pair#*:}.disable_ipv6=1" || true
done
if [ "$link_down" = 0 ]; then
    ip -n "$plant_ns" link set "$plant_if" up
    ip -n "$robots_ns" link set "$robots_if" up
    if ! link_carries "$robots_ip"; then
        echo "two_hosts.sh: no datagram crossed the veth $plant_if-$robots_if within 5 s" >&2
        exit 1
    fi
    sleep 1
fi

export FASTDDS_BUILTIN_TRANSPORTS=UDPv4        # no shared memory between the "hosts"
discovery() {   # the discovery environment of one part: $1 = the other part's address
    case "${TWO_HOSTS_DISCOVERY:-static}" in
        static) echo "ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST ROS_STATIC_PEERS=$1" ;;
        subnet) echo "ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET ROS_STATIC_PEERS=" ;;
        *) echo "two_hosts.sh: TWO_HOSTS_DISCOVERY must be static or subnet" >&2; exit 2 ;;
    esac
}
plant_env="$(discovery "$robots_ip")" robots_env="$(discovery "$plant_ip")"
on_host() {   # on_host NAMESPACE ENV... -- COMMAND...: in the namespace, with a /dev/shm of its
              # own; run as `on_host ... &`: the background subshell execs into COMMAND, so
              # that $! is the launcher's pid (a Ctrl-C reaches it, not a shell)
    local ns="$1"; shift
    local envs=()
    while [ "$1" != -- ]; do envs+=("$1"); shift; done
    shift
    exec env "${envs[@]}" ip netns exec "$ns" unshare --mount --propagation private \
        sh -c 'mount -t tmpfs -o mode=1777,size=256m two_hosts_shm /dev/shm && exec "$@"' sh "$@"
}
launch=(python -m sim_bridge.run.launcher)
echo "[two_hosts] plant in $plant_ns ($plant_ip: $plant_env), robots in $robots_ns" \
     "($robots_ip: $robots_env), FASTDDS_BUILTIN_TRANSPORTS=UDPv4," \
     "ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-0}, run dir $run_dir"

# The robots first: the plant's part waits for their listeners for the stall limit only.
# shellcheck disable=SC2086
on_host "$robots_ns" $robots_env -- "${launch[@]}" "${args[@]}" --part robots \
    --run-dir "$run_dir/robots" &
robots_pid=$!
# shellcheck disable=SC2086
on_host "$plant_ns" $plant_env -- "${launch[@]}" "${args[@]}" --part plant \
    --run-dir "$run_dir/plant" &
plant_pid=$!
plant_rc=0; wait "$plant_pid" || plant_rc=$?
plant_pid=""
# The robots' part ends by itself once the plant's run is over (and the plant's launcher
# has read the last messages); if it has not 20 s after the plant's part ended, or the
# plant's part failed, it is stopped.
wait_s=20; [ "$plant_rc" = 0 ] || wait_s=2
for _ in $(seq $((wait_s * 10))); do kill -0 "$robots_pid" 2>/dev/null || break; sleep 0.1; done
stop_part "$robots_pid"
robots_rc=0; wait "$robots_pid" || robots_rc=$?
robots_pid=""

ip -n "$plant_ns" -s -j link show "$plant_if" > "$run_dir/veth_stats.json"
python -c '
import json, sys
s = json.load(open(sys.argv[1]))[0]["stats64"]
tp, tb, rp, rb = s["tx"]["packets"], s["tx"]["bytes"], s["rx"]["packets"], s["rx"]["bytes"]
print(f"plant side of the veth: sent {tp} packets ({tb} B), received {rp} packets ({rb} B)")
print(f"tx_packets={tp} rx_packets={rp}")
' "$run_dir/veth_stats.json" > "$run_dir/veth_packets.txt"
echo "[two_hosts] $(head -1 "$run_dir/veth_packets.txt")"
echo "[two_hosts] plant part exited $plant_rc, robots part exited $robots_rc"
[ "$plant_rc" = 0 ] && [ "$robots_rc" = 0 ]
