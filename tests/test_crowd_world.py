"""Crowd models inside the world (SPEC 3.6-3.7): spawning, suites, awareness, attribution, bad input."""

from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
import pytest

from risknav.cli import main
from risknav.config import ConfigError
from risknav.env.crowd_nav_env import CrowdNavEnv
from risknav.sim.collision import disc_segment_distance
from risknav.sim.crowd.waypoints import LOOP, RESPAWN, RESPAWN_ROBOT_GAP_M, STOP, WaypointPlan
from risknav.sim.scenario import load_scenario_file
from risknav.sim.scenarios import PAPER_TESTS, SOCIAL_TESTS, SUITES, V1_TESTS, get_scenario, suite
from risknav.sim.world import World

ROOM = """name = "room"
time_limit_s = 60.0
[arena]
width_m = 4.0
height_m = 4.0
[robot]
start = [0.0, 0.0]
heading_rad = 0.0
[goal]
position = [1.5, 1.5]
"""


def _write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "s.toml"
    p.write_text(text, encoding="utf-8")
    return p


def _world(scenario: object, seed: int = 0) -> World:
    w = World(get_scenario(scenario))  # type: ignore[arg-type]
    w.spawn(np.random.default_rng(seed))
    return w


# ------------------------------------------------------------------------------------------------ suites
def test_suites_hold_the_specified_scenarios() -> None:
    assert suite("paper") == PAPER_TESTS and len(PAPER_TESTS) == 4
    assert len(V1_TESTS) == 24 and all(get_scenario(n).n_obstacles in (4, 8, 12) for n in V1_TESTS)
    assert len(SUITES["social"]) >= 12
    families = (
        "frontal-single",
        "frontal-stream",
        "overtaken",
        "overtaking",
        "crossing-traffic",
        "circle-crossing",
        "corridor",
        "doorway",
        "blind-corner",
        "static-clutter",
        "group",
    )
    for f in families:
        assert f in SOCIAL_TESTS
    assert any(get_scenario(n).replay is not None for n in SOCIAL_TESTS)
    with pytest.raises(ConfigError, match="unknown suite"):
        suite("nope")


def test_social_pedestrians_are_person_sized() -> None:
    for name in SOCIAL_TESTS:
        s = get_scenario(name)
        for o in s.obstacles:
            assert 0.1 <= o.radius_m <= 0.25, name
            assert 0.0 < o.speed_mps <= 0.3, name


@pytest.mark.parametrize("name", SOCIAL_TESTS)
def test_social_scenario_spawns_clear_of_walls_and_runs(name: str) -> None:
    s = get_scenario(name)
    for seed in range(3):
        w = _world(s, seed)
        active = w.obstacle_active
        for p, r in zip(w.obstacle_positions[active], w.obstacle_radii[active], strict=True):
            assert disc_segment_distance(float(p[0]), float(p[1]), w.walls) >= r - 1e-9, name
        robot = w.robot_pose.position
        assert disc_segment_distance(float(robot[0]), float(robot[1]), w.walls) > w.robot_cfg.radius_m
        gaps = np.hypot(*(w.obstacle_positions[active] - robot).T) - w.obstacle_radii[active]
        assert gaps.size == 0 or gaps.min() > w.robot_cfg.radius_m, name
        for _ in range(5):
            w.step(0.0, 0.0)
        assert np.isfinite(w.obstacle_positions).all()


@pytest.mark.parametrize("name", ["crowd-social-force", "frontal-stream", "random-walkers", "replay-zara"])
def test_determinism_with_scan_perception(name: str) -> None:
    def run(seed: int) -> np.ndarray:
        env = CrowdNavEnv(scenario=name, perception="lidar")
        obs, _ = env.reset(seed=seed)
        out = [obs]
        rng = np.random.default_rng(0)
        for _ in range(40):
            obs, _, term, trunc, _ = env.step(rng.uniform(-1, 1, 2).astype(np.float32))
            out.append(obs)
            if term or trunc:
                break
        return np.array(out)

    a, b = run(7), run(7)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a[: min(len(a), len(run(8)))], run(8)[: len(a)])


