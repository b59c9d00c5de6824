"""Scenario records and their strict TOML format (SPEC 3.5).

A scenario is data: arena, walls, robot start, goal, jitter and obstacles. Every registered scenario is
shipped as a TOML file in ``risknav/sim/scenario_files/`` so users can copy one and edit it.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from risknav.config import ConfigError, RobotConfig

REPLAY_FRAMES_PER_S = 25.0
"""The ETH/UCY recordings' frame rate: a ``[replay]`` table's default ``frames_per_s``."""

SCRIPTED_MOTIONS = ("constant", "random", "static")
REACTIVE_MOTIONS = ("social-force", "orca")
MOTIONS = (*SCRIPTED_MOTIONS, "random-walk", *REACTIVE_MOTIONS)
CROWD_MOTIONS = ("random", "static", "random-walk", *REACTIVE_MOTIONS)
DISTRIBUTIONS = ("axis", "polar")
ON_ARRIVAL = ("stop", "loop", "respawn")
DEFAULT_TURN_RATE_STD = 1.0
ROBOT_CLEARANCE_M = RobotConfig().radius_m
"""A fixed start and goal must lie at least this far (the robot radius) from every wall."""


@dataclass(frozen=True)
class ObstacleSpec:
    """One disc obstacle. ``random`` motion redraws its velocity every ``redraw_s``: ``axis`` draws each
    component from ``U(-speed, speed)``, ``polar`` a direction ``U(-pi, pi)`` and a speed ``U(0, speed)``."""

    position: tuple[float, float]
    radius_m: float = 0.0505
    motion: str = "constant"
    velocity: tuple[float, float] = (0.0, 0.0)
    speed_mps: float = 0.0
    redraw_s: float = 12.0
    distribution: str = "axis"
    waypoints: tuple[tuple[float, float], ...] = ()
    """Reactive models: the points walked in order (a ``goal`` is one waypoint)."""
    on_arrival: str = "stop"
    robot_awareness: float = 1.0
    turn_rate_std_radps: float = DEFAULT_TURN_RATE_STD
    """random-walk: spread of the heading's random turn rate (rad/s per sqrt(s))."""

    @property
    def reactive(self) -> bool:
        return self.motion in REACTIVE_MOTIONS


@dataclass(frozen=True)
class RandomCrowdSpec:
    """``count`` obstacles placed uniformly at random (clear of the robot start, the goal and walls).

    ``radius_range_m`` (when set) draws each member's radius from ``U(lo, hi)`` instead of ``radius_m``;
    ``speed_range_mps`` likewise its speed. Reactive members (``social-force``, ``orca``) do not overlap
    at the start and each walks to a goal drawn at random in the arena at least ``goal_distance_m`` away;
    ``on_arrival = "loop"`` walks back and forth between its spawn point and that goal.
    """

    count: int
    radius_m: float = 0.0505
    motion: str = "random"
    speed_mps: float = 0.2
    redraw_s: float = 1.4
    distribution: str = "polar"
    clearance_m: float = 0.4
    radius_range_m: tuple[float, float] | None = None
    speed_range_mps: tuple[float, float] | None = None
    on_arrival: str = "loop"
    robot_awareness: float = 1.0
    goal_distance_m: float = 1.0
    turn_rate_std_radps: float = DEFAULT_TURN_RATE_STD

    def as_obstacle(self) -> ObstacleSpec:
        """The per-obstacle record every member shares (position, radius and speed are drawn per member)."""
        return ObstacleSpec(
            position=(0.0, 0.0),
            radius_m=self.radius_m,
            motion=self.motion,
            speed_mps=self.speed_mps,
            redraw_s=self.redraw_s,
            distribution=self.distribution,
            on_arrival=self.on_arrival,
            robot_awareness=self.robot_awareness,
            turn_rate_std_radps=self.turn_rate_std_radps,
        )


