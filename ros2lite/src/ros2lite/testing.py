"""Reading a recorded bag back with an independent library, for tests of what records.

Like ``numpy.testing``: helpers for the project's tests (core and ROS packages alike), not
used by the verbs. They need the ``test`` extra (rosbags); the import fails without it.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_types_from_msg, get_typestore


def bag_metadata(bag: Path) -> dict[str, Any]:
    """The bag's ``rosbag2_bagfile_information`` (its metadata.yaml)."""
    return yaml.safe_load((Path(bag) / "metadata.yaml").read_text())[
        "rosbag2_bagfile_information"]


def read_bag(bag: Path) -> dict[str, list[tuple[int, Any]]]:
    """Every message of the bag by topic as (log time ns, message), read and decoded by
    rosbags, not by the library that wrote it; types that rosbags' Jazzy store lacks (the
    project's own) are registered from the bag's schema text."""
    store = get_typestore(Stores.ROS2_JAZZY)
    out: dict[str, list[tuple[int, Any]]] = {}
    with Reader(Path(bag)) as reader:
        for conn in reader.connections:
            if conn.msgtype not in store.fielddefs:
                store.register(get_types_from_msg(conn.msgdef.data, conn.msgtype))
            out[conn.topic] = []
        for conn, stamp, raw in reader.messages():
            out[conn.topic].append((stamp, store.deserialize_cdr(raw, conn.msgtype)))
    return out
