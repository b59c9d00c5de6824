"""Per-episode metrics from the environment's ground-truth ``info`` stream, and their aggregation (SPEC 8).

Definitions (``N`` = steps of the episode, one step = one control period ``dt``):

- ``outcome``: the env's final outcome (``success`` | ``collision`` | ``timeout``); an episode cut short
  by the evaluator's own step cap counts as ``timeout``.
- ``arrival_time_s = steps * dt`` for successful episodes, ``None`` otherwise (simulated, never wall time).
- ``ego_score = 100 (1 - k / N)``, ``k`` = steps with ``info["ego_violation"]`` (an obstacle surface within
  the ego radius ``0.787 x 0.178 m`` of the robot centre).
- ``social_score = 100 (1 - m / N)``, ``m`` = steps with ``info["max_p_ttc"] > 0.4``.
- ``*_in_range``: the same counts over the steps with ``info["obstacle_in_range"]`` (a surface within
  ``l_max``) instead of all steps; 100 when no step had an obstacle in range.
- ``overall_score``: the mean of ``ego_score`` and ``social_score``.
- ``path_length_m``: the summed distance between consecutive robot positions (reset state included).
- ``path_efficiency``: straight-line distance from the start position to the goal divided by the path
  length, for successful episodes only (``None`` otherwise). Because the goal counts as reached within
  0.2 m, a near-straight run can score slightly above 1.
- ``min_clearance_m``: the smallest obstacle-surface distance to the robot centre over all states
  (``None`` with no obstacles).
- ``mean_abs_jerk_v_mps3`` / ``mean_abs_jerk_w_radps3``: jerk is the third derivative of position, i.e.
  the second derivative of the commanded velocity; per step it is the second difference of the ``v``
  (``w``) sequence divided by ``dt^2`` (reset velocity, zero, included), and the metric is its mean
  absolute value (0 with fewer than three samples).
- ``time_stalled_s``: ``dt`` times the number of steps with ``v < 0.01`` m/s.
- ``collision_fault``: for a collision, ``"robot"`` when ``info["collision_robot_at_fault"]`` (the robot's
  speed toward the obstacle along the line of centres exceeded the obstacle's speed toward the robot; a
  wall hit is always the robot's), else ``"obstacle"`` (a stream without the key counts as the robot's);
  ``None`` for other outcomes.
- ``collision_side``: for a collision, where the contact came from: ``"wall"``, or for an obstacle
  ``"front"`` / ``"side"`` / ``"back"`` by the bearing of its centre in the robot's frame (within 45 degrees
  of the heading, within 45 degrees of its reverse, else side); ``collider_speed_mps``: the obstacle's speed
  at contact (0 for a wall). ``None`` for other outcomes or a stream without the keys.
- ``personal_space_fraction = p / N``, ``p`` = steps with ``info["personal_space_violation"]`` (a
  pedestrian surface within 0.3 m of the robot centre); 0 for no steps.
- ``min_pedestrian_distance_m``: the smallest ``info["min_pedestrian_distance_m"]`` (gap between the
  robot's disc and a pedestrian's disc, negative on overlap) over all states, reset included; ``None`` if
  no state had a pedestrian.

Aggregation: rates (outcomes, and ``robot_at_fault_rate`` / ``obstacle_at_fault_rate``, the fractions
of all episodes that ended in a collision of that fault; they sum to ``collision_rate``; likewise
``collision_from_<side>_rate`` for each side, and ``collision_by_faster_rate``, collisions with an obstacle
moving faster than ``faster_than_mps``, the robot's top speed) carry Wilson
score intervals; means carry Student-t intervals (``mean +- t_{0.975,
n-1} s / sqrt(n)``), clipped to the quantity's feasible range (scores to [0, 100], lengths to >= 0). With
fewer than two values a mean has no interval (``None``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.special import ndtri, stdtrit

from risknav.config import RobotConfig

SOCIAL_P_TTC = 0.4
STALL_V_MPS = 0.01
OUTCOMES = ("success", "collision", "timeout")
Interval = tuple[float, float]


@dataclass(frozen=True)
class EpisodeMetrics:
    """The metrics of one episode (see the module docstring for their definitions)."""

    outcome: str
    steps: int
    arrival_time_s: float | None
    ego_score: float
    social_score: float
    ego_score_in_range: float
    social_score_in_range: float
    overall_score: float
    path_length_m: float
    path_efficiency: float | None
    min_clearance_m: float | None
    mean_abs_jerk_v_mps3: float
    mean_abs_jerk_w_radps3: float
    time_stalled_s: float
    collision_fault: str | None = None
    personal_space_fraction: float = 0.0
    min_pedestrian_distance_m: float | None = None
    collision_side: str | None = None
    collider_speed_mps: float | None = None

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def _score(violations: int, steps: int) -> float:
    return 100.0 if steps == 0 else 100.0 * (1.0 - violations / steps)


def _mean_abs_jerk(values: Sequence[float], dt_s: float) -> float:
    if len(values) < 3:
        return 0.0
    second = np.diff(np.asarray(values, dtype=np.float64), n=2) / (dt_s * dt_s)
    return float(np.mean(np.abs(second)))


class EpisodeRecorder:
    """Accumulates one episode's metrics: build it from the ``reset`` info, feed every step's ``info``.

    ``goal_world`` is the goal position (m, world frame); the start is ``reset_info["robot_position"]``.
    """

    def __init__(
        self,
        reset_info: Mapping[str, Any],
        goal_world: Sequence[float] | NDArray[np.float64],
        dt_s: float = 0.15,
    ) -> None:
        self.dt_s = float(dt_s)
        self.start = np.asarray(reset_info["robot_position"], dtype=np.float64)
        self.goal = np.asarray(goal_world, dtype=np.float64)
        self.steps = 0
        self.ego_violations = 0
        self.social_violations = 0
        self.in_range_steps = 0
        self.ego_in_range = 0
        self.social_in_range = 0
        self.stalled_steps = 0
        self.personal_space_steps = 0
        self.path_length_m = 0.0
        self.min_clearance_m = float(reset_info.get("min_clearance_m", math.inf))
        self.min_pedestrian_distance_m = float(reset_info.get("min_pedestrian_distance_m", math.inf))
        self.robot_at_fault: bool | None = None
        self.collision_side: str | None = None
        self.collider_speed_mps: float | None = None
        self.outcome = "running"
        self._last = self.start.copy()
        self._v: list[float] = [float(reset_info.get("v_mps", 0.0))]
        self._w: list[float] = [float(reset_info.get("w_radps", 0.0))]

    def record(self, info: Mapping[str, Any]) -> None:
        """Add one env step's ``info`` (the dict ``env.step`` returned)."""
        self.steps += 1
        ego = bool(info["ego_violation"])
        social = float(info["max_p_ttc"]) > SOCIAL_P_TTC
        self.ego_violations += ego
        self.social_violations += social
        if info["obstacle_in_range"]:
            self.in_range_steps += 1
            self.ego_in_range += ego
            self.social_in_range += social
        pos = np.asarray(info["robot_position"], dtype=np.float64)
        self.path_length_m += float(math.hypot(pos[0] - self._last[0], pos[1] - self._last[1]))
        self._last = pos
        self.min_clearance_m = min(self.min_clearance_m, float(info["min_clearance_m"]))
        self.personal_space_steps += bool(info.get("personal_space_violation", False))
        self.min_pedestrian_distance_m = min(
            self.min_pedestrian_distance_m, float(info.get("min_pedestrian_distance_m", math.inf))
        )
        if "collision_robot_at_fault" in info:
            self.robot_at_fault = bool(info["collision_robot_at_fault"])
        if "collision_side" in info:
            self.collision_side = str(info["collision_side"])
            self.collider_speed_mps = float(info["collider_speed_mps"])
        v = float(info["v_mps"])
        self._v.append(v)
        self._w.append(float(info["w_radps"]))
        self.stalled_steps += v < STALL_V_MPS
        self.outcome = str(info.get("outcome", "running"))

    def finish(self) -> EpisodeMetrics:
        """The episode's metrics; a still-running episode (cut by a step cap) counts as a timeout."""
        outcome = self.outcome if self.outcome in OUTCOMES else "timeout"
        success = outcome == "success"
        ego = _score(self.ego_violations, self.steps)
        social = _score(self.social_violations, self.steps)
        straight = float(np.hypot(*(self.goal - self.start)))
        efficiency = straight / self.path_length_m if success and self.path_length_m > 0 else None
        fault = side = speed = None
        if outcome == "collision":
            fault = "obstacle" if self.robot_at_fault is False else "robot"
            side, speed = self.collision_side, self.collider_speed_mps
        return EpisodeMetrics(
            outcome=outcome,
            steps=self.steps,
            arrival_time_s=self.steps * self.dt_s if success else None,
            ego_score=ego,
            social_score=social,
            ego_score_in_range=_score(self.ego_in_range, self.in_range_steps),
            social_score_in_range=_score(self.social_in_range, self.in_range_steps),
            overall_score=0.5 * (ego + social),
            path_length_m=self.path_length_m,
            path_efficiency=efficiency,
            min_clearance_m=self.min_clearance_m if math.isfinite(self.min_clearance_m) else None,
            mean_abs_jerk_v_mps3=_mean_abs_jerk(self._v, self.dt_s),
            mean_abs_jerk_w_radps3=_mean_abs_jerk(self._w, self.dt_s),
            time_stalled_s=self.stalled_steps * self.dt_s,
            collision_fault=fault,
            personal_space_fraction=self.personal_space_steps / self.steps if self.steps else 0.0,
            min_pedestrian_distance_m=(
                self.min_pedestrian_distance_m if math.isfinite(self.min_pedestrian_distance_m) else None
            ),
            collision_side=side,
            collider_speed_mps=speed,
        )


