"""Network hygiene for every node, bridge, demo and test: nothing leaves the loopback interface.

ROS 2: the shipped Fast DDS profile (shared memory plus UDPv4 on 127.0.0.1, built-in transports off),
``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` and a domain id of the caller's choosing. ROS 1: a master on
127.0.0.1 at a port free at run time, and every node advertising 127.0.0.1.
"""

from __future__ import annotations

import os
import socket
from pathlib import Path

FASTDDS_PROFILE = Path(__file__).with_name("fastdds_loopback.xml")


def ros2_environment(domain_id: int, base: dict[str, str] | None = None) -> dict[str, str]:
    """A process environment that keeps ROS 2 on loopback, in domain ``domain_id`` (0-101)."""
    if not 0 <= domain_id <= 101:
        raise ValueError(f"ROS_DOMAIN_ID must lie in [0, 101], got {domain_id}")
    env = dict(os.environ if base is None else base)
    env.update(
        RMW_IMPLEMENTATION="rmw_fastrtps_cpp",
        FASTDDS_DEFAULT_PROFILES_FILE=str(FASTDDS_PROFILE),
        ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
        ROS_DOMAIN_ID=str(domain_id),
    )
    env.pop("ROS_STATIC_PEERS", None)
    return env


def free_port() -> int:
    """A TCP port on 127.0.0.1 that nothing listens on right now."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def ros1_environment(master_port: int, base: dict[str, str] | None = None) -> dict[str, str]:
    """A process environment for ROS 1 nodes talking to the master at ``127.0.0.1:master_port``."""
    env = dict(os.environ if base is None else base)
    env.update(ROS_MASTER_URI=f"http://127.0.0.1:{master_port}", ROS_IP="127.0.0.1", ROS_HOSTNAME="127.0.0.1")
    return env


def default_domain_id() -> int:
    """A domain id for a demo run from this process (tests pass their own, one per test)."""
    return 10 + os.getpid() % 90