@dataclass(frozen=True)
class ReplaySpec:
    """A recorded crowd (ETH/UCY format) replayed as a scene (SPEC 3.6, the ``[replay]`` table).

    ``file`` is kept as written; relative paths resolve against ``base_dir`` (the TOML file's folder, or
    the shipped scenario folder for registered scenarios).
    """

    file: str
    start_s: float = 0.0
    start_jitter_s: float = 0.0
    space_scale: float = 1.0
    time_scale: float = 1.0
    center: tuple[float, float] | None = None
    radius_m: float = 0.06
    frames_per_s: float = REPLAY_FRAMES_PER_S
    """The recording's frame rate: recording time is ``frame / frames_per_s`` (25 for ETH/UCY files)."""
    base_dir: str = field(default="", compare=False)

    def path(self) -> Path:
        p = Path(self.file)
        if p.is_absolute():
            return p
        base = Path(self.base_dir) if self.base_dir else Path(__file__).with_name("scenario_files")
        return base / p


@dataclass(frozen=True)
class Scenario:
    name: str
    time_limit_s: float
    arena_width_m: float
    arena_height_m: float
    robot_start: tuple[float, float]
    robot_heading_rad: float
    goal: tuple[float, float]
    description: str = ""
    walls: tuple[tuple[float, float, float, float], ...] = ()
    random_start_goal: bool = False
    min_start_goal_m: float = 1.5
    wall_margin_m: float = 0.3
    jitter_position_m: float = 0.0
    jitter_heading_rad: float = 0.0
    obstacles: tuple[ObstacleSpec, ...] = ()
    crowd: RandomCrowdSpec | None = None
    replay: ReplaySpec | None = None
    source: str = field(default="", compare=False)

    @property
    def n_obstacles(self) -> int:
        return len(self.obstacles) + (self.crowd.count if self.crowd else 0)

    def max_steps(self, dt_s: float) -> int:
        return max(1, int(round(self.time_limit_s / dt_s)))


# ---------------------------------------------------------------------------------------------- parsing
_TOP_KEYS = {
    "name",
    "description",
    "time_limit_s",
    "arena",
    "walls",
    "robot",
    "goal",
    "jitter",
    "obstacles",
    "crowd",
    "replay",
}
_ARENA_KEYS = {"width_m", "height_m"}
_WALL_KEYS = {"start", "end"}
_ROBOT_KEYS = {"start", "heading_rad", "random", "wall_margin_m"}
_GOAL_KEYS = {"position", "random", "min_distance_m"}
_JITTER_KEYS = {"position_m", "heading_rad"}
_OBSTACLE_KEYS = {
    "position",
    "radius_m",
    "motion",
    "velocity",
    "speed_mps",
    "redraw_s",
    "distribution",
    "goal",
    "waypoints",
    "on_arrival",
    "robot_awareness",
    "turn_rate_std_radps",
}
_CROWD_KEYS = {
    "count",
    "radius_m",
    "radius_range_m",
    "motion",
    "speed_mps",
    "speed_range_mps",
    "redraw_s",
    "distribution",
    "clearance_m",
    "on_arrival",
    "robot_awareness",
    "goal_distance_m",
    "turn_rate_std_radps",
}
_REPLAY_KEYS = {
    "file",
    "start_s",
    "start_jitter_s",
    "space_scale",
    "time_scale",
    "center",
    "radius_m",
    "frames_per_s",
}
# which per-obstacle keys each motion takes (a key given to a motion it does not apply to is an error)
_APPLIES = {
    "constant": ("velocity",),
    "random": ("speed_mps", "redraw_s", "distribution"),
    "static": (),
    "random-walk": ("speed_mps", "turn_rate_std_radps"),
    "social-force": ("speed_mps", "goal", "waypoints", "on_arrival", "robot_awareness"),
    "orca": ("speed_mps", "goal", "waypoints", "on_arrival", "robot_awareness"),
}
_MOTION_KEYS = sorted({k for keys in _APPLIES.values() for k in keys})


