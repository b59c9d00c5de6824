"""The ``risknav`` command: one entry point, a subcommand per job.

Every failure a user can cause (unknown scenario, malformed scenario file, missing policy, observation
size mismatch, NaN action, bad arguments) ends with one line ``risknav: error: <cause>`` on stderr and exit
code 2, never a traceback. Heavy modules load only inside the subcommand that needs them: torch only when
``train`` runs or an SB3 ``.zip`` is loaded (shipped ``.npz`` policies run on numpy). A command that needs
an extra the install lacks (``train``, ``video``, ``cluster``, ``ros2``) names the extra to install.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, NoReturn

from risknav.config import EVALUATION_SEED as EVAL_SEED
from risknav.config import VALIDATION_SEED

EXIT_ERROR = 2


class UsageError(Exception):
    """A bad command line or an unavailable subcommand (reported on one line, exit code 2)."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        raise UsageError(f"{message} (see '{self.prog} --help')")


def _positive(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got '{text}'") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {value}")
    return value


def _seed(text: str) -> int:
    """An episode seed: Gymnasium (and numpy's SeedSequence) take only non-negative integers."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a non-negative integer seed, got '{text}'") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected a non-negative integer seed, got {value}")
    return value


# optional modules -> the extra that installs them (SPEC 9: the plain install is the torch-free runtime)
EXTRAS = {
    "torch": "train",
    "stable_baselines3": "train",
    "tensorboard": "train",
    "imageio_ffmpeg": "video",
    "ray": "cluster",
    "rclpy": "ros2",
}
ROS_MODULES = ("rclpy", "sensor_msgs", "geometry_msgs", "nav_msgs", "std_msgs", "builtin_interfaces")
ROS1_HINT = (
    "'risknav ros1' needs ROS 1 (rospy), from Debian: run scripts/install-ros1.sh VENV "
    "(python3-rospy and the message packages, made visible to the virtual environment)"
)
# what a subcommand needs before it starts (checked up front, so no work is lost)
COMMAND_NEEDS = {"train": ("torch", "stable_baselines3")}


def missing_extra_message(module: str, command: str | None = None) -> str | None:
    """The one-line hint for a missing optional module, or None when no extra provides it."""
    top = module.split(".")[0]
    if command == "ros1" and top in ROS_MODULES + ("rospy", "rosmaster"):
        return ROS1_HINT
    if command == "ros2" and top in ROS_MODULES:
        top = "rclpy"  # the message packages come with the same extra
    module = top
    extra = EXTRAS.get(module)
    if extra is None:
        return None
    what = f"'risknav {command}'" if command else "this"
    return f"{what} needs {module.split('.')[0]}, from the '{extra}' extra: pip install 'risknav[{extra}]'"


def _check_extras(command: str | None) -> None:
    from importlib.util import find_spec

    for module in COMMAND_NEEDS.get(command or "", ()):
        if find_spec(module) is None:
            raise UsageError(missing_extra_message(module, command))


def _clean_json(value: Any) -> Any:
    """JSON-safe copy: non-finite floats become ``null`` (strict JSON has no NaN or Infinity)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {str(k): _clean_json(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_clean_json(v) for v in value]
    return value


def write_json(path: str | Path, data: Any) -> None:
    """Write ``data`` to ``path`` atomically (a temporary file beside it, then a rename)."""
    target = Path(path)
    text = json.dumps(_clean_json(data), indent=2, allow_nan=False) + "\n"
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent or Path("."))
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
        os.chmod(tmp, 0o644)  # mkstemp makes the file private; results are for sharing
        os.replace(tmp, target)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _check_output(path: str | None) -> None:
    """Fail before the work, not after it, when an output file cannot be written."""
    if path is not None and not (Path(path).parent or Path(".")).is_dir():
        raise FileNotFoundError(f"output folder does not exist: {Path(path).parent}")


