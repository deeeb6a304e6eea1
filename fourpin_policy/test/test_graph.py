"""
End-to-end tests of the cell as a ROS graph: the grasp action, cancel, faults, namespaces.

Real node processes (sim_node as fast as the CPU allows, every node on sim time) on a
private ROS domain (``ROS_DOMAIN_ID`` + 5), discovery on loopback; every wait is bounded
and the processes are always stopped. Faults are real: a node process is killed.
"""

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from action_msgs.msg import GoalStatus
from fourpin_ros.processes import ClientGraph, spin_until_done
from rclpy.action import ActionClient, ActionServer
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import Image, JointState
from trajectory_msgs.msg import JointTrajectory

from control_msgs.action import FollowJointTrajectory
from fourpin import config, kinematics
from fourpin.gripper import JOINT_NAMES as GRIPPER_JOINTS
from fourpin.gripper import default_spec, params_from_joints
from fourpin_msgs.action import ExecuteGrasp
from fourpin_msgs.srv import GraspState, PlanGrasp, SpawnObject

pytestmark = pytest.mark.graph  # real sim, gqs and grasp nodes

DOMAIN = (int(os.environ.get('ROS_DOMAIN_ID', '100')) + 5) % 232
SIM_TIME = ['-p', 'use_sim_time:=true']
SIM = [*SIM_TIME, '-p', 'real_time_factor:=0.0', '-p', 'camera_rate:=10.0']
GOAL = ExecuteGrasp.Goal(method='planner', disturb=True, disturbance_n=5.0)


def start_cell(procs, ns: str = '') -> None:
    """Start sim_node, gqs_node and grasp_node, in namespace ``ns`` when given."""
    remap = ['-r', f'__ns:={ns}', '-r', f'/clock:={ns}/clock'] if ns else []
    tag = ns.strip('/') + '_' if ns else ''
    procs.start('fourpin_sim', 'sim_node', [*SIM, *remap], name=f'{tag}sim_node')
    procs.start('fourpin_gqs', 'gqs_node', [*SIM_TIME, *remap], name=f'{tag}gqs_node')
    procs.start('fourpin_policy', 'grasp_node',
                [*SIM_TIME, '-p', 'method:=planner', *remap], name=f'{tag}grasp_node')


def spawn(graph, shape: str, ns: str = '', seed: int = 0, timeout: float = 60.0):
    """
    Spawn ``shape`` at a seeded random pose in the cell of namespace ``ns``.

    A request sent while a restarted sim_node is still being discovered is lost (services
    are volatile): it is asked again every 5 s, for up to ``timeout`` s.
    """
    end = time.monotonic() + timeout
    while True:
        try:
            res = graph.call(SpawnObject, f'{ns}/sim/spawn_object',
                             SpawnObject.Request(shape=shape, seed=seed, random_pose=True),
                             timeout=5.0)
            break
        except TimeoutError:
            if time.monotonic() > end:
                raise
    assert res.success, res.message
    return res


def grasp_killing(graph, node: str, stage: str, timeout: float | None = None):
    """
    Send GOAL and kill the process ``node`` as the trial enters ``stage``.

    Returns (goal status, result, wall s from the kill to the result).
    """
    killed = {}

    def on_feedback(fb) -> None:
        if fb.stage == stage and not killed:
            graph.procs.kill(node)
            killed['at'] = time.monotonic()
    status, res = graph.send_goal(ExecuteGrasp, 'fourpin/execute_grasp', GOAL,
                                  feedback=on_feedback, timeout=timeout)
    assert killed, f'the trial never reached its {stage}'
    return status, res, time.monotonic() - killed['at']


@pytest.fixture(scope='module')
def graph(tmp_path_factory):
    """One cell in the root namespace for the module's tests."""
    with ClientGraph.private(tmp_path_factory.mktemp('graph'), DOMAIN, 'test_graph') as g:
        g.timeout = 180.0
        g.joints = []
        g.node.create_subscription(JointState, 'joint_states', g.joints.append, 10)
        start_cell(g.procs)
        assert g.spin_until(lambda: g.joints, 60.0), 'sim_node published no joint states'
        yield g


