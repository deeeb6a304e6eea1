"""``ros2 topic list|info|echo|hz|pub``."""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections import deque

import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data

from ros2lite.convert import StampSetter, fields_of, parse_yaml, set_fields, to_yaml
from ros2lite.graph import (
    FIND_TIMEOUT,
    absolute,
    add_spin_time,
    add_use_sim_time,
    cli_node,
    fail,
    is_hidden,
    poll,
    topic_types,
)
from ros2lite.interfaces import get_type
from ros2lite.qos import add_qos_arguments, choose_qos, profile_from_args


def list_(args: argparse.Namespace) -> int:
    """Print the topics of the graph, sorted (``-t``: with their types)."""
    with cli_node() as node:
        time.sleep(args.spin_time)
        topics = sorted(node.get_topic_names_and_types())
    topics = [(n, t) for n, t in topics if args.include_hidden_topics or not is_hidden(n)]
    if args.count_topics:
        print(len(topics))
        return 0
    for name, types in topics:
        print(f"{name} [{', '.join(types)}]" if args.show_types else name)
    return 0


def _message_class(node: Node, topic: str, spin_time: float, wait: bool) -> type:
    """The message class of the type found on the graph for ``topic``, as ros2cli finds it.

    After ``spin_time`` s without it ros2cli warns; then ``wait`` (hz) waits on, else
    (echo) a ValueError says the type could not be determined (after ``FIND_TIMEOUT`` s
    at least: without a daemon, discovery can take longer than ``spin_time``).
    """
    types = poll(lambda: topic_types(node, topic), spin_time if wait else
                 max(spin_time, FIND_TIMEOUT))
    if not types:
        print(f"WARNING: topic [{topic}] does not appear to be published yet", flush=True)
        if not wait:
            raise ValueError("Could not determine the type for the passed topic")
        types = poll(lambda: topic_types(node, topic), None)
    if len(types) > 1:
        raise ValueError(f"Cannot echo topic '{topic}', as it contains more than one type: "
                         f"[{', '.join(types)}]")
    return get_type(types[0], "msg")


def _field_path(cls: type, field: str | None) -> list[str]:
    """Validate ``--field a.b.c`` against the message class; returns the names."""
    if not field:
        return []
    names = field.split(".")
    value = cls()
    for i, name in enumerate(names):
        if not hasattr(value, "get_fields_and_field_types") or name not in fields_of(value):
            valid = ", ".join(fields_of(value)) if hasattr(value, "SLOT_TYPES") else "(none)"
            raise ValueError(
                f"invalid field '{'.'.join(names[: i + 1])}'; valid fields: {valid}"
            )
        value = getattr(value, name)
    return names


def echo(args: argparse.Namespace) -> int:
    """Print each message of a topic as YAML followed by ``---``."""
    topic = absolute(args.topic_name)
    truncate = None if args.full_length else args.truncate_length
    with cli_node() as node:
        if args.message_type:
            cls = get_type(args.message_type, "msg")
            # discovery of the publishers the QoS adapts to (ros2cli's spin time)
            poll(lambda: node.get_publishers_info_by_topic(topic), args.spin_time)
        else:
            cls = _message_class(node, topic, args.spin_time, wait=False)
        path = _field_path(cls, args.field)
        received = []

        def show(msg: object) -> None:
            for name in path:
                msg = getattr(msg, name)
            text = to_yaml(msg, truncate, args.no_arr, args.no_str, args.flow_style)
            sys.stdout.write(text + "---\n")
            sys.stdout.flush()
            received.append(True)

        node.create_subscription(cls, topic, show, choose_qos(node, topic, args))
        while rclpy.ok() and not (args.once and received):
            rclpy.spin_once(node, timeout_sec=0.1)
    return 0


class _Rate:
    """Receive times of a topic over a window of intervals, as ros2cli's ROSTopicHz keeps them.

    ``window`` is the number of intervals between messages (not of messages); a report
    is due once per second of the clock that stamps the messages.
    """

    def __init__(self, clock: Clock, window: int) -> None:
        self._clock = clock
        self._intervals: deque[int] = deque(maxlen=window)  # ns
        self._last = -1  # ns, receive time of the last message
        self._reported = 0  # ns, the last message's time at the last report

    def tick(self) -> None:
        """Record a message received now."""
        now = self._clock.now().nanoseconds
        if now == 0:  # simulated time not received yet, or reset to zero
            if self._intervals:
                print("time has reset, resetting counters", flush=True)
                self._intervals.clear()
            return
        if self._last < 0 or self._last > now:  # first message, or time jumped back
            self._intervals.clear()
        else:
            self._intervals.append(now - self._last)
        self._last = now

    def report(self) -> str | None:
        """ros2cli's rate block when a second passed since the last one, else None."""
        if not self._intervals:
            return None
        if not self._reported:
            self._reported = self._last
            return None
        if self._last < self._reported + 1_000_000_000:
            return None
        self._reported = self._last
        dt = [d * 1e-9 for d in self._intervals]
        mean = sum(dt) / len(dt)
        std = math.sqrt(sum((d - mean) ** 2 for d in dt) / len(dt))
        rate = 1.0 / mean if mean > 0 else 0.0
        return (f"average rate: {rate:.3f}\n\tmin: {min(dt):.3f}s max: {max(dt):.3f}s "
                f"std dev: {std:.5f}s window: {len(dt)}")


