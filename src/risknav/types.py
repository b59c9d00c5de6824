"""Small frozen records shared by every layer.

Only numpy is imported here: perception, risk and the ROS node exchange these records without ever
touching the simulator.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from enum import StrEnum

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


def fast_frozen_init(cls: type) -> type:
    """Give a ``frozen=True, slots=True`` dataclass an ``__init__`` that fills the slots through their
    descriptors: the generated one calls ``object.__setattr__`` per field, and these records are built
    several times per env step (measured: 2.1 us against 1.2 us for a :class:`Pose2D`). Same signature,
    defaults and behaviour; the instances stay frozen (assignment still raises)."""
    fields = [f for f in dataclasses.fields(cls) if f.init]
    ns: dict[str, object] = {}
    params, body = [], []
    for i, f in enumerate(fields):
        ns[f"_set{i}"] = getattr(cls, f.name).__set__
        if f.default is not dataclasses.MISSING:
            ns[f"_default{i}"] = f.default
            params.append(f"{f.name}=_default{i}")
        else:
            params.append(f.name)
        body.append(f"    _set{i}(self, {f.name})")
    exec(f"def __init__(self, {', '.join(params)}):\n" + "\n".join(body), ns)
    init = ns["__init__"]
    init.__qualname__ = f"{cls.__qualname__}.__init__"  # type: ignore[attr-defined]
    cls.__init__ = init  # type: ignore[misc]
    return cls


@fast_frozen_init
@dataclass(frozen=True, slots=True)
class Pose2D:
    """A planar pose in the world frame: position (m) and heading (rad, counter-clockwise from +x)."""

    x: float
    y: float
    theta: float

    @property
    def position(self) -> FloatArray:
        return np.array([self.x, self.y], dtype=np.float64)


@fast_frozen_init
@dataclass(frozen=True, slots=True)
class EgoState:
    """What the robot knows of itself: odometry pose, commanded/measured velocity, footprint radius."""

    pose: Pose2D
    v_mps: float
    w_radps: float
    radius_m: float = 0.105

    @property
    def velocity_world(self) -> FloatArray:
        """The robot's linear velocity as a world-frame vector (m/s)."""
        return np.array(
            [self.v_mps * math.cos(self.pose.theta), self.v_mps * math.sin(self.pose.theta)],
            dtype=np.float64,
        )


@fast_frozen_init
@dataclass(frozen=True, slots=True)
class Scan:
    """A planar laser scan in the ROS ``sensor_msgs/LaserScan`` convention.

    Beam ``i`` points at ``angle_min_rad + i * angle_increment_rad`` in the robot frame. A beam with no
    return within ``range_max_m`` holds ``inf``; invalid readings may hold ``nan`` or ``0``.
    """

    ranges_m: FloatArray
    angle_min_rad: float = 0.0
    angle_increment_rad: float = 2.0 * math.pi / 360.0
    range_min_m: float = 0.105
    range_max_m: float = 0.6
    stamp_s: float = 0.0

    @property
    def n_beams(self) -> int:
        return int(self.ranges_m.shape[0])

    def angles_rad(self) -> FloatArray:
        return self.angle_min_rad + self.angle_increment_rad * np.arange(self.n_beams, dtype=np.float64)


@fast_frozen_init
@dataclass(frozen=True, slots=True)
class TrackSet:
    """Obstacles as perception reports them (or as the oracle copies them from ground truth).

    Arrays are row-aligned, world frame: ``ids (M,)``, ``positions_world (M, 2)``, ``velocities_world
    (M, 2)``, ``radii_m (M,)``. An array layout rather than a list of objects keeps the per-step cost
    flat in the number of obstacles.
    """

    ids: NDArray[np.int64]
    positions_world: FloatArray
    velocities_world: FloatArray
    radii_m: FloatArray

    @staticmethod
    def empty() -> TrackSet:
        """The track set without tracks (one shared record: its arrays hold no element to change)."""
        return _EMPTY_TRACKS

    def __len__(self) -> int:
        return int(self.ids.shape[0])


_EMPTY_TRACKS = TrackSet(
    ids=np.zeros(0, dtype=np.int64),
    positions_world=np.zeros((0, 2)),
    velocities_world=np.zeros((0, 2)),
    radii_m=np.zeros(0),
)


class Outcome(StrEnum):
    """How an episode ended (or ``RUNNING`` while it has not)."""

    RUNNING = "running"
    SUCCESS = "success"
    COLLISION = "collision"
    TIMEOUT = "timeout"
