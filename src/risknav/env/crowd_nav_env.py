"""``risknav/CrowdNav-v0``: a TurtleBot3 Burger crossing a non-cooperative disc crowd (SPEC 6-7).

Action: ``Box(-1, 1, (2,))`` mapped to ``v = (a0 + 1) / 2 * v_max`` in ``[0, 0.22]`` m/s and
``w = a1 * w_max`` in ``[-2, 2]`` rad/s, held for ``dt = 0.15`` s.

Observation: see :mod:`risknav.env.observation` (``360 + 3 + 2 + 6 K`` floats by default).

Scenario: a registered name, a TOML path or a record; or a :class:`~risknav.sim.mix.ScenarioMix`, from
which each ``reset`` draws the episode's scenario with the env's ``np_random`` (the world, perception and
time limit follow the drawn scenario; the observation and action spaces never change; the reset ``info``
names it as ``scenario``).

Episode end: terminated on reaching the goal (<= 0.2 m) or on any collision (a collision is a failure,
also in tests); truncated at the scenario's time limit.

``info`` each step: ``reward_terms`` (every term by name), ``outcome`` (running / success / collision /
timeout), and the ground-truth facts the metrics use: ``min_clearance_m`` (nearest obstacle surface to
the robot centre), ``ego_violation`` (a surface within the ego radius 0.787 x width), ``max_p_ttc``
(largest true P_ttc), ``obstacle_in_range`` (a surface within l_max), ``robot_position``, ``v_mps``,
``w_radps``, ``distance_to_goal_m``, ``time_s``, ``n_tracks``, and for the pedestrians (active
obstacles whose motion is not ``static``, SPEC 8) ``personal_space_violation`` (a pedestrian surface within
0.3 m of the robot centre) and ``min_pedestrian_distance_m`` (the smallest gap between the robot's disc
and a pedestrian's disc, negative on overlap, ``inf`` with none); the reset ``info`` also holds
``goal_position``. The step that collides also holds ``contact_index`` (``-2`` a wall, else the obstacle
row) and ``collision_robot_at_fault`` (SPEC 8 attribution; a wall hit is always the robot's fault).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

import gymnasium as gym
import numba
import numpy as np
from numpy.typing import NDArray

from risknav.config import ConfigError, LidarConfig, ObservationConfig, RewardConfig, RobotConfig
from risknav.env.observation import ObservationBuilder, Perception, TopK, command_from_action, observe
from risknav.env.oracle import OraclePerception
from risknav.env.reward import REWARD_PRESETS, PaperReward
from risknav.risk.probability import ground_truth_risk
from risknav.sim.mix import ScenarioMix
from risknav.sim.scenario import Scenario
from risknav.sim.scenarios import get_scenario
from risknav.sim.world import World
from risknav.types import EgoState, FloatArray, Outcome, Scan, TrackSet

EGO_RADIUS_FACTOR = 0.787
SOCIAL_P_TTC = 0.4
PERSONAL_SPACE_M = 0.3
"""SPEC 8 personal-space radius, measured from the robot centre to a pedestrian's surface."""
_OUTCOME_VALUE = {o: o.value for o in Outcome}  # an enum's .value is a descriptor call, this a lookup


@numba.njit(cache=True)
def pedestrian_clearance(
    x: float,
    y: float,
    positions: FloatArray,
    radii: FloatArray,
    active: NDArray[np.bool_],
    pedestrian: NDArray[np.bool_],
) -> float:
    """The smallest distance from ``(x, y)`` to the surface of an obstacle that is both ``active`` and a
    ``pedestrian`` (``inf`` when there is none)."""
    best = math.inf
    for i in range(positions.shape[0]):
        if active[i] and pedestrian[i]:
            dx = positions[i, 0] - x
            dy = positions[i, 1] - y
            best = min(best, math.sqrt(dx * dx + dy * dy) - radii[i])
    return best


