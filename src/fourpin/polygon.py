"""Object cross-sections: validation, frames and distance queries on simple polygons.

A cross-section is an ``np.ndarray`` of shape (N, 2), float64, in metres, in the object
frame, counter-clockwise and without repeated or collinear vertices once it has passed
:func:`as_polygon`. The polygon is implicitly closed (edge ``k`` joins vertex ``k`` to
vertex ``k + 1 mod N``).

Span rule (documented in ``docs/objects.md``): an object is accepted only if some
orientation fits the gripper's *grasp window*: its width across the palms (along y_G)
is at most ``q_max - 2 * pin_radius`` (the open palms' pins must clear it) and its length
along the palms (along x_G) is at most ``p_max + |r|_max`` (the farthest the outer pins
can reach, ``+-(p_max + |r|_max) / 2`` from the centre). With the default
``config/gripper.yaml`` the window is 0.120 m x 0.094 m.

Bounds (``limits`` of ``config/objects.yaml``): at most ``max_vertices`` vertices, refused
before any other check so that a huge input costs nothing; and a size floor
(:func:`min_size`): a minimum width of ``min_width_px`` camera pixels at the view distance
and a largest extent of ``p_min - 2 * pin_radius``.

Zero-width spikes and slits (:func:`slivers`): a part of the region, or of the gap
beside it, that is narrower than ``SLIVER_WIDTH`` (0.02 mm) all along and reaches more
than ``SLIVER_REACH`` (0.2 mm) out of the rest is refused, naming where it is and how far
it reaches.
Slices of meshes make them (a ring that runs (7.38, 6.07) -> (7.38, -3.33) -> (7.38, 6.89)
mm with its x a few micrometres apart): no pin can hold such a fin, the camera cannot
see it, and the planner would push on it. They are found by a mitred morphological
opening of width ``SLIVER_WIDTH`` of the region (spikes, bridges) and of its complement
(slits), which leaves sharp but real corners as they are. :func:`as_polygon` refuses
them; :func:`remove_slivers` cuts them off and says what it cut (``fourpin.parts`` does
so on a mesh's outline and reports it).

The distance queries (:func:`signed_distance`, :func:`nearest_boundary`) are vectorised
over M points x N edges; they sit on the GQS hot path.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import shapely

from fourpin import config
from fourpin.gripper import GripperSpec, default_spec

# Vertices closer than this are one vertex (m); a vertex within this distance of the chord
# of its neighbours (turning forwards) is a collinear duplicate and is dropped.
DEDUPE_TOL = 1e-9
# Smallest accepted area (m^2): one square micrometre.
MIN_AREA = 1e-12
# Zero-width features (module docstring): a spike, slit or bridge narrower than
# SLIVER_WIDTH all along that reaches more than SLIVER_REACH from the rest of the region.
SLIVER_WIDTH = 2e-5
SLIVER_REACH = 2e-4
# Mitre limit of the openings that find them: a corner sharper than ~0.1 deg is cut back.
_SLIVER_MITRE = 1e3
# Orientations sampled by the span check, in addition to the hull's edge directions.
_SPAN_ANGLES = np.linspace(0.0, np.pi, 360, endpoint=False)


def as_polygon(vertices: Any, *, check_span: bool = True,
               spec: GripperSpec | None = None) -> np.ndarray:
    """Validate a cross-section and return it as an (N, 2) float64 CCW array in metres.

    Repeated vertices (also a closing copy of the first), and vertices lying on the
    straight line between their neighbours, are removed. Raises ValueError, saying what
    is wrong and where (input vertex indices), for: more than ``max_vertices`` of
    ``config/objects.yaml`` (checked first, in O(1): :func:`check_vertex_count`), a wrong
    shape, NaN/inf, fewer than 3 distinct non-collinear vertices, a spike (an edge
    doubling back on the previous one), a self-intersection, zero area, a zero-width
    spike or slit (:func:`slivers`), or
    (``check_span``) an object larger than the gripper can span or smaller than the
    camera and the pins can resolve (module docstring, :func:`check_size`; ranges from
    ``spec`` or ``config/gripper.yaml``).
    """
    try:
        count = len(vertices)
    except TypeError:  # a scalar: the shape check below names it
        count = 0
    check_vertex_count(count)
    v = np.asarray(vertices, dtype=float)
    if v.ndim != 2 or v.shape[1] != 2:
        raise ValueError(f"polygon vertices must have shape (N, 2), got {v.shape}")
    bad = np.flatnonzero(~np.isfinite(v).all(axis=1))
    if bad.size:
        raise ValueError(f"polygon vertex {bad[0]} is not finite: {v[bad[0]].tolist()}")
    if len(v) < 3:
        raise ValueError(f"polygon needs at least 3 vertices, got {len(v)}")
    if np.linalg.svd(v - v.mean(axis=0), compute_uv=False)[1] <= DEDUPE_TOL:
        raise ValueError("polygon has zero area: all its vertices lie on one line")
    v, idx = _dedupe(v)
    if len(v) < 3:
        raise ValueError("polygon has fewer than 3 distinct non-collinear vertices "
                         "(zero area)")
    _check_simple(v, idx)
    a = area(v)
    if not np.isfinite(a):
        raise ValueError("polygon coordinates are too large: its area overflows "
                         "(vertices must be in metres)")
    if abs(a) < MIN_AREA:
        raise ValueError(f"polygon has zero area ({abs(a):.3g} m^2)")
    if a < 0:
        v = v[::-1].copy()
        idx = idx[::-1]
    found = slivers(v)
    if found:
        raise ValueError(_sliver_message(v, idx, found[0]))
    if check_span:
        spec = spec or default_spec()
        check_size(v, spec)
        _check_span(v, spec)
    return v


def slivers(poly: np.ndarray) -> list[tuple[str, float, np.ndarray]]:
    """Zero-width spikes and slits of a simple polygon (m): ``(kind, reach m, tip (2,))``.

    ``kind`` is ``"spike"`` (a fin or bridge of the region narrower than ``SLIVER_WIDTH``
    all along) or ``"slit"`` (a gap into it as narrow); ``tip`` is its point farthest
    from the rest (of the region for a spike, of the outside for a slit), ``reach`` that
    distance. Those reaching at most ``SLIVER_REACH`` (the rounding of a corner, a tiny
    chamfer) are not listed. Farthest-reaching first.
    """
    return [(kind, reach, tip) for kind, reach, tip, _ in _slivers(shapely.Polygon(poly))]


def remove_slivers(poly: np.ndarray) -> tuple[np.ndarray, list[str]]:
    """Cut the :func:`slivers` off a simple polygon (m): (the polygon, what was cut).

    Spikes are cut off where they leave the rest and slits filled; the rest is unchanged.
    Each note names the kind, where it was and how far it reached, in mm. The result has
    not been through :func:`as_polygon` (its span and size are not checked here).
    """
    g = shapely.Polygon(poly)
    notes = []
    for _ in range(3):                      # cutting a spike may leave a slit behind
        found = _slivers(g)
        if not found:
            break
        for kind, reach, tip, piece in found:
            g = g.difference(piece) if kind == "spike" else g.union(piece)
            notes.append(f"removed a zero-width {kind} at ({tip[0] * 1e3:.2f}, "
                         f"{tip[1] * 1e3:.2f}) mm, {reach * 1e3:.2f} mm from the rest")
        if isinstance(g, shapely.MultiPolygon):   # a cut bridge: keep the larger side
            g = max(g.geoms, key=lambda q: q.area)
        if not isinstance(g, shapely.Polygon) or g.is_empty:
            raise ValueError("polygon is nothing but zero-width spikes and slits")
        g = shapely.Polygon(_drop_folds(np.asarray(g.exterior.coords)[:-1]))
    return _drop_folds(np.asarray(g.exterior.coords)[:-1]), notes


def _drop_folds(v: np.ndarray) -> np.ndarray:
    """Remove the zero-area folds a GEOS overlay may leave: a vertex where the ring runs
    straight back on itself (as :func:`_dedupe` would refuse), and repeated vertices."""
    v = np.asarray(v, float)
    while len(v) > 3:
        nxt = np.roll(v, -1, axis=0)
        same = np.linalg.norm(nxt - v, axis=1) <= DEDUPE_TOL
        if same.any():
            v = v[~same]
            continue
        prev, nxt = np.roll(v, 1, axis=0), np.roll(v, -1, axis=0)
        d_in, d_out = v - prev, nxt - v
        cross = d_in[:, 0] * d_out[:, 1] - d_in[:, 1] * d_out[:, 0]
        off = np.abs(cross) / np.maximum(np.linalg.norm(nxt - prev, axis=1), DEDUPE_TOL)
        back = (off <= DEDUPE_TOL) & (np.einsum("nk,nk->n", d_in, d_out) < 0)
        if not back.any():
            break
        v = np.delete(v, int(np.flatnonzero(back)[0]), axis=0)
    return v


def _slivers(g: shapely.Polygon) -> list[tuple[str, float, np.ndarray, Any]]:
    """:func:`slivers` with each one's region (a shapely polygon) to cut or fill."""
    # A sliver's sides are closer than SLIVER_WIDTH, so some vertex lies that close to an
    # edge it is not on (GEOS's minimum clearance, O(N log N)): the openings, ~0.1 ms per
    # vertex, run only then.
    if shapely.minimum_clearance(g) >= 2 * SLIVER_WIDTH:
        return []
    e = SLIVER_WIDTH / 2
    out = []
    box = shapely.box(*g.bounds).buffer(4 * SLIVER_REACH, join_style="mitre")
    for kind, region in (("spike", g), ("slit", box.difference(g))):
        opened = region.buffer(-e, join_style="mitre", mitre_limit=_SLIVER_MITRE).buffer(
            e, join_style="mitre", mitre_limit=_SLIVER_MITRE)
        if opened.is_empty:                  # all of it thin: the size checks say so
            continue
        thin = region.difference(opened)
        for piece in getattr(thin, "geoms", [thin]):
            if not isinstance(piece, shapely.Polygon) or piece.is_empty:
                continue
            pts = shapely.points(np.asarray(piece.exterior.coords))
            d = shapely.distance(opened, pts)
            k = int(np.argmax(d))
            if d[k] > SLIVER_REACH:
                out.append((kind, float(d[k]), shapely.get_coordinates(pts[k])[0], piece))
    return sorted(out, key=lambda f: -f[1])


