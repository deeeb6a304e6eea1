"""
gqs_node: grasp quality (/gqs) and synthetic planning (/plan_grasp) services.

A thin ROS wrapper around ``fourpin.gqs.GraspScorer`` and ``fourpin.planner.plan``. The
object of a request is a named shape, a polygon, or the cross-section recovered from the
latest ``/camera/image_raw``; scorers and plans are cached per polygon so that a repeated
query is a lookup. Invalid requests answer ``success: false`` with the reason, checked
before any work (a polygon's vertex count first: ``limits`` of config/objects.yaml).

Threads: one single-threaded executor takes messages and requests; the work of a request
runs on a worker thread while its coroutine callback waits, so a plan (~0.4 s for a
512-vertex polygon) never holds up /gqs, the camera or the refusal of another client's bad
request. One worker plans, one at a time (more would only share the GIL and the cores) with
its own scorers; one evaluates /gqs, one request at a time (its scorers' caches are not
thread-safe). rclpy's multi-threaded executor is not used: idle, beside a sim_node's /clock,
it costs four times the CPU of the single-threaded one (``fourpin_ros.node.in_thread``).
"""

from __future__ import annotations

import hashlib
import time
from concurrent.futures import ThreadPoolExecutor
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
from fourpin_ros.node import declare_parameters, in_thread, run_node, serve_async
from rcl_interfaces.msg import IntegerRange, ParameterDescriptor
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import Image

from fourpin import polygon as fp_polygon
from fourpin import shapes
from fourpin.gqs import GraspScorer
from fourpin.gripper import GripperParams
from fourpin.lru import LruCache
from fourpin.planner import PlannedGrasp, plan
from fourpin.vision.camera import CameraModel
from fourpin.vision.contour import polygon_from_image
from fourpin_msgs.srv import EvaluateGrasp, PlanGrasp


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
        self._scorers: LruCache[str, GraspScorer] = LruCache(size)
        self._plans: LruCache[str, PlannedGrasp | None] = LruCache(size)
        self._camera = CameraModel.from_config()
        self._image: Image | None = None
        self._camera_poly: tuple[bytes, np.ndarray] | None = None
        self._evaluator = ThreadPoolExecutor(1, thread_name_prefix='gqs')
        self._planner = ThreadPoolExecutor(1, thread_name_prefix='plan_grasp')
        self.create_subscription(Image, 'camera/image_raw', self._on_image,
                                 qos_profile_sensor_data)
        # reentrant: a request waiting for its worker holds no other back
        group = ReentrantCallbackGroup()
        self.create_service(EvaluateGrasp, 'gqs', self._on_gqs, callback_group=group)
        self.create_service(PlanGrasp, 'plan_grasp', self._on_plan, callback_group=group)
        self.get_logger().info('serving /gqs and /plan_grasp')

    def _on_image(self, msg: Image) -> None:
        self._image = msg

    def destroy_node(self) -> None:
        """Stop the workers (a running request finishes), then destroy the node."""
        self._evaluator.shutdown(cancel_futures=True)
        self._planner.shutdown(cancel_futures=True)
        super().destroy_node()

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
        """Cross-section in the camera's {G} from the latest image (a few ms; per frame)."""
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
        # its own scorer: /gqs's may be in use on the /gqs worker
        return plan(poly, GraspScorer(poly, validated=True))

    async def _on_gqs(self, req: EvaluateGrasp.Request,
                      res: EvaluateGrasp.Response) -> EvaluateGrasp.Response:
        async def work() -> str:
            # the whole request is checked here, at once; only the scoring waits its turn
            if not all_finite(req.x, req.y, req.gamma):
                raise ValueError(f'object pose is not finite: x={req.x:.4g} y={req.y:.4g} '
                                 f'gamma={req.gamma:.4g}')
            params = GripperParams(req.p1, req.p2, req.q, req.r).validate()
            key, poly = self._object(req.shape, req.polygon, req.use_camera)
            scorer = self._scorer
            ev = await in_thread(self, self._evaluator, lambda: scorer(key, poly).evaluate(
                params, (req.x, req.y, req.gamma)))
            res.reward, res.gqs = float(ev.reward), float(ev.gqs)
            res.form_closure = bool(ev.form_closure)
            res.on_contour = [bool(b) for b in ev.on_contour]
            res.distances = np.asarray(ev.distances, dtype=float)
            res.pins = points_to_msgs(ev.pins)
            return f'reward {res.reward:.6f}, form closure {res.form_closure}'
        return await serve_async(self, 'gqs', work, res)

    async def _on_plan(self, req: PlanGrasp.Request,
                       res: PlanGrasp.Response) -> PlanGrasp.Response:
        async def work() -> str:
            key, poly = self._object(req.shape, req.polygon, req.use_camera)
            t0 = time.perf_counter()
            best = await in_thread(self, self._planner,
                                   lambda: self._plans.get(key, lambda: self._plan(poly)))
            if best is None:
                raise ValueError('no form-closure grasp exists within the gripper ranges')
            res.grasp = grasp_to_msg(best)
            return f'gqs {best.gqs:.3f} ({time.perf_counter() - t0:.3f} s)'
        return await serve_async(self, 'plan_grasp', work, res)


def main(args: list[str] | None = None) -> None:
    """Run gqs_node until Ctrl-C or shutdown."""
    run_node(GqsNode, 'gqs_node', args)


if __name__ == '__main__':
    main()
