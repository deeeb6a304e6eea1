"""
End-to-end tests of sim_node: a real process, real DDS, topics and services from this test.

The node runs on a private ROS domain (``ROS_DOMAIN_ID`` + 0) with discovery on loopback;
every wait is bounded and the node is always stopped.
"""

import math
import os

import numpy as np
import pytest
from fourpin_ros.conversions import msg_to_image, msg_to_polygon, polygon_to_msg
from fourpin_ros.processes import ClientGraph
from geometry_msgs.msg import Vector3
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import CameraInfo, Image, JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from fourpin import config, kinematics
from fourpin import polygon as fp_polygon
from fourpin.gripper import JOINT_NAMES as GRIPPER_JOINTS
from fourpin.gripper import default_spec, params_from_joints
from fourpin.vision.camera import CameraModel
from fourpin_msgs.msg import GripperCommand
from fourpin_msgs.srv import Disturb, GraspState, SpawnObject

DOMAIN = int(os.environ.get('ROS_DOMAIN_ID', '100')) % 232
CAMERA_RATE = 10.0  # Hz


class Graph(ClientGraph):
    """The test's node (subscriptions keep the latest messages) and the sim process."""

    def __init__(self, procs, node, executor):
        """Subscribe to the sim's outputs."""
        super().__init__(procs, node, executor)
        self.images, self.infos, self.joints = [], [], []
        node.create_subscription(Image, '/camera/image_raw', self.images.append,
                                 qos_profile_sensor_data)
        node.create_subscription(CameraInfo, '/camera/camera_info', self.infos.append,
                                 qos_profile_sensor_data)
        node.create_subscription(JointState, '/joint_states', self.joints.append, 10)
        self.trajectory = node.create_publisher(
            JointTrajectory, '/scaled_joint_trajectory_controller/joint_trajectory', 10)
        self.gripper = node.create_publisher(GripperCommand, '/fourpin_gripper/command', 10)

    def joint_positions(self, names):
        """Latest positions of the named joints."""
        msg = self.joints[-1]
        pos = dict(zip(msg.name, msg.position, strict=True))
        return np.array([pos[n] for n in names])


@pytest.fixture(scope='module')
def graph(tmp_path_factory):
    """Run sim_node for the module's tests; stop it afterwards whatever happened."""
    with Graph.private(tmp_path_factory.mktemp('sim_node'), DOMAIN, 'test_sim_node') as g:
        g.procs.start('fourpin_sim', 'sim_node', ['-p', f'camera_rate:={CAMERA_RATE}'])
        assert g.spin_until(lambda: g.joints and g.images, 90.0), 'sim_node published nothing'
        assert g.spin_until(lambda: g.trajectory.get_subscription_count() > 0
                            and g.gripper.get_subscription_count() > 0, 30.0), \
            'sim_node does not subscribe to the arm and gripper commands'
        yield g


def test_camera_image_shape_and_rate(graph):
    """256x256 rgb8 images arrive at about the configured rate, with matching intrinsics."""
    cam = CameraModel.from_config()
    graph.images.clear()
    graph.spin_until(lambda: False, 3.0)
    n = len(graph.images)
    # A loose bound: the rate parameter is honoured (not a speed test; see bench/).
    assert 0.4 * 3.0 * CAMERA_RATE <= n <= 1.6 * 3.0 * CAMERA_RATE + 1
    rgb = msg_to_image(graph.images[-1])
    assert rgb.shape == (cam.height, cam.width, 3)
    assert graph.images[-1].encoding == 'rgb8'
    assert graph.infos and np.allclose(np.reshape(graph.infos[-1].k, (3, 3)), cam.K)


def test_joint_states_list_arm_then_gripper(graph):
    """/joint_states names the six UR5e joints first, then the gripper's."""
    names = list(graph.joints[-1].name)
    assert names[:6] == list(kinematics.JOINT_NAMES)
    assert set(GRIPPER_JOINTS) <= set(names[6:])


def test_spawn_named_and_random_objects(graph):
    """/sim/spawn_object places a named shape or a seeded random one and reports it."""
    res = graph.call(SpawnObject, '/sim/spawn_object',
                     SpawnObject.Request(shape='cross', seed=3, random_pose=True))
    assert res.success, res.message
    assert res.object_name == 'cross' and len(msg_to_polygon(res.polygon)) >= 4
    res2 = graph.call(SpawnObject, '/sim/spawn_object',
                      SpawnObject.Request(shape='', seed=7, random_pose=True))
    assert res2.success, res2.message
    assert res2.object_name != 'cross'


