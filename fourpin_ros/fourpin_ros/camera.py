"""
The in-hand camera as a node sees a real one: intrinsics from camera_info, pose from TF.

``CameraInput`` subscribes ``camera/camera_info`` (sensor-data QoS, the driver's) and
``tf_static`` (latched, as tf2_ros's static listener: every transform ever received is
kept, since a latched message may hold only one broadcaster's batch), both relative
names. Its ``rectify`` turns an rgb8 ``sensor_msgs/Image`` of that camera into the
canonical top view that the policy and the contour code read
(``CameraModel.from_config()``, :mod:`fourpin.vision.rectify`): K and the size come from
the latest camera_info, the camera's pose T_GC from the static transforms that join the
gripper frame (``config/sim.yaml`` ``frames.gripper``) and the image's
``header.frame_id``. The node keeps no camera constants of its own. The view is exact at
every depth for a camera whose optical centre is {G}'s origin (any K, any rotation); with
a hand-eye offset it is exact on the plane z = ``view_distance`` of {G} (the pre-grasp
view), approximate at other depths. Images are taken as undistorted (``image_rect`` or
a distortion-free camera); a camera_info with distortion is warned about once.
"""

from __future__ import annotations

import threading

import numpy as np
from rclpy.callback_groups import CallbackGroup
from rclpy.node import Node
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    QoSProfile,
    ReliabilityPolicy,
    qos_profile_sensor_data,
)
from sensor_msgs.msg import CameraInfo, Image

from fourpin import config
from fourpin.frames import chain_pose, pose_from_quat
from fourpin.lru import LruCache
from fourpin.vision.camera import CameraModel
from fourpin.vision.rectify import ViewRectifier
from fourpin_ros.conversions import msg_to_image
from tf2_msgs.msg import TFMessage

CAMERA_INFO, TF_STATIC = 'camera/camera_info', 'tf_static'   # relative names
# tf2_ros.StaticTransformListener's QoS: the broadcasters' latched messages reach late joiners
STATIC_QOS = QoSProfile(depth=1, history=HistoryPolicy.KEEP_LAST,
                        durability=DurabilityPolicy.TRANSIENT_LOCAL,
                        reliability=ReliabilityPolicy.RELIABLE)
CACHE_SIZE = 4   # rectifiers kept (one per camera: K, size, frame and pose)


def _frame(name: str) -> str:
    """Return a TF frame id without a leading slash (tf2 refuses those)."""
    return name.lstrip('/')


