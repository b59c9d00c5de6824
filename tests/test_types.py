"""The shared records keep dataclass behaviour with their fast constructors (types.fast_frozen_init)."""

import dataclasses
import pickle

import numpy as np
import pytest

from risknav.env.observation import TopK
from risknav.types import EgoState, Pose2D, Scan, TrackSet


def test_records_construct_like_dataclasses() -> None:
    p = Pose2D(1.0, y=2.0, theta=0.5)
    assert (p.x, p.y, p.theta) == (1.0, 2.0, 0.5)
    assert p == Pose2D(1.0, 2.0, 0.5) and hash(p) == hash(Pose2D(1.0, 2.0, 0.5))
    assert repr(p) == "Pose2D(x=1.0, y=2.0, theta=0.5)"
    ego = EgoState(p, 0.1, 0.2)
    assert ego.radius_m == 0.105  # the default is kept
    scan = Scan(np.zeros(4))
    assert scan.angle_min_rad == 0.0 and scan.range_max_m == 0.6
    assert dataclasses.replace(p, x=3.0) == Pose2D(3.0, 2.0, 0.5)
    assert pickle.loads(pickle.dumps(ego)) == ego
    topk = TopK(np.zeros(0, np.intp), np.zeros(0), np.zeros(0))
    assert topk.indices.shape == (0,)


def test_records_stay_frozen_and_check_arguments() -> None:
    p = Pose2D(1.0, 2.0, 0.5)
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.x = 2.0  # type: ignore[misc]
    with pytest.raises(TypeError):
        Pose2D(1.0)  # type: ignore[call-arg]
    with pytest.raises(TypeError):
        Pose2D(1.0, 2.0, 0.5, z=1.0)  # type: ignore[call-arg]


def test_empty_track_set_is_shared_and_empty() -> None:
    a, b = TrackSet.empty(), TrackSet.empty()
    assert a is b and len(a) == 0
    assert a.positions_world.shape == (0, 2) and a.radii_m.dtype == np.float64
