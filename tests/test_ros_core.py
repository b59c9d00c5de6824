"""The robot side without ROS: scan conforming, malformed input, watchdog, and equivalence with the env."""

from __future__ import annotations

import json
import math
import os
import sys

import numpy as np
import pytest

from risknav.agents.policy import bind_policy, load_policy
from risknav.agents.shield import ShieldedPolicy
from risknav.config import LidarConfig
from risknav.env.crowd_nav_env import nominal_radius
from risknav.evaluation.rollout import make_env
from risknav.ros.core import (
    MalformedScan,
    NavigationCore,
    NodeSettings,
    ScanInput,
    Watchdog,
    conform_scan,
    quaternion_from_yaw,
    yaw_from_quaternion,
)
from risknav.ros.lockstep import GoalInput, LockstepInbox, OdomInput

pytestmark = pytest.mark.timeout(120)
LIDAR = LidarConfig()


def _msg(
    ranges: np.ndarray,
    angle_min: float = 0.0,
    inc: float | None = None,
    rmin: float = 0.105,
    rmax: float = 0.6,
) -> ScanInput:
    inc = 2 * math.pi / ranges.shape[0] if inc is None else inc
    return ScanInput(ranges, angle_min, angle_min + (ranges.shape[0] - 1) * inc, inc, rmin, rmax)


def test_policy_layout_is_kept_bit_for_bit_even_with_float32_angles() -> None:
    rng = np.random.default_rng(0)
    ranges = rng.uniform(0.11, 0.59, 360)
    inc32 = float(np.float32(2 * math.pi / 360))
    out = conform_scan(_msg(ranges, 0.0, inc32), LIDAR).scan
    assert np.array_equal(out.ranges_m, ranges)
    assert out.angle_min_rad == 0.0 and out.angle_increment_rad == 2 * math.pi / 360


def test_lds01_scan_is_clipped_and_resampled() -> None:
    # 720 beams from -pi, range 0.12-3.5 m, zeros for no return: one obstacle 0.4 m straight ahead
    n = 720
    angles = -math.pi + 2 * math.pi * np.arange(n) / n
    ranges = np.full(n, 2.0)
    ranges[np.abs(angles) < 0.05] = 0.4
    ranges[::7] = 0.0
    out = conform_scan(_msg(ranges, -math.pi, rmin=0.12, rmax=3.5), LIDAR).scan
    assert out.n_beams == 360
    assert out.ranges_m[0] == pytest.approx(0.4) and out.ranges_m[1] == pytest.approx(0.4)
    assert np.isinf(out.ranges_m[90])  # 2.0 m lies beyond the policy's 0.6 m
    assert np.all(np.isinf(out.ranges_m) | (out.ranges_m == 0.4))  # zeros read as no return


def test_clockwise_scan_is_mirrored() -> None:
    ranges = np.full(360, np.inf)
    ranges[90] = 0.3  # clockwise beam 90 points to the right (-90 degrees)
    out = conform_scan(_msg(ranges, 0.0, -2 * math.pi / 360), LIDAR).scan
    assert out.ranges_m[270] == 0.3 and np.count_nonzero(np.isfinite(out.ranges_m)) == 1


@pytest.mark.parametrize(
    ("ranges", "why"),
    [
        (np.full(360, np.nan), "NaN or negative"),
        (np.full(360, -0.3), "NaN or negative"),
        (np.full(360, np.inf), "no valid return"),
        (np.zeros(0), "empty"),
    ],
)
def test_malformed_scans_raise_with_the_reason(ranges: np.ndarray, why: str) -> None:
    with pytest.raises(MalformedScan, match=why):
        conform_scan(_msg(ranges) if ranges.size else ScanInput(ranges, 0, 1, 0.1, 0.1, 1), LIDAR)


def test_wrong_length_and_bad_angles_are_malformed() -> None:
    msg = _msg(np.full(300, 0.5))
    wrong = ScanInput(msg.ranges_m, 0.0, 2 * math.pi * 359 / 360, 2 * math.pi / 360, 0.1, 1.0)
    with pytest.raises(MalformedScan, match="wrong length"):
        conform_scan(wrong, LIDAR)
    with pytest.raises(MalformedScan, match="bad angles"):
        conform_scan(ScanInput(np.full(10, 0.5), 0.0, 1.0, 0.0, 0.1, 1.0), LIDAR)


def test_a_few_nan_beams_are_cleaned_with_a_warning() -> None:
    ranges = np.full(360, 0.5)
    ranges[:5] = np.nan
    got = conform_scan(_msg(ranges), LIDAR)
    assert got.warning is not None and "5 of 360" in got.warning
    assert np.all(np.isinf(got.scan.ranges_m[:5]))