@numba.njit(cache=True)
def _ground_truth_kernel(
    x: float,
    y: float,
    theta: float,
    v: float,
    positions: FloatArray,
    velocities: FloatArray,
    radii: FloatArray,
    active: NDArray[np.bool_],
    pedestrian: NDArray[np.bool_],
    robot_radius: float,
    dt: float,
) -> tuple[float, float, float]:
    """:func:`~risknav.risk.probability.ground_truth_risk` and :func:`pedestrian_clearance` in one call
    (the step's ground truth: one compiled call costs less than two)."""
    clearance, max_p_ttc = ground_truth_risk(
        x, y, v * math.cos(theta), v * math.sin(theta), positions, velocities, radii, robot_radius, dt
    )
    return clearance, max_p_ttc, pedestrian_clearance(x, y, positions, radii, active, pedestrian)


def nominal_radius(scenario: Scenario) -> float:
    """The scan perception's nominal obstacle radius: the median of the scenario's obstacle radii.

    In the default ``radius_mode="estimate"`` it is only the prior of each track's radius estimate (the
    size a deployment expects, a weak prior); with ``radius_mode="nominal"`` every track gets it.
    """
    radii = [o.radius_m for o in scenario.obstacles] + (
        [scenario.crowd.radius_m] * scenario.crowd.count if scenario.crowd else []
    )
    return float(np.median(radii)) if radii else 0.0505


def _lidar_perception(world: World, range_m: float, dt_s: float) -> Perception:
    from risknav.perception import LidarPerception, PerceptionConfig

    # radii are estimated from the scan; the scenario's median radius is the estimate's prior
    return LidarPerception(PerceptionConfig(obstacle_radius_m=nominal_radius(world.scenario)), dt_s=dt_s)


def _oracle_perception(world: World, range_m: float, dt_s: float) -> Perception:
    return OraclePerception(world, range_m)


PERCEPTIONS: dict[str, Callable[[World, float, float], Perception]] = {
    "lidar": _lidar_perception,
    "oracle": _oracle_perception,
}
DEFAULT_PERCEPTION = "lidar"


