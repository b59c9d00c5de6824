"""ROS 2 launch file: the risknav node on a robot (TurtleBot3 defaults).

    ros2 launch $(python -c "import risknav.ros.launch as l; print(l.ROS2_LAUNCH_FILE)") \
        policy:=pretrained:crowd scan_period_s:=0.2

Every launch argument is in ``risknav.ros.launch.LAUNCH_ARGUMENTS`` and becomes the node option of the same
name; the node itself is ``risknav ros2 node`` from the active environment (no colcon package needed)."""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, ExecuteProcess
from launch.substitutions import LaunchConfiguration

from risknav.ros.launch import LAUNCH_ARGUMENTS


def generate_launch_description() -> LaunchDescription:
    declared = [
        DeclareLaunchArgument(name, default_value=default, description=text)
        for name, (default, text) in LAUNCH_ARGUMENTS.items()
    ]
    cmd: list[object] = ["risknav", "ros2", "node"]
    for name in LAUNCH_ARGUMENTS:
        cmd += ["--" + name.replace("_", "-"), LaunchConfiguration(name)]
    node = ExecuteProcess(cmd=cmd, name="risknav_node", output="screen", sigterm_timeout="5")
    return LaunchDescription([*declared, node])
