"""The way round what the scan has shown (``risknav.agents.route``, ``shield?route=1:``)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from risknav.agents.policy import load_policy
from risknav.agents.route import CAP, CARROT_M, CELL_M, HIT, MISS, OCCUPIED, ScanRoute, static_returns
from risknav.agents.shield import ShieldConfig, ShieldedPolicy
from risknav.config import ConfigError
from risknav.evaluation.rollout import make_env, run_episode
from risknav.sim.scenarios import get_scenario
from risknav.types import EgoState, Pose2D, Scan, TrackSet


def _wall_scan(pose: tuple[float, float, float], wall_y: float, x_range: tuple[float, float]) -> Scan:
    """The 0.6 m scan at ``pose`` of a wall along ``y = wall_y`` for x in ``x_range`` (nothing else)."""
    ang = pose[2] + np.arange(360) * 2.0 * math.pi / 360
    ranges = np.full(360, np.inf)
    s = np.sin(ang)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (wall_y - pose[1]) / s
    x = pose[0] + t * np.cos(ang)
    hit = (t > 0) & (t <= 0.6) & (x >= x_range[0]) & (x <= x_range[1])
    ranges[hit] = t[hit]
    return Scan(ranges)


def _look(
    route: ScanRoute, scan: Scan, pose: tuple[float, float, float], tracks: TrackSet | None = None
) -> None:
    """Three scans alike, as many as it takes to mark a cell."""
    for _ in range(OCCUPIED // HIT):
        route.update(replace(scan), pose, TrackSet.empty() if tracks is None else tracks)


def test_nothing_seen_in_the_way_shows_the_true_goal() -> None:
    route = ScanRoute(0.105)
    pose = (0.0, 0.0, 0.0)
    route.update(Scan(np.full(360, np.inf)), pose, TrackSet.empty())
    goal = np.array([3.0, 0.0])
    assert np.array_equal(route.goal_for(pose, goal), goal)
    # a wall beside the way, not across it
    _look(route, _wall_scan(pose, 0.5, (-1.0, 1.0)), pose)
    assert np.array_equal(route.goal_for(pose, goal), goal)
    assert route.detours == 0


def test_a_wall_across_the_way_shows_a_nearer_goal_round_its_end() -> None:
    route = ScanRoute(0.105)
    pose = (0.0, 0.0, math.pi / 2)  # facing a long wall 0.4 m ahead: the 0.6 m scan sees |x| <= 0.45 of it
    _look(route, _wall_scan(pose, 0.4, (-5.0, 5.0)), pose)
    goal = np.array([0.0, 2.0])
    shown = route.goal_for(pose, goal)
    assert not np.array_equal(shown, goal) and route.detours == 1
    assert float(np.hypot(*shown)) == pytest.approx(CARROT_M, abs=0.15)
    assert abs(shown[0]) > 0.45 + 0.105  # round an end of what it has seen, the robot's radius clear


def test_beams_through_where_something_stood_clear_it() -> None:
    route = ScanRoute(0.105)
    pose = (0.0, 0.0, math.pi / 2)
    goal = np.array([0.0, 2.0])
    _look(route, _wall_scan(pose, 0.4, (-0.3, 0.3)), pose)  # someone standing still
    assert not np.array_equal(route.goal_for(pose, goal), goal)
    for _ in range(5):  # ... who has gone: the beams pass
        route.update(Scan(np.full(360, np.inf)), pose, TrackSet.empty())
    assert np.array_equal(route.goal_for(pose, goal), goal)


def test_a_plan_reused_from_the_last_step_is_the_plan_made_afresh() -> None:
    """While the robot stays in its cell and nothing seen changes, the last way round is reused; what it
    shows is what planning again would show, and a change to what is seen plans again."""
    wall = _wall_scan((0.0, 0.0, math.pi / 2), 0.4, (-5.0, 5.0))
    goal = np.array([0.3, 2.0])
    first, second = (0.02, 0.01, math.pi / 2), (0.04, 0.03, math.pi / 2)  # the same 0.1 m cell
    reused, fresh = ScanRoute(0.105), ScanRoute(0.105)
    for route in (reused, fresh):
        _look(route, wall, (0.0, 0.0, math.pi / 2))
    reused.goal_for(first, goal)
    assert reused._last is not None
    kept = reused._last[2]
    assert np.array_equal(reused.goal_for(second, goal), fresh.goal_for(second, goal))
    assert reused._last[2] is kept  # reused, not planned again
    _look(reused, _wall_scan((0.0, 0.0, math.pi / 2), 0.4, (0.0, 5.0)), (0.0, 0.0, math.pi / 2))
    _look(fresh, _wall_scan((0.0, 0.0, math.pi / 2), 0.4, (0.0, 5.0)), (0.0, 0.0, math.pi / 2))
    assert np.array_equal(reused.goal_for(second, goal), fresh.goal_for(second, goal))
    assert reused._last[2] is not kept


def test_what_one_scan_showed_is_not_yet_in_the_way() -> None:
    """A return or two (a walker the tracker missed, going past) marks nothing; the third scan does."""
    route = ScanRoute(0.105)
    pose = (0.0, 0.0, math.pi / 2)
    goal = np.array([0.0, 2.0])
    for _ in range(OCCUPIED // HIT - 1):
        route.update(_wall_scan(pose, 0.4, (-5.0, 5.0)), pose, TrackSet.empty())
    assert np.array_equal(route.goal_for(pose, goal), goal)
    route.update(_wall_scan(pose, 0.4, (-5.0, 5.0)), pose, TrackSet.empty())
    assert not np.array_equal(route.goal_for(pose, goal), goal)


def test_a_scan_passed_again_is_not_another_look() -> None:
    """The node's control ticks can outpace the laser and pass the same scan again: it counts once."""
    route = ScanRoute(0.105)
    pose = (0.0, 0.0, math.pi / 2)
    goal = np.array([0.0, 2.0])
    scan = _wall_scan(pose, 0.4, (-5.0, 5.0))
    for _ in range(2 * OCCUPIED):
        route.update(scan, pose, TrackSet.empty())
    assert np.array_equal(route.goal_for(pose, goal), goal)
    _look(route, scan, pose)  # three scans that show the same: now it is in the way
    assert not np.array_equal(route.goal_for(pose, goal), goal)


