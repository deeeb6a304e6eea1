"""
gqs_node: grasp quality (/gqs) and synthetic planning (/plan_grasp) services.

A thin ROS wrapper around ``fourpin.gqs.GraspScorer`` and ``fourpin.planner.plan``. The
object of a request is a named shape, a polygon, or the cross-section recovered from the
latest ``/camera/image_raw``; scorers and plans are cached per polygon so that a repeated
query is a lookup. Invalid requests answer ``success: false`` with the reason, checked
before any work (a polygon's vertex count first: ``limits`` of config/objects.yaml).

Threads: a multi-threaded executor runs /plan_grasp in a reentrant callback group, so a
plan (~0.4 s for a 512-vertex polygon) never holds up /gqs, the camera or the refusal of
another client's bad request. Plans run one at a time (more would only share the GIL and
the cores, and slow every other callback) and build their own scorers; /gqs runs one
request at a time (its scorers' caches are not thread-safe).
"""

from __future__ import annotations

import hashlib
import threading
import time
from collections import OrderedDict
from collections.abc import Callable
from typing import Any

import numpy as np
from fourpin_ros.conversions import (
    all_finite,
    grasp_to_msg,
    msg_to_image,
    msg_to_polygon,
    points_to_msgs,
    polygon_key,
)
from fourpin_ros.node import declare_parameters, run_node, serve
from rcl_interfaces.msg import IntegerRange, ParameterDescriptor
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup, ReentrantCallbackGroup
from rclpy.executors import MultiThreadedExecutor
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import Image

from fourpin import polygon as fp_polygon
from fourpin import shapes
from fourpin.gqs import GraspScorer
from fourpin.gripper import GripperParams
from fourpin.planner import PlannedGrasp, plan
from fourpin.vision.camera import CameraModel
from fourpin.vision.contour import polygon_from_image
from fourpin_msgs.srv import EvaluateGrasp, PlanGrasp

# Executor threads: /gqs, the camera and THREADS - 2 /plan_grasp requests (one planning,
# the others checked and waiting for it); a thread waiting costs nothing
THREADS = 16


class LruCache:
    """A small thread-safe least-recently-used mapping from keys to lazily built values."""

    def __init__(self, size: int) -> None:
        """Keep at most ``size`` entries."""
        self.size = size
        self._items: OrderedDict[str, Any] = OrderedDict()
        self._lock = threading.Lock()

    def get(self, key: str, build: Callable[[], Any]) -> Any:
        """Return the value of ``key``, building (and caching) it on a miss."""
        with self._lock:
            if key in self._items:
                self._items.move_to_end(key)
                return self._items[key]
        value = build()  # unlocked: a slow build must not hold up the other threads
        with self._lock:
            self._items[key] = value
            while len(self._items) > self.size:
                self._items.popitem(last=False)
        return value

    def __len__(self) -> int:
        """Return the number of cached entries."""
        with self._lock:
            return len(self._items)


