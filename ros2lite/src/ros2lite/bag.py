"""``ros2 bag record|info`` and :class:`BagRecorder`, the in-process recorder they share.

The recorder subscribes to topics with the serialized messages (``raw=True``), its QoS
adapted to each topic's publishers as rosbag2 does, finds topics that appear later
(polling the graph), and writes a rosbag2 MCAP bag (:mod:`ros2lite.mcap_writer`) that
``ros2 bag`` (Jazzy), rosbags and Foxglove read. Services are not recorded.
"""

from __future__ import annotations

import argparse
import datetime
import re
import threading
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from functools import partial
from pathlib import Path
from typing import Any

import rclpy
import yaml
from rclpy.context import Context
from rclpy.duration import Duration
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    LivelinessPolicy,
    QoSProfile,
    ReliabilityPolicy,
)
from rclpy.subscription import Subscription
from rclpy.timer import Timer

from ros2lite.graph import absolute, is_hidden, subscription_qos
from ros2lite.interfaces import get_type
from ros2lite.mcap_writer import STORAGE_ID, BagWriter, Topic, message_definition, qos_dict

DEPTH = 10  # rosbag2's subscription queue (Rosbag2QoS: rmw's default depth)
_SERVICE_EVENT = "/_service_event"


class BagRecorder:
    """Records topics of the graph into a rosbag2 MCAP bag through ``node``'s subscriptions.

    ``topics=None`` and ``regex=None``: every topic with a publisher (hidden ones with
    ``include_hidden``); otherwise the listed topics plus those matching ``regex``
    (searched, as std::regex_search). ``exclude_topics`` and ``exclude_regex`` take topics
    out again. Whoever spins ``node`` drives the recording: call :meth:`start`, spin, then
    :meth:`close`, which writes ``metadata.yaml``.
    """

    def __init__(self, node: Node, out_dir: Path, topics: Sequence[str] | None = None, *,
                 regex: str | None = None, exclude_topics: Sequence[str] = (),
                 exclude_regex: str | None = None, include_hidden: bool = False,
                 discovery: bool = True, polling_interval: float = 0.1,
                 qos_overrides: Mapping[str, QoSProfile] | None = None,
                 max_bag_size: int = 0, max_bag_duration: float = 0.0,
                 custom_data: Mapping[str, str] | None = None) -> None:
        """Check the selection; nothing is created before :meth:`start`. ValueError if bad."""
        self._node = node
        self._out_dir = Path(out_dir)
        self._topics = None if topics is None else {absolute(t) for t in topics}
        try:
            self._regex = None if regex is None else re.compile(regex)
            self._exclude_regex = None if exclude_regex is None else re.compile(exclude_regex)
        except re.error as exc:
            raise ValueError(f"invalid regular expression: {exc}") from None
        self._exclude = {absolute(t) for t in exclude_topics}
        self._include_hidden = include_hidden
        self._discovering = discovery  # until every listed topic is subscribed
        if polling_interval <= 0:
            raise ValueError("the polling interval must be positive")
        self._period = polling_interval
        self._qos_overrides = {absolute(k): v for k, v in (qos_overrides or {}).items()}
        if max_bag_size < 0 or max_bag_duration < 0:
            raise ValueError("--max-bag-size and --max-bag-duration must be >= 0")
        self._max_size, self._max_duration = max_bag_size, int(max_bag_duration * 1e9)
        self._custom_data = dict(custom_data or {})
        self._writer: BagWriter | None = None
        self._subscriptions: dict[str, Subscription] = {}
        self._refused: set[str] = set()  # topics that cannot be recorded (warned once)
        self._timer: Timer | None = None

    def _wanted(self, name: str) -> bool:
        """Whether ``name`` is selected; an explicitly listed topic may be hidden."""
        if name in self._exclude or (self._exclude_regex and self._exclude_regex.search(name)):
            return False
        if self._topics is not None and name in self._topics:
            return True
        if is_hidden(name) and not self._include_hidden:
            return False
        if self._regex is not None:
            return bool(self._regex.search(name))
        return self._topics is None

    def start(self) -> None:
        """Create the bag directory and subscribe; discovery then polls the graph.

        ValueError when the bag directory exists (or for a too small split size).
        """
        self._writer = BagWriter(self._out_dir, self._max_size, self._max_duration,
                                 self._custom_data)
        self._log("Listening for topics...")
        self._scan()
        if self._discovering:
            self._timer = self._node.create_timer(self._period, self._scan)
        self._log("Recording...")

    def _all_subscribed(self) -> bool:
        """Only listed topics are wanted and each of them is subscribed (or refused)."""
        return (self._regex is None and self._topics is not None
                and self._topics <= set(self._subscriptions) | self._refused | self._exclude)

    def _scan(self) -> None:
        """Subscribe to the wanted topics that have publishers now (the discovery step)."""
        node = self._node
        for name, types in node.get_topic_names_and_types():
            if name in self._subscriptions or name in self._refused or not self._wanted(name):
                continue
            infos = node.get_publishers_info_by_topic(name)
            if not infos:
                continue  # no offered QoS to adapt to yet (rosbag2: unpublished topics)
            if len(types) != 1:
                self._refuse(name, f"it has several types ({', '.join(types)})")
                continue
            try:
                cls = get_type(types[0], "msg")
            except ValueError as exc:
                self._refuse(name, str(exc))
                continue
            encoding, definition = message_definition(types[0])
            if encoding == "unknown":
                self._warn(f"Message definition for topic '{name}' with type '{types[0]}' "
                           "not found. Message definition will be left empty in bag.")
            hashes = {str(i.topic_type_hash) for i in infos}
            assert self._writer is not None
            self._writer.add_topic(Topic(
                name, types[0], [qos_dict(i.qos_profile) for i in infos],
                hashes.pop() if len(hashes) == 1 else "", encoding, definition))
            qos = self._qos_overrides.get(name) or subscription_qos(node, name, DEPTH, None,
                                                                    None)
            self._subscriptions[name] = node.create_subscription(
                cls, name, partial(self._on_message, name), qos, raw=True)
            self._log(f"Subscribed to topic '{name}'")
        if self._discovering and self._all_subscribed():
            self._log("All requested topics are subscribed. Stopping discovery...")
            self._discovering = False
            if self._timer is not None:
                node.destroy_timer(self._timer)
                self._timer = None

    def _on_message(self, topic: str, data: bytes, info: dict[str, Any]) -> None:
        recv = self._node.get_clock().now().nanoseconds
        if self._writer is not None and recv > 0:  # 0: sim time before the first /clock
            self._writer.write(topic, data, recv, info["source_timestamp"])

    def _refuse(self, name: str, why: str) -> None:
        self._refused.add(name)
        self._warn(f"Topic '{name}' will not be recorded: {why}")

    def _log(self, text: str) -> None:
        self._node.get_logger().info(text)

    def _warn(self, text: str) -> None:
        self._node.get_logger().warning(text)

    @property
    def node(self) -> Node:
        """The node that records (its subscriptions, and its executor's other work)."""
        return self._node

    def close(self) -> None:
        """Stop recording and write the bag's ``metadata.yaml``; later calls do nothing.

        The bag is finished first, so that it is complete even when rclpy is already shut
        down (Ctrl-C); the subscriptions go with the node then.
        """
        if self._writer is None:
            return
        writer, self._writer = self._writer, None
        writer.close()
        if rclpy.ok(context=self._node.context):
            if self._timer is not None:
                self._node.destroy_timer(self._timer)
            for sub in self._subscriptions.values():
                self._node.destroy_subscription(sub)
        self._timer = None
        self._log(f"Recording stopped: {writer.uri} "
                  f"({sum(t.message_count for t in writer.topics.values())} messages)")


