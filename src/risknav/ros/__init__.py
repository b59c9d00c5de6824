"""The policy on a robot: ROS 2 and ROS 1 nodes, a simulator bridge and a lock-step demo (SPEC 10).

``core`` (scan, odometry and goal to a velocity command), ``lockstep`` and ``bridge`` hold all the logic
and import no ROS; ``ros2`` (rclpy) and ``ros1`` (rospy) are thin transports, imported only by the
``risknav ros2 ...`` and ``risknav ros1 ...`` commands, so ``import risknav`` never needs ROS.
"""