class GqsNode(Node):
    """Serves /gqs (EvaluateGrasp) and /plan_grasp (PlanGrasp) with per-object caches."""

    def __init__(self) -> None:
        """Declare parameters, the camera subscription and the two services."""
        super().__init__('gqs_node')
        declare_parameters(self, 'fourpin_gqs', 'gqs_node', {
            'cache_size': ParameterDescriptor(
                description='Objects whose scorer and plan are kept in memory (LRU).',
                read_only=True,
                integer_range=[IntegerRange(from_value=1, to_value=4096, step=1)])})
        size = self.get_parameter('cache_size').value
        self._scorers = LruCache(size)
        self._plans = LruCache(size)
        self._camera = CameraModel.from_config()
        self._image: Image | None = None
        self._camera_poly: tuple[bytes, np.ndarray] | None = None
        self._planning = threading.Lock()
        self.create_subscription(Image, 'camera/image_raw', self._on_image,
                                 qos_profile_sensor_data)
        self.create_service(EvaluateGrasp, 'gqs', self._on_gqs,
                            callback_group=MutuallyExclusiveCallbackGroup())
        self.create_service(PlanGrasp, 'plan_grasp', self._on_plan,
                            callback_group=ReentrantCallbackGroup())
        self.get_logger().info('serving /gqs and /plan_grasp')

    def _on_image(self, msg: Image) -> None:
        self._image = msg

    def _object(self, shape: str, poly_msg: Any, use_camera: bool) -> tuple[str, np.ndarray]:
        """Resolve a request's object to (cache key, validated polygon); ValueError if bad."""
        given = [name for name, on in (('shape', bool(shape)),
                                       ('polygon', len(poly_msg.points) > 0),
                                       ('use_camera', use_camera)) if on]
        if len(given) != 1:
            raise ValueError('give exactly one of shape, polygon (non-empty) or use_camera; '
                             f"got {', '.join(given) if given else 'none'}")
        if shape:
            poly = shapes.get(shape)
        elif use_camera:
            poly = self._camera_polygon()
        else:
            fp_polygon.check_vertex_count(len(poly_msg.points))  # O(1), before converting
            poly = fp_polygon.as_polygon(msg_to_polygon(poly_msg))
        return polygon_key(poly), poly

    def _camera_polygon(self) -> np.ndarray:
        """Cross-section in the camera's {G} from the latest image (cached per frame)."""
        if self._image is None:
            raise ValueError('no camera image received yet on /camera/image_raw')
        rgb = msg_to_image(self._image)
        digest = hashlib.sha1(rgb.tobytes()).digest()
        if self._camera_poly is None or self._camera_poly[0] != digest:
            self._camera_poly = (digest, polygon_from_image(rgb, self._camera))
        return self._camera_poly[1]

    def _scorer(self, key: str, poly: np.ndarray) -> GraspScorer:
        return self._scorers.get(key, lambda: GraspScorer(poly, validated=True))

    def _plan(self, poly: np.ndarray) -> PlannedGrasp | None:
        with self._planning:    # its own scorer: /gqs's may be in use on the /gqs thread
            return plan(poly, GraspScorer(poly, validated=True))

    def _on_gqs(self, req: EvaluateGrasp.Request,
                res: EvaluateGrasp.Response) -> EvaluateGrasp.Response:
        def work() -> str:
            if not all_finite(req.x, req.y, req.gamma):
                raise ValueError(f'object pose is not finite: x={req.x:.4g} y={req.y:.4g} '
                                 f'gamma={req.gamma:.4g}')
            params = GripperParams(req.p1, req.p2, req.q, req.r).validate()
            key, poly = self._object(req.shape, req.polygon, req.use_camera)
            ev = self._scorer(key, poly).evaluate(params, (req.x, req.y, req.gamma))
            res.reward, res.gqs = float(ev.reward), float(ev.gqs)
            res.form_closure = bool(ev.form_closure)
            res.on_contour = [bool(b) for b in ev.on_contour]
            res.distances = np.asarray(ev.distances, dtype=float)
            res.pins = points_to_msgs(ev.pins)
            return f'reward {res.reward:.6f}, form closure {res.form_closure}'
        return serve(self, 'gqs', work, res)

    def _on_plan(self, req: PlanGrasp.Request, res: PlanGrasp.Response) -> PlanGrasp.Response:
        def work() -> str:
            key, poly = self._object(req.shape, req.polygon, req.use_camera)
            t0 = time.perf_counter()
            best = self._plans.get(key, lambda: self._plan(poly))
            if best is None:
                raise ValueError('no form-closure grasp exists within the gripper ranges')
            res.grasp = grasp_to_msg(best)
            return f'gqs {best.gqs:.3f} ({time.perf_counter() - t0:.3f} s)'
        return serve(self, 'plan_grasp', work, res)


def main(args: list[str] | None = None) -> None:
    """Run gqs_node until Ctrl-C or shutdown."""
    run_node(GqsNode, 'gqs_node', args, lambda: MultiThreadedExecutor(num_threads=THREADS))


if __name__ == '__main__':
    main()
