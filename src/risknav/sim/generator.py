"""Procedurally generated rooms for training across crowds (docs/design.md, "Training across crowds").

:func:`generate_scenario` draws one room from :class:`GeneratorParams`: a rectangular arena, a wall
layout (open, a partition with a door, a corridor, or loose wall segments), a start and a goal that a
robot can drive between, and a crowd that mixes every model (scripted constant and random discs, static
clutter, random walkers, social-force and ORCA pedestrians with a random robot awareness), optionally
over a replayed recording that no test suite uses. The result is an ordinary :class:`Scenario` record of
explicit obstacles, so it writes to TOML and reads back to an equal record, and it spawns like any other.

A room is a function of its seed: :func:`generated_scenario` seeds a fresh generator and names the room
``gen-<seed>`` (``gen-<preset>-<seed>`` for a preset of :mod:`risknav.sim.mix`). Training draws seeds
below ``VALIDATION_SEED``; the validation rooms are ``VALIDATION_SEED + i``, never trained on.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, replace
from functools import lru_cache
from typing import Any

import numpy as np
from scipy import ndimage

from risknav.config import ConfigError, check
from risknav.sim.collision import disc_segment_distance
from risknav.sim.scenario import REACTIVE_MOTIONS, ObstacleSpec, ReplaySpec, Scenario
from risknav.types import FloatArray

GENERATOR_MOTIONS = ("constant", "random", "static", "random-walk", "social-force", "orca")
"""The crowd models a generated member can have, in the order of ``GeneratorParams.motion_weights``."""
LAYOUTS = ("open", "partition", "corridor", "segments")
"""The wall layouts, in the order of ``GeneratorParams.layout_weights``."""
TRAINING_REPLAYS = ("ethucy/crowds_zara02.txt", "ethucy/uni_examples.txt")
"""Recordings that no test suite replays (``sim/social.py`` keeps them out), so training may use them."""

GENERATED = "generated"
GENERATOR_PRESETS: dict[str, dict[str, Any]] = {
    GENERATED: {},
    # every member a reactive pedestrian (social force or ORCA, random awareness), no replay
    "generated-reactive": {"motion_weights": (0.0, 0.0, 0.0, 0.0, 1.0, 1.0), "replay_probability": 0.0},
    # every room replays a training-only recording (plus half the usual explicit members)
    "generated-replay": {"replay_probability": 1.0},
    # the paper's kind of crowd in generated rooms: scripted and static discs only
    "generated-scripted": {"motion_weights": (1.0, 1.0, 1.0, 0.0, 0.0, 0.0), "replay_probability": 0.0},
    # streams: constant-velocity discs that never yield, in one or two flows, up to faster than the robot
    # (0.22 m/s), so that some close in on it from behind or the side (docs/design.md)
    "generated-stream": {
        "motion_weights": (1.0, 0.0, 0.0, 0.0, 0.0, 0.0),
        "speed_mps": (0.12, 0.3),
        "count": (4, 14),
        "flows": (1, 2),
        "replay_probability": 0.0,
    },
    # interceptors: 1-6 constant-velocity discs that never yield, each aimed to cross the robot's straight
    # route when the robot gets there, from any side (behind included), up to faster than the robot: the
    # situations where the learned policies get hit (docs/design.md, "Did it see them coming?")
    "generated-intercept": {
        "motion_weights": (1.0, 0.0, 0.0, 0.0, 0.0, 0.0),
        "speed_mps": (0.15, 0.3),
        "count": (1, 6),
        "intercept_probability": 1.0,
        "replay_probability": 0.0,
    },
    # the same aim for pedestrians who ignore the robot: 2-8 social-force and ORCA walkers, each timed to
    # cross the robot's route, walking on past it to a goal beyond; they avoid each other, not the robot
    "generated-intercept-blind": {
        "motion_weights": (0.0, 0.0, 0.0, 0.0, 1.0, 1.0),
        "speed_mps": (0.15, 0.3),
        "count": (2, 8),
        "intercept_probability": 1.0,
        "unaware_probability": 1.0,
        "replay_probability": 0.0,
    },
    # the v1 tests' fast crowds in generated open rooms: 4-14 constant-velocity discs at 0.2-0.3 m/s
    # (faster than the robot), all in one flow going the robot's way, towards it, or across its route (a
    # validation preset: docs/design.md, "Choosing among runs")
    "generated-fast": {
        "layout_weights": (1.0, 0.0, 0.0, 0.0),
        "motion_weights": (1.0, 0.0, 0.0, 0.0, 0.0, 0.0),
        "speed_mps": (0.2, 0.3),
        "count": (4, 14),
        "flows": (1, 1),
        "route_flows": True,
        "replay_probability": 0.0,
    },
    # blind corridors: a 1.0-1.8 m corridor along an oblong room, 3-10 person-sized social-force and ORCA
    # walkers who ignore the robot, half of them timed to meet it on its way; the kind of scene where
    # the learned policies react too late (a validation preset: docs/design.md, "Choosing among runs")
    "generated-corridor-blind": {
        "arena_m": (4.0, 6.0),
        "square_probability": 0.0,
        "layout_weights": (0.0, 0.0, 1.0, 0.0),
        "motion_weights": (0.0, 0.0, 0.0, 0.0, 1.0, 1.0),
        "count": (3, 10),
        "radius_m": (0.12, 0.25),
        "speed_mps": (0.1, 0.3),
        "intercept_probability": 0.5,
        "unaware_probability": 1.0,
        "replay_probability": 0.0,
    },
    # blind crowds: an open room of 8-16 person-sized walkers who avoid each other but not the robot, a
    # third of them timed to cross its route (a validation preset, as above)
    "generated-crowd-blind": {
        "layout_weights": (1.0, 0.0, 0.0, 0.0),
        "motion_weights": (0.0, 0.0, 0.0, 0.0, 1.0, 1.0),
        "count": (8, 16),
        "radius_m": (0.12, 0.25),
        "speed_mps": (0.1, 0.3),
        "intercept_probability": 0.3,
        "unaware_probability": 1.0,
        "replay_probability": 0.0,
    },
    # blind lanes: 2-8 person-sized walkers who ignore the robot, most of them in single file along its
    # route, towards it or (one in four) from behind it, reappearing at their start when they arrive, in
    # an open room or a corridor; the counterpart of the head-on streams and overtakers of the social
    # suite, designed after its results (a validation preset: docs/design.md, "A lane of blind walkers")
    "generated-lane-blind": {
        "layout_weights": (0.7, 0.0, 0.3, 0.0),
        "motion_weights": (0.0, 0.0, 0.0, 0.0, 1.0, 1.0),
        "count": (2, 8),
        "radius_m": (0.12, 0.25),
        "speed_mps": (0.1, 0.3),
        "lane_probability": 0.7,
        "unaware_probability": 1.0,
        "replay_probability": 0.0,
    },
}
"""Named generator settings, each a set of overrides of the base :class:`GeneratorParams`; the rooms of
preset ``generated-X`` are named ``gen-X-<seed>``."""
ROOM_NAME = re.compile(r"gen((?:-[a-z]+)*)-(\d+)")

ROBOT_RADIUS_M = 0.105  # TurtleBot3 footprint (SPEC 1): the free-space grid is inflated by it
GRID_M = 0.05
_ROBOT_FREE_M = ROBOT_RADIUS_M + 0.03  # a cell is free when a robot disc (plus 3 cm) fits there
_REPLAY_ROOM_SPAN_M = 14.0  # the ETH/UCY scenes span about 16 x 14 m
_MAX_ATTEMPTS = 50
INTERCEPT_ROBOT_MPS = 0.2
"""The robot speed an interceptor is timed for (a TurtleBot3 tops out at 0.22 m/s)."""
LANE_WIDTH_M = 0.15
"""Half-width of the lane along the robot's route that a lane walker keeps to (``lane_probability``)."""


