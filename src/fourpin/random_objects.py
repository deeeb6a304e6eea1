"""Seeded random cross-sections for training (1000) and held-out testing (100).

``generate(seed)`` draws one of four families, then a random size and orientation:

* ``blob``: star-shaped about the origin, log-radius a random low-order Fourier series
  (smooth lobes and dents), 24-48 vertices;
* ``rects``: the union of 2-4 axis-aligned rectangles, each overlapping the previous
  ones (L, T, U, plus, step shapes);
* ``convex``: the convex hull of 5-12 points jittered around an ellipse;
* ``notched``: a ``convex`` polygon with 1-3 rectangular or triangular notches cut in
  from its boundary.

Every draw is scaled so its largest extent lies in ``random.size`` of
``config/objects.yaml``, cleaned by a morphological opening and closing of
``random.min_feature`` (no slivers or cracks a pin could not feel), simplified to at most
``random.max_vertices`` vertices, centred on its area centroid and validated with
:func:`fourpin.polygon.as_polygon`. An invalid draw is retried with the derived seed
``(seed, attempt)``, so ``generate(seed)`` is deterministic. Lengths in metres.
"""

from __future__ import annotations

import functools
from typing import Any

import numpy as np
import shapely
from shapely import affinity
from shapely.geometry.polygon import orient

from fourpin import config
from fourpin.polygon import as_polygon, centered

FAMILIES: tuple[str, ...] = ("blob", "rects", "convex", "notched")
_MAX_ATTEMPTS = 50


def generate(seed: int, family: str | None = None) -> np.ndarray:
    """Return the random cross-section of ``seed``: (N, 2) CCW metres, centroid at the origin.

    ``family`` forces one of :data:`FAMILIES`; by default the seed picks it. Raises
    ValueError for an unknown family (or, never in practice, when no attempt is valid).
    """
    if family is None:
        family = FAMILIES[int(np.random.default_rng(seed).integers(len(FAMILIES)))]
    if family not in FAMILIES:
        raise ValueError(f"unknown family {family!r}; expected one of {', '.join(FAMILIES)}")
    cfg = _cfg()
    errors = []
    for attempt in range(_MAX_ATTEMPTS):
        rng = np.random.default_rng([seed, attempt])
        try:
            return _finish(_DRAW[family](rng), rng, cfg)
        except ValueError as e:  # an invalid draw: retry with the derived seed
            errors.append(str(e))
    raise ValueError(f"no valid {family} polygon for seed {seed} in {_MAX_ATTEMPTS} attempts; "
                     f"last error: {errors[-1]}")


def training_set(n: int = 1000, skip: int = 0) -> list[np.ndarray]:
    """``n`` training objects after the first ``skip``: ``generate(training_seed_start + i)``,
    skip <= i < skip + n (``skip`` spares generating objects that are not wanted)."""
    if skip < 0:
        raise ValueError(f"skip must be non-negative, got {skip}")
    return [p.copy() for p in _set(int(_cfg()["training_seed_start"]), n, skip)]


def test_set(n: int = 100) -> list[np.ndarray]:
    """The first ``n`` held-out test objects: ``generate(test_seed_start + i)``, i < n."""
    return [p.copy() for p in _set(int(_cfg()["test_seed_start"]), n, 0)]


test_set.__test__ = False  # not a pytest test despite its name


@functools.cache
def _set(start: int, n: int, skip: int) -> tuple[np.ndarray, ...]:
    """Cached objects skip..skip+n-1 of the set from seed ``start``; raises ValueError if
    the seed ranges could overlap."""
    cfg = _cfg()
    a, b = int(cfg["training_seed_start"]), int(cfg["test_seed_start"])
    if n < 0:
        raise ValueError(f"object count must be non-negative, got {n}")
    other = b if start == a else a
    if start <= other < start + skip + n:
        raise ValueError(f"{skip + n} objects from seed {start} would reach the other set's "
                         f"seeds (from {other}); see random: in config/objects.yaml")
    return tuple(generate(start + skip + i) for i in range(n))


def _cfg() -> dict[str, Any]:
    return config.load("objects")["random"]


def _finish(poly: shapely.Polygon, rng: np.random.Generator, cfg: dict[str, Any]) -> np.ndarray:
    """Scale, rotate, clean, simplify, centre and validate one raw draw."""
    if not isinstance(poly, shapely.Polygon) or poly.is_empty or not poly.is_valid:
        raise ValueError("draw is not a single valid polygon")
    poly = shapely.Polygon(poly.exterior)                      # a hole would be filled anyway
    lo, hi = (float(s) for s in cfg["size"])
    size = rng.uniform(lo, hi)
    poly = _scaled(poly, size)
    poly = affinity.rotate(poly, rng.uniform(0, 2 * np.pi), origin=(0, 0), use_radians=True)
    e = float(cfg["min_feature"]) / 2
    poly = poly.buffer(-e, join_style="mitre").buffer(e, join_style="mitre")      # opening
    poly = poly.buffer(e, join_style="mitre").buffer(-e, join_style="mitre")      # closing
    if not isinstance(poly, shapely.Polygon) or poly.is_empty:
        raise ValueError("cleaning split the draw")
    poly = _scaled(shapely.Polygon(poly.exterior), size)       # cleaning shrinks a little
    max_v = int(cfg["max_vertices"])
    tol, simple = 1e-4, poly
    while len(simple.exterior.coords) - 1 > max_v:
        tol *= 1.5
        simple = poly.simplify(tol)
    if not isinstance(simple, shapely.Polygon) or simple.is_empty:
        raise ValueError("simplification split the draw")
    v = np.asarray(simple.exterior.coords)[:-1]
    return as_polygon(centered(v))


