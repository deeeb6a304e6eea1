"""``ros2 param list|get|set|describe|dump`` through the nodes' parameter services.

Output is ros2param's (Jazzy): the same labels, the same describe block, the same
dump YAML (``/node: {ros__parameters: ...}``, names split at ``.`` into mappings).
"""

from __future__ import annotations

import argparse
import array
import re
import sys
import time
from typing import Any

import yaml
from rcl_interfaces.msg import Parameter, ParameterDescriptor, ParameterType, ParameterValue
from rcl_interfaces.srv import DescribeParameters, GetParameters, ListParameters, SetParameters
from rclpy.node import Node
from rclpy.parameter import (
    PARAMETER_SEPARATOR_STRING,
    get_parameter_value,
    parameter_value_to_python,
)

from ros2lite.graph import (
    FIND_TIMEOUT,
    add_spin_time,
    cli_node,
    fail,
    node_names,
    poll,
    spin_until_done,
)
from ros2lite.node import split_node_name

SERVICE_TIMEOUT = 5.0  # s, ros2param's wait for a parameter service

_TYPE_NAMES = {
    ParameterType.PARAMETER_BOOL: "boolean",
    ParameterType.PARAMETER_INTEGER: "integer",
    ParameterType.PARAMETER_DOUBLE: "double",
    ParameterType.PARAMETER_STRING: "string",
    ParameterType.PARAMETER_BYTE_ARRAY: "byte array",
    ParameterType.PARAMETER_BOOL_ARRAY: "boolean array",
    ParameterType.PARAMETER_INTEGER_ARRAY: "integer array",
    ParameterType.PARAMETER_DOUBLE_ARRAY: "double array",
    ParameterType.PARAMETER_STRING_ARRAY: "string array",
    ParameterType.PARAMETER_NOT_SET: "not set",
}

# type -> (label of `param get`, ParameterValue field)
_GET_LABELS = {
    ParameterType.PARAMETER_BOOL: ("Boolean value is:", "bool_value"),
    ParameterType.PARAMETER_INTEGER: ("Integer value is:", "integer_value"),
    ParameterType.PARAMETER_DOUBLE: ("Double value is:", "double_value"),
    ParameterType.PARAMETER_STRING: ("String value is:", "string_value"),
    ParameterType.PARAMETER_BYTE_ARRAY: ("Byte values are:", "byte_array_value"),
    ParameterType.PARAMETER_BOOL_ARRAY: ("Boolean values are:", "bool_array_value"),
    ParameterType.PARAMETER_INTEGER_ARRAY: ("Integer values are:", "integer_array_value"),
    ParameterType.PARAMETER_DOUBLE_ARRAY: ("Double values are:", "double_array_value"),
    ParameterType.PARAMETER_STRING_ARRAY: ("String values are:", "string_array_value"),
}


def call(node: Node, srv: type, node_name: str, service: str, request: Any) -> Any:
    """Call ``<node_name>/<service>`` and return the response.

    Raises RuntimeError with ros2param's message when the service does not appear
    within SERVICE_TIMEOUT s or the call fails.
    """
    client = node.create_client(srv, f"{node_name}/{service}")
    if not client.wait_for_service(timeout_sec=SERVICE_TIMEOUT):
        raise RuntimeError("Wait for service timed out")
    future = client.call_async(request)
    spin_until_done(node, future)
    if future.result() is None:
        raise RuntimeError(
            f"Exception while calling service of node '{node_name}': {future.exception()}")
    return future.result()


def _list(node: Node, node_name: str, prefixes: list[str] | None = None) -> list[str]:
    """Sorted names of the parameters of ``node_name`` (with one of ``prefixes``)."""
    request = ListParameters.Request(prefixes=prefixes or [])
    return sorted(call(node, ListParameters, node_name, "list_parameters", request).result.names)


def _values(node: Node, node_name: str, names: list[str]) -> list[ParameterValue]:
    """The values of parameters ``names``; empty when one of them is not declared."""
    request = GetParameters.Request(names=names)
    return list(call(node, GetParameters, node_name, "get_parameters", request).values)


