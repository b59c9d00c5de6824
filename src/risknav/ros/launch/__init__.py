"""Launch files for the robot-side node: ROS 2 (``risknav_node.launch.py``, for ``ros2 launch``) and ROS 1
(the catkin-style package ``ros1/risknav``: ``roslaunch risknav node.launch`` once ``ROS_PACKAGE_PATH``
holds :data:`ROS1_PACKAGE_PATH`). Both start ``risknav ros1|ros2 node`` as it is on the ``PATH``, so
activate the environment risknav is installed in first. See docs/ros.md."""

from __future__ import annotations

from pathlib import Path

HERE = Path(__file__).parent
ROS2_LAUNCH_FILE = HERE / "risknav_node.launch.py"
ROS1_PACKAGE_PATH = HERE / "ros1"
ROS1_LAUNCH_FILE = ROS1_PACKAGE_PATH / "risknav" / "launch" / "node.launch"

# The launch arguments both files declare, with their defaults for a TurtleBot3 (LDS-01 at 5 Hz): each is
# passed to the node as the option of the same name. The ROS 2 file reads this table; a test keeps the
# ROS 1 file's <arg> defaults equal to it.
LAUNCH_ARGUMENTS: dict[str, tuple[str, str]] = {
    "policy": ("pretrained:k1", "pretrained:NAME or a policy file"),
    "scan_period_s": ("0.2", "the scanner's period in seconds (LDS-01: 0.2)"),
    "scan_timeout_s": ("0.5", "older scans stop the robot"),
    "odom_timeout_s": ("0.5", "older odometry stops the robot"),
    "goal_tolerance_m": ("0.2", "arrival distance"),
    "odom_frame": ("odom", "the only goal frame accepted"),
    "scan_topic": ("/scan", "sensor_msgs/LaserScan in"),
    "odom_topic": ("/odom", "nav_msgs/Odometry in"),
    "goal_topic": ("/goal_pose", "geometry_msgs/PoseStamped in"),
    "cmd_vel_topic": ("/cmd_vel", "geometry_msgs/Twist out"),
}


def node_command(generation: str, values: dict[str, str]) -> list[str]:
    """``risknav GENERATION node`` with one option per launch argument (``values`` fills the defaults)."""
    cmd = ["risknav", generation, "node"]
    for name, (default, _) in LAUNCH_ARGUMENTS.items():
        cmd += ["--" + name.replace("_", "-"), values.get(name, default)]
    return cmd
