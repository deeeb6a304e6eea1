"""
End-to-end tests of sim_node: a real process, real DDS, topics and services from this test.

The node runs on a private ROS domain (``ROS_DOMAIN_ID`` + 0) with discovery on loopback;
every wait is bounded and the node is always stopped.
"""

import math
import os
import time

import numpy as np
import pytest
import rclpy
from action_msgs.msg import GoalStatus
from builtin_interfaces.msg import Duration
from fourpin_ros.conversions import (
    msg_to_depth,
    msg_to_image,
    msg_to_polygon,
    polygon_to_msg,
    seconds,
    to_duration,
    to_time,
)
from fourpin_ros.processes import ClientGraph, spin_until_done
from fourpin_sim.sim_node import SimNode
from fourpin_sim.trajectory_controller import trajectory_from_msg
from geometry_msgs.msg import Vector3
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from rclpy.action import ActionClient
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import qos_profile_sensor_data
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import CameraInfo, Image, JointState
from std_msgs.msg import Float64
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from control_msgs.action import FollowJointTrajectory
from fourpin import config, kinematics
from fourpin import polygon as fp_polygon
from fourpin.gripper import JOINT_NAMES as GRIPPER_JOINTS
from fourpin.gripper import default_spec, params_from_joints
from fourpin.vision.camera import CameraModel
from fourpin_msgs.msg import GripperCommand
from fourpin_msgs.srv import Disturb, GraspState, SpawnObject
from tf2_msgs.msg import TFMessage

pytestmark = pytest.mark.graph  # a real sim_node process

DOMAIN = int(os.environ.get('ROS_DOMAIN_ID', '100')) % 232
CAMERA_RATE = 10.0  # Hz
JOINT_RATE = 50.0  # Hz, the default joint_state_rate
FJT = '/scaled_joint_trajectory_controller/follow_joint_trajectory'
Result = FollowJointTrajectory.Result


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
        node.create_subscription(JointState, '/joint_states', self.joints.append, 1000)
        self.clocks, self.tfs, self.speeds = [], [], []
        node.create_subscription(Clock, '/clock', self.clocks.append, 1000)
        node.create_subscription(TFMessage, '/tf', self.tfs.append, 1000)
        node.create_subscription(Float64, '/speed_scaling_state_broadcaster/speed_scaling',
                                 self.speeds.append, 10)
        self.trajectory = node.create_publisher(
            JointTrajectory, '/scaled_joint_trajectory_controller/joint_trajectory', 10)
        self.gripper = node.create_publisher(GripperCommand, '/fourpin_gripper/command', 10)
        self.fjt = ActionClient(node, FollowJointTrajectory, FJT)

    def joint_positions(self, names):
        """Latest positions of the named joints."""
        msg = self.joints[-1]
        pos = dict(zip(msg.name, msg.position, strict=True))
        return np.array([pos[n] for n in names])

    def arm(self):
        """Latest (cell time s, arm positions (6,) rad, arm velocities (6,) rad/s)."""
        msg = self.joints[-1]
        return seconds(msg.header.stamp), np.array(msg.position[:6]), np.array(msg.velocity[:6])

    def start_goal(self, goal, feedback=None):
        """Send a FollowJointTrajectory goal; return its accepted goal handle."""
        assert self.fjt.wait_for_server(timeout_sec=30.0), f'{FJT} not served'
        sent = self.fjt.send_goal_async(goal, feedback_callback=feedback)
        assert spin_until_done(self.executor, sent, 30.0, self.procs.check)
        handle = sent.result()
        assert handle.accepted
        return handle

    def result(self, handle, timeout=30.0):
        """Wait for a goal's end: (status, result)."""
        done = handle.get_result_async()
        assert spin_until_done(self.executor, done, timeout, self.procs.check), 'no result'
        return done.result().status, done.result().result

    def set_parameter(self, name, value):
        """Set one of sim_node's double parameters at run time."""
        res = self.call(SetParameters, '/sim_node/set_parameters', SetParameters.Request(
            parameters=[Parameter(name=name, value=ParameterValue(
                type=ParameterType.PARAMETER_DOUBLE, double_value=value))]))
        assert res.results[0].successful, res.results[0].reason


