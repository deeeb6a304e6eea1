"""``ros2 service call|list|type``."""

from __future__ import annotations

import argparse
import sys
import time

import rclpy

from ros2lite.convert import parse_yaml, set_fields
from ros2lite.graph import absolute, add_spin_time, cli_node, is_hidden, poll
from ros2lite.interfaces import get_type


def call(args: argparse.Namespace) -> int:
    """Call a service once (or at ``--rate`` Hz) and print request and response."""
    srv = get_type(args.service_type, "srv")
    request = srv.Request()
    try:
        set_fields(request, parse_yaml(args.values))
    except ValueError as exc:
        print(f"Failed to populate field: {exc}", file=sys.stderr)
        return 1
    name = absolute(args.service_name)
    with cli_node() as node:
        client = node.create_client(srv, name)
        if not client.service_is_ready():
            print("waiting for service to become available...")
            if not client.wait_for_service(timeout_sec=args.timeout):
                print(f"service '{name}' not available after {args.timeout} s", file=sys.stderr)
                return 1
        while True:
            print(f"requester: making request: {request!r}\n")
            future = client.call_async(request)
            while rclpy.ok() and not future.done():  # spin_once: flat over many calls
                rclpy.spin_once(node, timeout_sec=0.1)
            if not future.done():  # interrupted
                return 1
            if future.exception() is not None:
                print(f"Exception while calling service: {future.exception()!r}",
                      file=sys.stderr)
                return 1
            print(f"response:\n{future.result()!r}\n")
            if not args.rate:
                return 0
            time.sleep(1.0 / args.rate)


def list_(args: argparse.Namespace) -> int:
    """Print the services of the graph, sorted (``-t``: with their types)."""
    with cli_node() as node:
        time.sleep(args.spin_time)
        services = sorted(node.get_service_names_and_types())
    for name, types in services:
        if args.include_hidden_services or not is_hidden(name):
            print(f"{name} [{', '.join(types)}]" if args.show_types else name)
    return 0


def type_(args: argparse.Namespace) -> int:
    """Print the type(s) of one service."""
    name = absolute(args.service_name)
    with cli_node() as node:
        types = poll(lambda: dict(node.get_service_names_and_types()).get(name), args.spin_time)
    if not types:
        print(f"Unknown service name '{name}'", file=sys.stderr)
        return 1
    print("\n".join(types))
    return 0


def add_parser(verbs: argparse._SubParsersAction) -> None:
    """Register ``service`` and its sub-verbs."""
    parser = verbs.add_parser("service", help="Various service related sub-commands")
    sub = parser.add_subparsers(title="Commands", metavar="Call `ros2 service <command> -h`")
    parser.set_defaults(func=lambda _a: parser.print_help() or 0)

    p = sub.add_parser("call", help="Call a service")
    p.add_argument("service_name", help="Name of the ROS service to call to (e.g. '/add_two_ints')")
    p.add_argument("service_type", help="Type of the ROS service (e.g. 'std_srvs/srv/Empty')")
    p.add_argument("values", nargs="?", default="{}",
                   help="Values to fill the service request with in YAML format "
                        "(e.g. '{a: 1, b: 2}'), otherwise the service request will be "
                        "published with default values")
    p.add_argument("-r", "--rate", type=float, default=None,
                   help="Repeat the call at a specific rate in Hz")
    p.add_argument("--timeout", type=float, default=None,
                   help="Give up when the service is not available after this many seconds "
                        "(default: wait forever)")
    p.set_defaults(func=call)

    p = sub.add_parser("list", help="Output a list of available services")
    p.add_argument("-t", "--show-types", action="store_true",
                   help="Additionally show the service type")
    p.add_argument("--include-hidden-services", action="store_true",
                   help="Consider hidden services as well")
    add_spin_time(p)
    p.set_defaults(func=list_)

    p = sub.add_parser("type", help="Output a service's type")
    p.add_argument("service_name", help="Name of the ROS service to get type (e.g. '/talker')")
    add_spin_time(p)
    p.set_defaults(func=type_)