def test_the_grasp_action_reports_its_stages_and_a_certified_result(graph):
    """The action's feedback names each stage in order; the result is the GraspResult."""
    spawn(graph, 'cube')
    stages = []
    status, res = graph.send_goal(ExecuteGrasp, 'fourpin/execute_grasp', GOAL,
                                  feedback=lambda fb: stages.append(fb.stage))
    assert status == GoalStatus.STATUS_SUCCEEDED and res.success, res.message
    r = res.result
    assert r.held and r.held_under_disturbance and r.certified, res.message
    assert all(r.contacts) and r.grasped and r.reached_closure and r.failure == ''
    # sim time: the node's clock is the cell's /clock, which stamps the joint states
    cell_now = graph.joints[-1].header.stamp
    assert abs(res.result.header.stamp.sec - cell_now.sec) <= 2
    order = [s for i, s in enumerate(stages) if s not in stages[:i]]
    assert order == ['locate', 'view', 'plan', 'approach', 'close', 'lift', 'hold', 'push',
                     'certify', 'release'], stages


def test_cancel_stops_the_arm_and_opens_the_gripper(graph):
    """A goal canceled mid-trial ends canceled, the palms open, the arm at rest."""
    spawn(graph, 'H', seed=1)
    status, res = graph.send_goal(ExecuteGrasp, 'fourpin/execute_grasp', GOAL,
                                  cancel_after=2.0)
    assert status == GoalStatus.STATUS_CANCELED and not res.success
    assert 'canceled' in res.message

    def at_rest() -> bool:
        msg = graph.joints[-1]
        pos = dict(zip(msg.name, msg.position, strict=True))
        q = params_from_joints(np.array([pos[n] for n in GRIPPER_JOINTS])).q
        return (q > default_spec().ranges['q'][1] - 1e-3
                and float(np.abs(np.asarray(msg.velocity[:6])).max()) < 1e-3)
    assert graph.spin_until(lambda: graph.joints and at_rest(), 30.0)


def test_a_cancel_with_the_object_lifted_puts_it_down_and_opens_the_gripper(graph):
    """
    Canceled while the object is held up: the arm stops, then the safe stop.

    The result says what was done (arm stopped, the object lowered to the table, the
    gripper opened, back at the pre-grasp pose), and the cell shows it.
    """
    spawn(graph, 'cube', seed=10)
    client = ActionClient(graph.node, ExecuteGrasp, 'fourpin/execute_grasp')
    assert client.wait_for_server(timeout_sec=30.0)
    handle = {}

    def on_feedback(msg) -> None:
        if msg.feedback.stage == 'hold' and 'cancel' not in handle:
            handle['cancel'] = handle['goal'].cancel_goal_async()
    sent = client.send_goal_async(GOAL, feedback_callback=on_feedback)
    assert spin_until_done(graph.executor, sent, 30.0) and sent.result().accepted
    handle['goal'] = sent.result()
    done = handle['goal'].get_result_async()
    assert spin_until_done(graph.executor, done, 180.0), 'no result'
    assert 'cancel' in handle, 'the trial never reached its hold stage'
    assert done.result().status == GoalStatus.STATUS_CANCELED
    r = done.result().result.result
    assert 'arm stopped' in r.safe_stop and 'object lowered' in r.safe_stop, r.safe_stop
    assert 'gripper opened' in r.safe_stop and 'pre-grasp' in r.safe_stop, r.safe_stop
    state = graph.call(GraspState, '/sim/grasp_state', GraspState.Request())
    top = config.load('objects')['height']
    assert state.success and state.height == pytest.approx(top, abs=3e-3)   # on the table
    assert not any(state.contacts)
    assert state.q > default_spec().ranges['q'][1] - 1e-3                    # palms open