def hz(args: argparse.Namespace) -> int:
    """Print the receive rate of a topic about once a second (statistics over a window)."""
    topic = absolute(args.topic_name)
    with cli_node(args.use_sim_time) as node:
        cls = _message_class(node, topic, args.spin_time, wait=True)
        clock = Clock(clock_type=ClockType.SYSTEM_TIME) if args.use_wtime else node.get_clock()
        rate = _Rate(clock, args.window_size)
        node.create_subscription(cls, topic, lambda _raw: rate.tick(), qos_profile_sensor_data,
                                 raw=True)
        reports = 0
        while rclpy.ok() and (args.reports is None or reports < args.reports):
            rclpy.spin_once(node, timeout_sec=0.1)
            text = rate.report()
            if text:
                print(text, flush=True)
                reports += 1
    return 0


def pub(args: argparse.Namespace) -> int:
    """Publish a message built from YAML values once, N times or at a rate.

    ``header: auto`` and ``stamp: now`` values are stamped with the node's clock at
    every publish (simulated time with ``-s``).
    """
    cls = get_type(args.message_type, "msg")
    stamps: list[StampSetter] = []
    try:
        msg = set_fields(cls(), parse_yaml(args.values), stamps=stamps)
    except ValueError as exc:
        print(f"Failed to populate field: {exc}", file=sys.stderr)
        return 1
    times = 1 if args.once else args.times
    wait = args.wait_matching_subscriptions
    wait = (1 if times else 0) if wait is None else wait
    with cli_node(args.use_sim_time) as node:
        publisher = node.create_publisher(cls, absolute(args.topic_name), profile_from_args(args))
        if wait:
            print(f"Waiting for at least {wait} matching subscription(s)...", flush=True)
            poll(lambda: publisher.get_subscription_count() >= wait, None)
        print("publisher: beginning loop", flush=True)
        count = 0

        def publish() -> None:
            nonlocal count
            now = node.get_clock().now().to_msg()
            for stamp in stamps:
                stamp(now)
            count += 1
            if args.print and (count == 1 or count % args.print == 0):
                print(f"publishing #{count}: {msg!r}\n", flush=True)
            publisher.publish(msg)

        publish()
        if times != 1:
            node.create_timer(1.0 / args.rate, publish)  # the node's clock: sim time with -s
            while rclpy.ok() and not (times and count >= times):
                rclpy.spin_once(node, timeout_sec=0.1)
        time.sleep(args.keep_alive)  # let reliable delivery finish before the node goes
    return 0


def info(args: argparse.Namespace) -> int:
    """Print a topic's type and endpoint counts (``-v``: every endpoint and its QoS)."""
    topic = absolute(args.topic_name)
    with cli_node() as node:
        time.sleep(args.spin_time)
        types = topic_types(node, topic)
        if not types:
            return fail(f"Unknown topic '{topic}'")
        end = "\n\n" if args.verbose else "\n"
        print(f"Type: {types[0] if len(types) == 1 else types}", end=end)
        print(f"Publisher count: {node.count_publishers(topic)}", end=end)
        if args.verbose:
            for endpoint in node.get_publishers_info_by_topic(topic):
                print(endpoint, end=end)  # rclpy's TopicEndpointInfo text is ros2cli's
        print(f"Subscription count: {node.count_subscribers(topic)}", end=end)
        if args.verbose:
            for endpoint in node.get_subscriptions_info_by_topic(topic):
                print(endpoint, end=end)
    return 0


def _positive_int(text: str) -> int:
    """argparse type of ``hz --window``: an integer > 0."""
    value = int(text)
    if value <= 0:
        raise argparse.ArgumentTypeError("value must be a positive integer")
    return value


def _positive_float(text: str) -> float:
    """argparse type of ``pub --rate``: a number > 0 (the timer's period is its inverse)."""
    value = float(text)
    if value <= 0:
        raise argparse.ArgumentTypeError("value must be positive")
    return value


