"""``ros2 node list|info``."""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable

from rclpy.action.graph import (
    get_action_client_names_and_types_by_node,
    get_action_server_names_and_types_by_node,
)
from rclpy.node import Node

from ros2lite.graph import (
    add_spin_time,
    cli_node,
    fail,
    is_hidden,
    node_names,
    qualified_node_names,
)

NamesAndTypes = list[tuple[str, list[str]]]


def list_(args: argparse.Namespace) -> int:
    """Print the nodes of the graph, sorted (hidden ones with ``-a``)."""
    with cli_node() as node:
        time.sleep(args.spin_time)
        names = node_names(node, args.all)
    print(len(names) if args.count_nodes else "\n".join(names))
    return 0


def split_node_name(full_name: str) -> tuple[str, str]:
    """``/ns/name`` -> (``name``, ``/ns``); a name without a namespace is in ``/``."""
    namespace, _, name = f"/{full_name.lstrip('/')}".rpartition("/")
    return name, namespace or "/"


def _sections(node: Node, name: str, namespace: str) -> dict[str, NamesAndTypes]:
    """ros2node's info sections of a remote node: names and types of its endpoints."""
    queries: dict[str, Callable[[str, str], NamesAndTypes]] = {
        "Subscribers": node.get_subscriber_names_and_types_by_node,
        "Publishers": node.get_publisher_names_and_types_by_node,
        "Service Servers": node.get_service_names_and_types_by_node,
        "Service Clients": node.get_client_names_and_types_by_node,
        "Action Servers": lambda n, ns: get_action_server_names_and_types_by_node(node, n, ns),
        "Action Clients": lambda n, ns: get_action_client_names_and_types_by_node(node, n, ns),
    }
    return {title: query(name, namespace) for title, query in queries.items()}


def info(args: argparse.Namespace) -> int:
    """Print a node's subscribers, publishers, services and actions as ros2node does."""
    full_name = f"/{args.node_name.lstrip('/')}"
    with cli_node() as node:
        time.sleep(args.spin_time)
        count = qualified_node_names(node, args.include_hidden).count(full_name)
        if not count:
            return fail(f"Unable to find node '{args.node_name}'")
        if count > 1:
            print(f'There are {count} nodes in the graph with the exact name "{args.node_name}". '
                  "You are seeing information about only one of them.", file=sys.stderr)
        sections = _sections(node, *split_node_name(full_name))
    print(full_name)
    for title, names_and_types in sections.items():
        print(f"  {title}:")
        # ros2node prints each section's lines with print(*lines): an empty one is a blank line
        print(*[f"    {name}: {', '.join(types)}" for name, types in names_and_types
                if args.include_hidden or not is_hidden(name)], sep="\n")
    return 0


def add_parser(verbs: argparse._SubParsersAction) -> None:
    """Register ``node`` and its sub-verbs."""
    parser = verbs.add_parser("node", help="Various node related sub-commands")
    sub = parser.add_subparsers(title="Commands", metavar="Call `ros2 node <command> -h`")
    parser.set_defaults(func=lambda _a: parser.print_help() or 0)

    p = sub.add_parser("list", help="Output a list of available nodes")
    p.add_argument("-a", "--all", action="store_true", help="Display all nodes even hidden ones")
    p.add_argument("-c", "--count-nodes", action="store_true",
                   help="Only display the number of nodes discovered")
    add_spin_time(p)
    p.set_defaults(func=list_)

    p = sub.add_parser("info", help="Output information about a node")
    p.add_argument("node_name", help="Fully qualified node name to request information")
    p.add_argument("--include-hidden", action="store_true",
                   help="Display hidden topics, services, and actions as well")
    add_spin_time(p)
    p.set_defaults(func=info)
