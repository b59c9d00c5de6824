"""SPEC 3: the registered scenarios, the paper tables, the TOML format and its strict validation."""

from __future__ import annotations

import math
import tomllib
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from risknav.config import ConfigError
from risknav.sim.scenario import (
    ObstacleSpec,
    RandomCrowdSpec,
    Scenario,
    load_scenario_file,
    scenario_from_dict,
    scenario_to_toml,
)
from risknav.sim.scenarios import (
    SCENARIO_DIR,
    SOCIAL_TESTS,
    build_registered,
    get_scenario,
    registered_names,
)

# SPEC 3.1, typed from the specification (not from the code) so the two are checked against each other
SPEC_POSITIONS = {
    1: (-1.60, -1.30),
    2: (-1.00, -1.50),
    3: (-0.27, -1.47),
    4: (-1.28, -0.75),
    5: (-0.66, -0.86),
    6: (0.10, -0.81),
    7: (-1.63, 0.67),
    8: (-0.38, 0.45),
    9: (-1.46, 1.29),
    10: (-0.93, 0.76),
    11: (-0.48, 1.28),
    12: (0.056, 0.73),
    13: (0.3102, -1.5074),
    14: (0.4228, 0.4157),
    15: (0.6762, 1.2130),
    16: (-1.8063, -0.6884),
    17: (-2.0036, -1.5338),
    18: (-2.0173, 0.6970),
    19: (-2.0511, 1.5754),
    20: (0.5375, -0.8243),
}
SPEC_SIGNS = {  # crossing, towards, ahead
    1: ((1, 1), (1, 1), (0, 1)),
    2: ((0, 1), (1, 1), (-1, 1)),
    3: ((0, 1), (1, 1), (-1, 1)),
    4: ((1, 1), (1, 1), (0, 1)),
    5: ((0, 1), (1, 0), (-1, 0)),
    6: ((-1, 1), (1, 1), (-1, 0)),
    7: ((0, -1), (1, -1), (0, -1)),
    8: ((-1, -1), (1, -1), (-1, 0)),
    9: ((0, -1), (1, -1), (0, -1)),
    10: ((0, -1), (1, -1), (-1, -1)),
    11: ((0, -1), (1, -1), (-1, -1)),
    12: ((-1, -1), (1, -1), (-1, -1)),
    13: ((0, 1), (1, 1), (-1, 1)),
    14: ((-1, -1), (1, -1), (-1, 0)),
    15: ((-1, -1), (1, -1), (-1, 0)),
    16: ((1, 1), (1, 0), (1, 1)),
    17: ((1, 1), (1, 1), (1, 1)),
    18: ((1, -1), (1, 0), (1, -1)),
    19: ((1, -1), (1, -1), (1, -1)),
    20: ((0, 1), (1, 1), (-1, 1)),
}
SPEC_SUBSETS = {
    4: (4, 5, 9, 11),
    8: (1, 3, 4, 5, 7, 9, 11, 12),
    12: tuple(range(1, 13)),
    20: tuple(range(1, 21)),
}
BEHAVIOURS = ("crossing", "towards", "ahead", "random")
EXPECTED_NAMES = (
    {f"{b}-20" for b in BEHAVIOURS}
    | {f"{b}-{n}-{s}" for b in BEHAVIOURS for n in (4, 8, 12) for s in ("slow", "fast")}
    | {"train", "paper-train", "train-fast", "empty"}
    | set(SOCIAL_TESTS)
)


# ------------------------------------------------------------------------------------------ registry
def test_registered_names() -> None:
    assert set(registered_names()) == EXPECTED_NAMES
    assert set(build_registered()) == EXPECTED_NAMES


@pytest.mark.parametrize("name", sorted(EXPECTED_NAMES))
def test_every_registered_scenario_loads(name: str) -> None:
    s = get_scenario(name)
    assert isinstance(s, Scenario)
    assert s.name == name
    assert s.time_limit_s > 0
    assert s.n_obstacles >= 0


