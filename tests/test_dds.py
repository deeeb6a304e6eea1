"""DDS on loopback with real node processes: config/fastdds_loopback.xml (env.sh's default).

A running gqs_node binds its fixed-port sockets (discovery and data, the ports it
announces) to 127.0.0.1 only, and once it is killed with SIGKILL a client sees its
service go unready and its name leave the graph within ~1.5 s (the profile's lease)
instead of DDS's default 20 s.
"""

from __future__ import annotations

import os
import socket
import struct
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

pytest.importorskip("rclpy")
EvaluateGrasp = pytest.importorskip(
    "fourpin_msgs.srv", reason="fourpin_msgs not built: run `make setup; . ./env.sh`"
).EvaluateGrasp
ClientGraph = pytest.importorskip("fourpin_ros.processes").ClientGraph

pytestmark = pytest.mark.graph  # a real gqs_node process

ROOT = Path(__file__).resolve().parents[1]
PROFILE = ROOT / "config/fastdds_loopback.xml"
# RTPS ports are 7400 + 250 * domain + ...: domains below 100 keep them under the OS's
# ephemeral range (32768 and up on Linux), so a fixed port is never an OS-chosen one
DOMAIN = 19 + int(os.environ.get("ROS_DOMAIN_ID", "100")) % 64
GONE_WITHIN = 3.0  # s: the 1.5 s lease, with margin for a loaded machine


def udp_sockets(pid: int) -> list[tuple[str, int]]:
    """(address, port) of the IPv4 UDP sockets process ``pid`` holds (/proc/net/udp)."""
    inodes = set()
    for fd in Path(f"/proc/{pid}/fd").iterdir():
        try:
            target = os.readlink(fd)
        except OSError:     # closed meanwhile
            continue
        if target.startswith("socket:["):
            inodes.add(target[len("socket:["):-1])
    found = []
    for line in Path("/proc/net/udp").read_text().splitlines()[1:]:
        fields = line.split()
        if fields[9] in inodes:
            ip, port = fields[1].split(":")
            found.append((socket.inet_ntoa(struct.pack("<I", int(ip, 16))), int(port, 16)))
    return sorted(found)


@pytest.fixture
def graph(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[ClientGraph]:
    """A client and a gqs_node process on a private domain, with the loopback profile."""
    monkeypatch.setenv("FASTRTPS_DEFAULT_PROFILES_FILE", str(PROFILE))
    with ClientGraph.private(tmp_path, DOMAIN, "test_dds") as g:
        yield g


def test_node_binds_loopback_and_a_killed_node_is_gone_fast(graph: ClientGraph) -> None:
    child = graph.procs.start("fourpin_gqs", "gqs_node")
    client = graph.node.create_client(EvaluateGrasp, "/gqs")
    assert client.wait_for_service(timeout_sec=60.0), child.tail()
    ephemeral = int(Path("/proc/sys/net/ipv4/ip_local_port_range").read_text().split()[0])
    assert 7400 + 250 * (DOMAIN + 1) <= ephemeral
    socks = udp_sockets(child.proc.pid)
    fixed = [(ip, port) for ip, port in socks if port < ephemeral]
    assert len(fixed) >= 2, socks                 # the unicast discovery and data ports
    assert all(ip == "127.0.0.1" for ip, _ in fixed), socks
    graph.procs.kill("gqs_node")                    # SIGKILL: no goodbye to the graph
    t0 = time.monotonic()
    gone = graph.spin_until(lambda: not client.service_is_ready()
                            and "gqs_node" not in graph.node.get_node_names(), 20.0)
    took = time.monotonic() - t0
    assert gone and took < GONE_WITHIN, f"gqs_node still in the graph {took:.1f} s after SIGKILL"
