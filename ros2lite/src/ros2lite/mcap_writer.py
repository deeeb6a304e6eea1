"""The rosbag2 storage side of ``ros2 bag``: MCAP files and ``metadata.yaml`` as Jazzy writes.

A bag is a directory ``DIR`` holding ``DIR_0.mcap`` (``DIR_1.mcap``... after splits) and
``metadata.yaml`` (``rosbag2_bagfile_information`` version 9). Each MCAP file has the
``ros2`` profile, one schema per type (``ros2msg``: the ``.msg`` text followed by the
definitions it depends on, as rosbag2's LocalMessageDefinitionSource concatenates them),
one ``cdr`` channel per topic with the ``offered_qos_profiles`` and ``topic_type_hash``
metadata of rosbag2_storage_mcap, and a ``rosbag2`` metadata record with ``ROS_DISTRO``.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import yaml
from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
from mcap.writer import CompressionType, Writer
from rclpy.qos import QoSProfile

from ros2lite import __version__

METADATA_VERSION = 9  # rosbag2 Jazzy: QoS policies as names, offered_qos_profiles as a list
STORAGE_ID = "mcap"
SERIALIZATION_FORMAT = "cdr"
MIN_SPLIT_SIZE = 1024  # B, rosbag2_storage_mcap's get_minimum_split_file_size
# The ROS 2 wheels are Jazzy's and, unlike /opt/ros/jazzy/setup.bash, set no ROS_DISTRO.
ROS_DISTRO = os.environ.get("ROS_DISTRO") or "jazzy"
# rosbag2 starts a bag (and each file) at the largest time and lowers it per message.
NO_TIME = 2**63 - 1
_CHUNK_SIZE = 768 * 1024  # B, libmcap's default chunk size, the one rosbag2 writes with
_SEPARATOR = "=" * 80 + "\n"
# rosbag2's field-type and include patterns and its primitive list (wstring is not in it).
_MSG_FIELD_TYPE = re.compile(r"(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+")
_IDL_INCLUDE = re.compile(r'(?:^|\n)#include\s+(?:"|<)([a-zA-Z0-9_/]+)\.idl(?:"|>)')
_PRIMITIVES = frozenset({
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
    "int32", "uint32", "int64", "uint64", "string",
})
_ROS_NAME = "[a-zA-Z][a-zA-Z0-9_]*"
_TYPE_NAME = re.compile(rf"^({_ROS_NAME})/(?:({_ROS_NAME})/)?({_ROS_NAME})$")
_MAX_DEPTH = 50


class _NotFound(Exception):
    """A definition file of the type or of one of its dependencies is missing."""


def message_definition(type_name: str) -> tuple[str, str]:
    """``(encoding, text)`` of a type's schema as rosbag2 stores it.

    ``ros2msg``: the ``.msg`` text, then for each dependency (sorted, depth first, each
    once) a newline, 80 ``=``, ``MSG: pkg/Name`` and its text. Without ``.msg`` files
    ``ros2idl`` from the ``.idl`` files; ``("unknown", "")`` when neither is found.
    """
    try:
        return "ros2msg", _full_text(type_name, "msg")
    except _NotFound:
        pass
    try:
        return "ros2idl", _delimiter(type_name, "idl") + _full_text(type_name, "idl")
    except _NotFound:
        return "unknown", ""


def _delimiter(type_name: str, fmt: str) -> str:
    return f"{_SEPARATOR}{fmt.upper()}: {type_name}\n"


def _full_text(root: str, fmt: str) -> str:
    """The definition of ``root`` and its dependencies in format ``msg`` or ``idl``."""
    seen: set[str] = set()

    def append(type_name: str, depth: int) -> str:
        if depth <= 0:
            raise _NotFound(f"recursion too deep resolving {root}")
        text, package = _definition_file(type_name, fmt)
        if fmt == "msg":
            deps = {t if "/" in t else f"{package}/{t}"
                    for t in _MSG_FIELD_TYPE.findall(text) if t not in _PRIMITIVES}
        else:
            deps = set(_IDL_INCLUDE.findall(text))
        for dep in sorted(deps):
            if dep not in seen:
                seen.add(dep)
                text += "\n" + _delimiter(dep, fmt) + append(dep, depth - 1)
        return text

    return append(root, _MAX_DEPTH)


def _definition_file(type_name: str, fmt: str) -> tuple[str, str]:
    """Text and package of ``pkg/Name`` (a ``msg``) or ``pkg/kind/Name``; _NotFound."""
    match = _TYPE_NAME.match(type_name)
    if match is None:
        raise _NotFound(type_name)
    package, kind, name = match.group(1), match.group(2) or "msg", match.group(3)
    try:
        share = Path(get_package_share_directory(package))
    except PackageNotFoundError:
        raise _NotFound(type_name) from None
    path = share / kind / f"{name}.{fmt}"
    if not path.is_file():
        raise _NotFound(type_name)
    return path.read_text(), package


def _time(ns: int) -> dict[str, int]:
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def qos_dict(qos: QoSProfile) -> dict[str, Any]:
    """A QoS profile as rosbag2 serializes it from metadata version 9 on (policy names)."""
    return {
        "history": qos.history.name.lower(),
        "depth": qos.depth,
        "reliability": qos.reliability.name.lower(),
        "durability": qos.durability.name.lower(),
        "deadline": _time(qos.deadline.nanoseconds),
        "lifespan": _time(qos.lifespan.nanoseconds),
        "liveliness": qos.liveliness.name.lower(),
        "liveliness_lease_duration": _time(qos.liveliness_lease_duration.nanoseconds),
        "avoid_ros_namespace_conventions": qos.avoid_ros_namespace_conventions,
    }


class _Dumper(yaml.SafeDumper):
    """Block YAML as yaml-cpp writes it: sequences indented under their key, ``""``, ``~``."""

    def increase_indent(self, flow: bool = False, indentless: bool = False) -> None:
        """Never indentless: ``key:\\n  - item`` rather than ``key:\\n- item``."""
        super().increase_indent(flow, False)


_Dumper.add_representer(
    str, lambda d, s: d.represent_scalar("tag:yaml.org,2002:str", s, style='"' if not s else None))
_Dumper.add_representer(type(None), lambda d, _: d.represent_scalar("tag:yaml.org,2002:null", "~"))


def dump_yaml(data: object) -> str:
    """YAML text of ``data`` in yaml-cpp's layout (keys in insertion order, no wrapping)."""
    return yaml.dump(data, Dumper=_Dumper, sort_keys=False, default_flow_style=False,
                     allow_unicode=True, width=float("inf"))