def _sliver_message(v: np.ndarray, idx: np.ndarray,
                    found: tuple[str, float, np.ndarray]) -> str:
    """The refusal of a zero-width spike or slit, naming the nearest input vertex."""
    kind, reach, tip = found
    k = int(idx[int(np.argmin(np.linalg.norm(v - tip, axis=1)))])
    return (f"polygon has a zero-width {kind} at vertex {k} ({tip[0] * 1e3:.2f}, "
            f"{tip[1] * 1e3:.2f}) mm, {reach * 1e3:.2f} mm from the rest and narrower "
            f"than {SLIVER_WIDTH * 1e3:.2g} mm all along (cut it off: "
            "fourpin.polygon.remove_slivers)")


def max_vertices() -> int:
    """The most vertices a cross-section may have (``limits`` of config/objects.yaml)."""
    return int(config.load("objects")["limits"]["max_vertices"])


def check_vertex_count(count: int) -> None:
    """Raise ValueError when ``count`` vertices exceed :func:`max_vertices`.

    O(1): call it on a request's vertex count before converting or checking the vertices.
    """
    limit = max_vertices()
    if count > limit:
        raise ValueError(f"polygon has {count} vertices, more than max_vertices = {limit} "
                         "(limits of config/objects.yaml): simplify it first")


