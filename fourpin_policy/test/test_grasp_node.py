"""
End-to-end test of the grasping cell: sim_node, gqs_node and grasp_node as processes.

One full grasp through the graph (spawn, /fourpin/execute_grasp with the planner, lift,
5 N disturbance) must hold the object; bad requests must get clear errors while the node
keeps serving. Private ROS domain (``ROS_DOMAIN_ID`` + 3), discovery on loopback, bounded
waits, processes always stopped.
"""

import json
import math
import os
import subprocess
import sys
import time

import numpy as np
import pytest
from fourpin_policy.grasp_cell import format_table, object_list
from fourpin_ros.processes import ClientGraph, executable
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from fourpin import config, kinematics
from fourpin.frames import rot_z, top_down, translation
from fourpin_msgs.msg import GraspResult
from fourpin_msgs.srv import EvaluateGrasp, ExecuteGrasp, PlanGrasp, SpawnObject

pytestmark = pytest.mark.graph  # real sim, gqs and grasp nodes

DOMAIN = (int(os.environ.get('ROS_DOMAIN_ID', '100')) + 3) % 232
SIM_ARGS = ['-p', 'real_time_factor:=4.0', '-p', 'camera_rate:=10.0']


class Graph(ClientGraph):
    """The test's client node, its executor and the node processes under test."""

    def __init__(self, procs, node, executor):
        """Bundle the processes, the client node and its executor; record grasp results."""
        super().__init__(procs, node, executor, timeout=120.0)
        self.results, self.joints = [], []
        node.create_subscription(GraspResult, '/fourpin/grasp_result', self.results.append, 10)
        node.create_subscription(JointState, '/joint_states', self.joints.append, 10)
        self.trajectory = node.create_publisher(
            JointTrajectory, '/scaled_joint_trajectory_controller/joint_trajectory', 10)

    def arm(self):
        """Latest UR5e joint positions (rad)."""
        pos = dict(zip(self.joints[-1].name, self.joints[-1].position, strict=True))
        return np.array([pos[n] for n in kinematics.JOINT_NAMES])


@pytest.fixture(scope='module')
def graph(tmp_path_factory):
    """Run the three nodes for the module's tests; stop them afterwards whatever happened."""
    with Graph.private(tmp_path_factory.mktemp('cell'), DOMAIN, 'test_grasp_node') as g:
        g.procs.start('fourpin_sim', 'sim_node', SIM_ARGS)
        g.procs.start('fourpin_gqs', 'gqs_node')
        g.procs.start('fourpin_policy', 'grasp_node', ['-p', 'method:=planner'])
        yield g


def _view_joints(x, y, seed):
    """UR5e joints putting the camera view_distance above an object top face at (x, y)."""
    sim = config.load('sim')
    bx, by, bz = sim['arm']['base_xyz']
    base = translation(bx, by, bz) @ rot_z(float(sim['arm'].get('base_yaw', 0.0)))
    housing = translation(0.0, 0.0, float(sim['gripper']['housing_height']))
    z = float(config.load('objects')['height']) + float(config.load('camera')['view_distance'])
    t06 = np.linalg.inv(base) @ top_down(x, y, z) @ np.linalg.inv(housing)
    return kinematics.inverse_kinematics(t06, seed)


def test_camera_contour_gives_a_form_closure_grasp(graph):
    """With the camera over the cube: /plan_grasp and /gqs on the camera image agree."""
    spawn = graph.call(SpawnObject, '/sim/spawn_object',
                       SpawnObject.Request(shape='cube', x=0.47, y=0.02, yaw=0.4))
    assert spawn.success, spawn.message
    assert graph.spin_until(lambda: graph.joints and graph.trajectory.get_subscription_count(),
                            60.0)
    goal = _view_joints(0.47, 0.02, graph.arm())
    msg = JointTrajectory(joint_names=list(kinematics.JOINT_NAMES))
    msg.points.append(JointTrajectoryPoint(positions=goal.tolist()))
    msg.points[-1].time_from_start.sec = 3
    graph.trajectory.publish(msg)
    assert graph.spin_until(lambda: np.abs(graph.arm() - goal).max() < 0.002, 60.0)
    graph.spin_until(lambda: False, 1.0)  # a frame rendered at the view pose
    end = time.monotonic() + 30.0
    while True:  # gqs_node may still be waiting for its first image
        planned = graph.call(PlanGrasp, '/plan_grasp', PlanGrasp.Request(use_camera=True))
        if 'no camera image' not in planned.message or time.monotonic() > end:
            break
        graph.spin_until(lambda: False, 0.5)
    assert planned.success, planned.message
    assert planned.grasp.form_closure
    g = planned.grasp
    scored = graph.call(EvaluateGrasp, '/gqs', EvaluateGrasp.Request(
        use_camera=True, p1=g.p1, p2=g.p2, q=g.q, r=g.r, x=g.x, y=g.y, gamma=g.gamma))
    assert scored.success, scored.message
    assert scored.form_closure and all(scored.on_contour)


def test_one_grasp_through_the_graph_holds(graph):
    """Spawn the cube, grasp it with the planner: held after the lift and under 5 N."""
    spawn = graph.call(SpawnObject, '/sim/spawn_object',
                       SpawnObject.Request(shape='cube', seed=0, random_pose=True))
    assert spawn.success, spawn.message
    res = graph.call(ExecuteGrasp, '/fourpin/execute_grasp',
                     ExecuteGrasp.Request(method='planner', disturb=True, disturbance_n=5.0),
                     timeout=240.0)
    assert res.success, res.message
    r = res.result
    assert r.method == 'planner' and r.object_name == 'cube'
    assert r.held, res.message
    assert r.held_under_disturbance, res.message
    assert r.certified, res.message            # the planner's grasp: form closure
    assert r.disturbance_n == pytest.approx(5.0)
    assert r.grasp.p1 > 0 and r.planning_time_s > 0
    # one spin_once may serve a joint state instead: spin until the result has come
    assert graph.spin_until(lambda: any(m.held for m in graph.results), 10.0)