def test_ctrl_c_of_ros2_action_send_goal_cancels_the_grasp(graph):
    """Ctrl-C of ``ros2 action send_goal``: the goal is canceled, the arm comes to rest."""
    spawn(graph, 'X', seed=9)
    env = dict(os.environ, ROS_DOMAIN_ID=str(DOMAIN), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    proc = subprocess.Popen([sys.executable, '-m', 'ros2lite', 'action', 'send_goal',
                             '/fourpin/execute_grasp', 'fourpin_msgs/action/ExecuteGrasp',
                             '{method: planner}'], env=env, stdout=subprocess.PIPE, text=True)
    try:
        lines, end = [], time.monotonic() + 60.0
        while not any(line.startswith('Goal accepted') for line in lines):
            assert time.monotonic() < end and proc.poll() is None, ''.join(lines)
            lines.append(proc.stdout.readline())
        graph.spin_until(lambda: False, 3.0)      # into the trial's motions
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=60.0)          # its output is far below a pipe's buffer
        out = proc.stdout.read()         # communicate() would skip what readline buffered
    finally:
        if proc.poll() is None:
            proc.kill()
    assert 'Goal canceled.' in out and 'canceled' in out, out
    assert out.endswith('Goal finished with status: CANCELED\n'), out
    assert graph.spin_until(lambda: graph.joints and float(
        np.abs(np.asarray(graph.joints[-1].velocity[:6])).max()) < 1e-3, 30.0)


def test_a_goal_during_a_trial_is_rejected(graph):
    """One trial at a time: a second goal while one runs is rejected, the first goes on."""
    spawn(graph, 'cross', seed=2)
    client = ActionClient(graph.node, ExecuteGrasp, 'fourpin/execute_grasp')
    assert client.wait_for_server(timeout_sec=30.0)
    first = client.send_goal_async(GOAL)
    assert spin_until_done(graph.executor, first, 30.0) and first.result().accepted
    second = client.send_goal_async(GOAL)
    assert spin_until_done(graph.executor, second, 30.0) and not second.result().accepted
    done = first.result().get_result_async()
    assert spin_until_done(graph.executor, done, 180.0)
    assert done.result().result.success, done.result().result.message


def test_silent_joint_states_fail_the_grasp_at_once_and_a_restart_recovers(graph):
    """
    Kill sim_node as the arm approaches: the goal fails naming /joint_states.

    That is long before the 60 s motion timeout; a restarted sim_node serves the next grasp.
    Killed at a stage boundary rather than after a fixed time: a trial that waits on a
    service then (the certification) is told that the service vanished instead.
    """
    spawn(graph, 'cube', seed=3)
    status, res, took = grasp_killing(graph, 'sim_node', 'approach', timeout=60.0)
    assert took < 20.0, 'the grasp hung on a dead simulator'
    assert status == GoalStatus.STATUS_ABORTED and not res.success
    assert '/joint_states' in res.message, res.message
    graph.procs.start('fourpin_sim', 'sim_node', SIM)
    spawn(graph, 'cube', seed=4)           # the restarted sim_node answers
    graph.joints.clear()
    assert graph.spin_until(lambda: graph.joints, 30.0)
    status, res = graph.send_goal(ExecuteGrasp, 'fourpin/execute_grasp', GOAL)
    assert status == GoalStatus.STATUS_SUCCEEDED and res.success, res.message


def test_a_planner_killed_mid_trial_is_named_at_once(graph):
    """
    Kill gqs_node as the trial plans: the goal fails naming /plan_grasp at once.

    Within seconds (its node leaves the graph within the DDS lease), not after a timeout.
    """
    spawn(graph, 'X', seed=11)
    status, res, took = grasp_killing(graph, 'gqs_node', 'plan')
    assert status == GoalStatus.STATUS_ABORTED and '/plan_grasp' in res.message, res.message
    assert 'vanished' in res.message or 'not available' in res.message, res.message
    assert took < 10.0, took     # the 2 s input_timeout + the DDS lease, far below 60 s
    graph.procs.start('fourpin_gqs', 'gqs_node', SIM_TIME)


