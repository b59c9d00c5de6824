"""The one small interface every crowd model implements, and the composite that runs several at once.

A crowd model drives a subset of the world's obstacles (its ``indices``): each control period the world
hands it a :class:`CrowdState` (where everyone is, the robot, the walls) and the model writes the velocity
each of its pedestrians wants for the coming period into ``desired[indices]``. The world then moves
everyone, slides them on walls and checks collisions: models never integrate positions themselves, so
collision handling has one home. A model that must *place* its pedestrians (a replayed pedestrian entering
the arena, one that respawns at its start) writes ``state.positions[i]`` directly in :meth:`update`, before
the world moves anyone; such jumps are never swept for collisions.

Models are plain Python objects holding numpy arrays (copyable with :func:`copy.deepcopy`, which is how a
privileged planner steps a copy of the world). All randomness comes from the generator passed in.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from risknav.types import FloatArray

IntArray = NDArray[np.int64]


@dataclass
class CrowdState:
    """What a crowd model may read each control period (world frame, SI units).

    ``positions``, ``velocities`` and ``radii`` cover *all* obstacles (``(N, 2)``, ``(N, 2)``, ``(N,)``),
    also those other models drive, so pedestrians can avoid every disc. ``velocities`` are the velocities
    of the last period (after wall sliding). ``walls`` is ``(M, 4)`` segments ``x0, y0, x1, y1`` including
    the arena's four. ``active`` is False for obstacles that are currently absent from the scene (replayed
    pedestrians before they enter or after they leave); absent obstacles are parked far away and must be
    ignored by reactive models.
    """

    time_s: float
    dt_s: float
    positions: FloatArray
    velocities: FloatArray
    radii: FloatArray
    active: NDArray[np.bool_]
    walls: FloatArray
    robot_position: FloatArray
    robot_velocity: FloatArray
    robot_radius_m: float


class CrowdModel:
    """Base class: a model drives the obstacles ``indices`` of the world."""

    name = "base"

    def __init__(self, indices: IntArray) -> None:
        self.indices = np.asarray(indices, dtype=np.int64)
        idx = self.indices
        # the same rows as a slice when they are consecutive (a slice assignment costs a quarter of a
        # fancy-indexed one, and each model writes its rows every period)
        contiguous = idx.size > 0 and bool(np.all(np.diff(idx) == 1))
        self.rows: slice | IntArray = slice(int(idx[0]), int(idx[-1]) + 1) if contiguous else idx

    def reset(self, state: CrowdState, rng: np.random.Generator, velocities: FloatArray) -> None:
        """Start of an episode (``state.positions`` are the spawned ones; a model may move its own).
        Write each pedestrian's velocity at the episode's start into ``velocities[self.indices]``."""

    def update(self, state: CrowdState, rng: np.random.Generator, desired: FloatArray) -> None:
        """Write the desired velocity ``(len(indices), 2)`` into ``desired[self.indices]``."""
        raise NotImplementedError


class CompositeCrowd:
    """Several models side by side, each over its own obstacles; updated in a fixed order (determinism)."""

    def __init__(self, models: list[CrowdModel], n_obstacles: int) -> None:
        self.models = models
        self.n = n_obstacles
        seen = np.concatenate([m.indices for m in models]) if models else np.zeros(0, np.int64)
        if seen.size != np.unique(seen).size or (seen.size and (seen.min() < 0 or seen.max() >= n_obstacles)):
            raise ValueError("crowd models must drive disjoint, valid obstacle indices")
        self.desired = np.zeros((n_obstacles, 2))

    def reset(self, state: CrowdState, rng: np.random.Generator) -> FloatArray:
        """Reset every model; the obstacles' velocities ``(N, 2)`` at the episode's start."""
        velocities = np.zeros((self.n, 2))
        for m in self.models:
            m.reset(state, rng, velocities)
        return velocities

    def update(self, state: CrowdState, rng: np.random.Generator) -> FloatArray:
        """Desired velocities ``(N, 2)`` of every obstacle for the coming control period."""
        self.desired[:] = 0.0
        for m in self.models:
            m.update(state, rng, self.desired)
        return self.desired