# ------------------------------------------------------------------------------------------- commands
def _scenarios(args: argparse.Namespace, required: bool = False) -> list[str]:
    """The scenarios a command runs on: its ``--suite`` names expanded, then its ``--scenario`` list."""
    from risknav.sim.scenarios import suite

    names = [n for s in (getattr(args, "suite", None) or []) for n in suite(s)]
    names += list(getattr(args, "scenario", None) or [])
    if required and not names:
        raise UsageError("give --scenario S ... or --suite NAME (paper, v1, social)")
    return names


def cmd_scenarios(args: argparse.Namespace) -> int:
    from risknav.evaluation.tables import format_table
    from risknav.sim.scenarios import get_scenario, registered_names, suite_of, write_registered

    if args.write:
        paths = write_registered(args.write)
        print(f"wrote {len(paths)} scenario files to {args.write}")
        return 0
    rows = []
    for name in _scenarios(args) or registered_names():
        s = get_scenario(name)
        rows.append(
            [
                name,
                suite_of(name) or "-",
                s.n_obstacles if s.replay is None else "replay",
                f"{s.arena_width_m:g} x {s.arena_height_m:g} m",
                f"{s.time_limit_s:g} s",
                s.description,
            ]
        )
    print(
        format_table(
            ["name", "suite", "obstacles", "arena", "time limit", "description"], rows, align="llrlll"
        )
    )
    return 0


def cmd_evaluate(args: argparse.Namespace) -> int:
    from risknav.agents.policy import load_policy
    from risknav.evaluation.rollout import evaluate_many
    from risknav.evaluation.tables import format_results

    _check_output(args.json)
    if args.seed < EVAL_SEED:
        print(
            f"risknav: note: seeds below {EVAL_SEED} are training (< {VALIDATION_SEED}) or validation seeds",
            file=sys.stderr,
        )
    names = _scenarios(args, required=True)
    policy = load_policy(args.policy)
    results = evaluate_many(
        policy,
        names,
        args.episodes,
        args.seed,
        perception=args.perception,
        workers=args.workers,
        progress=not args.no_progress,
        max_steps=args.max_steps,
    )
    if args.json:
        write_json(args.json, results[0] if len(results) == 1 else {r["scenario"]: r for r in results})
    print(format_results(results))
    return 0


def cmd_render(args: argparse.Namespace) -> int:
    from risknav.evaluation.video import render_episode

    r = render_episode(
        args.policy,
        args.scenario,
        args.seed,
        args.out,
        perception=args.perception,
        fps=args.fps,
        max_steps=args.max_steps,
    )
    print(f"wrote {r['path']}: {r['frames']} frames, {r['outcome']} after {r['steps']} steps")
    return 0


def cmd_bench_sim(args: argparse.Namespace) -> int:
    from risknav.evaluation import benchmark as b

    _check_output(args.json)
    names = _scenarios(args)
    if args.crowd_scaling:
        scaling = b.bench_crowd_scaling(steps=args.steps)
        if args.json:
            write_json(args.json, scaling)
        print(b.format_crowd_scaling(scaling))
        return 0
    if names:
        perception = args.perception[0] if len(args.perception) == 1 else "lidar"
        results = [b.bench_scenario(n, steps=args.steps, perception=perception) for n in names]
        if args.json:
            write_json(args.json, results[0] if len(results) == 1 else {r["scenario"]: r for r in results})
        print(b.format_scenario_bench(results))
        return 0
    result = b.bench_sim(
        obstacles=args.obstacles, beams=args.beams, steps=args.steps, perception=args.perception
    )
    if args.json:
        write_json(args.json, result)
    print(b.format_bench(result))
    return 0