def min_size(spec: GripperSpec | None = None) -> tuple[float, float]:
    """(narrowest width, largest extent) in m that an accepted object must reach.

    Width: ``limits.min_width_px`` camera pixels on the object-top plane at the view
    distance (config/camera.yaml; thinner, the camera sees a line a pixel or two wide).
    Extent: ``p_min - 2 pin_radius``, the gap between a palm's two pins at their closest;
    both must touch the object for form closure.
    """
    from fourpin.vision.camera import CameraModel  # not at import: cv2 only when checked

    spec = spec or default_spec()
    px = float(config.load("objects")["limits"]["min_width_px"])
    p_min = min(spec.ranges["p1"][0], spec.ranges["p2"][0])
    return px * CameraModel.from_config().metres_per_pixel, p_min - 2.0 * spec.pin_radius


def check_size(poly: np.ndarray, spec: GripperSpec | None = None) -> None:
    """Raise ValueError when the polygon is below :func:`min_size`, naming size and minimum."""
    width, extent = min_size(spec)
    w = min_width(poly)
    if w < width:
        raise ValueError(f"polygon is too small: its minimum width {w:.3g} m is below "
                         f"{width:.3g} m, what the camera resolves (limits.min_width_px of "
                         "config/objects.yaml)")
    d = diameter(poly)
    if d < extent:
        raise ValueError(f"polygon is too small: its largest extent {d:.3g} m is below "
                         f"p_min - 2*pin_radius = {extent:.3g} m (a palm's two pins must "
                         "both touch it)")