def _scaled(poly: shapely.Polygon, size: float) -> shapely.Polygon:
    """Scale about the origin so that the hull diameter is ``size``."""
    hull = np.asarray(poly.convex_hull.exterior.coords)
    diameter = np.max(np.linalg.norm(hull[:, None] - hull[None], axis=-1))
    return affinity.scale(poly, size / diameter, size / diameter, origin=(0, 0))


def _blob(rng: np.random.Generator) -> shapely.Polygon:
    n = int(rng.integers(24, 49))
    t = np.sort(rng.uniform(0, 2 * np.pi, n)) if rng.random() < 0.3 else \
        np.linspace(0, 2 * np.pi, n, endpoint=False)
    k = np.arange(1, 6)
    # low orders dominate (smooth); every order has some amplitude so no blob is a disc
    amp = rng.uniform(0.08, 0.35, k.size) / k ** 0.5
    amp[0] *= 0.5                                             # order 1 mostly shifts the blob
    phase = rng.uniform(0, 2 * np.pi, k.size)
    log_r = (amp[:, None] * np.cos(k[:, None] * t[None] + phase[:, None])).sum(axis=0)
    r = np.exp(log_r)
    return shapely.Polygon(np.stack([r * np.cos(t), r * np.sin(t)], axis=1))


def _rects(rng: np.random.Generator) -> shapely.Polygon:
    # coordinates on a 1/20 grid: edges either align or are clearly offset (no slivers)
    def snap(a: np.ndarray) -> np.ndarray:
        return np.round(np.asarray(a) * 20) / 20

    w, h = snap(rng.uniform(0.35, 1.0, 2))
    shape = shapely.box(-w / 2, -h / 2, w / 2, h / 2)
    for _ in range(int(rng.integers(1, 4))):
        x0, y0, x1, y1 = shape.bounds
        w, h = rng.uniform(0.3, 0.8, 2)
        if rng.random() < 0.5:
            w, h = h, w
        cx, cy = rng.uniform(x0, x1), rng.uniform(y0, y1)
        bx0, by0, bx1, by1 = snap([cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2])
        box = shapely.box(bx0, by0, bx1, by1)
        if shape.intersection(box).area < 0.01:               # must overlap to stay connected
            continue
        shape = shapely.union_all([shape, box])
    return shape


def _convex(rng: np.random.Generator) -> shapely.Polygon:
    n = int(rng.integers(5, 13))
    t = np.sort(rng.uniform(0, 2 * np.pi, n))
    a, b = 1.0, rng.uniform(0.45, 1.0)
    r = rng.uniform(0.8, 1.0, n)
    pts = np.stack([a * r * np.cos(t), b * r * np.sin(t)], axis=1)
    hull = shapely.convex_hull(shapely.multipoints(pts))
    if not isinstance(hull, shapely.Polygon):
        raise ValueError("degenerate hull")
    return hull


def _notched(rng: np.random.Generator) -> shapely.Polygon:
    shape = orient(_convex(rng), 1.0)                       # CCW: interior left of the ring
    ring = shape.exterior
    for _ in range(int(rng.integers(1, 4))):
        s = rng.uniform(0, ring.length)
        p = np.asarray(ring.interpolate(s).coords[0])
        q = np.asarray(ring.interpolate(s + 1e-3).coords[0])
        tangent = (q - p) / np.linalg.norm(q - p)
        inward = np.array([-tangent[1], tangent[0]])
        width, depth = rng.uniform(0.2, 0.45), rng.uniform(0.15, 0.45)
        if rng.random() < 0.5:                               # rectangular notch
            outline = [p - tangent * width / 2 - inward * 0.1, p + tangent * width / 2
                       - inward * 0.1, p + tangent * width / 2 + inward * depth,
                       p - tangent * width / 2 + inward * depth]
        else:                                                 # triangular notch
            outline = [p - tangent * width / 2 - inward * 0.1,
                       p + tangent * width / 2 - inward * 0.1, p + inward * depth]
        cut = shape.difference(shapely.Polygon(outline))
        if isinstance(cut, shapely.Polygon) and not cut.is_empty:
            shape = cut
    return shape


_DRAW = {"blob": _blob, "rects": _rects, "convex": _convex, "notched": _notched}