def _spin_until_shutdown(executor: SingleThreadedExecutor, context: Context,
                         running: Callable[[], bool] = lambda: True) -> None:
    """Spin ``executor`` while ``running()`` and rcl is up.

    A signal (Ctrl-C, SIGTERM) ends it without error, also when it shut rcl down inside
    spin_once (rcl then raises "context is not valid"); any other error propagates.
    """
    try:
        while running() and rclpy.ok(context=context):
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:
        if rclpy.ok(context=context):
            raise


@contextmanager
def recording(out_dir: Path, node_name: str = "rosbag2_recorder",
              **options: Any) -> Iterator[BagRecorder]:
    """Record all (or ``options``-selected) topics on a node spun in a thread of its own.

    For a process whose own loops cannot spin for the recorder: rclpy must be initialized;
    the bag is finished on exit, also when rclpy was shut down meanwhile (Ctrl-C). Raises
    RuntimeError on exit when the recording thread stopped on an error (the bag is then
    cut short at that moment, though finished and readable).
    """
    node = rclpy.create_node(node_name, start_parameter_services=False, enable_rosout=False)
    executor = SingleThreadedExecutor(context=node.context)
    executor.add_node(node)
    stop = threading.Event()
    failed: list[Exception] = []

    def spin() -> None:
        try:     # Ctrl-C or SIGTERM ends it quietly: the caller finishes the bag
            _spin_until_shutdown(executor, node.context, lambda: not stop.is_set())
        except Exception as exc:  # noqa: BLE001 - reported to the caller on exit
            failed.append(exc)

    thread = threading.Thread(target=spin, name="bag_recorder", daemon=True)
    recorder: BagRecorder | None = None
    try:
        recorder = BagRecorder(node, out_dir, **options)
        recorder.start()
        thread.start()
        yield recorder
    finally:
        stop.set()
        if thread.is_alive():
            thread.join()
        if recorder is not None:
            recorder.close()
        executor.shutdown(timeout_sec=0)
        node.destroy_node()
    if failed:
        raise RuntimeError(f"the bag recorder stopped early ({failed[0]!r}): {out_dir} ends "
                           "there") from failed[0]


