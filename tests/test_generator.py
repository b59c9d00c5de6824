"""Procedurally generated rooms: valid records that round-trip through TOML, spawn, and are seeded."""

from __future__ import annotations

import math
import tomllib
from collections import Counter

import numpy as np
import pytest
from scipy import ndimage

from risknav.config import ConfigError, from_mapping
from risknav.sim.collision import disc_segment_distance
from risknav.sim.generator import (
    GENERATOR_MOTIONS,
    GENERATOR_PRESETS,
    INTERCEPT_ROBOT_MPS,
    LAYOUTS,
    ROBOT_RADIUS_M,
    TRAINING_REPLAYS,
    GeneratorParams,
    generate_scenario,
    generated_scenario,
    preset_params,
    room_by_name,
    room_prefix,
)
from risknav.sim.scenario import REACTIVE_MOTIONS, Scenario, scenario_from_dict, scenario_to_toml
from risknav.sim.scenarios import SUITES, get_scenario
from risknav.sim.world import World

SEEDS = range(60)


@pytest.fixture(scope="module")
def rooms() -> list[Scenario]:
    return [generated_scenario(seed) for seed in SEEDS]


def test_rooms_validate_round_trip_and_spawn(rooms: list[Scenario]) -> None:
    for seed, s in zip(SEEDS, rooms, strict=True):
        assert s.name == f"gen-{seed}"
        back = scenario_from_dict(tomllib.loads(scenario_to_toml(s)), f"<{s.name}>")
        assert back == s, s.name
        world = World(s)
        for episode in range(2):
            world.spawn(np.random.default_rng(episode))
            for _ in range(3):
                world.step(0.1, 0.5)


def test_rooms_respect_the_distribution(rooms: list[Scenario]) -> None:
    p = GeneratorParams()
    for s in rooms:
        assert 3.0 <= s.arena_width_m <= 6.0 and 3.0 <= s.arena_height_m <= 6.0
        assert len(s.walls) <= 3
        walls = World(s).walls
        for point in (s.robot_start, s.goal):
            assert disc_segment_distance(point[0], point[1], walls) >= p.wall_clearance_m
        assert math.dist(s.robot_start, s.goal) >= p.min_start_goal_m
        assert len(s.obstacles) <= 14
        for o in s.obstacles:
            assert 0.03 <= o.radius_m <= 0.25
            assert o.speed_mps <= 0.3 and math.hypot(*o.velocity) <= 0.3 + 1e-3
            assert 0.0 <= o.robot_awareness <= 1.0
            # clear of the robot's footprint and of the walls, jitter included
            assert math.dist(o.position, s.robot_start) > o.radius_m + 0.105 + p.jitter_position_m
            gap = disc_segment_distance(o.position[0], o.position[1], walls)
            assert gap > o.radius_m + p.jitter_position_m
        if s.replay is not None:
            assert s.replay.file in TRAINING_REPLAYS


def test_start_and_goal_are_connected(rooms: list[Scenario]) -> None:
    """An independent check on a 4 cm grid: the robot's disc can drive from start to goal past the walls
    and the standing clutter."""
    for s in rooms:
        walls = World(s).walls
        xs = np.arange(-s.arena_width_m / 2, s.arena_width_m / 2, 0.04)
        ys = np.arange(-s.arena_height_m / 2, s.arena_height_m / 2, 0.04)
        free = np.array([[disc_segment_distance(x, y, walls) > 0.11 for y in ys] for x in xs])
        gx, gy = np.meshgrid(xs, ys, indexing="ij")
        for o in s.obstacles:
            if o.motion == "static":
                free &= np.hypot(gx - o.position[0], gy - o.position[1]) > o.radius_m + 0.11 + 0.05
        labels, _ = ndimage.label(free)
        start, goal = (
            int(labels[np.abs(xs - x).argmin(), np.abs(ys - y).argmin()]) for x, y in (s.robot_start, s.goal)
        )
        assert start != 0 and start == goal, s.name


def test_generator_is_seeded() -> None:
    assert generated_scenario(7) == generated_scenario(7)
    assert generated_scenario(7) != generated_scenario(8)
    a = generate_scenario(np.random.default_rng(3), name="x")
    b = generate_scenario(np.random.default_rng(3), name="x")
    assert a == b