@dataclass(frozen=True)
class GeneratorParams:
    """The distribution generated rooms are drawn from (every range is ``[lo, hi]``, drawn uniformly)."""

    arena_m: tuple[float, float] = (3.0, 6.0)
    """Each side of the rectangular arena (m)."""
    square_probability: float = 0.3
    """Probability that the arena is square."""
    layout_weights: tuple[float, ...] = (0.3, 0.3, 0.2, 0.2)
    """Relative weights of the layouts ``open``, ``partition``, ``corridor``, ``segments``."""
    door_m: tuple[float, float] = (0.7, 1.2)
    """Width of a partition's door (m); 0.7 m leaves a TurtleBot3 0.24 m on each side."""
    corridor_m: tuple[float, float] = (1.0, 1.8)
    """Width of a corridor between two parallel walls (m)."""
    count: tuple[int, int] = (0, 14)
    """Number of explicit crowd members (halved when a recording is replayed too)."""
    radius_m: tuple[float, float] = (0.03, 0.25)
    speed_mps: tuple[float, float] = (0.0, 0.3)
    awareness: tuple[float, float] = (0.0, 1.0)
    """``robot_awareness`` of reactive members."""
    unaware_probability: float = 0.0
    """Probability that a reactive member ignores the robot (awareness 0) instead of drawing from
    ``awareness``: a point mass at the paper's non-cooperative crowd. At 0 no number is drawn for it, so
    rooms are exactly those of a generator without the option."""
    motion_weights: tuple[float, ...] = (1.0, 1.0, 1.0, 1.0, 1.0, 1.0)
    """Relative weights of ``constant``, ``random``, ``static``, ``random-walk``, ``social-force``,
    ``orca`` members."""
    flows: tuple[int, int] = (0, 0)
    """Number of flow directions of a room (drawn uniformly): above 0, every ``constant`` member moves in
    one of the room's flows (a direction ``U(-pi, pi)`` per flow, each member's within
    ``flow_spread_rad`` of it) instead of its own direction. At ``(0, 0)`` nothing is drawn for it, so
    rooms are exactly those of a generator without the option."""
    flow_spread_rad: float = 0.3
    route_flows: bool = False
    """Draw each flow relative to the robot's route instead of ``U(-pi, pi)``: the start-goal bearing plus
    a quarter turn drawn uniformly from 0 (the flow goes the robot's way: the paper's ``ahead``), pi/2,
    pi (``towards``) and -pi/2 (``crossing``, from either side: half the rooms). Off by default, and then
    nothing is drawn for it."""
    intercept_probability: float = 0.0
    """Probability that a ``constant`` or reactive member is aimed at the robot's route: placed so that,
    moving at its speed in a random direction, it reaches a point of the straight start-goal line when a
    robot driving that line at ``INTERCEPT_ROBOT_MPS`` would (time jittered by +-25 %), with no wall in
    between; a reactive member walks on to a goal 1-2 m beyond that point. A member that cannot be placed
    so keeps an ordinary placement. At 0 nothing is drawn for it, so rooms are exactly those of a
    generator without the option."""
    lane_probability: float = 0.0
    """Probability that a reactive member walks along the robot's route: placed within +-``LANE_WIDTH_M``
    of the straight start-goal line and walking parallel to it, either towards the robot (from 35-110 %
    of the route to a point 0.5-1.5 m behind the start) or, one time in four, with it (from 0.6-1.5 m
    behind the start to a point 0.5-1.5 m past the goal; an end beyond the room is pulled in to its
    edge), reappearing at its start when it arrives, so a few of them make a single-file stream. A
    member whose lane is under 1 m long or meets a wall keeps an ordinary placement. At 0 nothing is
    drawn for it, so rooms are exactly those of a generator without the option."""
    replay_probability: float = 0.15
    """Probability that the room also replays a recorded crowd."""
    replay_files: tuple[str, ...] = TRAINING_REPLAYS
    """Recordings to replay (relative to the shipped scenario folder, or absolute)."""
    replay_radius_m: tuple[float, float] = (0.08, 0.22)
    replay_speed_mps: tuple[float, float] = (0.1, 0.3)
    """Mean walking speed of the replayed people in the arena (sets the time scale)."""
    time_limit_s: float = 90.0
    min_start_goal_m: float = 1.5
    wall_clearance_m: float = 0.3
    """Distance from the start and the goal to every wall."""
    crowd_clearance_m: float = 0.4
    """Gap kept between a member and the robot's footprint (and the goal) at the start."""
    jitter_position_m: float = 0.05
    jitter_heading_rad: float = 0.1

    def __post_init__(self) -> None:
        for name, lo, hi in (
            ("arena_m", 3.0, 50.0),
            ("door_m", 0.5, 10.0),  # a robot has to pass a door and a corridor
            ("corridor_m", 0.5, 10.0),
            ("count", 0, 200),
            ("radius_m", 0.005, 1.0),
            ("speed_mps", 0.0, 5.0),
            ("awareness", 0.0, 1.0),
            ("replay_radius_m", 0.005, 1.0),
            ("replay_speed_mps", 0.01, 5.0),
        ):
            _check_range(name, getattr(self, name), lo, hi)
        check(all(isinstance(c, int) for c in self.count), f"count must be two integers, got {self.count}")
        check(
            len(self.flows) == 2
            and all(isinstance(f, int) for f in self.flows)
            and 0 <= self.flows[0] <= self.flows[1] <= 8,
            f"flows must be two integers [a, b] with 0 <= a <= b <= 8, got {list(self.flows)}",
        )
        _check_weights("layout_weights", self.layout_weights, len(LAYOUTS))
        _check_weights("motion_weights", self.motion_weights, len(GENERATOR_MOTIONS))
        for name, lo, hi in (
            ("square_probability", 0.0, 1.0),
            ("unaware_probability", 0.0, 1.0),
            ("replay_probability", 0.0, 1.0),
            ("time_limit_s", 1.0, 3600.0),
            ("min_start_goal_m", 0.0, 10.0),
            ("wall_clearance_m", 0.15, 1.0),
            ("crowd_clearance_m", 0.0, 2.0),
            ("jitter_position_m", 0.0, 0.2),
            ("jitter_heading_rad", 0.0, math.pi),
            ("flow_spread_rad", 0.0, math.pi),
            ("intercept_probability", 0.0, 1.0),
            ("lane_probability", 0.0, 1.0),
        ):
            value = getattr(self, name)
            check(lo <= value <= hi, f"{name} must lie in [{lo}, {hi}], got {value}")
        check(self.replay_probability == 0.0 or len(self.replay_files) > 0, "replay_files is empty")