def test_returns_of_moving_tracks_are_not_remembered() -> None:
    route = ScanRoute(0.105)
    pose = (0.0, 0.0, math.pi / 2)
    walker = TrackSet(np.array([0]), np.array([[0.0, 0.5]]), np.array([[0.3, 0.0]]), np.array([0.2]))
    _look(route, _wall_scan(pose, 0.4, (-0.15, 0.15)), pose, walker)
    assert np.array_equal(route.goal_for(pose, np.array([0.0, 2.0])), np.array([0.0, 2.0]))


def test_the_filter_keeps_every_disc_track_out_of_the_memory() -> None:
    """A disc the perception tracks is the policy's, moving or standing: the route remembers walls and
    clutter only. (Walkers the tracker held as still, or saw slowing down, were remembered where they had
    been, and in a corridor those ghosts sent the way round towards other walkers.)"""
    pol = load_policy("shield?route=1:pretrained:k1")
    assert isinstance(pol, ShieldedPolicy) and pol.route is not None
    pose = (0.0, 0.0, math.pi / 2)
    ego = EgoState(Pose2D(*pose), 0.0, 0.0)
    still = TrackSet(np.array([0]), np.array([[0.0, 0.6]]), np.zeros((1, 2)), np.array([0.2]))
    obs = np.zeros(pol.observation_size, dtype=np.float32)
    for _ in range(3):
        pol.act_on(obs, _wall_scan(pose, 0.4, (-0.15, 0.15)), still, ego, np.array([0.0, 2.0]))
    assert pol.route.grid is not None and not pol.route.grid.any()
    for _ in range(3):  # the same returns with no track on them: remembered, and the way is blocked
        pol.act_on(obs, _wall_scan(pose, 0.4, (-0.15, 0.15)), TrackSet.empty(), ego, np.array([0.0, 2.0]))
    assert pol.route.grid.any() and pol.route.detours > 0


