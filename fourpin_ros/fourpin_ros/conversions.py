"""
Conversions between ROS messages and the core library's numpy types.

Images: ``sensor_msgs/Image`` (rgb8) <-> ``(H, W, 3) uint8`` arrays, one memcpy into a
message and none out of one (no per-element Python loop); polygons:
``geometry_msgs/Polygon`` <-> ``(N, 2)`` float64 arrays in metres; grasps:
``fourpin_msgs/Grasp`` <-> ``fourpin.planner.PlannedGrasp``; trials:
``fourpin.sequence.Trial`` <-> ``fourpin_msgs/GraspResult`` (and the trial an
``ExecuteGrasp`` goal asks for); poses (4, 4) ->
``geometry_msgs/TransformStamped`` (/tf) and ``Pose``; times: seconds <->
``builtin_interfaces/Time`` and ``Duration``.
Used by all the fourpin nodes, so it lives in one place (this package).
"""

from __future__ import annotations

import array
import hashlib
import math
from typing import Any

import numpy as np
from builtin_interfaces.msg import Duration, Time
from geometry_msgs.msg import Point, Point32, Polygon, Pose, Quaternion, TransformStamped
from sensor_msgs.msg import CameraInfo, Image

from fourpin import polygon as fp_polygon
from fourpin.frames import quat_from_matrix
from fourpin.gripper import GripperParams, pins_from_params
from fourpin.planar import inverse
from fourpin.planner import PlannedGrasp
from fourpin.sequence import Trial
from fourpin_msgs.msg import Grasp, GraspResult

RGB8 = 'rgb8'
DEPTH = '32FC1'   # REP 118: depth images in metres, float32
NS = 1_000_000_000
CLOCK_MISMATCH = 600.0  # s: stamps this far from a node's clock mean another time base
UNPLANNED = ('vision', 'no_grasp')  # the failed stages of a trial that planned no grasp


def to_time(seconds: float) -> Time:
    """Return ``seconds`` (s, >= 0) as a ``builtin_interfaces/Time``, to the nearest ns."""
    # whole nanoseconds first: a time a hair below a whole second (2 ms steps add up to
    # 0.99999999999 s) must round up to it, not give the second before (a stamp 1 s early)
    sec, nanosec = divmod(int(round(seconds * 1e9)), NS)
    return Time(sec=sec, nanosec=nanosec)


def to_duration(seconds: float) -> Duration:
    """Return ``seconds`` (s, >= 0) as a ``builtin_interfaces/Duration``, to the nearest ns."""
    sec, nanosec = divmod(int(round(seconds * 1e9)), NS)
    return Duration(sec=sec, nanosec=nanosec)


def seconds(t: Time | Duration) -> float:
    """Return a ``builtin_interfaces/Time`` or ``Duration`` in s."""
    return t.sec + 1e-9 * t.nanosec


def image_to_msg(rgb: np.ndarray, stamp: Time | None = None, frame_id: str = '') -> Image:
    """
    Wrap an ``(H, W, 3) uint8`` RGB array as an rgb8 ``sensor_msgs/Image``.

    The pixel buffer is copied once (memcpy into the message's byte array).
    """
    rgb = np.ascontiguousarray(rgb)
    if rgb.dtype != np.uint8 or rgb.ndim != 3 or rgb.shape[2] != 3:
        raise ValueError(f'expected an (H, W, 3) uint8 image, got {rgb.dtype} {rgb.shape}')
    return _image_msg(rgb, RGB8, stamp, frame_id)


def _image_msg(pixels: np.ndarray, encoding: str, stamp: Time | None,
               frame_id: str) -> Image:
    """Wrap C-contiguous (H, W, ...) little-endian ``pixels`` as an Image, rows packed."""
    msg = Image()
    if stamp is not None:
        msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.height, msg.width = int(pixels.shape[0]), int(pixels.shape[1])
    msg.encoding, msg.is_bigendian = encoding, 0
    msg.step = pixels.nbytes // max(msg.height, 1)
    buf = array.array('B')
    buf.frombytes(memoryview(pixels).cast('B'))
    msg.data = buf
    return msg