def _check_range(name: str, value: tuple[float, float], lo: float, hi: float) -> None:
    check(
        len(value) == 2 and lo <= value[0] <= value[1] <= hi,
        f"{name} must be [a, b] with {lo} <= a <= b <= {hi}, got {list(value)}",
    )


def _check_weights(name: str, value: tuple[float, ...], n: int) -> None:
    check(len(value) == n, f"{name} needs {n} weights, got {len(value)}")
    check(all(w >= 0 for w in value) and sum(value) > 0, f"{name} must be >= 0 with a positive sum")


def preset_params(preset: str, base: GeneratorParams | None = None) -> GeneratorParams:
    """The generator settings of a preset (an unknown preset is a :class:`ConfigError`)."""
    if preset not in GENERATOR_PRESETS:
        raise ConfigError(f"unknown generator preset '{preset}' (known: {', '.join(GENERATOR_PRESETS)})")
    return replace(base or GeneratorParams(), **GENERATOR_PRESETS[preset])


def room_prefix(preset: str) -> str:
    """Room names of a preset: ``generated`` -> ``gen-<seed>``, ``generated-X`` -> ``gen-X-<seed>``."""
    return "gen" + preset[len(GENERATED) :]


def room_by_name(name: str) -> Scenario | None:
    """The room a name like ``gen-900003`` or ``gen-reactive-12`` stands for (default base settings), or
    None when the name is not a room name."""
    m = ROOM_NAME.fullmatch(name)
    if m is None or GENERATED + (m.group(1) or "") not in GENERATOR_PRESETS:
        return None
    preset = GENERATED + (m.group(1) or "")
    return generated_scenario(int(m.group(2)), preset_params(preset), room_prefix(preset))


