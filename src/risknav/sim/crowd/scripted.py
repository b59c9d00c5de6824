"""Scripted crowds: what velocity each obstacle wants at each moment.

The scripted crowd (SPEC 3.1-3.4) is non-cooperative: constant velocities re-sent every step, random
velocities redrawn on a period, or standing still. The world applies wall sliding on top.
"""

from __future__ import annotations

import numpy as np

from risknav.sim.crowd.base import CrowdModel, CrowdState, IntArray
from risknav.types import FloatArray


class ScriptedCrowd:
    """Per-obstacle constant, random (redrawn every ``redraw_s``) or static velocities.

    ``mode`` is ``0`` constant/static, ``1`` random per axis ``U(-s, s)``, ``2`` random polar (direction
    ``U(-pi, pi)``, speed ``U(0, s)``). Redraw clocks start at 0, so random obstacles draw at reset.
    """

    def __init__(
        self, base_velocity: FloatArray, mode: np.ndarray, speed_mps: FloatArray, redraw_s: FloatArray
    ) -> None:
        self.base_velocity = np.asarray(base_velocity, dtype=np.float64).reshape(-1, 2)
        self.mode = np.asarray(mode, dtype=np.int64)
        self.speed = np.asarray(speed_mps, dtype=np.float64)
        self.redraw_s = np.asarray(redraw_s, dtype=np.float64)
        self.random_idx = np.flatnonzero(self.mode > 0)
        self.velocity = self.base_velocity.copy()
        self.next_redraw_s = np.zeros(self.mode.shape[0])

    def reset(self, rng: np.random.Generator) -> FloatArray:
        self.velocity = self.base_velocity.copy()
        self.next_redraw_s = np.zeros(self.mode.shape[0])
        return self.update(0.0, rng)

    def update(self, time_s: float, rng: np.random.Generator) -> FloatArray:
        """Desired velocities ``(N, 2)`` at simulated time ``time_s`` (redrawing those that are due)."""
        if self.random_idx.size:
            due = self.random_idx[self.next_redraw_s[self.random_idx] <= time_s + 1e-9]
            if due.size:
                self._redraw(due, rng)
                # keep the schedule on its period even when a redraw lands between steps
                self.next_redraw_s[due] += self.redraw_s[due]
        return self.velocity

    def _redraw(self, idx: np.ndarray, rng: np.random.Generator) -> None:
        s = self.speed[idx]
        axis = self.mode[idx] == 1
        draws = rng.random((idx.size, 2))
        vx = np.where(axis, (2.0 * draws[:, 0] - 1.0) * s, 0.0)
        vy = np.where(axis, (2.0 * draws[:, 1] - 1.0) * s, 0.0)
        heading = (2.0 * draws[:, 0] - 1.0) * np.pi
        speed = draws[:, 1] * s
        self.velocity[idx, 0] = np.where(axis, vx, speed * np.cos(heading))
        self.velocity[idx, 1] = np.where(axis, vy, speed * np.sin(heading))


class ScriptedModel(CrowdModel):
    """:class:`ScriptedCrowd` behind the model interface (constant, random and static obstacles)."""

    name = "scripted"

    def __init__(self, indices: IntArray, crowd: ScriptedCrowd) -> None:
        super().__init__(indices)
        self.crowd = crowd

    def reset(self, state: CrowdState, rng: np.random.Generator, velocities: FloatArray) -> None:
        velocities[self.indices] = self.crowd.reset(rng)

    def update(self, state: CrowdState, rng: np.random.Generator, desired: FloatArray) -> None:
        desired[self.rows] = self.crowd.update(state.time_s, rng)