def test_spawn_a_polygon_and_refuse_a_bad_one(graph):
    """/sim/spawn_object takes the user's own outline (object frame, m), validated."""
    square = [[-0.02, -0.015], [0.02, -0.015], [0.02, 0.015], [-0.02, 0.015]]
    res = graph.call(SpawnObject, '/sim/spawn_object', SpawnObject.Request(
        polygon=polygon_to_msg(np.array(square)), random_pose=True))
    assert res.success, res.message
    assert res.object_name.startswith('polygon_')
    assert abs(abs(fp_polygon.area(msg_to_polygon(res.polygon))) - 0.04 * 0.03) < 1e-9
    bowtie = [[0.0, 0.0], [0.03, 0.03], [0.03, 0.0], [0.0, 0.03]]
    bad = graph.call(SpawnObject, '/sim/spawn_object', SpawnObject.Request(
        polygon=polygon_to_msg(np.array(bowtie)), random_pose=True))
    assert not bad.success and 'self-intersection' in bad.message
    both = graph.call(SpawnObject, '/sim/spawn_object', SpawnObject.Request(
        shape='H', polygon=polygon_to_msg(np.array(square)), random_pose=True))
    assert not both.success and 'not both' in both.message


@pytest.mark.parametrize('request_fields, reason', [
    ({'shape': 'blob', 'random_pose': True}, 'blob'),
    ({'shape': 'H', 'x': math.nan, 'y': 0.0}, 'finite'),
    ({'shape': 'H', 'x': 5.0, 'y': 5.0}, 'table'),
])
def test_bad_spawn_requests_get_clear_errors(graph, request_fields, reason):
    """Unknown shapes, NaN and off-table poses are refused; the node keeps serving."""
    res = graph.call(SpawnObject, '/sim/spawn_object', SpawnObject.Request(**request_fields))
    assert not res.success and reason in res.message
    ok = graph.call(SpawnObject, '/sim/spawn_object',
                    SpawnObject.Request(shape='H', seed=1, random_pose=True))
    assert ok.success, ok.message


@pytest.mark.parametrize('request_fields', [
    {'force_min': 3.0, 'force_max': 1.0, 'duration': 1.0},
    {'force_min': math.nan, 'force_max': 1.0, 'duration': 1.0},
    {'force_min': 0.0, 'force_max': 1.0, 'duration': -1.0},
])
def test_bad_disturb_requests_get_clear_errors(graph, request_fields):
    """Invalid force ranges and durations answer success false with a reason."""
    res = graph.call(Disturb, '/sim/disturb', Disturb.Request(**request_fields))
    assert not res.success and res.message


def test_certify_refuses_when_nothing_is_grasped(graph):
    """The certify mode needs a lifted object; it answers with the reason."""
    ok = graph.call(SpawnObject, '/sim/spawn_object',
                    SpawnObject.Request(shape='H', seed=1, random_pose=True))
    assert ok.success, ok.message
    res = graph.call(Disturb, '/sim/disturb', Disturb.Request(certify=True))
    assert not res.success and 'nothing is grasped' in res.message


def test_arm_follows_a_joint_trajectory(graph):
    """A JointTrajectory on the UR driver's topic moves the arm to its last point."""
    start = graph.joint_positions(kinematics.JOINT_NAMES)
    goal = start + np.array([0.1, -0.05, 0.05, 0.0, 0.0, 0.2])
    msg = JointTrajectory(joint_names=list(kinematics.JOINT_NAMES))
    msg.points.append(JointTrajectoryPoint(positions=goal.tolist()))
    msg.points[-1].time_from_start.sec = 1
    graph.trajectory.publish(msg)
    assert graph.spin_until(lambda: np.abs(graph.joint_positions(kinematics.JOINT_NAMES)
                                           - goal).max() < 0.01, 30.0)


