#!/usr/bin/env bash
# Make the project's venv able to import Debian's ROS 1 Python packages (rospy, sensor_msgs, std_msgs, std_srvs),
# which exist only for the system Python 3.11 in /usr/lib/python3/dist-packages.
#
# Why a .pth that APPENDS the directory: a .pth line is added to the END of sys.path, after the venv's own
# site-packages, so the venv's pinned packages (numpy, PyYAML, ...) always win and Debian's copies are only found
# for what the venv lacks (rospy and its pure-Python helpers). Nothing is copied; removing the file undoes it.
# Usage: scripts/link_ros_python.sh [VENV]   (default .venv). No-op when Debian's rospy is not installed.
set -euo pipefail
venv="${1:-.venv}"
dist=/usr/lib/python3/dist-packages
[ -d "$dist/rospy" ] || { echo "wildwalk: Debian's rospy not found in $dist; ROS tests will be skipped" >&2; exit 0; }
site="$("$venv/bin/python" -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')"
echo "$dist" > "$site/wildwalk_debian_ros.pth"
# Check: rospy imports, and numpy still comes from the venv.
"$venv/bin/python" - <<'PY'
import numpy, rospy, sys
assert "dist-packages" not in numpy.__file__, f"Debian's numpy shadows the venv's: {numpy.__file__}"
print(f"wildwalk: rospy from {rospy.__file__}; numpy {numpy.__version__} from {numpy.__file__}")
PY