def test_a_vanished_planning_service_is_a_clear_error(graph):
    """Without gqs_node the planner's trial fails naming /plan_grasp; a restart mends it."""
    graph.procs.kill('gqs_node')
    spawn(graph, 'X', seed=5)
    status, res = graph.send_goal(ExecuteGrasp, 'fourpin/execute_grasp', GOAL)
    assert status == GoalStatus.STATUS_ABORTED and not res.success   # not held: ABORTED
    assert '/plan_grasp' in res.message, res.message
    assert 'not available' in res.message or 'vanished' in res.message, res.message
    graph.procs.start('fourpin_gqs', 'gqs_node', SIM_TIME)
    end = time.monotonic() + 60.0          # until the restarted gqs_node answers
    while True:
        try:
            graph.call(PlanGrasp, '/plan_grasp', PlanGrasp.Request(shape='cube'), timeout=5.0)
            break
        except TimeoutError:
            assert time.monotonic() < end, 'the restarted gqs_node never answered'
    spawn(graph, 'X', seed=6)
    status, res = graph.send_goal(ExecuteGrasp, 'fourpin/execute_grasp', GOAL)
    assert status == GoalStatus.STATUS_SUCCEEDED and res.success, res.message


def test_a_camera_that_falls_silent_fails_the_grasp_naming_it(tmp_path):
    """
    The camera link drops mid-trial: the goal fails naming /camera/image_raw.

    sim_node's images reach grasp_node through this test's relay (a link that can be cut);
    the relay stops when the trial enters its view stage, which waits for a fresh image.
    """
    with ClientGraph.private(tmp_path, (DOMAIN + 2) % 232, 'test_camera') as g:
        g.timeout = 120.0
        g.procs.start('fourpin_sim', 'sim_node',
                      [*SIM, '-r', 'camera/image_raw:=sim_camera/image_raw'])
        g.procs.start('fourpin_gqs', 'gqs_node', SIM_TIME)
        g.procs.start('fourpin_policy', 'grasp_node', [*SIM_TIME, '-p', 'method:=planner'])
        relay = g.node.create_publisher(Image, 'camera/image_raw', qos_profile_sensor_data)
        link = {'up': True, 'cut': None}
        g.node.create_subscription(Image, 'sim_camera/image_raw',
                                   lambda m: link['up'] and relay.publish(m),
                                   qos_profile_sensor_data)

        def on_feedback(fb) -> None:
            if fb.stage == 'view' and link['up']:
                link['up'], link['cut'] = False, time.monotonic()
        spawn(g, 'cube', seed=7)
        status, res = g.send_goal(ExecuteGrasp, 'fourpin/execute_grasp', GOAL,
                                  feedback=on_feedback)
        assert link['cut'] is not None, 'the trial never reached its view stage'
        assert not res.success and '/camera/image_raw' in res.message, res.message
        assert time.monotonic() - link['cut'] < 20.0   # far below the 60 s motion timeout


FOLLOW = 'scaled_joint_trajectory_controller/follow_joint_trajectory'


def relayed_trial(tmp_path, domain: int, change) -> tuple:
    """
    Run one trial with grasp_node's arm goals relayed to sim_node through this test.

    The test serves the arm's FollowJointTrajectory action in grasp_node's place and
    forwards each goal to sim_node's; from the approach stage on, ``change(trajectory)``
    may alter it (True when it did). Returns (the result, how many goals were changed,
    wall s from the approach on).
    """
    with ClientGraph.private(tmp_path, domain, 'test_relay') as g:
        g.timeout = 120.0
        g.procs.start('fourpin_sim', 'sim_node', SIM)
        g.procs.start('fourpin_gqs', 'gqs_node', SIM_TIME)
        g.procs.start('fourpin_policy', 'grasp_node',
                      [*SIM_TIME, '-p', 'method:=planner', '-p',
                       'arm_controller:=test/scaled_joint_trajectory_controller'])
        arm = ActionClient(g.node, FollowJointTrajectory, FOLLOW)
        link = {'changed': 0, 'since': None}

        async def forward(handle):
            goal = handle.request
            if link['since'] is not None and change(goal.trajectory):
                link['changed'] += 1
            sent = await arm.send_goal_async(goal)
            done = await sent.get_result_async()
            if done.status == GoalStatus.STATUS_SUCCEEDED:
                handle.succeed()
            else:
                handle.abort()
            return done.result

        def on_feedback(fb) -> None:
            if fb.stage == 'approach' and link['since'] is None:
                link['since'] = time.monotonic()
        ActionServer(g.node, FollowJointTrajectory, f'test/{FOLLOW}', forward)
        spawn(g, 'cube', seed=8)
        _, res = g.send_goal(ExecuteGrasp, 'fourpin/execute_grasp', GOAL,
                             feedback=on_feedback)
        assert link['since'] is not None, 'the trial never reached its approach stage'
        return res, link['changed'], time.monotonic() - link['since']


