"""``ros2 action list|info|send_goal`` (actions are found on the graph by their ``/_action/``
topics and services, as rclpy's action graph API finds them)."""

from __future__ import annotations

import argparse
import time
from typing import Any

from action_msgs.msg import GoalStatus
from rclpy.action import ActionClient
from rclpy.action.graph import (
    get_action_client_names_and_types_by_node,
    get_action_names_and_types,
    get_action_server_names_and_types_by_node,
)
from rclpy.node import Node
from rclpy.task import Future

from ros2lite.convert import parse_yaml, set_fields, to_yaml
from ros2lite.graph import absolute, add_spin_time, cli_node, fail, spin_until_done
from ros2lite.interfaces import get_type

_STATUS = {
    GoalStatus.STATUS_ACCEPTED: "ACCEPTED",
    GoalStatus.STATUS_EXECUTING: "EXECUTING",
    GoalStatus.STATUS_CANCELING: "CANCELING",
    GoalStatus.STATUS_SUCCEEDED: "SUCCEEDED",
    GoalStatus.STATUS_CANCELED: "CANCELED",
    GoalStatus.STATUS_ABORTED: "ABORTED",
}

Endpoints = list[tuple[str, list[str]]]


def list_(args: argparse.Namespace) -> int:
    """Print the actions of the graph, sorted (``-t``: with their types)."""
    with cli_node() as node:
        time.sleep(args.spin_time)
        actions = sorted(get_action_names_and_types(node))
    if args.count_actions:
        print(len(actions))
        return 0
    for name, types in actions:
        print(f"{name} [{', '.join(types)}]" if args.show_types else name)
    return 0


def clients_and_servers(node: Node, action: str) -> tuple[Endpoints, Endpoints]:
    """(node, types) of the clients and of the servers of ``action``, node by node."""
    clients: Endpoints = []
    servers: Endpoints = []
    for name, namespace in node.get_node_names_and_namespaces():
        full_name = f"{namespace.rstrip('/')}/{name}"
        for found, query in ((clients, get_action_client_names_and_types_by_node),
                             (servers, get_action_server_names_and_types_by_node)):
            found += [(full_name, types) for action_name, types in query(node, name, namespace)
                      if action_name == action]
    return clients, servers


def info(args: argparse.Namespace) -> int:
    """Print the action's clients and servers (``-t``: with types, ``-c``: counts only)."""
    with cli_node() as node:
        time.sleep(args.spin_time)
        clients, servers = clients_and_servers(node, absolute(args.action_name))
    print(f"Action: {args.action_name}")
    for title, endpoints in (("Action clients", clients), ("Action servers", servers)):
        print(f"{title}: {len(endpoints)}")
        if args.count:
            continue
        for name, types in endpoints:
            print(f"    {name} [{', '.join(types)}]" if args.show_types else f"    {name}")
    return 0


def _feedback(message: Any) -> None:
    """Print one feedback message as ros2action does."""
    print(f"Feedback:\n    {to_yaml(message.feedback)}", flush=True)


def _spin(node: Node, future: Future, what: str) -> Any:
    """Spin until ``future`` is done; its result. RuntimeError naming ``what`` if it failed."""
    spin_until_done(node, future)
    if future.result() is None:
        raise RuntimeError(f"Exception while {what}: {future.exception()!r}")
    return future.result()


def send_goal(args: argparse.Namespace) -> int:
    """Send a goal, wait for its result and print goal, feedback (``-f``), result, status.

    Ctrl-C while the goal runs cancels it (as ros2cli does), then prints the result and
    status the server ends it with (a second Ctrl-C stops waiting for them).
    """
    cls = get_type(args.action_type, "action")
    try:
        goal = set_fields(cls.Goal(), parse_yaml(args.goal))
    except ValueError as exc:
        return fail(f"Failed to populate message fields: {exc}")
    with cli_node(interruptible=True) as node:
        client = ActionClient(node, cls, absolute(args.action_name))
        handle = None
        try:
            print("Waiting for an action server to become available...", flush=True)
            client.wait_for_server()
            print(f"Sending goal:\n     {to_yaml(goal)}", flush=True)
            handle = _spin(node, client.send_goal_async(
                goal, feedback_callback=_feedback if args.feedback else None), "sending goal")
            if not handle.accepted:
                print("Goal was rejected.")
                return 0
            result = handle.get_result_async()   # before the line a Ctrl-C may follow
            # one write, blank line included: with an unbuffered stdout (PYTHONUNBUFFERED)
            # print's separate end write could be cut off by a Ctrl-C that follows the line
            print(f"Goal accepted with ID: {bytes(handle.goal_id.uuid).hex()}\n\n", end="",
                  flush=True)
            response = _spin(node, result, "getting result")
        except KeyboardInterrupt:
            if handle is None or not handle.accepted:
                return 130
            response = _cancel(node, handle, result)
            if response is None:
                return 130
    print(f"Result:\n    {to_yaml(response.result)}")
    print(f"Goal finished with status: {_STATUS.get(response.status, 'UNKNOWN')}")
    return 0


def _cancel(node: Node, handle: Any, result: Future) -> Any:
    """Cancel the goal of ``handle``; the goal's final response (None: interrupted again)."""
    print("Canceling goal...", flush=True)
    try:
        canceling = _spin(node, handle.cancel_goal_async(), "canceling goal").goals_canceling
        if not canceling:
            print("Failed to cancel goal (it may have finished already)", flush=True)
        elif bytes(canceling[0].goal_id.uuid) != bytes(handle.goal_id.uuid):
            print("Canceled goal with incorrect UUID", flush=True)
        else:
            print("Goal canceled.", flush=True)
        return _spin(node, result, "getting result")
    except KeyboardInterrupt:
        return None


def add_parser(verbs: argparse._SubParsersAction) -> None:
    """Register ``action`` and its sub-verbs."""
    parser = verbs.add_parser("action", help="Various action related sub-commands")
    sub = parser.add_subparsers(title="Commands", metavar="Call `ros2 action <command> -h`")
    parser.set_defaults(func=lambda _a: parser.print_help() or 0)

    p = sub.add_parser("list", help="Output a list of action names")
    p.add_argument("-t", "--show-types", action="store_true",
                   help="Additionally show the action type")
    p.add_argument("-c", "--count-actions", action="store_true",
                   help="Only display the number of actions discovered")
    add_spin_time(p)
    p.set_defaults(func=list_)

    p = sub.add_parser("info", help="Print information about an action")
    p.add_argument("action_name", help="Name of the ROS action to get info (e.g. '/fibonacci')")
    p.add_argument("-t", "--show-types", action="store_true",
                   help="Additionally show the action type")
    p.add_argument("-c", "--count", action="store_true",
                   help="Only display the number of action clients and action servers")
    add_spin_time(p)
    p.set_defaults(func=info)

    p = sub.add_parser("send_goal", help="Send an action goal")
    p.add_argument("action_name", help="Name of the ROS action (e.g. '/fibonacci')")
    p.add_argument("action_type",
                   help="Type of the ROS action (e.g. 'example_interfaces/action/Fibonacci')")
    p.add_argument("goal", nargs="?", default="{}",
                   help="Goal request values in YAML format (e.g. '{order: 10}')")
    p.add_argument("-f", "--feedback", action="store_true",
                   help="Echo feedback messages for the goal")
    p.set_defaults(func=send_goal)