# ----------------------------------------------------------------------------------- models in the world
def _standing_robot_case(motion: str, awareness: float) -> float:
    """A pedestrian walks at a robot standing on its line: the closest surface gap over the walk."""
    text = (
        ROOM.replace("position = [1.5, 1.5]", "position = [1.8, 1.8]")
        + f"""
[[obstacles]]
position = [-1.5, 0.02]
radius_m = 0.2
motion = "{motion}"
speed_mps = 0.2
goal = [1.5, 0.02]
robot_awareness = {awareness}
"""
    )
    import tomllib

    from risknav.sim.scenario import scenario_from_dict

    w = World(scenario_from_dict(tomllib.loads(text)))
    w.spawn(np.random.default_rng(0))
    best = np.inf
    for _ in range(150):
        w.step(0.0, 0.0)
        gap = float(np.hypot(*(w.obstacle_positions[0] - w.robot_pose.position))) - 0.2 - 0.105
        best = min(best, gap)
    return best


@pytest.mark.parametrize("motion", ["social-force", "orca"])
def test_an_aware_crowd_keeps_off_a_standing_robot_an_unaware_one_does_not(motion: str) -> None:
    assert _standing_robot_case(motion, 1.0) > 0.0
    assert _standing_robot_case(motion, 0.0) < 0.0


def test_obstacle_walking_into_a_standing_robot_is_its_fault() -> None:
    p = ROOM + "\n[[obstacles]]\nposition = [0.6, 0.0]\nvelocity = [-0.2, 0.0]\n"
    w = World(load_scenario_file(_write_tmp(p)))
    w.spawn(np.random.default_rng(0))
    for _ in range(40):
        if w.step(0.0, 0.0):
            break
    assert w.contact_index == 0 and not w.robot_at_fault


def test_robot_driving_into_a_static_disc_is_its_fault() -> None:
    p = ROOM + '\n[[obstacles]]\nposition = [0.6, 0.0]\nmotion = "static"\n'
    w = World(load_scenario_file(_write_tmp(p)))
    w.spawn(np.random.default_rng(0))
    for _ in range(40):
        if w.step(0.22, 0.0):
            break
    assert w.contact_index == 0 and w.robot_at_fault
    assert not w.obstacle_is_pedestrian[0]


def test_wall_hit_is_the_robots_fault() -> None:
    w = World(load_scenario_file(_write_tmp(ROOM)))
    w.spawn(np.random.default_rng(0))
    for _ in range(200):
        if w.step(0.22, 0.0):
            break
    assert w.contact_index == -2 and w.robot_at_fault


_TMP: list[Path] = []


def _write_tmp(text: str) -> Path:
    import tempfile

    d = Path(tempfile.mkdtemp())
    p = d / "s.toml"
    p.write_text(text, encoding="utf-8")
    _TMP.append(p)
    return p


def test_random_walk_keeps_its_speed_and_the_room() -> None:
    w = _world("random-walkers", 3)
    speeds0 = None
    for k in range(300):
        w.step(0.0, 0.0)
        assert (np.abs(w.obstacle_positions) <= 2.4 - w.obstacle_radii[:, None] + 1e-9).all()
        if k == 0:
            speeds0 = np.hypot(*w.obstacle_velocities.T)
    assert speeds0 is not None and (speeds0 > 0.09).all()


def test_mixed_size_crowd_draws_radii_in_range_without_overlap_for_reactive() -> None:
    w = _world("crowd-social-force", 1)
    assert (w.obstacle_radii >= 0.12).all() and (w.obstacle_radii <= 0.22).all()
    assert np.ptp(w.obstacle_radii) > 0.02
    p, r = w.obstacle_positions, w.obstacle_radii
    gap = np.hypot(*(p[:, None] - p[None]).transpose(2, 0, 1)) - r[:, None] - r[None]
    assert gap[~np.eye(len(r), dtype=bool)].min() > 0.0


def test_world_deepcopy_continues_identically() -> None:
    w = _world("crowd-orca-unaware", 2)
    for _ in range(5):
        w.step(0.1, 0.3)
    twin = copy.deepcopy(w)
    for _ in range(20):
        w.step(0.15, -0.2)
        twin.step(0.15, -0.2)
    np.testing.assert_array_equal(w.obstacle_positions, twin.obstacle_positions)


