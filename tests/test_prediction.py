"""The prediction benchmark (risknav.evaluation.prediction): its predictors and what it measures."""

from __future__ import annotations

import math

import numpy as np
import pytest

from risknav.config import ConfigError
from risknav.evaluation import prediction as P
from risknav.types import TrackSet

DT = 0.15


def _tracks(pos: list[tuple[float, float]], vel: list[tuple[float, float]], r: float = 0.1) -> TrackSet:
    n = len(pos)
    return TrackSet(
        ids=np.arange(n, dtype=np.int64),
        positions_world=np.array(pos, dtype=np.float64),
        velocities_world=np.array(vel, dtype=np.float64),
        radii_m=np.full(n, r),
    )


def test_time_to_contact_closing_opening_and_touching() -> None:
    d = np.array([[1.0, 0.0], [1.0, 0.0], [0.1, 0.0], [0.1, 0.0], [1.0, 0.0]])
    w = np.array([[0.5, 0.0], [-0.5, 0.0], [0.5, 0.0], [-0.5, 0.0], [0.0, 0.5]])
    t = P.time_to_contact(d, w, np.full(5, 0.2))
    assert t[0] == pytest.approx(1.6)  # 0.8 m to close at 0.5 m/s
    assert math.isinf(t[1]) and t[2] == 0.0 and math.isinf(t[3]) and math.isinf(t[4])


def test_cv_and_mean_follow_the_present_and_the_past_velocity() -> None:
    tracks = _tracks([(0.0, 0.0)], [(0.2, 0.0)])
    history = P.TrackHistory()
    slow = _tracks([(0.0, 0.0)], [(0.0, 0.1)])
    for _ in range(P.HISTORY_STEPS):
        history.update(slow)
    history.update(tracks)
    cv = P.predict_cv(tracks, history, np.zeros((0, 2)), DT, 10)
    assert cv.shape == (11, 1, 2) and cv[10, 0] == pytest.approx([0.3, 0.0])
    mean = P.predict_mean(tracks, history, np.zeros((0, 2)), DT, 10)
    n = P.HISTORY_STEPS + 1
    assert mean[10, 0] == pytest.approx([1.5 * 0.2 / n, 1.5 * 0.1 * (n - 1) / n])


def test_history_forgets_a_track_not_seen() -> None:
    history = P.TrackHistory()
    history.update(_tracks([(0.0, 0.0), (1.0, 0.0)], [(0.1, 0.0), (0.1, 0.0)]))
    history.update(_tracks([(0.0, 0.0)], [(0.1, 0.0)]))
    assert set(history.velocities) == {0}
    assert history.past(0, 1) is not None and history.past(0, 2) is None and history.mean(1) is None


def test_turn_follows_a_circle_and_is_cv_without_a_past() -> None:
    rate, speed = 0.5, 0.2
    history = P.TrackHistory()
    for k in range(P.TURN_LAG_STEPS + 1):
        a = rate * DT * k
        history.update(_tracks([(0.0, 0.0)], [(speed * math.cos(a), speed * math.sin(a))]))
    a0 = rate * DT * P.TURN_LAG_STEPS
    now = _tracks([(0.0, 0.0)], [(speed * math.cos(a0), speed * math.sin(a0))])
    out = P.predict_turn(now, history, np.zeros((0, 2)), DT, 14)
    t = 14 * DT  # the exact arc from heading a0 at the given rate
    radius = speed / rate
    exact = (
        radius * (math.sin(a0 + rate * t) - math.sin(a0)),
        -radius * (math.cos(a0 + rate * t) - math.cos(a0)),
    )
    assert out[14, 0] == pytest.approx(exact, abs=2e-3)
    fresh = P.predict_turn(now, P.TrackHistory(), np.zeros((0, 2)), DT, 14)
    assert fresh == pytest.approx(P.predict_cv(now, P.TrackHistory(), np.zeros((0, 2)), DT, 14))


