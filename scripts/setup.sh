#!/usr/bin/env bash
# Idempotent bootstrap: creates .venv (Python 3.11 or 3.12), installs the pinned
# dependencies of requirements.txt and the packages of src/ in development mode, and
# byte-compiles src/.
# A second run with nothing changed returns in about a second.
set -euo pipefail
cd "$(dirname "$0")/.."
REPO_ROOT="$(pwd)"
VENV="$REPO_ROOT/.venv"
STAMP="$VENV/.setup-stamp"

fingerprint() {
    cat requirements.txt src/*/setup.py src/*/setup.cfg src/*/package.xml | sha256sum | cut -d' ' -f1
}

if [ -n "${ROS_DISTRO:-}" ] && [ -z "${FORMATION_USE_VENV:-}" ]; then
    # Inside a sourced ROS 2 install (colcon build of src/, install/setup.bash sourced):
    # use it as it is; only the Python libraries ROS does not ship must be importable.
    missing=""
    for mod in numpy scipy pybullet mcap yaml matplotlib pytest hypothesis; do
        python3 -c "import $mod" 2>/dev/null || missing="$missing $mod"
    done
    if [ -n "$missing" ]; then
        echo "setup.sh: ROS 2 $ROS_DISTRO is sourced, but these Python modules are missing:$missing" >&2
        echo "          pip install the matching lines of requirements.txt, or set FORMATION_USE_VENV=1" >&2
        echo "          to use the repository's own .venv instead." >&2
        exit 1
    fi
    exit 0
fi

compile_sources() {
    # Byte-compile src/ as pip does an installed package's modules: a development-mode
    # install runs them from source, and where PYTHONDONTWRITEBYTECODE is set (many
    # container images set it) every process of a launch would compile each module
    # again (README, Start-up). Files already compiled are only checked: ~0.1 s.
    "$VENV/bin/python" -S -m compileall -q src >/dev/null || true
}

if [ -f "$STAMP" ] && [ "$(cat "$STAMP")" = "$(fingerprint)" ] && [ -x "$VENV/bin/python" ]; then
    compile_sources
    exit 0
fi

pick_python() {
    # pybullet 3.2.7 ships a binary wheel for 3.11; 3.12 compiles it (~4 min).
    for candidate in "${PYTHON:-}" python3.11 python3.12 python3; do
        [ -n "$candidate" ] || continue
        command -v "$candidate" >/dev/null 2>&1 || continue
        version="$("$candidate" -c 'import sys; print("%d.%d" % sys.version_info[:2])' 2>/dev/null)" || continue
        case "$version" in
            3.11|3.12) echo "$candidate"; return 0 ;;
        esac
    done
    return 1
}

if [ ! -x "$VENV/bin/python" ]; then
    if ! PY="$(pick_python)"; then
        echo "setup.sh: need Python 3.11 or 3.12 (ROS 2 Jazzy wheels); found none." >&2
        echo "          Install one (e.g. apt-get install python3.11-venv) or set PYTHON=/path/to/python3.11" >&2
        exit 1
    fi
    echo "setup.sh: creating .venv with $PY ($("$PY" --version 2>&1))"
    "$PY" -m venv "$VENV"
fi

echo "setup.sh: installing pinned dependencies (requirements.txt)"
"$VENV/bin/python" -m pip install --quiet --upgrade pip setuptools wheel
"$VENV/bin/python" -m pip install --quiet -r requirements.txt
echo "setup.sh: installing src/* packages in development mode"
for pkg in src/*/; do
    log="$VENV/.setup-$(basename "$pkg").log"
    if ! "$VENV/bin/python" -m pip install --quiet --no-deps --no-build-isolation -e "$pkg" \
            >"$log" 2>&1; then
        cat "$log" >&2
        echo "setup.sh: installing $pkg failed (log above, also in $log)" >&2
        exit 1
    fi
done
compile_sources
fingerprint > "$STAMP"
echo "setup.sh: done ($("$VENV/bin/python" --version 2>&1), venv at $VENV)"
