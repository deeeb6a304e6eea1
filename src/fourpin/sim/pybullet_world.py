"""A thin wrapper over one DIRECT (headless, CPU) PyBullet client, as panda-gym's ``PyBullet``.

Owns the client id, the physics settings of ``config/sim.yaml`` and simulated time; every
other sim module receives a ``World`` and passes ``world.client`` to pybullet calls.
SI units throughout (m, s, kg, N).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pybullet as pb

from fourpin import config
from fourpin.frames import quat_from_matrix
from fourpin.robot_model import URDF_DIR


class World:
    """One headless physics world with the project's time step, solver and gravity."""

    def __init__(self, gravity: bool = True, sim_config: dict[str, Any] | None = None) -> None:
        """Connect a DIRECT client and apply ``config/sim.yaml``'s physics section.

        ``gravity=False`` switches gravity off (used for frictionless checks where no
        support may carry the object's weight).
        """
        self.cfg = sim_config or config.load("sim")
        self.objects_cfg = config.load("objects")
        phys = self.cfg["physics"]
        self.client = pb.connect(pb.DIRECT)
        self.time_step = float(phys["time_step"])
        pb.setPhysicsEngineParameter(
            fixedTimeStep=self.time_step, numSolverIterations=int(phys["solver_iterations"]),
            erp=float(phys["contact_erp"]), contactERP=float(phys["contact_erp"]),
            frictionERP=float(phys["contact_erp"]),
            enableConeFriction=int(bool(phys["cone_friction"])),
            deterministicOverlappingPairs=1, physicsClientId=self.client)
        self.set_gravity(float(phys["gravity"]) if gravity else 0.0)
        self.time = 0.0
        # called after every physics step (simulated time already advanced), e.g. to film
        # the world; it must not change the physics
        self.on_step: Callable[[World], None] | None = None

    def set_gravity(self, gz: float) -> None:
        """Set gravity to (0, 0, ``gz``) m/s^2."""
        pb.setGravity(0.0, 0.0, gz, physicsClientId=self.client)

    def step(self, n: int = 1) -> None:
        """Advance the physics by ``n`` fixed time steps, calling :attr:`on_step` after each."""
        t0 = self.time
        for i in range(1, int(n) + 1):
            pb.stepSimulation(physicsClientId=self.client)
            if self.on_step is not None:
                self.time = t0 + i * self.time_step
                self.on_step(self)
        # the same float as without an observer: a filmed trial runs as an unfilmed one
        self.time = t0 + n * self.time_step

    def steps_for(self, seconds: float) -> int:
        """Number of time steps covering ``seconds`` s of simulated time (at least 1)."""
        return max(1, int(round(seconds / self.time_step)))

    def load_urdf(self, name: str, pose: np.ndarray | None = None, fixed: bool = True) -> int:
        """Load ``urdf/<name>.urdf`` at world pose ``pose`` (4, 4); return the body id."""
        path = Path(URDF_DIR) / f"{name}.urdf"
        if not path.is_file():
            raise FileNotFoundError(f"URDF {path} missing: run python urdf/generate.py")
        pos, quat = pose_to_pb(np.eye(4) if pose is None else pose)
        # implicit cylinders: exact 3 mm pins, not margin-inflated convex hulls of cylinders
        flags = pb.URDF_USE_INERTIA_FROM_FILE | pb.URDF_USE_IMPLICIT_CYLINDER
        return pb.loadURDF(str(path), pos, quat, useFixedBase=fixed, flags=flags,
                           physicsClientId=self.client)

    def add_table(self) -> int:
        """A static box table whose top face is the plane z_W = 0; returns its body id."""
        t = self.cfg["table"]
        half = np.asarray(t["size"], float) / 2
        col = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=half.tolist(),
                                      physicsClientId=self.client)
        vis = pb.createVisualShape(pb.GEOM_BOX, halfExtents=half.tolist(),
                                   rgbaColor=self.objects_cfg["colours"]["table_rgba"],
                                   physicsClientId=self.client)
        cx, cy = t["centre_xy"]
        body = pb.createMultiBody(0.0, col, vis, [cx, cy, -half[2]], physicsClientId=self.client)
        self.set_friction(body, -1, float(self.cfg["friction"]["table"]))
        return body

    def set_friction(self, body: int, link: int, lateral: float) -> None:
        """Set Coulomb friction of one link (``-1`` = base); no spinning/rolling friction."""
        f = self.cfg["friction"]
        pb.changeDynamics(body, link, lateralFriction=lateral,
                          spinningFriction=float(f["spinning"]),
                          rollingFriction=float(f["rolling"]), physicsClientId=self.client)

    def body_pose(self, body: int) -> np.ndarray:
        """World pose (4, 4) of a body's base frame (its centre of mass frame)."""
        pos, quat = pb.getBasePositionAndOrientation(body, physicsClientId=self.client)
        return pose_from_pb(pos, quat)

    def link_pose(self, body: int, link: int) -> np.ndarray:
        """World pose (4, 4) of a link's URDF frame."""
        st = pb.getLinkState(body, link, computeForwardKinematics=True,
                             physicsClientId=self.client)
        return pose_from_pb(st[4], st[5])

    def close(self) -> None:
        """Disconnect the client (safe to call twice)."""
        if pb.isConnected(self.client):
            pb.disconnect(self.client)

    def __enter__(self) -> World:
        """Use as a context manager that closes the client."""
        return self

    def __exit__(self, *exc: object) -> None:
        """Close the client."""
        self.close()


def pose_to_pb(t: np.ndarray) -> tuple[list[float], list[float]]:
    """4x4 pose -> (position, quaternion xyzw) for pybullet."""
    t = np.asarray(t, float)
    return t[:3, 3].tolist(), list(quat_from_matrix(t[:3, :3]))


def pose_from_pb(pos: Any, quat: Any) -> np.ndarray:
    """(position, quaternion xyzw) -> 4x4 pose."""
    t = np.eye(4)
    t[:3, :3] = np.array(pb.getMatrixFromQuaternion(quat)).reshape(3, 3)
    t[:3, 3] = pos
    return t
