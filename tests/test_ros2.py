"""ROS 2 for real: node, bridge and a probe robot as subprocesses over Fast DDS, kept on loopback.

The pytest process itself never joins the middleware (no rclpy context here that a failed test could
leave behind); each test gets its own ``ROS_DOMAIN_ID``."""

from __future__ import annotations

import importlib.util
import itertools
import os
from collections.abc import Iterator
from pathlib import Path

import pytest

from risknav.ros.network import ros2_environment
from ros_harness import (
    Processes,
    check_demo_equals_evaluate,
    check_drive_watchdog_sigterm,
    check_malformed,
    check_missing_middleware,
    check_realtime_bridge,
)

if importlib.util.find_spec("rclpy") is None:
    pytest.skip("ROS 2 not installed: pip install -e '.[ros2]'", allow_module_level=True)

_DOMAINS = itertools.count(20 + os.getpid() % 40)  # distinct per test, and from a parallel run's


@pytest.fixture
def domain() -> int:
    return next(_DOMAINS)


@pytest.fixture
def procs(domain: int, tmp_path: Path) -> Iterator[Processes]:
    p = Processes(ros2_environment(domain), tmp_path)
    yield p
    p.stop_all()


@pytest.mark.timeout(180)
def test_node_drives_stops_on_stale_scans_and_on_sigterm(procs: Processes) -> None:
    check_drive_watchdog_sigterm(procs, "ros2")


@pytest.mark.timeout(180)
def test_malformed_scans_give_zero_and_a_warning(procs: Processes) -> None:
    check_malformed(procs, "ros2")


@pytest.mark.timeout(200)
def test_realtime_bridge_and_rate_node(procs: Processes) -> None:
    check_realtime_bridge(procs, "ros2")


@pytest.mark.timeout(360)
def test_demo_equals_in_process_evaluate(domain: int) -> None:
    check_demo_equals_evaluate("ros2", domain_id=domain)


@pytest.mark.timeout(60)
def test_missing_middleware_is_one_line_exit_2() -> None:
    check_missing_middleware("ros2", "rclpy", "risknav[ros2]")