class CrowdNavEnv(gym.Env[NDArray[np.float32], NDArray[np.float32]]):
    """Risk-aware crowd navigation environment (see the module docstring for its spec)."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(
        self,
        scenario: str | Scenario | ScenarioMix = "train",
        k: int = 1,
        cp: str = "full",
        perception: str = DEFAULT_PERCEPTION,
        scan_sectors: int = 360,
        n_beams: int = 360,
        reward: str | RewardConfig = "paper",
        render_mode: str | None = None,
        lidar_noise_std_m: float = 0.0,
        lidar_dropout: float = 0.0,
        time_limit_s: float | None = None,
        robot: RobotConfig | None = None,
    ) -> None:
        super().__init__()
        # a mix draws each episode's scenario at reset (docs/design.md, "Training across crowds")
        self.mix: ScenarioMix | None = None
        self._time_limit_s = time_limit_s
        if isinstance(scenario, ScenarioMix):
            self.mix, self.scenario = scenario, scenario.preview()
        else:
            self.scenario = get_scenario(scenario)
        if time_limit_s is not None:
            if not time_limit_s > 0:
                raise ConfigError(f"time_limit_s must be > 0, got {time_limit_s}")
            from dataclasses import replace

            self.scenario = replace(self.scenario, time_limit_s=float(time_limit_s))
        if perception not in PERCEPTIONS:
            raise ConfigError(f"perception must be one of {sorted(PERCEPTIONS)}, got {perception!r}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ConfigError(f"render_mode must be one of {self.metadata['render_modes']}")
        reward_cfg = _reward_config(reward)
        self._next_reward: RewardConfig | None = None
        self.robot_cfg = robot or RobotConfig()
        self.lidar_cfg = LidarConfig(n_beams=n_beams, noise_std_m=lidar_noise_std_m, dropout=lidar_dropout)
        self.obs_cfg = ObservationConfig(k=k, cp=cp, scan_sectors=scan_sectors)
        self.perception_name = perception
        self.render_mode = render_mode
        self.world = World(self.scenario, self.robot_cfg, self.lidar_cfg)
        self.builder = ObservationBuilder(self.obs_cfg, self.lidar_cfg, self.robot_cfg)
        self.reward_fn = PaperReward(reward_cfg)
        self.max_steps = self.scenario.max_steps(self.robot_cfg.dt_s)
        self.ego_radius_m = EGO_RADIUS_FACTOR * self.robot_cfg.width_m
        self.observation_space = gym.spaces.Box(self.builder.low, self.builder.high, dtype=np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        self.perception: Perception = PERCEPTIONS[perception](
            self.world, self.lidar_cfg.range_max_m, self.robot_cfg.dt_s
        )
        self.steps = 0
        self.outcome = Outcome.RUNNING
        self.last_scan: Scan | None = None
        self.last_tracks = TrackSet.empty()
        self.last_topk = TopK(np.zeros(0, np.intp), np.zeros(0), np.zeros(0))
        self._renderer: Any = None

    # ---------------------------------------------------------------------------------------- gym API
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        super().reset(seed=seed)
        if self.mix is not None:
            self._use_scenario(self.mix.draw(self.np_random))
        self.world.spawn(self.np_random)
        self.perception.reset()
        if self._next_reward is not None:
            self.reward_fn = PaperReward(self._next_reward)
            self._next_reward = None
        self.reward_fn.reset(self.world.robot_pose, self.world.goal)
        self.steps = 0
        self.outcome = Outcome.RUNNING
        obs = self._observe()
        info = self._ground_truth_info()
        info["outcome"] = _OUTCOME_VALUE[self.outcome]
        info["goal_position"] = (float(self.world.goal[0]), float(self.world.goal[1]))
        if self.mix is not None:
            info["scenario"] = self.scenario.name
        return obs, info

    def step(
        self, action: NDArray[np.float32]
    ) -> tuple[NDArray[np.float32], float, bool, bool, dict[str, Any]]:
        # command_from_action checks the action and lands within the robot's limits: nothing to clip
        return self._advance(*command_from_action(action, self.robot_cfg))

    def step_command(
        self, v_mps: float, w_radps: float
    ) -> tuple[NDArray[np.float32], float, bool, bool, dict[str, Any]]:
        """:meth:`step` with the command in physical units (what a ROS bridge receives on ``/cmd_vel``);
        the command is clipped to the robot's limits, and a non-finite one is a ``ValueError``."""
        if self.outcome is not Outcome.RUNNING:
            raise RuntimeError("step() called on a finished episode: call reset() first")
        if not (math.isfinite(v_mps) and math.isfinite(w_radps)):
            raise ValueError(f"command contains NaN or inf: v={v_mps}, w={w_radps}")
        rc = self.robot_cfg
        v = min(rc.max_v_mps, max(0.0, float(v_mps)))
        w = min(rc.max_w_radps, max(-rc.max_w_radps, float(w_radps)))
        return self._advance(v, w)

    def _advance(self, v: float, w: float) -> tuple[NDArray[np.float32], float, bool, bool, dict[str, Any]]:
        if self.outcome is not Outcome.RUNNING:
            raise RuntimeError("step() called on a finished episode: call reset() first")
        world = self.world
        collided = world.step(v, w)
        self.steps += 1
        obs = self._observe()
        info = self._ground_truth_info()
        reward, terms, reached = self.reward_fn(
            world.robot_pose, collided, info["ego_violation"], info["max_p_ttc"] > SOCIAL_P_TTC
        )
        terminated = collided or reached
        truncated = not terminated and self.steps >= self.max_steps
        if collided:
            self.outcome = Outcome.COLLISION
            info["contact_index"] = world.contact_index
            info["collision_robot_at_fault"] = world.robot_at_fault
            info["collision_side"], info["collider_speed_mps"] = self._contact_geometry()
        elif reached:
            self.outcome = Outcome.SUCCESS
        elif truncated:
            self.outcome = Outcome.TIMEOUT
        info["reward_terms"] = terms
        info["outcome"] = _OUTCOME_VALUE[self.outcome]
        info["distance_to_goal_m"] = self.reward_fn.distance_to_goal(world.robot_pose)
        return obs, float(reward), terminated, truncated, info

    def render(self) -> NDArray[np.uint8] | None:  # type: ignore[override]
        if self.render_mode != "rgb_array":
            return None
        if self._renderer is None:
            from risknav.env.render import Renderer

            self._renderer = Renderer()
        frame: NDArray[np.uint8] = self._renderer.draw(self)
        return frame

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    # ---------------------------------------------------------------------------------------- helpers
    def _use_scenario(self, scenario: Scenario) -> None:
        """Switch to a mix's drawn scenario: a new world, perception and time limit when it changed (the
        observation and action spaces do not depend on the scenario)."""
        if self._time_limit_s is not None:
            from dataclasses import replace

            scenario = replace(scenario, time_limit_s=float(self._time_limit_s))
        if scenario == self.scenario:
            return
        self.scenario = scenario
        self.world = World(scenario, self.robot_cfg, self.lidar_cfg)
        self.perception = PERCEPTIONS[self.perception_name](
            self.world, self.lidar_cfg.range_max_m, self.robot_cfg.dt_s
        )
        self.max_steps = scenario.max_steps(self.robot_cfg.dt_s)

    def set_mix_weights(self, weights: Sequence[float]) -> None:
        """Re-weight the scenario mix from the next ``reset`` on (a training curriculum's next phase);
        an env built on one scenario has no mix and refuses."""
        if self.mix is None:
            raise ValueError("this env trains on one scenario, not a mix: it has no weights to set")
        self.mix = self.mix.reweighted(weights)

    def _contact_geometry(self) -> tuple[str, float]:
        """Where the contact of a collision came from and how fast the other party moved: ``"wall"`` (speed
        0) or, for an obstacle, ``"front"`` / ``"side"`` / ``"back"`` by the bearing of its centre in the
        robot's frame (within 45 degrees of the heading, within 45 degrees of its reverse, else side)."""
        w = self.world
        j = w.contact_index
        if j < 0:
            return "wall", 0.0
        pose = w.robot_pose
        dx, dy = w.obstacle_positions[j] - pose.position
        bearing = abs((math.atan2(dy, dx) - pose.theta + math.pi) % (2 * math.pi) - math.pi)
        side = "front" if bearing < math.pi / 4 else "back" if bearing > 3 * math.pi / 4 else "side"
        return side, float(math.hypot(*w.obstacle_velocities[j]))

    def set_reward(self, reward: str | RewardConfig) -> None:
        """Use another reward (a preset name or a ``RewardConfig``) from the next ``reset`` on (a training
        curriculum's next phase); an unknown preset is a ``ConfigError``."""
        self._next_reward = _reward_config(reward)

    def action_to_command(self, action: NDArray[np.float32]) -> tuple[float, float]:
        """Map a normalised action to ``(v, w)``; NaN or a wrong shape is a ``ValueError``."""
        return command_from_action(action, self.robot_cfg)

    def ego_state(self) -> EgoState:
        return self.world.ego_state()

    def _observe(self) -> NDArray[np.float32]:
        scan = self.world.scan()
        ego = self.world.ego_state()
        obs, tracks, topk = observe(self.perception, self.builder, scan, ego, self.world.goal)
        self.last_scan, self.last_tracks, self.last_topk = scan, tracks, topk
        return obs

    def _ground_truth_info(self) -> dict[str, Any]:
        w = self.world
        pose = w.robot_pose
        clearance, max_p_ttc, ped = _ground_truth_kernel(
            pose.x,
            pose.y,
            pose.theta,
            w.robot_v,
            w.obstacle_positions,
            w.obstacle_velocities,
            w.obstacle_radii,
            w.obstacle_active,
            w.obstacle_is_pedestrian,
            self.robot_cfg.radius_m,
            self.robot_cfg.dt_s,
        )
        return {
            "min_clearance_m": clearance,
            "ego_violation": clearance < self.ego_radius_m,
            "personal_space_violation": ped < PERSONAL_SPACE_M,
            "min_pedestrian_distance_m": ped - self.robot_cfg.radius_m,
            "max_p_ttc": max_p_ttc,
            "obstacle_in_range": clearance < self.lidar_cfg.range_max_m,
            "robot_position": (pose.x, pose.y),
            "v_mps": w.robot_v,
            "w_radps": w.robot_w,
            "time_s": w.time_s,
            "n_tracks": self.last_tracks.ids.shape[0],
        }


def _reward_config(reward: str | RewardConfig) -> RewardConfig:
    if isinstance(reward, RewardConfig):
        return reward
    if reward not in REWARD_PRESETS:
        raise ConfigError(f"reward must be one of {sorted(REWARD_PRESETS)}, got {reward!r}")
    return REWARD_PRESETS[reward]
