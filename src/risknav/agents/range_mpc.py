"""``baseline:range-mpc``: the reference planner held to what the robot's laser can reach.

``baseline:oracle-mpc`` sees every obstacle's true future at any distance. This variant asks what a
planner that plans well but senses like the robot could do: each control step it knows only the obstacles
whose surface lies within the laser's range ``l_max`` (0.6 m, SPEC 2) of the robot's centre, with their
true positions and current velocities, and predicts them at constant velocity over its horizon; the
others do not exist for it. There are no clone rollouts (they would tell it the future), so each step it
takes the best candidate of the screening stage of ``oracle-mpc`` (same candidates, costs, horizon and
guide field, the field built from the slow obstacles it sees). It keeps the map of walls, which a mapless
robot does not have.

It is a comparison, not a bound: it reacts only to what is in range and expects it to go straight on,
so a policy that has learned where pedestrians come from (keeping to one side of a corridor before the
stream is in sight) can do better than it. Where it does well, 0.6 m of sight is enough (given the
obstacles' true velocities); where it fails, look at the oracle (docs/baselines.md, "range-mpc").
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from risknav.agents.baselines import _to_action
from risknav.agents.oracle_mpc import OracleMPC
from risknav.types import FloatArray

if TYPE_CHECKING:
    from risknav.env.crowd_nav_env import CrowdNavEnv

_FAR_M = 1.0e6  # where an unseen obstacle is put for the screening kernel


class RangeMPC(OracleMPC):
    """``oracle-mpc``'s screening on constant-velocity predictions of the obstacles within ``l_max``."""

    kind = "range-mpc"

    def __init__(self, k: int | None = None, scan_sectors: int = 360, perception: str = "lidar") -> None:
        super().__init__(k, scan_sectors, perception)
        self._commands_prev: FloatArray | None = None

    def bind(self, env: CrowdNavEnv) -> None:
        super().bind(env)
        self.range_m = float(env.world.lidar_cfg.range_max_m)
        self._commands_prev = None

    def _seen(self, pose: FloatArray) -> tuple[NDArray[np.bool_], FloatArray, FloatArray, FloatArray]:
        assert self.env is not None
        world = self.env.world
        pos, radii = world.obstacle_positions, world.obstacle_radii
        gap = np.hypot(pos[:, 0] - pose[0], pos[:, 1] - pose[1]) - radii
        seen = world.obstacle_active & (gap <= self.range_m)
        return seen, pos[seen], world.obstacle_velocities[seen], radii[seen]

    def _predict(
        self, seen: NDArray[np.bool_], pos: FloatArray, vel: FloatArray, nominal: FloatArray
    ) -> FloatArray:
        """Where the obstacles in sight (``seen``, at ``pos`` moving at ``vel``) will be at each step of the
        horizon ``(H + 1, n_seen, 2)``: straight on at their current velocity."""
        steps = np.arange(self.horizon_steps + 1, dtype=np.float64)[:, None, None] * self.robot.dt_s
        return np.ascontiguousarray(pos[None] + steps * vel[None])

    def act(self, obs: NDArray[np.float32]) -> NDArray[np.float32]:
        if self.env is None:
            raise RuntimeError(f"{self.name} plans on the true world: bind(env) after every env.reset()")
        world = self.env.world
        rc = self.robot
        h = self.horizon_steps
        pose = self._pose(world)
        seen, pos, vel, radii = self._seen(pose)
        self._refresh_guide(world, world.obstacle_positions, seen)  # from the slow obstacles in sight
        nominal = np.zeros((h, 2))
        if self._commands_prev is not None:
            nominal[:-1] = self._commands_prev[1:]
            nominal[-1] = self._commands_prev[-1]
        if pos.shape[0]:
            predicted = self._predict(seen, pos, vel, nominal)
        else:  # the kernel wants at least one obstacle: one far away
            predicted = np.full((h + 1, 1, 2), _FAR_M)
            radii = np.zeros(1)
        score = self._screen_candidates(
            pose, world.goal, nominal, predicted, np.ascontiguousarray(radii), world.walls
        )
        best = int(np.argmin(score))
        self._commands_prev = self._commands[best].copy()
        self.stats["steps"] += 1
        v, w = self._commands_prev[0]
        return _to_action(float(v), float(w), rc)
