# Source this file (`source env.sh`) to get the whole legged_terrain environment in a shell:
# the project's Python, the ROS 2 Jazzy libraries, the built legged_terrain_msgs and
# legged_terrain packages, and the `legged-terrain` command on PATH.
#
# Run `bash scripts/setup.sh` once before (the README's commands do it for you).
# With ROS 2 Jazzy from the system (ROS_DISTRO=jazzy already sourced), the system's ROS is used
# and only the project's environment is added on top.

_lt_root="$(cd "$(dirname "${BASH_SOURCE[0]:-$0}")" && pwd)"
if [ ! -x "$_lt_root/.venv/bin/python" ] || [ ! -f "$_lt_root/install/local_setup.bash" ]; then
    echo "legged_terrain: not set up yet; run: bash $_lt_root/scripts/setup.sh" >&2
    unset _lt_root
    return 1 2>/dev/null || exit 1
fi

export VIRTUAL_ENV="$_lt_root/.venv"
case ":$PATH:" in
    *":$VIRTUAL_ENV/bin:"*) ;;
    *) export PATH="$VIRTUAL_ENV/bin:$PATH" ;;
esac

if [ "${ROS_DISTRO:-}" != 'jazzy' ]; then
    # ROS 2 Jazzy from the PyPI wheels: the libraries live in the venv's lib/ and in the wheels'
    # ros_*.libs folders. Setting LD_LIBRARY_PATH here, and the bootstrapper's guard, spares
    # every Python start a re-execution of itself.
    _lt_site="$("$VIRTUAL_ENV/bin/python" -c 'import sys; print("%s/lib/python%d.%d/site-packages" % ((sys.prefix,) + sys.version_info[:2]))' 2>/dev/null)"
    _lt_libs="$VIRTUAL_ENV/lib"
    for _lt_dir in "$_lt_site"/ros_*.libs; do
        [ -d "$_lt_dir" ] && _lt_libs="$_lt_libs:$_lt_dir"
    done
    case ":${LD_LIBRARY_PATH:-}:" in
        *":$VIRTUAL_ENV/lib:"*) ;;
        *) export LD_LIBRARY_PATH="$_lt_libs${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}" ;;
    esac
    export _ROS_WHEELS_BOOTSTRAP_COMPLETE=1
    case ":${AMENT_PREFIX_PATH:-}:" in
        *":$VIRTUAL_ENV:"*) ;;
        *) export AMENT_PREFIX_PATH="$VIRTUAL_ENV${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}" ;;
    esac
    case ":${CMAKE_PREFIX_PATH:-}:" in
        *":$VIRTUAL_ENV:"*) ;;
        *) export CMAKE_PREFIX_PATH="$VIRTUAL_ENV${CMAKE_PREFIX_PATH:+:$CMAKE_PREFIX_PATH}" ;;
    esac
    export RMW_IMPLEMENTATION="${RMW_IMPLEMENTATION:-rmw_fastrtps_cpp}"
    unset _lt_site _lt_libs _lt_dir
else
    # System ROS 2 Jazzy: nodes run by `ros2 run` start with the system interpreter, so the
    # venv's packages (rosbags, mcap, ...) are put on its path.
    _lt_site="$("$VIRTUAL_ENV/bin/python" -c 'import sys; print("%s/lib/python%d.%d/site-packages" % ((sys.prefix,) + sys.version_info[:2]))' 2>/dev/null)"
    case ":${PYTHONPATH:-}:" in
        *":$_lt_site:"*) ;;
        *) export PYTHONPATH="${PYTHONPATH:+$PYTHONPATH:}$_lt_site" ;;
    esac
    unset _lt_site
fi

# The colcon workspace of this checkout: legged_terrain_msgs and legged_terrain.
# shellcheck disable=SC1091
# colcon's scripts read unset variables: lift `set -u` around them and restore it.
case "$-" in *u*) _lt_nounset=1; set +u ;; *) _lt_nounset= ;; esac
COLCON_CURRENT_PREFIX="$_lt_root/install" . "$_lt_root/install/local_setup.bash"
[ -n "$_lt_nounset" ] && set -u
unset _lt_root _lt_nounset