def generated_scenario(seed: int, params: GeneratorParams | None = None, prefix: str = "gen") -> Scenario:
    """The room of ``seed``: :func:`generate_scenario` on ``default_rng(seed)``, named ``<prefix>-<seed>``."""
    return generate_scenario(np.random.default_rng(seed), params, name=f"{prefix}-{seed}")


def generate_scenario(
    rng: np.random.Generator, params: GeneratorParams | None = None, name: str = "generated"
) -> Scenario:
    """One room drawn from ``params``, every choice from ``rng`` (a room whose start, goal or crowd does not
    fit is drawn again, so the result always validates and spawns)."""
    p = params or GeneratorParams()
    for _ in range(_MAX_ATTEMPTS):
        scenario = _attempt(rng, p, name)
        if scenario is not None:
            return scenario
    raise ConfigError(f"generator: no room fits after {_MAX_ATTEMPTS} attempts (fewer or smaller members?)")


# ------------------------------------------------------------------------------------------------ rooms
def _r(x: float, digits: int = 3) -> float:
    return float(round(float(x), digits))


def _point(rng: np.random.Generator, half_x: float, half_y: float) -> tuple[float, float]:
    x = _r(rng.uniform(-half_x, half_x))
    return x, _r(rng.uniform(-half_y, half_y))


def _pick(rng: np.random.Generator, weights: tuple[float, ...]) -> int:
    w = np.asarray(weights, dtype=np.float64)
    return int(np.searchsorted(np.cumsum(w), rng.random() * w.sum(), side="right").clip(0, w.size - 1))


def _attempt(rng: np.random.Generator, p: GeneratorParams, name: str) -> Scenario | None:
    width = _r(rng.uniform(*p.arena_m), 2)
    height = width if rng.random() < p.square_probability else _r(rng.uniform(*p.arena_m), 2)
    layout = LAYOUTS[_pick(rng, p.layout_weights)]
    walls, division = _walls(rng, p, layout, width, height)
    grid = _Grid(width, height, walls)
    ends = _start_goal(rng, p, grid, division)
    if ends is None:
        return None
    start, goal = ends
    heading = _r(rng.uniform(-math.pi, math.pi), 4)
    replay = _replay(rng, p, width, height) if rng.random() < p.replay_probability else None
    lo, hi = p.count
    count = int(rng.integers(lo, hi + 1))
    if replay is not None:
        count //= 2
    flows: tuple[float, ...] = ()
    if p.flows[1] > 0:
        n_flows = int(rng.integers(p.flows[0], p.flows[1] + 1))
        if p.route_flows:
            bearing = math.atan2(goal[1] - start[1], goal[0] - start[0])
            turns = rng.integers(0, 4, n_flows)  # ahead, crossing left, towards, crossing right
            flows = tuple(bearing + float(t) * math.pi / 2 for t in turns)
        else:
            flows = tuple(float(a) for a in rng.uniform(-math.pi, math.pi, n_flows))
    obstacles = _crowd(rng, p, grid, count, start, goal, flows)
    if obstacles is None:
        return None
    kinds = sorted({o.motion for o in obstacles})
    text = (
        f"Generated room {width} x {height} m ({layout}), {len(obstacles)} obstacles"
        + (f" ({', '.join(kinds)})" if kinds else "")
        + (f", replaying {replay.file}" if replay else "")
    )
    return Scenario(
        name=name,
        description=text,
        time_limit_s=float(p.time_limit_s),
        arena_width_m=width,
        arena_height_m=height,
        walls=tuple(walls),
        robot_start=start,
        robot_heading_rad=heading,
        goal=goal,
        jitter_position_m=float(p.jitter_position_m),
        jitter_heading_rad=float(p.jitter_heading_rad),
        obstacles=tuple(obstacles),
        replay=replay,
    )