def test_a_refused_trajectory_fails_the_grasp_naming_the_action(tmp_path):
    """
    The arm's controller refuses a trajectory: the goal fails at once with its reason.

    From the approach on the relay stamps the trajectories at 1000 s (another time base);
    sim_node's controller refuses such a goal with an error code, as a UR controller does,
    and the trial fails its execute stage.
    """
    def late(trajectory: JointTrajectory) -> bool:
        trajectory.header.stamp.sec += 1000
        return True
    res, changed, took = relayed_trial(tmp_path, (DOMAIN + 7) % 232, late)
    assert changed >= 1, 'the trial sent no trajectory after its approach'
    assert not res.result.held and res.result.failure == 'execute', res.message
    assert 'refused' in res.message, res.message
    assert f'test/{FOLLOW}' in res.message and 'error_code' in res.message, res.message
    assert took < 30.0   # far below the 60 s motion timeout


def test_an_arm_held_up_on_its_way_goes_on_as_in_process(tmp_path):
    """
    The descent is blocked by the table: the trial goes on from there, as in-process.

    The relay moves the descent's target 30 mm lower, so the pins (6 mm above the table at
    the grasp height) stop on the table top and the arm never reaches it: the controller
    ends the goal GOAL_TOLERANCE_VIOLATED, and the sequence goes on.
    """
    model = kinematics.ArmModel.from_config()

    def deeper(trajectory: JointTrajectory) -> bool:
        points = trajectory.points
        last = np.array(points[-1].positions)
        goal = model.gripper_pose(last)
        if len(points) < 2 or goal[2, 3] > model.gripper_pose(
                np.array(points[0].positions))[2, 3] - 0.05:
            return False                      # not the straight descent
        goal[2, 3] -= 0.03
        points[-1].positions = model.ik(goal, last).tolist()
        return True
    res, changed, took = relayed_trial(tmp_path, (DOMAIN + 8) % 232, deeper)
    assert changed >= 1, 'no descent was changed'   # (the safe stop's descent may be too)
    assert 'refused' not in res.message and 'timed out' not in res.message, res.message
    assert took < 50.0   # it went on long before the 60 s motion timeout


def test_two_cells_in_their_namespaces_grasp_at_once(tmp_path):
    """/cell1 and /cell2 on one domain: both grasp their own object at the same time."""
    with ClientGraph.private(tmp_path, (DOMAIN + 1) % 232, 'test_cells') as g:
        g.timeout = 240.0
        for ns in ('/cell1', '/cell2'):
            start_cell(g.procs, ns)
        names = {'/cell1': spawn(g, 'cube', '/cell1').object_name,
                 '/cell2': spawn(g, 'H', '/cell2', seed=1).object_name}
        clients = {ns: ActionClient(g.node, ExecuteGrasp, f'{ns}/fourpin/execute_grasp')
                   for ns in names}
        sent = {}
        for ns, c in clients.items():
            assert c.wait_for_server(timeout_sec=60.0)
            sent[ns] = c.send_goal_async(GOAL)
        for s in sent.values():
            assert spin_until_done(g.executor, s, 60.0, g.procs.check) and s.result().accepted
        results = {ns: s.result().get_result_async() for ns, s in sent.items()}
        for ns, r in results.items():
            assert spin_until_done(g.executor, r, 240.0, g.procs.check), ns
            res = r.result().result
            assert res.success and res.result.held, (ns, res.message)
            assert res.result.object_name == names[ns]          # its own cell's object
        topics = dict(g.node.get_topic_names_and_types())
        assert '/cell1/joint_states' in topics and '/cell2/joint_states' in topics
        assert '/joint_states' not in topics and '/clock' not in topics


def test_the_controller_needs_no_physics_engine():
    """grasp_node imports no pybullet: kinematics and frames are engine-free."""
    out = subprocess.run([sys.executable, '-c', 'import sys, fourpin_policy.grasp_node; '
                          "print('pybullet' in sys.modules)"],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip().splitlines()[-1] == 'False'
