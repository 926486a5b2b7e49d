#!/usr/bin/env bash
# System libraries that PyPI cannot provide: Mesa's EGL (llvmpipe) for headless CPU rendering; ROS 1 (Debian).
# Installs only what is missing, and only when we can (root, apt available).
set -euo pipefail
need=()
ldconfig -p | grep -q 'libEGL.so.1' || need+=(libegl1)
ldconfig -p | grep -q 'libEGL_mesa.so.0' || need+=(libegl-mesa0)
[ -e /usr/lib/x86_64-linux-gnu/dri/swrast_dri.so ] || [ -e /usr/lib/aarch64-linux-gnu/dri/swrast_dri.so ] || need+=(libgl1-mesa-dri)
# ROS 1 for the real-robot driver and its emulator tests (tests/ros): a real roscore, rospy and the messages.
command -v roscore >/dev/null || need+=(ros-core)
for p in rospy sensor_msgs std_msgs std_srvs; do
  [ -d "/usr/lib/python3/dist-packages/$p" ] || need+=("python3-${p//_/-}")
done
if [ ${#need[@]} -eq 0 ]; then exit 0; fi
if [ "$(id -u)" -ne 0 ] || ! command -v apt-get >/dev/null; then
  echo "wildwalk: please install these system packages: ${need[*]}" >&2; exit 1
fi
echo "wildwalk: installing system packages: ${need[*]}"
apt-get update -qq
DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${need[@]}" >/dev/null
