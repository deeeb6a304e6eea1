"""Parts from meshes (STL, OBJ, PLY): resting on a stable pose, and the outline the pins meet.

A part is read through trimesh (:func:`read_mesh`: metres after ``scale``, e.g. 0.001 for a
millimetre file), checked (watertight, a volume, finite), rested on its most likely stable
pose (trimesh's ``compute_stable_poses``; ``pose`` picks another, in falling probability)
and cut to the outline that the pins meet (:func:`from_mesh`).

Frames. A :class:`Part` is held in the object frame of the simulator
(``fourpin.sim.objects``): origin on the part's top face (its highest point) above the
area centroid of its outline, x-y horizontal, z pointing DOWN into the part, as the
approach axis z_G of the gripper above it does. The mesh spans z in [0, height], z = height
on the table. ``polygon`` is the outline in this frame's x-y plane: what the in-hand camera
(looking along z) and the pins see, the cross-section that the planner takes and that an
extruded object of ``fourpin.mesh`` would have. In the resting frame (z up from the table,
as a CAD file is drawn) the same outline has y mirrored: y_object = -y_rest. The frame is
the rest frame turned by pi about x (a rotation: the part itself is never mirrored).

Contact band. The pins end ``grasp.pin_tip_clearance`` (config/sim.yaml) above the table
and are ``pin_length`` (config/gripper.yaml) long, so they meet the part between
``clearance`` and ``min(height, clearance + pin_length)`` above the table (:func:`band`).
The outline is the union of the part's horizontal cross-sections over that band: the
projection onto the table of the part cut to the band (exact: the union of the projected
faces cut to the band and of the sections at its two ends). Pieces of it that touch or
miss each other by less than ``fourpin.polygon.SLIVER_WIDTH`` are joined, holes in it
are filled (the pins close from outside), zero-width spikes and slits are cut off
(``fourpin.polygon.remove_slivers``), and it is simplified to ``meshes.outline_tolerance``
(config/objects.yaml), coarser while it has more than ``meshes.outline_max_vertices``
vertices; each repair is listed in ``Part.notes``. Then it must pass
``fourpin.polygon.as_polygon``: within the gripper's span, above the camera's and the
pins' size floor.

Refused, with a ValueError naming the value and the limit: an unreadable or empty file, a
mesh that is not watertight, of zero volume or with non-finite vertices, a part lower than
``clearance + meshes.min_contact`` (the pins would miss it) or taller than
``clearance + pin_length`` (the palms would hit its top), an outline in several pieces, and
every refusal of ``as_polygon``. A mesh of several closed bodies (as pybullet_data's
``random_urdfs``, unions of convex pieces) is one part, their union: its volume and centre
of mass are integrated over horizontal sections (overlaps counted once), and bodies that
merely touch keep their own vertices (merged, they would share an edge of four faces).
Files of pybullet_data's reserved ``random_urdfs`` (``meshes.random_urdfs.reserved``,
000-099) are refused by their path, before the file is looked at.

Lengths in metres, volume m^3, mass kg.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import shapely
import trimesh
from trimesh.intersections import mesh_plane, slice_mesh_plane

from fourpin import config
from fourpin import polygon as P
from fourpin.gripper import GripperSpec, default_spec

# Horizontal sections integrated for the volume of a mesh of several bodies.
_VOLUME_SLICES = 64
# The band's end sections are cut this far inside it (m): a face lying in the plane of a
# section (a box's top) makes that section degenerate.
_CAP_INSET = 1e-6
# Projected faces smaller than this (m^2) are dropped: vertical walls project to nothing.
_MIN_FACE_AREA = 1e-14
# A mesh larger than this (m) is most likely in millimetres: the error says so.
_UNITS_HINT = 1.0


@dataclass(frozen=True)
class Part:
    """A part resting on a stable pose, in the object frame (module docstring).

    ``mesh``: the part, z in [0, height] (down from the top face); ``polygon``: (N, 2) CCW
    outline the pins meet, m, area centroid at the origin; ``height``: m; ``band``: (low,
    high) m above the table, the pins' contact band; ``volume``: m^3; ``center_mass``: (3,)
    m; ``pose``: the stable pose's index, ``probability`` its probability, ``poses`` their
    number; ``transform``: (4, 4) the scaled file's coordinates -> the object frame;
    ``source``, ``scale``: where it came from; ``notes``: the repairs made on the way.
    """

    mesh: trimesh.Trimesh
    polygon: np.ndarray
    height: float
    band: tuple[float, float]
    volume: float
    center_mass: np.ndarray
    pose: int
    probability: float
    poses: int
    transform: np.ndarray
    source: str = ""
    scale: tuple[float, float, float] = (1.0, 1.0, 1.0)
    notes: tuple[str, ...] = field(default=())

    def mass(self, density: float | None = None) -> float:
        """Mass (kg): ``density`` (kg/m^3, default ``density`` of config/objects.yaml) x volume."""
        rho = float(config.load("objects")["density"]) if density is None else float(density)
        return rho * self.volume

    def summary(self) -> dict[str, Any]:
        """A JSON-ready description (source, scale, pose, height, band, volume, notes)."""
        return {"source": self.source, "scale": list(self.scale), "pose": self.pose,
                "pose_probability": self.probability, "poses": self.poses,
                "height": self.height, "band": list(self.band), "volume": self.volume,
                "vertices": len(self.polygon), "notes": list(self.notes)}


def mesh_config() -> dict[str, Any]:
    """The ``meshes`` section of config/objects.yaml."""
    return config.load("objects")["meshes"]


def band(height: float, sim_config: dict[str, Any] | None = None,
         spec: GripperSpec | None = None) -> tuple[float, float]:
    """The pins' contact band (low, high) m above the table for a part ``height`` m tall.

    Raises ValueError when the part is lower than ``pin_tip_clearance + min_contact`` or
    taller than ``pin_tip_clearance + pin_length`` (module docstring).
    """
    cfg = sim_config or config.load("sim")
    spec = spec or default_spec()
    lo = float(cfg["grasp"]["pin_tip_clearance"])
    top = lo + spec.pin_length
    need = lo + float(mesh_config()["min_contact"])
    if not height >= need:
        raise ValueError(f"part is too low: its height {height * 1e3:.3g} mm is under "
                         f"{need * 1e3:.3g} mm, the pins' tips (grasp.pin_tip_clearance of "
                         "config/sim.yaml) + meshes.min_contact: the pins would miss it")
    if height > top:
        raise ValueError(f"part is too tall: its height {height * 1e3:.3g} mm exceeds "
                         f"pin_tip_clearance + pin_length = {top * 1e3:.3g} mm: the palms "
                         "would hit its top")
    return lo, min(float(height), top)


def read_mesh(path: str | Path, scale: float | Sequence[float] = 1.0) -> trimesh.Trimesh:
    """Read an STL / OBJ / PLY file as one checked mesh, coordinates x ``scale`` (metres).

    ``scale`` is a factor or one per axis (e.g. 0.001 for a millimetre file). Texture
    seams are merged and the normals made consistent and outward. Raises FileNotFoundError
    for a missing file and ValueError (:func:`check_mesh`) for a bad one.
    """
    path = Path(path)
    _refuse_reserved(path)
    if not path.is_file():
        raise FileNotFoundError(f"mesh file not found: {path}")
    s = _scale(scale)
    try:
        raw = trimesh.load(str(path), force="mesh", process=False)
    except Exception as e:  # trimesh raises many kinds for a file it cannot parse
        raise ValueError(f"mesh file {path.name} could not be read: {e}") from None
    if not isinstance(raw, trimesh.Trimesh) or len(raw.faces) == 0:
        raise ValueError(f"mesh file {path.name} holds no triangles")
    return prepare(np.asarray(raw.vertices) * s, np.asarray(raw.faces))


def prepare(vertices: np.ndarray, faces: np.ndarray) -> trimesh.Trimesh:
    """A checked mesh (:func:`check_mesh`) from (V, 3) vertices (m) and (F, 3) faces.

    Coincident vertices are merged (texture seams), except between closed bodies that
    would then share an edge (touching convex pieces, as in random_urdfs): those stay
    apart, each closed."""
    v = np.asarray(vertices, float)
    if v.ndim != 2 or v.shape[1] != 3 or not len(v):
        raise ValueError(f"mesh vertices must have shape (V, 3), got {v.shape}")
    bad = np.flatnonzero(~np.isfinite(v).all(axis=1))
    if bad.size:
        raise ValueError(f"mesh vertex {bad[0]} is not finite: {v[bad[0]].tolist()}")
    f = np.asarray(faces)
    m = _merged(v, f)                                          # texture seams closed
    if _edge_uses(m)[1] and not _edge_uses(m)[0]:
        # bodies that share an edge once merged (touching convex pieces): keep them apart
        bodies = trimesh.Trimesh(v, f, process=False).split(only_watertight=False)
        closed = [_merged(b.vertices, b.faces) for b in bodies]
        if len(closed) > 1 and all(not any(_edge_uses(b)[:2]) for b in closed):
            m = trimesh.util.concatenate(closed)
    check_mesh(m)
    trimesh.repair.fix_normals(m)
    if m.volume < 0:
        m.invert()
    return m


def check_mesh(m: trimesh.Trimesh) -> None:
    """Raise ValueError when the mesh is no solid: no faces, open, or of zero volume."""
    if len(m.faces) == 0:
        raise ValueError("mesh has no faces")
    open_, over, edges = _edge_uses(m)
    if open_ or over or not m.is_watertight:
        raise ValueError(f"mesh is not watertight: of its {edges} edges {open_} bound "
                         f"one face only and {over} more than two (a hole, an open surface "
                         "or bodies sharing edges): export it as one closed solid")
    ext = float(np.max(m.extents))
    if ext > _UNITS_HINT:
        raise ValueError(f"mesh is {ext:.4g} m across, larger than the gripper can span "
                         "(is the file in millimetres? scale it by 0.001)")
    with np.errstate(invalid="ignore", divide="ignore"):   # trimesh divides by it
        vol = abs(float(m.volume))
    if not vol > 1e-15 or not float(m.area) > 0:
        raise ValueError(f"mesh has zero volume ({vol:.3g} m^3): a flat or degenerate surface")


def _refuse_reserved(path: Path) -> None:
    """ValueError for a file of pybullet_data's reserved random_urdfs (000-099 by default,
    ``meshes.random_urdfs.reserved``): they are kept for an outside check, never loaded."""
    folder = path.parent
    if folder.parent.name != "random_urdfs" or not folder.name.isdigit():
        return
    lo, hi = (int(x) for x in mesh_config()["random_urdfs"]["reserved"])
    if lo <= int(folder.name) <= hi:
        raise ValueError(f"random_urdfs/{folder.name} is reserved for the outside check "
                         f"({lo:03d}-{hi:03d}, meshes.random_urdfs.reserved of "
                         "config/objects.yaml): never loaded")


def _merged(v: np.ndarray, f: np.ndarray) -> trimesh.Trimesh:
    """The mesh with coincident vertices merged (texture and normal seams too)."""
    m = trimesh.Trimesh(np.asarray(v, float), np.asarray(f), process=True)
    m.merge_vertices(merge_tex=True, merge_norm=True)
    return m


def _edge_uses(m: trimesh.Trimesh) -> tuple[int, int, int]:
    """(edges of one face, edges of more than two faces, edges) of a mesh."""
    if not len(m.faces):
        return 0, 0, 0
    _, uses = np.unique(m.edges_sorted, axis=0, return_counts=True)
    return int((uses == 1).sum()), int((uses > 2).sum()), len(uses)


def stable_poses(m: trimesh.Trimesh, center_mass: np.ndarray | None = None
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Stable resting poses of a mesh: ((K, 4, 4) transforms onto z = 0, (K,) probabilities).

    trimesh's quasi-static analysis on the convex hull, most likely first. A transform puts
    the mesh on the plane z = 0 (the table), lying on z >= 0.
    """
    com = _mass_properties(m)[1] if center_mass is None else center_mass
    t, p = trimesh.poses.compute_stable_poses(m, center_mass=com, n_samples=1)
    order = np.argsort(-np.asarray(p), kind="stable")
    return np.asarray(t)[order], np.asarray(p)[order]