# ------------------------------------------------------------------------------------------- waypoints
def test_waypoint_plan_stop_loop_and_respawn() -> None:
    plan = WaypointPlan(
        [np.array([[1.0, 0.0]]), np.array([[1.0, 0.0], [0.0, 0.0]]), np.array([[1.0, 0.0]])],
        np.array([STOP, LOOP, RESPAWN]),
        np.full(3, 0.1),
    )
    starts = np.zeros((3, 2))
    plan.reset(starts)
    at_goal = np.array([[1.0, 0.0]] * 3)
    plan.advance(at_goal)
    assert plan.stopped[0] and not plan.stopped[1] and plan.waiting[2]
    assert plan.current[1] == 1
    v = plan.preferred_velocity(at_goal, np.full(3, 0.2), 0.15)
    np.testing.assert_allclose(v[0], 0.0)
    np.testing.assert_allclose(v[1], [-0.2, 0.0])
    np.testing.assert_allclose(v[2], 0.0)
    # the start is blocked by a disc: the respawn waits, then happens once it is clear
    pos = at_goal.copy()
    assert plan.respawn(pos, np.full(3, 0.1), np.array([[0.05, 0.0]]), np.array([0.1])).size == 0
    # a robot nearer the start than RESPAWN_ROBOT_GAP_M (edge to edge) holds it back too, though it
    # would leave a disc room: nobody appears right in front of the robot, walking into it
    none = np.zeros((0, 2)), np.zeros(0)
    near = np.array([0.1 + 0.1 + RESPAWN_ROBOT_GAP_M - 0.01, 0.0])
    assert plan.respawn(pos, np.full(3, 0.1), *none, robot=near, robot_radius_m=0.1).size == 0
    assert plan.waiting[2]
    far = near + [0.02, 0.0]
    assert plan.respawn(pos.copy(), np.full(3, 0.1), *none, robot=far, robot_radius_m=0.1).tolist() == [2]
    plan.waiting[2] = True  # (undo, for the checks below)
    assert plan.respawn(pos, np.full(3, 0.1), np.array([[3.0, 0.0]]), np.array([0.1])).tolist() == [2]
    np.testing.assert_allclose(pos[2], [0.0, 0.0])
    assert not plan.waiting[2]


# ------------------------------------------------------------------------------------------- bad input
BAD = [
    ("crowd-unknown-key", '\n[crowd]\ncount = 3\nmotion = "orca"\nfoo = 1\n', "crowd.foo"),
    (
        "crowd-awareness",
        '\n[crowd]\ncount = 3\nmotion = "orca"\nrobot_awareness = 1.5\n',
        "crowd.robot_awareness",
    ),
    (
        "crowd-key-for-other-motion",
        '\n[crowd]\ncount = 3\nmotion = "static"\nrobot_awareness = 0.5\n',
        "crowd.robot_awareness",
    ),
    (
        "obstacle-awareness",
        '\n[[obstacles]]\nposition = [1.0, 0.0]\nmotion = "social-force"\nspeed_mps = 0.2\n'
        "goal = [0.0, 1.0]\nrobot_awareness = -0.1\n",
        "obstacles[0].robot_awareness",
    ),
    (
        "waypoint-outside",
        '\n[[obstacles]]\nposition = [1.0, 0.0]\nmotion = "orca"\nspeed_mps = 0.2\n'
        "waypoints = [[0.0, 1.0], [5.0, 0.0]]\n",
        "obstacles[0].waypoints",
    ),
    (
        "goal-and-waypoints",
        '\n[[obstacles]]\nposition = [1.0, 0.0]\nmotion = "orca"\nspeed_mps = 0.2\ngoal = [0.0, 1.0]\n'
        "waypoints = [[0.0, 1.0]]\n",
        "obstacles[0].goal",
    ),
    (
        "bad-on-arrival",
        '\n[[obstacles]]\nposition = [1.0, 0.0]\nmotion = "orca"\nspeed_mps = 0.2\ngoal = [0.0, 1.0]\n'
        'on_arrival = "vanish"\n',
        "obstacles[0].on_arrival",
    ),
    (
        "goal-for-scripted",
        "\n[[obstacles]]\nposition = [1.0, 0.0]\nvelocity = [0.1, 0.0]\ngoal = [0.0, 1.0]\n",
        "obstacles[0].goal",
    ),
    ("replay-missing-file", '\n[replay]\nfile = "nope.txt"\n', "replay.file"),
    ("replay-unknown", '\n[replay]\nfile = "nope.txt"\nspeed = 2\n', "replay.speed"),
    ("replay-frame-rate", '\n[replay]\nfile = "nope.txt"\nframes_per_s = 0\n', "replay.frames_per_s"),
    ("radius-range", "\n[crowd]\ncount = 3\nradius_range_m = [0.3, 0.1]\n", "crowd.radius_range_m"),
]