@pytest.mark.parametrize("name", sorted(EXPECTED_NAMES))
def test_shipped_file_equals_built_record(name: str) -> None:
    built = build_registered()[name]
    path = SCENARIO_DIR / f"{name}.toml"
    assert get_scenario(name) == built
    assert load_scenario_file(path) == built
    # byte for byte, so `risknav scenarios --write` and the shipped files never drift
    assert path.read_text(encoding="utf-8") == scenario_to_toml(built)


@pytest.mark.parametrize("name", sorted(EXPECTED_NAMES))
def test_toml_round_trip_registered(name: str) -> None:
    s = build_registered()[name]
    again = scenario_from_dict(tomllib.loads(scenario_to_toml(s)), "<round-trip>")
    assert again == s


def test_toml_round_trip_custom_record() -> None:
    s = Scenario(
        name="custom",
        description='a "quoted" \\ description',
        time_limit_s=42.5,
        arena_width_m=6.0,
        arena_height_m=3.0,
        robot_start=(-2.5, 0.5),
        robot_heading_rad=-1.25,
        goal=(2.5, -1.0),
        walls=((-1.0, 0.5, 0.0, 1.2), (1.0, -1.0, 1.0, 1.0)),
        jitter_position_m=0.05,
        jitter_heading_rad=0.2,
        obstacles=(
            ObstacleSpec(position=(0.5, 0.5), radius_m=0.1, motion="constant", velocity=(0.1, -0.2)),
            ObstacleSpec(
                position=(-0.5, -0.5), motion="random", speed_mps=0.3, redraw_s=2.0, distribution="polar"
            ),
            ObstacleSpec(position=(2.0, 1.0), motion="static"),
        ),
        crowd=RandomCrowdSpec(
            count=5,
            radius_m=0.08,
            motion="random",
            speed_mps=0.1,
            redraw_s=3.0,
            distribution="axis",
            clearance_m=0.5,
        ),
    )
    text = scenario_to_toml(s)
    assert scenario_from_dict(tomllib.loads(text), "<custom>") == s


def test_toml_round_trip_keeps_a_random_crowds_speed_range() -> None:
    # found by the fuzzer: a "random" crowd with speed_range_mps was written with speed_mps only
    base = build_registered()["train"]
    assert base.crowd is not None
    s = replace(base, crowd=replace(base.crowd, speed_mps=0.2, speed_range_mps=(0.05, 0.25)))
    text = scenario_to_toml(s)
    assert "speed_range_mps = [0.05, 0.25]" in text and "speed_mps" not in text
    assert scenario_from_dict(tomllib.loads(text), "<range>") == s


def test_get_scenario_by_path_and_record(tmp_path: Path) -> None:
    s = build_registered()["crossing-4-fast"]
    p = tmp_path / "mine.toml"
    p.write_text(scenario_to_toml(s).replace('name = "crossing-4-fast"', 'name = "mine"'))
    loaded = get_scenario(str(p))
    assert loaded.name == "mine"
    assert loaded.obstacles == s.obstacles
    assert str(p) in loaded.source
    assert get_scenario(p) == loaded
    assert get_scenario(s) is s


def test_unknown_scenario_name() -> None:
    with pytest.raises(ConfigError, match="no-such-scenario"):
        get_scenario("no-such-scenario")


# ----------------------------------------------------------------------------------- paper tables
def test_obstacle_14_position() -> None:
    s = get_scenario("crossing-20")
    assert s.obstacles[13].position == (0.4228, 0.4157)


@pytest.mark.parametrize("behaviour_index, behaviour", [(0, "crossing"), (1, "towards"), (2, "ahead")])
def test_paper_20_tables(behaviour_index: int, behaviour: str) -> None:
    s = get_scenario(f"{behaviour}-20")
    assert len(s.obstacles) == 20
    assert s.arena_width_m == s.arena_height_m == 4.8
    assert s.robot_start == (1.0, 0.0)
    assert s.robot_heading_rad == pytest.approx(math.pi)
    assert s.goal == (-2.0, 2.0)
    assert s.time_limit_s == 150.0
    assert s.max_steps(0.15) == 1000
    assert (s.jitter_position_m, s.jitter_heading_rad) == (0.1, 0.1)
    for i, o in enumerate(s.obstacles, start=1):
        assert o.position == SPEC_POSITIONS[i]
        assert o.motion == "constant"
        assert o.radius_m == 0.0505
        sx, sy = SPEC_SIGNS[i][behaviour_index]
        assert o.velocity == pytest.approx((0.04 * sx, 0.04 * sy), abs=1e-15)


