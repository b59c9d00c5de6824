"""The simulated world: a unicycle robot, a disc crowd, walls, a laser, and swept collision checks."""

from __future__ import annotations

import math

import numpy as np

from risknav.config import ConfigError, LidarConfig, RobotConfig
from risknav.geometry import wrap_angle
from risknav.sim.collision import advance, arena_segments, disc_segment_distance, slide_off_walls
from risknav.sim.crowd.base import CompositeCrowd, CrowdState
from risknav.sim.crowd.spawn import Member, build_models
from risknav.sim.lidar import apply_noise, beam_angles, cast_rays
from risknav.sim.scenario import Scenario
from risknav.types import EgoState, FloatArray, Pose2D, Scan


class World:
    """Ground-truth state of one episode. Build with :meth:`spawn`; advance with :meth:`step`.

    Obstacle arrays are row-aligned: explicit ``[[obstacles]]`` first, then ``[crowd]`` members, then the
    replayed pedestrians of a ``[replay]`` scene. Replayed pedestrians that are not in the scene at the
    moment are parked far outside the arena with ``obstacle_active`` False (they cast no laser returns
    and cannot be hit). After a collision, ``contact_index`` names what was hit (``-2`` a wall, else the
    obstacle's row) and ``robot_at_fault`` says who drove into whom (SPEC 8).
    """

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
        self._angle_increment = 2 * math.pi / self.lidar_cfg.n_beams
        self._noisy = self.lidar_cfg.noise_std_m > 0 or self.lidar_cfg.dropout > 0
        self.time_s = 0.0
        self.robot_pose = Pose2D(0.0, 0.0, 0.0)
        self.robot_v = 0.0
        self.robot_w = 0.0
        self.goal = np.zeros(2)
        self.obstacle_positions = np.zeros((0, 2))
        self.obstacle_velocities = np.zeros((0, 2))
        self.obstacle_radii = np.zeros(0)
        self.obstacle_active = np.zeros(0, dtype=bool)
        self.obstacle_is_pedestrian = np.zeros(0, dtype=bool)
        self.crowd = CompositeCrowd([], 0)
        self.contact_index = -1
        self.robot_at_fault = False
        self._circles = np.zeros((0, 3))
        self._state: CrowdState | None = None  # the crowd models' view, refreshed each period
        self._rng = np.random.default_rng(0)  # replaced by the episode's generator in spawn()

    # ------------------------------------------------------------------------------------------ spawn
    def spawn(self, rng: np.random.Generator) -> None:
        """Lay out a fresh episode from the scenario, drawing every random choice from ``rng``."""
        s = self.scenario
        self._rng = rng
        self.time_s = 0.0
        self.robot_v = 0.0
        self.robot_w = 0.0
        self.contact_index = -1
        self.robot_at_fault = False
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
            base = pos
            pos = pos + rng.uniform(-s.jitter_position_m, s.jitter_position_m, pos.shape)
            self._separate_reactive(rng, base, pos)
        members = [Member(o, pos[i], o.radius_m, o.speed_mps, o.waypoints) for i, o in enumerate(specs)]
        if s.crowd is not None and s.crowd.count:
            members += self._draw_crowd(rng, members)
        models, radii, positions = build_models(
            s,
            members,
            rng,
            start=self.robot_pose.position,
            goal=self.goal,
            walls=self.walls,
            dt_s=self.robot_cfg.dt_s,
        )
        n = radii.shape[0]
        self.obstacle_positions = np.ascontiguousarray(positions)
        self.obstacle_radii = np.ascontiguousarray(radii)
        self.obstacle_active = np.ones(n, dtype=bool)
        self.obstacle_is_pedestrian = np.array(
            [m.spec.motion != "static" for m in members] + [True] * (n - len(members)), dtype=bool
        )
        self.crowd = CompositeCrowd(models, n)
        self.obstacle_velocities = np.zeros((n, 2))
        self.obstacle_velocities = self.crowd.reset(self._crowd_state(), rng)
        slide_off_walls(
            self.obstacle_positions.copy(),
            self.obstacle_positions,
            self.obstacle_velocities,
            self.obstacle_radii,
            self.walls,
        )
        self._circles = np.ascontiguousarray(np.column_stack([self.obstacle_positions, self.obstacle_radii]))

    def _separate_reactive(self, rng: np.random.Generator, base: FloatArray, pos: FloatArray) -> None:
        """Jitter must not start a reactive pedestrian overlapping another disc (scripted discs may
        overlap, as in the paper): redraw its jitter, or keep the written position. Scenarios without
        reactive obstacles draw nothing here, so the paper's episodes are unchanged."""
        specs = self.scenario.obstacles
        radii = np.array([o.radius_m for o in specs])
        j = self.scenario.jitter_position_m
        for i, o in enumerate(specs):
            if not o.reactive:
                continue
            for attempt in range(51):
                gap = np.hypot(*(pos - pos[i]).T) - radii - radii[i]
                gap[i] = np.inf
                if gap.min() > 0.02:
                    break
                pos[i] = base[i] + rng.uniform(-j, j, 2) if attempt < 50 else base[i]

    def _crowd_state(self) -> CrowdState:
        """The models' view of this period. One record per world, refreshed in place (its robot arrays
        are fresh each period): building a dataclass of ten fields every step costs more than the rest."""
        p = self.robot_pose
        v = self.robot_v
        robot = np.array((p.x, p.y, v * math.cos(p.theta), v * math.sin(p.theta)))
        st = self._state
        if st is None:
            st = self._state = CrowdState(
                time_s=0.0,
                dt_s=self.robot_cfg.dt_s,
                positions=self.obstacle_positions,
                velocities=self.obstacle_velocities,
                radii=self.obstacle_radii,
                active=self.obstacle_active,
                walls=self.walls,
                robot_position=robot[:2],
                robot_velocity=robot[2:],
                robot_radius_m=self.robot_cfg.radius_m,
            )
        st.time_s = self.time_s
        st.positions = self.obstacle_positions
        st.velocities = self.obstacle_velocities
        st.radii = self.obstacle_radii
        st.active = self.obstacle_active
        st.walls = self.walls
        st.robot_position = robot[:2]
        st.robot_velocity = robot[2:]
        return st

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
        raise ConfigError(f"scenario {s.name}: could not place a start and a goal clear of the walls")

    def _clear_of_walls(self, p: FloatArray) -> bool:
        return bool(disc_segment_distance(float(p[0]), float(p[1]), self.walls) > self.scenario.wall_margin_m)

    def _draw_crowd(self, rng: np.random.Generator, fixed: list[Member]) -> list[Member]:
        """The ``[crowd]`` members: radius, then a position clear of start, goal, walls (and, for reactive
        members, of every disc placed before), then speed; goals are drawn later by the model builder."""
        c = self.scenario.crowd
        assert c is not None
        s = self.scenario
        start, goal = self.robot_pose.position, self.goal
        spec = c.as_obstacle()
        placed = [(m.position, m.radius_m) for m in fixed]
        out = []
        for i in range(c.count):
            radius = c.radius_m if c.radius_range_m is None else float(rng.uniform(*c.radius_range_m))
            hw, hh = s.arena_width_m / 2 - radius, s.arena_height_m / 2 - radius
            for _ in range(1000):
                p = rng.uniform((-hw, -hh), (hw, hh))
                if (
                    np.hypot(*(p - start)) > c.clearance_m + radius + self.robot_cfg.radius_m
                    and np.hypot(*(p - goal)) > c.clearance_m + radius
                    and disc_segment_distance(float(p[0]), float(p[1]), self.walls) >= radius
                    and not (spec.reactive and any(np.hypot(*(p - q)) < radius + r + 0.02 for q, r in placed))
                ):
                    break
            else:
                raise ConfigError(
                    f"scenario {s.name}: no room for crowd member {i} clear of start, goal, walls and "
                    f"other pedestrians (fewer members, a smaller clearance_m or a bigger arena)"
                )
            placed.append((p, radius))
            out.append(Member(spec, p, radius, 0.0, ()))
        for m in out:
            m.speed_mps = c.speed_mps if c.speed_range_mps is None else float(rng.uniform(*c.speed_range_mps))
        return out

    # ------------------------------------------------------------------------------------------- step
    def step(self, v_mps: float, w_radps: float) -> bool:
        """Advance one control period with the robot commanding ``(v, w)``; True if it collided."""
        cfg = self.robot_cfg
        p = self.robot_pose
        desired = self.crowd.update(self._crowd_state(), self._rng)
        x, y, th, contact, pos, vel = advance(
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
        self.contact_index = contact
        if contact != -1:
            self.robot_at_fault = self._robot_at_fault(contact)
            return True
        return False

    def _robot_at_fault(self, j: int) -> bool:
        """SPEC 8: the robot is at fault when its speed toward the obstacle (along the line of centres)
        exceeds the obstacle's speed toward the robot; a wall never moves, so hitting one is the robot's."""
        if j < 0:
            return True
        d = self.obstacle_positions[j] - self.robot_pose.position
        n = d / max(float(np.hypot(*d)), 1e-12)
        robot_toward = float(self.robot_velocity_world() @ n)
        obstacle_toward = -float(self.obstacle_velocities[j] @ n)
        return robot_toward > obstacle_toward

    # ------------------------------------------------------------------------------------------- copy
    def clone(self) -> World:
        """An independent copy of this episode's state: stepped with the same robot commands (and, with a
        noisy laser, the same :meth:`scan` calls) it sees exactly the same future, and stepping it leaves
        this world and its random generator untouched.

        Arrays are copied, the crowd models deep-copied (aliases between them and the world's arrays are
        kept), the generator copied with its bit generator's state; the scenario and the configurations
        are immutable and shared. This is how a privileged planner looks into the crowd's true future.
        """
        import copy

        bits = self._rng.bit_generator
        twin_bits = type(bits)()
        twin_bits.state = bits.state
        memo: dict[int, object] = {
            id(self.scenario): self.scenario,
            id(self.robot_cfg): self.robot_cfg,
            id(self.lidar_cfg): self.lidar_cfg,
            id(self.robot_pose): self.robot_pose,  # frozen
            id(self._rng): np.random.Generator(twin_bits),
        }
        twin = World.__new__(World)
        for key, value in self.__dict__.items():
            setattr(twin, key, copy.deepcopy(value, memo))
        return twin

    # ------------------------------------------------------------------------------------------ sense
    def scan(self) -> Scan:
        """A laser scan from the robot's current pose (ROS conventions: ``inf`` for no return)."""
        lc = self.lidar_cfg
        p = self.robot_pose
        ranges = cast_rays(p.x, p.y, p.theta, self.beam_angles, self.walls, self._circles, lc.range_max_m)
        if self._noisy:
            ranges = apply_noise(ranges, self._rng, lc.noise_std_m, lc.dropout, lc.range_max_m)
        return Scan(
            ranges_m=ranges,
            angle_min_rad=0.0,
            angle_increment_rad=self._angle_increment,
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
