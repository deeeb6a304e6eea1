"""
End-to-end tests of the graph in real time, as a user starts it: the nodes' defaults.

sim_node runs at real_time_factor 1 (its default) and no node uses sim time; the
controller waits on what the robot reports. Also: a robot slowed down by its speed
slider (``speed_scaling`` 0.5), and a camera with other intrinsics (640 x 480), which
grasp_node reads from camera_info and TF. Real node processes on private ROS domains.
"""

import os

import numpy as np
import pytest
from action_msgs.msg import GoalStatus
from fourpin_ros.conversions import seconds
from fourpin_ros.processes import ClientGraph, spin_until_done
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from fourpin_msgs.action import ExecuteGrasp
from fourpin_msgs.srv import SpawnObject

# real time: each grasp takes its ~20 s of wall time
pytestmark = [pytest.mark.graph, pytest.mark.slow]

DOMAIN = (int(os.environ.get('ROS_DOMAIN_ID', '100')) + 11) % 232
GOAL = ExecuteGrasp.Goal(method='policy', disturb=True, disturbance_n=5.0)


def grasp(g, shape: str, seed: int):
    """Spawn ``shape`` (seeded pose) and grasp it; (goal status, action result)."""
    res = g.call(SpawnObject, 'sim/spawn_object',
                 SpawnObject.Request(shape=shape, seed=seed, random_pose=True), timeout=60.0)
    assert res.success, res.message
    return g.send_goal(ExecuteGrasp, 'fourpin/execute_grasp', GOAL)


def run_cell(tmp_path, domain: int, sim_args: list[str], trials: list[tuple[str, int]],
             watch=None) -> None:
    """Start the graph, grasp each (shape, seed); every grasp is held and certified."""
    with ClientGraph.private(tmp_path, domain, 'test_real_time') as g:
        g.timeout = 240.0
        if watch is not None:
            watch(g)
        g.procs.start('fourpin_sim', 'sim_node', sim_args)
        g.procs.start('fourpin_gqs', 'gqs_node', [])
        g.procs.start('fourpin_policy', 'grasp_node', [])
        for shape, seed in trials:
            status, res = grasp(g, shape, seed)
            assert status == GoalStatus.STATUS_SUCCEEDED, (shape, res.message)
            r = res.result
            assert r.held and r.held_under_disturbance and r.certified, (shape, res.message)


def test_the_default_graph_grasps_and_certifies_h_and_x(tmp_path):
    """sim_node at real time (factor 1), nothing on sim time: H and X are certified."""
    run_cell(tmp_path, DOMAIN, [], [('H', 1), ('X', 2)])


def test_a_robot_at_half_speed_still_grasps(tmp_path):
    """The speed slider at 0.5: every motion takes twice as long, the grasp still holds."""
    seen = []

    def watch(g) -> None:
        g.node.create_subscription(Float64, 'speed_scaling_state_broadcaster/speed_scaling',
                                   lambda m: seen.append(m.data), 10)
    run_cell(tmp_path, (DOMAIN + 1) % 232, ['-p', 'speed_scaling:=0.5'], [('X', 3)], watch)
    assert seen and seen[-1] == pytest.approx(0.5)


def test_a_camera_with_other_intrinsics_still_grasps(tmp_path):
    """A 640 x 480 camera: grasp_node reads it from camera_info and needs no change."""
    run_cell(tmp_path, (DOMAIN + 2) % 232,
             ['-p', 'camera_width:=640', '-p', 'camera_height:=480'], [('H', 4)])


def test_a_cancel_in_the_approach_or_the_lift_stops_the_arm_within_half_a_second(tmp_path):
    """
    A cancel while the arm moves, in the approach and in the lift, stops it within 0.5 s.

    Within 0.5 s of the cell's time the measured arm joint speeds are near 0 (the
    controller brakes; the safe stop's own motions follow).
    """
    with ClientGraph.private(tmp_path, (DOMAIN + 3) % 232, 'test_real_time') as g:
        g.timeout = 240.0
        stage, state, joints = {}, {}, []

        def on_joints(msg: JointState) -> None:
            joints.append(msg)
            fast = float(np.abs(np.asarray(msg.velocity[:6])).max()) > 0.05
            if stage.get('now') == stage.get('cancel_in') and fast and 'at' not in state:
                state['at'] = seconds(msg.header.stamp)
                state['cancel'] = state['goal'].cancel_goal_async()
        g.node.create_subscription(JointState, 'joint_states', on_joints, 100)
        g.procs.start('fourpin_sim', 'sim_node', [])
        g.procs.start('fourpin_gqs', 'gqs_node', [])
        g.procs.start('fourpin_policy', 'grasp_node', [])
        client = g.action_client(ExecuteGrasp, 'fourpin/execute_grasp')
        assert client.wait_for_server(timeout_sec=60.0)
        for shape, seed, when in (('H', 5, 'approach'), ('X', 6, 'lift')):
            res = g.call(SpawnObject, 'sim/spawn_object', SpawnObject.Request(
                shape=shape, seed=seed, random_pose=True, reset_robot=True), timeout=60.0)
            assert res.success, res.message
            stage.clear()
            state.clear()
            stage['cancel_in'] = when
            sent = client.send_goal_async(GOAL, feedback_callback=lambda m: stage.update(
                now=m.feedback.stage))
            assert spin_until_done(g.executor, sent, 60.0) and sent.result().accepted
            state['goal'] = sent.result()
            done = state['goal'].get_result_async()
            assert spin_until_done(g.executor, done, 240.0), 'no result'
            assert 'at' in state, f'the arm never moved in the {when}'
            assert done.result().status == GoalStatus.STATUS_CANCELED, when
            after = [j for j in joints if seconds(j.header.stamp) >= state['at']]
            rest = next(seconds(j.header.stamp) for j in after
                        if float(np.abs(np.asarray(j.velocity[:6])).max()) < 0.01)
            assert rest - state['at'] <= 0.5, (when, rest - state['at'])
