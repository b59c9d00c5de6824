"""``baseline:sight-mpc``: the reference planner with the true future of what is in the laser's range only.

``baseline:range-mpc`` knows the obstacles within ``l_max`` (0.6 m, SPEC 2) and predicts them straight
on; ``baseline:oracle-mpc`` knows every obstacle's true future at any distance. This one sits between
them and separates the two things the robot lacks: each control step it knows exactly where every
obstacle now within ``l_max`` will be over its 3 s horizon (a copy of the world stepped with its own
nominal plan, so the random redraws, the replayed tracks and how reactive pedestrians answer that plan are
all in it), and nothing of the obstacles beyond, even those that will come into range before the horizon
ends. As in ``range-mpc`` it takes the best candidate of the screening stage each step (no verification:
a verified rollout would meet the unseen obstacles too) and keeps the map of walls.

Where it fails, a perfect prediction of everything in sight was not enough: the collision came from
someone not yet in range, or from someone in range whom no command could avoid any more. It is a
comparison, not a bound: like ``range-mpc`` it only reacts, and a policy that has learned where people
come from can do better (docs/baselines.md, "sight-mpc").
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from risknav.agents.range_mpc import RangeMPC
from risknav.types import FloatArray


class SightMPC(RangeMPC):
    """``range-mpc`` with the true future of the obstacles in range instead of a straight-on prediction."""

    kind = "sight-mpc"

    def _predict(
        self, seen: NDArray[np.bool_], pos: FloatArray, vel: FloatArray, nominal: FloatArray
    ) -> FloatArray:
        """The true positions of the ``seen`` obstacles over the horizon, on a copy of the world stepped
        with the ``nominal`` commands (the previous plan shifted by a step)."""
        assert self.env is not None
        sim = self.env.world.clone()
        h = self.horizon_steps
        future = np.empty((h + 1, int(seen.sum()), 2))
        future[0] = sim.obstacle_positions[seen]
        for k in range(h):
            sim.step(float(nominal[k, 0]), float(nominal[k, 1]))
            if self._noisy_scan:
                sim.scan()  # the environment scans after every step: keep the generators in step
            future[k + 1] = sim.obstacle_positions[seen]
        self.stats["rollouts"] += 1
        return np.ascontiguousarray(future)
