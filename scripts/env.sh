# shellcheck shell=bash
# Source me: the one place that sets the environment for hic's scripts and tests.
#   . scripts/env.sh
# It does not build anything (scripts/setup does); it only points the shell at .venv/
# (ROS 2 Jazzy from PyPI wheels, Pinocchio, ...) and at the colcon workspace install/.
HIC_ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
export HIC_ROOT
export VIRTUAL_ENV="$HIC_ROOT/.venv"
export HIC_INSTALL="$HIC_ROOT/install"
case ":$PATH:" in *":$VIRTUAL_ENV/bin:"*) ;; *) export PATH="$VIRTUAL_ENV/bin:$PATH" ;; esac
_hic_pyver="$("$VIRTUAL_ENV/bin/python" -c 'import sys; print(f"python{sys.version_info[0]}.{sys.version_info[1]}")' 2>/dev/null || echo python3.11)"
_hic_prepend() {  # _hic_prepend VAR DIR: put DIR first in the colon list VAR, once
  local cur="${!1:-}"
  case ":$cur:" in *":$2:"*) ;; *) export "$1=$2${cur:+:$cur}" ;; esac
}
_hic_prepend AMENT_PREFIX_PATH "$VIRTUAL_ENV"
# example-robot-data and pinocchio register in an ament index of their own: package://example-robot-data/... resolves
_hic_prepend AMENT_PREFIX_PATH "$VIRTUAL_ENV/lib/$_hic_pyver/site-packages/cmeel.prefix"
_hic_prepend AMENT_PREFIX_PATH "$HIC_INSTALL"
_hic_prepend CMAKE_PREFIX_PATH "$VIRTUAL_ENV"
_hic_prepend LD_LIBRARY_PATH "$VIRTUAL_ENV/lib"
_hic_prepend LD_LIBRARY_PATH "$HIC_INSTALL/lib"
_hic_prepend PYTHONPATH "$HIC_INSTALL/lib/$_hic_pyver/site-packages"
unset _hic_pyver
unset -f _hic_prepend
export RMW_IMPLEMENTATION="${RMW_IMPLEMENTATION:-rmw_fastrtps_cpp}"
# Fast DDS's heartbeat and announcement periods for processes that start and end together (the file says why);
# a profile file of your own is kept.
if [ -z "${FASTRTPS_DEFAULT_PROFILES_FILE:-}" ]; then export FASTRTPS_DEFAULT_PROFILES_FILE="$HIC_ROOT/config/fastdds.xml"; fi
# This machine allows loopback traffic only; keep DDS discovery there.
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
export PYTHONUNBUFFERED=1
export MPLBACKEND="${MPLBACKEND:-Agg}"
