"""What tests/test_ros2.py and tests/test_ros1.py share: every ROS participant is a subprocess (the node,
the bridge, a probe robot from :mod:`risknav.ros.probe`), so the pytest process never joins the
middleware; each test's processes are stopped by pid (SIGTERM, then SIGKILL) when it ends, pass or fail."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from risknav.config import EVALUATION_SEED, RobotConfig
from risknav.evaluation.rollout import evaluate
from risknav.ros.demo import run_demo, stop_process
from risknav.ros.network import inet_sockets, off_loopback

SCAN_TIMEOUT_S = 0.5
PERIOD_S = RobotConfig().dt_s
NODE_ARGS = ["node", "--policy", "pretrained:k1", "--scan-timeout-s", str(SCAN_TIMEOUT_S)]
RISKNAV = [sys.executable, "-c", "import sys; from risknav.cli import main; sys.exit(main())"]


class Processes:
    """The subprocesses of one test, each logging to ``tmp/NAME.log``."""

    def __init__(self, env: dict[str, str], tmp: Path) -> None:
        self.env, self.tmp = env, tmp
        self.procs: dict[str, subprocess.Popen[bytes]] = {}

    def start(self, name: str, cmd: list[str]) -> subprocess.Popen[bytes]:
        with (self.tmp / f"{name}.log").open("w") as log:
            proc = subprocess.Popen(cmd, env=self.env, stdout=log, stderr=subprocess.STDOUT)
        self.procs[name] = proc
        return proc

    def log(self, name: str) -> str:
        return (self.tmp / f"{name}.log").read_text(encoding="utf-8", errors="replace")

    def wait(self, name: str, timeout_s: float) -> int:
        try:
            return self.procs[name].wait(timeout_s)
        except subprocess.TimeoutExpired:
            raise AssertionError(f"{name} still running after {timeout_s:g} s: {self.log(name)}") from None

    def stop_all(self) -> None:
        for proc in self.procs.values():
            stop_process(proc)


def start_probe(procs: Processes, generation: str, mode: str, *extra: str) -> Path:
    out = procs.tmp / f"probe-{mode}.json"
    procs.start(
        "probe", [sys.executable, "-m", "risknav.ros.probe", generation, mode, "--out", str(out), *extra]
    )
    return out


def probe_record(procs: Processes, out: Path, timeout_s: float) -> dict[str, Any]:
    rc = procs.wait("probe", timeout_s)
    record: dict[str, Any] = json.loads(out.read_text(encoding="utf-8"))
    assert rc == 0 and "error" not in record, (record.get("error"), procs.log("probe"), procs.log("node"))
    return record


def drive_until_moving_again(procs: Processes, generation: str) -> Path:
    """Start the probe robot in ``drive`` mode against the running ``node`` (scans stop for 2 s midway)
    and wait until it reports moving again after they resumed; returns the probe's record file."""
    marker = procs.tmp / "moving-again"
    out = start_probe(procs, generation, "drive", "--marker", str(marker), "--stale-s", "2")
    deadline = time.monotonic() + 150
    while not marker.exists():
        assert procs.procs["node"].poll() is None, procs.log("node")
        assert procs.procs["probe"].poll() is None, (procs.log("probe"), procs.log("node"))
        assert time.monotonic() < deadline, ("the robot never drove again", procs.log("node"))
        time.sleep(0.1)
    return out


def check_drive_watchdog_sigterm(procs: Processes, generation: str) -> None:
    """Drives; every socket of the node and the probe is on loopback; a zero within two periods of the scans
    going stale, zeros until they resume; drives again; SIGTERM: exit 0 and a last zero."""
    node = procs.start("node", [*RISKNAV, generation, *NODE_ARGS])
    out = drive_until_moving_again(procs, generation)
    for name in ("node", "probe"):  # both are talking through the middleware now
        sockets = inet_sockets(procs.procs[name].pid)
        assert sockets and not off_loopback(sockets), (name, sockets)
    assert stop_process(node, grace_s=30) == 0, procs.log("node")  # exiting takes seconds when loaded
    rec = probe_record(procs, out, 60)
    commands = [tuple(c) for c in rec["commands"]]
    assert any(v > 0 for t, v, _ in commands if rec["moving_s"] - 1 < t <= rec["moving_s"])
    last_scan_s, resumed_s = rec["last_scan_s"], rec["scans_resumed_s"]
    stale = [(t - last_scan_s, v, w) for t, v, w in commands if last_scan_s < t < resumed_s]
    first_zero_s = next(t for t, v, w in stale if v == 0.0 and w == 0.0)
    assert first_zero_s <= SCAN_TIMEOUT_S + 2 * PERIOD_S, stale
    assert all(v == 0.0 and w == 0.0 for t, v, w in stale if t >= first_zero_s), stale
    assert rec["node_gone_s"] is not None
    assert commands[-1][1:] == (0.0, 0.0), commands[-5:]
    assert any(v > 0 for t, v, _ in commands if t > rec["scans_resumed_s"])
    assert "scan stale" in procs.log("node")


