"""Homogeneous frames (4x4, metres, radians) shared by the simulation and the controller.

Engine-free: the ROS controller and the simulated cell build the same poses from here.
"""

from __future__ import annotations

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