def from_json(obj_or_path: dict | str | Path, **kwargs: Any) -> np.ndarray:
    """Read ``{"vertices": [[x, y], ...]}`` (metres) from a dict, JSON text or a file path.

    Keyword arguments go to :func:`as_polygon`. Raises ValueError for a missing or
    malformed ``vertices`` entry, FileNotFoundError for a missing file.
    """
    obj: Any = obj_or_path
    if isinstance(obj, Path) or (isinstance(obj, str) and not obj.lstrip().startswith("{")):
        path = Path(obj)
        if not path.is_file():
            raise FileNotFoundError(f"polygon file not found: {path}")
        obj = json.loads(path.read_text())
    elif isinstance(obj, str):
        obj = json.loads(obj)
    if not isinstance(obj, dict) or "vertices" not in obj:
        raise ValueError('polygon JSON must be an object {"vertices": [[x, y], ...]}')
    try:
        vertices = np.asarray(obj["vertices"], dtype=float)
    except (TypeError, ValueError) as e:
        raise ValueError(f"polygon 'vertices' is not a list of [x, y] numbers: {e}") from None
    return as_polygon(vertices, **kwargs)


def to_json(poly: np.ndarray) -> dict[str, list[list[float]]]:
    """Return the contract's JSON object ``{"vertices": [[x, y], ...]}`` (metres)."""
    return {"vertices": np.asarray(poly, dtype=float).tolist()}


def area(poly: np.ndarray) -> float:
    """Signed area (m^2) by the shoelace formula: positive for a CCW polygon."""
    x, y = np.asarray(poly, dtype=float).T
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))


def centroid(poly: np.ndarray) -> np.ndarray:
    """Area centroid (2,) in metres of a simple polygon (either orientation)."""
    p = np.asarray(poly, dtype=float)
    q = np.roll(p, -1, axis=0)
    cross = p[:, 0] * q[:, 1] - q[:, 0] * p[:, 1]
    return ((p + q) * cross[:, None]).sum(axis=0) / (3.0 * cross.sum())


def centered(poly: np.ndarray) -> np.ndarray:
    """Translate the polygon so that its area centroid is the origin."""
    p = np.asarray(poly, dtype=float)
    return p - centroid(p)


