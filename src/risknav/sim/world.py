"""The simulated world: a unicycle robot, a disc crowd, walls, a laser, and swept collision checks."""

from __future__ import annotations

import math

import numpy as np

from risknav.config import LidarConfig, RobotConfig
from risknav.geometry import wrap_angle
from risknav.sim.collision import advance, arena_segments, disc_segment_distance, slide_off_walls
from risknav.sim.crowd import ScriptedCrowd
from risknav.sim.lidar import apply_noise, beam_angles, cast_rays
from risknav.sim.scenario import Scenario
from risknav.types import EgoState, FloatArray, Pose2D, Scan

_MODE = {
    ("constant", "axis"): 0,
    ("constant", "polar"): 0,
    ("static", "axis"): 0,
    ("static", "polar"): 0,
    ("random", "axis"): 1,
    ("random", "polar"): 2,
}


class World:
    """Ground-truth state of one episode. Build with :meth:`spawn`; advance with :meth:`step`."""

    def __init__(
        self, scenario: Scenario, robot: RobotConfig | None = None, lidar: LidarConfig | None = None
    ) -> None:
        self.scenario = scenario
        self.robot_cfg = robot or RobotConfig()
        self.lidar_cfg = lidar or LidarConfig()
        extra = np.array(scenario.walls, dtype=np.float64).reshape(-1, 4)
        self.walls = np.ascontiguousarray(
            np.vstack([arena_segments(scenario.arena_width_m, scenario.arena_height_m), extra])
        )
        self.beam_angles = beam_angles(self.lidar_cfg.n_beams)
        self.time_s = 0.0
        self.robot_pose = Pose2D(0.0, 0.0, 0.0)
        self.robot_v = 0.0
        self.robot_w = 0.0
        self.goal = np.zeros(2)
        self.obstacle_positions = np.zeros((0, 2))
        self.obstacle_velocities = np.zeros((0, 2))
        self.obstacle_radii = np.zeros(0)
        self.crowd = ScriptedCrowd(np.zeros((0, 2)), np.zeros(0, np.int64), np.zeros(0), np.zeros(0))
        self._circles = np.zeros((0, 3))
        self._rng = np.random.default_rng(0)  # replaced by the episode's generator in spawn()

    # ------------------------------------------------------------------------------------------ spawn
    def spawn(self, rng: np.random.Generator) -> None:
        """Lay out a fresh episode from the scenario, drawing every random choice from ``rng``."""
        s = self.scenario
        self._rng = rng
        self.time_s = 0.0
        self.robot_v = 0.0
        self.robot_w = 0.0
        if s.random_start_goal:
            start, goal, heading = self._draw_start_goal(rng)
        else:
            start, goal = np.array(s.robot_start), np.array(s.goal)
            heading = s.robot_heading_rad
        if s.jitter_heading_rad > 0:
            heading += rng.uniform(-s.jitter_heading_rad, s.jitter_heading_rad)
        self.robot_pose = Pose2D(float(start[0]), float(start[1]), wrap_angle(heading))
        self.goal = goal.astype(np.float64)

        specs = s.obstacles
        pos = np.array([o.position for o in specs], dtype=np.float64).reshape(-1, 2)
        if s.jitter_position_m > 0 and len(specs):
            pos = pos + rng.uniform(-s.jitter_position_m, s.jitter_position_m, pos.shape)
        radii = np.array([o.radius_m for o in specs], dtype=np.float64)
        base = np.array([o.velocity for o in specs], dtype=np.float64).reshape(-1, 2)
        mode = np.array([_MODE[(o.motion, o.distribution)] for o in specs], dtype=np.int64)
        speed = np.array([o.speed_mps for o in specs], dtype=np.float64)
        redraw = np.array([o.redraw_s for o in specs], dtype=np.float64)
        if s.crowd is not None and s.crowd.count:
            c = s.crowd
            cpos = self._draw_crowd_positions(rng, c.count, c.radius_m, c.clearance_m)
            pos = np.vstack([pos, cpos])
            radii = np.concatenate([radii, np.full(c.count, c.radius_m)])
            base = np.vstack([base, np.zeros((c.count, 2))])
            mode = np.concatenate([mode, np.full(c.count, _MODE[(c.motion, c.distribution)], np.int64)])
            speed = np.concatenate([speed, np.full(c.count, c.speed_mps)])
            redraw = np.concatenate([redraw, np.full(c.count, c.redraw_s)])
        self.obstacle_positions = np.ascontiguousarray(pos)
        self.obstacle_radii = np.ascontiguousarray(radii)
        self.crowd = ScriptedCrowd(base, mode, speed, redraw)
        self.obstacle_velocities = self.crowd.reset(rng).copy()
        slide_off_walls(
            self.obstacle_positions.copy(),
            self.obstacle_positions,
            self.obstacle_velocities,
            self.obstacle_radii,
            self.walls,
        )
        self._circles = np.ascontiguousarray(np.column_stack([self.obstacle_positions, self.obstacle_radii]))

    def _draw_start_goal(self, rng: np.random.Generator) -> tuple[FloatArray, FloatArray, float]:
        s = self.scenario
        hw = s.arena_width_m / 2 - s.wall_margin_m
        hh = s.arena_height_m / 2 - s.wall_margin_m
        for _ in range(1000):
            start = rng.uniform((-hw, -hh), (hw, hh))
            goal = rng.uniform((-hw, -hh), (hw, hh))
            if (
                np.hypot(*(goal - start)) >= s.min_start_goal_m
                and self._clear_of_walls(start)
                and self._clear_of_walls(goal)
            ):
                return start, goal, float(rng.uniform(-math.pi, math.pi))
        raise RuntimeError(f"scenario {s.name}: could not place start and goal")

    def _clear_of_walls(self, p: FloatArray) -> bool:
        return bool(disc_segment_distance(float(p[0]), float(p[1]), self.walls) > self.scenario.wall_margin_m)

    def _draw_crowd_positions(
        self, rng: np.random.Generator, count: int, radius: float, clearance: float
    ) -> FloatArray:
        s = self.scenario
        hw, hh = s.arena_width_m / 2 - radius, s.arena_height_m / 2 - radius
        start, goal = self.robot_pose.position, self.goal
        out = np.empty((count, 2))
        for i in range(count):
            for _ in range(1000):
                p = rng.uniform((-hw, -hh), (hw, hh))
                if (
                    np.hypot(*(p - start)) > clearance + radius + self.robot_cfg.radius_m
                    and np.hypot(*(p - goal)) > clearance + radius
                ):
                    break
            else:
                raise RuntimeError(f"scenario {s.name}: no room for obstacle {i} clear of start and goal")
            out[i] = p
        return out

    # ------------------------------------------------------------------------------------------- step
    def step(self, v_mps: float, w_radps: float) -> bool:
        """Advance one control period with the robot commanding ``(v, w)``; True if it collided."""
        cfg = self.robot_cfg
        p = self.robot_pose
        desired = self.crowd.update(self.time_s, self._rng)
        x, y, th, collided, pos, vel = advance(
            p.x,
            p.y,
            p.theta,
            v_mps,
            w_radps,
            cfg.dt_s / cfg.substeps,
            cfg.substeps,
            self.obstacle_positions,
            desired,
            self.obstacle_radii,
            self.walls,
            cfg.radius_m,
        )
        self.obstacle_velocities = vel
        self.obstacle_positions = pos
        self.robot_pose = Pose2D(x, y, th)
        self.robot_v, self.robot_w = v_mps, w_radps
        self.time_s += cfg.dt_s
        self._circles[:, :2] = pos
        return collided

    # ------------------------------------------------------------------------------------------ sense
    def scan(self) -> Scan:
        """A laser scan from the robot's current pose (ROS conventions: ``inf`` for no return)."""
        lc = self.lidar_cfg
        p = self.robot_pose
        ranges = cast_rays(p.x, p.y, p.theta, self.beam_angles, self.walls, self._circles, lc.range_max_m)
        if lc.noise_std_m > 0 or lc.dropout > 0:
            ranges = apply_noise(ranges, self._rng, lc.noise_std_m, lc.dropout, lc.range_max_m)
        return Scan(
            ranges_m=ranges,
            angle_min_rad=0.0,
            angle_increment_rad=2 * math.pi / lc.n_beams,
            range_min_m=lc.range_min_m,
            range_max_m=lc.range_max_m,
            stamp_s=self.time_s,
        )

    def ego_state(self) -> EgoState:
        return EgoState(
            pose=self.robot_pose, v_mps=self.robot_v, w_radps=self.robot_w, radius_m=self.robot_cfg.radius_m
        )

    def robot_velocity_world(self) -> FloatArray:
        th = self.robot_pose.theta
        return np.array([self.robot_v * math.cos(th), self.robot_v * math.sin(th)])
