"""A safety filter on the robot's own perception: ``shield:SPEC`` runs a policy and vetoes its unsafe actions.

Each control step the shield asks of the policy's action: held for ``horizon_s``, does the robot's disc
(radius plus ``margin_m``) come into contact with anything the robot perceives? What it perceives is what
the policy's observation is built from and nothing more:

- the tracks of the scan's perception (:class:`~risknav.types.TrackSet`: centre, velocity and radius of
  each segment), predicted at constant velocity;
- the scan's returns themselves, held still, except those that belong to a moving track (within its
  radius plus 5 cm): walls and clutter that the tracker does not model as discs.

No map, no true positions, no future: the same data the ROS node has. If the action passes, it is sent
unchanged, so where nothing is near the policy drives as it learned to. If it fails, the shield screens a
fixed grid of commands (``speeds`` x ``turns`` fractions of the robot's limits) with the same test and
sends the passing command nearest the policy's action (in the normalised action space); if none passes it
sends the command whose first contact comes latest (ties: the one with the most clearance, then the
nearest). The robot cannot back up (SPEC 1), so 'latest contact' is the best it can do when a faster
pedestrian walks into it from behind.

With ``escape_s`` > 0 (off by default; ``shield?escape_s=2.4:SPEC``) an action must also leave the robot a
way out: after one period of it, one of a fixed set of manoeuvres (each speed of the grid but 0 x 16 world
headings: turn towards the heading, then straight on) must stay clear for ``escape_s``. An action that
fails is replaced by the first command of the passing way out nearest it, and only when none passes does
the grid decide as above. It notices a faster walker closing in from behind while there is still room to
step aside, which the horizon test alone notices only once no command is left (docs/design.md, "A way
out").

With ``spread_mps`` > 0 (off by default; ``shield?spread_mps=0.03:SPEC``) each track's radius grows by
that much per second of look-ahead: constant velocity is a forecast whose error grows with the horizon
(docs/design.md, "Can the filter predict better?"), and the test then keeps that much more room the
further ahead it looks.

With ``keep_off_static`` (off by default; ``shield?keep_off_static=1:SPEC``) the last resort changes: when
no command passes, only the commands that keep the robot's disc off the static returns for the horizon
are ranked by latest contact, whenever any does (stopping always does, unless the robot already touches
something). Without it the latest contact may be a drive into a wall, or into a person standing still,
to put off a walker who is coming anyway (docs/design.md, "Never into what stands still").

With ``route`` (off by default; ``shield?route=1:SPEC``) the policy is shown, instead of its goal, a nearer
one on the shortest way round what the scan has shown, whenever that stands between the robot and its
goal (:mod:`risknav.agents.route`): the policy has no memory, and behind a wall longer than its laser's
range it would follow the wall back and forth (docs/design.md, "A way round").

The filter itself is not a planner: it never steers towards the goal, and with nothing in range it is inert.
The constants are fixed here, not tuned on any test (docs/design.md, "A safety filter").
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray

from risknav.agents.policy import ObservationSpec, Policy, bind_policy
from risknav.agents.route import ScanRoute, static_returns
from risknav.config import ConfigError, ObservationConfig, RobotConfig
from risknav.env.observation import goal_features
from risknav.types import EgoState, FloatArray, Scan, TrackSet

if TYPE_CHECKING:
    from risknav.env.crowd_nav_env import CrowdNavEnv


@dataclass(frozen=True)
class ShieldConfig:
    """The filter's constants (SI units)."""

    horizon_s: float = 1.2  # how long an action is held in the test
    margin_m: float = 0.03  # added to the robot's radius
    moving_mps: float = 0.05  # a track faster than this is predicted; its scan returns are not static
    speeds: tuple[float, ...] = (0.0, 0.25, 0.5, 0.75, 1.0)  # fractions of max_v (the robot cannot reverse)
    turns: tuple[float, ...] = (-1.0, -0.75, -0.5, -0.25, 0.0, 0.25, 0.5, 0.75, 1.0)  # fractions of max_w
    escape_s: float = 0.0  # > 0: an action must also leave a way out (_ways_out) clear this long; 0: off
    spread_mps: float = 0.0  # each track's radius grows this much per second of look-ahead; 0: off
    keep_off_static: bool = False  # True: when nothing passes, never drive into static returns if avoidable
    route: bool = False  # True: show the policy a way round walls its scan has shown (agents/route.py)

    def record(self) -> dict[str, Any]:
        """The constants as JSON keeps them (tuples as lists): a result's or a policy file's ``shield``.
        Without the escape test (``escape_s`` 0), the spread (``spread_mps`` 0) and ``keep_off_static`` the
        record is what it was before they existed, so files, results and cached pool rows of that filter
        keep matching it."""
        out = {k: list(v) if isinstance(v, tuple) else v for k, v in dataclasses.asdict(self).items()}
        for optional in ("escape_s", "spread_mps", "keep_off_static", "route"):
            if not out[optional]:
                del out[optional]
        return out

    @classmethod
    def from_record(cls, record: dict[str, Any]) -> ShieldConfig:
        """The inverse of :meth:`record`; unknown or missing keys are a ``TypeError``."""
        values: dict[str, Any] = {k: tuple(v) if isinstance(v, list) else v for k, v in record.items()}
        return cls(**values)

    def spec_prefix(self) -> str:
        """How a policy spec names this filter: ``shield:``, or ``shield?key=value&...:`` with the
        numeric constants that differ from the defaults (what ``load_policy`` and a worker rebuild)."""
        default = ShieldConfig()
        changed = [
            f"{k}={getattr(self, k)!r}" for k in _QUERY_KEYS if getattr(self, k) != getattr(default, k)
        ]
        if self.speeds != default.speeds or self.turns != default.turns:
            raise ConfigError("shield: a command grid other than the default has no spec")
        return "shield" + ("?" + "&".join(changed) if changed else "") + ":"

    @classmethod
    def from_query(cls, query: str, spec: str = "") -> ShieldConfig:
        """The constants of a spec's ``key=value&...`` (numbers, and 0 / 1 for ``keep_off_static`` and
        ``route``); a bad one is a ``ConfigError``."""
        values: dict[str, Any] = {}
        for item in filter(None, query.split("&")):
            key, _, value = item.partition("=")
            if key not in _QUERY_KEYS:
                raise ConfigError(
                    f"'{spec}': unknown shield option '{key}' (known: {', '.join(_QUERY_KEYS)})"
                )
            if key in _SWITCHES:
                flag = {"1": True, "true": True, "0": False, "false": False}.get(value.lower())
                if flag is None:
                    raise ConfigError(f"'{spec}': shield option {key} needs 0 or 1, got '{value}'")
                values[key] = flag
                continue
            try:
                values[key] = float(value)
            except ValueError:
                raise ConfigError(f"'{spec}': shield option {key} needs a number, got '{value}'") from None
        return cls(**values)

    def __post_init__(self) -> None:
        if not (
            self.horizon_s > 0
            and min(self.margin_m, self.moving_mps, self.escape_s, self.spread_mps) >= 0
            and math.isfinite(self.horizon_s + self.margin_m + self.escape_s + self.spread_mps)
        ):
            raise ConfigError(
                "shield: horizon_s must be > 0, margin_m, moving_mps, escape_s and spread_mps >= 0 (finite)"
            )