def test_some_crossing_signs_by_hand() -> None:
    obs = get_scenario("crossing-20").obstacles
    assert obs[0].velocity == (0.04, 0.04)  # 1: (+, +)
    assert obs[5].velocity == (-0.04, 0.04)  # 6: (-, +)
    assert obs[6].velocity == (0.0, -0.04)  # 7: (0, -)
    assert obs[13].velocity == (-0.04, -0.04)  # 14: (-, -)
    assert obs[17].velocity == (0.04, -0.04)  # 18: (+, -)
    assert obs[19].velocity == (0.0, 0.04)  # 20: (0, +)


def test_random_20() -> None:
    s = get_scenario("random-20")
    assert len(s.obstacles) == 20
    for i, o in enumerate(s.obstacles, start=1):
        assert o.position == SPEC_POSITIONS[i]
        assert o.motion == "random"
        assert o.speed_mps == 0.04
        assert o.redraw_s == 12.0
        assert o.distribution == "axis"


@pytest.mark.parametrize("n", [4, 8, 12])
@pytest.mark.parametrize(("label", "speed"), [("slow", 0.1), ("fast", 0.2)])
@pytest.mark.parametrize("behaviour", BEHAVIOURS)
def test_smaller_crowds(n: int, label: str, speed: float, behaviour: str) -> None:
    s = get_scenario(f"{behaviour}-{n}-{label}")
    ids = SPEC_SUBSETS[n]
    assert [o.position for o in s.obstacles] == [SPEC_POSITIONS[i] for i in ids]
    assert s.robot_start == (1.0, 0.0) and s.goal == (-2.0, 2.0) and s.arena_width_m == 4.8
    for i, o in zip(ids, s.obstacles, strict=True):
        if behaviour == "random":
            assert o.motion == "random" and o.speed_mps == speed and o.redraw_s == 2.4
            assert o.distribution == "axis"
        else:
            sx, sy = SPEC_SIGNS[i][BEHAVIOURS.index(behaviour)]
            assert o.velocity == pytest.approx((speed * sx, speed * sy), abs=1e-15)


def test_subsets_by_hand() -> None:
    assert [o.position for o in get_scenario("crossing-4-slow").obstacles] == [
        (-1.28, -0.75),
        (-0.66, -0.86),
        (-1.46, 1.29),
        (-0.48, 1.28),
    ]
    assert len(get_scenario("ahead-8-fast").obstacles) == 8
    assert len(get_scenario("towards-12-slow").obstacles) == 12


def test_training_scenarios() -> None:
    train = get_scenario("train")
    assert train.arena_width_m == train.arena_height_m == 2.8
    assert train.random_start_goal and train.min_start_goal_m == 1.5
    assert train.crowd is not None and train.crowd.count == 14
    assert train.crowd.motion == "random" and train.crowd.distribution == "polar"
    assert train.crowd.speed_mps == 0.2 and train.crowd.redraw_s == 1.4
    pt = get_scenario("paper-train")
    assert not pt.random_start_goal
    assert pt.robot_start == (1.0, -1.0) and pt.goal == (-1.0, 1.0)
    assert pt.robot_heading_rad == pytest.approx(math.pi)
    assert pt.crowd == train.crowd
    fast = get_scenario("train-fast")
    assert fast.crowd is not None and fast.crowd.distribution == "axis" and fast.crowd.speed_mps == 0.2
    empty = get_scenario("empty")
    assert empty.n_obstacles == 0


# ------------------------------------------------------------------------------- strict validation
BASE = """\
name = "t"
time_limit_s = 30.0

[arena]
width_m = 4.0
height_m = 3.0

[robot]
start = [1.0, 0.0]
heading_rad = 3.0

[goal]
position = [-1.0, 1.0]

[jitter]
position_m = 0.1
heading_rad = 0.1

[[obstacles]]
position = [0.5, 0.5]
radius_m = 0.05
motion = "constant"
velocity = [0.1, 0.0]
"""


