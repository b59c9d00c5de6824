"""Network hygiene for every node, bridge, demo and test: nothing leaves the loopback interface.

ROS 2: the shipped Fast DDS profile (shared memory plus UDPv4 on 127.0.0.1, built-in transports off),
``ROS_AUTOMATIC_DISCOVERY_RANGE=SYSTEM_DEFAULT`` so that the profile alone decides (``LOCALHOST`` makes
rmw_fastrtps add a UDP transport of its own, with sockets on 0.0.0.0 and on every interface), and a domain
id of the caller's choosing. ROS 1: a master on 127.0.0.1 at a port free at run time, and every node
advertising 127.0.0.1. ``inet_sockets`` and ``off_loopback`` let tests check what a process bound.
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
        ROS_AUTOMATIC_DISCOVERY_RANGE="SYSTEM_DEFAULT",  # LOCALHOST adds an unrestricted UDP transport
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


def _proc_inet_table(pid: int, name: str) -> dict[int, tuple[str, str, int]]:
    """socket inode -> local address, from ``/proc/PID/net/NAME`` (udp, tcp, udp6, tcp6)."""
    table: dict[int, tuple[str, str, int]] = {}
    try:
        lines = Path(f"/proc/{pid}/net/{name}").read_text(encoding="ascii").splitlines()[1:]
    except OSError:
        return table
    for line in lines:
        fields = line.split()
        if len(fields) < 10:
            continue
        addr_hex, _, port_hex = fields[1].partition(":")
        raw = bytes.fromhex(addr_hex)
        if len(raw) == 4:
            host = socket.inet_ntop(socket.AF_INET, raw[::-1])
        else:  # four little-endian 32-bit words
            words = b"".join(raw[i : i + 4][::-1] for i in range(0, 16, 4))
            host = socket.inet_ntop(socket.AF_INET6, words)
        table[int(fields[9])] = (name, host, int(port_hex, 16))
    return table


def inet_sockets(pid: int) -> list[tuple[str, str, int]]:
    """Every IPv4/IPv6 socket process ``pid`` holds, as (``udp``/``tcp``/``udp6``/``tcp6``, local host,
    local port), read from Linux's ``/proc``."""
    inodes = set()
    for fd in Path(f"/proc/{pid}/fd").iterdir():
        try:
            target = os.readlink(fd)
        except OSError:
            continue
        if target.startswith("socket:["):
            inodes.add(int(target[8:-1]))
    found: dict[int, tuple[str, str, int]] = {}
    for name in ("udp", "tcp", "udp6", "tcp6"):
        found.update({i: a for i, a in _proc_inet_table(pid, name).items() if i in inodes})
    return sorted(found.values())


def off_loopback(sockets: list[tuple[str, str, int]]) -> list[tuple[str, str, int]]:
    """The sockets among ``inet_sockets``' that are bound to anything but 127.0.0.1 or ::1."""
    return [s for s in sockets if s[1] not in ("127.0.0.1", "::1")]