def test_avoid_keeps_two_walkers_apart_and_leaves_a_lone_one_straight() -> None:
    pair = _tracks([(-0.5, 0.0), (0.5, 0.01)], [(0.2, 0.0), (-0.2, 0.0)])
    none = np.zeros((0, 2))
    cv = P.predict_cv(pair, P.TrackHistory(), none, DT, 14)
    avoid = P.predict_avoid(pair, P.TrackHistory(), none, DT, 14)
    gap_cv = np.hypot(*(cv[:, 0] - cv[:, 1]).T).min()
    gap_avoid = np.hypot(*(avoid[:, 0] - avoid[:, 1]).T).min()
    assert gap_cv < 0.2 <= gap_avoid  # straight on they touch (radii 0.1 + 0.1), avoiding they do not
    lone = _tracks([(0.0, 0.0)], [(0.2, 0.1)])
    assert P.predict_avoid(lone, P.TrackHistory(), none, DT, 14) == pytest.approx(
        P.predict_cv(lone, P.TrackHistory(), none, DT, 14)
    )
    wall = np.array([[0.6, y] for y in np.linspace(-1.0, 1.0, 41)])  # a wall across its way, 0.6 m ahead
    ahead = _tracks([(0.0, 0.0)], [(0.2, 0.0)])
    path = P.predict_avoid(ahead, P.TrackHistory(), wall, DT, 20)
    assert (
        path[:, 0, 0].max() < 0.6 - 0.1
        and P.predict_cv(ahead, P.TrackHistory(), wall, DT, 20)[-1, 0, 0] > 0.6
    )


def test_with_true_tracks_cv_is_the_reference_and_runs_repeat() -> None:
    first = P.prediction_errors("pretrained:k1", "generated-crowd-blind", rooms=2, perception="oracle")
    assert first["samples"] > 20
    cv, true = first["predictors"]["cv"], first["predictors"][P.REFERENCE]
    assert cv["mean_m"] == pytest.approx(true["mean_m"], abs=1e-9)
    assert cv["mean_m"][1] > cv["mean_m"][0] > 0.0  # the crowd does not walk straight: error grows
    again = P.prediction_errors("pretrained:k1", "generated-crowd-blind", rooms=2, perception="oracle")
    assert again == first


def test_scan_tracks_and_a_named_scenario() -> None:
    r = P.prediction_errors("pretrained:k1", "crossing-20", episodes=1, predictors=["cv"])
    assert set(r["predictors"]) == {"cv", P.REFERENCE} and r["samples"] > 0
    assert r["predictors"]["cv"]["mean_m"][0] < 0.1  # the paper's crossing crowd walks straight


def test_bad_input_is_one_line() -> None:
    with pytest.raises(ConfigError, match="unknown predictor 'kalman'"):
        P.prediction_errors("pretrained:k1", "crossing-20", predictors=["kalman"])
    with pytest.raises(ConfigError, match="horizons"):
        P.prediction_errors("pretrained:k1", "crossing-20", horizons_s=[0.0])


def test_cli_prints_and_writes_json(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    out = tmp_path / "p.json"
    code = P.main(
        ["--policy", "pretrained:k1", "--scenario", "crossing-20", "--episodes", "1", "--json", str(out)]
    )
    assert code == 0 and out.exists()
    assert "crossing-20  cv" in capsys.readouterr().out
    assert P.main(["--policy", "pretrained:k1", "--scenario", "no-such-scenario"]) == 2
    assert capsys.readouterr().err.startswith("error: ")


def test_markdown_table_of_a_record(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    out = tmp_path / "p.json"
    assert (
        P.main(
            ["--policy", "pretrained:k1", "--scenario", "crossing-20", "--episodes", "1", "--json", str(out)]
        )
        == 0
    )
    capsys.readouterr()
    assert P.main(["--json", str(out), "--markdown"]) == 0
    table = capsys.readouterr().out.splitlines()
    assert table[2].startswith("| scenario (samples) | `cv` |") and table[4].startswith("| `crossing-20` (")
    out.write_text("[{}]")
    assert P.main(["--json", str(out), "--markdown"]) == 2
    assert "not a record" in capsys.readouterr().err