_QUERY_KEYS = ("horizon_s", "margin_m", "moving_mps", "escape_s", "spread_mps", "keep_off_static", "route")
"""The constants a ``shield?key=value:`` spec may set."""
_SWITCHES = ("keep_off_static", "route")
"""The keys of those that are 0 or 1."""


def _commands_grid(cfg: ShieldConfig) -> NDArray[np.float64]:
    """The screened actions, normalised to ``[-1, 1]^2`` as the policy gives them."""
    return np.array([[2.0 * s - 1.0, t] for s in cfg.speeds for t in cfg.turns], dtype=np.float64)


def _arcs(
    pose: tuple[float, float, float], actions: NDArray[np.float64], robot: RobotConfig, steps: int
) -> NDArray[np.float64]:
    """Robot centres ``(C, steps, 2)`` at t = dt .. steps*dt, each action held (exact unicycle arcs)."""
    x0, y0, th0 = pose
    v = (np.clip(actions[:, 0], -1.0, 1.0) + 1.0) * 0.5 * robot.max_v_mps
    w = np.clip(actions[:, 1], -1.0, 1.0) * robot.max_w_radps
    t = robot.dt_s * np.arange(1, steps + 1, dtype=np.float64)
    th = th0 + w[:, None] * t[None, :]
    straight = np.abs(w) < 1e-6
    w_safe = np.where(straight, 1.0, w)
    r = (v / w_safe)[:, None]
    dx = np.where(
        straight[:, None], v[:, None] * t[None, :] * math.cos(th0), r * (np.sin(th) - math.sin(th0))
    )
    dy = np.where(
        straight[:, None], v[:, None] * t[None, :] * math.sin(th0), -r * (np.cos(th) - math.cos(th0))
    )
    return np.stack([x0 + dx, y0 + dy], axis=-1)