Segment = tuple[float, float, float, float]


def _seg(x0: float, y0: float, x1: float, y1: float) -> Segment:
    return _r(x0), _r(y0), _r(x1), _r(y1)


def _walls(
    rng: np.random.Generator, p: GeneratorParams, layout: str, width: float, height: float
) -> tuple[list[Segment], tuple[int, float] | None]:
    """0-3 interior segments, and for a partition or a corridor the division ``(axis, at)`` that the
    start and the goal are usually placed on the two sides of (coordinate ``axis`` = 0: x, 1: y)."""
    hw, hh = width / 2, height / 2
    axis = int(rng.integers(0, 2))
    if layout == "partition":
        # a wall across the room at 25-75 % of its span, with one door (at an end, or in the middle)
        span, cross = (hw, hh) if axis == 0 else (hh, hw)
        at = rng.uniform(-0.5, 0.5) * span
        door = min(rng.uniform(*p.door_m), 2 * cross - 0.2)
        mid = rng.uniform(-cross + door / 2, cross - door / 2)
        pieces = [(-cross, mid - door / 2), (mid + door / 2, cross)]
        out = []
        for a, b in pieces:
            if b - a >= 0.15:
                out.append(_seg(at, a, at, b) if axis == 0 else _seg(a, at, b, at))
        return out, (axis, float(at))
    if layout == "corridor":
        # two parallel walls along the long axis; each end open (a gap to the outer wall) or closed
        axis = 0 if width >= height else 1
        length, cross = (hw, hh) if axis == 0 else (hh, hw)
        wide = min(rng.uniform(*p.corridor_m), 2 * cross - 0.8)
        centre = rng.uniform(-1, 1) * max(0.0, cross - wide / 2 - 0.7)
        ends = []
        for _ in range(2):
            gap = rng.uniform(0.0, 1.2)
            ends.append(0.0 if gap < 0.3 else max(gap, p.door_m[0]))
        a, b = -length + ends[0], length - ends[1]
        out = []
        for side in (-1.0, 1.0):
            c = centre + side * wide / 2
            out.append(_seg(a, c, b, c) if axis == 0 else _seg(c, a, c, b))
        return out, (axis, 0.0)
    if layout == "segments":
        out = []
        for _ in range(int(rng.integers(1, 4))):
            for _ in range(50):
                length = rng.uniform(0.5, min(2.0, 0.5 * min(width, height)))
                angle = (
                    float(rng.integers(0, 2)) * math.pi / 2 if rng.random() < 0.7 else rng.uniform(0, math.pi)
                )
                cx, cy = rng.uniform(-hw, hw), rng.uniform(-hh, hh)
                dx, dy = 0.5 * length * math.cos(angle), 0.5 * length * math.sin(angle)
                x0, y0, x1, y1 = cx - dx, cy - dy, cx + dx, cy + dy
                if max(abs(x0), abs(x1)) <= hw and max(abs(y0), abs(y1)) <= hh:
                    out.append(_seg(x0, y0, x1, y1))
                    break
        return out, None
    return [], None


class _Grid:
    """Free space for the robot on a 5 cm grid (walls inflated by its radius), with connected parts."""

    def __init__(self, width: float, height: float, walls: list[Segment]) -> None:
        hw, hh = width / 2, height / 2
        arena = [(-hw, -hh, hw, -hh), (hw, -hh, hw, hh), (hw, hh, -hw, hh), (-hw, hh, -hw, -hh)]
        self.segments = np.array(arena + list(walls), dtype=np.float64)
        self.xs = np.arange(-hw + GRID_M / 2, hw, GRID_M)
        self.ys = np.arange(-hh + GRID_M / 2, hh, GRID_M)
        gx, gy = np.meshgrid(self.xs, self.ys, indexing="ij")
        self.points = np.column_stack([gx.ravel(), gy.ravel()])
        self.wall_distance = _segment_distance(self.points, self.segments).reshape(gx.shape)
        self.free = self.wall_distance > _ROBOT_FREE_M
        self.labels = _label(self.free)

    def cell(self, q: tuple[float, float]) -> tuple[int, int]:
        i = int((q[0] - self.xs[0]) / GRID_M + 0.5)
        j = int((q[1] - self.ys[0]) / GRID_M + 0.5)
        return min(max(i, 0), self.xs.size - 1), min(max(j, 0), self.ys.size - 1)

    def wall_gap(self, q: tuple[float, float]) -> float:
        return float(disc_segment_distance(q[0], q[1], self.segments))

    def part(self, q: tuple[float, float]) -> int:
        return int(self.labels[self.cell(q)])

    def add_disc_if_connected(
        self, centre: tuple[float, float], radius: float, a: tuple[float, float], b: tuple[float, float]
    ) -> bool:
        """Add a standing disc to the obstacles unless it cuts ``a`` off from ``b``; True if added."""
        d = np.hypot(self.points[:, 0] - centre[0], self.points[:, 1] - centre[1]).reshape(self.free.shape)
        free = self.free & (d > radius + _ROBOT_FREE_M)
        labels = _label(free)
        part = int(labels[self.cell(a)])
        if part == 0 or int(labels[self.cell(b)]) != part:
            return False
        self.free, self.labels = free, labels
        return True


