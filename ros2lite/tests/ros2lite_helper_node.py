"""Test infrastructure for tests/test_ros2lite_graph.py: a plain rclpy node to talk to.

Publishes ``std_msgs/String`` "hello N" on /ros2lite_test/chatter (20 Hz, reliable) and
on /ros2lite_test/sensor (20 Hz, the sensor-data QoS: best effort), and a simulated
/clock running twice as fast as the wall clock (from 1000 s, 0.1 s per 50 ms tick).
Remembers the last string received on /ros2lite_test/in, returns it from the
std_srvs/Trigger service /ros2lite_test/last, and answers fourpin_msgs/srv/EvaluateGrasp
on /ros2lite_test/evaluate by echoing the request (message = "<shape>:<number of polygon
points>", reward = p1 + 2 p2, pins = the first polygon points). Declares parameters of
several types (see PARAMETERS; ``count`` is limited to 0..10, ``mode`` is read-only) and
serves the action /ros2lite_test/execute (fourpin_msgs/action/ExecuteGrasp): two feedback
messages (stages "plan", "close"), then success with message "<method>:<seed>"; a goal of
method "wait" runs until it is canceled.
It is not a product node.
"""

import time

import rclpy
from fourpin_msgs.action import ExecuteGrasp
from fourpin_msgs.srv import EvaluateGrasp
from geometry_msgs.msg import Point
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.action import ActionServer, CancelResponse
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.executors import MultiThreadedExecutor
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from rosgraph_msgs.msg import Clock
from std_msgs.msg import String
from std_srvs.srv import Trigger

PARAMETERS = {
    "flag": True,
    "count": 3,
    "ratio": 0.5,
    "label": "hello",
    "names": ["a", "b"],
    "sizes": [1, 2, 3],
    "gains": [0.5, 1.5],
    "mode": "fixed",
    "limits.speed": 2.0,
}


class HelperNode(Node):
    """The node the ros2lite tests call, echo and publish to."""

    def __init__(self) -> None:
        super().__init__("ros2lite_test_node")
        self._last = ""
        self._count = 0
        self._declare_parameters()
        self._pub = self.create_publisher(String, "/ros2lite_test/chatter", 10)
        self._sensor = self.create_publisher(String, "/ros2lite_test/sensor",
                                             qos_profile_sensor_data)
        self._sim_clock = self.create_publisher(Clock, "/clock", 10)
        self.create_subscription(String, "/ros2lite_test/in", self._on_in, 10)
        self.create_service(Trigger, "/ros2lite_test/last", self._on_last)
        self.create_service(EvaluateGrasp, "/ros2lite_test/evaluate", self._on_evaluate)
        # own group: the action's sleeps do not hold up the timer and the services
        ActionServer(self, ExecuteGrasp, "/ros2lite_test/execute", self._on_execute,
                     callback_group=ReentrantCallbackGroup(),
                     cancel_callback=lambda _goal: CancelResponse.ACCEPT)
        self.create_timer(0.05, self._tick)

    def _declare_parameters(self) -> None:
        ranges = {
            "count": ParameterDescriptor(
                description="A bounded integer",
                integer_range=[IntegerRange(from_value=0, to_value=10, step=1)]),
            "ratio": ParameterDescriptor(
                floating_point_range=[FloatingPointRange(from_value=0.0, to_value=1.0)]),
            "mode": ParameterDescriptor(description="Set at start only", read_only=True),
        }
        for name, value in PARAMETERS.items():
            self.declare_parameter(name, value, ranges.get(name, ParameterDescriptor()))

    def _tick(self) -> None:
        self._count += 1
        self._pub.publish(String(data=f"hello {self._count}"))
        self._sensor.publish(String(data=f"sensor {self._count}"))
        sim = Clock()
        sim.clock.sec, tenths = 1000 + self._count // 10, self._count % 10
        sim.clock.nanosec = tenths * 100_000_000
        self._sim_clock.publish(sim)

    def _on_execute(self, goal_handle):
        if goal_handle.request.method == "wait":   # until canceled (30 s at most)
            end = time.monotonic() + 30.0
            while not goal_handle.is_cancel_requested and time.monotonic() < end:
                time.sleep(0.05)
            goal_handle.canceled()
            return ExecuteGrasp.Result(success=False, message="canceled while waiting")
        for stage in ("plan", "close"):
            goal_handle.publish_feedback(ExecuteGrasp.Feedback(stage=stage, elapsed=0.1))
            time.sleep(0.1)
        goal_handle.succeed()
        goal = goal_handle.request
        return ExecuteGrasp.Result(success=True, message=f"{goal.method}:{goal.seed}")

    def _on_in(self, msg: String) -> None:
        self._last = msg.data

    def _on_last(self, _request: Trigger.Request, response: Trigger.Response):
        response.success = bool(self._last)
        response.message = self._last
        return response

    def _on_evaluate(self, request: EvaluateGrasp.Request, response: EvaluateGrasp.Response):
        points = request.polygon.points
        response.success = True
        response.message = f"{request.shape}:{len(points)}"
        response.reward = request.p1 + 2.0 * request.p2
        response.on_contour = [i < len(points) for i in range(4)]
        response.pins = [Point(x=float(p.x), y=float(p.y)) for p in points[:4]] + [
            Point() for _ in range(4 - min(4, len(points)))
        ]
        return response


def main() -> None:
    """Spin the helper node until interrupted; prints ``ready`` once it is up."""
    rclpy.init()
    node = HelperNode()
    print("ready", flush=True)
    try:
        rclpy.spin(node, executor=MultiThreadedExecutor())
    except KeyboardInterrupt:
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
