"""Argument parsing of the ``ros2`` command and the ``run`` and ``interface`` verbs."""

from __future__ import annotations

import argparse
import os
import shlex
import sys
from pathlib import Path

from ros2lite import __version__


def run(args: argparse.Namespace) -> int:
    """Replace this process by ``<prefix>/lib/<package>/<executable> [argv...]``."""
    from ament_index_python.packages import PackageNotFoundError, get_package_prefix

    try:
        prefix = Path(get_package_prefix(args.package_name))
    except PackageNotFoundError:
        print(f"Package '{args.package_name}' not found", file=sys.stderr)
        return 1
    exe = prefix / "lib" / args.package_name / args.executable_name
    if not (exe.is_file() and os.access(exe, os.X_OK)):
        found = sorted(p.name for p in (prefix / "lib" / args.package_name).glob("*")
                       if p.is_file() and os.access(p, os.X_OK))
        print(f"No executable found: '{args.executable_name}' in package "
              f"'{args.package_name}' (has: {', '.join(found) or 'none'})", file=sys.stderr)
        return 1
    cmd = [*shlex.split(args.prefix or ""), str(exe), *args.argv]
    sys.stdout.flush()
    os.execvp(cmd[0], cmd)


def interface_show(args: argparse.Namespace) -> int:
    """Print the definition of a message, service or action type."""
    from ros2lite.interfaces import show

    print(show(args.type, comments=not args.no_comments))
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The ``ros2`` argument parser with all verbs."""
    from ros2lite import action, bag, node, param, service, topic

    parser = argparse.ArgumentParser(
        prog="ros2",
        description="ros2 is an extensible command-line tool for ROS 2 "
                    f"(ros2lite {__version__}: run, service, topic, node, param, action, "
                    "interface, bag).",
    )
    verbs = parser.add_subparsers(title="Commands", metavar="Call `ros2 <command> -h`")
    parser.set_defaults(func=lambda _a: parser.print_help() or 0)

    p = verbs.add_parser("run", help="Run a package specific executable")
    p.add_argument("--prefix", default=None,
                   help="Prefix command, which should go before the executable "
                        "(e.g. 'gdb -ex run --args')")
    p.add_argument("package_name", help="Name of the ROS package")
    p.add_argument("executable_name", help="Name of the executable")
    p.add_argument("argv", nargs=argparse.REMAINDER,
                   help="Pass arbitrary arguments to the executable (e.g. --ros-args ...)")
    p.set_defaults(func=run)

    bag.add_parser(verbs)
    service.add_parser(verbs)
    topic.add_parser(verbs)
    node.add_parser(verbs)
    param.add_parser(verbs)
    action.add_parser(verbs)

    p = verbs.add_parser("interface", help="Show information about ROS interfaces")
    sub = p.add_subparsers(title="Commands", metavar="Call `ros2 interface <command> -h`")
    p.set_defaults(func=lambda _a, p=p: p.print_help() or 0)
    q = sub.add_parser("show", help="Output the interface definition")
    q.add_argument("type", help="Interface type (e.g. 'example_interfaces/msg/String')")
    q.add_argument("--no-comments", action="store_true", help="Show no comments or whitespace")
    q.set_defaults(func=interface_show)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the ``ros2`` command; returns the exit status (1 with a message on bad input)."""
    from rclpy.executors import ExternalShutdownException

    sys.stdout.reconfigure(line_buffering=True)
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except (ValueError, RuntimeError) as exc:  # RuntimeError: a failed call, as ros2cli's
        print(f"error: {exc}", file=sys.stderr)
        return 1
    except (KeyboardInterrupt, ExternalShutdownException):
        return 0  # Ctrl-C or SIGTERM: a normal way to stop echo, hz, pub -r