def _goal(names, positions, duration, stamp=None):
    """Build a FollowJointTrajectory goal: one point at ``duration`` s."""
    goal = FollowJointTrajectory.Goal()
    goal.trajectory.joint_names = list(names)
    goal.trajectory.points.append(JointTrajectoryPoint(
        positions=[float(v) for v in positions], time_from_start=to_duration(duration)))
    if stamp is not None:
        goal.trajectory.header.stamp = stamp
    return goal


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


def test_a_depth_image_registered_to_the_colour_one(graph):
    """
    camera/depth/image_raw: 32FC1 metres, the colour image's size and frame.

    With its own camera_info (the same K); the table and object lie below the camera.
    """
    depths, infos = [], []
    graph.node.create_subscription(Image, '/camera/depth/image_raw', depths.append,
                                   qos_profile_sensor_data)
    graph.node.create_subscription(CameraInfo, '/camera/depth/camera_info', infos.append,
                                   qos_profile_sensor_data)
    assert graph.spin_until(lambda: depths and infos, 30.0), 'no depth images'
    cam = CameraModel.from_config()
    msg = depths[-1]
    depth = msg_to_depth(msg)
    assert depth.shape == (cam.height, cam.width) and msg.encoding == '32FC1'
    assert msg.header.frame_id == graph.images[-1].header.frame_id
    assert np.allclose(np.reshape(infos[-1].k, (3, 3)), cam.K)
    finite = depth[np.isfinite(depth)]
    assert finite.size > 0.9 * depth.size and 0.0 < finite.min() < finite.max() < cam.far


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
    # an effort beyond the motors' limit (it would crush the part) is refused whole
    graph.gripper.publish(GripperCommand(p1=0.03, p2=0.05, q=spec.ranges['q'][0], r=0.01,
                                         max_effort=1e12))
    graph.spin_until(lambda: False, 1.0)
    assert reached()


def test_a_refused_spawn_changes_nothing(graph):
    """A spawn refused for its polygon does not reset the robot first: object and arm stay."""
    ok = graph.call(SpawnObject, '/sim/spawn_object',
                    SpawnObject.Request(shape='H', seed=3, random_pose=True))
    assert ok.success, ok.message
    before = graph.call(GraspState, '/sim/grasp_state', GraspState.Request())
    arm = graph.joint_positions(kinematics.JOINT_NAMES)
    line = polygon_to_msg(np.array([[0.0, 0.0], [0.03, 0.0]]))
    huge = polygon_to_msg(np.stack([np.cos(np.linspace(0, 6.28, 5000)),
                                    np.sin(np.linspace(0, 6.28, 5000))], 1) * 0.02)
    for poly, words in ((line, 'vertices'), (huge, 'max_vertices')):
        bad = graph.call(SpawnObject, '/sim/spawn_object', SpawnObject.Request(
            polygon=poly, random_pose=True, reset_robot=True), timeout=5.0)
        assert not bad.success and words in bad.message, bad.message
    after = graph.call(GraspState, '/sim/grasp_state', GraspState.Request())
    assert after.success, after.message          # the object is still there, where it was
    np.testing.assert_allclose([after.x, after.y, after.gamma],
                               [before.x, before.y, before.gamma], atol=1e-4)
    np.testing.assert_allclose(graph.joint_positions(kinematics.JOINT_NAMES), arm, atol=1e-3)


