"""Hand-written controllers that read the same observation vector as the learned policies.

``baseline:NAME`` in a policy spec resolves here. Options follow a ``?``: ``baseline:cp-avoid?k=4&
scan_sectors=90&perception=oracle`` (the policy's ``name`` is always this canonical spec, so worker
processes can rebuild the identical controller from it).

- ``go-to-goal``: turns toward the goal bearing and drives at it, slowing when the heading error is
  large; it ignores the crowd (the lower bound every navigation policy must beat).
- ``cp-avoid``: a dynamic-window controller. It samples ``(v, w)`` arcs over a short horizon, predicts
  the K obstacle slots of ``o_co`` at constant velocity and treats the scan returns of ``o_l`` as static
  points, rejects arcs that come within the robot radius plus a margin, and scores the rest by progress
  toward the goal (from ``o_g``), clearance and speed, with a penalty on approaching each slot weighted
  by the slot's collision probability. High-CP obstacles therefore slow it down and push it aside.
- ``oracle-mpc``: a privileged reference, not a policy a robot could run: sampling MPC that plans on
  exact copies of the true world (the crowd's true future) and ignores the observation; it needs
  ``bind(env)`` after every reset (see :mod:`risknav.agents.oracle_mpc`).
- ``range-mpc``: the same planner held to the laser's range: the obstacles within ``l_max`` only, at
  constant velocity, no look at the future (see :mod:`risknav.agents.range_mpc`).
- ``sight-mpc``: between the two: the true future of the obstacles within ``l_max`` only (see
  :mod:`risknav.agents.sight_mpc`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numba
import numpy as np
from numpy.typing import NDArray

from risknav.agents.policy import ObservationSpec, Policy
from risknav.config import ConfigError, LidarConfig, ObservationConfig, RobotConfig
from risknav.types import FloatArray

SLOT_SIZE = 6
GOAL_PARTS = 3
EGO_PARTS = 2


@dataclass(frozen=True)
class ObservationLayout:
    """Where each part of the observation lies (SPEC 6) for ``scan_sectors`` and ``k``."""

    scan_sectors: int
    k: int

    @property
    def size(self) -> int:
        return self.scan_sectors + GOAL_PARTS + EGO_PARTS + SLOT_SIZE * self.k

    def goal(self, obs: NDArray[np.float32]) -> tuple[float, float]:
        """Goal distance (scaled, as observed) and bearing (rad, robot frame)."""
        s = self.scan_sectors
        return float(obs[s]), math.atan2(float(obs[s + 1]), float(obs[s + 2]))

    def ego(self, obs: NDArray[np.float32]) -> tuple[float, float]:
        s = self.scan_sectors + GOAL_PARTS
        return float(obs[s]), float(obs[s + 1])

    def slots(self, obs: NDArray[np.float32]) -> NDArray[np.float32]:
        start = self.scan_sectors + GOAL_PARTS + EGO_PARTS
        return obs[start : start + SLOT_SIZE * self.k].reshape(self.k, SLOT_SIZE)


def _to_action(v_mps: float, w_radps: float, robot: RobotConfig) -> NDArray[np.float32]:
    a0 = 2.0 * min(1.0, max(0.0, v_mps / robot.max_v_mps)) - 1.0
    a1 = min(1.0, max(-1.0, w_radps / robot.max_w_radps))
    return np.array([a0, a1], dtype=np.float32)


@numba.njit(cache=True)
def _arc_clearance(
    arc_x: FloatArray,
    arc_y: FloatArray,
    t: FloatArray,
    time_weight: FloatArray,
    points: FloatArray,
    obstacles: FloatArray,
    obstacle_radius: float,
    comfort: float,
) -> tuple[FloatArray, FloatArray]:
    """Surface clearance ``(C, T)`` of each arc sample to static points and predicted obstacles, and each
    arc's CP-weighted penalty for coming within ``comfort`` of an obstacle.

    ``points (P, 2)``: scan returns (robot frame, static). ``obstacles (M, 5)``: x, y, vx, vy, weight
    (constant-velocity prediction).
    """
    n_c, n_t = arc_x.shape
    clear = np.empty((n_c, n_t))
    penalty = np.zeros(n_c)
    for c in range(n_c):
        for j in range(n_t):
            x, y = arc_x[c, j], arc_y[c, j]
            best = np.inf
            for p in range(points.shape[0]):
                d2 = (x - points[p, 0]) ** 2 + (y - points[p, 1]) ** 2
                best = min(best, d2)
            best = math.sqrt(best)
            for m in range(obstacles.shape[0]):
                ox = obstacles[m, 0] + obstacles[m, 2] * t[j]
                oy = obstacles[m, 1] + obstacles[m, 3] * t[j]
                d = math.sqrt((x - ox) ** 2 + (y - oy) ** 2) - obstacle_radius
                best = min(best, d)
                if d < comfort:
                    penalty[c] += (comfort - d) / comfort * time_weight[j] * obstacles[m, 4]
            clear[c, j] = best
    return clear, penalty


class _Baseline:
    kind = ""
    default_k = 1

    def __init__(self, k: int | None = None, scan_sectors: int = 360, perception: str = "lidar") -> None:
        k = self.default_k if k is None else k
        if k < 1:
            raise ConfigError(f"baseline {self.kind}: k must be >= 1, got {k}")
        if scan_sectors < 1 or LidarConfig().n_beams % scan_sectors:
            raise ConfigError(
                f"baseline {self.kind}: scan_sectors must divide {LidarConfig().n_beams}, got {scan_sectors}"
            )
        self.observation = ObservationSpec(k=k, scan_sectors=scan_sectors, perception=perception)
        self.layout = ObservationLayout(scan_sectors, k)
        self.observation_size: int | None = self.layout.size
        self.robot = RobotConfig()
        self.lidar = LidarConfig()
        self.obs_cfg = ObservationConfig()
        options = [
            f"{key}={value}"
            for key, value, default in (
                ("k", k, self.default_k),
                ("scan_sectors", scan_sectors, 360),
                ("perception", perception, "lidar"),
            )
            if value != default
        ]
        self.name = f"baseline:{self.kind}" + ("?" + "&".join(options) if options else "")

    def act(self, obs: NDArray[np.float32]) -> NDArray[np.float32]:
        raise NotImplementedError

    def _check(self, obs: NDArray[np.float32]) -> NDArray[np.float32]:
        obs = np.asarray(obs, dtype=np.float32)
        if obs.shape != (self.layout.size,):
            raise ValueError(f"{self.name}: observation of shape {obs.shape}, expected ({self.layout.size},)")
        return obs

    def _goal_command(self, bearing: float) -> tuple[float, float]:
        """Turn toward the goal; drive at full speed when facing it, stop turning in place beyond 60 deg."""
        w = max(-self.robot.max_w_radps, min(self.robot.max_w_radps, 2.5 * bearing))
        v = self.robot.max_v_mps * max(0.0, 1.0 - abs(bearing) / (math.pi / 3))
        return v, w


class GoToGoal(_Baseline):
    """Drives at the goal and ignores the crowd."""

    kind = "go-to-goal"

    def act(self, obs: NDArray[np.float32]) -> NDArray[np.float32]:
        obs = self._check(obs)
        _, bearing = self.layout.goal(obs)
        return _to_action(*self._goal_command(bearing), self.robot)


class CPAvoid(_Baseline):
    """Dynamic-window avoidance of the observed obstacles, weighted by their collision probability."""

    kind = "cp-avoid"
    default_k = 4  # four slots see the crowd around the robot; any k >= 1 works
    horizon_s = 1.5
    samples = 10
    margin_m = 0.045  # beyond the robot radius on every admissible arc: 0.15 m > the ego radius 0.14 m
    comfort_m = 0.2  # surface distance below which an arc is penalised
    obstacle_radius_m = 0.0505

    def __init__(self, k: int | None = None, scan_sectors: int = 360, perception: str = "lidar") -> None:
        super().__init__(k, scan_sectors, perception)
        rc = self.robot
        v = np.linspace(0.0, rc.max_v_mps, 6)
        w = np.linspace(-rc.max_w_radps, rc.max_w_radps, 17)
        vv, ww = np.meshgrid(v, w, indexing="ij")
        self.cand_v, self.cand_w = vv.ravel(), ww.ravel()
        t = np.linspace(self.horizon_s / self.samples, self.horizon_s, self.samples)
        self.t = t
        # robot positions along each arc, in the robot frame of now: (C, T)
        wt = self.cand_w[:, None] * t[None, :]
        straight = np.abs(self.cand_w) < 1e-6
        safe_w = np.where(straight, 1.0, self.cand_w)[:, None]
        self.arc_x = np.where(
            straight[:, None], self.cand_v[:, None] * t, self.cand_v[:, None] * np.sin(wt) / safe_w
        )
        self.arc_y = np.where(straight[:, None], 0.0, self.cand_v[:, None] * (1 - np.cos(wt)) / safe_w)
        self.arc_theta = wt
        # the scan is min-pooled to about 90 sectors (4 degrees): enough to place a 0.1 m obstacle, and
        # the arc-to-point distances are the controller's main cost
        n = self.lidar.n_beams
        pool = max(1, scan_sectors // 90)
        self.pool = pool if scan_sectors % pool == 0 else 1
        per = n // scan_sectors * self.pool
        centre_beam = np.arange(scan_sectors // self.pool) * per + (per - 1) / 2.0
        self.sector_angle = 2.0 * np.pi * centre_beam / n
        # the horizon's early part matters most: nearer samples weigh more in the clearance penalty
        self.time_weight = 1.0 / (1.0 + t)

    def _points(self, obs: NDArray[np.float32]) -> NDArray[np.float64]:
        ranges = obs[: self.layout.scan_sectors].astype(np.float64)
        if self.pool > 1:
            ranges = ranges.reshape(-1, self.pool).min(axis=1)
        hit = ranges < 0.999
        r = ranges[hit] * self.lidar.range_max_m
        a = self.sector_angle[hit]
        return np.stack([r * np.cos(a), r * np.sin(a)], axis=1)

    def act(self, obs: NDArray[np.float32]) -> NDArray[np.float32]:
        obs = self._check(obs)
        rc = self.robot
        goal_scaled, bearing = self.layout.goal(obs)
        goal_m = goal_scaled * self.obs_cfg.goal_distance_scale_m
        gx, gy = goal_m * math.cos(bearing), goal_m * math.sin(bearing)
        v_now = self.layout.ego(obs)[0] * rc.max_v_mps
        pts = self._points(obs)
        slots = self.layout.slots(obs)
        s = slots[slots[:, 5] > 0.5].astype(np.float64)
        scale = self.obs_cfg.obstacle_velocity_scale_mps
        obstacles = np.empty((s.shape[0], 5))
        obstacles[:, 0:2] = s[:, 0:2] * self.lidar.range_max_m
        obstacles[:, 2] = s[:, 2] * scale + v_now  # relative -> the obstacle's own velocity
        obstacles[:, 3] = s[:, 3] * scale
        obstacles[:, 4] = 1.0 + 4.0 * s[:, 4]  # penalty weight grows with CP
        clear, penalty = _arc_clearance(
            self.arc_x,
            self.arc_y,
            self.t,
            self.time_weight,
            pts,
            obstacles,
            self.obstacle_radius_m,
            self.comfort_m + 0.1,
        )
        min_clear = clear.min(axis=1)
        violation = clear <= rc.radius_m + self.margin_m
        admissible = ~violation.any(axis=1)
        if not admissible.any():
            # boxed in: postpone the first violation as long as possible, then keep the most room early
            first = np.where(violation.any(axis=1), violation.argmax(axis=1), self.samples)
            early = clear[:, :3].min(axis=1)
            best = int(np.argmax(first + np.clip(early, 0.0, 0.5)))
            return _to_action(float(self.cand_v[best]), float(self.cand_w[best]), rc)
        end_x, end_y, end_th = self.arc_x[:, -1], self.arc_y[:, -1], self.arc_theta[:, -1]
        progress = (goal_m - np.hypot(gx - end_x, gy - end_y)) / (rc.max_v_mps * self.horizon_s)
        end_bearing = np.arctan2(gy - end_y, gx - end_x) - end_th
        facing = np.cos(end_bearing)
        comfort = np.clip(min_clear - rc.radius_m, 0.0, self.comfort_m) / self.comfort_m
        score = 1.0 * progress + 0.25 * facing + 0.5 * comfort - 0.15 * penalty
        if goal_m < 0.4:  # near the goal only progress matters
            score = progress + 0.1 * comfort
        score = np.where(admissible, score, -np.inf)
        best = int(np.argmax(score))
        return _to_action(float(self.cand_v[best]), float(self.cand_w[best]), rc)


def _oracle_mpc(**options: Any) -> _Baseline:
    from risknav.agents.oracle_mpc import OracleMPC  # it builds on this module

    return OracleMPC(**options)  # type: ignore[arg-type]


def _range_mpc(**options: Any) -> _Baseline:
    from risknav.agents.range_mpc import RangeMPC  # it builds on this module

    return RangeMPC(**options)  # type: ignore[arg-type]


def _sight_mpc(**options: Any) -> _Baseline:
    from risknav.agents.sight_mpc import SightMPC  # it builds on this module

    return SightMPC(**options)  # type: ignore[arg-type]


BASELINES: dict[str, Callable[..., _Baseline]] = {
    GoToGoal.kind: GoToGoal,
    CPAvoid.kind: CPAvoid,
    "oracle-mpc": _oracle_mpc,
    "range-mpc": _range_mpc,
    "sight-mpc": _sight_mpc,
}
_OPTIONS = {"k": int, "scan_sectors": int, "perception": str}


def make_baseline(name: str) -> Policy:
    """A baseline by ``NAME`` or ``NAME?key=value&...`` (keys: ``k``, ``scan_sectors``, ``perception``)."""
    kind, _, query = name.partition("?")
    if kind not in BASELINES:
        raise ConfigError(f"unknown baseline '{kind}' (known: {', '.join(sorted(BASELINES))})")
    options: dict[str, object] = {}
    for item in filter(None, query.split("&")):
        key, sep, value = item.partition("=")
        if not sep or key not in _OPTIONS:
            raise ConfigError(f"baseline '{kind}': bad option '{item}' (known: {', '.join(_OPTIONS)})")
        try:
            options[key] = _OPTIONS[key](value)
        except ValueError:
            raise ConfigError(
                f"baseline '{kind}': option '{key}' must be an integer, got '{value}'"
            ) from None
    return BASELINES[kind](**options)