def rotate(points: np.ndarray, angle: float) -> np.ndarray:
    """Rotate (..., 2) points about the origin by ``angle`` (rad, CCW)."""
    return transform(points, 0.0, 0.0, angle)


def transform(poly: np.ndarray, x: Any, y: Any, gamma: Any) -> np.ndarray:
    """Object frame -> {G}: rotate (..., 2) points by gamma (rad), then translate by (x, y) m.

    ``x``, ``y``, ``gamma`` may be scalars or arrays broadcasting against the points'
    leading shape, e.g. gamma of shape (K, 1) with (N, 2) points gives (K, N, 2).
    """
    p = np.asarray(poly, dtype=float)
    c, s = np.cos(gamma), np.sin(gamma)
    px, py = p[..., 0], p[..., 1]
    return np.stack([c * px - s * py + x, s * px + c * py + y], axis=-1)


def inverse_transform_points(points: np.ndarray, x: Any, y: Any, gamma: Any) -> np.ndarray:
    """{G} -> object frame: the inverse of :func:`transform` (same broadcasting), metres."""
    p = np.asarray(points, dtype=float)
    c, s = np.cos(gamma), np.sin(gamma)
    dx, dy = p[..., 0] - x, p[..., 1] - y
    return np.stack([c * dx + s * dy, -s * dx + c * dy], axis=-1)


