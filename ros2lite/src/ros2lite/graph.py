"""The command's own hidden rclpy node and the ROS graph queries shared by the verbs."""

from __future__ import annotations

import argparse
import os
import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import TypeVar

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from rclpy.task import Future

from ros2lite.qos import adapt_to_publishers

T = TypeVar("T")

# s: without a daemon each command discovers the graph anew; on loopback Fast DDS took
# 0.3 to 3 s to report a running node's endpoints to a fresh participant.
DEFAULT_SPIN_TIME = 3.0
# s, the wait for a named node or topic to appear (it ends as soon as it does): later than
# DEFAULT_SPIN_TIME on a loaded machine (> 3 s seen while the test suite ran)
FIND_TIMEOUT = 10.0


@contextmanager
def cli_node(use_sim_time: bool = False, interruptible: bool = False) -> Iterator[Node]:
    """A hidden node (``_ros2lite_<pid>``) for one command; rclpy is shut down after.

    With ``use_sim_time`` its clock (``node.get_clock()``, its timers) follows /clock;
    it is spun until the first /clock message (FIND_TIMEOUT s at most: discovering the
    clock's publisher alone took > 3 s under load), as ros2cli's node is spun before the
    verb runs; without one the clock stays at 0, said on stderr. ``interruptible``: rclpy
    installs no signal handlers, so Ctrl-C raises KeyboardInterrupt with the context still
    up (the verb can still talk, e.g. cancel its goal).
    """
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO if interruptible else None)
    node = rclpy.create_node(
        f"_ros2lite_{os.getpid()}", start_parameter_services=False, enable_rosout=False,
        parameter_overrides=[Parameter("use_sim_time", value=use_sim_time)],
    )
    try:
        deadline = time.monotonic() + FIND_TIMEOUT
        while (use_sim_time and node.get_clock().now().nanoseconds == 0
               and time.monotonic() < deadline):
            rclpy.spin_once(node, timeout_sec=0.05)
        if use_sim_time and node.get_clock().now().nanoseconds == 0:
            print(f"no /clock within {FIND_TIMEOUT:.0f} s: simulated time stays 0",
                  file=sys.stderr)
        yield node
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def is_hidden(name: str) -> bool:
    """ROS convention: a name with a token starting with ``_`` is hidden."""
    return any(token.startswith("_") for token in name.split("/"))


def absolute(name: str) -> str:
    """A topic or service name made absolute (``chatter`` -> ``/chatter``)."""
    return name if name.startswith("/") else f"/{name}"


def poll(query: Callable[[], T], timeout: float | None, period: float = 0.05) -> T:
    """Call ``query`` until it returns something truthy or ``timeout`` s pass (None: never).

    Returns the last result (falsy on timeout). Raises ExternalShutdownException when
    rclpy is shut down meanwhile (SIGINT/SIGTERM).
    """
    deadline = None if timeout is None else time.monotonic() + timeout
    while True:
        if not rclpy.ok():
            raise ExternalShutdownException()
        result = query()
        if result or (deadline is not None and time.monotonic() >= deadline):
            return result
        time.sleep(period)


def spin_until_done(node: Node, future: Future) -> None:
    """Spin ``node`` until ``future`` is done, one ``spin_once`` at a time (rclpy 7.1's
    spin_until_future_complete slows down with every call made from one client).

    Raises ExternalShutdownException when rclpy is shut down meanwhile (SIGINT/SIGTERM).
    """
    while not future.done():
        if not rclpy.ok():
            raise ExternalShutdownException()
        rclpy.spin_once(node, timeout_sec=0.1)


def topic_types(node: Node, topic: str) -> list[str]:
    """Types currently advertised on ``topic`` (empty when the topic is unknown)."""
    return dict(node.get_topic_names_and_types()).get(topic, [])


def qualified_node_names(node: Node, include_hidden: bool) -> list[str]:
    """Fully qualified names of the nodes on the graph, one per node (a name twice when
    two nodes share it)."""
    return [f"{ns.rstrip('/')}/{name}" for name, ns in node.get_node_names_and_namespaces()
            if include_hidden or not name.startswith("_")]


def node_names(node: Node, include_hidden: bool) -> list[str]:
    """Sorted fully qualified names of the nodes on the graph."""
    return sorted(set(qualified_node_names(node, include_hidden)))


def subscription_qos(node: Node, topic: str, depth: int, reliability: str | None,
                     durability: str | None) -> QoSProfile:
    """A QoS matching the topic's publishers, as ros2cli chooses it; explicit values win.

    Reliable (transient local) only when every publisher offers it, so that the
    subscription matches all of them; reliable and volatile without publishers.
    """
    offered = [i.qos_profile for i in node.get_publishers_info_by_topic(topic)]
    qos = adapt_to_publishers(QoSProfile(depth=depth), offered)
    if reliability:
        qos.reliability = ReliabilityPolicy[reliability.upper()]
    if durability:
        qos.durability = DurabilityPolicy[durability.upper()]
    return qos


def fail(message: str) -> int:
    """Print ``message`` (ros2cli's wording for a failed verb) to stderr; returns status 1."""
    print(message, file=sys.stderr)
    return 1


def add_use_sim_time(parser: argparse.ArgumentParser) -> None:
    """ros2cli's ``-s/--use-sim-time`` option (the node's clock follows /clock)."""
    parser.add_argument("-s", "--use-sim-time", action="store_true",
                        help="Enable ROS simulation time")


def add_spin_time(parser: argparse.ArgumentParser) -> None:
    """The ``--spin-time`` option of the verbs that read the graph."""
    parser.add_argument("--spin-time", type=float, default=DEFAULT_SPIN_TIME,
                        help="Spin time in seconds to wait for discovery "
                             f"(default: {DEFAULT_SPIN_TIME})")
