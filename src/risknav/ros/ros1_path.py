"""Make ROS 1's message packages importable beside ROS 2's.

Both generations name their Python message packages alike (``std_msgs``, ``sensor_msgs``, ...). With the
``ros2`` extra in the same virtual environment, the venv's ROS 2 packages come first on ``sys.path``
(scripts/install-ros1.sh appends Debian's folder last, so the venv's numpy 2 wins), and rospy would find
ROS 2 classes. A ROS 1 process therefore loads exactly these packages from Debian's folder, before rospy
imports them; nothing else on the path changes.
"""

from __future__ import annotations

import importlib.machinery
import importlib.util
import sys

DEBIAN_DIST_PACKAGES = "/usr/lib/python3/dist-packages"
SHARED_NAMES = ("rosgraph_msgs", "std_msgs", "sensor_msgs", "geometry_msgs", "nav_msgs")


def prefer_debian_messages(folder: str = DEBIAN_DIST_PACKAGES) -> None:
    """Load each shared message package from ``folder`` (a no-op for one already loaded from there)."""
    for name in SHARED_NAMES:
        loaded = sys.modules.get(name)
        if loaded is not None and str(getattr(loaded, "__file__", "")).startswith(folder):
            continue
        spec = importlib.machinery.PathFinder.find_spec(name, [folder])
        if spec is None or spec.loader is None:
            raise ModuleNotFoundError(f"ROS 1 package {name} not in {folder}", name="rospy")
        for key in [k for k in sys.modules if k == name or k.startswith(name + ".")]:
            del sys.modules[key]
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        spec.loader.exec_module(module)