class _Reader:
    def __init__(self, source: str) -> None:
        self.source = source

    def fail(self, key: str, message: str) -> ConfigError:
        return ConfigError(f"{self.source}: '{key}' {message}")

    def table(
        self, data: Mapping[str, Any], key: str, allowed: set[str], required: bool = True
    ) -> Mapping[str, Any]:
        value = data.get(key)
        if value is None:
            if required:
                raise self.fail(key, "is missing")
            return {}
        if not isinstance(value, Mapping):
            raise self.fail(key, "must be a table")
        self.keys(value, allowed, key)
        return value

    def keys(self, value: Mapping[str, Any], allowed: set[str], where: str) -> None:
        unknown = sorted(set(value) - allowed)
        if unknown:
            raise self.fail(f"{where}.{unknown[0]}" if where else unknown[0], "is not a known key")

    def number(
        self,
        data: Mapping[str, Any],
        key: str,
        where: str,
        default: float | None = None,
        lo: float = -math.inf,
        hi: float = math.inf,
    ) -> float:
        value = data.get(key, default)
        full = f"{where}.{key}" if where else key
        if value is None:
            raise self.fail(full, "is missing")
        if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
            raise self.fail(full, f"must be a finite number, got {value!r}")
        if not lo <= value <= hi:
            raise self.fail(full, f"must lie in [{lo}, {hi}], got {value}")
        return float(value)

    def point(
        self, data: Mapping[str, Any], key: str, where: str, default: Any = None
    ) -> tuple[float, float]:
        value = data.get(key, default)
        full = f"{where}.{key}"
        if value is None:
            raise self.fail(full, "is missing")
        if (
            not isinstance(value, list | tuple)
            or len(value) != 2
            or not all(
                isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v) for v in value
            )
        ):
            raise self.fail(full, f"must be a pair of finite numbers, got {value!r}")
        return float(value[0]), float(value[1])

    def points(self, data: Mapping[str, Any], key: str, where: str) -> tuple[tuple[float, float], ...]:
        value = data.get(key)
        full = f"{where}.{key}"
        if not isinstance(value, list) or not value:
            raise self.fail(full, f"must be a non-empty list of [x, y] points, got {value!r}")
        return tuple(self.point({key: v}, key, where) for v in value)

    def pair_range(
        self, data: Mapping[str, Any], key: str, where: str, lo: float, hi: float
    ) -> tuple[float, float] | None:
        if key not in data:
            return None
        a, b = self.point(data, key, where)
        if not lo <= a <= b <= hi:
            raise self.fail(f"{where}.{key}", f"must be [lo, hi] with {lo} <= lo <= hi <= {hi}, got {[a, b]}")
        return a, b

    def boolean(self, data: Mapping[str, Any], key: str, where: str, default: bool) -> bool:
        value = data.get(key, default)
        if not isinstance(value, bool):
            raise self.fail(f"{where}.{key}", f"must be true or false, got {value!r}")
        return value

    def choice(
        self, data: Mapping[str, Any], key: str, where: str, default: str, options: tuple[str, ...]
    ) -> str:
        value = data.get(key, default)
        full = f"{where}.{key}"
        if value not in options:
            raise self.fail(full, f"must be one of {options}, got {value!r}")
        return str(value)