def test_grasp_state_and_a_refused_exact_push_of_an_object_on_the_table(graph):
    """sim/grasp_state puts the object in {G}; an exact push needs a held object: refused."""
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
        exact=True, duration=0.5, force_vector=Vector3(x=100.0)))
    assert not push.success and 'nothing is grasped' in push.message, push.message
    after = graph.call(GraspState, '/sim/grasp_state', GraspState.Request())
    np.testing.assert_allclose([after.x, after.y, after.gamma],
                               [state.x, state.y, state.gamma], atol=1e-6)   # not thrown


@pytest.fixture
def grasped(monkeypatch):
    """
    Yield (sim_node, a probe node, their executor) of an in-process sim_node.

    It runs in namespace /inproc and counts an object on the table as grasped: for the
    push loop's behaviour without a grasp first; the graph's sim_node refuses such a push
    (test_grasp_state_and_a_refused_exact_push_of_an_object_on_the_table).
    """
    rclpy.init(args=['--ros-args', '-r', '__ns:=/inproc', '-p', 'camera_rate:=0.0'])
    node = probe = None
    try:
        node = SimNode()
        monkeypatch.setattr(node, '_check_grasped', lambda: None)
        probe = rclpy.create_node('probe', namespace='/inproc')
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        executor.add_node(probe)
        yield node, probe, executor
    finally:
        for n in (probe, node):
            if n is not None:
                n.destroy_node()
        rclpy.try_shutdown()


def _call(executor, client, request, timeout=60.0):
    """Call a service of the in-process graph; its response."""
    assert client.wait_for_service(timeout_sec=10.0)
    future = client.call_async(request)
    assert spin_until_done(executor, future, timeout), f'no reply from {client.srv_name}'
    return future.result()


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
    msg = JointTrajectory(joint_names=list(kinematics.JOINT_NAMES))
    for t, q in ((1, 0.5), (2, 1.0)):
        msg.points.append(JointTrajectoryPoint(positions=[q] * 6))
        msg.points[-1].time_from_start.sec = t
    now = np.zeros(6)
    traj = trajectory_from_msg(msg, now, 0.3)             # 0.3 s late: ends 1.7 s from now
    np.testing.assert_allclose(traj.times, [0.0, 0.7, 1.7])
    np.testing.assert_allclose(traj.positions[:, 0], [0.0, 0.5, 1.0])
    traj = trajectory_from_msg(msg, now, 1.5)             # past the first point: it goes
    np.testing.assert_allclose(traj.times, [0.0, 0.5])
    traj = trajectory_from_msg(msg, now, 5.0)             # past its end: the driver's speed
    assert traj.duration == pytest.approx(1.0 / kinematics.MAX_VELOCITY)
    traj = trajectory_from_msg(msg, now, -0.5)            # stamped later: it waits
    np.testing.assert_allclose(traj.times, [0.0, 1.5, 2.5])


def test_the_camera_defaults_are_config_camera_yamls():
    """sim_node.yaml's camera_width, camera_height, camera_fov repeat config/camera.yaml."""
    import yaml
    from ament_index_python.packages import get_package_share_directory

    path = os.path.join(get_package_share_directory('fourpin_sim'), 'config', 'sim_node.yaml')
    with open(path) as f:
        params = yaml.safe_load(f)['/**']['ros__parameters']
    cam = CameraModel.from_config()
    assert (params['camera_width'], params['camera_height']) == (cam.width, cam.height)
    assert params['camera_fov'] == pytest.approx(cam.fov, abs=1e-12)


# --- real time: one clock, the UR driver's action, a world that keeps moving ---------
def test_clock_starts_near_wall_time_and_every_stamp_is_on_it(graph):
    """/clock counts from the wall time at start; joint states are stamped with it."""
    graph.clocks.clear()
    graph.joints.clear()
    graph.spin_until(lambda: len(graph.joints) >= 20 and len(graph.clocks) >= 20, 10.0)
    behind = time.time() - seconds(graph.clocks[-1].clock)    # not from 0: the wall time
    assert -1.0 < behind < 30.0, behind                      # (a lag under load)
    ticks = {(c.clock.sec, c.clock.nanosec) for c in graph.clocks}
    stamps = [(j.header.stamp.sec, j.header.stamp.nanosec) for j in graph.joints[2:-2]]
    assert np.all(np.diff([seconds(j.header.stamp) for j in graph.joints]) > 0)
    assert stamps and set(stamps) <= ticks