class CameraInput:
    """A node's view of the in-hand camera: camera_info + /tf_static -> canonical images."""

    def __init__(self, node: Node, callback_group: CallbackGroup | None = None,
                 gripper_frame: str | None = None, camera: CameraModel | None = None,
                 info_topic: str = CAMERA_INFO, tf_static_topic: str = TF_STATIC) -> None:
        """
        Subscribe ``node`` to the camera's ``info_topic`` and to ``tf_static_topic``.

        ``callback_group``: of both subscriptions; ``gripper_frame``: the frame {G} of the
        canonical view (default ``config/sim.yaml`` ``frames.gripper``); ``camera``: the
        canonical view (default ``CameraModel.from_config()``).
        """
        self._node = node
        self._camera = camera or CameraModel.from_config()
        self.gripper_frame = _frame(gripper_frame or config.load('sim')['frames']['gripper'])
        self._lock = threading.Lock()
        self._info: CameraInfo | None = None
        self._static: dict[str, tuple[str, np.ndarray]] = {}  # child -> (parent, T_parent_child)
        self._rectifiers: LruCache[tuple, ViewRectifier] = LruCache(CACHE_SIZE)
        self._warned: set[str] = set()
        node.create_subscription(CameraInfo, info_topic, self._on_info, qos_profile_sensor_data,
                                 callback_group=callback_group)
        node.create_subscription(TFMessage, tf_static_topic, self._on_static, STATIC_QOS,
                                 callback_group=callback_group)
        self.info_topic = node.resolve_topic_name(info_topic)
        self.tf_static_topic = node.resolve_topic_name(tf_static_topic)

    # --- inputs ---------------------------------------------------------------------
    def _on_info(self, msg: CameraInfo) -> None:
        with self._lock:
            self._info = msg

    def _on_static(self, msg: TFMessage) -> None:
        """Keep every static transform: a child has one parent, the latest one received."""
        got = {}
        for tf in msg.transforms:
            tr, q = tf.transform.translation, tf.transform.rotation
            try:
                t = pose_from_quat(np.array([tr.x, tr.y, tr.z]), np.array([q.x, q.y, q.z, q.w]))
            except ValueError as e:
                self._node.get_logger().warn(
                    f'{self.tf_static_topic}: {tf.header.frame_id} -> {tf.child_frame_id} '
                    f'ignored: {e}')
                continue
            got[_frame(tf.child_frame_id)] = (_frame(tf.header.frame_id), t)
        with self._lock:
            self._static.update(got)

    @property
    def has_info(self) -> bool:
        """Return True once a camera_info has arrived."""
        return self._info is not None

    # --- outputs --------------------------------------------------------------------
    def camera_model(self) -> CameraModel:
        """Return the canonical camera: the intrinsics of every image ``rectify`` returns."""
        return self._camera

    def camera_pose(self, frame_id: str) -> np.ndarray:
        """
        Return the pose T_GC (4, 4, m) of frame ``frame_id`` in the gripper frame.

        Composed from the static transforms received so far; ValueError naming the
        topic when they do not join the two frames.
        """
        with self._lock:
            edges = [(parent, child, t) for child, (parent, t) in self._static.items()]
        try:
            return chain_pose(edges, self.gripper_frame, _frame(frame_id))
        except ValueError:
            known = sorted({f for p, c, _ in edges for f in (p, c)})
            raise ValueError(f'{self.tf_static_topic} has no chain of transforms from '
                             f"'{self.gripper_frame}' to the camera frame '{frame_id}' "
                             f'(frames received: {", ".join(known) or "none"})') from None

    def rectify(self, msg: Image) -> np.ndarray:
        """
        Return the canonical view (H, W, 3) uint8 RGB of an rgb8 image of the camera.

        The image of the canonical camera itself is returned as it is (a view of the
        message's buffer, no copy). ValueError, naming the topic, when no camera_info has
        arrived, the image's size is not camera_info's, camera_info has binning or a
        region of interest, or ``tf_static`` does not join the gripper frame and the
        image's frame; also for an image that is not rgb8 or a camera that does not see
        the canonical view's plane.
        """
        with self._lock:
            info = self._info
        if info is None:
            raise ValueError(f'no {self.info_topic} received yet: the intrinsics of the '
                             'camera are unknown')
        if (msg.width, msg.height) != (info.width, info.height):
            raise ValueError(f'the image is {msg.width}x{msg.height} px but '
                             f'{self.info_topic} says {info.width}x{info.height}')
        if info.binning_x > 1 or info.binning_y > 1 or info.roi.width or info.roi.height:
            raise ValueError(f'{self.info_topic}: binning and regions of interest are not '
                             'supported')
        frame = _frame(msg.header.frame_id or info.header.frame_id)
        if not frame:
            raise ValueError(f'neither the image nor {self.info_topic} names a frame_id')
        t_gc = self.camera_pose(frame)
        k = np.asarray(info.k, dtype=float)
        key = (k.tobytes(), info.width, info.height, frame, t_gc.tobytes())
        rect = self._rectifiers.get(key, lambda: self._rectifier(info, k, frame, t_gc))
        return rect(msg_to_image(msg))

    def _rectifier(self, info: CameraInfo, k: np.ndarray, frame: str,
                   t_gc: np.ndarray) -> ViewRectifier:
        """Build the rectifier of a new camera (and say what is odd about it, once)."""
        try:
            rect = ViewRectifier(k, info.width, info.height, t_gc, self._camera)
        except ValueError as e:
            raise ValueError(f'camera {frame} ({self.info_topic}): {e}') from None
        log = self._node.get_logger()
        if np.any(np.asarray(info.d, dtype=float) != 0) and 'd' not in self._warned:
            self._warned.add('d')
            log.warn(f'{self.info_topic} has distortion {list(info.d)}: the images are '
                     'taken as undistorted (subscribe to a rectified image)')
        if not rect.covers_view and frame not in self._warned:
            self._warned.add(frame)
            log.warn(f'camera {frame} does not see all of the canonical view: its border '
                     'is repeated there')
        if not rect.identity:
            log.info(f'camera {frame}: {info.width}x{info.height} px rectified to the '
                     f'canonical {self._camera.width}x{self._camera.height} view '
                     f'({rect.supersample}x supersampled)')
        return rect
