"""QoS as ros2cli (Jazzy) chooses it: the ``--qos-*`` options, presets and auto-detection."""

from __future__ import annotations

import argparse
import copy
from collections.abc import Sequence

from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    LivelinessPolicy,
    QoSPresetProfiles,
    QoSProfile,
    ReliabilityPolicy,
)

_OVERRIDES = ("qos_depth", "qos_history", "qos_reliability", "qos_durability",
              "qos_liveliness", "qos_liveliness_lease_duration_seconds")


def add_qos_arguments(parser: argparse.ArgumentParser, entity: str, default_profile: str) -> None:
    """ros2cli's ``--qos-profile`` and the ``--qos-*`` options overriding its policies."""
    default = QoSPresetProfiles.get_from_short_key(default_profile)
    parser.add_argument("--qos-profile", choices=QoSPresetProfiles.short_keys(),
                        default=default_profile,
                        help=f"Quality of service preset profile to {entity} with "
                             f"(default: {default_profile})")
    override = "(overrides the value of --qos-profile, default: {})"
    parser.add_argument("--qos-depth", metavar="N", type=int, default=None,
                        help=f"Queue size setting to {entity} with "
                             + override.format(default.depth))
    parser.add_argument("--qos-history", choices=HistoryPolicy.short_keys(),
                        help=f"History of samples setting to {entity} with "
                             + override.format(default.history.short_key))
    parser.add_argument("--qos-reliability", choices=ReliabilityPolicy.short_keys(),
                        help=f"Quality of service reliability setting to {entity} with "
                             + override.format(default.reliability.short_key))
    parser.add_argument("--qos-durability", choices=DurabilityPolicy.short_keys(),
                        help=f"Quality of service durability setting to {entity} with "
                             + override.format(default.durability.short_key))
    parser.add_argument("--qos-liveliness", choices=LivelinessPolicy.short_keys(),
                        help=f"Quality of service liveliness setting to {entity} with "
                             + override.format(default.liveliness.short_key))
    parser.add_argument("--qos-liveliness-lease-duration-seconds", type=float, default=None,
                        help=f"Quality of service liveliness lease duration setting to {entity} "
                             "with " + override.format(default.liveliness_lease_duration))


def preset(name: str) -> QoSProfile:
    """A copy of rclpy's preset profile ``name`` (e.g. ``sensor_data``), safe to modify."""
    return copy.copy(QoSPresetProfiles.get_from_short_key(name))


def profile_from_args(args: argparse.Namespace) -> QoSProfile:
    """The ``--qos-profile`` preset with the given ``--qos-*`` overrides applied."""
    profile = preset(args.qos_profile)
    if args.qos_history:
        profile.history = HistoryPolicy.get_from_short_key(args.qos_history)
    if args.qos_durability:
        profile.durability = DurabilityPolicy.get_from_short_key(args.qos_durability)
    if args.qos_reliability:
        profile.reliability = ReliabilityPolicy.get_from_short_key(args.qos_reliability)
    if args.qos_liveliness:
        profile.liveliness = LivelinessPolicy.get_from_short_key(args.qos_liveliness)
    lease = args.qos_liveliness_lease_duration_seconds
    if lease is not None and lease >= 0:
        profile.liveliness_lease_duration = Duration(seconds=lease)
    if args.qos_depth is not None and args.qos_depth >= 0:
        profile.depth = args.qos_depth
    elif profile.durability == DurabilityPolicy.TRANSIENT_LOCAL and profile.depth == 0:
        profile.depth = 1  # a transient-local reader needs room for the history it is sent
    return profile


def adapt_to_publishers(profile: QoSProfile, offered: Sequence[QoSProfile],
                        report: bool = False) -> QoSProfile:
    """``profile`` made to match all the publishers' ``offered`` QoS, as ros2cli does.

    Reliable (transient local) only when every publisher offers it, so that the
    subscription connects to all of them; with ``report`` a mixed set is reported as
    ros2cli reports it. Without publishers the profile is returned unchanged.
    """
    if not offered:
        return profile
    reliable = sum(q.reliability == ReliabilityPolicy.RELIABLE for q in offered)
    latched = sum(q.durability == DurabilityPolicy.TRANSIENT_LOCAL for q in offered)
    if reliable == len(offered):
        profile.reliability = ReliabilityPolicy.RELIABLE
    else:
        if reliable and report:
            print("Some, but not all, publishers are offering QoSReliabilityPolicy.RELIABLE. "
                  "Falling back to QoSReliabilityPolicy.BEST_EFFORT as it will connect to "
                  "all publishers")
        profile.reliability = ReliabilityPolicy.BEST_EFFORT
    if latched == len(offered):
        profile.durability = DurabilityPolicy.TRANSIENT_LOCAL
    else:
        if latched and report:
            print("Some, but not all, publishers are offering "
                  "QoSDurabilityPolicy.TRANSIENT_LOCAL. Falling back to "
                  "QoSDurabilityPolicy.VOLATILE as it will connect to all publishers")
        profile.durability = DurabilityPolicy.VOLATILE
    return profile


def choose_qos(node: Node, topic: str, args: argparse.Namespace) -> QoSProfile:
    """The subscription QoS of ``topic echo``: explicit ``--qos-*`` options, else auto.

    Any ``--qos-*`` option gives the preset with the overrides and no adaptation.
    Otherwise the preset (``sensor_data``: best effort, which receives from reliable and
    best-effort publishers alike) is adapted to the publishers known now.
    """
    if any(getattr(args, name) is not None for name in _OVERRIDES):
        return profile_from_args(args)
    offered = [info.qos_profile for info in node.get_publishers_info_by_topic(topic)]
    return adapt_to_publishers(preset(args.qos_profile), offered, report=True)
