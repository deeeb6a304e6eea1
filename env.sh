# Source me: `. ./env.sh` puts the embedded environment on the shell:
# the venv (ros2, fourpin, colcon), the built colcon workspace, discovery on loopback.
# With a system ROS 2 (/opt/ros/jazzy) sourced first, the venv is still used for the
# core library's Python dependencies, and the real ros2cli wins on PATH.
_fp_root=$(cd "$(dirname "${BASH_SOURCE[0]:-$0}")" && pwd)
if [ -f "$_fp_root/.venv/bin/activate" ] && [ "${VIRTUAL_ENV:-}" != "$_fp_root/.venv" ]; then
  # shellcheck source=/dev/null
  . "$_fp_root/.venv/bin/activate"
fi
if [ -z "${ROS_DISTRO:-}" ] && [ -n "${VIRTUAL_ENV:-}" ]; then
  # Wheels-based ROS: the venv is the ament prefix (fix 1 of ros2-jazzy-from-pypi.md).
  export AMENT_PREFIX_PATH="$VIRTUAL_ENV${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
  export CMAKE_PREFIX_PATH="$VIRTUAL_ENV${CMAKE_PREFIX_PATH:+:$CMAKE_PREFIX_PATH}"
fi
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export RMW_IMPLEMENTATION=${RMW_IMPLEMENTATION:-rmw_fastrtps_cpp}
export FOURPIN_ROOT="$_fp_root"
if [ "${1:-}" != "--no-workspace" ] && [ -f "$_fp_root/install/local_setup.bash" ]; then
  # shellcheck source=/dev/null
  . "$_fp_root/install/local_setup.bash"
fi
unset _fp_root