def load(path: str | Path, scale: float | Sequence[float] = 1.0, pose: int = 0,
         spec: GripperSpec | None = None) -> Part:
    """Read the mesh file (:func:`read_mesh`) and make it a :class:`Part` (:func:`from_mesh`)."""
    m = read_mesh(path, scale)
    return from_mesh(m, pose, source=str(path), scale=_scale(scale), spec=spec)


def from_mesh(m: trimesh.Trimesh, pose: int = 0, source: str = "",
              scale: Sequence[float] = (1.0, 1.0, 1.0), spec: GripperSpec | None = None,
              sim_config: dict[str, Any] | None = None) -> Part:
    """Rest a checked mesh (m) on stable pose ``pose`` and cut its outline (module docstring).

    ``pose`` 0 is the most likely. Raises ValueError for a pose out of range, a part too
    low or too tall, or an outline that ``fourpin.polygon.as_polygon`` refuses.
    """
    notes: list[str] = []
    volume, com, bodies = _mass_properties(m)
    if bodies > 1:
        notes.append(f"{bodies} closed bodies: their union (volume by sections)")
    transforms, probs = stable_poses(m, com)
    if isinstance(pose, bool) or int(pose) != pose or not 0 <= pose < len(transforms):
        raise ValueError(f"pose {pose!r} is out of range: the part has {len(transforms)} "
                         f"stable poses (0..{len(transforms) - 1}, most likely first)")
    pose = int(pose)
    rest = m.copy()
    rest.apply_transform(transforms[pose])
    lift = -float(rest.bounds[0, 2])
    rest.apply_translation([0.0, 0.0, lift])
    height = float(rest.bounds[1, 2])
    lo, hi = band(height, sim_config, spec)
    outline = _band_outline(rest, lo, hi)
    ring = _clean(outline, notes)
    c = shapely.Polygon(ring).centroid
    cx, cy = c.x, c.y
    t_or = np.array([[1.0, 0, 0, -cx], [0, -1.0, 0, cy], [0, 0, -1.0, height], [0, 0, 0, 1]])
    poly = np.column_stack([ring[:, 0] - cx, cy - ring[:, 1]])
    try:
        poly = P.as_polygon(poly, spec=spec)
    except ValueError as e:
        raise ValueError(f"mesh outline (contact band {lo * 1e3:.3g}-{hi * 1e3:.3g} mm above "
                         f"the table): {e}") from None
    poly = poly - P.centroid(poly)
    obj = rest.copy()
    obj.apply_transform(t_or)
    transform = t_or @ _translation(0.0, 0.0, lift) @ transforms[pose]
    com_obj = (transform @ np.r_[com, 1.0])[:3]
    return Part(obj, poly, height, (lo, hi), volume, com_obj, pose, float(probs[pose]),
                len(transforms), transform, source, tuple(float(x) for x in scale),
                tuple(notes))