def test_speed_scaling_is_published_and_set_at_run_time(graph):
    """speed_scaling_state_broadcaster/speed_scaling: the fraction, as the parameter."""
    assert graph.spin_until(lambda: graph.speeds, 10.0)
    assert graph.speeds[-1].data == 1.0
    graph.set_parameter('speed_scaling', 0.5)
    try:
        graph.speeds.clear()
        assert graph.spin_until(lambda: graph.speeds and graph.speeds[-1].data == 0.5, 10.0)
    finally:
        graph.set_parameter('speed_scaling', 1.0)
    assert graph.spin_until(lambda: graph.speeds[-1].data == 1.0, 10.0)


def test_a_follow_joint_trajectory_goal_succeeds_at_its_target(graph):
    """The UR driver's action: feedback on the way, SUCCEEDED with the arm at the target."""
    _, start, _ = graph.arm()
    target = start + np.array([0.15, -0.1, 0.1, 0.0, 0.0, -0.2])
    feedback = []
    handle = graph.start_goal(_goal(kinematics.JOINT_NAMES, target, 1.0),
                              lambda msg: feedback.append(msg.feedback))
    status, result = graph.result(handle)
    assert status == GoalStatus.STATUS_SUCCEEDED, result.error_string
    assert result.error_code == Result.SUCCESSFUL
    np.testing.assert_allclose(graph.arm()[1], target, atol=0.011)
    assert len(feedback) > 10 and list(feedback[-1].joint_names) == list(kinematics.JOINT_NAMES)
    np.testing.assert_allclose(feedback[-1].desired.positions, target, atol=1e-9)
    np.testing.assert_allclose(np.subtract(feedback[-1].desired.positions,
                                           feedback[-1].actual.positions),
                               feedback[-1].error.positions, atol=1e-12)


@pytest.mark.parametrize('case, code, words', [
    ('duplicate', Result.INVALID_JOINTS, 'repeats shoulder_pan_joint'),
    ('missing', Result.INVALID_JOINTS, 'lacks wrist_3_joint'),
    ('ahead', Result.OLD_HEADER_TIMESTAMP, 's ahead of the controller\'s clock'),
])
def test_an_invalid_goal_is_aborted_and_the_arm_stays(graph, case, code, words):
    """Checked whole before anything moves: ABORTED, the error code, the field named."""
    assert graph.spin_until(lambda: np.abs(graph.arm()[2]).max() < 1e-4, 10.0)  # at rest
    _, start, _ = graph.arm()
    names, target, stamp = list(kinematics.JOINT_NAMES), start + 0.2, None
    if case == 'duplicate':
        names[-1] = names[0]
    elif case == 'missing':
        names, target = names[:5], target[:5]
    else:
        stamp = to_time(seconds(graph.joints[-1].header.stamp) + 100.0)
    status, result = graph.result(graph.start_goal(_goal(names, target, 1.0, stamp)))
    assert status == GoalStatus.STATUS_ABORTED
    assert result.error_code == code and words in result.error_string, result.error_string
    graph.spin_until(lambda: False, 0.5)
    np.testing.assert_allclose(graph.arm()[1], start, atol=1e-3)       # untouched