def _write(tmp_path: Path, text: str, name: str = "bad.toml") -> Path:
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return p


def test_base_document_is_valid(tmp_path: Path) -> None:
    s = load_scenario_file(_write(tmp_path, BASE, "ok.toml"))
    assert s.arena_width_m == 4.0 and s.arena_height_m == 3.0
    assert s.obstacles[0].velocity == (0.1, 0.0)


BAD_CASES = [
    ("unknown-top", BASE.replace('name = "t"', 'name = "t"\nspeed = 1.0'), "speed"),
    ("unknown-arena", BASE.replace("height_m = 3.0", "height_m = 3.0\ndepth_m = 1.0"), "arena.depth_m"),
    ("unknown-robot", BASE.replace("heading_rad = 3.0", "heading_rad = 3.0\nspeed = 1"), "robot.speed"),
    ("unknown-obstacle", BASE + 'colour = "red"\n', "obstacles[0].colour"),
    ("unknown-table", BASE + "\n[lidar]\nn_beams = 5\n", "lidar"),
    ("type-time", BASE.replace("time_limit_s = 30.0", 'time_limit_s = "long"'), "time_limit_s"),
    ("type-width", BASE.replace("width_m = 4.0", 'width_m = "4"'), "arena.width_m"),
    ("type-bool-number", BASE.replace("heading_rad = 3.0", "heading_rad = true"), "robot.heading_rad"),
    ("type-point", BASE.replace("start = [1.0, 0.0]", "start = [1.0]"), "robot.start"),
    ("type-velocity", BASE.replace("velocity = [0.1, 0.0]", 'velocity = "fast"'), "obstacles[0].velocity"),
    ("type-arena-table", BASE.replace("[arena]\nwidth_m = 4.0\nheight_m = 3.0", "arena = 4.0"), "arena"),
    ("type-name", BASE.replace('name = "t"', "name = 3"), "name"),
    ("range-time", BASE.replace("time_limit_s = 30.0", "time_limit_s = -1.0"), "time_limit_s"),
    ("range-jitter", BASE.replace("position_m = 0.1", "position_m = 5.0"), "jitter.position_m"),
    ("range-radius", BASE.replace("radius_m = 0.05", "radius_m = 0.0"), "obstacles[0].radius_m"),
    (
        "range-velocity",
        BASE.replace("velocity = [0.1, 0.0]", "velocity = [10.0, 0.0]"),
        "obstacles[0].velocity",
    ),
    ("range-width", BASE.replace("width_m = 4.0", "width_m = 0.1"), "arena.width_m"),
    ("nan", BASE.replace("time_limit_s = 30.0", "time_limit_s = nan"), "time_limit_s"),
    (
        "outside-obstacle",
        BASE.replace("position = [0.5, 0.5]", "position = [0.5, 1.6]"),
        "obstacles[0].position",
    ),
    ("outside-robot", BASE.replace("start = [1.0, 0.0]", "start = [2.5, 0.0]"), "robot.start"),
    ("outside-goal", BASE.replace("position = [-1.0, 1.0]", "position = [-1.0, -1.6]"), "goal.position"),
    ("missing-arena", BASE.replace("[arena]\nwidth_m = 4.0\nheight_m = 3.0\n", ""), "arena"),
    ("missing-goal-position", BASE.replace("position = [-1.0, 1.0]\n", ""), "goal.position"),
    ("missing-time", BASE.replace("time_limit_s = 30.0\n", ""), "time_limit_s"),
    ("bad-motion", BASE.replace('motion = "constant"', 'motion = "teleport"'), "obstacles[0].motion"),
    ("replay-key-with-constant", BASE + "pedestrian = 3\n", "obstacles[0].pedestrian"),
    ("crowd-count", BASE + "\n[crowd]\ncount = -3\n", "crowd.count"),
    ("crowd-unknown", BASE + "\n[crowd]\ncount = 3\nfoo = 1\n", "crowd.foo"),
    (
        "wall-unknown",
        BASE + "\n[[walls]]\nstart = [0.0, 0.0]\nend = [1.0, 0.0]\nwidth = 1\n",
        "walls[0].width",
    ),
    ("wall-zero", BASE + "\n[[walls]]\nstart = [0.0, 0.0]\nend = [0.0, 0.0]\n", "walls[0]"),
    # a fixed start or goal within the robot radius (0.105 m) of a wall would collide at step 1
    ("start-on-wall", BASE + "\n[[walls]]\nstart = [1.0, -1.0]\nend = [1.0, 1.0]\n", "robot.start"),
    ("start-near-wall", BASE + "\n[[walls]]\nstart = [0.9, -1.0]\nend = [0.9, 1.0]\n", "robot.start"),
    ("goal-on-wall", BASE + "\n[[walls]]\nstart = [-2.0, 1.0]\nend = [0.0, 1.0]\n", "goal.position"),
    ("goal-near-wall-end", BASE + "\n[[walls]]\nstart = [-1.05, 1.05]\nend = [-1.5, 1.5]\n", "goal.position"),
    ("start-on-arena-wall", BASE.replace("start = [1.0, 0.0]", "start = [2.0, 0.0]"), "robot.start"),
    ("start-near-arena-wall", BASE.replace("start = [1.0, 0.0]", "start = [1.95, 0.0]"), "robot.start"),
    (
        "goal-near-arena-wall",
        BASE.replace("position = [-1.0, 1.0]", "position = [-1.0, 1.45]"),
        "goal.position",
    ),
]