# ------------------------------------------------------------------ internals
def _scale(scale: float | Sequence[float]) -> np.ndarray:
    """(3,) per-axis scale from a factor or three; ValueError unless finite and positive."""
    s = np.broadcast_to(np.asarray(scale, float), (3,)) if np.ndim(scale) == 0 else \
        np.asarray(scale, float)
    if s.shape != (3,) or not np.all(np.isfinite(s)) or not np.all(s > 0):
        raise ValueError(f"scale must be a positive number or three, got {scale!r}")
    return np.array(s, float)


def _translation(x: float, y: float, z: float) -> np.ndarray:
    t = np.eye(4)
    t[:3, 3] = (x, y, z)
    return t


def _mass_properties(m: trimesh.Trimesh) -> tuple[float, np.ndarray, int]:
    """(volume m^3, centre of mass (3,) m, number of bodies) of a checked mesh.

    One body: trimesh's exact integrals. Several: over ``_VOLUME_SLICES`` horizontal
    sections of their union (midpoint rule), so that overlapping bodies count once.
    """
    bodies = m.split(only_watertight=False)
    if len(bodies) <= 1:
        return float(m.volume), np.asarray(m.center_mass, float), 1
    z0, z1 = m.bounds[:, 2]
    dz = (z1 - z0) / _VOLUME_SLICES
    zs = z0 + dz * (np.arange(_VOLUME_SLICES) + 0.5)
    secs = _sections(m, zs)
    a = np.array([s.area for s in secs])
    if not a.sum() > 0:
        return float(m.volume), np.asarray(m.center_mass, float), len(bodies)
    cxy = np.array([[s.centroid.x, s.centroid.y] if s.area > 0 else [0.0, 0.0]
                    for s in secs])
    vol = float(a.sum() * dz)
    com = np.r_[(a[:, None] * cxy).sum(axis=0) / a.sum(), (a * zs).sum() / a.sum()]
    return vol, com, len(bodies)