def test_gripper_follows_commands_and_ignores_bad_ones(graph):
    """A valid GripperCommand sets p1, p2, r and q; an out-of-range one changes nothing."""
    spec = default_spec()
    q_open = spec.ranges['q'][1]
    graph.gripper.publish(GripperCommand(p1=0.03, p2=0.05, q=q_open, r=0.01, max_effort=0.0))

    def params():
        return params_from_joints(graph.joint_positions(GRIPPER_JOINTS))

    def reached():
        p = params()
        return np.allclose([p.p1, p.p2, p.q, p.r], [0.03, 0.05, q_open, 0.01], atol=1e-3)
    assert graph.spin_until(reached, 30.0), params()
    graph.gripper.publish(GripperCommand(p1=0.5, p2=0.05, q=q_open, r=0.01, max_effort=0.0))
    graph.gripper.publish(GripperCommand(p1=math.nan, p2=0.05, q=q_open, r=0.01))
    graph.spin_until(lambda: False, 1.0)
    assert reached()


def test_grasp_state_and_an_exact_push_of_an_object_on_the_table(graph):
    """sim/grasp_state puts the object in {G}; an exact push moves it along its force."""
    res = graph.call(SpawnObject, '/sim/spawn_object', SpawnObject.Request(
        shape='cube', x=0.45, y=0.05, yaw=0.3, reset_robot=True))
    assert res.success, res.message
    arm = kinematics.ArmModel.from_config()
    home = np.asarray(config.load('sim')['arm']['home'], float)
    assert graph.spin_until(lambda: np.abs(graph.joint_positions(kinematics.JOINT_NAMES)
                                           - home).max() < 1e-3, 10.0)   # reset to home
    state = graph.call(GraspState, '/sim/grasp_state', GraspState.Request())
    assert state.success and not any(state.contacts), state.message
    in_g = np.linalg.inv(arm.gripper_pose(home)) @ np.array([0.45, 0.05, state.height, 1.0])
    np.testing.assert_allclose([state.x, state.y], in_g[:2], atol=2e-3)
    push = graph.call(Disturb, '/sim/disturb', Disturb.Request(
        exact=True, duration=0.5, force_vector=Vector3(x=5.0)))
    assert push.success and not push.held, push.message   # slid along the table: not held
    assert push.force == pytest.approx(5.0) and push.displacement > 1e-3
    after = graph.call(GraspState, '/sim/grasp_state', GraspState.Request())
    moved = np.linalg.inv(arm.gripper_pose(home))[:3, :3] @ np.array([1.0, 0.0, 0.0])
    assert np.dot([after.x - state.x, after.y - state.y], moved[:2]) > 1e-3  # along +x_W


@pytest.mark.parametrize('request_fields, reason', [
    ({'force_vector': Vector3(x=math.nan)}, 'force_vector'),
    ({'force_vector': Vector3(x=200.0)}, 'force_vector'),
    ({'offset': Vector3(y=0.5)}, 'offset'),
])
def test_bad_exact_pushes_are_refused(graph, request_fields, reason):
    """An exact push with a non-finite or too large vector answers success false."""
    res = graph.call(Disturb, '/sim/disturb',
                     Disturb.Request(exact=True, duration=1.0, **request_fields))
    assert not res.success and reason in res.message


def test_a_late_trajectory_keeps_the_end_time_of_its_stamp():
    """Played from its stamp: the points already past go, the last one keeps its time."""
    from fourpin_sim.sim_node import trajectory_from_msg

    msg = JointTrajectory(joint_names=list(kinematics.JOINT_NAMES))
    for t, q in ((1, 0.5), (2, 1.0)):
        msg.points.append(JointTrajectoryPoint(positions=[q] * 6))
        msg.points[-1].time_from_start.sec = t
    now = np.zeros(6)
    times, pos = trajectory_from_msg(msg, now, 0.3)       # 0.3 s late: ends 1.7 s from now
    np.testing.assert_allclose(times, [0.0, 0.7, 1.7])
    np.testing.assert_allclose(pos[:, 0], [0.0, 0.5, 1.0])
    times, pos = trajectory_from_msg(msg, now, 1.5)       # past the first point: it goes
    np.testing.assert_allclose(times, [0.0, 0.5])
    times, _ = trajectory_from_msg(msg, now, 5.0)         # past its end: the driver's speed
    assert times[-1] == pytest.approx(1.0 / kinematics.MAX_VELOCITY)
    times, _ = trajectory_from_msg(msg, now, -0.5)        # stamped later: it waits
    np.testing.assert_allclose(times, [0.0, 1.5, 2.5])
