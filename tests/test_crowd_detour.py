"""Walkers go round walls (risknav.sim.crowd.detour, DYNAMICS_REVISION 4): a goal behind a wall is reached
through the door, a goal in sight is walked to straight, and rooms without inner walls are untouched."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from risknav.sim.collision import arena_segments
from risknav.sim.crowd.detour import CLEARANCE_M, CORNER_M, Detours, detours_for
from risknav.sim.scenarios import get_scenario
from risknav.sim.world import World

# a 6 x 4 m room split at x = 0 by a wall with a 1 m door at y in [1.0, 2.0) (the top of the room)
SPLIT = np.vstack([arena_segments(6.0, 4.0), [[0.0, -2.0, 0.0, 1.0]]])


def test_a_leg_through_a_wall_is_bent_through_the_door() -> None:
    d = Detours(SPLIT)
    a, b = np.array([-2.0, -1.0]), np.array([2.0, -1.0])
    assert not d.in_sight(a, b, 0.2)
    way = d.way(a, b, 0.2)
    assert way is not None and len(way) >= 1
    legs = [a, *way, b]
    for p, q in zip(
        legs[:-1], legs[1:], strict=True
    ):  # every leg of the way round keeps the walker off the walls
        assert d.in_sight(p, q, 0.2)
    assert all(p[1] > 1.0 for p in way)  # through the door, the only way
    # in sight: straight, nothing inserted
    assert d.way(a, np.array([-1.0, 1.5]), 0.2) == []
    assert d.in_sight(np.array([-1.0, -1.0]), np.array([-1.0, 1.5]), 0.2)


def test_a_door_narrower_than_the_walker_has_no_way_round() -> None:
    d = Detours(SPLIT)
    a, b = np.array([-2.0, -1.0]), np.array([2.0, -1.0])
    assert d.way(a, b, 0.5 - CLEARANCE_M + 0.01) is None  # 1 m door, a 0.92 m wide walker plus margins
    # route keeps such a leg straight: the waypoints as given
    route, tol = d.route(a, [b, a], 0.5, 0.1)
    assert len(route) == 2 and np.array_equal(route[0], b) and np.array_equal(route[1], a)
    assert tol == [0.1, 0.1]


def test_a_loop_is_bent_both_ways() -> None:
    d = Detours(SPLIT)
    a, b = np.array([-2.0, -1.0]), np.array([2.0, -1.0])
    route, tol = d.route(a, [b, a], 0.2, 0.1)  # there and back: the loop of a walker starting at a
    assert np.array_equal(route[-1], a) and any(np.array_equal(p, b) for p in route)
    k = next(i for i, p in enumerate(route) if np.array_equal(p, b))
    assert k >= 1 and len(route) - k - 1 >= 1  # corners before b and after it
    # the waypoints keep their tolerance, a corner is passed within as much as it lies off the wall end
    assert tol[k] == tol[-1] == 0.1
    assert all(t == pytest.approx(0.2 + CORNER_M) for i, t in enumerate(tol) if i not in (k, len(tol) - 1))
    legs = [a, *route]
    assert all(d.in_sight(p, q, 0.2) for p, q in zip(legs[:-1], legs[1:], strict=True))


ROOM = """name = "split"
time_limit_s = 90.0
[arena]
width_m = 6.0
height_m = 4.0
[[walls]]
start = [0.0, -2.0]
end = [0.0, 1.0]
[robot]
start = [-2.5, -1.5]
heading_rad = 0.0
[goal]
position = [-2.5, 1.5]
[[obstacles]]
position = [-2.0, -1.0]
radius_m = 0.2
motion = "{motion}"
speed_mps = 0.3
goal = [2.0, -1.0]
robot_awareness = 1.0
"""


@pytest.mark.parametrize("motion", ["social-force", "orca"])
def test_a_walker_with_its_goal_behind_a_wall_walks_through_the_door(tmp_path: Path, motion: str) -> None:
    path = tmp_path / "split.toml"
    path.write_text(ROOM.format(motion=motion), encoding="utf-8")
    w = World(get_scenario(path))
    w.spawn(np.random.default_rng(0))
    crossed_at = []
    prev = w.obstacle_positions[0].copy()
    for _ in range(400):  # 60 s: the way through the door is about 7 m at 0.3 m/s
        w.step(0.0, 0.0)
        now = w.obstacle_positions[0].copy()
        if prev[0] < 0.0 <= now[0]:
            crossed_at.append(now[1])
        prev = now
    assert crossed_at and all(y > 1.0 for y in crossed_at)  # it crossed the wall's line in the door
    assert np.hypot(*(w.obstacle_positions[0] - [2.0, -1.0])) < 0.2  # and arrived


def test_rooms_without_inner_walls_keep_their_waypoints() -> None:
    s = get_scenario("crowd-orca-unaware")
    w = World(s)
    w.spawn(np.random.default_rng(1_000_000))
    plans = [m.plan for m in w.crowd.models if hasattr(m, "plan")]
    assert plans
    for plan in plans:  # a random goal and the loop back to the start: two waypoints each, none inserted
        assert plan.count.tolist() == [2] * len(plan.count)


def test_the_ways_round_of_a_room_are_kept_for_its_next_episodes() -> None:
    first = detours_for(SPLIT)
    assert detours_for(SPLIT.copy()) is first  # the same walls: the same graphs, built once per radius
    assert detours_for(SPLIT[:-1]) is not first
    a, b = np.array([-2.0, -1.0]), np.array([2.0, -1.0])
    way = first.way(a, b, 0.2)
    assert way is not None
    again = Detours(SPLIT).way(a, b, 0.2)
    assert again is not None and np.array_equal(np.array(way), np.array(again))
