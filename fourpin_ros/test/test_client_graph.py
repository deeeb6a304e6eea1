"""ClientGraph and its one spin loop, against a server in this process (private domain)."""

import os

import pytest
import rclpy
from action_msgs.msg import GoalStatus
from fourpin_ros.processes import ClientGraph, NodeDied, Processes, spin_until, spin_until_done
from rclpy.action import ActionServer
from rclpy.context import Context
from rclpy.task import Future

from fourpin_msgs.action import ExecuteGrasp
from fourpin_msgs.srv import SpawnObject

pytestmark = pytest.mark.graph  # in-process rclpy nodes
DOMAIN = (int(os.environ.get('ROS_DOMAIN_ID', '100')) + 23) % 232


@pytest.fixture()
def graph(tmp_path):
    """Yield a ClientGraph on a context of its own, with a server node on its executor."""
    ctx = Context()
    rclpy.init(context=ctx, domain_id=DOMAIN)
    g = ClientGraph.create(Processes(tmp_path), 'client_graph_test', ctx)
    g.server = rclpy.create_node('client_graph_server', context=ctx)
    g.executor.add_node(g.server)
    try:
        yield g
    finally:
        g.close()
        g.server.destroy_node()
        rclpy.try_shutdown(context=ctx)


def test_spin_until_is_bounded_and_checks_between_spins(graph):
    """A condition that never holds ends at the timeout; check() runs, and may raise."""
    checks = []
    assert not spin_until(graph.executor, lambda: False, 0.2, lambda: checks.append(1))
    assert checks
    future = Future()
    graph.server.create_timer(0.05, lambda: future.done() or future.set_result(7))
    assert spin_until_done(graph.executor, future, 10.0) and future.result() == 7

    def died():
        raise NodeDied('sim_node exited')
    with pytest.raises(NodeDied):
        spin_until(graph.executor, lambda: False, 5.0, died)


def test_wait_ready_names_what_is_missing_then_calls_and_sends_goals(graph):
    """wait_ready waits for services and actions; call and send_goal answer through them."""
    with pytest.raises(TimeoutError, match=r'spawn \(action\)'):
        graph.wait_ready([], [(ExecuteGrasp, 'spawn')], 0.3)

    def spawn(req, res):
        res.success, res.object_name = True, req.shape
        return res

    def execute(handle):
        handle.succeed()
        return ExecuteGrasp.Result(success=True, message=handle.request.method)
    graph.server.create_service(SpawnObject, 'spawn', spawn)
    ActionServer(graph.server, ExecuteGrasp, 'spawn', execute)   # a service's name too
    graph.wait_ready([(SpawnObject, 'spawn')], [(ExecuteGrasp, 'spawn')], 30.0)
    assert graph.call(SpawnObject, 'spawn', SpawnObject.Request(shape='cube')).object_name \
        == 'cube'
    status, res = graph.send_goal(ExecuteGrasp, 'spawn', ExecuteGrasp.Goal(method='planner'))
    assert status == GoalStatus.STATUS_SUCCEEDED and res.message == 'planner'
