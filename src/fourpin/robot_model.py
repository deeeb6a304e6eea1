"""The cell's robot model: the URDF the simulation loads, as a tree of joint transforms.

What ROS's robot_state_publisher computes from ``robot_description`` and ``joint_states``,
in numpy and without ROS: each joint's parent -> child transform (4x4, m) for given joint
positions (rad for revolute joints, m for prismatic ones), the fixed joints apart (they
go to ``/tf_static`` once). ``urdf/`` holds the files (``urdf/generate.py`` writes them).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from fourpin import config

URDF_DIR = config.repo_root() / "urdf"
CELL_URDF = "ur5e_fourpin"   # the arm with the gripper, as the simulation loads it


def urdf_path(name: str = CELL_URDF) -> Path:
    """Path of ``urdf/<name>.urdf``."""
    return Path(URDF_DIR) / f"{name}.urdf"


@dataclass(frozen=True)
class Joint:
    """One URDF joint: ``origin`` (4, 4) is the child's frame in the parent's at zero."""

    name: str
    kind: str          # revolute, continuous, prismatic or fixed
    parent: str
    child: str
    origin: np.ndarray
    axis: np.ndarray   # unit vector (3,) in the child frame

    def transform(self, position: float = 0.0) -> np.ndarray:
        """Parent -> child (4, 4) at ``position`` (rad or m; ignored for fixed joints)."""
        motion = np.eye(4)
        if self.kind in ("revolute", "continuous"):
            motion[:3, :3] = Rotation.from_rotvec(self.axis * position).as_matrix()
        elif self.kind == "prismatic":
            motion[:3, 3] = self.axis * position
        return self.origin @ motion


def _origin(element: ET.Element | None) -> np.ndarray:
    """The 4x4 of a URDF ``<origin xyz rpy>`` (fixed-axis roll, pitch, yaw)."""
    t = np.eye(4)
    if element is not None:
        t[:3, 3] = [float(v) for v in element.get("xyz", "0 0 0").split()]
        rpy = [float(v) for v in element.get("rpy", "0 0 0").split()]
        t[:3, :3] = Rotation.from_euler("xyz", rpy).as_matrix()
    return t


@dataclass(frozen=True)
class RobotModel:
    """The joints of a URDF (file order) and its text, as ``robot_description`` carries it."""

    name: str
    joints: tuple[Joint, ...]
    text: str

    @classmethod
    def from_urdf(cls, text: str) -> RobotModel:
        """Parse URDF text; ValueError for a joint type this model cannot move, a joint
        without parent or child link, or a robot without joints."""
        root = ET.fromstring(text)
        joints = []
        for j in root.iter("joint"):
            name, kind = j.get("name", ""), j.get("type", "")
            if kind not in ("revolute", "continuous", "prismatic", "fixed"):
                raise ValueError(f"joint {name!r}: unsupported type {kind!r}")
            links = [j.find(tag) for tag in ("parent", "child")]
            if any(e is None or not e.get("link") for e in links):
                raise ValueError(f"joint {name!r}: needs a parent and a child link")
            axis = j.find("axis")
            a = np.array([float(v) for v in (axis.get("xyz") if axis is not None
                                             else "1 0 0").split()])
            joints.append(Joint(name, kind, links[0].get("link"), links[1].get("link"),
                                _origin(j.find("origin")), a / np.linalg.norm(a)))
        if not joints:
            raise ValueError(f"robot {root.get('name')!r} has no joints")
        return cls(root.get("name", ""), tuple(joints), text)

    @classmethod
    def load(cls, name: str = CELL_URDF) -> RobotModel:
        """The model of ``urdf/<name>.urdf`` (default: the cell's arm and gripper)."""
        return cls.from_urdf(urdf_path(name).read_text())

    @property
    def root(self) -> str:
        """The link that is no joint's child (``base_link`` for the cell)."""
        children = {j.child for j in self.joints}
        return next(j.parent for j in self.joints if j.parent not in children)

    def fixed_transforms(self) -> list[tuple[str, str, np.ndarray]]:
        """(parent, child, 4x4) of every fixed joint."""
        return [(j.parent, j.child, j.origin) for j in self.joints if j.kind == "fixed"]

    def joint_transforms(self, positions: Mapping[str, float]
                         ) -> list[tuple[str, str, np.ndarray]]:
        """(parent, child, 4x4) of every moving joint at ``positions`` (name -> value);
        KeyError naming a moving joint that ``positions`` lacks."""
        return [(j.parent, j.child, j.transform(float(positions[j.name])))
                for j in self.joints if j.kind != "fixed"]

    def link_pose(self, link: str, positions: Mapping[str, float]) -> np.ndarray:
        """Pose (4, 4) of ``link`` in the root link's frame at ``positions`` (the moving
        joints on its chain; KeyError naming one that ``positions`` lacks)."""
        parent_of = {j.child: j for j in self.joints}
        t = np.eye(4)
        while link in parent_of:
            j = parent_of[link]
            t = j.transform(0.0 if j.kind == "fixed" else float(positions[j.name])) @ t
            link = j.parent
        return t