# --- ros2 bag record ----------------------------------------------------------------------
def _qos_overrides(path: Path) -> dict[str, QoSProfile]:
    """Read ``--qos-profile-overrides-path``: ``{topic: {policy: value, ...}}``.

    Policies as ``ros2 bag`` takes them: history, depth, reliability, durability,
    liveliness (names), deadline, lifespan, liveliness_lease_duration ({sec, nsec}),
    avoid_ros_namespace_conventions. ValueError naming the file for anything else.
    """
    enums = {"history": HistoryPolicy, "reliability": ReliabilityPolicy,
             "durability": DurabilityPolicy, "liveliness": LivelinessPolicy}
    times = ("deadline", "lifespan", "liveliness_lease_duration")
    try:
        data = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as exc:
        raise ValueError(f"cannot read QoS overrides {path}: {exc}") from None
    if not isinstance(data, dict):
        raise ValueError(f"{path}: expected a mapping of topic names to QoS policies")
    out = {}
    for topic, policies in data.items():
        if not isinstance(policies, dict):
            raise ValueError(f"{path}: '{topic}': expected a mapping of QoS policies")
        kwargs: dict[str, Any] = {"depth": DEPTH}
        for key, value in policies.items():
            try:
                if key in enums:
                    kwargs[key] = enums[key][str(value).upper()]
                elif key in times:
                    kwargs[key] = Duration(seconds=int(value["sec"]),
                                           nanoseconds=int(value["nsec"]))
                elif key == "depth":
                    kwargs[key] = int(value)
                elif key == "avoid_ros_namespace_conventions":
                    kwargs[key] = bool(value)
                else:
                    raise KeyError(key)
            except (KeyError, TypeError, ValueError):
                raise ValueError(f"{path}: '{topic}': invalid QoS policy {key}: {value!r}"
                                 ) from None
        out[str(topic)] = QoSProfile(**kwargs)
    return out


def _custom_data(items: Sequence[str]) -> dict[str, str]:
    """``KEY=VALUE`` pairs; a later key overrides an earlier one."""
    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise ValueError(f"--custom-data '{item}': expected KEY=VALUE")
        out[key] = value
    return out


def record(args: argparse.Namespace) -> int:
    """Record topics into a rosbag2 MCAP bag until Ctrl-C or SIGTERM."""
    if args.storage != STORAGE_ID:
        raise ValueError(f"storage '{args.storage}' is not available: "
                         f"ros2lite writes '{STORAGE_ID}' bags")
    everything = args.all or args.all_topics
    topics = [*args.topics_positional, *args.topics]
    if not (everything or topics or args.regex):
        raise ValueError("Need to specify at least one option out of --all, --all-topics, "
                         "--topics or --regex")
    uri = Path(args.output or datetime.datetime.now().strftime("rosbag2_%Y_%m_%d-%H_%M_%S"))
    options: dict[str, Any] = {
        "topics": None if everything else topics,
        "regex": None if everything else args.regex,
        "exclude_topics": args.exclude_topics,
        "exclude_regex": args.exclude_regex,
        "include_hidden": args.include_hidden_topics,
        "discovery": not args.no_discovery,
        "polling_interval": args.polling_interval / 1000.0,
        "qos_overrides": (_qos_overrides(args.qos_profile_overrides_path)
                          if args.qos_profile_overrides_path else None),
        "max_bag_size": args.max_bag_size,
        "max_bag_duration": args.max_bag_duration,
        "custom_data": _custom_data(args.custom_data),
    }
    rclpy.init()
    node = rclpy.create_node(
        args.node_name, start_parameter_services=False, enable_rosout=False,
        parameter_overrides=[Parameter("use_sim_time", value=args.use_sim_time)])
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    recorder: BagRecorder | None = None
    try:
        recorder = BagRecorder(node, uri, **options)
        recorder.start()
        _spin_until_shutdown(executor, node.context)   # Ctrl-C or SIGTERM: the normal end
    except KeyboardInterrupt:
        pass  # Ctrl-C before the loop (discovery, opening the bag): the normal end too
    finally:
        if recorder is not None:
            recorder.close()
        executor.shutdown(timeout_sec=0)
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