def cmd_bench_perception(args: argparse.Namespace) -> int:
    from risknav.evaluation.perception_bench import run_perception_benchmark

    _check_output(args.json)
    results = []
    for scenario in _scenarios(args, required=True):
        for noise, dropout in (
            ((0.0, 0.0), (args.noise_std_m, args.dropout)) if args.with_noise else ((0.0, 0.0),)
        ):
            result = run_perception_benchmark(
                scenario, episodes=args.episodes, seed=args.seed, noise_std_m=noise, dropout=dropout
            )
            results.append(result)
            print(json.dumps(_clean_json(result)))
    if args.json:
        write_json(args.json, results[0] if len(results) == 1 else results)
    from risknav.evaluation.perception_bench import format_perception_table

    print(format_perception_table(results))
    return 0


def cmd_ros(args: argparse.Namespace) -> int:
    from dataclasses import fields

    generation = args.command
    if args.ros == "demo":
        from risknav.evaluation.tables import format_results
        from risknav.ros.demo import run_demo

        _check_output(args.json)
        _import_middleware(generation)
        result = run_demo(
            generation,
            args.policy,
            args.scenario,
            args.episodes,
            args.seed,
            max_steps=args.max_steps,
            domain_id=getattr(args, "domain_id", None),
            timeout_s=args.timeout_s,
        )
        if args.json:
            write_json(args.json, result)
        print(format_results([result]))
        return 0
    transport = _import_middleware(generation)
    from risknav.ros.core import NodeSettings
    from risknav.ros.topics import EXACT_SCAN_TOPIC, Topics

    topics = Topics(args.scan_topic, args.odom_topic, args.goal_topic, args.cmd_vel_topic)
    if args.ros == "node":
        settings = NodeSettings(**{f.name: getattr(args, f.name) for f in fields(NodeSettings)})
        return int(transport.run_node(settings, topics, args.lockstep, args.exact_scan_topic))
    from risknav.ros.bridge import SimBridge

    _check_output(args.json)
    bridge = SimBridge(args.policy, args.scenario, args.episodes, args.seed, args.max_steps)
    exact = EXACT_SCAN_TOPIC if args.exact_scan else ""
    try:
        transport.run_sim(bridge, topics, args.lockstep, exact, (args.odom_frame, args.base_frame))
    except KeyboardInterrupt:
        print("risknav: bridge stopped", file=sys.stderr)
    if args.json and bridge.results:
        write_json(args.json, bridge.result())
    print(f"{len(bridge.results)} episodes: " + ", ".join(e.outcome for e in bridge.results))
    return 0


def _import_middleware(generation: str) -> Any:
    import importlib

    return importlib.import_module(f"risknav.ros.{generation}")


def _lazy(parser: argparse.ArgumentParser, module: str, add: str, run: str) -> None:
    """Attach a subcommand another module implements; an import failure is a one-line error."""
    import importlib

    try:
        mod = importlib.import_module(module)
        add_arguments: Callable[[argparse.ArgumentParser], None] = getattr(mod, add)
        runner: Callable[[argparse.Namespace], int] = getattr(mod, run)
    except (ImportError, AttributeError) as exc:
        name = exc.name if isinstance(exc, ModuleNotFoundError) else None
        hint = missing_extra_message(name, parser.prog.split()[-1]) if name else None
        raise UsageError(hint or f"'{parser.prog}' is not available: {exc}") from None
    add_arguments(parser)
    parser.set_defaults(func=runner)


# --------------------------------------------------------------------------------------------- parser
def _suite_arg(p: argparse.ArgumentParser, text: str) -> None:
    p.add_argument("--suite", nargs="+", metavar="NAME", help=f"{text}: paper, v1 or social")


def _policy_args(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--policy",
        required=True,
        help="a saved policy (.npz policy file, run folder or SB3 .zip), pretrained:NAME or baseline:NAME "
        "(baseline:go-to-goal, baseline:cp-avoid, baseline:oracle-mpc = a privileged planner that sees the "
        "true world, baseline:range-mpc = the same planner held to the laser's range, baseline:sight-mpc = "
        "held to the range with the true future of what is in it; options as baseline:cp-avoid?k=8)",
    )
    p.add_argument(
        "--perception",
        choices=("oracle", "lidar"),
        default=None,
        help="override the perception the policy was trained with",
    )
    p.add_argument(
        "--max-steps",
        type=_positive,
        default=None,
        help="cap every episode at this many steps (a capped episode is a timeout)",
    )


