"""The simulator: world, robot, scan, crowds, scenarios and generated rooms."""

DYNAMICS_REVISION = 2
"""Bumped whenever a change of the simulator changes what a seeded episode does, so that scores cached
from before it (``risknav select``'s pools) go stale instead of being reused. 2: a respawning pedestrian
waits until its start is 1 m clear of the robot (``RESPAWN_ROBOT_GAP_M``)."""