@dataclass
class Topic:
    """A recorded topic: rosbag2's TopicMetadata plus the schema of its type."""

    name: str
    type: str
    offered_qos_profiles: list[dict[str, Any]]
    type_description_hash: str
    encoding: str  # of the schema: ros2msg, ros2idl or unknown
    definition: str
    message_count: int = 0


@dataclass
class _File:
    """One storage file of the bag and its FileInformation."""

    path: str
    stream: IO[bytes]
    writer: Writer
    schemas: dict[str, int] = field(default_factory=dict)  # type -> schema id
    channels: dict[str, int] = field(default_factory=dict)  # topic -> channel id
    starting_time: int = NO_TIME
    duration: int = 0
    message_count: int = 0


class BagWriter:
    """Writes one rosbag2 bag directory; topics can be added while recording.

    ``max_bag_size`` (B) and ``max_bag_duration`` (ns) split the bag into further files
    as rosbag2 does (0: no split). Not thread safe: call it from one thread.
    """

    def __init__(self, uri: Path, max_bag_size: int = 0, max_bag_duration: int = 0,
                 custom_data: dict[str, str] | None = None) -> None:
        """Create the bag directory and its first file; ValueError if it already exists."""
        if max_bag_size and max_bag_size < MIN_SPLIT_SIZE:
            raise ValueError(f"Invalid bag splitting size given. Please provide a value "
                             f"greater than {MIN_SPLIT_SIZE}. Specified value of {max_bag_size}")
        if uri.exists():
            raise ValueError(f"Output folder '{uri}' already exists.")
        uri.mkdir(parents=True)
        self.uri = uri
        self._max_size, self._max_duration = max_bag_size, max_bag_duration
        self._custom_data = custom_data or {}
        self.topics: dict[str, Topic] = {}
        self._files: list[_File] = []
        self._closed = False
        self._open_file()

    def _open_file(self) -> None:
        """Start storage file ``DIR_<n>.mcap`` with every topic known so far."""
        path = f"{self.uri.name}_{len(self._files)}.{STORAGE_ID}"
        stream = (self.uri / path).open("wb")
        writer = Writer(stream, chunk_size=_CHUNK_SIZE, compression=CompressionType.NONE)
        writer.start(profile="ros2", library=f"ros2lite {__version__}")
        writer.add_metadata("rosbag2", {"ROS_DISTRO": ROS_DISTRO})
        self._files.append(_File(path, stream, writer))
        for topic in self.topics.values():
            self._add_channel(topic)

    def _add_channel(self, topic: Topic) -> None:
        current = self._files[-1]
        if topic.type not in current.schemas:
            current.schemas[topic.type] = current.writer.register_schema(
                topic.type, topic.encoding, topic.definition.encode())
        schema = current.schemas[topic.type]
        current.channels[topic.name] = current.writer.register_channel(
            topic.name, SERIALIZATION_FORMAT, schema,
            {"offered_qos_profiles": dump_yaml(topic.offered_qos_profiles).rstrip("\n"),
             "topic_type_hash": topic.type_description_hash})

    def add_topic(self, topic: Topic) -> None:
        """Register a topic (and its type's schema once per file); ValueError if known."""
        if topic.name in self.topics:
            raise ValueError(f"topic '{topic.name}' is already in the bag")
        self.topics[topic.name] = topic
        self._add_channel(topic)

    def write(self, topic: str, data: bytes, recv_time: int, send_time: int) -> None:
        """Write one serialized message received at ``recv_time`` (ns), sent at ``send_time``."""
        current = self._files[-1]
        if current.message_count and (
                (self._max_size and current.stream.tell() >= self._max_size)
                or (self._max_duration and recv_time - current.starting_time > self._max_duration)):
            self._close_file()
            self._open_file()
            current = self._files[-1]
        current.writer.add_message(current.channels[topic], recv_time, data, send_time)
        current.starting_time = min(current.starting_time, recv_time)
        current.duration = max(current.duration, recv_time - current.starting_time)
        current.message_count += 1
        self.topics[topic].message_count += 1

    def _close_file(self) -> None:
        self._files[-1].writer.finish()
        self._files[-1].stream.close()

    def metadata(self) -> dict[str, Any]:
        """The ``rosbag2_bagfile_information`` of what was written so far."""
        start = min(f.starting_time for f in self._files)
        end = max((f.starting_time + f.duration for f in self._files if f.message_count),
                  default=start)
        topics = [{
            "topic_metadata": {
                "name": t.name, "type": t.type, "serialization_format": SERIALIZATION_FORMAT,
                "offered_qos_profiles": t.offered_qos_profiles,
                "type_description_hash": t.type_description_hash,
            },
            "message_count": t.message_count,
        } for t in self.topics.values()]
        return {
            "version": METADATA_VERSION,
            "storage_identifier": STORAGE_ID,
            "duration": {"nanoseconds": end - start},
            "starting_time": {"nanoseconds_since_epoch": start},
            "message_count": sum(t.message_count for t in self.topics.values()),
            "topics_with_message_count": topics,
            "compression_format": "",
            "compression_mode": "",
            "relative_file_paths": [f.path for f in self._files],
            "files": [{
                "path": f.path,
                "starting_time": {"nanoseconds_since_epoch": f.starting_time},
                "duration": {"nanoseconds": f.duration},
                "message_count": f.message_count,
            } for f in self._files],
            "custom_data": self._custom_data or None,
            "ros_distro": ROS_DISTRO,
        }

    def close(self) -> None:
        """Finish the last MCAP file and write ``metadata.yaml``; later calls do nothing."""
        if self._closed:
            return
        self._closed = True
        self._close_file()
        text = dump_yaml({"rosbag2_bagfile_information": self.metadata()})
        (self.uri / "metadata.yaml").write_text(text)
