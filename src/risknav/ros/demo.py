"""``risknav ros2 demo`` / ``ros1 demo``: the bridge and the node as two processes, lock-step episodes
through the real middleware, the ``risknav evaluate`` JSON at the end.

Both children get a loopback-only environment (:mod:`risknav.ros.network`); ROS 1 also gets a master on
a free 127.0.0.1 port, started here. Children are stopped by process id: SIGTERM, then SIGKILL.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from risknav.env.crowd_nav_env import nominal_radius
from risknav.ros.network import default_domain_id, free_port, ros1_environment, ros2_environment
from risknav.ros.topics import EXACT_SCAN_TOPIC
from risknav.sim.scenarios import get_scenario


def stop_process(proc: subprocess.Popen[Any], grace_s: float = 5.0) -> int:
    """SIGTERM, wait up to ``grace_s``, then SIGKILL; returns the exit code."""
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(grace_s)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    return int(proc.returncode)


# the master runs in a process of its own: its XML-RPC threads outlive ``Master.stop()`` and kept a
# pytest process that hosted one from exiting
_MASTER = """
import signal, sys, time
import rosmaster.master
master = rosmaster.master.Master(int(sys.argv[1]))
master.start()
signal.signal(signal.SIGTERM, lambda *_: sys.exit(0))
while True:
    time.sleep(3600)
"""


def _port_open(port: int) -> bool:
    import socket

    with socket.socket() as s:
        s.settimeout(0.5)
        return s.connect_ex(("127.0.0.1", port)) == 0


@contextmanager
def ros1_master(port: int | None = None, timeout_s: float = 60.0) -> Iterator[int]:
    """A ROS 1 master on 127.0.0.1 (a free port unless given) in a child process, for the block."""
    port = port or free_port()
    proc = subprocess.Popen([sys.executable, "-c", _MASTER, str(port)], env=ros1_environment(port))
    try:
        deadline = time.monotonic() + timeout_s
        while not _port_open(port):
            if proc.poll() is not None:
                raise RuntimeError(f"the ROS 1 master exited with code {proc.returncode} before it listened")
            if time.monotonic() > deadline:
                raise TimeoutError(
                    f"the ROS 1 master did not listen on 127.0.0.1:{port} within {timeout_s} s"
                )
            time.sleep(0.1)
        yield port
    finally:
        stop_process(proc)


def _command(generation: str, *args: str) -> list[str]:
    return [
        sys.executable,
        "-c",
        "import sys; from risknav.cli import main; sys.exit(main())",
        generation,
        *args,
    ]


def run_demo(
    generation: str,
    policy: str,
    scenario: str,
    episodes: int,
    seed: int,
    max_steps: int | None = None,
    domain_id: int | None = None,
    timeout_s: float = 3600.0,
    log_dir: Path | None = None,
) -> dict[str, Any]:
    """Run the episodes through ROS (``generation`` "ros2" or "ros1") and return the evaluate JSON."""
    radius = nominal_radius(get_scenario(scenario))  # the perception prior in-process evaluation uses
    node_args = ["node", "--policy", policy, "--lockstep", "--exact-scan-topic", EXACT_SCAN_TOPIC]
    node_args += ["--obstacle-radius-m", repr(radius), "--min-valid-returns", "0"]
    with tempfile.TemporaryDirectory(prefix="risknav-demo-") as tmp:
        out = Path(tmp) / "result.json"
        sim_args = ["sim", "--policy", policy, "--scenario", scenario, "--episodes", str(episodes)]
        sim_args += ["--seed", str(seed), "--lockstep", "--exact-scan", "--json", str(out)]
        if max_steps is not None:
            sim_args += ["--max-steps", str(max_steps)]
        logs = Path(log_dir or tmp)
        if generation == "ros2":
            env = ros2_environment(default_domain_id() if domain_id is None else domain_id)
            _run_pair(_command("ros2", *node_args), _command("ros2", *sim_args), env, timeout_s, logs)
        else:
            with ros1_master() as port:
                env = ros1_environment(port)
                _run_pair(_command("ros1", *node_args), _command("ros1", *sim_args), env, timeout_s, logs)
        result: dict[str, Any] = json.loads(out.read_text(encoding="utf-8"))
    return result


def _run_pair(
    node_cmd: list[str], sim_cmd: list[str], env: dict[str, str], timeout_s: float, logs: Path
) -> None:
    with (logs / "node.log").open("w") as node_log, (logs / "sim.log").open("w") as sim_log:
        node = subprocess.Popen(node_cmd, env=env, stdout=node_log, stderr=subprocess.STDOUT)
        try:
            sim = subprocess.Popen(sim_cmd, env=env, stdout=sim_log, stderr=subprocess.STDOUT)
            try:
                deadline = time.monotonic() + timeout_s
                while sim.poll() is None:
                    if node.poll() is not None:
                        raise RuntimeError(f"the node exited ({node.returncode}): {_tail(logs / 'node.log')}")
                    if time.monotonic() > deadline:
                        raise TimeoutError(f"the demo took longer than {timeout_s:g} s")
                    time.sleep(0.05)
            finally:
                stop_process(sim)
        finally:
            stop_process(node)
    if sim.returncode != 0:
        raise RuntimeError(f"the bridge failed ({sim.returncode}): {_tail(logs / 'sim.log')}")


def _tail(path: Path) -> str:
    lines = path.read_text(encoding="utf-8", errors="replace").strip().splitlines()
    return lines[-1] if lines else "(no output)"