def test_a_cancel_stops_the_arm_for_real(graph):
    """Cancelled mid-motion: at rest within 0.5 s of cell time, CANCELED stating the stop."""
    _, start, _ = graph.arm()
    handle = graph.start_goal(_goal(kinematics.JOINT_NAMES, start + np.array(
        [0.8, -0.4, 0.0, 0.0, 0.0, 0.8]), 1.6))
    assert graph.spin_until(lambda: np.abs(graph.arm()[2]).max() > 0.3, 10.0), 'no motion'
    cancelled_at = graph.arm()[0]
    handle.cancel_goal_async()
    status, result = graph.result(handle)
    assert status == GoalStatus.STATUS_CANCELED, result.error_string
    assert 'stopped' in result.error_string and 'measured joint speed' in result.error_string

    def at_rest() -> list[float]:
        return [seconds(j.header.stamp) for j in graph.joints
                if seconds(j.header.stamp) > cancelled_at
                and np.abs(j.velocity[:6]).max() < 0.02]
    # the joint state that showed the stop may reach this node after the goal's result
    assert graph.spin_until(at_rest, 10.0), 'no joint state at rest after the cancel'
    assert at_rest()[0] - cancelled_at < 0.5
    graph.spin_until(lambda: False, 0.3)
    assert np.abs(graph.arm()[2]).max() < 0.02                          # and stays there


def test_a_new_goal_or_a_topic_trajectory_preempts_a_goal(graph):
    """As the joint_trajectory_controller: the running goal ends ABORTED, saying so."""
    _, start, _ = graph.arm()
    first = graph.start_goal(_goal(kinematics.JOINT_NAMES, start + 0.3, 3.0))
    graph.spin_until(lambda: False, 0.3)
    second = graph.start_goal(_goal(kinematics.JOINT_NAMES, start - 0.1, 3.0))
    status, result = graph.result(first)
    assert status == GoalStatus.STATUS_ABORTED and 'preempted by a new goal' in \
        result.error_string, result.error_string
    msg = JointTrajectory(joint_names=list(kinematics.JOINT_NAMES))
    msg.points.append(JointTrajectoryPoint(positions=start.tolist(),
                                           time_from_start=Duration(sec=1)))
    graph.trajectory.publish(msg)
    status, result = graph.result(second)
    assert status == GoalStatus.STATUS_ABORTED, result.error_string
    assert 'preempted by a trajectory on scaled_joint_trajectory_controller/joint_trajectory' \
        in result.error_string
    assert graph.spin_until(lambda: np.abs(graph.arm()[1] - start).max() < 0.01, 10.0)


def test_the_world_keeps_moving_during_a_push(grasped):
    """
    An exact push of 2 s runs in the physics loop, in real time.

    Fresh joint states and /tf meanwhile; the object moves along the force.
    """
    node, probe, executor = grasped
    spawn = probe.create_client(SpawnObject, 'sim/spawn_object')
    res = _call(executor, spawn, SpawnObject.Request(shape='cube', x=0.45, y=0.05, yaw=0.3))
    assert res.success, res.message
    joints, tfs = [], []
    probe.create_subscription(JointState, 'joint_states', joints.append, 1000)
    probe.create_subscription(TFMessage, 'tf', tfs.append, 1000)
    start = node.cell.object_world_pose()
    t0 = time.monotonic()
    push = _call(executor, probe.create_client(Disturb, 'sim/disturb'), Disturb.Request(
        exact=True, duration=2.0, force_vector=Vector3(x=3.0)))
    wall = time.monotonic() - t0
    assert push.success and push.displacement > 1e-3, push.message
    assert node.cell.object_world_pose()[0] - start[0] > 1e-3       # along +x_W
    settle = config.load('sim')['disturbance']['settle_time']
    assert wall > 0.9 * (2.0 + settle)              # in real time, not all at once
    stamps = [seconds(j.header.stamp) for j in joints]
    assert np.all(np.diff(stamps) > 0)
    assert len(stamps) >= 0.8 * JOINT_RATE * wall, (len(stamps), wall)
    assert len(tfs) >= 0.8 * JOINT_RATE * wall, (len(tfs), wall)


