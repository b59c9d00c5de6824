"""Frozen configuration records with strict loading: an unknown key or a bad value is an error."""

from __future__ import annotations

import dataclasses
import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any, TypeVar

# Seed ranges: training environments below VALIDATION_SEED, validation during training and checkpoint
# selection from VALIDATION_SEED, evaluation from EVALUATION_SEED, so no evaluation episode was trained on.
VALIDATION_SEED = 900_000
EVALUATION_SEED = 1_000_000


class ConfigError(ValueError):
    """A configuration or scenario value is missing, unknown or out of range (the message names it)."""


T = TypeVar("T")


def from_mapping(cls: type[T], data: Mapping[str, Any], where: str = "config") -> T:
    """Build dataclass ``cls`` from ``data``, rejecting unknown keys and converting numbers.

    Nested dataclass fields accept nested mappings. ``where`` names the source in error messages.
    """
    if not isinstance(data, Mapping):
        raise ConfigError(f"{where}: expected a table, got {type(data).__name__}")
    known = {f.name: f for f in fields(cls)}  # type: ignore[arg-type]
    unknown = sorted(set(data) - set(known))
    if unknown:
        raise ConfigError(f"{where}: unknown key '{unknown[0]}' (known: {', '.join(sorted(known))})")
    kwargs: dict[str, Any] = {}
    for name, value in data.items():
        f = known[name]
        default = f.default if f.default is not dataclasses.MISSING else None
        if dataclasses.is_dataclass(f.type) or (
            isinstance(default, object) and dataclasses.is_dataclass(default) and isinstance(value, Mapping)
        ):
            sub_cls = type(default) if default is not None else f.type
            kwargs[name] = from_mapping(sub_cls, value, f"{where}.{name}")  # type: ignore[arg-type]
        else:
            kwargs[name] = _coerce(value, default, f"{where}.{name}")
    try:
        return cls(**kwargs)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{where}: {exc}") from None


def _coerce(value: Any, default: Any, where: str) -> Any:
    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise ConfigError(f"{where}: expected true/false, got {value!r}")
        return value
    if isinstance(default, float):
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigError(f"{where}: expected a number, got {value!r}")
        if not math.isfinite(float(value)):
            raise ConfigError(f"{where}: must be finite, got {value!r}")
        return float(value)
    if isinstance(default, int):
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{where}: expected an integer, got {value!r}")
        return value
    if isinstance(default, str) and not isinstance(value, str):
        raise ConfigError(f"{where}: expected a string, got {value!r}")
    if isinstance(default, tuple):
        if not isinstance(value, list | tuple):
            raise ConfigError(f"{where}: expected a list, got {value!r}")
        return tuple(value)
    return value


def to_mapping(obj: Any) -> dict[str, Any]:
    """A plain-dict (JSON/TOML friendly) copy of a config dataclass."""
    out: dict[str, Any] = {}
    for f in fields(obj):
        value = getattr(obj, f.name)
        if dataclasses.is_dataclass(value):
            out[f.name] = to_mapping(value)
        elif isinstance(value, tuple):
            out[f.name] = list(value)
        else:
            out[f.name] = value
    return out


def read_toml(path: str | Path) -> dict[str, Any]:
    """A TOML file as a dict; an unreadable or malformed file is a one-line :class:`ConfigError`."""
    try:
        return tomllib.loads(Path(path).read_text(encoding="utf-8"))
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read ({exc.strerror})") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: not valid TOML ({exc})") from None


def check(condition: bool, message: str) -> None:
    """Raise :class:`ConfigError` with ``message`` unless ``condition`` holds."""
    if not condition:
        raise ConfigError(message)


@dataclass(frozen=True)
class RobotConfig:
    """TurtleBot3 Burger defaults (SPEC 1)."""

    max_v_mps: float = 0.22
    max_w_radps: float = 2.0
    dt_s: float = 0.15
    radius_m: float = 0.105
    width_m: float = 0.178
    substeps: int = 3

    def __post_init__(self) -> None:
        check(self.max_v_mps > 0 and self.max_w_radps > 0, "robot speeds must be positive")
        check(self.dt_s > 0 and self.radius_m > 0 and self.width_m > 0, "robot sizes and dt must be > 0")
        check(1 <= self.substeps <= 50, "robot.substeps must lie in [1, 50]")


@dataclass(frozen=True)
class LidarConfig:
    """LDS-01 as configured in the paper (SPEC 2)."""

    n_beams: int = 360
    range_min_m: float = 0.105
    range_max_m: float = 0.6
    noise_std_m: float = 0.0
    dropout: float = 0.0

    def __post_init__(self) -> None:
        check(self.n_beams >= 8, "lidar.n_beams must be >= 8")
        check(0 <= self.range_min_m < self.range_max_m, "need 0 <= lidar.range_min_m < lidar.range_max_m")
        check(0 <= self.noise_std_m <= 0.1, "lidar.noise_std_m must lie in [0, 0.1]")
        check(0 <= self.dropout < 1, "lidar.dropout must lie in [0, 1)")


@dataclass(frozen=True)
class RewardConfig:
    """The paper's reward (SPEC 7) and the ``ego-social`` baseline's extra penalties."""

    step: float = -2.0
    distance_progress: float = 1.0
    heading_progress: float = 1.0
    goal: float = 200.0
    collision: float = -200.0
    waypoint: float = 200.0
    waypoint_spacing_m: float = 0.6
    waypoint_radius_m: float = 0.2
    goal_radius_m: float = 0.2
    ego_violation: float = 0.0
    social_violation: float = 0.0

    def __post_init__(self) -> None:
        check(self.goal_radius_m > 0 and self.waypoint_radius_m > 0, "reward radii must be > 0")
        check(self.waypoint_spacing_m > self.waypoint_radius_m, "waypoint spacing must exceed its radius")


CP_MODES = ("full", "ttc", "none")
K_CHOICES = (0, 1, 2, 4, 8, 12, 16)


@dataclass(frozen=True)
class ObservationConfig:
    """Observation layout (SPEC 6)."""

    k: int = 1
    cp: str = "full"
    scan_sectors: int = 360
    goal_distance_scale_m: float = 5.0
    obstacle_velocity_scale_mps: float = 0.5
    alpha: float = 0.5

    def __post_init__(self) -> None:
        check(self.k in K_CHOICES, f"k must be one of {K_CHOICES}, got {self.k}")
        check(self.cp in CP_MODES, f"cp must be one of {CP_MODES}, got {self.cp!r}")
        check(self.scan_sectors >= 1, "scan_sectors must be >= 1")
        check(self.goal_distance_scale_m > 0 and self.obstacle_velocity_scale_mps > 0, "scales must be > 0")
        check(0.0 <= self.alpha <= 1.0, "alpha must lie in [0, 1]")

    @property
    def effective_alpha(self) -> float:
        return 1.0 if self.cp == "ttc" else self.alpha