@pytest.mark.parametrize(("text", "key"), [c[1:] for c in BAD_CASES], ids=[c[0] for c in BAD_CASES])
def test_bad_documents_raise_naming_key_and_file(tmp_path: Path, text: str, key: str) -> None:
    p = _write(tmp_path, text)
    with pytest.raises(ConfigError) as exc:
        load_scenario_file(p)
    message = str(exc.value)
    assert key in message
    assert str(p) in message
    assert "\n" not in message  # a one-line error
    # the same through the lookup that the env and CLI use
    with pytest.raises(ConfigError) as exc2:
        get_scenario(str(p))
    assert key in str(exc2.value) and str(p) in str(exc2.value)


def test_replay_is_a_scene_not_a_motion(tmp_path: Path) -> None:
    p = _write(tmp_path, BASE.replace('motion = "constant"', 'motion = "replay"'))
    with pytest.raises(ConfigError) as exc:
        load_scenario_file(p)
    assert "obstacles[0].motion" in str(exc.value) and str(p) in str(exc.value)


def test_start_and_goal_clear_of_walls_by_the_robot_radius(tmp_path: Path) -> None:
    wall = "\n[[walls]]\nstart = [{x}, -1.0]\nend = [{x}, 1.0]\n"
    # exactly the robot radius from an interior wall, and from the arena wall, is allowed
    ok = BASE.replace("position = [-1.0, 1.0]", "position = [-1.0, 1.395]") + wall.format(x=1.105)
    s = load_scenario_file(_write(tmp_path, ok, "ok.toml"))
    assert s.robot_start == (1.0, 0.0) and s.goal == (-1.0, 1.395)
    with pytest.raises(ConfigError, match=r"robot\.start.*walls\[0\].*0\.105"):
        load_scenario_file(_write(tmp_path, BASE + wall.format(x=1.1)))
    # the message is one line naming the file and the key
    with pytest.raises(ConfigError) as exc:
        load_scenario_file(_write(tmp_path, BASE + wall.format(x=1.0)))
    message = str(exc.value)
    assert "bad.toml" in message and "'robot.start'" in message and "\n" not in message
    # random start and goal are drawn clear of walls by the world, not checked here
    drawn = BASE.replace("start = [1.0, 0.0]\nheading_rad = 3.0", "random = true").replace(
        "position = [-1.0, 1.0]", "random = true"
    )
    assert load_scenario_file(_write(tmp_path, drawn + wall.format(x=1.0), "drawn.toml")).random_start_goal


