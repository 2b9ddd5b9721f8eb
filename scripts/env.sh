# Sourced by the project's scripts: puts the repo's .venv first and sets up the ROS 2
# environment the wheels need. Inside a normal ROS 2 install, source its setup.bash and
# your colcon workspace's install/setup.bash instead; these scripts then use that.
_repo_root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
export REPO_ROOT="$_repo_root"
if { [ -z "${ROS_DISTRO:-}" ] || [ -n "${FORMATION_USE_VENV:-}" ]; } && [ -x "$REPO_ROOT/.venv/bin/python" ]; then
    export VIRTUAL_ENV="$REPO_ROOT/.venv"
    export PATH="$VIRTUAL_ENV/bin:$PATH"
    # The wheels install .msg files and an ament index under the venv prefix.
    export AMENT_PREFIX_PATH="$VIRTUAL_ENV${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
fi
export RMW_IMPLEMENTATION="${RMW_IMPLEMENTATION:-rmw_fastrtps_cpp}"
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
export PYTHONUNBUFFERED=1
# Faster participant discovery for Fast DDS (config/fastdds_discovery.xml says why),
# unless a profile of your own is set.
if [ -z "${FASTRTPS_DEFAULT_PROFILES_FILE:-}" ] && [ -z "${FASTDDS_DEFAULT_PROFILES_FILE:-}" ]; then
    export FASTRTPS_DEFAULT_PROFILES_FILE="$REPO_ROOT/config/fastdds_discovery.xml"
fi
unset _repo_root
