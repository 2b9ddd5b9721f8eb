#!/usr/bin/env bash
# Runs the whole test suite: bootstraps .venv on first use, then pytest.
# Extra arguments go to pytest, e.g. scripts/test.sh -k lyapunov -x
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
source scripts/env.sh
exec python -m pytest "$@"