def _sections(m: trimesh.Trimesh, heights: np.ndarray) -> list[Any]:
    """The union of the mesh's bodies' sections (shapely, x-y) at each height z (m)."""
    labels = trimesh.graph.connected_component_labels(m.face_adjacency,
                                                      node_count=len(m.faces))
    n = int(labels.max()) + 1
    convex = []
    subs = []
    for k in range(n):
        sub = m.submesh([np.flatnonzero(labels == k)], append=True)
        subs.append(sub)
        convex.append(bool(sub.is_convex))
    out = []
    for z in heights:
        lines, faces = mesh_plane(m, [0.0, 0.0, 1.0], [0.0, 0.0, float(z)], return_faces=True)
        parts = []
        for k in np.unique(labels[faces]) if len(faces) else []:
            if convex[k]:
                pts = lines[labels[faces] == k].reshape(-1, 3)[:, :2]
                parts.append(shapely.MultiPoint(pts).convex_hull)
            else:
                parts.append(_section_of(subs[k], float(z)))
        out.append(shapely.union_all(parts) if parts else shapely.Polygon())
    return out


def _section_of(m: trimesh.Trimesh, z: float) -> Any:
    """One body's section at height z as a shapely region (holes kept), x-y in metres."""
    sec = m.section(plane_normal=[0.0, 0.0, 1.0], plane_origin=[0.0, 0.0, z])
    if sec is None:
        return shapely.Polygon()
    flat, _ = sec.to_2D(to_2D=_translation(0.0, 0.0, -z))
    region = shapely.Polygon()
    for ring in flat.polygons_closed:       # nested rings: even-odd (a hole in a ring)
        if ring is not None and ring.is_valid and ring.area > 0:
            region = region.symmetric_difference(ring)
    return region