def scenario_from_dict(data: Mapping[str, Any], source: str = "<scenario>") -> Scenario:
    """Validate a parsed TOML document into a :class:`Scenario`; errors name the key and the file."""
    r = _Reader(source)
    r.keys(data, _TOP_KEYS, "")
    name = data.get("name")
    if not isinstance(name, str) or not name:
        raise r.fail("name", "must be a non-empty string")
    description = data.get("description", "")
    if not isinstance(description, str):
        raise r.fail("description", "must be a string")
    time_limit = r.number(data, "time_limit_s", "", lo=0.15, hi=36_000.0)
    arena = r.table(data, "arena", _ARENA_KEYS)
    width = r.number(arena, "width_m", "arena", lo=0.5, hi=1000.0)
    height = r.number(arena, "height_m", "arena", lo=0.5, hi=1000.0)
    half_w, half_h = width / 2.0, height / 2.0

    def inside(p: tuple[float, float], key: str, margin: float = 0.0) -> None:
        if not (abs(p[0]) <= half_w - margin and abs(p[1]) <= half_h - margin):
            raise r.fail(key, f"{list(p)} lies outside the {width} x {height} m arena")

    walls_raw = data.get("walls", [])
    if not isinstance(walls_raw, list):
        raise r.fail("walls", "must be an array of tables ([[walls]])")
    walls = []
    for i, w in enumerate(walls_raw):
        where = f"walls[{i}]"
        if not isinstance(w, Mapping):
            raise r.fail(where, "must be a table")
        r.keys(w, _WALL_KEYS, where)
        a, b = r.point(w, "start", where), r.point(w, "end", where)
        if math.hypot(b[0] - a[0], b[1] - a[1]) < 1e-6:
            raise r.fail(where, "has zero length")
        walls.append((a[0], a[1], b[0], b[1]))

    robot = r.table(data, "robot", _ROBOT_KEYS)
    goal = r.table(data, "goal", _GOAL_KEYS)
    random_robot = r.boolean(robot, "random", "robot", False)
    random_goal = r.boolean(goal, "random", "goal", False)
    if random_robot != random_goal:
        raise r.fail("goal.random", "must equal robot.random (start and goal are drawn together)")
    if random_robot:
        for key, table, where in (
            ("start", robot, "robot"),
            ("heading_rad", robot, "robot"),
            ("position", goal, "goal"),
        ):
            if key in table:
                raise r.fail(f"{where}.{key}", "cannot be given with random = true")
    elif "min_distance_m" in goal or "wall_margin_m" in robot:
        raise r.fail(
            "goal.min_distance_m" if "min_distance_m" in goal else "robot.wall_margin_m",
            "only applies with random = true",
        )
    start = r.point(robot, "start", "robot", default=(0.0, 0.0) if random_robot else None)
    heading = r.number(
        robot, "heading_rad", "robot", default=0.0 if random_robot else None, lo=-2 * math.pi, hi=2 * math.pi
    )
    goal_pos = r.point(goal, "position", "goal", default=(0.0, 0.0) if random_goal else None)
    min_sep = r.number(goal, "min_distance_m", "goal", default=1.5, lo=0.0, hi=1000.0)
    margin = r.number(robot, "wall_margin_m", "robot", default=0.3, lo=0.0, hi=min(half_w, half_h))
    if not random_robot:
        for p, key in ((start, "robot.start"), (goal_pos, "goal.position")):
            inside(p, key)
            _clear_of_walls(r, p, key, half_w, half_h, walls)
    elif math.hypot(width - 2 * margin, height - 2 * margin) < min_sep:
        raise r.fail("goal.min_distance_m", "cannot be met inside the arena")

    jitter = r.table(data, "jitter", _JITTER_KEYS, required=False)
    jitter_pos = r.number(jitter, "position_m", "jitter", default=0.0, lo=0.0, hi=1.0)
    jitter_head = r.number(jitter, "heading_rad", "jitter", default=0.0, lo=0.0, hi=math.pi)

    obstacles_raw = data.get("obstacles", [])
    if not isinstance(obstacles_raw, list):
        raise r.fail("obstacles", "must be an array of tables ([[obstacles]])")
    obstacles = []
    for i, o in enumerate(obstacles_raw):
        where = f"obstacles[{i}]"
        if not isinstance(o, Mapping):
            raise r.fail(where, "must be a table")
        r.keys(o, _OBSTACLE_KEYS, where)
        obstacles.append(_obstacle(r, o, where, inside))

    crowd = None
    crowd_raw = r.table(data, "crowd", _CROWD_KEYS, required=False)
    if "crowd" in data:
        crowd = _crowd(r, crowd_raw)
    replay = None
    replay_raw = r.table(data, "replay", _REPLAY_KEYS, required=False)
    if "replay" in data:
        replay = _replay(r, replay_raw, source)
    return Scenario(
        name=name,
        description=description,
        time_limit_s=time_limit,
        arena_width_m=width,
        arena_height_m=height,
        walls=tuple(walls),
        robot_start=start,
        robot_heading_rad=heading,
        goal=goal_pos,
        random_start_goal=random_robot,
        min_start_goal_m=min_sep,
        wall_margin_m=margin,
        jitter_position_m=jitter_pos,
        jitter_heading_rad=jitter_head,
        obstacles=tuple(obstacles),
        crowd=crowd,
        replay=replay,
        source=source,
    )