# ------------------------------------------------------------------------------------------ aggregation
def wilson_interval(successes: int, n: int, confidence: float = 0.95) -> Interval:
    """Wilson score interval of a binomial rate ``successes / n`` (``(0, 1)`` when ``n == 0``)."""
    if n <= 0:
        return (0.0, 1.0)
    if not 0 <= successes <= n:
        raise ValueError(f"successes must lie in [0, {n}], got {successes}")
    z = float(ndtri(0.5 + confidence / 2.0))
    p = successes / n
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return (max(0.0, centre - half), min(1.0, centre + half))


def mean_interval(
    values: Sequence[float], confidence: float = 0.95, lo: float = -math.inf, hi: float = math.inf
) -> tuple[float | None, Interval | None]:
    """Mean and Student-t interval, clipped to ``[lo, hi]``; ``(None, None)`` for no values and no
    interval for a single value."""
    x = np.asarray(values, dtype=np.float64)
    if x.size == 0:
        return None, None
    mean = float(x.mean())
    if x.size < 2:
        return mean, None
    half = float(stdtrit(x.size - 1, 0.5 + confidence / 2.0)) * float(x.std(ddof=1)) / math.sqrt(x.size)
    return mean, (max(lo, mean - half), min(hi, mean + half))


RATE_KEYS = tuple(f"{o}_rate" for o in OUTCOMES)
FAULTS = ("robot", "obstacle")
FAULT_RATE_KEYS = tuple(f"{f}_at_fault_rate" for f in FAULTS)
SIDES = ("front", "side", "back", "wall")
ROBOT_TOP_SPEED_MPS = RobotConfig().max_v_mps  # what "faster than the robot" means by default
SIDE_RATE_KEYS = tuple(f"collision_from_{s}_rate" for s in SIDES)
# (name, lower bound, upper bound) of the aggregated means
MEAN_KEYS: tuple[tuple[str, float, float], ...] = (
    ("arrival_time_s", 0.0, math.inf),
    ("ego_score", 0.0, 100.0),
    ("social_score", 0.0, 100.0),
    ("ego_score_in_range", 0.0, 100.0),
    ("social_score_in_range", 0.0, 100.0),
    ("overall_score", 0.0, 100.0),
    ("path_length_m", 0.0, math.inf),
    ("min_clearance_m", -math.inf, math.inf),
    ("personal_space_fraction", 0.0, 1.0),
    ("min_pedestrian_distance_m", -math.inf, math.inf),
)
EXTRA_MEAN_KEYS: tuple[tuple[str, float, float], ...] = (
    ("path_efficiency", 0.0, math.inf),
    ("mean_abs_jerk_v_mps3", 0.0, math.inf),
    ("mean_abs_jerk_w_radps3", 0.0, math.inf),
    ("time_stalled_s", 0.0, math.inf),
)