def test_a_spawn_during_a_push_ends_the_push(grasped):
    """The object the push acts on is replaced: the push's reply says so, the spawn works."""
    _node, probe, executor = grasped
    spawn = probe.create_client(SpawnObject, 'sim/spawn_object')
    res = _call(executor, spawn, SpawnObject.Request(shape='cube', x=0.45, y=0.05, yaw=0.3))
    assert res.success, res.message
    client = probe.create_client(Disturb, 'sim/disturb')
    assert client.wait_for_service(timeout_sec=10.0)
    push = client.call_async(Disturb.Request(exact=True, duration=5.0,
                                             force_vector=Vector3(x=0.1)))
    end = time.monotonic() + 0.5
    while time.monotonic() < end:
        executor.spin_once(timeout_sec=0.05)
    assert not push.done()
    res = _call(executor, spawn, SpawnObject.Request(shape='H', seed=2, random_pose=True))
    assert res.success, res.message
    assert spin_until_done(executor, push, 10.0)
    assert not push.result().success and 'replaced' in push.result().message


def test_a_certification_runs_beside_the_world_and_answers_every_push(monkeypatch):
    """
    Certify runs in the worker process while the world steps; the reply has every push.

    The verdict is GraspCell.certify's for the grasp as the request found it (an
    in-process node, in its own namespace).
    """
    rclpy.init(args=['--ros-args', '-r', '__ns:=/inproc', '-p', 'camera_rate:=0.0'])
    node = None
    try:
        node = SimNode()
        monkeypatch.setattr(node, '_check_grasped', lambda: None)   # no lift needed here
        twins = []                  # the same grasp, read when the request came, again
        certification = node.cell.certification
        monkeypatch.setattr(node.cell, 'certification', lambda seed: (
            twins.append(certification(seed)), certification(seed))[1])
        client = node.create_client(Disturb, 'sim/disturb')
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        t0 = node.cell.time
        future = client.call_async(Disturb.Request(certify=True, seed=5))
        assert spin_until_done(executor, future, 60.0), 'no reply'
        res = future.result()
        assert res.success, res.message
        assert node.cell.time > t0                         # the world kept stepping
        expected = twins[0]()                              # here, on the executor's thread
        assert res.held == expected.certified and res.form_closure == expected.form_closure
        pushes = expected.pushes
        assert [(f.x, f.y) for f in res.push_forces] == [p.force for p in pushes]
        assert [(o.x, o.y) for o in res.push_offsets] == [p.offset for p in pushes]
        assert list(res.push_displacements) == [p.displacement for p in pushes]
        assert list(res.push_rotations) == [p.rotation for p in pushes]
        assert list(res.push_held) == [p.held for p in pushes]
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()


def test_a_camera_of_other_intrinsics(graph):
    """camera_width, camera_height, camera_fov: 640x480 images with their camera_info."""
    infos, images = [], []
    graph.node.create_subscription(CameraInfo, '/wide/camera/camera_info', infos.append,
                                   qos_profile_sensor_data)
    graph.node.create_subscription(Image, '/wide/camera/image_raw', images.append,
                                   qos_profile_sensor_data)
    graph.procs.start('fourpin_sim', 'sim_node', [
        '-r', '__ns:=/wide', '-p', 'camera_width:=640', '-p', 'camera_height:=480',
        '-p', 'camera_fov:=1.0', '-p', 'camera_rate:=2.0'],
        name='wide')
    try:
        assert graph.spin_until(lambda: infos and images, 90.0), 'no 640x480 camera'
    finally:
        graph.procs.kill('wide')
    cam = CameraModel(640, 480, 1.0, CameraModel.from_config().view_distance)
    assert (infos[-1].width, infos[-1].height) == (640, 480)
    np.testing.assert_allclose(np.reshape(infos[-1].k, (3, 3)), cam.K)
    assert msg_to_image(images[-1]).shape == (480, 640, 3)