def test_rooms_mix_every_model_and_layout(rooms: list[Scenario]) -> None:
    motions = Counter(o.motion for s in rooms for o in s.obstacles)
    assert set(motions) == set(GENERATOR_MOTIONS)
    assert {next(lay for lay in LAYOUTS if f"({lay})" in s.description) for s in rooms} == set(LAYOUTS)
    assert any(s.replay is not None for s in rooms)
    reactive = [o for s in rooms for o in s.obstacles if o.reactive]
    assert len({o.robot_awareness for o in reactive}) > 10  # awareness drawn, not fixed
    assert len({o.radius_m for s in rooms for o in s.obstacles}) > 50


def test_presets_and_room_names() -> None:
    assert set(GENERATOR_PRESETS) >= {"generated", "generated-reactive", "generated-replay"}
    reactive = [generated_scenario(i, preset_params("generated-reactive"), "gen-reactive") for i in range(10)]
    assert all(o.motion in REACTIVE_MOTIONS for s in reactive for o in s.obstacles)
    assert all(s.replay is None for s in reactive)
    replay = [generated_scenario(i, preset_params("generated-replay"), "gen-replay") for i in range(5)]
    assert all(s.replay is not None and s.replay.file in TRAINING_REPLAYS for s in replay)
    assert room_by_name("gen-reactive-3") == reactive[3]
    assert get_scenario("gen-12") == generated_scenario(12)
    assert room_by_name("gen-nope-3") is None and room_by_name("generated") is None
    with pytest.raises(ConfigError, match="unknown generator preset"):
        preset_params("generated-everything")


def test_training_recordings_are_not_replayed_by_test_suites() -> None:
    replays = [get_scenario(n).replay for names in SUITES.values() for n in names]
    tested = {r.file for r in replays if r is not None}
    assert tested and not tested & set(TRAINING_REPLAYS)


def test_bad_params_are_one_line_errors() -> None:
    with pytest.raises(ConfigError, match="count"):
        from_mapping(GeneratorParams, {"count": [5, 2]}, "generator")
    with pytest.raises(ConfigError, match="door_m"):
        from_mapping(GeneratorParams, {"door_m": [0.2, 0.3]}, "generator")
    with pytest.raises(ConfigError, match="motion_weights"):
        from_mapping(GeneratorParams, {"motion_weights": [1, 1]}, "generator")
    with pytest.raises(ConfigError, match="unknown key 'rooms'"):
        from_mapping(GeneratorParams, {"rooms": 3}, "generator")
    crowded = GeneratorParams(arena_m=(3.0, 3.0), count=(40, 40), radius_m=(0.25, 0.25))
    with pytest.raises(ConfigError, match="no room fits"):
        generate_scenario(np.random.default_rng(0), crowded)


def test_unaware_probability_blinds_that_share_of_reactive_pedestrians() -> None:
    reactive = preset_params("generated-reactive")
    from dataclasses import replace

    def awareness(p: GeneratorParams) -> list[float]:
        rooms = [generate_scenario(np.random.default_rng(s), p, name="x") for s in range(40)]
        return [o.robot_awareness for r in rooms for o in r.obstacles if o.motion in REACTIVE_MOTIONS]

    base = awareness(reactive)
    assert awareness(replace(reactive, unaware_probability=0.0)) == base  # no extra draw at 0
    assert set(awareness(replace(reactive, unaware_probability=1.0))) == {0.0}
    half = awareness(replace(reactive, unaware_probability=0.5))
    blind = sum(a == 0.0 for a in half) / len(half)
    assert len(half) > 200 and 0.4 < blind < 0.6, (len(half), blind)
    with pytest.raises(ConfigError, match="unaware_probability"):
        GeneratorParams(unaware_probability=1.5)


def test_validation_rooms_stay_the_same() -> None:
    """Checkpoint selection compares scores on the rooms of seeds 900000+: a change to the generator that
    moves them (a new option drawing numbers at its default, say) would silently change every validation
    set. The fingerprint of the first 16 rooms of the two presets that the shipped recipes validate on."""
    import hashlib

    from risknav.sim.generator import room_prefix
    from risknav.sim.scenario import scenario_to_toml

    h = hashlib.sha256()
    for preset in ("generated", "generated-reactive"):
        for seed in range(900000, 900016):
            room = generated_scenario(seed, preset_params(preset), room_prefix(preset))
            h.update(scenario_to_toml(room).encode())
    assert h.hexdigest() == "69e2b60155ee251c1f6d51b90a985c384c5273eac8ee88b8c45134bbadb70a11"


def _covered_by_arcs(angles: list[float], arcs: int, width: float) -> bool:
    """Whether ``arcs`` arcs of ``width`` rad cover every angle (each arc starting at one of them)."""
    from itertools import combinations_with_replacement

    def inside(a: float, start: float) -> bool:
        return (a - start) % (2 * math.pi) <= width + 1e-9

    return any(
        all(any(inside(a, s) for s in starts) for a in angles)
        for starts in combinations_with_replacement(angles, arcs)
    )