def _describe(node: Node, node_name: str, names: list[str]) -> list[ParameterDescriptor]:
    """The descriptors of parameters ``names``; empty when one of them is not declared."""
    request = DescribeParameters.Request(names=names)
    return list(call(node, DescribeParameters, node_name, "describe_parameters",
                     request).descriptors)


def _find_node(node: Node, name: str, include_hidden: bool, timeout: float) -> str | None:
    """The absolute name of node ``name`` once it is on the graph (within ``timeout`` s)."""
    full_name = f"/{name.lstrip('/')}"
    found = poll(lambda: full_name in node_names(node, include_hidden), timeout)
    return full_name if found else None


def _target(node: Node, args: argparse.Namespace) -> str | None:
    """The node of get/set/describe/dump, found within ``--timeout`` s; None if not."""
    return _find_node(node, args.node_name, args.include_hidden_nodes, args.timeout)


def list_(args: argparse.Namespace) -> int:
    """Print the parameter names of one node, or of every node under its name."""
    try:
        regex = re.compile(args.filter) if args.filter else None
    except re.error as exc:
        return fail(f"Invalid --filter regular expression '{args.filter}': {exc}")
    with cli_node() as node:
        if args.node_name:
            full_name = _find_node(node, args.node_name, args.include_hidden_nodes,
                                   max(args.spin_time, FIND_TIMEOUT))
            if full_name is None:
                return fail("Node not found")
            targets = [full_name]
        else:
            time.sleep(args.spin_time)
            services = dict(node.get_service_names_and_types())
            targets = [n for n in node_names(node, args.include_hidden_nodes)
                       if f"{n}/list_parameters" in services]
        # ros2param orders nodes by (name, namespace)
        for target in sorted(targets, key=split_node_name):
            try:
                names = _list(node, target, args.param_prefixes)
            except RuntimeError as exc:
                if args.node_name:
                    raise
                print(exc, file=sys.stderr)  # one node failing does not hide the others
                continue
            names = [n for n in names if regex is None or regex.match(n)]
            if not args.node_name and names:
                print(f"{target}:")
            types = {}
            if args.param_type and names:
                types = {d.name: _TYPE_NAMES[d.type] for d in _describe(node, target, names)}
            for name in names:
                print(f"  {name} (type: {types[name]})" if args.param_type else f"  {name}")
    return 0


def get(args: argparse.Namespace) -> int:
    """Print one parameter's value with its type label (``Integer value is: 3``)."""
    with cli_node() as node:
        full_name = _target(node, args)
        if full_name is None:
            return fail("Node not found")
        values = _values(node, full_name, [args.parameter_name])
    if not values:
        return fail("Parameter not set")
    pvalue = values[0]
    if pvalue.type == ParameterType.PARAMETER_NOT_SET:
        label, value = "Parameter not set.", None
    elif pvalue.type in _GET_LABELS:
        label, field = _GET_LABELS[pvalue.type]
        value = getattr(pvalue, field)
        if isinstance(value, array.array):  # integer and double arrays print as lists
            value = value.tolist()
    else:
        return fail(f"Unknown parameter type '{pvalue.type}'")
    if args.hide_type:
        print(value)
    else:
        print(label) if value is None else print(label, value)
    return 0


def set_(args: argparse.Namespace) -> int:
    """Set one parameter from a YAML value (its type guessed as ros2param guesses it)."""
    parameter = Parameter(name=args.parameter_name,
                          value=get_parameter_value(string_value=args.value))
    with cli_node() as node:
        full_name = _target(node, args)
        if full_name is None:
            return fail("Node not found")
        request = SetParameters.Request(parameters=[parameter])
        result = call(node, SetParameters, full_name, "set_parameters", request).results[0]
    reason = f": {result.reason}" if result.reason else ""
    if not result.successful:
        return fail(f"Setting parameter failed{reason}")
    print(f"Set parameter successful{reason}")
    return 0


def _print_descriptor(descriptor: ParameterDescriptor) -> None:
    """ros2param's describe block of one parameter."""
    print("Parameter name:", descriptor.name)
    print("  Type:", _TYPE_NAMES[descriptor.type])
    if descriptor.description:
        print("  Description:", descriptor.description)
    print("  Constraints:")
    if descriptor.read_only:
        print("    Read only: true")
    ranges = [*descriptor.floating_point_range, *descriptor.integer_range]
    if ranges:
        print("    Min value:", ranges[0].from_value)
        print("    Max value:", ranges[0].to_value)
        if ranges[0].step:
            print("    Step:", ranges[0].step)
    if descriptor.additional_constraints:
        print("    Additional constraints:", descriptor.additional_constraints)