def add_parser(verbs: argparse._SubParsersAction) -> None:
    """Register ``topic`` and its sub-verbs."""
    parser = verbs.add_parser("topic", help="Various topic related sub-commands")
    sub = parser.add_subparsers(title="Commands", metavar="Call `ros2 topic <command> -h`")
    parser.set_defaults(func=lambda _a: parser.print_help() or 0)

    p = sub.add_parser("list", help="Output a list of available topics")
    p.add_argument("-t", "--show-types", action="store_true",
                   help="Additionally show the topic type")
    p.add_argument("-c", "--count-topics", action="store_true",
                   help="Only display the number of topics discovered")
    p.add_argument("-a", "--include-hidden-topics", action="store_true",
                   help="Consider hidden topics as well")
    add_spin_time(p)
    p.set_defaults(func=list_)

    p = sub.add_parser("info", help="Print information about a topic")
    p.add_argument("topic_name", help="Name of the ROS topic to get info (e.g. '/chatter')")
    p.add_argument("-v", "--verbose", action="store_true",
                   help="Prints detailed information like the node name, node namespace, "
                        "topic type, topic type hash, GUID, and QoS Profile of the publishers "
                        "and subscribers to this topic")
    add_spin_time(p)
    p.set_defaults(func=info)

    p = sub.add_parser("echo", help="Output messages from a topic")
    p.add_argument("topic_name", help="Name of the ROS topic to listen to (e.g. '/chatter')")
    p.add_argument("message_type", nargs="?", default=None,
                   help="Type of the ROS message (e.g. 'std_msgs/msg/String'); "
                        "default: the type found on the graph")
    p.add_argument("--once", action="store_true", help="Print the first message received "
                   "and then exit")
    p.add_argument("--field", default=None,
                   help="Echo a selected field of a message, e.g. 'header.stamp'")
    p.add_argument("--truncate-length", type=int, default=128,
                   help="The length to truncate arrays, bytes, and strings to (default: 128)")
    p.add_argument("--full-length", "-f", action="store_true",
                   help="Output all elements for arrays, bytes, and strings")
    p.add_argument("--no-arr", action="store_true", help="Don't print array fields")
    p.add_argument("--no-str", action="store_true", help="Don't print string fields")
    p.add_argument("--flow-style", action="store_true",
                   help="Print collections in the flow style (YAML)")
    add_qos_arguments(p, "subscribe", "sensor_data")
    add_spin_time(p)
    p.set_defaults(func=echo)

    p = sub.add_parser("hz", help="Print the average receiving rate to screen")
    p.add_argument("topic_name", help="Name of the ROS topic to listen to (e.g. '/chatter')")
    p.add_argument("--window", "-w", dest="window_size", metavar="WINDOW", type=_positive_int,
                   default=10000,
                   help="window size, in # of messages, for calculating rate (default: 10000)")
    p.add_argument("--wall-time", dest="use_wtime", action="store_true",
                   help="calculates rate using wall time which can be helpful when clock is "
                        "not published during simulation")
    p.add_argument("--reports", type=int, default=None,
                   help="Exit after this many rate reports (ros2lite; default: run until "
                        "Ctrl-C)")
    add_use_sim_time(p)
    add_spin_time(p)
    p.set_defaults(func=hz)

    p = sub.add_parser("pub", help="Publish a message to a topic")
    p.add_argument("topic_name", help="Name of the ROS topic to publish to (e.g. '/chatter')")
    p.add_argument("message_type", help="Type of the ROS message (e.g. 'std_msgs/String')")
    p.add_argument("values", nargs="?", default="{}",
                   help="Values to fill the message with in YAML format (e.g. 'data: Hello "
                        "World'), otherwise the message will be published with default "
                        "values; 'header: auto' and 'stamp: now' take the current time")
    p.add_argument("-r", "--rate", type=_positive_float, default=1.0,
                   help="Publishing rate in Hz (default: 1)")
    p.add_argument("-p", "--print", type=int, default=1,
                   help="Only print every N-th published message (default: 1; 0: never)")
    group = p.add_mutually_exclusive_group()
    group.add_argument("-1", "--once", action="store_true", help="Publish one message and exit")
    group.add_argument("-t", "--times", type=int, default=0,
                       help="Publish this number of times and then exit")
    p.add_argument("-w", "--wait-matching-subscriptions", type=int, default=None,
                   help="Wait until finding the specified number of matching subscriptions. "
                        "Defaults to 1 when using -1/--once/--times, otherwise to 0")
    p.add_argument("--keep-alive", type=float, default=0.1,
                   help="Keep publishing node alive for N seconds after the last msg "
                        "(default: 0.1)")
    add_qos_arguments(p, "publish", "default")
    add_use_sim_time(p)
    p.set_defaults(func=pub)