def test_stream_rooms_flow_in_one_or_two_directions() -> None:
    p = preset_params("generated-stream")
    faster = total = 0
    for seed in range(30):
        room = generated_scenario(seed, p, "gen-stream")
        assert room.obstacles and all(o.motion == "constant" for o in room.obstacles)
        angles = [math.atan2(o.velocity[1], o.velocity[0]) for o in room.obstacles]
        speeds = [math.hypot(*o.velocity) for o in room.obstacles]
        assert all(0.12 - 1e-3 <= v <= 0.3 + 1e-3 for v in speeds)
        # every member within flow_spread_rad of one of at most two flow directions
        assert _covered_by_arcs(angles, 2, 2 * p.flow_spread_rad + 2e-3), (seed, angles)
        faster += sum(v > 0.22 for v in speeds)  # faster than a TurtleBot3
        total += len(speeds)
    assert faster / total > 0.3
    # without flows the same generator's directions spread over the circle
    from dataclasses import replace

    spread = [
        generate_scenario(np.random.default_rng(s), replace(p, flows=(0, 0)), name="x") for s in range(30)
    ]
    assert not all(
        _covered_by_arcs([math.atan2(o.velocity[1], o.velocity[0]) for o in r.obstacles], 2, 0.6)
        for r in spread
    )
    with pytest.raises(ConfigError, match="flows"):
        GeneratorParams(flows=(2, 1))


def _hits_a_robot_on_the_straight_route(room: Scenario) -> list[bool]:
    """For each obstacle: whether, moving straight on, it would touch a robot that drives the straight
    start-goal line at the speed interceptors are timed for."""
    start, goal = np.array(room.robot_start), np.array(room.goal)
    route = float(np.linalg.norm(goal - start))
    ts = np.arange(0.0, room.time_limit_s, 0.1)
    robot = start + np.outer(np.minimum(ts * INTERCEPT_ROBOT_MPS, route), (goal - start) / route)
    out = []
    for o in room.obstacles:
        disc = np.array(o.position) + np.outer(ts, o.velocity)
        out.append(float(np.min(np.linalg.norm(robot - disc, axis=1))) < o.radius_m + ROBOT_RADIUS_M)
    return out


def test_intercept_rooms_aim_their_discs_at_the_robots_route() -> None:
    p = preset_params("generated-intercept")
    hits: list[bool] = []
    for seed in range(30):
        room = generated_scenario(seed, p, "gen-intercept")
        assert 1 <= len(room.obstacles) <= 6 and all(o.motion == "constant" for o in room.obstacles)
        assert all(0.15 - 1e-3 <= math.hypot(*o.velocity) <= 0.3 + 1e-3 for o in room.obstacles)
        hits += _hits_a_robot_on_the_straight_route(room)
    assert np.mean(hits) > 0.8
    # the same generator without the option: discs in random directions, which mostly miss that robot
    from dataclasses import replace

    plain = replace(p, intercept_probability=0.0)
    misses = [
        not h for s in range(30) for h in _hits_a_robot_on_the_straight_route(generated_scenario(s, plain))
    ]
    assert np.mean(misses) > 0.5
    with pytest.raises(ConfigError, match="intercept_probability"):
        GeneratorParams(intercept_probability=1.5)


def test_blind_intercept_rooms_walk_pedestrians_into_a_robot_that_drives_straight() -> None:
    from risknav.evaluation.rollout import evaluate

    p = preset_params("generated-intercept-blind")
    outcomes = {}
    for preset in ("generated-intercept-blind", "generated-reactive"):
        hits = 0
        for seed in range(10):
            room = generated_scenario(seed, preset_params(preset), "x")
            if preset == "generated-intercept-blind":
                assert 2 <= len(room.obstacles) <= 8
                assert all(o.motion in REACTIVE_MOTIONS and o.robot_awareness == 0.0 for o in room.obstacles)
            run = evaluate("baseline:go-to-goal", room, episodes=1, seed=seed, perception="oracle")
            hits += run["per_episode"][0]["outcome"] == "collision"
        outcomes[preset] = hits
    # go-to-goal ignores the crowd: the aimed pedestrians walk into it, the ordinary ones mostly not
    assert outcomes["generated-intercept-blind"] >= 8 > outcomes["generated-reactive"]
    assert p.unaware_probability == 1.0