def msg_to_image(msg: Image) -> np.ndarray:
    """
    View an rgb8 ``sensor_msgs/Image`` as an ``(H, W, 3) uint8`` array (no copy).

    Raises ValueError for another encoding or a buffer that does not match its size.
    """
    if msg.encoding != RGB8:
        raise ValueError(f"expected encoding '{RGB8}', got '{msg.encoding}'")
    if msg.step < 3 * msg.width or len(msg.data) != msg.step * msg.height:
        raise ValueError(f'image buffer of {len(msg.data)} bytes does not match '
                         f'{msg.height} rows x {msg.step} bytes')
    flat = np.frombuffer(msg.data, dtype=np.uint8).reshape(msg.height, msg.step)
    return flat[:, :3 * msg.width].reshape(msg.height, msg.width, 3)


def depth_to_msg(depth: np.ndarray, stamp: Time | None = None, frame_id: str = '') -> Image:
    """Wrap an ``(H, W)`` depth image (m) as a 32FC1 ``sensor_msgs/Image`` (REP 118)."""
    depth = np.ascontiguousarray(depth, dtype='<f4')
    if depth.ndim != 2:
        raise ValueError(f'expected an (H, W) depth image, got shape {depth.shape}')
    return _image_msg(depth, DEPTH, stamp, frame_id)


def msg_to_depth(msg: Image) -> np.ndarray:
    """
    View a 32FC1 ``sensor_msgs/Image`` as an ``(H, W) float32`` array of metres (no copy).

    Raises ValueError for another encoding or a buffer that does not match its size.
    """
    if msg.encoding != DEPTH:
        raise ValueError(f"expected encoding '{DEPTH}', got '{msg.encoding}'")
    if msg.step != 4 * msg.width or len(msg.data) != msg.step * msg.height:
        raise ValueError(f'depth buffer of {len(msg.data)} bytes does not match '
                         f'{msg.height} rows x {msg.step} bytes')
    order = '>' if msg.is_bigendian else '<'
    return np.frombuffer(msg.data, dtype=f'{order}f4').reshape(msg.height, msg.width)


def camera_info_msg(k: np.ndarray, width: int, height: int, stamp: Time | None = None,
                    frame_id: str = '') -> CameraInfo:
    """Build a ``sensor_msgs/CameraInfo`` of an undistorted pinhole camera with intrinsics K."""
    k = np.asarray(k, dtype=float).reshape(3, 3)
    msg = CameraInfo()
    if stamp is not None:
        msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.width, msg.height = int(width), int(height)
    msg.distortion_model = 'plumb_bob'
    msg.d = [0.0] * 5
    msg.k = k.ravel()
    msg.r = np.eye(3).ravel()
    msg.p = np.hstack([k, np.zeros((3, 1))]).ravel()
    return msg


def transform_to_msg(parent: str, child: str, t: np.ndarray,
                     stamp: Time | None = None) -> TransformStamped:
    """Build the ``TransformStamped`` of ``child``'s pose ``t`` (4, 4, m) in ``parent``."""
    return transforms_to_msgs([(parent, child, np.asarray(t, float))], stamp)[0]


def transforms_to_msgs(frames: list[tuple[str, str, np.ndarray]],
                       stamp: Time | None = None) -> list[TransformStamped]:
    """
    Build the ``TransformStamped`` of many (parent, child, 4x4) at once.

    One quaternion conversion for all: a sample's /tf in a fraction of the time.
    """
    if not frames:
        return []
    t = np.stack([f[2] for f in frames])
    quats = quat_from_matrix(t[:, :3, :3]).tolist()
    out = []
    xyzs = t[:, :3, 3].tolist()
    for (parent, child, _), xyz, (qx, qy, qz, qw) in zip(frames, xyzs, quats, strict=True):
        msg = TransformStamped(child_frame_id=child)
        msg.header.frame_id = parent
        if stamp is not None:
            msg.header.stamp = stamp
        tr, rot = msg.transform.translation, msg.transform.rotation
        tr.x, tr.y, tr.z = xyz
        rot.x, rot.y, rot.z, rot.w = qx, qy, qz, qw
        out.append(msg)
    return out