def test_route_has_a_record_and_a_spec_only_when_on() -> None:
    assert "route" not in ShieldConfig().record()
    on = ShieldConfig(spread_mps=0.03, route=True)
    assert on.record()["route"] is True and ShieldConfig.from_record(on.record()) == on
    pol = load_policy(on.spec_prefix() + "pretrained:k1")
    assert isinstance(pol, ShieldedPolicy) and pol.config == on and pol.route is not None
    assert load_policy("shield:pretrained:k1").route is None  # type: ignore[attr-defined]
    with pytest.raises(ConfigError, match="needs 0 or 1"):
        load_policy("shield?route=2:pretrained:k1")


def test_the_route_takes_the_policy_round_a_wall_it_cannot_see_past() -> None:
    """A 4 m wall between start and goal, its end out of the laser's range: the policy alone follows it
    back and forth; with the route it gets round, and the same seed gives the same episode."""
    room = replace(
        get_scenario("empty"),
        name="wall",
        arena_width_m=5.0,
        arena_height_m=5.0,
        walls=((-2.5, 0.0, 1.5, 0.0),),
        random_start_goal=False,
        robot_start=(-0.5, -1.5),
        robot_heading_rad=math.pi / 2,
        goal=(-0.5, 1.5),
        time_limit_s=75.0,
    )
    plain = load_policy("shield:pretrained:crowd-v16-seed1")
    routed = load_policy("shield?route=1:pretrained:crowd-v16-seed1")
    env = make_env(plain, room)
    assert run_episode(env, plain, 1_000_000).outcome == "timeout"
    first = run_episode(env, routed, 1_000_000)
    assert first.outcome == "success"
    assert routed.route.detours > 0  # type: ignore[attr-defined]
    again = run_episode(env, routed, 1_000_000)
    assert (again.outcome, again.steps) == (first.outcome, first.steps)


def test_each_cell_a_beam_passes_through_is_lowered_once() -> None:
    """The compiled pass against its definition: the points CELL_M apart along each beam, well short of
    its return (or out to the range where there is none), lower their cells by MISS, once a scan."""
    rng = np.random.default_rng(3)
    for _ in range(5):
        route = ScanRoute(0.105)
        route.update(None, (0.0, 0.0, 0.0), TrackSet.empty())  # the grid, its origin at the first pose
        assert route.grid is not None
        route.grid[:] = 5
        pose = (float(rng.uniform(-0.3, 0.3)), float(rng.uniform(-0.3, 0.3)), float(rng.uniform(-3, 3)))
        ranges = rng.uniform(0.1, 0.7, 360)
        ranges[rng.random(360) < 0.2] = np.inf
        scan = Scan(ranges)
        route.update(scan, pose, TrackSet.empty())
        reach = np.where(np.isfinite(ranges) & (ranges <= scan.range_max_m), ranges, scan.range_max_m)
        ang = scan.angles_rad() + pose[2]
        steps = np.arange(0.5 * CELL_M, scan.range_max_m, CELL_M)
        passed = steps[None, :] < reach[:, None] - CELL_M
        pts = np.stack(
            [
                (pose[0] + np.cos(ang)[:, None] * steps)[passed],
                (pose[1] + np.sin(ang)[:, None] * steps)[passed],
            ],
            axis=-1,
        )
        lowered = np.zeros(route.grid.shape, dtype=bool)
        lowered[tuple(route._ij(pts).T)] = True
        returns = route._ij(static_returns(scan, pose, TrackSet.empty()))
        hit = np.zeros(route.grid.shape, dtype=bool)
        hit[tuple(returns.T)] = True
        expect = np.where(lowered, 5 - MISS, 5) + np.where(hit, HIT, 0)
        assert np.array_equal(route.grid, np.minimum(expect, CAP))


def test_bad_readings_are_neither_free_nor_occupied() -> None:
    route = ScanRoute(0.105)
    pose = (0.0, 0.0, math.pi / 2)
    goal = np.array([0.0, 2.0])
    _look(route, _wall_scan(pose, 0.4, (-0.3, 0.3)), pose)
    bad = np.full(360, np.nan)
    bad[::3], bad[1::3] = 0.0, -np.inf
    for _ in range(5):  # garbage clears nothing: what was seen stays
        route.update(Scan(bad), pose, TrackSet.empty())
    assert not np.array_equal(route.goal_for(pose, goal), goal)
    fresh = ScanRoute(0.105)
    fresh.update(Scan(bad), pose, TrackSet.empty())  # ... and marks nothing
    assert fresh.grid is not None and not fresh.grid.any()