@pytest.mark.parametrize(
    ("preset", "layout", "count"),
    [
        ("generated-corridor-blind", "corridor", (3, 10)),
        ("generated-crowd-blind", "open", (8, 16)),
    ],
)
def test_blind_validation_presets_are_person_sized_walkers_who_ignore_the_robot(
    preset: str, layout: str, count: tuple[int, int]
) -> None:
    p = preset_params(preset)
    sizes = []
    for seed in range(900000, 900016):
        room = generated_scenario(seed, p, room_prefix(preset))
        assert f"({layout})" in room.description and room.replay is None
        assert all(o.motion in REACTIVE_MOTIONS and o.robot_awareness == 0.0 for o in room.obstacles)
        assert all(0.12 <= o.radius_m <= 0.25 and 0.1 <= o.speed_mps <= 0.3 for o in room.obstacles)
        sizes.append(len(room.obstacles))
        if layout == "corridor":  # two parallel walls, the robot's route along them
            assert len(room.walls) == 2
    assert min(sizes) >= count[0] and max(sizes) <= count[1] and len(set(sizes)) > 2
    # rooms of a many-worded preset resolve by name, like every other room
    name = f"{room_prefix(preset)}-900003"
    assert room_by_name(name) == generated_scenario(900003, p, room_prefix(preset))
    assert room_by_name("gen-no-such-preset-3") is None


def test_fast_validation_rooms_flow_along_across_or_against_the_route() -> None:
    p = preset_params("generated-fast")
    turns = Counter()
    for seed in range(900000, 900040):
        room = generated_scenario(seed, p, room_prefix("generated-fast"))
        assert "(open)" in room.description and not room.walls and 4 <= len(room.obstacles) <= 14
        bearing = math.atan2(room.goal[1] - room.robot_start[1], room.goal[0] - room.robot_start[0])
        offsets = set()
        for o in room.obstacles:
            assert o.motion == "constant" and 0.2 - 1e-3 <= math.hypot(*o.velocity) <= 0.3 + 1e-3
            off = math.atan2(o.velocity[1], o.velocity[0]) - bearing
            quarter = round(off / (math.pi / 2)) % 4  # the flow: 0 ahead, 1 and 3 crossing, 2 towards
            assert abs(math.remainder(off - quarter * math.pi / 2, 2 * math.pi)) <= p.flow_spread_rad + 1e-3
            offsets.add(quarter)
        assert len(offsets) == 1  # one flow per room
        turns[offsets.pop()] += 1
    assert set(turns) == {0, 1, 2, 3}, turns


def test_lane_validation_rooms_walk_blind_pedestrians_along_the_route() -> None:
    """``generated-lane-blind``: person-sized blind walkers, many of them in single file on the robot's
    straight route (within LANE_WIDTH_M of it, walking parallel to it), most towards the robot and some
    with it, each reappearing at its start."""
    from risknav.sim.generator import LANE_WIDTH_M

    p = preset_params("generated-lane-blind")
    towards = with_robot = others = 0
    for seed in range(900000, 900032):
        room = generated_scenario(seed, p, room_prefix("generated-lane-blind"))
        assert room.replay is None and 2 <= len(room.obstacles) <= 8
        (sx, sy), (gx, gy) = room.robot_start, room.goal
        length = math.hypot(gx - sx, gy - sy)
        ux, uy = (gx - sx) / length, (gy - sy) / length
        for o in room.obstacles:
            assert o.motion in REACTIVE_MOTIONS and o.robot_awareness == 0.0
            assert 0.12 <= o.radius_m <= 0.25 and abs(o.position[0]) < room.arena_width_m / 2
            (qx, qy), (wx, wy) = o.position, o.waypoints[-1]
            side = [-(x - sx) * uy + (y - sy) * ux for x, y in ((qx, qy), (wx, wy))]
            along = (wx - qx) * ux + (wy - qy) * uy
            if o.on_arrival == "respawn" and max(map(abs, side)) <= LANE_WIDTH_M + 2e-3:
                assert abs(side[0] - side[1]) < 2e-3 and abs(along) >= 1.0 - 2e-3  # parallel, >= 1 m
                towards += along < 0
                with_robot += along > 0
            else:
                others += 1
    assert towards > 2 * with_robot > 0 and towards + with_robot > others / 2
    # the option draws numbers only when it is on (so rooms of presets without it are unchanged, which
    # the fingerprint test above checks): turned off, the same seed gives another room
    from dataclasses import replace

    assert generated_scenario(5, replace(p, lane_probability=0.0)) != generated_scenario(5, p)
    with pytest.raises(ConfigError, match="lane_probability"):
        GeneratorParams(lane_probability=-0.1)