def pose_to_msg(t: np.ndarray) -> Pose:
    """Build the ``geometry_msgs/Pose`` of a 4x4 pose (m)."""
    msg = Pose(orientation=_quaternion(t))
    msg.position.x, msg.position.y, msg.position.z = (float(v) for v in t[:3, 3])
    return msg


def _quaternion(t: np.ndarray) -> Quaternion:
    x, y, z, w = (float(v) for v in quat_from_matrix(np.asarray(t)[:3, :3]))
    return Quaternion(x=x, y=y, z=z, w=w)


def polygon_to_msg(poly: np.ndarray) -> Polygon:
    """Convert an ``(N, 2)`` polygon in metres to ``geometry_msgs/Polygon`` (z = 0)."""
    pts = np.asarray(poly, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 2:
        raise ValueError(f'expected an (N, 2) polygon, got shape {pts.shape}')
    return Polygon(points=[Point32(x=float(x), y=float(y), z=0.0) for x, y in pts])


def msg_to_polygon(msg: Polygon) -> np.ndarray:
    """Convert ``geometry_msgs/Polygon`` to an ``(N, 2)`` float64 array in metres (z dropped)."""
    return np.array([(p.x, p.y) for p in msg.points], dtype=float).reshape(-1, 2)


def points_to_msgs(points: np.ndarray) -> list[Point]:
    """Convert ``(M, 2)`` planar points in metres to ``geometry_msgs/Point`` (z = 0)."""
    return [Point(x=float(x), y=float(y), z=0.0) for x, y in np.asarray(points, dtype=float)]


def msgs_to_points(msgs: list[Point]) -> np.ndarray:
    """Convert ``geometry_msgs/Point`` messages to an ``(M, 2)`` array in metres (z dropped)."""
    return np.array([(p.x, p.y) for p in msgs], dtype=float).reshape(-1, 2)


def grasp_to_msg(grasp: PlannedGrasp) -> Grasp:
    """Convert a planned grasp to ``fourpin_msgs/Grasp`` (m, rad; pins in the object frame)."""
    p = grasp.params
    x, y, gamma = grasp.pose
    return Grasp(p1=float(p.p1), p2=float(p.p2), q=float(p.q), r=float(p.r), x=float(x),
                 y=float(y), gamma=float(gamma), pins=points_to_msgs(grasp.pins),
                 pin_radius=float(grasp.pin_radius), gqs=float(grasp.gqs),
                 form_closure=bool(grasp.form_closure),
                 planning_time_s=float(grasp.planning_time_s))


def msg_to_grasp(msg: Grasp) -> PlannedGrasp:
    """Convert ``fourpin_msgs/Grasp`` back to a ``PlannedGrasp`` (its depth is not carried: 0)."""
    return PlannedGrasp(params=GripperParams(msg.p1, msg.p2, msg.q, msg.r),
                        pose=(msg.x, msg.y, msg.gamma), pins=msgs_to_points(msg.pins),
                        gqs=msg.gqs, form_closure=msg.form_closure,
                        planning_time_s=msg.planning_time_s, depth=0.0,
                        pin_radius=msg.pin_radius)


def goal_to_trial(goal: Any) -> tuple[int, int, int, float | None]:
    """
    Return the trial an ``ExecuteGrasp`` goal (or request) asks for.

    (object_index, trial, seed, force): the arguments of ``GraspSequence.trial``, the force
    in N (None: no disturbance). ValueError for a force outside [0, 100] N or a negative
    seed, object index or trial.
    """
    if goal.disturb and not (math.isfinite(goal.disturbance_n)
                             and 0.0 <= goal.disturbance_n <= 100.0):
        raise ValueError(f'disturbance_n must be in [0, 100] N, got {goal.disturbance_n}')
    for field in ('seed', 'object_index', 'trial'):
        if getattr(goal, field) < 0:
            raise ValueError(f'{field} must be >= 0, got {getattr(goal, field)}')
    return (int(goal.object_index), int(goal.trial), int(goal.seed),
            float(goal.disturbance_n) if goal.disturb else None)


def trial_to_result(trial: Trial, disturbance_n: float | None, pin_radius: float,
                    result: GraspResult | None = None) -> GraspResult:
    """
    Fill a ``fourpin_msgs/GraspResult`` with a trial of the grasp sequence; return it.

    ``disturbance_n``: the force applied after the lift, N (None: none was). After a close
    (the trial has ``contacts``) the grasp is filled in: the closed params, the pose of {V}
    in {G}, the pins in {V} with ``pin_radius`` (m), and the object in the gripper.
    ``result`` (default: a new message) is filled in place; its other fields are left.
    """
    r = GraspResult() if result is None else result
    disturbed = disturbance_n is not None
    r.planning_time_s = float(trial.planning_time_s) if trial.planned else 0.0
    r.grasp.planning_time_s = r.planning_time_s
    r.held, r.held_any = bool(trial.held), bool(trial.held_any)
    r.held_under_disturbance = bool(trial.held_5n) and disturbed
    r.held_under_disturbance_any = bool(trial.held_5n_any) and disturbed
    r.certified, r.reached_closure = bool(trial.certified), bool(trial.reached_closure)
    r.grasped, r.failure = bool(trial.grasped), trial.failure
    r.disturbance_n = float(disturbance_n) if disturbed else 0.0
    if trial.contacts:
        r.contacts = [bool(c) for c in trial.contacts]
        o = r.object_in_gripper
        o.x, o.y, o.theta = (float(v) for v in trial.object_pose[:3])
        params, g = GripperParams(*trial.params).as_array(), r.grasp
        g.p1, g.p2, g.q, g.r = (float(v) for v in params)
        g.x, g.y, g.gamma = (float(v) for v in trial.pose)
        g.pins = points_to_msgs(fp_polygon.transform(pins_from_params(params),
                                                     *inverse(trial.pose)))
        g.pin_radius = float(pin_radius)
    return r


def result_to_trial(r: GraspResult, index: int, k: int, message: str) -> Trial:
    """
    Return the ``fourpin.sequence.Trial`` of a GraspResult: trial ``k`` of object ``index``.

    What the message does not carry is left empty (one close: ``attempts`` 1; no drifts,
    no ``beyond`` forces); ``planning_time_s`` is NaN when no grasp was planned.
    """
    planned = r.failure not in UNPLANNED
    g, o = r.grasp, r.object_in_gripper
    return Trial(object=index, trial=k, planned=planned, grasped=r.grasped, held=r.held,
                 held_5n=r.held_under_disturbance, held_beyond=(), held_any=r.held_any,
                 held_5n_any=r.held_under_disturbance_any, attempts=1,
                 planning_time_s=r.planning_time_s if planned else float('nan'),
                 drift=(), failure=r.failure, message=message, certified=r.certified,
                 reached_closure=r.reached_closure, params=(g.p1, g.p2, g.q, g.r),
                 pose=(g.x, g.y, g.gamma), contacts=tuple(bool(c) for c in r.contacts),
                 object_pose=(o.x, o.y, o.theta))


def all_finite(*values: float) -> bool:
    """Return True when every value is a finite number (no NaN or inf)."""
    return all(math.isfinite(v) for v in values)


def polygon_key(poly: np.ndarray) -> str:
    """Hash a polygon's vertices (rounded to 0.1 um) into a key (caches, object names)."""
    return hashlib.sha1(np.round(poly, 7).astype(np.float64).tobytes()).hexdigest()
