"""Column-like objects in physics: extruded cross-sections standing in their stable state.

Object frame in the simulator: origin on the TOP face at the cross-section's origin, x-y
the cross-section's plane, z pointing DOWN into the object (along the column axis, the way
the approach axis z_G of a gripper above it points). So the cross-section that the in-hand
camera and the pins meet is the polygon itself, never its mirror image, and an object pose
in {G} is the planar transform of ``fourpin.polygon.transform``. The prism spans
z in [0, height] of this frame (``fourpin.mesh.write_obj``'s extrusion), its base on the
table: the stable state S of Eq. 2 (column upright; only x, y, gamma vary).

Collision geometry is the union of the convex prisms of ``fourpin.mesh.convex_pieces``
(one ``o`` group each in the OBJ, which PyBullet turns into a compound of convex hulls),
so notches stay open. The visual is the top face only (a 1 mm slab): the in-hand camera
then sees the cross-section itself, as the paper's top-view images and
``fourpin.vision.contour`` assume, instead of a silhouette widened by the perspective view
of the side walls inside notches. Mass = density * area * height
(``config/objects.yaml``). SI units.
"""

from __future__ import annotations

import hashlib
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pybullet as pb

from fourpin import mesh
from fourpin import polygon as P
from fourpin.frames import FLIP_X, rot_z, translation
from fourpin.planar import uniform_pose
from fourpin.sim.pybullet_world import World, pose_to_pb

VISUAL_SLAB = 0.001  # m, thickness of the drawn top face


@dataclass(frozen=True)
class SimObject:
    """A spawned object: body id, cross-section (object frame), height m, mass kg."""

    body: int
    polygon: np.ndarray
    height: float
    mass: float
    com: np.ndarray  # centre of mass in the object frame (3,), m

    def com_offset(self) -> np.ndarray:
        """T_{object frame, CoM frame} (4, 4): the CoM frame has the object frame's axes."""
        return translation(*self.com)


class ObjectFactory:
    """Builds object bodies in one world, caching the OBJ files per cross-section."""

    def __init__(self, world: World) -> None:
        """Bind to ``world``; OBJ files go to a private temporary folder."""
        self.world = world
        self._tmp = tempfile.TemporaryDirectory(prefix="fourpin_obj_")
        cfg = world.objects_cfg
        self.height, self.density = float(cfg["height"]), float(cfg["density"])
        self.color = list(cfg["colours"]["object_rgba"])

    def obj_file(self, poly: np.ndarray, height: float) -> Path:
        """The OBJ file of the prism of ``poly`` (m) ``height`` m tall (written once)."""
        key = hashlib.sha1(np.ascontiguousarray(poly).tobytes()).hexdigest()[:16]
        path = Path(self._tmp.name) / f"{key}_{height * 1e6:.0f}um.obj"
        if not path.exists():
            mesh.write_obj(poly, height, path)
        return path

    def spawn(self, poly: np.ndarray, pose_world: tuple[float, float, float],
              friction: float | None = None) -> SimObject:
        """Create the object standing on the table at planar world pose (x, y, theta).

        (x, y) m is the object frame's origin in {W}, theta rad the angle of its x axis
        about z_W. ``friction`` (default ``friction.object``) is its Coulomb coefficient.
        """
        poly = P.as_polygon(poly)
        h = self.height
        path = self.obj_file(poly, h)
        top = self.obj_file(poly, VISUAL_SLAB)
        c2 = P.centroid(poly)
        com = np.array([c2[0], c2[1], h / 2])
        mass = self.density * P.area(poly) * h
        c = self.world.client
        col = pb.createCollisionShape(pb.GEOM_MESH, fileName=str(path),
                                      collisionFramePosition=(-com).tolist(),
                                      physicsClientId=c)
        vis = pb.createVisualShape(pb.GEOM_MESH, fileName=str(top), rgbaColor=self.color,
                                   visualFramePosition=(-com).tolist(), physicsClientId=c)
        body = pb.createMultiBody(mass, col, vis, [0, 0, 1], physicsClientId=c)
        obj = SimObject(body, poly, h, mass, com)
        pb.changeDynamics(body, -1, localInertiaDiagonal=_prism_inertia(poly, h, mass).tolist(),
                          collisionMargin=float(self.world.cfg["physics"]["collision_margin"]),
                          physicsClientId=c)
        mu = float(self.world.cfg["friction"]["object"]) if friction is None else friction
        self.world.set_friction(body, -1, mu)
        # friction anchors: static friction holds position instead of letting the solver's
        # velocity-level friction creep (measured: Z and star columns squeezed at 2 x 20 N
        # otherwise ratchet into tilting out of the pins within seconds); a frictionless
        # object has no static friction to anchor
        if mu > 10 * float(self.world.cfg["friction"]["near_zero"]):
            pb.changeDynamics(body, -1, frictionAnchor=1, physicsClientId=c)
        self.place(obj, pose_world)
        return obj

    def place(self, obj: SimObject, pose_world: tuple[float, float, float]) -> None:
        """Set the object standing on the table at planar pose (x, y, theta), at rest."""
        set_frame_pose(self.world, obj, standing_pose(obj, pose_world))

    def random_pose(self, rng: np.random.Generator) -> tuple[float, float, float]:
        """A planar world pose uniform in ``objects.spawn_area`` (m, m, rad)."""
        return uniform_pose(rng, self.world.cfg["objects"]["spawn_area"])

    def remove(self, obj: SimObject) -> None:
        """Delete the object's body from the world."""
        pb.removeBody(obj.body, physicsClientId=self.world.client)

    def close(self) -> None:
        """Delete the cached OBJ files."""
        self._tmp.cleanup()


