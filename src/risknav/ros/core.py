"""The robot side without ROS: a scan, odometry and a goal in, a velocity command out (SPEC 10).

The node calls the same perception (:class:`~risknav.perception.LidarPerception`), risk and observation
code (:func:`~risknav.env.observation.observe`) as the simulator, and maps the policy's action with the
env's :func:`~risknav.env.observation.command_from_action`, so the same scan and odometry give the same
command. What a real robot adds is handled here: any ``LaserScan`` layout is resampled and clipped to the
policy's laser, bad readings are cleaned or make the scan unusable, and a watchdog stops the robot when
data go stale. Every unusable input gives a zero command and a warning, never an exception.

Beam readings (REP 117, with the common driver habit of ``0`` for no return): ``+inf``, ``[0,
range_min)``, ``> range_max`` and beyond the policy's ``l_max`` mean no return; ``NaN``, ``-inf`` and
negative values are invalid and also become no return, but a scan with more than
``max_invalid_beam_fraction`` of them, or fewer than ``min_valid_returns`` real returns (a blind sensor),
is unusable.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from risknav.agents.policy import Policy, check_observation_size, load_policy
from risknav.agents.shield import ShieldedPolicy
from risknav.config import ConfigError, LidarConfig, ObservationConfig, RobotConfig
from risknav.env.observation import ObservationBuilder, command_from_action, observe, resample_ranges
from risknav.geometry import wrap_angle
from risknav.perception import LidarPerception, PerceptionConfig
from risknav.types import EgoState, FloatArray, Pose2D, Scan, TrackSet

ANGLE_TOLERANCE_RAD = 1e-6
"""A scan whose layout matches the policy's laser within this (float32 message angles) is not resampled."""


