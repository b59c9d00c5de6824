"""Every constant of the scan perception pipeline (SPEC 4), as one frozen, validated record."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields


@dataclass(frozen=True)
class PerceptionConfig:
    """Constants of segmentation, classification and tracking. Lengths in m, angles in rad, time in s.

    The defaults suit the paper's LDS-01 set-up (360 beams, 0.105-0.6 m) with range noise up to 0.01 m and
    a few percent of dropped beams; ``range_noise_std_m`` is the noise level the thresholds allow for, not
    noise that is added.
    """

    obstacle_radius_m: float = 0.0505
    """Nominal obstacle radius: used by the known-radius circle fit and reported as every track's radius."""

    range_noise_std_m: float = 0.01
    """Range noise (1 sigma) the thresholds allow for (the ``3 sigma`` of the break-point distance)."""

    breakpoint_lambda_rad: float = math.radians(10.0)
    """Borges-Aldon break-point angle: the shallowest beam-to-surface incidence still kept in one segment.
    Neighbouring points split when apart more than ``r sin(dphi) / sin(lambda - dphi) + 3 sigma``."""

    max_gap_beams: int = 2
    """Invalid or missing beams (dropout, ``nan``, ``0``) bridged inside one segment."""

    min_points: int = 3
    """Fewest points a segment needs to become a detection."""

    concave_window_m: float = 0.07
    """A segment longer than an obstacle is cut at its concave corners (bending away from the sensor:
    where an obstacle meets the wall behind it, between touching obstacles, room corners). A point's
    concavity is measured against the chord between the points this far before and after it."""

    concave_depth_m: float = 0.03
    """Least depth behind that chord for a cut (about 3 sigma of the range noise above zero)."""

    max_chord_margin_m: float = 0.03
    """An obstacle shows at most a chord of ``2 * obstacle_radius_m + max_chord_margin_m``."""

    wall_max_rms_m: float = 0.015
    """Orthogonal RMS residual of a total-least-squares line under which a long part is a wall."""

    circle_max_rms_m: float = 0.02
    """RMS residual of the known-radius circle fit above which a short part is not an obstacle."""

    curvature_ratio: float = 1.0
    """A short part is an obstacle only when ``circle_rms <= curvature_ratio * line_rms`` (a straight
    fragment of a wall fits a line better than a disc)."""

    wall_clearance_fraction: float = 0.5
    """A detection whose centre lies nearer than this fraction of the radius in front of a wall seen in the
    same scan (or behind it) is that wall's fragment, not an obstacle."""

    wall_end_margin_m: float = 0.1
    """How far beyond a wall's visible ends the previous test still applies."""

    gate_distance_m: float = 0.15
    """Largest distance between a track's predicted centre and a detection that may be associated."""

    confirm_hits: int = 2
    """Hits (associated detections, counting the birth) that confirm a tentative track."""

    max_misses: int = 3
    """Consecutive missed steps after which a confirmed track is deleted (a tentative one dies at its
    first miss)."""

    measurement_std_m: float = 0.003
    """Floor of the Kalman measurement noise of a detected centre (1 sigma, per axis)."""

    fit_noise_gain: float = 5.0
    """The measurement noise of a detection is ``sqrt(measurement_std_m**2 + (fit_noise_gain * fit_rms)**2
    / n_points)``: noisy scans (large circle-fit residual) are smoothed more, clean ones followed closely."""

    acceleration_std_mps2: float = 0.35
    """Kalman process noise: white acceleration (1 sigma, per axis) of the constant-velocity model."""

    initial_velocity_std_mps: float = 0.2
    """Velocity uncertainty (1 sigma, per axis) of a newborn track, whose velocity starts at zero."""

    max_speed_mps: float = 1.0
    """Velocity estimates are clipped to this speed (obstacles are slower; it bounds a bad association)."""

    report_coasting: bool = True
    """Report confirmed tracks that missed this step (with their predicted state) until they are deleted."""

    def __post_init__(self) -> None:
        positive = (
            "obstacle_radius_m",
            "breakpoint_lambda_rad",
            "concave_window_m",
            "concave_depth_m",
            "wall_max_rms_m",
            "circle_max_rms_m",
            "curvature_ratio",
            "gate_distance_m",
            "measurement_std_m",
            "max_speed_mps",
            "initial_velocity_std_mps",
        )
        non_negative = (
            "range_noise_std_m",
            "max_chord_margin_m",
            "wall_clearance_fraction",
            "wall_end_margin_m",
            "acceleration_std_mps2",
            "fit_noise_gain",
        )
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(f.default, bool):
                if not isinstance(value, bool):
                    raise ValueError(f"PerceptionConfig.{f.name} must be true or false, got {value!r}")
                continue
            if isinstance(f.default, float) and (
                isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value)
            ):
                raise ValueError(f"PerceptionConfig.{f.name} must be a finite number, got {value!r}")
            if isinstance(f.default, int) and (isinstance(value, bool) or not isinstance(value, int)):
                raise ValueError(f"PerceptionConfig.{f.name} must be an integer, got {value!r}")
            if f.name in positive and not value > 0:
                raise ValueError(f"PerceptionConfig.{f.name} must be > 0, got {value!r}")
            if f.name in non_negative and not value >= 0:
                raise ValueError(f"PerceptionConfig.{f.name} must be >= 0, got {value!r}")
        if self.breakpoint_lambda_rad >= math.pi / 2:
            raise ValueError(
                f"PerceptionConfig.breakpoint_lambda_rad must be < pi/2, got {self.breakpoint_lambda_rad}"
            )
        ints = {
            "max_gap_beams": (0, 32),
            "min_points": (2, 1000),
            "confirm_hits": (1, 100),
            "max_misses": (1, 1000),
        }
        for name, (lo, hi) in ints.items():
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
                raise ValueError(f"PerceptionConfig.{name} must be an integer in [{lo}, {hi}], got {value!r}")

    @property
    def max_obstacle_chord_m(self) -> float:
        """Longest chord (m) a single obstacle of the nominal radius can show, with the margin."""
        return 2.0 * self.obstacle_radius_m + self.max_chord_margin_m