def _core(**kw: object) -> NavigationCore:
    return NavigationCore(NodeSettings(**kw))  # type: ignore[arg-type]


def test_malformed_scan_gives_a_zero_command_and_a_warning_never_an_exception() -> None:
    core = _core()
    assert core.set_goal(1.0, 0.0, "odom") is None
    core.on_odometry(0.0, 0.0, 0.0, 0.1, 0.0, now_s=0.0)
    for bad in (np.full(360, np.nan), np.full(360, -1.0), np.full(360, np.inf), np.full(17, 0.4)):
        warning = core.on_scan(ScanInput(bad, 0.0, 2 * math.pi * 359 / 360, 2 * math.pi / 360, 0.1, 3.5), 0.0)
        assert warning is not None and warning.startswith("malformed scan")
        cmd = core.command(0.01)
        assert (cmd.v_mps, cmd.w_radps, cmd.status) == (0.0, 0.0, "malformed")


def test_watchdog_stops_when_scans_or_odometry_go_stale() -> None:
    dog = Watchdog(0.5, 0.4)
    assert dog.stale_reason(0.0) == "no scan yet"
    dog.scan_received(0.0)
    dog.odom_received(0.0)
    assert dog.stale_reason(0.39) is None
    assert "odometry stale" in str(dog.stale_reason(0.45))
    dog.odom_received(0.45)
    assert "scan stale" in str(dog.stale_reason(0.51))
    core = _core()
    core.set_goal(1.0, 0.0, "")
    core.on_scan(_msg(np.full(360, 0.5)), 0.0)
    core.on_odometry(0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    assert core.command(0.1).status == "drive"
    cmd = core.command(0.1 + 0.5 + 0.01)
    assert (cmd.v_mps, cmd.w_radps, cmd.status) == (0.0, 0.0, "stale")


def test_goal_in_another_frame_is_refused_and_arrival_stops() -> None:
    core = _core(goal_tolerance_m=0.2)
    assert "not the odom frame" in str(core.set_goal(1.0, 0.0, "map"))
    core.set_goal(0.1, 0.0, "odom")
    core.on_scan(_msg(np.full(360, 0.5)), 0.0)
    core.on_odometry(0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    cmd = core.command(0.0)
    assert cmd.status == "arrived" and cmd.v_mps == 0.0 and core.arrived


def test_yaw_round_trip() -> None:
    for theta in np.linspace(-math.pi + 1e-9, math.pi, 101):
        assert yaw_from_quaternion(*quaternion_from_yaw(float(theta))) == pytest.approx(theta, abs=1e-15)


@pytest.mark.parametrize(
    ("spec", "scenario"),
    [
        ("pretrained:k1", "crossing-20"),
        ("shield:pretrained:k1", "towards-20"),
        ("shield?route=1:pretrained:k1", "blind-corner"),  # the way round, from the node's own goal
    ],
)
def test_core_gives_the_envs_command_step_for_step(spec: str, scenario: str) -> None:
    """The same scan and odometry give the command the in-process policy gives (bit for bit), the
    safety filter's included (it reads the node's own scan, tracks and odometry)."""
    policy = load_policy(spec)
    env = make_env(policy, scenario)
    obs, _ = env.reset(seed=1_000_003)
    bind_policy(policy, env)
    # the simulated laser reaches 0.6 m only: a scan without returns is normal there (the demo does the same)
    settings = NodeSettings(obstacle_radius_m=nominal_radius(env.scenario), min_valid_returns=0)
    core = NavigationCore(settings, load_policy(spec))
    goal = env.world.goal
    core.set_goal(float(goal[0]), float(goal[1]), "odom")
    inc32 = float(np.float32(2 * math.pi / 360))
    for step in range(60):
        scan, w = env.last_scan, env.world
        assert scan is not None
        msg = ScanInput(scan.ranges_m, 0.0, 359 * inc32, inc32, 0.105, 0.6, stamp_ns=step)
        assert core.on_scan(msg, 0.0) is None
        p = w.robot_pose
        yaw = yaw_from_quaternion(*quaternion_from_yaw(p.theta))
        core.on_odometry(p.x, p.y, yaw, w.robot_v, w.robot_w, 0.0)
        cmd = core.command(0.0, check_watchdog=False)
        expected = env.action_to_command(policy.act(obs))
        assert (cmd.v_mps, cmd.w_radps) == expected, f"step {step}"
        obs, _, terminated, truncated, _ = env.step_command(cmd.v_mps, cmd.w_radps)
        if terminated or truncated:
            break
    if isinstance(policy, ShieldedPolicy):  # the filter (or the way round) did act, on both sides alike
        assert isinstance(core.policy, ShieldedPolicy)
        assert core.policy.shield.interventions == policy.shield.interventions
        if policy.route is None:
            assert policy.shield.interventions > 0
        else:
            assert core.policy.route is not None
            assert policy.route.detours > 0 and core.policy.route.detours == policy.route.detours


def test_lockstep_inbox_pairs_by_order_and_waits_for_the_episode_goal() -> None:
    inbox = LockstepInbox(exact_ranges=True)
    exact = np.full(360, 0.1 + 1e-12)
    scan = _msg(exact.astype(np.float32).astype(np.float64))
    inbox.scans.append(scan)
    inbox.odoms.append(OdomInput(0, 0, 0, 0, 0))
    inbox.exacts.append(exact)
    assert inbox.next_step() is None  # a first step needs its goal
    inbox.goals.append(GoalInput(1.0, 0.0, "odom"))
    step = inbox.next_step()
    assert step is not None and step.goal is not None and step.warning is None
    assert np.array_equal(step.scan.ranges_m, exact)  # the exact ranges replace the float32 ones
    inbox.scans.append(ScanInput(scan.ranges_m, 0, scan.angle_max_rad, scan.angle_increment_rad, 0.1, 0.6, 5))
    inbox.odoms.append(OdomInput(0, 0, 0, 0, 0, 5))
    inbox.exacts.append(np.full(360, 0.3))  # does not round to the scan: refused with a warning
    step = inbox.next_step()
    assert step is not None and step.goal is None and "do not round" in str(step.warning)


def test_warm_up_leaves_the_core_as_it_was() -> None:
    """A warmed-up core gives exactly the commands of a cold one (the warm-up uses its own perception)."""
    settings = NodeSettings()
    cold, warm = NavigationCore(settings), NavigationCore(settings)
    warm.warm_up()
    from risknav.sim.lidar import cast_rays

    angles = 2 * np.pi * np.arange(360) / 360
    for core in (cold, warm):
        core.set_goal(2.0, 0.5, "odom")
    for i in range(6):
        # a 0.1 m disc drifting ahead of the robot, seen from the odometry pose below
        disc = np.array([[0.45 + 0.01 * i, 0.1, 0.1]])
        ranges = cast_rays(0.02 * i, 0.0, 0.01 * i, angles, np.zeros((0, 4)), disc, 0.6)
        for core in (cold, warm):
            core.on_scan(_msg(ranges), 0.15 * i)
            core.on_odometry(0.02 * i, 0.0, 0.01 * i, 0.1, 0.05, 0.15 * i)
        assert cold.command(0.15 * i) == warm.command(0.15 * i)
    assert len(cold.tracks) > 0
    assert np.array_equal(cold.tracks.positions_world, warm.tracks.positions_world)


def test_ros_figures_in_the_doc_match_the_json() -> None:
    from pathlib import Path

    from risknav.ros.figures import format_demo_table, format_latency_table

    root = Path(__file__).resolve().parents[1]
    doc = (root / "docs" / "ros.md").read_text(encoding="utf-8")
    assert format_demo_table(root / "benchmarks" / "results" / "ros_demo") in doc
    latency = json.loads((root / "benchmarks" / "results" / "ros.json").read_text(encoding="utf-8"))
    assert format_latency_table(latency) in doc


def test_latency_summary() -> None:
    from risknav.ros.figures import latency_summary

    s = latency_summary([0.001 * i for i in range(1, 101)])
    assert (s["median_ms"], s["p95_ms"], s["max_ms"], s["n"]) == pytest.approx((50.0, 95.0, 100.0, 100))
    with pytest.raises(ValueError):
        latency_summary([])


def test_inet_sockets_reads_what_a_process_bound() -> None:
    import os
    import socket

    from risknav.ros.network import inet_sockets, off_loopback

    with (
        socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as lo,
        socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as anywhere,
        socket.socket(socket.AF_INET6, socket.SOCK_STREAM) as lo6,
    ):
        lo.bind(("127.0.0.1", 0))
        anywhere.bind(("0.0.0.0", 0))
        lo6.bind(("::1", 0))
        lo6.listen()
        mine = inet_sockets(os.getpid())
        assert ("udp", "127.0.0.1", lo.getsockname()[1]) in mine
        assert ("tcp6", "::1", lo6.getsockname()[1]) in mine
        assert off_loopback(mine) == [("udp", "0.0.0.0", anywhere.getsockname()[1])]


def test_ros_arguments_are_left_to_the_middleware() -> None:
    from risknav.cli import strip_ros_arguments

    ros2 = ["ros2", "node", "--policy", "p", "--ros-args", "-r", "__node:=x", "-p", "a:=1", "--"]
    ros2 += ["--seed", "3"]
    assert strip_ros_arguments(ros2, "ros2") == ["ros2", "node", "--policy", "p", "--seed", "3"]
    ros1 = ["ros1", "node", "__name:=risknav_node", "__log:=/tmp/l.log", "/scan:=/base_scan", "--x", "a:=b"]
    assert strip_ros_arguments(ros1, "ros1") == ["ros1", "node", "--x"]
    assert strip_ros_arguments(["evaluate", "a:=b"], "evaluate") == ["evaluate", "a:=b"]


class _Recorded:
    """Stands in for a ``launch`` class: keeps what the launch file passed it."""

    def __init__(self, *args: object, **kwargs: object) -> None:
        self.args, self.kwargs = args, kwargs


def test_ros2_launch_file_builds_a_command_the_cli_accepts(monkeypatch: pytest.MonkeyPatch) -> None:
    """No wheel of ROS 2's ``launch`` exists, so the file runs against recording stand-ins: its command,
    with each launch argument at its default, must be the node command and parse."""
    import runpy
    import types

    from risknav.cli import build_parser
    from risknav.ros.launch import LAUNCH_ARGUMENTS, ROS2_LAUNCH_FILE, node_command

    for name, attrs in {
        "launch": ["LaunchDescription"],
        "launch.actions": ["DeclareLaunchArgument", "ExecuteProcess"],
        "launch.substitutions": ["LaunchConfiguration"],
    }.items():
        module = types.ModuleType(name)
        for attr in attrs:
            setattr(module, attr, type(attr, (_Recorded,), {}))
        monkeypatch.setitem(sys.modules, name, module)
    description = runpy.run_path(str(ROS2_LAUNCH_FILE))["generate_launch_description"]()
    *declared, process = description.args[0]
    defaults = {d.args[0]: d.kwargs["default_value"] for d in declared}
    assert defaults == {k: v for k, (v, _) in LAUNCH_ARGUMENTS.items()}
    cmd = [defaults[c.args[0]] if isinstance(c, _Recorded) else c for c in process.kwargs["cmd"]]
    assert cmd == node_command("ros2", {})
    args = build_parser("ros2").parse_args(cmd[1:])
    got = (args.ros, args.policy, args.scan_period_s, args.cmd_vel_topic)
    assert got == ("node", "pretrained:k1", 0.2, "/cmd_vel")


def test_ros1_launch_file_declares_the_same_arguments_and_real_parameters() -> None:
    import xml.etree.ElementTree as ET
    from dataclasses import fields

    from risknav.ros.core import NodeSettings
    from risknav.ros.launch import LAUNCH_ARGUMENTS, ROS1_LAUNCH_FILE, ROS1_PACKAGE_PATH

    root = ET.parse(ROS1_LAUNCH_FILE).getroot()
    assert {a.get("name"): a.get("default") for a in root.iter("arg")} == {
        k: v for k, (v, _) in LAUNCH_ARGUMENTS.items()
    }
    node = root.find("node")
    assert node is not None and node.get("pkg") == "risknav"
    script = ROS1_PACKAGE_PATH / "risknav" / "scripts" / str(node.get("type"))
    assert script.is_file() and os.access(script, os.X_OK)
    settings = {f.name for f in fields(NodeSettings)}
    params = {p.get("name") for p in node.iter("param")}
    remapped = {r.get("from") for r in node.iter("remap")}
    assert params <= settings and remapped == {"/scan", "/odom", "/goal_pose", "/cmd_vel"}
    assert params | {n for n in LAUNCH_ARGUMENTS if n.endswith("_topic")} == set(LAUNCH_ARGUMENTS)


def test_the_node_logic_runs_without_torch() -> None:
    """What a robot runs (``risknav ros1|ros2 node`` minus the middleware) imports no torch: a subprocess
    where importing torch fails loads the shipped policy and answers a scan with a command."""
    import subprocess

    code = """
import math, sys
for name in ("torch", "stable_baselines3", "tensorboard"):
    sys.modules[name] = None  # importing any of them now raises ImportError
import numpy as np
from risknav.ros.core import NavigationCore, NodeSettings
from risknav.ros.core import ScanInput
core = NavigationCore(NodeSettings(policy="pretrained:crowd", min_valid_returns=0))
core.set_goal(1.0, 0.0, "odom")
inc = 2 * math.pi / 360
core.on_scan(ScanInput(np.full(360, np.inf), 0.0, 359 * inc, inc, 0.12, 3.5, stamp_ns=1), 0.0)
core.on_odometry(0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
cmd = core.command(0.0, check_watchdog=False)
assert cmd.v_mps > 0.0, cmd
print("torch-free", cmd.v_mps, cmd.w_radps)
"""
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and "torch-free" in r.stdout, r.stderr
