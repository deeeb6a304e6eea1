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

A part from a mesh (``fourpin.parts.Part``, :meth:`ObjectFactory.spawn_part`) is its own
3D mesh in the same object frame (origin on its top face, z down; the part rests on the
table at z = height): the visual is the mesh itself, the collision geometry a convex
decomposition of it, one ``o`` group per convex piece: the mesh's own bodies where each is
convex (a box, pybullet_data's random_urdfs), else coacd where it is installed, else
PyBullet's VHACD (``pybullet.vhacd``). Both OBJ files are cached on disk
(:func:`part_files`, under ``$FOURPIN_CACHE_DIR`` or ``~/.cache/fourpin``, keyed by the
mesh's SHA-256). Mass = density (config/objects.yaml, as for extrusions) x the mesh's
volume; the inertia is the mesh's (its convex hull's for a union of several bodies).
"""

from __future__ import annotations

import hashlib
import os
import tempfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pybullet as pb

from fourpin import mesh
from fourpin import polygon as P
from fourpin.frames import FLIP_X, rot_z, translation
from fourpin.planar import uniform_pose
from fourpin.sim.pybullet_world import World, pose_to_pb

VISUAL_SLAB = 0.001  # m, thickness of the drawn top face
# VHACD's settings for a part's collision pieces (pybullet.vhacd's defaults, named as part
# of the cache key; the duck and bunny decompose in ~0.3-0.6 s on this CPU).
VHACD = {"resolution": 100000, "concavity": 0.0025, "maxNumVerticesPerCH": 64}


@dataclass(frozen=True)
class SimObject:
    """A spawned object: body id, cross-section (object frame), height m, mass kg."""

    body: int
    polygon: np.ndarray
    height: float
    mass: float
    com: np.ndarray  # centre of mass in the object frame (3,), m
    part: Any = None  # the fourpin.parts.Part of a mesh part, None for an extrusion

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
        obj = self._create(path, top, com, mass, _prism_inertia(poly, h, mass), friction,
                           lambda body: SimObject(body, poly, h, mass, com))
        self.place(obj, pose_world)
        return obj

    def spawn_part(self, part: Any, pose_world: tuple[float, float, float],
                   friction: float | None = None) -> SimObject:
        """Create a mesh part (``fourpin.parts.Part``) resting on the table at planar world
        pose (x, y, theta), as :meth:`spawn` places a prism (module docstring)."""
        visual, collision = part_files(part)
        com = np.asarray(part.center_mass, float)
        mass = self.density * float(part.volume)
        obj = self._create(collision, visual, com, mass, _mesh_inertia(part.mesh, mass),
                           friction, lambda body: SimObject(
                               body, np.asarray(part.polygon, float), float(part.height),
                               mass, com, part))
        self.place(obj, pose_world)
        return obj

    def _create(self, collision: Path, visual: Path, com: np.ndarray, mass: float,
                inertia: np.ndarray, friction: float | None,
                make: Callable[[int], SimObject]) -> SimObject:
        """The body of meshes ``collision`` and ``visual`` (frame at the top face, ``com``
        in it), its mass, inertia and friction (default ``friction.object``), as
        ``make(body)``; not yet placed."""
        c = self.world.client
        col = pb.createCollisionShape(pb.GEOM_MESH, fileName=str(collision),
                                      collisionFramePosition=(-com).tolist(),
                                      physicsClientId=c)
        vis = pb.createVisualShape(pb.GEOM_MESH, fileName=str(visual), rgbaColor=self.color,
                                   visualFramePosition=(-com).tolist(), physicsClientId=c)
        body = pb.createMultiBody(mass, col, vis, [0, 0, 1], physicsClientId=c)
        pb.changeDynamics(body, -1, localInertiaDiagonal=np.asarray(inertia).tolist(),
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
        return make(body)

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


def cache_dir() -> Path:
    """Where parts' OBJ files are cached: ``$FOURPIN_CACHE_DIR/parts`` or
    ``~/.cache/fourpin/parts``."""
    root = os.environ.get("FOURPIN_CACHE_DIR") or Path.home() / ".cache" / "fourpin"
    return Path(root) / "parts"


def part_files(part: Any, root: Path | None = None) -> tuple[Path, Path]:
    """(visual OBJ, collision OBJ) of a mesh part in its object frame, written once.

    Keyed by the SHA-256 of the mesh's vertices and faces and of the decomposition's
    settings; written to a temporary name and renamed, so a cache read is whole.
    """
    m = part.mesh
    h = hashlib.sha256(np.ascontiguousarray(m.vertices, np.float64).tobytes())
    h.update(np.ascontiguousarray(m.faces, np.int64).tobytes())
    h.update(repr(sorted(VHACD.items())).encode())
    folder = (root or cache_dir()) / h.hexdigest()[:24]
    visual, collision = folder / "visual.obj", folder / "collision.obj"
    if visual.is_file() and collision.is_file():
        return visual, collision
    folder.mkdir(parents=True, exist_ok=True)
    tag = f".{os.getpid()}.tmp"
    _write_obj([m], visual.with_suffix(tag))
    os.replace(visual.with_suffix(tag), visual)
    bodies = m.split(only_watertight=False)
    tmp = collision.with_suffix(tag)
    if all(b.is_convex for b in bodies):
        _write_obj(bodies, tmp)
    else:
        _decompose(visual, tmp)
    os.replace(tmp, collision)
    return visual, collision


def _write_obj(meshes: list[Any], path: Path) -> None:
    """Wavefront OBJ with one ``o`` group per mesh (vertices in metres)."""
    lines, base = ["# fourpin part: one object group per convex piece"], 1
    for k, m in enumerate(meshes):
        lines.append(f"o piece_{k}")
        lines += [f"v {x:.9f} {y:.9f} {z:.9f}" for x, y, z in np.asarray(m.vertices)]
        lines += [f"f {a} {b} {c}" for a, b, c in np.asarray(m.faces) + base]
        base += len(m.vertices)
    path.write_text("\n".join(lines) + "\n")


def _decompose(visual: Path, out: Path) -> None:
    """Convex pieces of the mesh in ``visual`` to ``out`` (OBJ): coacd, else VHACD."""
    try:
        import coacd
    except ImportError:
        coacd = None
    if coacd is not None:
        import trimesh
        m = trimesh.load(str(visual), force="mesh", process=False)
        pieces = coacd.run_coacd(coacd.Mesh(m.vertices, m.faces))
        _write_obj([trimesh.Trimesh(v, f) for v, f in pieces], out)
        return
    log = out.with_suffix(".log")
    saved = os.dup(1)                       # VHACD prints its progress on the C stdout
    try:
        with open(os.devnull, "wb") as null:
            os.dup2(null.fileno(), 1)
            pb.vhacd(str(visual), str(out), str(log), **VHACD)
    finally:
        os.dup2(saved, 1)
        os.close(saved)
    log.unlink(missing_ok=True)
    if not out.is_file() or out.stat().st_size == 0:
        raise ValueError(f"VHACD made no convex pieces of {visual}")


def _mesh_inertia(m: Any, mass: float) -> np.ndarray:
    """Diagonal inertia (3,) kg m^2 about the CoM, object-frame axes, of a uniform solid.

    The mesh's own for one body, its convex hull's for a union of several (overlaps make
    the sum wrong); the products of inertia are dropped, as for prisms.
    """
    solid = m if len(m.split(only_watertight=False)) <= 1 else m.convex_hull
    return np.diag(solid.moment_inertia) * (mass / float(solid.volume))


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