@dataclass(frozen=True)
class NodeSettings:
    """Everything the node is told (CLI options or ROS parameters). Times in s, lengths in m."""

    policy: str = "pretrained:k1"
    obstacle_radius_m: float = 0.0505
    min_radius_m: float = 0.02
    max_radius_m: float = 0.35
    scan_period_s: float = 0.15
    scan_timeout_s: float = 0.5
    odom_timeout_s: float = 0.5
    goal_tolerance_m: float = 0.2
    max_invalid_beam_fraction: float = 0.2
    min_valid_returns: int = 1
    odom_frame: str = "odom"

    def __post_init__(self) -> None:
        positive = ("obstacle_radius_m", "scan_period_s", "scan_timeout_s", "odom_timeout_s")
        for name in (*positive, "goal_tolerance_m"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ConfigError(f"{name} must be a positive number, got {value}")
        if not 0 < self.min_radius_m <= self.obstacle_radius_m <= self.max_radius_m:
            raise ConfigError("need 0 < min_radius_m <= obstacle_radius_m <= max_radius_m")
        if not 0 <= self.max_invalid_beam_fraction <= 1:
            raise ConfigError("max_invalid_beam_fraction must lie in [0, 1]")
        if self.min_valid_returns < 0:
            raise ConfigError("min_valid_returns must be >= 0")


@dataclass(frozen=True)
class ScanInput:
    """The fields of a ``sensor_msgs/LaserScan`` the node uses (``ranges_m`` as float64)."""

    ranges_m: FloatArray
    angle_min_rad: float
    angle_max_rad: float
    angle_increment_rad: float
    range_min_m: float
    range_max_m: float
    stamp_ns: int = 0


class MalformedScan(ValueError):
    """A scan that cannot be used: the robot gets a zero command and a warning names the reason."""


@dataclass(frozen=True)
class ConformedScan:
    scan: Scan
    warning: str | None  # cleaned readings worth a warning, the scan still usable


def _layout_error(msg: ScanInput) -> str | None:
    r = msg.ranges_m
    n = r.shape[0] if r.ndim == 1 else 0
    inc, amin, amax = msg.angle_increment_rad, msg.angle_min_rad, msg.angle_max_rad
    if n == 0:
        return "empty scan (no ranges)"
    if not (math.isfinite(amin) and math.isfinite(amax) and math.isfinite(inc)) or inc == 0:
        return f"bad angles: angle_min={amin}, angle_max={amax}, angle_increment={inc}"
    expected = round((amax - amin) / inc) + 1
    if abs(n - expected) > 1:
        return f"wrong length: {n} ranges for angles that give {expected} beams"
    if n * abs(inc) > 2 * math.pi + 1.5 * abs(inc):
        return f"wrong length: {n} beams of {inc} rad cover more than a full turn"
    rmin, rmax = msg.range_min_m, msg.range_max_m
    if not (math.isfinite(rmin) and math.isfinite(rmax) and 0 <= rmin < rmax):
        return f"bad range limits: range_min={rmin}, range_max={rmax}"
    return None


def conform_scan(
    msg: ScanInput, lidar: LidarConfig, max_invalid_fraction: float = 0.2, min_valid_returns: int = 1
) -> ConformedScan:
    """Resample and clip any scan to ``lidar``'s layout (beam ``i`` at ``2 pi i / n``) and limits.

    Raises :class:`MalformedScan` for a scan that cannot be used (see the module docstring). A scan that
    already has the policy's layout keeps its readings bit for bit (the lock-step demo relies on it).
    """
    error = _layout_error(msg)
    if error is not None:
        raise MalformedScan(error)
    ranges = np.array(msg.ranges_m, dtype=np.float64)
    invalid = np.isnan(ranges) | (ranges < 0)
    n_invalid = int(np.count_nonzero(invalid))
    if n_invalid > max_invalid_fraction * ranges.shape[0]:
        raise MalformedScan(f"{n_invalid} of {ranges.shape[0]} beams are NaN or negative")
    with np.errstate(invalid="ignore"):
        no_return = invalid | (ranges < msg.range_min_m) | (ranges > msg.range_max_m)
    # a blind sensor is judged on its own range: walls at 2 m are returns, if beyond the policy's l_max
    n_valid = ranges.shape[0] - int(np.count_nonzero(no_return))
    no_return |= ranges > lidar.range_max_m
    ranges[no_return] = np.inf
    if n_valid < min_valid_returns:
        raise MalformedScan(f"no valid return in {ranges.shape[0]} beams (is the sensor blind?)")
    amin, inc = msg.angle_min_rad, msg.angle_increment_rad
    if inc < 0:  # a clockwise scanner: the same beams, listed counter-clockwise
        ranges, amin, inc = ranges[::-1].copy(), amin + (ranges.shape[0] - 1) * inc, -inc
    n = lidar.n_beams
    same_layout = (
        ranges.shape[0] == n
        and abs(wrap_angle(amin)) < ANGLE_TOLERANCE_RAD
        and abs(inc - 2 * math.pi / n) < ANGLE_TOLERANCE_RAD
    )
    if not same_layout:
        ranges = resample_ranges(ranges, amin, inc, n)
    scan = Scan(
        ranges_m=ranges,
        angle_min_rad=0.0,
        angle_increment_rad=2 * math.pi / n,
        range_min_m=lidar.range_min_m,
        range_max_m=lidar.range_max_m,
        stamp_s=msg.stamp_ns * 1e-9,
    )
    warning = f"{n_invalid} of {msg.ranges_m.shape[0]} beams NaN or negative: read as no return"
    return ConformedScan(scan, warning if n_invalid else None)


def yaw_from_quaternion(qx: float, qy: float, qz: float, qw: float) -> float:
    """Heading (rad, wrapped) of a planar orientation; a pure yaw quaternion takes the exact path."""
    if qx == 0.0 and qy == 0.0:
        yaw = 2.0 * math.atan2(qz, qw)
    else:
        yaw = math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
    # wrapping an angle already in (-pi, pi] could change its last bit: only wrap what needs it
    return yaw if -math.pi < yaw <= math.pi else wrap_angle(yaw)


def quaternion_from_yaw(theta_rad: float) -> tuple[float, float, float, float]:
    """``(x, y, z, w)`` of a rotation by ``theta_rad`` about +z."""
    return 0.0, 0.0, math.sin(0.5 * theta_rad), math.cos(0.5 * theta_rad)


def ego_from_odometry(
    x_m: float, y_m: float, yaw_rad: float, v_mps: float, w_radps: float, robot: RobotConfig
) -> EgoState:
    """Odometry (pose in the odom frame, twist in the robot frame) as the ego state; non-finite values are
    a ``ValueError``."""
    values = (x_m, y_m, yaw_rad, v_mps, w_radps)
    if not all(math.isfinite(v) for v in values):
        raise ValueError(f"odometry not finite: {values}")
    return EgoState(Pose2D(x_m, y_m, yaw_rad), v_mps, w_radps, robot.radius_m)


class Watchdog:
    """Says when scans or odometry are stale: older than their timeouts (receipt times, node clock)."""

    def __init__(self, scan_timeout_s: float, odom_timeout_s: float) -> None:
        self.scan_timeout_s = scan_timeout_s
        self.odom_timeout_s = odom_timeout_s
        self.last_scan_s: float | None = None
        self.last_odom_s: float | None = None

    def scan_received(self, now_s: float) -> None:
        self.last_scan_s = now_s

    def odom_received(self, now_s: float) -> None:
        self.last_odom_s = now_s

    def stale_reason(self, now_s: float) -> str | None:
        """None while both are fresh, else why the robot must stop."""
        for what, last, timeout in (
            ("scan", self.last_scan_s, self.scan_timeout_s),
            ("odometry", self.last_odom_s, self.odom_timeout_s),
        ):
            if last is None:
                return f"no {what} yet"
            if now_s - last > timeout:
                return f"{what} stale: none for {now_s - last:.2f} s (timeout {timeout:g} s)"
        return None


@dataclass(frozen=True)
class Command:
    """A velocity command and why: ``drive``, ``stale``, ``malformed``, ``idle``, ``arrived``, ``error``."""

    v_mps: float
    w_radps: float
    status: str
    message: str | None = None

    @staticmethod
    def stop(status: str, message: str | None = None) -> Command:
        return Command(0.0, 0.0, status, message)


class NavigationCore:
    """Policy, perception, watchdog and goal: the node's whole decision, fed by its callbacks."""

    def __init__(self, settings: NodeSettings, policy: Policy | None = None) -> None:
        self.settings = settings
        self.policy = policy if policy is not None else load_policy(settings.policy)
        spec = self.policy.observation
        if spec.perception != "lidar":
            raise ConfigError(
                f"policy {self.policy.name} uses '{spec.perception}' perception: a robot has lidar"
            )
        self.robot = RobotConfig()
        self.lidar = LidarConfig()
        self.builder = ObservationBuilder(ObservationConfig(spec.k, spec.cp, spec.scan_sectors), self.lidar)
        check_observation_size(self.policy, self.builder.size)
        radii = PerceptionConfig(
            obstacle_radius_m=settings.obstacle_radius_m,
            min_radius_m=settings.min_radius_m,
            max_radius_m=settings.max_radius_m,
        )
        self.perception = LidarPerception(radii, dt_s=settings.scan_period_s)
        self.watchdog = Watchdog(settings.scan_timeout_s, settings.odom_timeout_s)
        self.goal_world: FloatArray | None = None
        self.arrived = False
        self.scan: Scan | None = None
        self.scan_error: str | None = None
        self.new_scan = False
        self.ego: EgoState | None = None
        self.tracks = TrackSet.empty()

    @property
    def period_s(self) -> float:
        """The control period (s): the policy's step."""
        return self.robot.dt_s

    def warm_up(self) -> None:
        """Compute one command on a synthetic scan with throw-away perception, before any real data.

        The first scan otherwise compiles the numba kernels (seconds on a loaded machine), during which a
        single-threaded node can neither answer nor run its watchdog. Nothing of this core's state changes.
        """
        n = self.lidar.n_beams
        ranges = np.full(n, np.inf)
        ranges[: n // 8] = 0.5 * self.lidar.range_max_m  # something to segment, track and rank
        scan = Scan(ranges, 0.0, 2 * math.pi / n, self.lidar.range_min_m, self.lidar.range_max_m)
        ego = EgoState(Pose2D(0.0, 0.0, 0.0), 0.0, 0.0, self.robot.radius_m)
        perception = LidarPerception(self.perception.config, dt_s=self.settings.scan_period_s)
        goal = np.array([1.0, 0.0])
        for _ in range(2):  # the second call runs the tracker's update path too
            obs, tracks, _ = observe(perception, self.builder, scan, ego, goal)
        command_from_action(self._act(obs, scan, tracks, ego), self.robot)

    def reset(self) -> None:
        """Forget the tracks and, for a policy with ``route``, what its scans have shown (a new episode, or
        a jump back in time)."""
        self.perception.reset()
        self.tracks = TrackSet.empty()
        if isinstance(self.policy, ShieldedPolicy) and self.policy.route is not None:
            self.policy.route.reset()

    def set_goal(self, x_m: float, y_m: float, frame_id: str) -> str | None:
        """Take a goal (odom frame; an empty frame id means the odom frame); returns a warning if refused."""
        if frame_id not in ("", self.settings.odom_frame):
            return f"goal ignored: frame '{frame_id}' is not the odom frame '{self.settings.odom_frame}'"
        if not (math.isfinite(x_m) and math.isfinite(y_m)):
            return f"goal ignored: not finite ({x_m}, {y_m})"
        self.goal_world = np.array([x_m, y_m], dtype=np.float64)
        self.arrived = False
        return None

    def on_scan(self, msg: ScanInput, now_s: float) -> str | None:
        """Take a scan; returns a warning to log (the scan may still be usable)."""
        self.watchdog.scan_received(now_s)
        s = self.settings
        try:
            conformed = conform_scan(msg, self.lidar, s.max_invalid_beam_fraction, s.min_valid_returns)
        except MalformedScan as exc:
            self.scan, self.scan_error = None, f"malformed scan: {exc}"
            return self.scan_error
        self.scan, self.scan_error, self.new_scan = conformed.scan, None, True
        return conformed.warning

    def on_odometry(
        self, x_m: float, y_m: float, yaw_rad: float, v_mps: float, w_radps: float, now_s: float
    ) -> str | None:
        try:
            self.ego = ego_from_odometry(x_m, y_m, yaw_rad, v_mps, w_radps, self.robot)
        except ValueError as exc:
            return str(exc)  # not fed to the watchdog: bad odometry goes stale
        self.watchdog.odom_received(now_s)
        return None

    def command(self, now_s: float, check_watchdog: bool = True) -> Command:
        """The command for this control tick (zero unless scans, odometry and a goal are all good)."""
        stale = self.watchdog.stale_reason(now_s) if check_watchdog else None
        if stale is not None:
            return Command.stop("stale", stale)
        if self.scan is None or self.ego is None:
            return Command.stop("malformed", self.scan_error or "no usable scan or odometry")
        if self.new_scan:  # tracks advance once per scan, at the scan period
            self.new_scan = False
            if self.goal_world is None or self.arrived:
                self.tracks = self.perception.update(self.scan, self.ego)
                return self._idle()
            obs, self.tracks, _ = observe(self.perception, self.builder, self.scan, self.ego, self.goal_world)
        elif self.goal_world is None or self.arrived:
            return self._idle()
        else:
            obs, _ = self.builder.build(self.scan, self.ego, self.goal_world, self.tracks)
        p = self.ego.pose
        distance_m = math.hypot(self.goal_world[0] - p.x, self.goal_world[1] - p.y)
        if distance_m <= self.settings.goal_tolerance_m:
            self.arrived = True
            return Command.stop("arrived", f"arrived: {distance_m:.3f} m from the goal")
        try:
            v_mps, w_radps = command_from_action(self._act(obs, self.scan, self.tracks, self.ego), self.robot)
        except ValueError as exc:
            return Command.stop("error", f"policy output unusable: {exc}")
        return Command(v_mps, w_radps, "drive")

    def _act(
        self, obs: NDArray[np.float32], scan: Scan, tracks: TrackSet, ego: EgoState
    ) -> NDArray[np.float32]:
        """The policy's action; a ``shield:`` policy filters it on this scan and these tracks."""
        if isinstance(self.policy, ShieldedPolicy):  # with route, the goal it may show a way round to
            return self.policy.act_on(obs, scan, tracks, ego, self.goal_world)
        return self.policy.act(obs)

    def _idle(self) -> Command:
        return Command.stop("arrived" if self.arrived else "idle")
