"""Homogeneous frames (4x4, metres, radians) shared by the simulation and the controller.

Engine-free: the ROS controller and the simulated cell build the same poses from here.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Iterable

import numpy as np
from scipy.spatial.transform import Rotation


def rot_z(angle: float) -> np.ndarray:
    """Homogeneous rotation (4, 4) about z by ``angle`` rad."""
    c, s = np.cos(angle), np.sin(angle)
    t = np.eye(4)
    t[:2, :2] = [[c, -s], [s, c]]
    return t


def translation(x: float, y: float, z: float) -> np.ndarray:
    """Homogeneous translation (4, 4), metres."""
    t = np.eye(4)
    t[:3, 3] = (x, y, z)
    return t


FLIP_X = np.diag([1.0, -1.0, -1.0, 1.0])
"""Rotation by pi about x: maps the world's z-up to a z-down frame (the approach axis)."""


def top_down(x: float, y: float, z: float, yaw: float = 0.0) -> np.ndarray:
    """World pose of a gripper frame at (x, y, z) m looking down (z_G = -z_W), turned by yaw."""
    return translation(x, y, z) @ rot_z(yaw) @ FLIP_X


def quat_from_matrix(r: np.ndarray) -> np.ndarray:
    """Rotation matrix (3, 3) -> unit quaternion (x, y, z, w)."""
    return Rotation.from_matrix(np.asarray(r, float)).as_quat()


def pose_from_quat(xyz: np.ndarray, quat_xyzw: np.ndarray) -> np.ndarray:
    """Translation (3,) m and quaternion (x, y, z, w) -> homogeneous pose (4, 4).

    The quaternion is normalised; ValueError for a non-finite or zero one.
    """
    q = np.asarray(quat_xyzw, float)
    p = np.asarray(xyz, float)
    if q.shape != (4,) or p.shape != (3,):
        raise ValueError(f"expected xyz (3,) and quaternion (4,), got {p.shape}, {q.shape}")
    if not (np.isfinite(q).all() and np.isfinite(p).all()):
        raise ValueError(f"pose is not finite: xyz {p.tolist()}, quaternion {q.tolist()}")
    if not np.linalg.norm(q) > 1e-12:
        raise ValueError("quaternion (0, 0, 0, 0) is not a rotation")
    t = np.eye(4)
    t[:3, :3] = Rotation.from_quat(q).as_matrix()
    t[:3, 3] = p
    return t


def chain_pose(transforms: Iterable[tuple[str, str, np.ndarray]], base: str,
               frame: str) -> np.ndarray:
    """Pose (4, 4) of ``frame`` in ``base``, composed along a tree of transforms.

    ``transforms`` are (parent, child, T_parent_child) triples, the child's pose in its
    parent (as ``/tf`` carries them and ``RobotModel.fixed_transforms`` lists them); the
    path may go down (parent -> child) or up (child -> parent, inverted) the tree.
    Identity when ``frame`` is ``base``; ValueError when no chain joins them.
    """
    adjacent: dict[str, list[tuple[str, np.ndarray, bool]]] = {}
    for parent, child, t in transforms:
        adjacent.setdefault(parent, []).append((child, t, False))
        adjacent.setdefault(child, []).append((parent, t, True))
    poses = {base: np.eye(4)}
    todo = deque([base])
    while todo and frame not in poses:
        here = todo.popleft()
        for there, t, up in adjacent.get(here, ()):
            if there not in poses:
                step = np.asarray(t, float)
                poses[there] = poses[here] @ (np.linalg.inv(step) if up else step)
                todo.append(there)
    if frame not in poses:
        raise ValueError(f"no chain of transforms joins {base!r} and {frame!r}")
    return poses[frame]
