"""Test infrastructure for tests/test_ros2lite_graph.py: a plain rclpy node to talk to.

Publishes ``std_msgs/String`` "hello N" on /ros2lite_test/chatter (20 Hz), remembers
the last string received on /ros2lite_test/in, returns it from the std_srvs/Trigger
service /ros2lite_test/last, and answers fourpin_msgs/srv/EvaluateGrasp on
/ros2lite_test/evaluate by echoing the request (message = "<shape>:<number of polygon
points>", reward = p1 + 2 p2, pins = the first polygon points). It is not a product node.
"""

import rclpy
from geometry_msgs.msg import Point
from rclpy.node import Node
from std_msgs.msg import String
from std_srvs.srv import Trigger

from fourpin_msgs.srv import EvaluateGrasp


class HelperNode(Node):
    """The node the ros2lite tests call, echo and publish to."""

    def __init__(self) -> None:
        super().__init__("ros2lite_test_node")
        self._last = ""
        self._count = 0
        self._pub = self.create_publisher(String, "/ros2lite_test/chatter", 10)
        self.create_subscription(String, "/ros2lite_test/in", self._on_in, 10)
        self.create_service(Trigger, "/ros2lite_test/last", self._on_last)
        self.create_service(EvaluateGrasp, "/ros2lite_test/evaluate", self._on_evaluate)
        self.create_timer(0.05, self._tick)

    def _tick(self) -> None:
        self._count += 1
        self._pub.publish(String(data=f"hello {self._count}"))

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
        rclpy.spin(node)
    except KeyboardInterrupt:
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