def _clear_of_walls(
    r: _Reader,
    p: tuple[float, float],
    key: str,
    half_w: float,
    half_h: float,
    walls: list[tuple[float, float, float, float]],
) -> None:
    """A robot placed within its radius of a wall (arena or ``[[walls]]``) would collide at step 1."""
    margin = ROBOT_CLEARANCE_M
    tol = 1e-9  # exactly the robot radius (as written in decimal) is allowed
    arena_gap = min(half_w - abs(p[0]), half_h - abs(p[1]))
    if arena_gap < margin - tol:
        raise r.fail(key, f"{list(p)} lies {arena_gap:.3g} m from the arena wall (needs >= {margin} m)")
    for i, (ax, ay, bx, by) in enumerate(walls):
        ex, ey = bx - ax, by - ay
        t = min(1.0, max(0.0, ((p[0] - ax) * ex + (p[1] - ay) * ey) / (ex * ex + ey * ey)))
        gap = math.hypot(ax + t * ex - p[0], ay + t * ey - p[1])
        if gap < margin - tol:
            raise r.fail(key, f"{list(p)} lies {gap:.3g} m from walls[{i}] (needs >= {margin} m)")


def _motion_keys(r: _Reader, data: Mapping[str, Any], where: str, motion: str) -> None:
    for key in _MOTION_KEYS:
        if key in data and key not in _APPLIES[motion]:
            raise r.fail(f"{where}.{key}", f'does not apply to motion = "{motion}"')


def _obstacle(
    r: _Reader, o: Mapping[str, Any], where: str, inside: Callable[[tuple[float, float], str, float], None]
) -> ObstacleSpec:
    motion = r.choice(o, "motion", where, "constant", MOTIONS)
    pos = r.point(o, "position", where)
    radius = r.number(o, "radius_m", where, default=0.0505, lo=0.005, hi=2.0)
    inside(pos, f"{where}.position", radius)
    _motion_keys(r, o, where, motion)
    velocity = r.point(o, "velocity", where, default=(0.0, 0.0))
    if math.hypot(*velocity) > 5.0:
        raise r.fail(f"{where}.velocity", "exceeds 5 m/s")
    needs_speed = motion in ("random", "random-walk", *REACTIVE_MOTIONS)
    waypoints: tuple[tuple[float, float], ...] = ()
    on_arrival = "stop"
    if motion in REACTIVE_MOTIONS:
        if ("goal" in o) == ("waypoints" in o):
            raise r.fail(f"{where}.goal", f'motion = "{motion}" needs exactly one of goal or waypoints')
        if "goal" in o:
            waypoints = (r.point(o, "goal", where),)
            key = f"{where}.goal"
        else:
            waypoints = r.points(o, "waypoints", where)
            key = f"{where}.waypoints"
        for p in waypoints:
            inside(p, key, 0.0)
        on_arrival = r.choice(o, "on_arrival", where, "stop" if "goal" in o else "loop", ON_ARRIVAL)
    return ObstacleSpec(
        position=pos,
        radius_m=radius,
        motion=motion,
        velocity=velocity if motion == "constant" else (0.0, 0.0),
        speed_mps=r.number(o, "speed_mps", where, default=None if needs_speed else 0.0, lo=0.0, hi=5.0),
        redraw_s=r.number(o, "redraw_s", where, default=12.0, lo=0.01, hi=1e6),
        distribution=r.choice(o, "distribution", where, "axis", DISTRIBUTIONS),
        waypoints=waypoints,
        on_arrival=on_arrival,
        robot_awareness=r.number(o, "robot_awareness", where, default=1.0, lo=0.0, hi=1.0),
        turn_rate_std_radps=r.number(
            o, "turn_rate_std_radps", where, default=DEFAULT_TURN_RATE_STD, lo=0.0, hi=100.0
        ),
    )