def standing_pose(obj: SimObject, pose_world: tuple[float, float, float]) -> np.ndarray:
    """World pose T_WO (4, 4) of the object frame for the upright object at (x, y, theta).

    The frame sits on the top face (z_W = height) with z pointing down (FLIP_X), rotated so
    that its x axis makes angle theta with x_W (a rotation by -theta about z_O).
    """
    x, y, theta = pose_world
    return translation(x, y, obj.height) @ rot_z(theta) @ FLIP_X


def frame_pose(world: World, obj: SimObject) -> np.ndarray:
    """Current world pose T_WO (4, 4) of the object frame."""
    return world.body_pose(obj.body) @ np.linalg.inv(obj.com_offset())


def set_frame_pose(world: World, obj: SimObject, t_wo: np.ndarray) -> None:
    """Put the object frame at world pose ``t_wo`` (4, 4), at rest."""
    pos, quat = pose_to_pb(t_wo @ obj.com_offset())
    pb.resetBasePositionAndOrientation(obj.body, pos, quat, physicsClientId=world.client)
    pb.resetBaseVelocity(obj.body, [0, 0, 0], [0, 0, 0], physicsClientId=world.client)


def planar_pose(t: np.ndarray) -> np.ndarray:
    """(x, y, gamma) of a relative pose T (4, 4): translation x, y and the angle about z."""
    return np.array([t[0, 3], t[1, 3], np.arctan2(t[1, 0], t[0, 0])])


def pose_in_frame(frame: np.ndarray, t: np.ndarray) -> np.ndarray:
    """``t`` (4, 4, world) expressed in ``frame`` (4, 4, world): inv(frame) @ t."""
    return np.linalg.inv(frame) @ t


def _prism_inertia(poly: np.ndarray, h: float, mass: float) -> np.ndarray:
    """Diagonal inertia (3,) kg m^2 of the uniform prism about its CoM, object-frame axes.

    The cross term Ixy of asymmetric sections is dropped (it only couples tilting, which
    the table and pins suppress); z is always a principal axis of a prism.
    """
    p = np.asarray(poly, float) - P.centroid(poly)
    x0, y0 = p[:, 0], p[:, 1]
    x1, y1 = np.roll(x0, -1), np.roll(y0, -1)
    cr = x0 * y1 - x1 * y0
    a = cr.sum() / 2
    ixx_a = (cr * (y0**2 + y0 * y1 + y1**2)).sum() / 12  # integral of y^2 dA
    iyy_a = (cr * (x0**2 + x0 * x1 + x1**2)).sum() / 12  # integral of x^2 dA
    rho = mass / (a * h)
    ix = rho * h * ixx_a + mass * h * h / 12
    iy = rho * h * iyy_a + mass * h * h / 12
    return np.array([ix, iy, rho * h * (ixx_a + iyy_a)])