def _label(free: np.ndarray) -> np.ndarray:
    labels, _ = ndimage.label(free)
    return np.asarray(labels)


def _segment_distance(points: FloatArray, segments: FloatArray) -> FloatArray:
    """Distance from each point ``(P, 2)`` to the nearest of the segments ``(S, 4)``."""
    best = np.full(points.shape[0], np.inf)
    for x0, y0, x1, y1 in segments:
        ex, ey = x1 - x0, y1 - y0
        qx, qy = points[:, 0] - x0, points[:, 1] - y0
        t = np.clip((qx * ex + qy * ey) / max(ex * ex + ey * ey, 1e-12), 0.0, 1.0)
        np.minimum(best, np.hypot(qx - t * ex, qy - t * ey), out=best)
    return best


def _start_goal(
    rng: np.random.Generator, p: GeneratorParams, grid: _Grid, division: tuple[int, float] | None
) -> tuple[tuple[float, float], tuple[float, float]] | None:
    """A start and a goal clear of the walls, far enough apart, in one connected part of free space; in
    divided rooms usually on the two sides of the division, so the door or corridor is on the route."""
    half = (grid.xs[-1] + GRID_M / 2 - p.wall_clearance_m, grid.ys[-1] + GRID_M / 2 - p.wall_clearance_m)
    cross = division is not None and rng.random() < 0.7
    for _ in range(300):
        s = _point(rng, *half)
        g = _point(rng, *half)
        if math.dist(s, g) < p.min_start_goal_m:
            continue
        if min(grid.wall_gap(s), grid.wall_gap(g)) < p.wall_clearance_m:
            continue
        part = grid.part(s)
        if part == 0 or grid.part(g) != part:
            continue
        if cross and division is not None:
            axis, at = division
            if (s[axis] - at) * (g[axis] - at) > 0:
                continue
        return s, g
    return None


def _crowd(
    rng: np.random.Generator,
    p: GeneratorParams,
    grid: _Grid,
    count: int,
    start: tuple[float, float],
    goal: tuple[float, float],
    flows: tuple[float, ...] = (),
) -> list[ObstacleSpec] | None:
    """``count`` members clear of the start, the goal, the walls and each other (jitter included); a
    standing member never cuts the start off from the goal; ``constant`` members move along one of the
    ``flows`` (directions) when there are any."""
    hw, hh = grid.xs[-1] + GRID_M / 2, grid.ys[-1] + GRID_M / 2
    jit = p.jitter_position_m
    placed: list[tuple[tuple[float, float], float]] = []
    out = []
    for _ in range(count):
        motion = GENERATOR_MOTIONS[_pick(rng, p.motion_weights)]
        radius = _r(rng.uniform(*p.radius_m))
        speed = _r(rng.uniform(*p.speed_mps))
        if (
            (motion == "constant" or motion in REACTIVE_MOTIONS)
            and p.intercept_probability > 0.0
            and rng.random() < p.intercept_probability
        ):
            aimed = _interceptor(rng, p, grid, motion, radius, speed, start, goal, placed)
            if aimed is not None:
                placed.append((aimed.position, radius))
                out.append(aimed)
                continue
        if motion in REACTIVE_MOTIONS and p.lane_probability > 0.0 and rng.random() < p.lane_probability:
            walker = _lane_walker(rng, p, grid, motion, radius, speed, start, goal, placed)
            if walker is not None:
                placed.append((walker.position, radius))
                out.append(walker)
                continue
        for _ in range(300):
            q = _point(rng, hw - radius - jit, hh - radius - jit)
            if (
                math.dist(q, start) > p.crowd_clearance_m + radius + ROBOT_RADIUS_M + jit
                and math.dist(q, goal) > p.crowd_clearance_m + radius + jit
                and grid.wall_gap(q) >= radius + jit + 0.02
                and all(math.dist(q, c) >= radius + r + 2 * jit + 0.02 for c, r in placed)
            ):
                if motion == "static" and not grid.add_disc_if_connected(q, radius + jit, start, goal):
                    continue
                break
        else:
            return None
        placed.append((q, radius))
        member = _member(rng, p, grid, motion, q, radius, speed, flows)
        if member is None:
            return None
        out.append(member)
    return out


