"""Scan-to-cmd_vel latency through each ROS middleware: writes benchmarks/results/ros.json.

A lock-step node (``risknav ros2|ros1 node --lockstep``) and a probe robot (``python -m
risknav.ros.probe GEN latency``), two processes on loopback; the probe publishes a scan and its odometry,
waits for the command, and times it, ``STEPS`` times. The latency thus holds two middleware hops plus the
node's whole decision (perception, risk, observation, policy). A middleware that is not installed is
skipped. Usage: ``python benchmarks/bench_ros.py [STEPS]``.
"""

from __future__ import annotations

import importlib.util
import json
import platform
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

from risknav.cli import write_json
from risknav.ros.demo import ros1_master, stop_process
from risknav.ros.figures import format_latency_table, latency_summary
from risknav.ros.network import default_domain_id, ros1_environment, ros2_environment

OUT = Path("benchmarks/results/ros.json")
NODE = [sys.executable, "-c", "import sys; from risknav.cli import main; sys.exit(main())"]


def measure(generation: str, env: dict[str, str], steps: int, tmp: Path) -> list[float]:
    out = tmp / f"{generation}.json"
    node_cmd = [*NODE, generation, "node", "--policy", "pretrained:k1", "--lockstep"]
    probe_cmd = [sys.executable, "-m", "risknav.ros.probe", generation, "latency", "--steps", str(steps)]
    with (tmp / f"{generation}-node.log").open("w") as log:
        node = subprocess.Popen(node_cmd, env=env, stdout=log, stderr=subprocess.STDOUT)
    try:
        probe = subprocess.run([*probe_cmd, "--out", str(out)], env=env, timeout=900, check=False)
        record: dict[str, Any] = json.loads(out.read_text(encoding="utf-8"))
        if probe.returncode != 0:
            raise RuntimeError(f"{generation}: {record.get('error')}")
        latencies: list[float] = record["latencies_s"]
        return latencies
    finally:
        stop_process(node, grace_s=30)


def main(steps: int) -> dict[str, Any]:
    result: dict[str, Any] = {
        "what": "scan-to-cmd_vel latency, lock-step node and probe robot on loopback",
        "policy": "pretrained:k1",
        "steps": steps,
        "machine": f"{platform.machine()}, {platform.python_version()}",
        "middleware": {},
    }
    with tempfile.TemporaryDirectory(prefix="risknav-bench-ros-") as folder:
        tmp = Path(folder)
        if importlib.util.find_spec("rclpy") is not None:
            env = ros2_environment(default_domain_id())
            result["middleware"]["ros2 (Fast DDS)"] = latency_summary(measure("ros2", env, steps, tmp))
        if importlib.util.find_spec("rospy") is not None:
            with ros1_master() as port:
                summary = latency_summary(measure("ros1", ros1_environment(port), steps, tmp))
            result["middleware"]["ros1 (TCPROS)"] = summary
    return result


if __name__ == "__main__":
    result = main(int(sys.argv[1]) if len(sys.argv) > 1 else 300)
    write_json(OUT, result)
    print(format_latency_table(result))