def _as_list(interval: Interval | None) -> list[float] | None:
    return None if interval is None else [interval[0], interval[1]]


def aggregate(
    episodes: Sequence[EpisodeMetrics], confidence: float = 0.95, faster_than_mps: float = ROBOT_TOP_SPEED_MPS
) -> dict[str, Any]:
    """Rates (Wilson) and means (t) over episodes, each beside its ``<name>_ci95`` interval.

    Means skip ``None`` values: ``arrival_time_s`` and ``path_efficiency`` average successful episodes
    only, ``min_clearance_m`` episodes with obstacles, ``min_pedestrian_distance_m`` episodes with
    pedestrians.
    """
    n = len(episodes)
    out: dict[str, Any] = {}

    def rate(key: str, count: int) -> None:
        out[key] = count / n if n else 0.0
        out[f"{key}_ci95"] = list(wilson_interval(count, n, confidence))

    collisions = [e for e in episodes if e.outcome == "collision"]
    for outcome, key in zip(OUTCOMES, RATE_KEYS, strict=True):
        rate(key, sum(e.outcome == outcome for e in episodes))
    for fault, key in zip(FAULTS, FAULT_RATE_KEYS, strict=True):
        rate(key, sum(e.collision_fault == fault for e in collisions))
    for side, key in zip(SIDES, SIDE_RATE_KEYS, strict=True):
        rate(key, sum(e.collision_side == side for e in collisions))
    rate(
        "collision_by_faster_rate",
        sum(e.collider_speed_mps is not None and e.collider_speed_mps > faster_than_mps for e in collisions),
    )
    for key, lo, hi in MEAN_KEYS + EXTRA_MEAN_KEYS:
        values = [v for e in episodes if (v := getattr(e, key)) is not None]
        mean, ci = mean_interval(values, confidence, lo, hi)
        out[key] = mean
        out[f"{key}_ci95"] = _as_list(ci)
    return out