_CROWD_APPLIES = {
    "random": ("speed_mps", "speed_range_mps", "redraw_s", "distribution"),
    "static": (),
    "random-walk": ("speed_mps", "speed_range_mps", "turn_rate_std_radps"),
    "social-force": ("speed_mps", "speed_range_mps", "on_arrival", "robot_awareness", "goal_distance_m"),
    "orca": ("speed_mps", "speed_range_mps", "on_arrival", "robot_awareness", "goal_distance_m"),
}


def _crowd(r: _Reader, c: Mapping[str, Any]) -> RandomCrowdSpec:
    count = c.get("count")
    if isinstance(count, bool) or not isinstance(count, int) or not 0 <= count <= 1000:
        raise r.fail("crowd.count", f"must be an integer in [0, 1000], got {count!r}")
    motion = r.choice(c, "motion", "crowd", "random", CROWD_MOTIONS)
    for key in sorted({k for keys in _CROWD_APPLIES.values() for k in keys}):
        if key in c and key not in _CROWD_APPLIES[motion]:
            raise r.fail(f"crowd.{key}", f'does not apply to motion = "{motion}"')
    if "radius_m" in c and "radius_range_m" in c:
        raise r.fail("crowd.radius_range_m", "cannot be given together with crowd.radius_m")
    if "speed_mps" in c and "speed_range_mps" in c:
        raise r.fail("crowd.speed_range_mps", "cannot be given together with crowd.speed_mps")
    return RandomCrowdSpec(
        count=count,
        radius_m=r.number(c, "radius_m", "crowd", default=0.0505, lo=0.005, hi=2.0),
        motion=motion,
        speed_mps=r.number(c, "speed_mps", "crowd", default=0.2, lo=0.0, hi=5.0),
        redraw_s=r.number(c, "redraw_s", "crowd", default=1.4, lo=0.01, hi=1e6),
        distribution=r.choice(c, "distribution", "crowd", "polar", DISTRIBUTIONS),
        clearance_m=r.number(c, "clearance_m", "crowd", default=0.4, lo=0.0, hi=10.0),
        radius_range_m=r.pair_range(c, "radius_range_m", "crowd", 0.005, 2.0),
        speed_range_mps=r.pair_range(c, "speed_range_mps", "crowd", 0.0, 5.0),
        on_arrival=r.choice(c, "on_arrival", "crowd", "loop", ON_ARRIVAL),
        robot_awareness=r.number(c, "robot_awareness", "crowd", default=1.0, lo=0.0, hi=1.0),
        goal_distance_m=r.number(c, "goal_distance_m", "crowd", default=1.0, lo=0.0, hi=1000.0),
        turn_rate_std_radps=r.number(
            c, "turn_rate_std_radps", "crowd", default=DEFAULT_TURN_RATE_STD, lo=0.0, hi=100.0
        ),
    )