@pytest.mark.parametrize('fields, reason', [
    ({'method': 'magic'}, 'method'),
    ({'method': 'planner', 'disturb': True, 'disturbance_n': math.nan}, 'disturbance_n'),
    ({'method': 'planner', 'disturb': True, 'disturbance_n': -1.0}, 'disturbance_n'),
    ({'method': 'planner', 'seed': -3}, 'seed must be >= 0, got -3'),
    ({'method': 'planner', 'trial': -1}, 'trial must be'),
])
def test_bad_requests_get_clear_errors(graph, fields, reason):
    """Unknown methods and bad forces answer success false; grasp_node keeps serving."""
    res = graph.call(ExecuteGrasp, '/fourpin/execute_grasp', ExecuteGrasp.Request(**fields))
    assert not res.success and reason in res.message
    graph.procs.check()


def test_table2_through_the_graph_agrees_with_the_in_process_run(tmp_path):
    """grasp_cell --set runs fourpin table2's protocol (same keys); object 0 as in-process."""
    from fourpin.evaluation import table2
    from fourpin.random_objects import object_set

    env = dict(os.environ, ROS_DOMAIN_ID=str((DOMAIN + 4) % 232))
    out = subprocess.run([str(executable('fourpin_policy', 'grasp_cell')), '--set', 'test',
                          '--count', '1', '--trials', '1', '--method', 'planner', '--json',
                          '--out', str(tmp_path / 'graph.json'), '--log-dir', str(tmp_path)],
                         capture_output=True, text=True, timeout=600, env=env)
    assert out.returncode == 0, out.stderr[-3000:]
    res = json.loads(out.stdout)
    assert res == json.loads((tmp_path / 'graph.json').read_text())
    trial = table2.Runner('planner').trial(object_set('test', 1)[0], 0, 0, 0, 5.0)
    local = table2.summarise('planner', [trial], 1, 1, 0, 5.0, 1, 0.0)
    assert set(local) <= set(res) and res['object_set'] == 'test'
    (g,), (t,) = res['per_trial'], json.loads(json.dumps(local['per_trial']))
    assert g['held_5n'] and g['certified'] and g['failure'] == '', g['message']
    assert {k: g[k] for k in ('held', 'held_5n', 'certified', 'contacts')} == \
        {k: t[k] for k in ('held', 'held_5n', 'certified', 'contacts')}
    np.testing.assert_allclose(g['params'], t['params'], atol=1e-4)  # the same grasp


def test_cell_refuses_unknown_objects():
    """grasp_cell checks its arguments before starting any node."""
    out = subprocess.run([str(executable('fourpin_policy', 'grasp_cell')),
                          '--objects', 'H,blob'], capture_output=True, text=True, timeout=60)
    assert out.returncode == 2 and 'blob' in out.stderr


def test_object_list_expands_names_and_random_objects():
    """--objects takes shape names and random:N (held-out seeds); unknown names fail."""
    objs = object_list('H,random:2,star')
    assert [o[0] for o in objs] == ['H', '', '', 'star']
    assert objs[2][1] == objs[1][1] + 1
    with pytest.raises(ValueError, match='blob'):
        object_list('H,blob')
    with pytest.raises(ValueError, match='positive'):
        object_list('random:0')


def test_results_table_lists_every_trial():
    """The cell's table has a row per trial and the success rates as a footer."""
    rows = [{'object': 'H', 'ok': True, 'held': True, 'held_disturbed': False,
             'certified': True, 'planning_time_s': 0.012, 'message': 'ok'},
            {'object': 'star', 'ok': True, 'held': False, 'held_disturbed': False,
             'certified': False, 'planning_time_s': 0.02, 'message': 'slipped'}]
    table = format_table(rows, 5.0)
    assert 'held 5 N' in table and 'certified' in table and 'star' in table
    assert '12.0' in table
    assert table.splitlines()[-1].split()[1:] == ['50%', '0%', '50%']


if __name__ == '__main__':
    sys.exit(pytest.main([__file__, '-v']))


def test_a_tampered_policy_file_is_refused_and_the_node_keeps_serving(tmp_path):
    """
    grasp_node given a policy file whose bytes are not the ones its sidecar records.

    The policy (a pickle) is refused before it is unpickled: a policy trial answers success
    false naming the file, its SHA-256 and ``allow_untrusted_policy``; the node serves on.
    """
    from fourpin.learn.dataset import resolve

    shipped = resolve(config.load('learn')['ppo']['out'])
    policy = tmp_path / 'policy.zip'
    policy.write_bytes(shipped.read_bytes() + b'\0')         # one byte more: other SHA-256
    policy.with_suffix('.json').write_text(shipped.with_suffix('.json').read_text())
    with ClientGraph.private(tmp_path, (DOMAIN + 7) % 232, 'test_tampered_policy') as g:
        g.procs.start('fourpin_policy', 'grasp_node',
                      ['-p', 'method:=policy', '-p', f'policy_path:={policy}'])
        for _ in range(2):                                   # refused every time, still up
            res = g.call(ExecuteGrasp, '/fourpin/execute_grasp',
                         ExecuteGrasp.Request(method='policy'), timeout=120.0)
            assert not res.success
            assert str(policy) in res.message and 'SHA-256' in res.message, res.message
            g.procs.check()