def test_non_utf8_file_names_the_file(tmp_path: Path) -> None:
    p = tmp_path / "latin1.toml"
    p.write_bytes(BASE.replace('name = "t"', 'name = "caf\xe9"').encode("latin-1"))
    with pytest.raises(ConfigError) as exc:
        load_scenario_file(p)
    message = str(exc.value)
    assert str(p) in message and "UTF-8" in message and "\n" not in message


def test_malformed_toml(tmp_path: Path) -> None:
    p = _write(tmp_path, BASE + "\n[[obstacles]\nposition = \n")
    with pytest.raises(ConfigError) as exc:
        load_scenario_file(p)
    assert str(p) in str(exc.value)
    assert "TOML" in str(exc.value)


def test_missing_file(tmp_path: Path) -> None:
    p = tmp_path / "nowhere" / "missing.toml"
    with pytest.raises(ConfigError) as exc:
        load_scenario_file(p)
    assert str(p) in str(exc.value)
    with pytest.raises(ConfigError) as exc2:
        get_scenario(str(p))
    assert str(p) in str(exc2.value)


def test_config_error_is_a_value_error() -> None:
    assert issubclass(ConfigError, ValueError)


def test_scenario_from_dict_names_its_source() -> None:
    data = tomllib.loads(BASE)
    data["arena"]["colour"] = "blue"
    with pytest.raises(ConfigError, match=r"my-source.*arena\.colour"):
        scenario_from_dict(data, "my-source")


def test_random_start_goal_must_be_drawn_together(tmp_path: Path) -> None:
    text = BASE.replace("heading_rad = 3.0", "heading_rad = 3.0\nrandom = true")
    with pytest.raises(ConfigError, match="goal.random"):
        load_scenario_file(_write(tmp_path, text))


def test_velocity_with_random_motion_is_rejected(tmp_path: Path) -> None:
    text = BASE.replace('motion = "constant"', 'motion = "random"\nspeed_mps = 0.1')
    with pytest.raises(ConfigError, match=r"obstacles\[0\]\.velocity"):
        load_scenario_file(_write(tmp_path, text))


def test_toml_round_trip_of_a_parsed_file(tmp_path: Path) -> None:
    # a key that does not apply to the motion is rejected rather than kept and dropped on writing
    text = BASE.replace('motion = "constant"', 'motion = "constant"\nspeed_mps = 0.3')
    with pytest.raises(ConfigError, match="speed_mps"):
        load_scenario_file(_write(tmp_path, text, "bad.toml"))
    s = load_scenario_file(_write(tmp_path, BASE, "parsed.toml"))
    assert scenario_from_dict(tomllib.loads(scenario_to_toml(s))) == s


def test_jitter_and_arena_values_reach_the_record(tmp_path: Path) -> None:
    s = load_scenario_file(_write(tmp_path, BASE, "ok.toml"))
    assert (s.jitter_position_m, s.jitter_heading_rad) == (0.1, 0.1)
    assert s.robot_heading_rad == 3.0
    assert np.allclose(s.robot_start, (1.0, 0.0)) and np.allclose(s.goal, (-1.0, 1.0))


OUTSIDE = sorted((Path(__file__).parents[1] / "benchmarks" / "scenarios" / "outside").glob("*.toml"))


def test_the_outside_scenes_load_and_are_no_registered_or_validation_scenario() -> None:
    from risknav.env import CrowdNavEnv
    from risknav.sim.generator import TRAINING_REPLAYS

    assert len(OUTSIDE) == 15
    registered = set(registered_names())
    for path in OUTSIDE:
        scen = load_scenario_file(path)
        assert scen.name == f"outside-{path.stem}" and scen.name not in registered
        assert not scen.name.startswith("gen-")
        if scen.replay is not None:  # only recordings that no test replays
            assert f"ethucy/{scen.replay.path().name}" in TRAINING_REPLAYS
        env = CrowdNavEnv(scenario=scen, perception="oracle")
        obs, _ = env.reset(seed=1_000_000)
        assert np.isfinite(obs).all()
        env.close()
