"""The simulator: world, robot, scan, crowds, scenarios and generated rooms."""

DYNAMICS_REVISION = 4
"""Bumped whenever a change of the simulator changes what a seeded episode does, so that scores cached
from before it (``risknav select``'s pools) go stale instead of being reused. 2: a respawning pedestrian
waits until its start is 1 m clear of the robot (``RESPAWN_ROBOT_GAP_M``). 3: a replayed pedestrian that a
wall of the room held back makes up the lag gradually (``CATCH_UP_FRACTION``, ``CATCH_UP_MPS``). 4: a
goal-directed walker whose next waypoint lies behind a wall walks round it (:mod:`risknav.sim.crowd.detour`)
instead of pressing against it; rooms without inner walls are unchanged."""
