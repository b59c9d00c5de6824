"""ROS 1 for real: a master on 127.0.0.1 at a free port per test (in-process), node, bridge and a probe
robot as subprocesses advertising 127.0.0.1."""

from __future__ import annotations

import importlib.util
import os
import shutil
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from risknav.ros.demo import ros1_master
from risknav.ros.launch import ROS1_PACKAGE_PATH
from risknav.ros.network import ros1_environment
from ros_harness import (
    Processes,
    check_demo_equals_evaluate,
    check_drive_watchdog_sigterm,
    check_launched_node_drives,
    check_malformed,
    check_missing_middleware,
    check_realtime_bridge,
)

if importlib.util.find_spec("rospy") is None or importlib.util.find_spec("rosmaster") is None:
    pytest.skip("ROS 1 not installed: bash scripts/install-ros1.sh .venv", allow_module_level=True)


@pytest.fixture
def procs(tmp_path: Path) -> Iterator[Processes]:
    with ros1_master() as port:
        p = Processes(ros1_environment(port), tmp_path)
        try:
            yield p
        finally:
            p.stop_all()


@pytest.mark.timeout(180)
def test_node_drives_stops_on_stale_scans_and_on_sigterm(procs: Processes) -> None:
    check_drive_watchdog_sigterm(procs, "ros1")


@pytest.mark.timeout(200)
@pytest.mark.skipif(shutil.which("roslaunch") is None, reason="roslaunch not installed (install-ros1.sh)")
def test_roslaunch_file_starts_a_node_that_drives(procs: Processes) -> None:
    procs.env = dict(
        procs.env,
        ROS_PACKAGE_PATH=str(ROS1_PACKAGE_PATH),
        PATH=os.path.dirname(sys.executable) + os.pathsep + procs.env.get("PATH", ""),
    )
    check_launched_node_drives(procs, "ros1", ["roslaunch", "risknav", "node.launch", "scan_period_s:=0.15"])


@pytest.mark.timeout(180)
def test_malformed_scans_give_zero_and_a_warning(procs: Processes) -> None:
    check_malformed(procs, "ros1")


@pytest.mark.timeout(200)
def test_realtime_bridge_and_rate_node(procs: Processes) -> None:
    check_realtime_bridge(procs, "ros1")


@pytest.mark.timeout(360)
def test_demo_equals_in_process_evaluate() -> None:
    check_demo_equals_evaluate("ros1")


@pytest.mark.timeout(60)
def test_missing_middleware_is_one_line_exit_2() -> None:
    check_missing_middleware("ros1", "rospy", "install-ros1.sh")