HEADINGS = 16
"""World headings of the ways out the escape test tries (``escape_s``)."""


def _ways_out(
    pose: tuple[float, float, float], speeds: NDArray[np.float64], robot: RobotConfig, steps: int
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Each speed x each of ``HEADINGS`` world headings: turn towards the heading as fast as the robot
    turns, then drive straight along it. Returns the centres ``(C, steps, 2)`` and each way's first
    command, normalised. A way out is the same manoeuvre one period later (towards the same heading), so
    one that passes now is still there to take next period, unlike a command held for seconds, which
    turns in a circle."""
    psi = 2.0 * math.pi * np.arange(HEADINGS) / HEADINGS
    v = np.repeat(speeds * robot.max_v_mps, HEADINGS)
    target = np.tile(psi, speeds.size)
    x = np.full(v.size, pose[0])
    y = np.full(v.size, pose[1])
    th = np.full(v.size, pose[2])
    out = np.empty((v.size, steps, 2))
    first = np.empty((v.size, 2))
    turn = robot.max_w_radps * robot.dt_s
    for k in range(steps):  # sub-step exact enough at 0.15 s: heading changes at most max_w * dt a step
        err = (target - th + math.pi) % (2.0 * math.pi) - math.pi
        w = np.clip(err, -turn, turn) / robot.dt_s
        if k == 0:
            first[:, 0] = 2.0 * v / robot.max_v_mps - 1.0
            first[:, 1] = w / robot.max_w_radps
        mid = th + 0.5 * w * robot.dt_s
        x = x + v * robot.dt_s * np.cos(mid)
        y = y + v * robot.dt_s * np.sin(mid)
        th = th + w * robot.dt_s
        out[:, k, 0], out[:, k, 1] = x, y
    return out, first


def first_contact(
    centres: NDArray[np.float64],
    robot_radius_m: float,
    tracks: TrackSet,
    static: FloatArray,
    dt_s: float,
    spread_mps: float = 0.0,
    lead_s: float = 0.0,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """For robot paths ``(C, S, 2)``: the step index of first contact (``S`` if none) and the least
    clearance (m) over the path, against ``tracks`` at constant velocity and ``static`` points. Each
    track's radius grows by ``spread_mps`` per second of look-ahead (``lead_s`` already ahead at step 0:
    tracks that were moved on in time)."""
    c, s, _ = centres.shape
    clearance = np.full((c, s), np.inf)
    if len(tracks):
        t = dt_s * np.arange(1, s + 1, dtype=np.float64)
        future = tracks.positions_world[None, :, :] + t[:, None, None] * tracks.velocities_world[None, :, :]
        d = np.hypot(
            centres[:, :, None, 0] - future[None, :, :, 0], centres[:, :, None, 1] - future[None, :, :, 1]
        )
        radii = tracks.radii_m[None, :] + spread_mps * (lead_s + t)[:, None]  # (S, n)
        clearance = np.minimum(clearance, (d - radii[None, :, :]).min(axis=2))
    if static.shape[0]:
        d = np.hypot(
            centres[:, :, None, 0] - static[None, None, :, 0],
            centres[:, :, None, 1] - static[None, None, :, 1],
        )
        clearance = np.minimum(clearance, d.min(axis=2))
    clearance = clearance - robot_radius_m
    hit = clearance <= 0.0
    first = np.where(hit.any(axis=1), hit.argmax(axis=1), s).astype(np.float64)
    return first, clearance.min(axis=1)


class ScanShield:
    """The filter itself, independent of where scan and tracks come from (the env or the ROS node)."""

    def __init__(self, robot: RobotConfig | None = None, config: ShieldConfig | None = None) -> None:
        self.robot = robot or RobotConfig()
        self.cfg = config or ShieldConfig()
        self.steps = max(1, int(math.ceil(self.cfg.horizon_s / self.robot.dt_s - 1e-9)))
        self.escape_steps = int(math.ceil(self.cfg.escape_s / self.robot.dt_s - 1e-9))
        self.speeds = np.array([f for f in self.cfg.speeds if f > 0] or [1.0], dtype=np.float64)
        self.grid = _commands_grid(self.cfg)
        self.interventions = 0
        self.calls = 0

    def filter(
        self, action: NDArray[np.float32], scan: Scan | None, tracks: TrackSet, ego: EgoState
    ) -> NDArray[np.float32]:
        """``action`` if it passes the test, otherwise the grid's best command (module docstring)."""
        self.calls += 1
        a = np.asarray(action, dtype=np.float64).reshape(2)
        if not np.isfinite(a).all():
            return np.asarray(action, dtype=np.float32)  # the env names the bad action; do not hide it
        pose = (ego.pose.x, ego.pose.y, ego.pose.theta)
        moving = _moving(tracks, self.cfg.moving_mps)
        static = static_returns(scan, pose, moving) if scan is not None else np.zeros((0, 2))
        radius = ego.radius_m + self.cfg.margin_m
        # what no tested path can reach is left out (exactly: the robot's centre moves at most max_v per
        # second, a track at its own speed, over one period and the horizon)
        reach_s = (max(self.steps, self.escape_steps) + 1) * self.robot.dt_s
        here = np.array(pose[:2])
        if static.shape[0]:
            static = static[np.hypot(*(static - here).T) <= radius + self.robot.max_v_mps * reach_s + 1e-6]
        if len(moving):
            gap = np.hypot(*(moving.positions_world - here).T) - moving.radii_m - radius
            closing = (
                self.robot.max_v_mps + np.hypot(*moving.velocities_world.T) + self.cfg.spread_mps
            ) * reach_s
            moving = _subset(moving, gap <= closing + 1e-6)
        if not len(moving) and not static.shape[0]:
            return np.asarray(action, dtype=np.float32)
        candidates = np.vstack([a[None, :], self.grid])
        escape = self.escape_steps > 0
        spread = self.cfg.spread_mps
        arcs = _arcs(pose, candidates, self.robot, self.steps)
        first, clear = first_contact(arcs, radius, moving, static, self.robot.dt_s, spread)
        passing = first >= self.steps
        if passing[0] and (not escape or self._escapes(pose, a, radius, moving, static)):
            return np.asarray(action, dtype=np.float32)
        self.interventions += 1
        near = np.hypot(candidates[:, 0] - a[0], candidates[:, 1] - a[1])
        if escape:  # the ways out that pass, the one whose first command is nearest the action
            ways, commands = _ways_out(pose, self.speeds, self.robot, self.escape_steps)
            first_way, _ = first_contact(ways, radius, moving, static, self.robot.dt_s, spread)
            ok = first_way >= self.escape_steps
            if ok.any():
                gap = np.hypot(commands[:, 0] - a[0], commands[:, 1] - a[1])
                return commands[int(np.argmin(np.where(ok, gap, np.inf)))].astype(np.float32)  # type: ignore[no-any-return]
        if passing.any():
            best = int(np.argmin(np.where(passing, near, np.inf)))
        else:
            order = np.lexsort((near, -clear, -first))
            if self.cfg.keep_off_static and static.shape[0]:
                # true contact (the bare radius) with what stands still, along each command's arc
                off, _ = first_contact(arcs, ego.radius_m, TrackSet.empty(), static, self.robot.dt_s)
                keeps_off = off >= self.steps
                if keeps_off.any():
                    order = order[keeps_off[order]]
            best = int(order[0])
        chosen: NDArray[np.float32] = candidates[best].astype(np.float32)
        return chosen

    def _escapes(
        self,
        pose: tuple[float, float, float],
        action: NDArray[np.float64],
        radius: float,
        moving: TrackSet,
        static: FloatArray,
    ) -> bool:
        """Whether, after one control period of ``action`` from ``pose``, a way out (:func:`_ways_out`)
        passes the test for ``escape_s`` (the tracks one period further on): the robot is not driven
        where it can no longer get out of the way of what comes at it."""
        ((x, y),) = _arcs(pose, action[None, :], self.robot, 1)[0]
        w = float(np.clip(action[1], -1.0, 1.0)) * self.robot.max_w_radps
        later = TrackSet(
            ids=moving.ids,
            positions_world=moving.positions_world + self.robot.dt_s * moving.velocities_world,
            velocities_world=moving.velocities_world,
            radii_m=moving.radii_m,
        )
        then = (float(x), float(y), pose[2] + w * self.robot.dt_s)
        ways, _ = _ways_out(then, self.speeds, self.robot, self.escape_steps)
        dt = self.robot.dt_s
        first, _ = first_contact(ways, radius, later, static, dt, self.cfg.spread_mps, lead_s=dt)
        return bool((first >= self.escape_steps).any())