def _interceptor(
    rng: np.random.Generator,
    p: GeneratorParams,
    grid: _Grid,
    motion: str,
    radius: float,
    speed: float,
    start: tuple[float, float],
    goal: tuple[float, float],
    placed: list[tuple[tuple[float, float], float]],
) -> ObstacleSpec | None:
    """A member timed to cross the start-goal line where the robot will be (None if none fits in 100
    tries): a crossing point at 15-90 % of the route, the robot's time to it at ``INTERCEPT_ROBOT_MPS``
    (+-25 %), a random heading, and the start that many seconds back along it. A reactive member walks
    to a goal 1-2 m on past the crossing point (inside the room, no wall on the way), then loops back."""
    if speed < 0.05:
        return None
    hw, hh = grid.xs[-1] + GRID_M / 2, grid.ys[-1] + GRID_M / 2
    jit = p.jitter_position_m
    route = math.dist(start, goal)
    for _ in range(100):
        f = rng.uniform(0.15, 0.9)
        meet = (start[0] + f * (goal[0] - start[0]), start[1] + f * (goal[1] - start[1]))
        t = f * route / INTERCEPT_ROBOT_MPS * rng.uniform(0.75, 1.25)
        a = rng.uniform(-math.pi, math.pi)
        ux, uy = math.cos(a), math.sin(a)
        q = (_r(meet[0] - speed * t * ux), _r(meet[1] - speed * t * uy))
        if abs(q[0]) > hw - radius - jit or abs(q[1]) > hh - radius - jit:
            continue
        if _crowds(p, q, radius, start, goal, placed):
            continue
        if _line_wall_gap(grid, q, meet, max(2, int(speed * t / 0.05))) < radius + jit + 0.02:
            continue  # a wall on its way to the crossing point
        if motion == "constant":
            return ObstacleSpec(q, radius, "constant", velocity=(_r(speed * ux), _r(speed * uy)))
        on = rng.uniform(1.0, 2.0)
        g = (_r(meet[0] + on * ux), _r(meet[1] + on * uy))
        if abs(g[0]) > hw - radius - 0.05 or abs(g[1]) > hh - radius - 0.05:
            continue
        if _line_wall_gap(grid, meet, g, 20) < radius + 0.05:
            continue
        return _walker(rng, p, motion, q, radius, speed, g, "loop")
    return None


def _lane_walker(
    rng: np.random.Generator,
    p: GeneratorParams,
    grid: _Grid,
    motion: str,
    radius: float,
    speed: float,
    start: tuple[float, float],
    goal: tuple[float, float],
    placed: list[tuple[tuple[float, float], float]],
) -> ObstacleSpec | None:
    """A reactive member walking along the start-goal line, towards the robot or with it, respawning on
    arrival (``GeneratorParams.lane_probability``); None if none fits in 100 tries."""
    if speed < 0.05:
        return None
    hw, hh = grid.xs[-1] + GRID_M / 2, grid.ys[-1] + GRID_M / 2
    jit = p.jitter_position_m
    route = math.dist(start, goal)
    ux, uy = (goal[0] - start[0]) / route, (goal[1] - start[1]) / route
    for _ in range(100):
        towards = rng.random() >= 0.25
        side = rng.uniform(-LANE_WIDTH_M, LANE_WIDTH_M)
        o = (start[0] - side * uy, start[1] + side * ux)  # the lane's point abreast of the start
        ahead = _ray_room_extent(o, (ux, uy), hw - radius - jit, hh - radius - jit)
        behind = _ray_room_extent(o, (-ux, -uy), hw - radius - jit, hh - radius - jit)
        # along the lane (metres from the start): ends that leave the room are pulled in to its edge
        if towards:  # from ahead of the robot to behind it (at most to the room's edge behind it)
            a, b = min(rng.uniform(0.35, 1.1) * route, ahead), -min(rng.uniform(0.5, 1.5), behind)
        else:  # from behind it to past the goal
            a, b = -min(rng.uniform(0.6, 1.5), behind), min(route + rng.uniform(0.5, 1.5), ahead)
        if abs(a - b) < 1.0:
            continue
        q = (_r(start[0] + a * ux - side * uy), _r(start[1] + a * uy + side * ux))
        g = (_r(start[0] + b * ux - side * uy), _r(start[1] + b * uy + side * ux))
        if _crowds(p, q, radius, start, goal, placed):
            continue
        if _line_wall_gap(grid, q, g, max(2, int(abs(a - b) / 0.05))) < radius + jit + 0.02:
            continue  # a wall in the lane
        return _walker(rng, p, motion, q, radius, speed, g, "respawn")
    return None


def _ray_room_extent(o: tuple[float, float], u: tuple[float, float], hx: float, hy: float) -> float:
    """How far the ray from ``o`` along the unit vector ``u`` stays within ``|x| <= hx, |y| <= hy``."""
    far = math.inf
    for c, d, h in ((o[0], u[0], hx), (o[1], u[1], hy)):
        if abs(d) > 1e-9:
            far = min(far, ((h if d > 0 else -h) - c) / d)
    return max(0.0, far)