def _ros_parser(sub: Any, generation: str) -> None:
    from dataclasses import fields

    from risknav.ros.core import NodeSettings

    where = (
        "ROS 2 (pip install 'risknav[ros2]')" if generation == "ros2" else "ROS 1 (scripts/install-ros1.sh)"
    )
    ros = sub.add_parser(
        generation,
        help=f"the policy on a robot through {where}: node, sim bridge, demo",
        description=f"Run the policy as a {generation} node, the simulator as a stand-in robot, or both.",
    )
    rsub = ros.add_subparsers(dest="ros", required=True, metavar="WHAT")
    node = rsub.add_parser(
        "node",
        help="the robot-side node: /scan, /odom, /goal_pose in, /cmd_vel out at 1/dt",
        description="Subscribe scan, odometry and goal; publish velocity commands through the policy. "
        "Every option is also a ROS parameter of the same name (underscores), which wins when set.",
    )
    for f in fields(NodeSettings):
        default = f.default
        node.add_argument(
            "--" + f.name.replace("_", "-"), type=type(default), default=default, help=f"(default {default})"
        )
    node.add_argument(
        "--lockstep", action="store_true", help="answer each scan+odometry pair once (for the sim bridge)"
    )
    node.add_argument("--exact-scan-topic", default="", help="lock-step: float64 ranges beside /scan")
    sim = rsub.add_parser(
        "sim",
        help="the simulator as a stand-in robot: publishes /scan and /odom, steps on /cmd_vel",
        description="Publish the simulator's scans and odometry and step on /cmd_vel, in real time or "
        "lock-step (each step waits for its command); writes the evaluate JSON at the end.",
    )
    sim.add_argument("--policy", default="pretrained:k1", help="the policy whose observation settings to use")
    sim.add_argument("--scenario", required=True, help="scenario name or .toml file")
    sim.add_argument("--lockstep", action="store_true", help="wait for each command before stepping")
    sim.add_argument("--exact-scan", action="store_true", help="also publish float64 ranges (lock-step)")
    sim.add_argument("--odom-frame", default="odom")
    sim.add_argument("--base-frame", default="base_scan")
    for p in (node, sim):
        p.add_argument("--scan-topic", default="/scan")
        p.add_argument("--odom-topic", default="/odom")
        p.add_argument("--goal-topic", default="/goal_pose")
        p.add_argument("--cmd-vel-topic", default="/cmd_vel")
    demo = rsub.add_parser(
        "demo",
        help="bridge + node as two processes, lock-step episodes, the evaluate JSON",
        description="Start the bridge and the node, run seeded episodes in lock-step through the "
        "middleware and write the same JSON as 'risknav evaluate'.",
    )
    demo.add_argument("--policy", default="pretrained:k1", help="pretrained:NAME or a policy file")
    demo.add_argument("--scenario", required=True, help="scenario name or .toml file")
    demo.add_argument("--timeout-s", type=float, default=3600.0, help="give up after this long")
    if generation == "ros2":
        demo.add_argument("--domain-id", type=int, default=None, help="ROS_DOMAIN_ID (default from the pid)")
    for p in (sim, demo):
        p.add_argument("--episodes", type=_positive, default=10, help="episodes (default 10)")
        p.add_argument("--seed", type=_seed, default=EVAL_SEED, help="episode i uses seed SEED+i")
        p.add_argument("--max-steps", type=_positive, default=None, help="cap every episode")
        p.add_argument("--json", metavar="FILE", help="write the evaluate JSON here")
    ros.set_defaults(func=cmd_ros)


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The argument parser; ``command`` (the subcommand about to run) wires ``train``/``reproduce``."""
    parser = _Parser(
        prog="risknav",
        description="Risk-aware mapless crowd navigation (Anas, Ong, Malik): "
        "scenarios, training, evaluation, rendering and benchmarks.",
    )
    from importlib.metadata import version

    parser.add_argument("--version", action="version", version=f"risknav {version('risknav')}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser(
        "scenarios",
        help="list the registered scenarios",
        description="List the registered scenarios, or write them as TOML files.",
    )
    p.add_argument("--write", metavar="DIR", help="write every registered scenario as DIR/NAME.toml")
    _suite_arg(p, "list only the scenarios of these suites")
    p.set_defaults(func=cmd_scenarios)

    p = sub.add_parser(
        "evaluate",
        help="evaluate a policy on scenarios (SPEC 9 JSON)",
        description="Run seeded episodes and report success, safety and path figures with 95% intervals.",
    )
    _policy_args(p)
    p.add_argument(
        "--scenario",
        nargs="+",
        metavar="S",
        help="scenario names or .toml files (several: the JSON is keyed by scenario)",
    )
    _suite_arg(p, "run every scenario of these suites (with any --scenario given)")
    p.add_argument("--episodes", type=_positive, default=100, help="episodes per scenario (default 100)")
    p.add_argument(
        "--seed",
        type=_seed,
        default=EVAL_SEED,
        help=f"episode i uses seed SEED+i (default {EVAL_SEED}: training uses seeds below 900000 and "
        "validation 900000 onwards, so evaluation episodes are never training episodes)",
    )
    p.add_argument("--workers", type=_positive, default=1, help="worker processes (results identical)")
    p.add_argument("--json", metavar="FILE", help="write the results here (atomically)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_evaluate)

    p = sub.add_parser(
        "render",
        help="render one episode to a GIF or MP4",
        description="Render the episode of one seed to a .gif or .mp4 file.",
    )
    _policy_args(p)
    p.add_argument("--scenario", required=True, help="scenario name or .toml file")
    p.add_argument("--seed", type=_seed, default=EVAL_SEED, help=f"episode seed (default {EVAL_SEED})")
    p.add_argument("--out", required=True, help="output file, .gif or .mp4")
    p.add_argument("--fps", type=_positive, default=10, help="frames per second (default 10)")
    p.set_defaults(func=cmd_render)

    bench = sub.add_parser(
        "bench", help="throughput and accuracy benchmarks", description="Benchmarks that write JSON."
    )
    bsub = bench.add_subparsers(dest="bench", required=True, metavar="BENCH")
    p = bsub.add_parser(
        "sim",
        help="env steps/s and ray casting on one core",
        description="Env steps per second (full step) and ray casts per second on one "
        "core, for crowd sizes, beam counts and perceptions.",
    )
    p.add_argument("--json", metavar="FILE", help="write the figures here")
    p.add_argument("--steps", type=_positive, default=2000, help="timed steps per configuration")
    p.add_argument("--obstacles", type=_positive, nargs="+", default=[4, 8, 12, 20, 40])
    p.add_argument("--beams", type=_positive, nargs="+", default=[90, 360])
    p.add_argument("--perception", nargs="+", choices=("oracle", "lidar"), default=["oracle", "lidar"])
    p.add_argument(
        "--scenario",
        nargs="+",
        metavar="S",
        help="time the full step on these scenarios instead (perception: lidar unless one is given); "
        "the JSON holds steps_per_second at its top level",
    )
    _suite_arg(p, "time the full step on every scenario of these suites")
    p.add_argument(
        "--crowd-scaling",
        action="store_true",
        help="time each crowd model (social-force, orca, random-walk) with 10, 20, 40, 80 pedestrians",
    )
    p.set_defaults(func=cmd_bench_sim)
    p = bsub.add_parser(
        "perception",
        help="scan perception accuracy against ground truth",
        description="Accuracy of the scan perception (SPEC 4) on a scenario.",
    )
    p.add_argument("--scenario", nargs="+", help="scenario names or .toml files")
    _suite_arg(p, "every scenario of these suites")
    p.add_argument("--episodes", type=_positive, default=5)
    p.add_argument("--seed", type=_seed, default=10_000)
    p.add_argument("--with-noise", action="store_true", help="also run with range noise and beam dropout")
    p.add_argument("--noise-std-m", type=float, default=0.01, help="range noise sigma (default 0.01)")
    p.add_argument("--dropout", type=float, default=0.05, help="beam dropout fraction (default 0.05)")
    p.add_argument("--json", metavar="FILE", help="write the figures here (a list for several runs)")
    p.set_defaults(func=cmd_bench_perception)

    for generation in ("ros2", "ros1"):
        _ros_parser(sub, generation)

    train = sub.add_parser("train", help="train a TD3 policy", description="Train a TD3 policy.")
    reproduce = sub.add_parser(
        "reproduce",
        help="the paper's tables end to end",
        description="Reproduce the paper's tables end to end.",
    )
    select = sub.add_parser(
        "select",
        help="pick a training run's best checkpoint on validation episodes",
        description="Re-score a run's checkpoints on held-out validation seeds and keep the best.",
    )
    study = sub.add_parser(
        "study",
        help="a study: variants x seeds trained and evaluated, on Ray (SPEC 12)",
        description="Train every variant x seed of a study config, evaluate each run's policy on the "
        "study's suites, gather studies/<name>/summary.json; resumable; --report writes docs/studies.md.",
    )
    if command == "train":
        _lazy(train, "risknav.agents.train_cli", "add_train_arguments", "run_train")
    elif command == "reproduce":
        _lazy(reproduce, "risknav.evaluation.reproduce", "add_arguments", "run")
    elif command == "study":
        _lazy(study, "risknav.studies.command", "add_arguments", "run")
    elif command == "select":
        _lazy(select, "risknav.evaluation.select", "add_arguments", "run")
    return parser


def _command(argv: Sequence[str]) -> str | None:
    return next((a for a in argv if not a.startswith("-")), None)


def strip_ros_arguments(argv: Sequence[str], command: str | None) -> list[str]:
    """The arguments for our own parser: launch tools append the middleware's own (ROS 2: ``--ros-args
    ... [--]``; ROS 1: remappings such as ``__name:=risknav`` or ``scan:=/base_scan``), which rclpy and
    rospy read from ``sys.argv`` themselves."""
    if command not in ("ros1", "ros2"):
        return list(argv)
    kept: list[str] = []
    inside = False
    for a in argv:
        if inside:
            inside = a != "--"
        elif command == "ros2" and a == "--ros-args":
            inside = True
        elif not (command == "ros1" and ":=" in a and not a.startswith("-")):
            kept.append(a)
    return kept


def _fail(message: object) -> int:
    text = " ".join(str(message).split()) or "unknown error"
    print(f"risknav: error: {text}", file=sys.stderr)
    return EXIT_ERROR


def main(argv: Sequence[str] | None = None) -> int:
    args_list = list(sys.argv[1:] if argv is None else argv)
    command = _command(args_list)
    from risknav.config import ConfigError

    try:
        args = build_parser(command).parse_args(strip_ros_arguments(args_list, command))
        _check_extras(command)
        return int(args.func(args))
    except SystemExit as exc:  # --help and --version
        return exc.code if isinstance(exc.code, int) else 0
    except UsageError as exc:
        return _fail(exc)
    except ModuleNotFoundError as exc:  # an optional dependency that the plain install leaves out
        hint = missing_extra_message(exc.name or "", command)
        if hint is None:
            raise
        return _fail(hint)
    except (ConfigError, ValueError, FileNotFoundError, OSError) as exc:
        return _fail(exc)
    except KeyboardInterrupt:
        print("risknav: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