def nearest_boundary(poly: np.ndarray, points: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exact nearest boundary point of each of (M, 2) points (or one (2,) point).

    Returns ``(distance (M,), closest (M, 2), edge (M,))``: the unsigned distance (m) to
    the boundary, the closest boundary point and the index of the edge it lies on.
    Vectorised over M points x N edges.
    """
    p = np.asarray(points, dtype=float)
    single = p.ndim == 1
    p = np.atleast_2d(p)
    a = np.asarray(poly, dtype=float)
    ax, ay = a[:, 0], a[:, 1]
    dx, dy = np.roll(ax, -1) - ax, np.roll(ay, -1) - ay              # (N,) edge vectors
    rx, ry = p[:, :1] - ax, p[:, 1:] - ay                            # (M, N)
    t = np.clip((rx * dx + ry * dy) / (dx * dx + dy * dy), 0.0, 1.0)
    ex, ey = rx - t * dx, ry - t * dy                                # point - closest
    dist2 = ex * ex + ey * ey
    edge = np.argmin(dist2, axis=1)
    rows = np.arange(len(p))
    dist = np.sqrt(dist2[rows, edge])
    closest = p - np.stack([ex[rows, edge], ey[rows, edge]], axis=1)
    if single:
        return dist[0], closest[0], edge[0]
    return dist, closest, edge


def contains(poly: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Even-odd inside test of (M, 2) points -> bool (M,) (a (2,) point -> bool).

    Points exactly on the boundary may go either way.
    """
    p0 = np.asarray(points, dtype=float)
    p = np.atleast_2d(p0)
    a = np.asarray(poly, dtype=float)
    ax, ay = a[:, 0], a[:, 1]
    bx, by = np.roll(ax, -1), np.roll(ay, -1)
    py = p[:, 1:]
    straddle = (ay > py) != (by > py)                                # (M, N)
    dy = by - ay
    slope = (bx - ax) / np.where(dy == 0.0, 1.0, dy)                 # unused where dy == 0
    x_cross = ax + (py - ay) * slope
    inside = np.count_nonzero(straddle & (p[:, :1] < x_cross), axis=1) % 2 == 1
    return inside if p0.ndim > 1 else bool(inside[0])


def signed_distance(poly: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Distance (m) from (M, 2) points to the polygon boundary: positive outside, negative in.

    A single (2,) point gives a 0-d array. Exact point-segment distances, vectorised over
    M points x N edges.
    """
    p = np.asarray(points, dtype=float)
    dist, _, _ = nearest_boundary(poly, np.atleast_2d(p))
    sd = np.where(contains(poly, np.atleast_2d(p)), -dist, dist)
    return sd[0] if p.ndim == 1 else sd


def min_width(poly: np.ndarray) -> float:
    """Minimum width (m) over all directions: the least distance between parallel supports."""
    hull = _hull(np.asarray(poly, dtype=float))
    return float(_widths(hull, _edge_normals(hull)).min())  # attained flush with an edge


def diameter(poly: np.ndarray) -> float:
    """Largest distance (m) between two points of the polygon (rotating calipers)."""
    hull = _hull(np.asarray(poly, dtype=float))
    # between consecutive normals of either side the antipodal vertex pair is fixed, and
    # the farthest pair is an antipodal one
    normals = _edge_normals(hull)
    n = np.sort(np.mod(np.concatenate([normals, normals + np.pi]), 2.0 * np.pi))
    mid = (n + np.append(n[1:], n[0] + 2 * np.pi)) / 2
    far = hull[_support(hull, mid)] - hull[_support(hull, mid + np.pi)]
    return float(np.sqrt((far * far).sum(axis=1)).max())


def grasp_window(spec: GripperSpec | None = None) -> tuple[float, float]:
    """(length along x_G, width along y_G) in m that a spannable object must fit in."""
    spec = spec or default_spec()
    p_max = max(spec.ranges["p1"][1], spec.ranges["p2"][1])
    r_max = max(abs(spec.ranges["r"][0]), abs(spec.ranges["r"][1]))
    return p_max + r_max, spec.ranges["q"][1] - 2.0 * spec.pin_radius


def span_orientations(poly: np.ndarray, spec: GripperSpec | None = None) -> np.ndarray:
    """Orientations gamma (rad, in [0, pi)) in which the polygon fits the grasp window.

    Samples 360 angles plus the hull's edge directions; empty when the object is too big.
    """
    hull = _hull(np.asarray(poly, dtype=float))
    e = np.roll(hull, -1, axis=0) - hull
    edge_angles = np.mod(-np.arctan2(e[:, 1], e[:, 0]), np.pi)       # edge -> along x_G
    gam = np.concatenate([_SPAN_ANGLES, edge_angles, np.mod(edge_angles + np.pi / 2, np.pi)])
    # turned by gamma (as transform), x_G is the direction -gamma and y_G pi/2 - gamma
    ext_x, ext_y = _widths(hull, -gam), _widths(hull, np.pi / 2 - gam)
    length, width = grasp_window(spec)
    tol = 1e-9
    ok = (ext_x <= length + tol) & (ext_y <= width + tol)
    return np.unique(gam[ok])


def _hull(p: np.ndarray) -> np.ndarray:
    """Convex hull vertices (CCW) of a point set; ValueError when the hull is not 2-D."""
    h = shapely.convex_hull(shapely.multipoints(p))
    if not isinstance(h, shapely.Polygon):
        # GEOS rounds the hull of points ~1e307 apart (a finite area) to a line
        raise ValueError("polygon coordinates are too large: its convex hull collapses to "
                         "a line (vertices must be in metres)")
    return np.asarray(h.exterior.coords)[-2::-1]    # GEOS gives it clockwise


def _edge_normals(hull: np.ndarray) -> np.ndarray:
    """Outward normal angle (rad, in [0, 2 pi)) of each edge k (vertex k -> k + 1) of a
    CCW convex hull; they increase around it."""
    e = np.roll(hull, -1, axis=0) - hull
    return np.mod(np.arctan2(e[:, 1], e[:, 0]) - np.pi / 2, 2.0 * np.pi)


def _support(hull: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """Index of the vertex of a CCW convex hull farthest along each direction (rad).

    O((H + A) log H): the vertex between the two edges whose normals bracket the angle.
    """
    n = _edge_normals(hull)
    order = np.argsort(n)
    j = np.searchsorted(n[order], np.mod(angles, 2.0 * np.pi))
    return (order[j - 1] + 1) % len(hull)           # j = 0: after the largest normal


def _widths(hull: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """Extent (m) of a CCW convex hull along each direction (rad): between its supports."""
    d = hull[_support(hull, angles)] - hull[_support(hull, angles + np.pi)]
    return d[:, 0] * np.cos(angles) + d[:, 1] * np.sin(angles)


def _check_span(v: np.ndarray, spec: GripperSpec) -> None:
    """Raise ValueError when no orientation of ``v`` fits the gripper's grasp window."""
    if span_orientations(v, spec).size:
        return
    length, width = grasp_window(spec)
    w = min_width(v)
    if w > width:
        why = (f"its minimum width {w:.4g} m exceeds q_max - 2*pin_radius = {width:.4g} m")
    else:
        why = (f"no orientation fits the gripper's grasp window {length:.4g} m (along the "
               f"palms, p_max + |r|_max) x {width:.4g} m (across, q_max - 2*pin_radius)")
    raise ValueError(f"polygon is larger than the gripper can span: {why} "
                     "(vertices must be in metres)")


def _dedupe(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Drop repeated and forward-collinear vertices; return them and their input indices.

    Raises ValueError for a spike (a vertex where the boundary turns back on itself).
    """
    idx = np.arange(len(v))
    while len(v) >= 3:
        nxt = np.roll(v, -1, axis=0)
        keep = np.linalg.norm(nxt - v, axis=1) > DEDUPE_TOL
        if not keep.all():
            v, idx = v[keep], idx[keep]
            continue
        prev, nxt = np.roll(v, 1, axis=0), np.roll(v, -1, axis=0)
        d_in, d_out = v - prev, nxt - v
        chord = nxt - prev
        cross = d_in[:, 0] * d_out[:, 1] - d_in[:, 1] * d_out[:, 0]
        chord_len = np.linalg.norm(chord, axis=1)
        off_line = np.abs(cross) / np.maximum(chord_len, DEDUPE_TOL)  # distance to chord
        on_line = off_line <= DEDUPE_TOL
        back = on_line & (np.einsum("nk,nk->n", d_in, d_out) < 0)
        if back.any():
            k = idx[np.flatnonzero(back)[0]]
            raise ValueError(f"polygon has a spike at vertex {k}: the boundary doubles back "
                             "on itself there (self-overlapping edges)")
        if not on_line.any():
            break
        # Drop every other vertex of each run of collinear ones per pass: the neighbours of
        # a dropped one stay, so the chord it was tested on is an edge now (log2 passes).
        start = int(np.argmin(on_line))                 # a corner, where the runs restart
        ol = np.roll(on_line, -start)
        k = np.arange(len(ol))
        first = np.maximum.accumulate(np.where(ol & ~np.roll(ol, 1), k, 0))
        drop = np.roll(ol & ((k - first) % 2 == 0), start)
        v, idx = v[~drop], idx[~drop]
    return v, idx


def _check_simple(v: np.ndarray, idx: np.ndarray) -> None:
    """Raise ValueError naming the first pair of intersecting non-adjacent edges."""
    if shapely.LinearRing(v).is_simple:
        return
    n = len(v)
    edges = shapely.linestrings(np.stack([v, np.roll(v, -1, axis=0)], axis=1))
    i, k = shapely.STRtree(edges).query(edges, predicate="intersects")   # GEOS, exact
    # adjacent edges share a vertex; edge 0 and edge n-1 are adjacent too
    hit = (k - i >= 2) & ~((i == 0) & (k == n - 1))
    if not hit.any():
        raise ValueError("polygon is not simple (self-intersection)")
    first = np.lexsort((k[hit], i[hit]))[0]                 # the first pair in edge order
    i, k = int(i[hit][first]), int(k[hit][first])
    raise ValueError(
        f"polygon is not simple: self-intersection between edges {i} and {k} "
        f"(input vertices {idx[i]}-{idx[(i + 1) % n]} and {idx[k]}-{idx[(k + 1) % n]})")
