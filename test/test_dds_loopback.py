"""Issue 14 (4): DDS binds to the loopback interface only (hexa_runtime.dds), and the nodes
still find each other; HEXA_DDS=network is the switch."""

from __future__ import annotations

import ipaddress
import os
import socket
import struct
import subprocess
import sys
import time
from pathlib import Path

import pytest
import rclpy
from procs import stop

from hexa_runtime.dds import PROFILE, use_loopback

DOMAIN_ID = 7  # no other test uses it (they take 20..99): no foreign participant can join


def bound_addresses(pid: int) -> list[tuple[str, str, int]]:
    """(protocol, local address, port) of every UDP/TCP socket the process holds."""
    inodes = set()
    for fd in os.listdir(f"/proc/{pid}/fd"):
        try:
            link = os.readlink(f"/proc/{pid}/fd/{fd}")
        except OSError:
            continue
        if link.startswith("socket:["):
            inodes.add(link[8:-1])
    out = []
    for proto in ("udp", "udp6", "tcp", "tcp6"):
        try:
            lines = Path(f"/proc/{pid}/net/{proto}").read_text().splitlines()[1:]
        except OSError:
            continue
        for line in lines:
            f = line.split()
            if f[9] not in inodes:
                continue
            addr, port = f[1].split(":")
            raw = bytes.fromhex(addr)
            if len(raw) == 4:
                ip = socket.inet_ntop(socket.AF_INET, struct.pack("<I", int(addr, 16)))
            else:
                words = [struct.pack("<I", int(addr[i : i + 8], 16)) for i in range(0, 32, 8)]
                ip = socket.inet_ntop(socket.AF_INET6, b"".join(words))
            out.append((proto, ip, int(port, 16)))
    return out


def off_machine(pid: int) -> list[tuple[str, str, int]]:
    """The sockets bound to anything but loopback or a multicast group."""
    bad = []
    for proto, ip, port in bound_addresses(pid):
        a = ipaddress.ip_address(ip)
        if not (a.is_loopback or a.is_multicast):
            bad.append((proto, ip, port))
    return bad


def dds_groups_off_lo() -> list[str]:
    """DDS multicast groups (239.255.0.1) joined on an interface other than lo."""
    groups, dev = [], ""
    for line in Path("/proc/net/igmp").read_text().splitlines()[1:]:
        if not line.startswith("\t"):
            dev = line.split()[1]
        elif line.split()[0] == "0100FFEF" and dev != "lo":
            groups.append(dev)
    return groups


def test_use_loopback_rules() -> None:
    env: dict[str, str] = {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST", "ROS_LOCALHOST_ONLY": "1"}
    assert use_loopback(env)
    assert env == {
        "FASTRTPS_DEFAULT_PROFILES_FILE": str(PROFILE),
        "ROS_AUTOMATIC_DISCOVERY_RANGE": "SYSTEM_DEFAULT",
    }
    assert PROFILE.is_file() and "127.0.0.1" in PROFILE.read_text()
    assert not use_loopback(
        net := {"HEXA_DDS": "network", "ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET"}
    )
    assert net == {"HEXA_DDS": "network", "ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET"}
    assert not use_loopback(own := {"FASTRTPS_DEFAULT_PROFILES_FILE": "/etc/mine.xml"})
    assert own == {"FASTRTPS_DEFAULT_PROFILES_FILE": "/etc/mine.xml"}
    copy = {"FASTRTPS_DEFAULT_PROFILES_FILE": "/elsewhere/fastdds_loopback.xml",
            "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}  # fmt: skip
    assert use_loopback(copy) and copy["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "SYSTEM_DEFAULT"
    cyclone = {"RMW_IMPLEMENTATION": "rmw_cyclonedds_cpp"}
    assert not use_loopback(cyclone) and cyclone["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    off = {"ROS_AUTOMATIC_DISCOVERY_RANGE": "OFF"}
    assert use_loopback(off) and off["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "OFF"
    with pytest.raises(ValueError, match="HEXA_DDS must be 'loopback' or 'network'"):
        use_loopback({"HEXA_DDS": "lan"})


def test_nodes_bind_to_loopback_only_and_find_each_other(tmp_path: Path) -> None:
    # as a user's shell would have it, with the range the project used before
    env = dict(os.environ, ROS_DOMAIN_ID=str(DOMAIN_ID), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    env["ROS_LOG_DIR"] = str(tmp_path / "ros_log")
    procs = {}
    for name, module in (("controller", "hexa_controller.controller_node"),
                         ("ik_service", "hexa_kinematics.ik_service_node")):  # fmt: skip
        with open(tmp_path / f"{name}.out", "w") as out:
            procs[name] = subprocess.Popen(
                [sys.executable, "-m", module], stdout=out, stderr=subprocess.STDOUT, env=env
            )
    context = rclpy.Context()
    try:
        rclpy.init(context=context, domain_id=DOMAIN_ID)  # this process: conftest's use_loopback
        node = rclpy.create_node("dds_loopback_probe", context=context)
        end = time.monotonic() + 30
        while not {"controller", "ik_service"} <= set(node.get_node_names()):
            assert time.monotonic() < end, node.get_node_names()
            time.sleep(0.1)
        time.sleep(1.0)  # discovery done, data flowing: every socket is open by now
        for name, proc in procs.items():
            assert proc.poll() is None, (tmp_path / f"{name}.out").read_text()
            assert bound_addresses(proc.pid), name  # it does hold DDS sockets
            assert off_machine(proc.pid) == [], (name, bound_addresses(proc.pid))
        assert off_machine(os.getpid()) == [], bound_addresses(os.getpid())
        assert dds_groups_off_lo() == []
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)
        for proc in procs.values():
            stop(proc)