def check_launched_node_drives(procs: Processes, generation: str, launcher: list[str]) -> None:
    """The node started by a launch tool: it drives the probe robot, and stops it when the launcher is
    stopped (SIGTERM to the launcher, which passes it on)."""
    launched = procs.start("node", launcher)
    out = drive_until_moving_again(procs, generation)
    stop_process(launched, grace_s=30)
    rec = probe_record(procs, out, 60)
    commands = [tuple(c) for c in rec["commands"]]
    assert any(v > 0 for t, v, _ in commands if t > rec["scans_resumed_s"]), procs.log("node")
    assert commands[-1][1:] == (0.0, 0.0), (commands[-5:], procs.log("node"))


def check_realtime_bridge(procs: Processes, generation: str) -> None:
    """The bridge in real time (a step every dt with the latest command, no lock-step) and the node in
    rate mode, as on a robot: the episode runs through the middleware, the robot follows the node's
    commands (it moves toward the goal) and the bridge writes the evaluate JSON."""
    node = procs.start("node", [*RISKNAV, generation, *NODE_ARGS, "--min-valid-returns", "0"])
    out = procs.tmp / "realtime.json"
    sim = [*RISKNAV, generation, "sim", "--scenario", "crossing-20", "--episodes", "1", "--max-steps", "60"]
    procs.start("sim", [*sim, "--seed", str(EVALUATION_SEED), "--json", str(out)])
    assert procs.wait("sim", 150) == 0, (procs.log("sim"), procs.log("node"))
    assert node.poll() is None, procs.log("node")
    result = json.loads(out.read_text(encoding="utf-8"))
    (episode,) = result["per_episode"]
    assert episode["steps"] >= 10 and result["path_length_m"] > 0.1, (episode, procs.log("node"))


def check_malformed(procs: Processes, generation: str) -> None:
    """Each malformed kind: zero commands (after the first, which may answer the last good scan), a
    warning naming it, the node alive; good scans then drive it again."""
    node = procs.start("node", [*RISKNAV, generation, *NODE_ARGS])
    out = start_probe(procs, generation, "malformed")
    rec = probe_record(procs, out, 150)
    assert node.poll() is None, "the node died on a malformed scan"
    for kind, (start, end) in rec["windows"].items():
        during = [(v, w) for t, v, w in rec["commands"] if start < t <= end]
        assert len(during) >= 2 and all(c == (0.0, 0.0) for c in during[1:]), (kind, during)
    stop_process(node)
    text = procs.log("node")
    assert "malformed scan" in text and "NaN or negative" in text, text
    assert "no valid return" in text and "wrong length" in text, text


def check_demo_equals_evaluate(generation: str, **kwargs: Any) -> None:
    """Two seeds through the middleware (one demo run: bridge and node start once) and in-process:
    identical episodes, every metric."""
    seed = EVALUATION_SEED
    through_ros = run_demo(generation, "pretrained:k1", "crossing-20", 2, seed, timeout_s=240, **kwargs)
    in_process = evaluate("pretrained:k1", "crossing-20", 2, seed, progress=False)
    assert [e["seed"] for e in through_ros["per_episode"]] == [seed, seed + 1]
    assert through_ros["per_episode"] == in_process["per_episode"], through_ros["per_episode"]


def check_missing_middleware(generation: str, module: str, hint: str) -> None:
    code = f"import sys; sys.modules[{module!r}] = None; from risknav.cli import main; sys.exit(main())"
    r = subprocess.run([sys.executable, "-c", code, generation, "node"], capture_output=True, text=True)
    assert r.returncode == 2
    assert r.stderr.strip().count("\n") == 0 and hint in r.stderr, r.stderr
