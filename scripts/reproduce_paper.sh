#!/usr/bin/env bash
# Reproduce the paper's two simulations and their comparisons, with figures:
#   fig. 4: simulation 1, characteristic-model dynamics controller vs PID inner loop
#   fig. 6: simulation 2, compensation controller vs the robots' own drive modules alone
# Writes runs/paper-<time>/{sim1-cm_dynamics,sim1-pid,sim2-cm_compensation,sim2-passthrough}
# (bags, logs, summaries) and runs/paper-<time>/fig4, fig6 (overlaid figures, metrics).
#   scripts/reproduce_paper.sh [OUT_DIR]
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
source scripts/env.sh
out="${1:-runs/paper-$(date +%Y%m%d-%H%M%S)}"
if [ -e "$out" ]; then
    echo "reproduce_paper: $out already exists; give a new directory" >&2
    exit 2
fi
mkdir -p "$out"
run() {  # scenario mode
    python -m sim_bridge.run.launcher "$1" --mode "$2" --run-dir "$out/$1-$2" --no-plots --quiet \
        | grep -E '^\[launch\] (ERROR|warning)|^- (outcome|simulated)|^\| r' || true
    grep -q 'outcome: completed' "$out/$1-$2/summary.md"
}
echo "== simulation 1 (fig. 4): cm_dynamics vs pid"
run sim1_circle cm_dynamics
run sim1_circle pid
python -m sim_bridge.analysis.plot_cli "$out/sim1_circle-cm_dynamics/bag" "$out/sim1_circle-pid/bag" \
    --labels cm,pid --scenario config/sim1_circle/scenario.yaml --out "$out/fig4" | tail -1
echo "== simulation 2 (fig. 6): cm_compensation vs passthrough"
run sim2_canyon cm_compensation
run sim2_canyon passthrough
python -m sim_bridge.analysis.plot_cli "$out/sim2_canyon-cm_compensation/bag" \
    "$out/sim2_canyon-passthrough/bag" --labels compensation,without \
    --scenario config/sim2_canyon/scenario.yaml --out "$out/fig6" | tail -1
echo "reproduce_paper: figures and metrics in $out/fig4 and $out/fig6"