def _crowds(
    p: GeneratorParams,
    q: tuple[float, float],
    radius: float,
    start: tuple[float, float],
    goal: tuple[float, float],
    placed: list[tuple[tuple[float, float], float]],
) -> bool:
    """Whether a member at ``q`` would stand too near the robot's start, the goal or a placed member."""
    jit = p.jitter_position_m
    return (
        math.dist(q, start) <= p.crowd_clearance_m + radius + ROBOT_RADIUS_M + jit
        or math.dist(q, goal) <= p.crowd_clearance_m + radius + jit
        or any(math.dist(q, c) < radius + r + 2 * jit + 0.02 for c, r in placed)
    )


def _line_wall_gap(grid: _Grid, a: tuple[float, float], b: tuple[float, float], n: int) -> float:
    """The smallest wall gap at ``n + 1`` evenly spaced points of the segment from ``a`` to ``b``."""
    return min(
        grid.wall_gap((a[0] + (b[0] - a[0]) * i / n, a[1] + (b[1] - a[1]) * i / n)) for i in range(n + 1)
    )


def _member(
    rng: np.random.Generator,
    p: GeneratorParams,
    grid: _Grid,
    motion: str,
    q: tuple[float, float],
    radius: float,
    speed: float,
    flows: tuple[float, ...] = (),
) -> ObstacleSpec | None:
    if motion == "constant":
        if flows:
            flow = flows[int(rng.integers(0, len(flows)))]
            a = flow + rng.uniform(-p.flow_spread_rad, p.flow_spread_rad)
        else:
            a = rng.uniform(-math.pi, math.pi)
        return ObstacleSpec(q, radius, motion, velocity=(_r(speed * math.cos(a)), _r(speed * math.sin(a))))
    if motion == "random":
        return ObstacleSpec(
            q,
            radius,
            motion,
            speed_mps=speed,
            redraw_s=_r(rng.uniform(1.0, 6.0), 2),
            distribution=("axis", "polar")[int(rng.integers(0, 2))],
        )
    if motion == "static":
        return ObstacleSpec(q, radius, motion)
    if motion == "random-walk":
        turn = _r(rng.uniform(0.3, 2.0), 2)
        return ObstacleSpec(q, radius, motion, speed_mps=speed, turn_rate_std_radps=turn)
    # reactive: a goal in the free space of the member's part of the room, at least 1 m away
    hw, hh = grid.xs[-1] + GRID_M / 2, grid.ys[-1] + GRID_M / 2
    home = grid.part(q)
    for _ in range(300):
        g = _point(rng, hw - radius - 0.05, hh - radius - 0.05)
        reachable = home == 0 or grid.part(g) == home
        if math.dist(g, q) >= 1.0 and grid.wall_gap(g) >= radius + 0.05 and reachable:
            break
    else:
        return None
    arrival = ("loop", "loop", "respawn", "stop")[int(rng.integers(0, 4))]
    return _walker(rng, p, motion, q, radius, speed, g, arrival)


def _walker(
    rng: np.random.Generator,
    p: GeneratorParams,
    motion: str,
    q: tuple[float, float],
    radius: float,
    speed: float,
    goal: tuple[float, float],
    arrival: str,
) -> ObstacleSpec:
    """A reactive member walking to ``goal``, blind to the robot with ``unaware_probability``, else with
    an awareness drawn from ``awareness``."""
    blind = p.unaware_probability > 0.0 and rng.uniform() < p.unaware_probability
    return ObstacleSpec(
        q,
        radius,
        motion,
        speed_mps=speed,
        waypoints=(goal,),
        on_arrival=arrival,
        robot_awareness=0.0 if blind else _r(rng.uniform(*p.awareness), 2),
    )


def _replay(rng: np.random.Generator, p: GeneratorParams, width: float, height: float) -> ReplaySpec:
    """A recording scaled so its scene roughly fills the room and its people walk at the drawn speed."""
    file = p.replay_files[int(rng.integers(0, len(p.replay_files)))]
    duration, mean_speed, centre = _recording_facts(file)
    scale = _r(min(width, height) / (_REPLAY_ROOM_SPAN_M * rng.uniform(0.7, 1.1)), 4)
    time_scale = _r(rng.uniform(*p.replay_speed_mps) / (mean_speed * scale), 3)
    recorded_span = p.time_limit_s * time_scale
    return ReplaySpec(
        file=file,
        start_s=0.0,
        start_jitter_s=_r(max(0.0, duration - recorded_span), 1),
        space_scale=scale,
        time_scale=max(time_scale, 0.001),
        center=(_r(centre[0] + rng.uniform(-1.0, 1.0), 2), _r(centre[1] + rng.uniform(-1.0, 1.0), 2)),
        radius_m=_r(rng.uniform(*p.replay_radius_m)),
    )


@lru_cache(maxsize=16)
def _recording_facts(file: str) -> tuple[float, float, tuple[float, float]]:
    """Duration (s), mean walking speed (m/s) and bounding-box centre of a recording."""
    from risknav.sim.crowd.replay import load_recording, scene_summary

    summary = scene_summary(load_recording(ReplaySpec(file=file).path()))
    return summary.duration_s, max(summary.mean_speed_mps, 1e-3), summary.center
