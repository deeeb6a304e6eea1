# Source me: `. ./env.sh` puts the embedded environment on the shell: the venv (ros2,
# fourpin, colcon), the built colcon workspace (install/), discovery on loopback.
# `make setup` (or `make demo` / `make test`) creates what it points at.
# With a system ROS 2 (/opt/ros/jazzy) sourced first, the venv is still used for the
# core library's Python dependencies, the system ament prefix is kept as it is, and
# the real ros2cli is the `ros2` command.
# `. ./env.sh --no-workspace` leaves install/ out (bootstrap uses it to build).
_fp_root=$(cd "$(dirname "${BASH_SOURCE[0]:-$0}")" && pwd)
if [ -f "$_fp_root/.venv/bin/activate" ]; then
  if [ "${VIRTUAL_ENV:-}" != "$_fp_root/.venv" ]; then
    # shellcheck source=/dev/null
    . "$_fp_root/.venv/bin/activate"
  fi
else
  echo "env.sh: no $_fp_root/.venv yet: run \`make setup\` first" >&2
fi
if [ -z "${ROS_DISTRO:-}" ] && [ -n "${VIRTUAL_ENV:-}" ]; then
  # Wheels-based ROS: the venv is the ament and CMake prefix (fix 1 of the ROS-from-PyPI
  # recipe; without it colcon finds no rosidl_typesupport_c). Added once.
  case ":${AMENT_PREFIX_PATH:-}:" in
    *":$VIRTUAL_ENV:"*) ;;
    *) export AMENT_PREFIX_PATH="$VIRTUAL_ENV${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}" ;;
  esac
  case ":${CMAKE_PREFIX_PATH:-}:" in
    *":$VIRTUAL_ENV:"*) ;;
    *) export CMAKE_PREFIX_PATH="$VIRTUAL_ENV${CMAKE_PREFIX_PATH:+:$CMAKE_PREFIX_PATH}" ;;
  esac
fi
# DDS never leaves this machine; pick your own ROS_DOMAIN_ID to stay apart from other runs
# on it. FOURPIN_DDS=loopback (default): discovery on loopback, and Fast DDS's profile
# config/fastdds_loopback.xml binds its sockets to 127.0.0.1 and drops a dead node from the
# graph within ~1.5 s (DDS default: 20 s); a FASTRTPS_DEFAULT_PROFILES_FILE of your own
# is kept. FOURPIN_DDS=network (a cell across hosts): ROS 2's defaults, subnet-wide.
export RMW_IMPLEMENTATION=${RMW_IMPLEMENTATION:-rmw_fastrtps_cpp}
_fp_dds="$_fp_root/config/fastdds_loopback.xml"
case "${FOURPIN_DDS:-loopback}" in
  network)
    export ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET
    if [ "${FASTRTPS_DEFAULT_PROFILES_FILE:-}" = "$_fp_dds" ]; then
      unset FASTRTPS_DEFAULT_PROFILES_FILE
    fi ;;
  *)
    [ "${FOURPIN_DDS:-loopback}" = loopback ] ||
      echo "env.sh: FOURPIN_DDS is loopback or network, not '$FOURPIN_DDS': loopback" >&2
    export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
    export FASTRTPS_DEFAULT_PROFILES_FILE="${FASTRTPS_DEFAULT_PROFILES_FILE:-$_fp_dds}" ;;
esac
export FOURPIN_ROOT="$_fp_root"
if [ "${1:-}" != "--no-workspace" ]; then
  if [ -n "${ZSH_VERSION:-}" ] && [ -f "$_fp_root/install/local_setup.zsh" ]; then
    # shellcheck source=/dev/null
    . "$_fp_root/install/local_setup.zsh"
  elif [ -f "$_fp_root/install/local_setup.bash" ]; then
    # shellcheck source=/dev/null
    . "$_fp_root/install/local_setup.bash"
  fi
fi
unset _fp_root _fp_dds
