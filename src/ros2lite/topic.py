"""``ros2 topic list|echo|hz|pub``."""

from __future__ import annotations

import argparse
import sys
import time
from collections import deque

import numpy as np
import rclpy
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from ros2lite.convert import fields_of, parse_yaml, set_fields, to_yaml
from ros2lite.graph import (
    absolute,
    add_spin_time,
    cli_node,
    is_hidden,
    poll,
    subscription_qos,
    topic_types,
)
from ros2lite.interfaces import get_type

_RELIABILITY = ("reliable", "best_effort")
_DURABILITY = ("volatile", "transient_local")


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


def _message_class(node: Node, topic: str, type_name: str | None, spin_time: float) -> type:
    """The message class of ``topic``: the given type, or the one found on the graph."""
    if type_name:
        return get_type(type_name, "msg")
    types = poll(lambda: topic_types(node, topic), spin_time)
    if not types:
        print(f"WARNING: topic [{topic}] does not appear to be published yet", file=sys.stderr)
        types = poll(lambda: topic_types(node, topic), None)
    if len(types) > 1:
        raise ValueError(f"topic '{topic}' has several types ({', '.join(types)}): name one")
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
        cls = _message_class(node, topic, args.message_type, args.spin_time)
        path = _field_path(cls, args.field)
        qos = subscription_qos(node, topic, args.qos_depth, args.qos_reliability,
                               args.qos_durability)
        received = []

        def show(msg: object) -> None:
            for name in path:
                msg = getattr(msg, name)
            text = to_yaml(msg, truncate, args.no_arr, args.no_str, args.flow_style)
            sys.stdout.write(text + "---\n")
            sys.stdout.flush()
            received.append(True)

        node.create_subscription(cls, topic, show, qos)
        while rclpy.ok() and not (args.once and received):
            rclpy.spin_once(node, timeout_sec=0.1)
    return 0


def hz(args: argparse.Namespace) -> int:
    """Print the receive rate of a topic about once a second (statistics over a window)."""
    topic = absolute(args.topic_name)
    with cli_node() as node:
        cls = _message_class(node, topic, None, args.spin_time)
        qos = subscription_qos(node, topic, 10, None, None)
        stamps: deque[float] = deque(maxlen=args.window + 1)
        count = [0]

        def tick(_raw: bytes) -> None:
            stamps.append(time.monotonic())
            count[0] += 1

        node.create_subscription(cls, topic, tick, qos, raw=True)
        reports, last_count = 0, 0
        next_report = time.monotonic() + 1.0
        while rclpy.ok() and (args.reports is None or reports < args.reports):
            rclpy.spin_once(node, timeout_sec=0.05)
            if time.monotonic() < next_report:
                continue
            next_report += 1.0
            if count[0] == last_count or len(stamps) < 2:
                print("no new messages", flush=True)
                continue
            last_count = count[0]
            dt = np.diff(np.asarray(stamps))
            print(f"average rate: {1.0 / dt.mean():.3f}\n"
                  f"\tmin: {dt.min():.3f}s max: {dt.max():.3f}s std dev: {dt.std():.5f}s "
                  f"window: {len(stamps)}", flush=True)
            reports += 1
    return 0


def pub(args: argparse.Namespace) -> int:
    """Publish a message built from YAML values once, N times or at a rate."""
    cls = get_type(args.message_type, "msg")
    try:
        msg = set_fields(cls(), parse_yaml(args.values))
    except ValueError as exc:
        print(f"Failed to populate field: {exc}", file=sys.stderr)
        return 1
    times = 1 if args.once else args.times
    wait = args.wait_matching_subscriptions
    wait = (1 if times else 0) if wait is None else wait
    qos = QoSProfile(
        depth=args.qos_depth,
        reliability=ReliabilityPolicy[args.qos_reliability.upper()],
        durability=DurabilityPolicy[args.qos_durability.upper()],
    )
    with cli_node() as node:
        publisher = node.create_publisher(cls, absolute(args.topic_name), qos)
        if wait:
            print(f"Waiting for at least {wait} matching subscription(s)...", flush=True)
            poll(lambda: publisher.get_subscription_count() >= wait, None)
        print("publisher: beginning loop", flush=True)
        count = 0
        while rclpy.ok():
            count += 1
            publisher.publish(msg)
            if args.print and (count == 1 or count % args.print == 0):
                print(f"publishing #{count}: {msg!r}\n", flush=True)
            if times and count >= times:
                break
            time.sleep(1.0 / args.rate)
        time.sleep(args.keep_alive)  # let reliable delivery finish before the node goes
    return 0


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
    _qos_options(p, subscriber=True)
    add_spin_time(p)
    p.set_defaults(func=echo)

    p = sub.add_parser("hz", help="Print the average receiving rate to screen")
    p.add_argument("topic_name", help="Name of the ROS topic to listen to (e.g. '/chatter')")
    p.add_argument("--window", "-w", type=int, default=10000,
                   help="Window size, in # of messages, for calculating rate (default: 10000)")
    p.add_argument("--reports", type=int, default=None,
                   help="Exit after this many rate reports (ros2lite; default: run until "
                        "Ctrl-C)")
    add_spin_time(p)
    p.set_defaults(func=hz)

    p = sub.add_parser("pub", help="Publish a message to a topic")
    p.add_argument("topic_name", help="Name of the ROS topic to publish to (e.g. '/chatter')")
    p.add_argument("message_type", help="Type of the ROS message (e.g. 'std_msgs/String')")
    p.add_argument("values", nargs="?", default="{}",
                   help="Values to fill the message with in YAML format (e.g. 'data: Hello "
                        "World'), otherwise the message will be published with default values")
    p.add_argument("-r", "--rate", type=float, default=1.0,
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
    _qos_options(p, subscriber=False)
    p.set_defaults(func=pub)


def _qos_options(parser: argparse.ArgumentParser, subscriber: bool) -> None:
    """``--qos-depth|reliability|durability``; a subscriber adapts to publishers by default."""
    adapt = "default: adapted to the publishers" if subscriber else None
    parser.add_argument("--qos-depth", type=int, default=10,
                        help="Queue size setting to publish / subscribe with (default: 10)")
    parser.add_argument("--qos-reliability", choices=_RELIABILITY,
                        default=None if subscriber else "reliable",
                        help=f"Quality of service reliability setting "
                             f"({adapt or 'default: reliable'})")
    parser.add_argument("--qos-durability", choices=_DURABILITY,
                        default=None if subscriber else "volatile",
                        help=f"Quality of service durability setting "
                             f"({adapt or 'default: volatile'})")
