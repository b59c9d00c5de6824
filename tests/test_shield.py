"""The scan-only safety filter (``shield:SPEC``, risknav.agents.shield)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from risknav.agents.policy import load_policy
from risknav.agents.shield import ScanShield, ShieldConfig, ShieldedPolicy, first_contact
from risknav.config import ConfigError
from risknav.evaluation.rollout import evaluate, make_env, run_episode
from risknav.types import EgoState, Pose2D, Scan, TrackSet

FULL_AHEAD = np.array([1.0, 0.0], dtype=np.float32)


def _ego(theta: float = 0.0) -> EgoState:
    return EgoState(Pose2D(0.0, 0.0, theta), 0.22, 0.0, 0.105)


def _tracks(*rows: tuple[float, float, float, float, float]) -> TrackSet:
    a = np.array(rows, dtype=np.float64).reshape(-1, 5)
    return TrackSet(np.arange(len(a), dtype=np.int64), a[:, 0:2].copy(), a[:, 2:4].copy(), a[:, 4].copy())


def _empty_scan() -> Scan:
    return Scan(np.full(360, np.inf))


def test_nothing_in_range_passes_the_action_unchanged() -> None:
    shield = ScanShield()
    action = np.array([0.3, -0.4], dtype=np.float32)
    out = shield.filter(action, _empty_scan(), TrackSet.empty(), _ego())
    assert np.array_equal(out, action) and shield.interventions == 0


def test_a_pedestrian_walking_into_the_robot_vetoes_full_ahead() -> None:
    # 0.5 m ahead, walking straight at the robot at 0.3 m/s: full ahead meets it within the horizon
    tracks = _tracks((0.5, 0.0, -0.3, 0.0, 0.15))
    shield = ScanShield()
    out = shield.filter(FULL_AHEAD, _empty_scan(), tracks, _ego())
    assert shield.interventions == 1 and not np.allclose(out, FULL_AHEAD)
    # what it sends instead avoids the contact that full ahead would make (or delays it)
    robot = shield.robot
    from risknav.agents.shield import _arcs

    paths = _arcs((0.0, 0.0, 0.0), np.vstack([FULL_AHEAD, out]).astype(np.float64), robot, shield.steps)
    first, _ = first_contact(paths, 0.105 + shield.cfg.margin_m, tracks, np.zeros((0, 2)), robot.dt_s)
    assert first[1] > first[0]


def test_a_pedestrian_walking_away_is_no_reason_to_intervene() -> None:
    tracks = _tracks((0.5, 0.0, 0.3, 0.0, 0.15))
    shield = ScanShield()
    assert np.array_equal(shield.filter(FULL_AHEAD, _empty_scan(), tracks, _ego()), FULL_AHEAD)


def test_a_wall_in_the_scan_is_static_and_stops_the_robot_driving_into_it() -> None:
    # a wall 0.2 m ahead across the front beams; no track at all (the tracker may not model walls)
    angles = np.deg2rad(np.arange(360.0))
    ranges = np.full(360, np.inf)
    front = np.abs(np.cos(angles)) > 0.5
    front &= np.cos(angles) > 0
    ranges[front] = 0.2 / np.cos(angles[front])
    ranges[ranges > 0.6] = np.inf
    shield = ScanShield()
    out = shield.filter(FULL_AHEAD, Scan(ranges), TrackSet.empty(), _ego())
    assert shield.interventions == 1
    assert out[0] < FULL_AHEAD[0]  # slower than the policy asked


def test_returns_of_a_moving_track_are_not_held_still() -> None:
    # the returns at a walker's surface, which walks away: not a static wall in front of the robot
    ranges = np.full(360, np.inf)
    ranges[[358, 359, 0, 1, 2]] = 0.35
    tracks = _tracks((0.5, 0.0, 0.3, 0.0, 0.15))
    shield = ScanShield()
    assert np.array_equal(shield.filter(FULL_AHEAD, Scan(ranges), tracks, _ego()), FULL_AHEAD)


def test_a_bad_action_is_passed_on_for_the_env_to_name() -> None:
    bad = np.array([np.nan, 0.0], dtype=np.float32)
    out = ScanShield().filter(bad, _empty_scan(), _tracks((0.3, 0.0, -0.3, 0.0, 0.1)), _ego())
    assert math.isnan(float(out[0]))


def test_config_is_checked() -> None:
    with pytest.raises(ConfigError):
        ShieldConfig(horizon_s=0.0)


def test_spec_loads_the_inner_policy_and_keeps_its_observation() -> None:
    pol = load_policy("shield:pretrained:k1")
    inner = load_policy("pretrained:k1")
    assert isinstance(pol, ShieldedPolicy) and pol.name == "shield:pretrained:k1"
    assert pol.observation == inner.observation and pol.observation_size == inner.observation_size
    for bad in ("shield:", "shield:shield:pretrained:k1"):
        with pytest.raises(ConfigError, match="shield"):
            load_policy(bad)
    with pytest.raises(ConfigError, match="unknown pretrained"):
        load_policy("shield:pretrained:nope")


def test_unbound_shield_says_so() -> None:
    pol = load_policy("shield:baseline:go-to-goal")
    with pytest.raises(RuntimeError, match="bind"):
        pol.act(np.zeros(10, dtype=np.float32))


def test_shielded_episodes_are_deterministic_and_workers_agree() -> None:
    one = evaluate("shield:pretrained:k1", "towards-20", 2, 123, progress=False)
    two = evaluate("shield:pretrained:k1", "towards-20", 2, 123, workers=2, progress=False)
    assert one["per_episode"] == two["per_episode"]
    assert one["shield"] == ShieldConfig().record() and one["policy"] == "shield:pretrained:k1"
    assert "shield" not in evaluate("pretrained:k1", "towards-20", 1, 123, progress=False)


def test_the_shield_saves_go_to_goal_from_a_head_on_walker() -> None:
    # go-to-goal drives straight at whatever is in the way; the filter alone must keep it off the walkers
    plain = evaluate("baseline:go-to-goal", "towards-20", 6, 7, progress=False)
    shielded = evaluate("shield:baseline:go-to-goal", "towards-20", 6, 7, progress=False)
    assert shielded["collision_rate"] < plain["collision_rate"]


def test_the_filter_intervenes_only_near_something() -> None:
    pol = load_policy("shield:pretrained:k1")
    assert isinstance(pol, ShieldedPolicy)
    env = make_env(pol, "crossing-20")
    run_episode(env, pol, 5)
    s = pol.shield
    assert s.calls > 0 and 0 <= s.interventions < s.calls


def test_the_escape_test_keeps_a_way_out_from_a_faster_walker_behind() -> None:
    """A walker 0.55 m behind, faster than the robot, on its line: the plain filter slows the robot
    (the slow action fails its test), the escape test (escape_s) sends the first command of a way out
    (turn towards a heading, then straight) that stays clear for the whole escape horizon."""
    from risknav.agents.shield import _ways_out

    tracks = _tracks((-0.55, 0.0, 0.3, 0.0, 0.15))
    ego = EgoState(Pose2D(0.0, 0.0, 0.0), 0.11, 0.0, 0.105)
    slow = np.array([-0.5, 0.0], dtype=np.float32)
    plain, escaping = ScanShield(), ScanShield(config=ShieldConfig(escape_s=2.4))
    a = plain.filter(slow, _empty_scan(), tracks, ego)
    b = escaping.filter(slow, _empty_scan(), tracks, ego)
    assert plain.interventions == escaping.interventions == 1 and not np.allclose(a, b)
    ways, commands = _ways_out((0.0, 0.0, 0.0), escaping.speeds, escaping.robot, escaping.escape_steps)
    first, _ = first_contact(ways, 0.105 + 0.03, tracks, np.zeros((0, 2)), escaping.robot.dt_s)
    same = np.flatnonzero(np.hypot(*(commands - b).T) < 1e-6)  # ways that start with that command
    assert same.size and (first[same] >= escaping.escape_steps).any()
    chosen = int(same[first[same] >= escaping.escape_steps][0])
    # a way out is the same manoeuvre one period later: its path from there is the rest of this one
    pose = (*ways[chosen, 0], float(commands[chosen, 1]) * escaping.robot.max_w_radps * escaping.robot.dt_s)
    later, _ = _ways_out(pose, escaping.speeds, escaping.robot, escaping.escape_steps - 1)
    np.testing.assert_allclose(later[chosen], ways[chosen, 1:], atol=1e-9)
    # nothing near: the escape test is as inert as the filter
    out = escaping.filter(slow, _empty_scan(), TrackSet.empty(), ego)
    assert np.array_equal(out, slow) and escaping.interventions == 1


def test_the_record_of_a_filter_without_the_escape_test_is_what_it_always_was() -> None:
    assert "escape_s" not in ShieldConfig().record()
    with_escape = ShieldConfig(escape_s=2.4)
    assert with_escape.record()["escape_s"] == 2.4
    assert ShieldConfig.from_record(with_escape.record()) == with_escape
    assert ShieldConfig.from_record(ShieldConfig().record()) == ShieldConfig()
    with pytest.raises(ConfigError, match="escape_s"):
        ShieldConfig(escape_s=-1.0)


def test_a_spec_sets_the_filters_constants_and_workers_rebuild_it() -> None:
    spec = "shield?escape_s=2.4:pretrained:k1"
    pol = load_policy(spec)
    assert isinstance(pol, ShieldedPolicy) and pol.config == ShieldConfig(escape_s=2.4) and pol.name == spec
    assert ShieldedPolicy(load_policy("pretrained:k1"), ShieldConfig(escape_s=2.4)).name == spec
    one = evaluate(spec, "overtaken-unaware", 2, 123, progress=False)
    two = evaluate(spec, "overtaken-unaware", 2, 123, workers=2, progress=False)
    assert one["per_episode"] == two["per_episode"] and one["shield"]["escape_s"] == 2.4
    for bad, message in (
        ("shield?escape=2:pretrained:k1", "unknown shield option 'escape'"),
        ("shield?escape_s=soon:pretrained:k1", "needs a number"),
        ("shield?escape_s=-1:pretrained:k1", "escape_s"),
        ("shield?escape_s=2.4:shield:pretrained:k1", "one policy spec"),
    ):
        with pytest.raises(ConfigError, match=message):
            load_policy(bad)


def test_a_spread_keeps_more_room_the_further_ahead_it_looks() -> None:
    # a walker abreast of the robot, going its way at its speed: at constant velocity the robot keeps 3.5
    # cm to spare all along; a forecast 5 cm/s less sure of it vetoes full ahead
    tracks = _tracks((0.0, 0.22, 0.22, 0.0, 0.05))
    plain, spread = ScanShield(), ScanShield(config=ShieldConfig(spread_mps=0.05))
    assert np.array_equal(plain.filter(FULL_AHEAD, _empty_scan(), tracks, _ego()), FULL_AHEAD)
    assert not np.allclose(spread.filter(FULL_AHEAD, _empty_scan(), tracks, _ego()), FULL_AHEAD)
    assert plain.interventions == 0 and spread.interventions == 1
    path = np.zeros((1, 3, 2))  # a robot standing 0.3 m from a still track: the spread closes on it
    first, _ = first_contact(path, 0.1, _tracks((0.3, 0.0, 0.0, 0.0, 0.1)), np.zeros((0, 2)), 0.5, 0.1)
    assert first[0] == 1  # clear at 0.5 s (0.15 m of room), in contact at 1.0 s


def test_the_spread_has_a_record_and_a_spec_only_when_on() -> None:
    assert "spread_mps" not in ShieldConfig().record()
    on = ShieldConfig(spread_mps=0.03)
    assert on.record()["spread_mps"] == 0.03 and ShieldConfig.from_record(on.record()) == on
    spec = "shield?spread_mps=0.03:pretrained:k1"
    pol = load_policy(spec)
    assert isinstance(pol, ShieldedPolicy) and pol.config == on and pol.name == spec
    with pytest.raises(ConfigError, match="spread_mps"):
        load_policy("shield?spread_mps=-0.1:pretrained:k1")
    with pytest.raises(ConfigError, match="finite"):
        ShieldConfig(spread_mps=math.inf)


def _wall_ahead(distance_m: float) -> Scan:
    angles = np.deg2rad(np.arange(360.0))
    ranges = np.full(360, np.inf)
    front = np.cos(angles) > 0.5
    ranges[front] = distance_m / np.cos(angles[front])
    ranges[ranges > 0.6] = np.inf
    return Scan(ranges)


def test_keep_off_static_never_drives_into_the_wall_to_put_off_a_walker() -> None:
    """A wall 0.2 m ahead and a faster walker 0.45 m behind, coming on: no command passes. The plain
    filter's latest contact is an arc into the wall; with keep_off_static it sends one that keeps the
    robot's disc off the wall for the whole horizon (the walker's contact is not the robot's doing)."""
    from risknav.agents.route import static_returns
    from risknav.agents.shield import _arcs

    scan, tracks = _wall_ahead(0.2), _tracks((-0.45, 0.0, 0.3, 0.0, 0.15))
    ego = EgoState(Pose2D(0.0, 0.0, 0.0), 0.0, 0.0, 0.105)
    stop = np.array([-1.0, 0.0], dtype=np.float32)
    plain, keep = ScanShield(), ScanShield(config=ShieldConfig(keep_off_static=True))
    a, b = plain.filter(stop, scan, tracks, ego), keep.filter(stop, scan, tracks, ego)
    assert plain.interventions == keep.interventions == 1
    static = static_returns(scan, (0.0, 0.0, 0.0), tracks)
    paths = _arcs((0.0, 0.0, 0.0), np.vstack([a, b]).astype(np.float64), plain.robot, plain.steps)
    into_static, _ = first_contact(paths, 0.105, TrackSet.empty(), static, plain.robot.dt_s)
    assert into_static[0] < plain.steps <= into_static[1]
    # where a command passes, or nothing is near, it changes nothing
    for shield in (ScanShield(), ScanShield(config=ShieldConfig(keep_off_static=True))):
        assert np.array_equal(shield.filter(stop, _empty_scan(), TrackSet.empty(), ego), stop)
        assert np.array_equal(shield.filter(stop, _wall_ahead(0.4), TrackSet.empty(), ego), stop)


def test_keep_off_static_has_a_record_and_a_spec_only_when_on() -> None:
    assert "keep_off_static" not in ShieldConfig().record()
    on = ShieldConfig(spread_mps=0.03, keep_off_static=True)
    assert on.record()["keep_off_static"] is True and ShieldConfig.from_record(on.record()) == on
    spec = "shield?spread_mps=0.03&keep_off_static=True:pretrained:k1"
    pol = load_policy(spec)
    assert isinstance(pol, ShieldedPolicy) and pol.config == on and pol.name == spec
    assert load_policy("shield?keep_off_static=1:pretrained:k1").config == ShieldConfig(keep_off_static=True)
    with pytest.raises(ConfigError, match="needs 0 or 1"):
        load_policy("shield?keep_off_static=maybe:pretrained:k1")
