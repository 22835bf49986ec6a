# shellcheck shell=bash
# Source me (the Makefile does):  source tools/env.sh
# Puts the PyPI ROS 2 wheels' venv (.venv) and the colcon workspace (install/) into this shell,
# with DDS kept on this machine. Safe to source more than once.

HEXA_ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
HEXA_VENV="${HEXA_VENV:-$HEXA_ROOT/.venv}"

# Prepend $2 to the colon-separated variable named $1 unless it is already there.
_hexa_prepend() {
    local current="${!1:-}"
    case ":$current:" in
        *":$2:"*) ;;
        *) export "$1=$2${current:+:$current}" ;;
    esac
}

if [[ -x "$HEXA_VENV/bin/python" ]]; then
    # Activate the venv (what bin/activate does, without its prompt/deactivate machinery).
    export VIRTUAL_ENV="$HEXA_VENV"
    _hexa_prepend PATH "$HEXA_VENV/bin"
    # The ROS wheels install an ament/CMake prefix into the venv root (.venv/share/ament_cmake,
    # .venv/share/ament_index, .venv/lib/lib*.so, .venv/include): colcon, CMake and the ament
    # index (rclpy finds the RMW through it) must see that root as an install prefix.
    _hexa_prepend AMENT_PREFIX_PATH "$HEXA_VENV"
    _hexa_prepend CMAKE_PREFIX_PATH "$HEXA_VENV"
    # The wheels' ros_wheels_bootstrapper (.pth) re-executes every Python start with
    # LD_LIBRARY_PATH set to <venv>/lib + site-packages/ros_*.libs. Set that here once, so that
    # CMake-built targets find the libraries too and Python starts only once.
    _hexa_prepend LD_LIBRARY_PATH "$HEXA_VENV/lib"
    for _hexa_d in "$HEXA_VENV"/lib/python3.*/site-packages/ros_*.libs; do
        [[ -d "$_hexa_d" ]] && _hexa_prepend LD_LIBRARY_PATH "$_hexa_d"
    done
    unset _hexa_d
    export _ROS_WHEELS_BOOTSTRAP_COMPLETE=1
fi

# The built workspace (interfaces and Python packages), once `make build` ran.
if [[ -f "$HEXA_ROOT/install/setup.bash" ]]; then
    # shellcheck disable=SC1091
    source "$HEXA_ROOT/install/setup.bash"
fi

# DDS stays on this machine unless HEXA_DDS=network: the Fast DDS profile allows the loopback
# interface only, and the discovery range SYSTEM_DEFAULT lets it rule (with LOCALHOST, rmw_fastrtps
# opens send sockets on every interface again). Every hexa entry point does the same itself
# (hexa_runtime/dds.py); here it reaches the user's own nodes in this shell too.
if [[ "${HEXA_DDS:-loopback}" != network && -z "${FASTRTPS_DEFAULT_PROFILES_FILE:-}" ]]; then
    export FASTRTPS_DEFAULT_PROFILES_FILE="$HEXA_ROOT/src/hexa_runtime/hexa_runtime/fastdds_loopback.xml"
    [[ "${ROS_AUTOMATIC_DISCOVERY_RANGE:-}" == OFF ]] || export ROS_AUTOMATIC_DISCOVERY_RANGE=SYSTEM_DEFAULT
fi
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-73}"
# rclpy writes one log file per process; keep them out of ~/.ros.
export ROS_LOG_DIR="${ROS_LOG_DIR:-${TMPDIR:-/tmp}/hexa-ros-log-$(id -u)}"