def _moving(tracks: TrackSet, moving_mps: float) -> TrackSet:
    """The tracks faster than ``moving_mps``: those predicted, whose scan returns are not held still."""
    if not len(tracks):
        return tracks
    speed = np.hypot(tracks.velocities_world[:, 0], tracks.velocities_world[:, 1])
    return _subset(tracks, speed > moving_mps)


def _subset(tracks: TrackSet, keep: NDArray[np.bool_]) -> TrackSet:
    if keep.all():
        return tracks
    return TrackSet(
        ids=tracks.ids[keep],
        positions_world=tracks.positions_world[keep],
        velocities_world=tracks.velocities_world[keep],
        radii_m=tracks.radii_m[keep],
    )


class ShieldedPolicy:
    """``shield:SPEC``: the policy ``SPEC`` with :class:`ScanShield` between it and the wheels."""

    def __init__(self, inner: Policy, config: ShieldConfig | None = None, name: str | None = None) -> None:
        self.inner = inner
        self.config = config or ShieldConfig()
        # what load_policy (and an evaluation worker) rebuilds it from
        self.name = self.config.spec_prefix() + inner.name if name is None else name
        self.observation: ObservationSpec = inner.observation
        self.observation_size = inner.observation_size
        self.shield = ScanShield(config=self.config)
        self.route = ScanRoute(self.shield.robot.radius_m) if self.config.route else None
        self.env: CrowdNavEnv | None = None
        self.meta: dict[str, Any] = dict(getattr(inner, "meta", {}))

    def bind(self, env: CrowdNavEnv) -> None:
        self.env = env
        if self.shield.robot != env.robot_cfg:
            self.shield = ScanShield(env.robot_cfg, self.config)
            if self.route is not None:
                self.route = ScanRoute(env.robot_cfg.radius_m)
        if self.route is not None:
            self.route.reset()  # a new episode: nothing seen yet
        bind_policy(self.inner, env)

    def act(self, obs: NDArray[np.float32]) -> NDArray[np.float32]:
        if self.env is None:
            raise RuntimeError(
                f"{self.name} reads the robot's scan and tracks: bind(env) after every env.reset()"
            )
        env = self.env
        return self.act_on(obs, env.last_scan, env.last_tracks, env.ego_state(), env.world.goal)

    def act_on(
        self,
        obs: NDArray[np.float32],
        scan: Scan | None,
        tracks: TrackSet,
        ego: EgoState,
        goal: FloatArray | None = None,
    ) -> NDArray[np.float32]:
        """The filtered action for ``obs`` given the scan, tracks and odometry it was built from (the ROS
        node's path, which has no env); with ``route``, ``goal`` (world frame) is the goal ``obs`` was
        built for, and the policy may be shown a nearer one on the way round."""
        if self.route is not None and goal is not None:
            obs = self._routed(obs, scan, tracks, ego, goal)
        return self.shield.filter(self.inner.act(obs), scan, tracks, ego)

    def _routed(
        self, obs: NDArray[np.float32], scan: Scan | None, tracks: TrackSet, ego: EgoState, goal: FloatArray
    ) -> NDArray[np.float32]:
        """``obs`` with its goal entries (``o_g``: distance over the goal scale, clipped; sin and cos of the
        bearing) for the goal the route shows, when it shows another."""
        assert self.route is not None
        pose = (ego.pose.x, ego.pose.y, ego.pose.theta)
        self.route.update(scan, pose, tracks)  # every disc track's returns left out, still or moving
        shown = self.route.goal_for(pose, np.asarray(goal, dtype=np.float64))
        if np.array_equal(shown, goal):
            return obs
        slot = self.observation.scan_sectors  # o_l fills the first scan_sectors entries, then o_g
        out = np.array(obs, dtype=np.float32)
        out[slot : slot + 3] = goal_features(
            *pose, float(shown[0]), float(shown[1]), ObservationConfig().goal_distance_scale_m
        )
        return out


class ShieldedEnv(gym.ActionWrapper):  # type: ignore[type-arg]
    """A :class:`~risknav.env.CrowdNavEnv` whose actions pass through :class:`ScanShield` first, on the
    scan and tracks of the observation the action answers: training with ``shield = true`` learns in it,
    so the replay buffer holds the actor's own actions and the filter is part of the dynamics."""

    def __init__(self, env: CrowdNavEnv, config: ShieldConfig | None = None) -> None:
        super().__init__(env)
        self.crowd_env = env
        self.shield = ScanShield(env.robot_cfg, config)

    def action(self, action: NDArray[np.float32]) -> NDArray[np.float32]:
        env = self.crowd_env
        return self.shield.filter(
            np.asarray(action, dtype=np.float32), env.last_scan, env.last_tracks, env.ego_state()
        )