# --- ros2 bag info ------------------------------------------------------------------------
def read_metadata(bag: Path) -> dict[str, Any]:
    """The ``rosbag2_bagfile_information`` of a bag directory; ValueError if it has none."""
    path = bag / "metadata.yaml"
    if not path.is_file():
        raise ValueError(f"'{bag}' is not a rosbag2 bag: no metadata.yaml in it")
    try:
        info = yaml.safe_load(path.read_text())["rosbag2_bagfile_information"]
    except (yaml.YAMLError, KeyError, TypeError) as exc:
        raise ValueError(f"Exception on parsing info file: {path}: {exc}") from None
    return info


def _seconds(ns: int) -> str:
    """``S.NNNNNNNNN``: whole seconds and nine digits of nanoseconds, as rosbag2 prints."""
    return f"{ns // 1_000_000_000}.{ns % 1_000_000_000:09d}"


def _time_point(ns: int) -> str:
    """``Mon DD YYYY HH:MM:SS.NNNNNNNNN (S.NNNNNNNNN)`` in local time."""
    local = time.localtime(ns // 1_000_000_000)
    date = time.strftime("%b %e %Y %H:%M:%S", local)
    return f"{date}.{ns % 1_000_000_000:09d} ({_seconds(ns)})"


def _file_size(size: float) -> str:
    """``123 B``, ``12.3 KiB``... (1024 steps, one decimal above bytes)."""
    units = ("B", "KiB", "MiB", "GiB", "TiB")
    index = 0
    while size >= 1024 and index < len(units) - 1:
        size /= 1024
        index += 1
    return f"{size:.{0 if index == 0 else 1}f} {units[index]}"


def _is_service_event(topic: dict[str, Any]) -> bool:
    return topic["name"].endswith(_SERVICE_EVENT) and topic["type"].endswith("_Event")


def format_info(info: dict[str, Any], bag_size: int) -> str:
    """The text ``ros2 bag info`` (Jazzy) prints for a bag's metadata, less the last newline."""
    indent = " " * 19
    topics = [(t["topic_metadata"], t["message_count"]) for t in info["topics_with_message_count"]]
    services = [(m, n) for m, n in topics if _is_service_event(m)]
    topics = [(m, n) for m, n in topics if not _is_service_event(m)]
    start = info["starting_time"]["nanoseconds_since_epoch"]
    duration = info["duration"]["nanoseconds"]
    files = info["relative_file_paths"]
    lines = [
        "",
        "Files:             " + f"\n{indent}".join(files),
        f"Bag size:          {_file_size(bag_size)}",
        f"Storage id:        {info['storage_identifier']}",
        f"ROS Distro:        {info.get('ros_distro') or 'unknown'}",
        f"Duration:          {_seconds(duration)}s",
        f"Start:             {_time_point(start)}",
        f"End:               {_time_point(start + duration)}",
        f"Messages:          {info['message_count'] - sum(n for _, n in services)}",
        "Topic information: " + f"\n{indent}".join(
            f"Topic: {m['name']} | Type: {m['type']} | Count: {n} | "
            f"Serialization Format: {m['serialization_format']}" for m, n in topics),
        f"Service:           {len(services)}",
        "Service information: " + f"\n{indent}  ".join(
            f"Service: {m['name'][:-len(_SERVICE_EVENT)]} | "
            f"Type: {m['type'][:-len('_Event')]} | Event Count: {n} | "
            f"Serialization Format: {m['serialization_format']}" for m, n in services),
    ]
    return "\n".join(lines) + ("\n" if services else "")


def info_(args: argparse.Namespace) -> int:
    """Print the metadata of a bag (``-t``: only its topic names)."""
    if args.storage not in ("", STORAGE_ID):
        raise ValueError(f"storage '{args.storage}' is not available: "
                         f"ros2lite reads '{STORAGE_ID}' bags")
    bag = Path(args.bag_path)
    info = read_metadata(bag)
    # rosbag2 reports the size of the files in the bag directory, metadata.yaml included
    size = sum(p.stat().st_size for p in bag.iterdir() if p.is_file())
    try:
        text = "\n".join(t["topic_metadata"]["name"] for t in info["topics_with_message_count"]
                         if not _is_service_event(t["topic_metadata"])
                         ) if args.topic_name else format_info(info, size)
    except (KeyError, TypeError) as exc:
        raise ValueError(f"Exception on parsing info file: {bag / 'metadata.yaml'}: "
                         f"missing or bad {exc}") from None
    print(text)
    return 0


def add_parser(verbs: argparse._SubParsersAction) -> None:
    """Register ``bag`` and its sub-verbs ``record`` and ``info``."""
    parser = verbs.add_parser("bag", help="Various rosbag related sub-commands")
    sub = parser.add_subparsers(title="Commands", metavar="Call `ros2 bag <command> -h`")
    parser.set_defaults(func=lambda _a: parser.print_help() or 0)

    p = sub.add_parser("record", help="Record ROS data to a bag",
                       description="Record topics to a rosbag2 MCAP bag until Ctrl-C "
                                   "(ros2lite: topics only, no services).")
    p.add_argument("topics_positional", nargs="*", default=[], metavar="topics",
                   help="List of topics to record.")
    p.add_argument("--topics", nargs="+", default=[], metavar="TOPIC",
                   help="Space-delimited list of topics to record.")
    p.add_argument("-a", "--all", action="store_true",
                   help="Record all topics (ros2lite records no services). Hidden topics "
                        "only with --include-hidden-topics.")
    p.add_argument("--all-topics", action="store_true",
                   help="Record all topics. Without --include-hidden-topics, hidden topics "
                        "are not recorded.")
    p.add_argument("-e", "--regex", default=None,
                   help="Record only topics containing provided regular expression. Note: "
                        "--all or --all-topics will override --regex.")
    p.add_argument("--exclude-regex", default=None,
                   help="Exclude topics containing provided regular expression. Works on "
                        "top of --all, --all-topics, --topics or --regex.")
    p.add_argument("--exclude-topics", nargs="+", default=[], metavar="TOPIC",
                   help="List of topics not being recorded. Works on top of --all, "
                        "--all-topics, or --regex.")
    p.add_argument("--include-hidden-topics", action="store_true",
                   help="Include hidden topics in recording.")
    p.add_argument("--no-discovery", action="store_true",
                   help="Disables topic auto discovery during recording: only topics present "
                        "at startup will be recorded.")
    p.add_argument("-p", "--polling-interval", type=int, default=100,
                   help="Time in ms to wait between querying available topics for "
                        "recording. It has no effect if --no-discovery is enabled.")
    p.add_argument("-o", "--output", default=None,
                   help="Destination of the bagfile to create, defaults to a timestamped "
                        "folder in the current directory.")
    p.add_argument("-s", "--storage", default=STORAGE_ID,
                   help=f"Storage identifier to be used, defaults to '{STORAGE_ID}' "
                        "(the only one ros2lite writes).")
    p.add_argument("-b", "--max-bag-size", type=int, default=0,
                   help="Maximum size in bytes before the bagfile will be split. Default: 0, "
                        "recording written in single bagfile and splitting is disabled.")
    p.add_argument("-d", "--max-bag-duration", type=int, default=0,
                   help="Maximum duration in seconds before the bagfile will be split. "
                        "Default: 0, recording written in single bagfile and splitting is "
                        "disabled. If both splitting by size and duration are enabled, the "
                        "bag will split at whichever threshold is reached first.")
    p.add_argument("--qos-profile-overrides-path", type=Path, default=None,
                   help="Path to a yaml file defining overrides of the QoS profile for "
                        "specific topics.")
    p.add_argument("--use-sim-time", action="store_true",
                   help="Use simulation time for message timestamps by subscribing to the "
                        "/clock topic. Until first /clock message is received, no messages "
                        "will be written to bag.")
    p.add_argument("--node-name", default="rosbag2_recorder",
                   help="Specify the recorder node name. Default is rosbag2_recorder.")
    p.add_argument("--custom-data", nargs="+", default=[], metavar="KEY=VALUE",
                   help="Store the custom data in metadata.yaml under "
                        "\"rosbag2_bagfile_information/custom_data\". The key=value pair can "
                        "appear more than once. The last value will override the former ones.")
    p.set_defaults(func=record)

    p = sub.add_parser("info", help="Print information about a bag to the screen")
    p.add_argument("bag_path", help="Bag to open")
    p.add_argument("-s", "--storage", default="",
                   help="Storage implementation of bag. By default attempts to detect "
                        "automatically - use this argument to override.")
    p.add_argument("-t", "--topic-name", action="store_true", help="Only display topic names.")
    p.set_defaults(func=info_)