@pytest.mark.parametrize(("text", "key"), [b[1:] for b in BAD], ids=[b[0] for b in BAD])
def test_bad_crowd_input_is_one_line_naming_file_and_key(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], text: str, key: str
) -> None:
    p = _write(tmp_path, ROOM + text)
    with pytest.raises(ConfigError) as exc:
        load_scenario_file(p)
    assert key in str(exc.value) and str(p) in str(exc.value) and "\n" not in str(exc.value)
    assert main(["evaluate", "--policy", "baseline:go-to-goal", "--scenario", str(p), "--episodes", "1"]) == 2
    err = capsys.readouterr().err
    assert key in err and len(err.strip().splitlines()) == 1


def test_replay_file_resolves_relative_to_the_toml(tmp_path: Path) -> None:
    src = get_scenario("replay-zara").replay
    assert src is not None
    (tmp_path / "scene.txt").write_bytes(src.path().read_bytes())
    p = _write(tmp_path, ROOM + '\n[replay]\nfile = "scene.txt"\nspace_scale = 0.3\nradius_m = 0.12\n')
    s = load_scenario_file(p)
    assert s.replay is not None and s.replay.path() == tmp_path / "scene.txt"
    w = World(s)
    w.spawn(np.random.default_rng(0))
    assert w.obstacle_positions.shape[0] > 0


def test_replay_frames_per_s_slows_or_speeds_the_recording(tmp_path: Path) -> None:
    """``frames_per_s`` is the recording's clock: at half ETH/UCY's 25 frames per second the same file's
    people walk half as fast, and the option survives a write and a read."""
    from risknav.sim.scenario import scenario_to_toml

    src = get_scenario("replay-zara").replay
    assert src is not None
    (tmp_path / "scene.txt").write_bytes(src.path().read_bytes())
    speeds = []
    for fps in (25.0, 12.5):
        p = _write(
            tmp_path, ROOM + f'\n[replay]\nfile = "scene.txt"\nspace_scale = 0.3\nframes_per_s = {fps}\n'
        )
        s = load_scenario_file(p)
        assert s.replay is not None and s.replay.frames_per_s == fps
        if fps != 25.0:
            assert "frames_per_s = 12.5" in scenario_to_toml(s)
        w = World(s)
        w.spawn(np.random.default_rng(0))
        seen = []
        for _ in range(40):
            w.step(0.0, 0.0)
            seen.append(np.linalg.norm(w.obstacle_velocities[w.obstacle_active], axis=1))
        speeds.append(float(np.concatenate(seen).mean()))
    assert speeds[1] == pytest.approx(speeds[0] / 2, rel=0.02)


def test_a_recording_at_an_implausible_pace_warns_once_on_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Samples numbered 0, 1, 2, ... at 2.5 Hz read at ETH/UCY's 25 frames per second walk ten times too
    fast: loading says so on one line (once), and the right ``frames_per_s`` is quiet."""
    rows = [f"{k}\t{p}\t{0.5 * k + p:.2f}\t{p * 0.8:.2f}" for p in (1, 2) for k in range(12)]
    (tmp_path / "scene.txt").write_text("\n".join(rows) + "\n")  # 0.5 m per sample: 1.25 m/s at 2.5 Hz
    p = _write(tmp_path, ROOM + '\n[replay]\nfile = "scene.txt"\nspace_scale = 0.3\n')
    load_scenario_file(p)
    load_scenario_file(p)
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "12.50 m/s" in err[0] and "frames_per_s" in err[0]
    good = _write(tmp_path, ROOM + '\n[replay]\nfile = "scene.txt"\nspace_scale = 0.3\nframes_per_s = 2.5\n')
    load_scenario_file(good)
    assert capsys.readouterr().err == ""


def test_unplaceable_crowd_is_a_config_error() -> None:
    text = ROOM.replace("width_m = 4.0\nheight_m = 4.0", "width_m = 1.0\nheight_m = 1.0")
    text = text.replace("[1.5, 1.5]", "[0.3, 0.3]") + "\n[crowd]\ncount = 5\nclearance_m = 5.0\n"
    w = World(load_scenario_file(_write_tmp(text)))
    with pytest.raises(ConfigError, match="no room"):
        w.spawn(np.random.default_rng(0))


def test_bad_replay_rows_fail_at_load_naming_both_files(tmp_path: Path) -> None:
    (tmp_path / "scene.txt").write_text("0\t1\t0.0\t0.0\n10\t1\tnan\t0.5\n", encoding="utf-8")
    p = _write(tmp_path, ROOM + '\n[replay]\nfile = "scene.txt"\n')
    with pytest.raises(ConfigError) as exc:
        load_scenario_file(p)
    text = str(exc.value)
    assert str(p) in text and "replay.file" in text and "scene.txt" in text and "\n" not in text