def _replay(r: _Reader, t: Mapping[str, Any], source: str) -> ReplaySpec:
    file = t.get("file")
    if not isinstance(file, str) or not file:
        raise r.fail("replay.file", "must be a non-empty path string")
    base = str(Path(source).parent) if source and Path(source).suffix == ".toml" else ""
    spec = ReplaySpec(
        file=file,
        start_s=r.number(t, "start_s", "replay", default=0.0, lo=0.0, hi=1e7),
        start_jitter_s=r.number(t, "start_jitter_s", "replay", default=0.0, lo=0.0, hi=1e7),
        space_scale=r.number(t, "space_scale", "replay", default=1.0, lo=1e-3, hi=1e3),
        time_scale=r.number(t, "time_scale", "replay", default=1.0, lo=1e-3, hi=1e3),
        center=r.point(t, "center", "replay") if "center" in t else None,
        radius_m=r.number(t, "radius_m", "replay", default=0.06, lo=0.005, hi=2.0),
        frames_per_s=r.number(t, "frames_per_s", "replay", default=REPLAY_FRAMES_PER_S, lo=1e-3, hi=1e6),
        base_dir=base,
    )
    if not spec.path().is_file():
        raise r.fail("replay.file", f"names a file that does not exist: {spec.path()}")
    from risknav.sim.crowd.replay import check_walking_pace, load_recording  # a bad row fails at load

    try:
        recording = load_recording(spec.path(), spec.frames_per_s)
    except ConfigError as exc:
        raise r.fail("replay.file", f"is not a usable recording: {exc}") from None
    check_walking_pace(recording, spec.frames_per_s)
    return spec


