#!/usr/bin/env bash
# ROS 1 for risknav: Debian's rospy and message packages, made visible to a virtual environment.
# Usage: scripts/install-ros1.sh VENV   (as root, or with sudo available)
# Debian installs them into the system dist-packages; a .pth file in the venv that sorts last appends that
# folder to sys.path after the venv's own site-packages, so the venv's numpy 2 (and everything else it
# has) still wins over Debian's. risknav never uses rospy.numpy_msg (it needs numpy 1).
set -euo pipefail
venv="${1:?usage: scripts/install-ros1.sh VENV}"
py="$venv/bin/python"
[ -x "$py" ] || { echo "install-ros1: no python at $py" >&2; exit 2; }
sudo=""
[ "$(id -u)" = 0 ] || sudo="sudo"
export DEBIAN_FRONTEND=noninteractive
$sudo apt-get update -q
$sudo apt-get install -y -q python3-rospy python3-sensor-msgs python3-geometry-msgs python3-nav-msgs \
  python3-std-msgs python3-rosmaster python3-roslaunch
site="$("$py" -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')"
echo "/usr/lib/python3/dist-packages" > "$site/zzz-risknav-ros1-debian.pth"
"$py" -c 'from risknav.ros.ros1_path import prefer_debian_messages; prefer_debian_messages()
import numpy, rospy, rosmaster, sensor_msgs.msg, nav_msgs.msg, geometry_msgs.msg
assert int(numpy.__version__.split(".")[0]) >= 2, numpy.__file__
print("ROS 1 ready: rospy from", rospy.__file__, "with numpy", numpy.__version__)'