def describe(args: argparse.Namespace) -> int:
    """Print the type, description and constraints of declared parameters."""
    with cli_node() as node:
        full_name = _target(node, args)
        if full_name is None:
            return fail("Node not found")
        descriptors = _describe(node, full_name, args.parameter_names)
    for descriptor in descriptors:
        _print_descriptor(descriptor)
    return 0


def _insert(tree: dict[str, Any], name: str, value: Any) -> None:
    """Put ``a.b.c`` = value into ``tree`` as ``{a: {b: {c: value}}}``."""
    head, sep, rest = name.partition(PARAMETER_SEPARATOR_STRING)
    if sep:
        _insert(tree.setdefault(head, {}), rest, value)
    else:
        tree[name] = value


def dump(args: argparse.Namespace) -> int:
    """Print all parameters of a node as a parameter YAML file (``ros2 param load`` format)."""
    with cli_node() as node:
        full_name = _target(node, args)
        if full_name is None:
            return fail("Node not found")
        names = _list(node, full_name)
        values = _values(node, full_name, names) if names else []
    parameters: dict[str, Any] = {}
    for name, value in zip(names, values, strict=True):
        _insert(parameters, name, parameter_value_to_python(value))
    print(yaml.dump({full_name: {"ros__parameters": parameters}}, default_flow_style=False))
    return 0


def _node_arguments(parser: argparse.ArgumentParser) -> None:
    """The node name, ``--include-hidden-nodes`` and ``--timeout`` of get/set/describe/dump."""
    parser.add_argument("node_name", help="Name of the ROS node")
    parser.add_argument("--include-hidden-nodes", action="store_true",
                        help="Consider hidden nodes as well")
    parser.add_argument("--timeout", metavar="N", type=float, default=FIND_TIMEOUT,
                        help="Wait for N seconds until node becomes available "
                             f"(default {FIND_TIMEOUT:g} sec)")


def add_parser(verbs: argparse._SubParsersAction) -> None:
    """Register ``param`` and its sub-verbs."""
    parser = verbs.add_parser("param", help="Various param related sub-commands")
    sub = parser.add_subparsers(title="Commands", metavar="Call `ros2 param <command> -h`")
    parser.set_defaults(func=lambda _a: parser.print_help() or 0)

    p = sub.add_parser("list", help="Output a list of available parameters")
    p.add_argument("node_name", nargs="?", help="Name of the ROS node")
    p.add_argument("--filter", default=None,
                   help="Only parameters matching the regex expression will be showed. "
                        "Supports `re` regex syntax.")
    p.add_argument("--include-hidden-nodes", action="store_true",
                   help="Consider hidden nodes as well")
    p.add_argument("--param-prefixes", nargs="+", default=[],
                   help="Only list parameters with the provided prefixes")
    p.add_argument("--param-type", action="store_true",
                   help="Print parameter types with parameter names")
    add_spin_time(p)
    p.set_defaults(func=list_)

    p = sub.add_parser("get", help="Get parameter")
    _node_arguments(p)
    p.add_argument("parameter_name", help="Name of the parameter")
    p.add_argument("--hide-type", action="store_true", help="Hide the type information")
    p.set_defaults(func=get)

    p = sub.add_parser("set", help="Set parameter")
    _node_arguments(p)
    p.add_argument("parameter_name", help="Name of the parameter")
    p.add_argument("value", help="Value of the parameter")
    p.set_defaults(func=set_)

    p = sub.add_parser("describe", help="Show descriptive information about declared "
                                        "parameters")
    _node_arguments(p)
    p.add_argument("parameter_names", nargs="+", help="Names of the parameters")
    p.set_defaults(func=describe)

    p = sub.add_parser("dump", help="Show all of the parameters of a node in a YAML file "
                                    "format")
    _node_arguments(p)
    p.set_defaults(func=dump)