def _band_outline(rest: trimesh.Trimesh, lo: float, hi: float) -> Any:
    """The union of the resting part's sections over heights [lo, hi] (module docstring)."""
    cut = slice_mesh_plane(rest, [0.0, 0.0, 1.0], [0.0, 0.0, lo])
    if len(cut.faces):
        cut = slice_mesh_plane(cut, [0.0, 0.0, -1.0], [0.0, 0.0, hi])
    tri = cut.triangles[:, :, :2] if len(cut.faces) else np.zeros((0, 3, 2))
    e1, e2 = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    keep = np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]) / 2 > _MIN_FACE_AREA
    faces = list(shapely.polygons(tri[keep])) if keep.any() else []
    caps = _sections(rest, np.array([lo + _CAP_INSET, max(lo + _CAP_INSET, hi - _CAP_INSET)]))
    return shapely.union_all(faces + caps)


def _clean(region: Any, notes: list[str]) -> np.ndarray:
    """The outline's ring (M, 2) m: one piece, holes filled, simplified, slivers cut."""
    pieces = [g for g in getattr(region, "geoms", [region])
              if isinstance(g, shapely.Polygon) and not g.is_empty]
    if not pieces:
        raise ValueError("mesh outline is empty: nothing of the part lies in the pins' "
                         "contact band")
    if len(pieces) > 1:        # bodies that touch, or miss by a zero-width gap: one piece
        e = P.SLIVER_WIDTH / 2
        joined = shapely.union_all(pieces).buffer(e, join_style="mitre", mitre_limit=1e3) \
            .buffer(-e, join_style="mitre", mitre_limit=1e3)
        fewer = [g for g in getattr(joined, "geoms", [joined])
                 if isinstance(g, shapely.Polygon) and not g.is_empty]
        if len(fewer) < len(pieces):
            notes.append(f"joined {len(pieces) - len(fewer) + 1} pieces of the outline "
                         f"across gaps under {P.SLIVER_WIDTH * 1e3:.2g} mm")
            pieces = fewer
    pieces.sort(key=lambda g: -g.area)
    tiny = [g for g in pieces[1:] if g.area < P.MIN_AREA]
    if len(pieces) - len(tiny) > 1:
        areas = ", ".join(f"{g.area * 1e6:.3g}" for g in pieces[:4])
        raise ValueError(f"mesh outline is {len(pieces) - len(tiny)} separate pieces in the "
                         f"pins' contact band (areas {areas} mm^2): the planner needs one")
    g = pieces[0]
    if g.interiors:
        notes.append(f"filled {len(g.interiors)} hole(s) of the outline: the pins close "
                     "from outside")
        g = shapely.Polygon(g.exterior)
    cfg = mesh_config()
    tol, most = float(cfg["outline_tolerance"]), int(cfg["outline_max_vertices"])
    simple = g.simplify(tol, preserve_topology=True)
    while len(simple.exterior.coords) - 1 > most:
        tol *= 2.0
        simple = g.simplify(tol, preserve_topology=True)
    if tol > float(cfg["outline_tolerance"]):
        notes.append(f"outline simplified to {tol * 1e3:.3g} mm for at most {most} vertices")
    if not isinstance(simple, shapely.Polygon) or simple.is_empty:
        raise ValueError("mesh outline vanished when simplified: the part is too small")
    ring, cut = P.remove_slivers(np.asarray(simple.exterior.coords)[:-1])
    notes.extend(cut)
    return ring
