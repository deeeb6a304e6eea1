"""ThreadSafeActionClient: goals sent from one thread while another spins all complete."""

import os
import threading
import time

import pytest
import rclpy
from fourpin_ros.action_client import ThreadSafeActionClient
from rclpy.action import ActionServer
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.executors import MultiThreadedExecutor

from fourpin_msgs.action import ExecuteGrasp

pytestmark = pytest.mark.graph  # in-process rclpy nodes
DOMAIN = (int(os.environ.get('ROS_DOMAIN_ID', '100')) + 19) % 232


def test_goals_sent_off_the_spinning_threads_all_get_their_responses():
    """A caller thread sends goals and asks results; executor threads take the responses."""
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=DOMAIN)
    executor = MultiThreadedExecutor(num_threads=4, context=ctx)
    try:
        server_node = rclpy.create_node('race_server', context=ctx)
        client_node = rclpy.create_node('race_client', context=ctx)

        def execute(handle):
            handle.succeed()
            return ExecuteGrasp.Result(success=True, message=handle.request.method)
        ActionServer(server_node, ExecuteGrasp, 'race', execute,
                     callback_group=ReentrantCallbackGroup())
        client = ThreadSafeActionClient(client_node, ExecuteGrasp, 'race',
                                        callback_group=ReentrantCallbackGroup())
        for node in (server_node, client_node):
            executor.add_node(node)
        spinner = threading.Thread(target=executor.spin, daemon=True)
        spinner.start()
        assert client.wait_for_server(timeout_sec=30.0)
        for k in range(60):
            sent = client.send_goal_async(ExecuteGrasp.Goal(method=str(k)))
            end = time.monotonic() + 10.0
            while not sent.done():
                assert time.monotonic() < end, f'goal {k} was never answered'
                time.sleep(0.001)
            done = sent.result().get_result_async()
            while not done.done():
                assert time.monotonic() < end, f'the result of goal {k} never came'
                time.sleep(0.001)
            assert done.result().result.message == str(k)
    finally:
        executor.shutdown()
        rclpy.try_shutdown(context=ctx)