def load_scenario_file(path: str | Path) -> Scenario:
    """Read and validate a scenario TOML file (errors name the file and the key)."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{p}: scenario file is not UTF-8 text (bad byte at offset {exc.start})") from None
    except OSError as exc:
        raise ConfigError(f"{p}: cannot read scenario file ({exc.strerror or exc})") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{p}: not valid TOML ({exc})") from None
    return scenario_from_dict(data, str(p))


# ---------------------------------------------------------------------------------------------- writing
def _fmt(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, int):
        return str(value)
    if isinstance(value, tuple | list):
        return "[" + ", ".join(_fmt(v) for v in value) + "]"
    raise TypeError(f"cannot write {value!r} to TOML")


def scenario_to_toml(s: Scenario) -> str:
    """The TOML text of a scenario; :func:`scenario_from_dict` reads it back to an equal record."""
    lines = [f"name = {_fmt(s.name)}"]
    if s.description:
        lines.append(f"description = {_fmt(s.description)}")
    lines += [
        f"time_limit_s = {_fmt(s.time_limit_s)}",
        "",
        "[arena]",
        f"width_m = {_fmt(s.arena_width_m)}",
        f"height_m = {_fmt(s.arena_height_m)}",
    ]
    for w in s.walls:
        lines += ["", "[[walls]]", f"start = {_fmt(w[:2])}", f"end = {_fmt(w[2:])}"]
    lines += ["", "[robot]"]
    if s.random_start_goal:
        lines += [
            "random = true",
            f"wall_margin_m = {_fmt(s.wall_margin_m)}",
            "",
            "[goal]",
            "random = true",
            f"min_distance_m = {_fmt(s.min_start_goal_m)}",
        ]
    else:
        lines += [
            f"start = {_fmt(s.robot_start)}",
            f"heading_rad = {_fmt(s.robot_heading_rad)}",
            "",
            "[goal]",
            f"position = {_fmt(s.goal)}",
        ]
    if s.jitter_position_m or s.jitter_heading_rad:
        lines += [
            "",
            "[jitter]",
            f"position_m = {_fmt(s.jitter_position_m)}",
            f"heading_rad = {_fmt(s.jitter_heading_rad)}",
        ]
    if s.crowd is not None:
        lines += ["", "[crowd]", *_crowd_lines(s.crowd)]
    if s.replay is not None:
        lines += ["", "[replay]", *_replay_lines(s.replay)]
    for o in s.obstacles:
        lines += ["", "[[obstacles]]", *_obstacle_lines(o)]
    return "\n".join(lines) + "\n"


def _crowd_lines(c: RandomCrowdSpec) -> list[str]:
    out = [f"count = {c.count}"]
    if c.radius_range_m is not None:
        out.append(f"radius_range_m = {_fmt(c.radius_range_m)}")
    else:
        out.append(f"radius_m = {_fmt(c.radius_m)}")
    out.append(f"motion = {_fmt(c.motion)}")
    applies = _CROWD_APPLIES[c.motion]
    if c.motion in ("random", "static"):
        # the paper-era layout, written in full (the shipped paper files are checked byte for byte)
        out += [
            f"speed_mps = {_fmt(c.speed_mps)}",
            f"redraw_s = {_fmt(c.redraw_s)}",
            f"distribution = {_fmt(c.distribution)}",
        ]
        if c.motion == "static":
            out = [line for line in out if not line.startswith(("speed_mps", "redraw_s", "distribution"))]
        elif c.speed_range_mps is not None:  # a drawn speed per member (found by the fuzzer: was lost)
            out = [
                f"speed_range_mps = {_fmt(c.speed_range_mps)}" if line.startswith("speed_mps") else line
                for line in out
            ]
    elif c.speed_range_mps is not None:
        out.append(f"speed_range_mps = {_fmt(c.speed_range_mps)}")
    else:
        out.append(f"speed_mps = {_fmt(c.speed_mps)}")
    if "on_arrival" in applies:
        out += [
            f"on_arrival = {_fmt(c.on_arrival)}",
            f"robot_awareness = {_fmt(c.robot_awareness)}",
            f"goal_distance_m = {_fmt(c.goal_distance_m)}",
        ]
    if "turn_rate_std_radps" in applies:
        out.append(f"turn_rate_std_radps = {_fmt(c.turn_rate_std_radps)}")
    out.append(f"clearance_m = {_fmt(c.clearance_m)}")
    return out


def _replay_lines(p: ReplaySpec) -> list[str]:
    out = [
        f"file = {_fmt(p.file)}",
        f"start_s = {_fmt(p.start_s)}",
        f"start_jitter_s = {_fmt(p.start_jitter_s)}",
        f"space_scale = {_fmt(p.space_scale)}",
        f"time_scale = {_fmt(p.time_scale)}",
    ]
    if p.center is not None:
        out.append(f"center = {_fmt(p.center)}")
    out.append(f"radius_m = {_fmt(p.radius_m)}")
    if p.frames_per_s != REPLAY_FRAMES_PER_S:
        out.append(f"frames_per_s = {_fmt(p.frames_per_s)}")
    return out


def _obstacle_lines(o: ObstacleSpec) -> list[str]:
    out = [f"position = {_fmt(o.position)}", f"radius_m = {_fmt(o.radius_m)}", f"motion = {_fmt(o.motion)}"]
    if o.motion == "constant":
        out.append(f"velocity = {_fmt(o.velocity)}")
    elif o.motion == "random":
        out += [
            f"speed_mps = {_fmt(o.speed_mps)}",
            f"redraw_s = {_fmt(o.redraw_s)}",
            f"distribution = {_fmt(o.distribution)}",
        ]
    elif o.motion == "random-walk":
        out += [f"speed_mps = {_fmt(o.speed_mps)}", f"turn_rate_std_radps = {_fmt(o.turn_rate_std_radps)}"]
    elif o.reactive:
        out.append(f"speed_mps = {_fmt(o.speed_mps)}")
        if len(o.waypoints) == 1 and o.on_arrival != "loop":
            out.append(f"goal = {_fmt(o.waypoints[0])}")
        else:
            out.append(f"waypoints = {_fmt(o.waypoints)}")
        out += [f"on_arrival = {_fmt(o.on_arrival)}", f"robot_awareness = {_fmt(o.robot_awareness)}"]
    return out
