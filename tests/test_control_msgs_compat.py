"""The workspace's control_msgs stands in for ROS 2's: the same types, byte for byte on the wire."""

import json
from pathlib import Path

import pytest

packages = pytest.importorskip("ament_index_python.packages")
pytest.importorskip("control_msgs.action",
                    reason="control_msgs not built: run `make setup; . ./env.sh`")

from builtin_interfaces.msg import Duration  # noqa: E402
from rclpy.serialization import deserialize_message, serialize_message  # noqa: E402
from trajectory_msgs.msg import JointTrajectoryPoint  # noqa: E402

from control_msgs.action import FollowJointTrajectory  # noqa: E402
from control_msgs.msg import JointComponentTolerance, JointTolerance  # noqa: E402

# ros-controls/control_msgs on Jazzy, RIHS01 of their type descriptions, as rmw endpoints
# advertise them: a joint_trajectory_controller or MoveIt on a system ROS 2 matches on
# these (the feedback topic carries FollowJointTrajectory_FeedbackMessage). No Jazzy release
# (5.0.0 .. 5.10.0) changed these interfaces. Recorded in rosidl_generator_c's output for a
# build of upstream control_msgs against ROS 2 Rolling of early 2024 (github.com/saahu27/
# aprs, aprs_ws/build/control_msgs/rosidl_generator_c/control_msgs/action/detail/
# follow_joint_trajectory__description.c: its get_type_hash and EXPECTED_HASH constants).
JAZZY_HASHES = {
    "control_msgs/action/FollowJointTrajectory":
        "RIHS01_738ebcb7a2d7cfa42f9f1001cc99ce3a4383d1cfe508015d9be8485e4b1c66f6",
    "control_msgs/action/FollowJointTrajectory_Goal":
        "RIHS01_8a9060704b269608f5a340934cc26e66869dd14bdac29e2e7fd9ec8b9882d205",
    "control_msgs/action/FollowJointTrajectory_Result":
        "RIHS01_8002e99ed2c14c6faa522f2a93c26d744c5982f254f9e98ff9c6f19789bdb220",
    "control_msgs/action/FollowJointTrajectory_Feedback":
        "RIHS01_3fd0aaecf71725121ae1ff7f01098a5e0da581e672be18a6b2c286cb43d96b49",
    "control_msgs/action/FollowJointTrajectory_FeedbackMessage":
        "RIHS01_80398fcb9674a79081a9906e2ccf0c804dd7cb15e22e362e606ee87186beab71",
    "control_msgs/msg/JointTolerance":
        "RIHS01_c254f9cece0f3b733017b6990fd46d1326e25242d6b8844398c97d9a88e7d648",
    "control_msgs/msg/JointComponentTolerance":
        "RIHS01_739ea7566931944d33830fa10f1bf5e7a7fbdc3172bce7a7eaac642bd6e3ffa4",
}


def _hashes(interface):
    share = Path(packages.get_package_share_directory("control_msgs"))
    hashes = json.loads((share / f"{interface}.json").read_text())["type_hashes"]
    return {h["type_name"]: h["hash_string"] for h in hashes}


def test_follow_joint_trajectory_has_the_type_hashes_of_ros2_jazzy():
    hashes = _hashes("action/FollowJointTrajectory")
    assert {name: hashes[name] for name in JAZZY_HASHES} == JAZZY_HASHES


def test_joint_tolerances_have_the_type_hashes_of_ros2_jazzy():
    for name in ("JointTolerance", "JointComponentTolerance"):
        type_name = f"control_msgs/msg/{name}"
        assert _hashes(f"msg/{name}")[type_name] == JAZZY_HASHES[type_name]


def test_goal_with_a_trajectory_round_trips_through_cdr():
    goal = FollowJointTrajectory.Goal()
    goal.trajectory.header.frame_id = "base_link"
    goal.trajectory.joint_names = ["shoulder_pan_joint", "elbow_joint"]
    goal.trajectory.points = [
        JointTrajectoryPoint(positions=[0.0, -1.5], velocities=[0.0, 0.0],
                             time_from_start=Duration(sec=0)),
        JointTrajectoryPoint(positions=[0.4, -1.2], velocities=[0.1, 0.05],
                             time_from_start=Duration(sec=2, nanosec=500_000_000)),
    ]
    goal.path_tolerance = [JointTolerance(name="elbow_joint", position=0.05)]
    goal.component_goal_tolerance = [JointComponentTolerance(
        joint_name="base", component=JointComponentTolerance.TRANSLATION, position=0.01)]
    goal.goal_time_tolerance = Duration(nanosec=200_000_000)

    data = serialize_message(goal)
    assert isinstance(data, bytes) and len(data) > 0
    back = deserialize_message(data, FollowJointTrajectory.Goal)
    assert back == goal
    assert list(back.trajectory.points[1].positions) == [0.4, -1.2]
    assert back.trajectory.points[1].time_from_start.nanosec == 500_000_000


def test_result_codes_are_jazzys():
    result = FollowJointTrajectory.Result
    assert (result.SUCCESSFUL, result.INVALID_GOAL, result.INVALID_JOINTS,
            result.OLD_HEADER_TIMESTAMP, result.PATH_TOLERANCE_VIOLATED,
            result.GOAL_TOLERANCE_VIOLATED) == (0, -1, -2, -3, -4, -5)
