"""The workspace's tf2_msgs stands in for ROS 2's: the same type, byte for byte on the wire."""

import json
from pathlib import Path

import pytest

packages = pytest.importorskip("ament_index_python.packages")
pytest.importorskip("tf2_msgs.msg", reason="tf2_msgs not built: run `make setup; . ./env.sh`")

# geometry2's tf2_msgs/msg/TFMessage on Jazzy, as rmw endpoints advertise it (RIHS01 of
# its type description): RViz, tf2 and rosbag2 on a system ROS 2 match on this hash
JAZZY_TFMESSAGE_HASH = "RIHS01_e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087"


def test_tfmessage_has_the_type_hash_of_ros2_jazzy():
    share = Path(packages.get_package_share_directory("tf2_msgs"))
    hashes = json.loads((share / "msg/TFMessage.json").read_text())["type_hashes"]
    assert {h["type_name"]: h["hash_string"] for h in hashes}["tf2_msgs/msg/TFMessage"] == (
        JAZZY_TFMESSAGE_HASH)
