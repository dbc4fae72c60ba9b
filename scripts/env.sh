# Source this file (bash): it puts locoman's virtual environment and built workspace on this
# shell's paths. It changes nothing on disk. Run scripts/setup.sh first.
_locoman_root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
if [ ! -x "$_locoman_root/.venv/bin/python" ]; then
  echo "locoman: no .venv yet; run $_locoman_root/scripts/setup.sh first" >&2
  return 1 2>/dev/null || exit 1
fi
export VIRTUAL_ENV=$_locoman_root/.venv
case ":$PATH:" in *":$VIRTUAL_ENV/bin:"*) ;; *) export PATH=$VIRTUAL_ENV/bin:$PATH ;; esac
# The ROS wheels install their ament index and CMake packages under the environment's prefix;
# colcon, CMake and rclpy find them through these two variables.
case ":${AMENT_PREFIX_PATH:-}:" in *":$VIRTUAL_ENV:"*) ;;
  *) export AMENT_PREFIX_PATH=$VIRTUAL_ENV${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH} ;; esac
case ":${CMAKE_PREFIX_PATH:-}:" in *":$VIRTUAL_ENV:"*) ;;
  *) export CMAKE_PREFIX_PATH=$VIRTUAL_ENV${CMAKE_PREFIX_PATH:+:$CMAKE_PREFIX_PATH} ;; esac
export RMW_IMPLEMENTATION=${RMW_IMPLEMENTATION:-rmw_fastrtps_cpp}
if [ -f "$_locoman_root/install/local_setup.bash" ]; then
  # colcon's scripts read unset variables, so they must run without `set -u`.
  case $- in *u*) _locoman_u=1; set +u ;; *) _locoman_u=0 ;; esac
  # shellcheck disable=SC1091
  source "$_locoman_root/install/local_setup.bash"
  [ "$_locoman_u" = 1 ] && set -u
  unset _locoman_u
fi
# The nodes and the `locoman` client are console scripts installed where `ros2 run` would
# look for them; put them on PATH too, since the ros2 CLI is not part of this environment.
for _locoman_pkg in locoman_planner locoman_validator; do
  case ":$PATH:" in *":$_locoman_root/install/$_locoman_pkg/lib/$_locoman_pkg:"*) ;;
    *) export PATH=$_locoman_root/install/$_locoman_pkg/lib/$_locoman_pkg:$PATH ;; esac
done
unset _locoman_pkg
export LOCOMAN_ROOT=$_locoman_root
unset _locoman_root
