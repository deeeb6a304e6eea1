"""Prisms from cross-sections: watertight extrusion, convex decomposition, OBJ for PyBullet.

The object frame's cross-section lies in the x-y plane; the prism runs from its base at
z = 0 up to z = height (``config/objects.yaml``). Lengths in metres, mass in kilograms.

The convex decomposition triangulates the polygon (shapely's constrained Delaunay
triangulation, no Steiner points) and then merges triangles across shared diagonals while
the union stays convex (Hertel-Mehlhorn: at most 4x the optimal piece count; longest
diagonals are tried first, which in practice keeps rectilinear shapes near optimal).
PyBullet builds one convex hull per ``o`` group of an OBJ collision mesh, so
:func:`write_obj` writes one group per convex prism and the concave object keeps its
notches in simulation.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import shapely
import trimesh

from fourpin import config
from fourpin.polygon import area, as_polygon

# Turns tolerated as "straight" when testing a merged piece for convexity (m^2 cross).
_CONVEX_TOL = 1e-14


def default_height() -> float:
    """Extrusion height (m) from ``config/objects.yaml``."""
    return float(config.load("objects")["height"])


def mass(poly: np.ndarray, height: float | None = None, density: float | None = None) -> float:
    """Mass (kg) of the prism: density (kg/m^3, config) x area (m^2) x height (m, config)."""
    cfg = config.load("objects")
    h = default_height() if height is None else float(height)
    rho = float(cfg["density"]) if density is None else float(density)
    return rho * abs(area(poly)) * h


def triangulate(poly: np.ndarray) -> np.ndarray:
    """Triangles of the polygon as (T, 3) vertex indices, each CCW; no new vertices."""
    v = as_polygon(poly, check_span=False)
    tris = shapely.constrained_delaunay_triangles(shapely.Polygon(v))
    corners = np.array([np.asarray(t.exterior.coords)[:3] for t in tris.geoms])  # (T, 3, 2)
    d = np.linalg.norm(corners[:, :, None, :] - v[None, None], axis=-1)          # (T, 3, N)
    idx = d.argmin(axis=-1)
    if d.min(axis=-1).max() > 1e-12:
        raise ValueError("triangulation introduced a vertex not on the polygon")
    a, b, c = v[idx[:, 0]], v[idx[:, 1]], v[idx[:, 2]]
    cw = (b - a)[:, 0] * (c - a)[:, 1] - (b - a)[:, 1] * (c - a)[:, 0] < 0
    idx[cw] = idx[cw][:, ::-1]
    return idx


def extrude(poly: np.ndarray, height: float | None = None) -> trimesh.Trimesh:
    """Watertight prism of the cross-section from z = 0 to z = height (m; config default)."""
    v = as_polygon(poly, check_span=False)
    h = default_height() if height is None else float(height)
    if not h > 0:
        raise ValueError(f"extrusion height must be positive, got {h} m")
    n = len(v)
    verts = np.vstack([np.column_stack([v, np.zeros(n)]), np.column_stack([v, np.full(n, h)])])
    tri = triangulate(v)
    i = np.arange(n)
    j = (i + 1) % n
    sides = np.vstack([np.column_stack([i, j, j + n]), np.column_stack([i, j + n, i + n])])
    faces = np.vstack([tri[:, ::-1], tri + n, sides])  # bottom faces down, top up, sides out
    return trimesh.Trimesh(verts, faces, process=False)


def convex_pieces(poly: np.ndarray) -> list[np.ndarray]:
    """Convex CCW polygons (m) whose union is the cross-section, overlapping only on edges."""
    v = as_polygon(poly, check_span=False)
    pieces = {k: list(t) for k, t in enumerate(triangulate(v))}
    owner = {}                                          # directed edge (a, b) -> piece id
    for k, p in pieces.items():
        for a, b in zip(p, p[1:] + p[:1], strict=True):
            owner[(a, b)] = k
    diagonals = sorted({(min(a, b), max(a, b)) for (a, b) in owner if (b, a) in owner},
                       key=lambda e: -np.linalg.norm(v[e[0]] - v[e[1]]))
    for a, b in diagonals:
        k1, k2 = owner.get((a, b)), owner.get((b, a))
        if k1 is None or k2 is None or k1 == k2:
            continue
        merged = _merge(pieces[k1], pieces[k2], a, b)
        if not _is_convex(v[merged]):
            continue
        del pieces[k2], owner[(a, b)], owner[(b, a)]
        pieces[k1] = merged
        for e in zip(merged, merged[1:] + merged[:1], strict=True):
            owner[e] = k1
    return [v[p] for p in pieces.values()]


def write_obj(poly: np.ndarray, height: float | None, path: str | Path) -> Path:
    """Write the prism as a Wavefront OBJ with one ``o`` group per convex piece (metres).

    ``height`` None takes the config height. Returns the path written.
    """
    h = default_height() if height is None else float(height)
    if not h > 0:
        raise ValueError(f"extrusion height must be positive, got {h} m")
    path = Path(path)
    lines = ["# fourpin prism: one convex piece per object group (PyBullet convex hulls)"]
    base = 1
    for k, piece in enumerate(convex_pieces(poly)):
        m = len(piece)
        lines.append(f"o piece_{k}")
        lines += [f"v {x:.9f} {y:.9f} {z:.9f}" for z in (0.0, h) for x, y in piece]
        i = np.arange(m)
        j = (i + 1) % m
        fan = np.column_stack([np.zeros(m - 2, int), np.arange(1, m - 1), np.arange(2, m)])
        faces = np.vstack([fan[:, ::-1], fan + m, np.column_stack([i, j, j + m]),
                           np.column_stack([i, j + m, i + m])]) + base
        lines += [f"f {a} {b} {c}" for a, b, c in faces]
        base += 2 * m
    path.write_text("\n".join(lines) + "\n")
    return path


def _merge(p1: list[int], p2: list[int], a: int, b: int) -> list[int]:
    """Join piece p1 (holding edge a->b) and p2 (holding b->a) across that diagonal."""
    i = p1.index(b)
    r1 = p1[i:] + p1[:i]                                # starts at b, ends at a
    j = p2.index(a)
    r2 = p2[j:] + p2[:j]                                # starts at a, ends at b
    return r1 + r2[1:-1]


def _is_convex(p: np.ndarray) -> bool:
    """True when every turn of the CCW polygon is left or straight."""
    e = np.roll(p, -1, axis=0) - p
    f = np.roll(e, -1, axis=0)
    return bool(np.all(e[:, 0] * f[:, 1] - e[:, 1] * f[:, 0] >= -_CONVEX_TOL))
