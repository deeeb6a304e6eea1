"""Seeded random cross-sections: mixed training, validation and test sets, and held-out families.

``generate(seed)`` draws one of the four mixed :data:`FAMILIES`, then a random size and
orientation:

* ``blob``: star-shaped about the origin, log-radius a random low-order Fourier series
  (smooth lobes and dents), 24-48 vertices;
* ``rects``: the union of 2-4 axis-aligned rectangles, each overlapping the previous
  ones (L, T, U, plus, step shapes);
* ``convex``: the convex hull of 5-12 points jittered around an ellipse;
* ``notched``: a ``convex`` polygon with 1-3 rectangular or triangular notches cut in
  from its boundary.

``generate(seed, family)`` also draws the :data:`HELD_OUT_FAMILIES`, outlines of real
parts that no training set contains (they test generalisation to unfamiliar outlines):

* ``few_vertex``: irregular convex triangles to hexagons of varied aspect;
* ``bar``: thin bars (aspect 3:1 to 7:1, at least 8 mm wide), plain or with chamfered,
  rounded or notched ends;
* ``bracket``: right-angled profiles (L, T, U/channel, Z, I-beam), walls >= 7 mm,
  notches >= 10 mm wide;
* ``key``: a round or rectangular bow and a shank with 1-4 teeth or a bit, or an arrow
  (shaft, triangular head, optional fletched tail);
* ``star_polygon``: stars of 4-8 points and regular polygons of 3-6 sides.

Every draw is scaled so its largest extent lies in ``random.size`` of
``config/objects.yaml``, cleaned by a morphological opening and closing of
``random.min_feature`` (no slivers or cracks a pin could not feel), simplified to at most
``random.max_vertices`` vertices, centred on its area centroid and validated with
:func:`fourpin.polygon.as_polygon`. An invalid draw is retried with the derived seed
``(seed, attempt)``, so ``generate(seed)`` is deterministic. Lengths in metres.

Object sets (:func:`object_set`, names in :data:`SET_NAMES`) are data: ``sets:`` of
``config/objects.yaml`` gives each its seeds. A mixed set (``seed_start``) is
``generate(seed_start + i)``: ``training`` (for learning), ``validation`` (for choosing
methods and settings), ``test``, ``test2``, ``test3``, ``test4`` and ``test5`` (held
out). A family split (``family_offset``) takes all held-out families in turn: object i is
of family ``HELD_OUT_FAMILIES[i % 5]`` (:func:`family_of`), drawn from the seeds from
``family_offset`` on in that family's block of ``random.family_seed_stride`` seeds:
``families`` (the family test set), ``families_validation`` (for choosing settings),
``families2``, ``families3`` and ``families4`` (more family test sets). ``family:<name>``
is the ``families`` split of one held-out family alone (never used in training).
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any

import numpy as np
import shapely
from shapely import affinity
from shapely.geometry.polygon import orient

from fourpin import config
from fourpin.polygon import as_polygon, centered

# The mixed distribution of the training, validation and test sets: never change a draw.
FAMILIES: tuple[str, ...] = ("blob", "rects", "convex", "notched")
HELD_OUT_FAMILIES: tuple[str, ...] = ("few_vertex", "bar", "bracket", "key", "star_polygon")
ALL_FAMILIES: tuple[str, ...] = FAMILIES + HELD_OUT_FAMILIES
# The split whose single families are the sets family:<name>.
_FAMILY_SETS_SPLIT = "families"
SET_NAMES: tuple[str, ...] = (*config.load("objects")["sets"],
                              *(f"family:{f}" for f in HELD_OUT_FAMILIES))
"""Every set name, in the order of ``sets:`` of config/objects.yaml, then ``family:<name>``."""
_MAX_ATTEMPTS = 50


def generate(seed: int, family: str | None = None) -> np.ndarray:
    """Return the random cross-section of ``seed``: (N, 2) CCW metres, centroid at the origin.

    ``family`` forces one of :data:`ALL_FAMILIES`; by default the seed picks one of
    :data:`FAMILIES`. Raises ValueError for an unknown family (or, never in practice, when
    no attempt is valid).
    """
    if family is None:
        family = FAMILIES[int(np.random.default_rng(seed).integers(len(FAMILIES)))]
    if family not in ALL_FAMILIES:
        raise ValueError(f"unknown family {family!r}; expected one of {', '.join(ALL_FAMILIES)}")
    cfg = _cfg()
    errors = []
    for attempt in range(_MAX_ATTEMPTS):
        rng = np.random.default_rng([seed, attempt])
        try:
            if family in _DRAW:
                return _finish(_DRAW[family](rng), rng, cfg)
            # held-out families: the size first, since they build pin-sized features in m
            size = rng.uniform(*(float(s) for s in cfg["size"]))
            v = _finish(_at_size(_DRAW_SIZED[family], rng, size), rng, cfg, size)
            # the opening keeps a thin neck between two thick overlapping parts: refuse it
            eroded = shapely.Polygon(v).buffer(-0.495 * float(cfg["min_feature"]))
            if not isinstance(eroded, shapely.Polygon) or eroded.is_empty:
                raise ValueError("a neck is thinner than min_feature")
            return v
        except ValueError as e:  # an invalid draw: retry with the derived seed
            errors.append(str(e))
    raise ValueError(f"no valid {family} polygon for seed {seed} in {_MAX_ATTEMPTS} attempts; "
                     f"last error: {errors[-1]}")


def training_set(n: int = 1000, skip: int = 0) -> list[np.ndarray]:
    """``n`` training objects after the first ``skip``: ``generate(seed_start("training") + i)``,
    skip <= i < skip + n (``skip`` spares generating objects that are not wanted)."""
    if skip < 0:
        raise ValueError(f"skip must be non-negative, got {skip}")
    return [p.copy() for p in _set(seed_start("training"), n, skip)]


def test_set(n: int = 100) -> list[np.ndarray]:
    """The first ``n`` held-out test objects: ``generate(seed_start("test") + i)``, i < n."""
    return [p.copy() for p in _set(seed_start("test"), n, 0)]


test_set.__test__ = False  # not a pytest test despite its name


def test2_set(n: int = 100) -> list[np.ndarray]:
    """The first ``n`` objects of the second, untouched mixed test set:
    ``generate(seed_start("test2") + i)``, i < n."""
    return [p.copy() for p in _set(seed_start("test2"), n, 0)]


test2_set.__test__ = False  # not a pytest test despite its name


def validation_set(n: int = 100) -> list[np.ndarray]:
    """The first ``n`` mixed validation objects (for choosing methods and settings):
    ``generate(seed_start("validation") + i)``, i < n."""
    return [p.copy() for p in _set(seed_start("validation"), n, 0)]


def family_set(family: str, n: int = 20) -> list[np.ndarray]:
    """The first ``n`` objects of one held-out family: ``generate(family_seed_start +
    family_seed_stride * k + family_offset + i, family)``, i < n, k its index in
    :data:`HELD_OUT_FAMILIES` (the ``families`` split's offset: 0).

    Raises ValueError for a family that is not held out (the mixed ones have their sets).
    """
    return _family_split(family, n, _FAMILY_SETS_SPLIT)


def _family_split(family: str, n: int, split: str) -> list[np.ndarray]:
    """The first ``n`` objects of ``family`` in the seed split ``split`` of its block."""
    if family not in HELD_OUT_FAMILIES:
        raise ValueError(f"no family set for {family!r}; expected one of "
                         f"{', '.join(HELD_OUT_FAMILIES)}")
    key = f"family:{family}" if split == _FAMILY_SETS_SPLIT else f"{split}:{family}"
    return [p.copy() for p in _set(_starts()[key], n, 0, family)]


def object_set(name: str, n: int) -> list[np.ndarray]:
    """The first ``n`` objects of the set ``name``, one of :data:`SET_NAMES`: "test",
    "test2", "test3", "test4", "test5", "validation", "training", "families",
    "families_validation", "families2", "families3", "families4" or
    "family:<held-out family>" (``sets:`` of config/objects.yaml). Raises ValueError for
    any other name."""
    if name in _family_splits():
        k = len(HELD_OUT_FAMILIES)
        sets = [_family_split(f, -(-n // k), name) for f in HELD_OUT_FAMILIES]
        return [sets[i % k][i // k] for i in range(n)]
    if name in _sets():
        return [p.copy() for p in _set(seed_start(name), n, 0)]
    if name.startswith("family:") and name[len("family:"):] in HELD_OUT_FAMILIES:
        return family_set(name[len("family:"):], n)
    raise ValueError(f"unknown object set {name!r}; expected one of {', '.join(SET_NAMES)}")


def family_of(name: str, index: int) -> str | None:
    """The held-out family of object ``index`` of the set ``name``, or None for a mixed set."""
    if name in _family_splits():
        return HELD_OUT_FAMILIES[index % len(HELD_OUT_FAMILIES)]
    if name.startswith("family:"):
        return name[len("family:"):]
    return None


def seed_start(name: str) -> int:
    """The first seed of the mixed set ``name`` (its object i is ``generate(seed_start +
    i)``); ValueError for a name that is no mixed set of ``sets:``."""
    spec = _sets().get(name)
    if spec is None or "seed_start" not in spec:
        mixed = [s for s, spec in _sets().items() if "seed_start" in spec]
        raise ValueError(f"no mixed object set {name!r}; expected one of {', '.join(mixed)}")
    return int(spec["seed_start"])


def _sets() -> dict[str, dict[str, Any]]:
    """``sets:`` of config/objects.yaml: each set's ``seed_start`` or ``family_offset``."""
    sets = config.load("objects")["sets"]
    for name, spec in sets.items():
        if not isinstance(spec, dict) or len({"seed_start", "family_offset"} & set(spec)) != 1:
            raise ValueError(f"object set {name!r} in sets: of config/objects.yaml needs "
                             f"one of seed_start or family_offset, got {spec!r}")
    return sets


def _family_splits() -> dict[str, int]:
    """The family splits of ``sets:``: name -> first seed within each family's block."""
    return {name: int(spec["family_offset"]) for name, spec in _sets().items()
            if "family_offset" in spec}


def _starts() -> dict[str, int]:
    """First seed of every set, by set name (a family split's per family, as
    ``<split>:<family>``; the ``families`` split's as ``family:<family>``)."""
    cfg = _cfg()
    starts = {name: int(spec["seed_start"]) for name, spec in _sets().items()
              if "seed_start" in spec}
    base, stride = int(cfg["family_seed_start"]), int(cfg["family_seed_stride"])
    for split, offset in _family_splits().items():
        starts.update({f"{split}:{f}": base + stride * k + offset
                       for k, f in enumerate(HELD_OUT_FAMILIES)})
    # the first split is the sets' public name family:<f>
    starts.update({f"family:{f}": starts.pop(f"{_FAMILY_SETS_SPLIT}:{f}")
                   for f in HELD_OUT_FAMILIES})
    return starts


@functools.cache
def _set(start: int, n: int, skip: int, family: str | None = None) -> tuple[np.ndarray, ...]:
    """Cached objects skip..skip+n-1 of the set from seed ``start`` (of ``family``, or
    mixed); raises ValueError if they would reach another set's seeds."""
    if n < 0:
        raise ValueError(f"object count must be non-negative, got {n}")
    for name, other in _starts().items():
        if other != start and start <= other < start + skip + n:
            raise ValueError(f"{skip + n} objects from seed {start} would reach the {name!r} "
                             f"set's seeds (from {other}); see random: in config/objects.yaml")
    return tuple(generate(start + skip + i, family) for i in range(n))


def _cfg() -> dict[str, Any]:
    return config.load("objects")["random"]


def _finish(poly: shapely.Polygon, rng: np.random.Generator, cfg: dict[str, Any],
            size: float | None = None) -> np.ndarray:
    """Scale, rotate, clean, simplify, centre and validate one raw draw.

    ``size`` (m, hull diameter) is drawn from ``random.size`` unless given: the held-out
    families draw it first, as they build in metres around pin-sized features.
    """
    if not isinstance(poly, shapely.Polygon) or poly.is_empty or not poly.is_valid:
        raise ValueError("draw is not a single valid polygon")
    poly = shapely.Polygon(poly.exterior)                      # a hole would be filled anyway
    if size is None:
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
    diameter = _diameter(poly)
    return affinity.scale(poly, size / diameter, size / diameter, origin=(0, 0))


def _diameter(poly: shapely.Polygon) -> float:
    """Hull diameter: the largest distance between two of its points."""
    hull = np.asarray(poly.convex_hull.exterior.coords)
    return float(np.max(np.linalg.norm(hull[:, None] - hull[None], axis=-1)))


def _at_size(draw: Callable[[np.random.Generator, float], shapely.Polygon],
             rng: np.random.Generator, size: float) -> shapely.Polygon:
    """A held-out draw whose hull diameter is at most ``size`` (+0.1 %), so that _finish
    only enlarges its walls and notches: redrawn with the same random numbers at a smaller
    nominal size while the parts it adds (teeth, bows, fins) make it larger."""
    state, nominal = rng.bit_generator.state, size
    for _ in range(5):
        poly = draw(rng, nominal)
        d = _diameter(poly)
        if d <= 1.001 * size:
            return poly
        nominal *= size / d
        rng.bit_generator.state = state
    raise ValueError(f"draw stays larger than {size:.4f} m")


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


# Held-out families: built in metres at a hull diameter of at most the final ``size``
# (_at_size; _finish then only enlarges), so that walls, teeth and notches clear the 6 mm
# min_feature with margin at every size. _WALL: the least wall, web, shank, tooth or prong
# width; _GAP: the least width of a notch between two walls.
_WALL = 0.007
_GAP = 0.010


def _few_vertex(rng: np.random.Generator, size: float) -> shapely.Polygon:
    n = int(rng.integers(3, 7))
    # Dirichlet angular gaps spread the corners round (a draw whose hull loses one retries)
    gaps = 2 * np.pi * rng.dirichlet(np.full(n, 4.0))
    t = rng.uniform(0, 2 * np.pi) + np.cumsum(gaps)
    aspect = rng.uniform(0.4, 1.0)
    r = rng.uniform(0.75, 1.0, n)
    pts = np.stack([r * np.cos(t), aspect * r * np.sin(t)], axis=1) * size / 2
    hull = shapely.convex_hull(shapely.multipoints(pts))
    if not isinstance(hull, shapely.Polygon) or len(hull.exterior.coords) - 1 != n:
        raise ValueError("few_vertex hull lost a vertex")
    v = np.asarray(hull.exterior.coords)[:-1]
    if _min_angle(v) < np.radians(30):   # sharper corners would be bevelled by the opening
        raise ValueError("few_vertex corner too sharp")
    return hull


def _bar(rng: np.random.Generator, size: float) -> shapely.Polygon:
    # hull diameter = diagonal: length L and width w = L / a with hypot(L, w) = size
    a_max = min(7.0, np.sqrt((size / 0.0085) ** 2 - 1))     # w >= 8.5 mm: graspable
    a = rng.uniform(3.0, a_max)
    w = size / np.hypot(a, 1.0)
    length = a * w
    ends, notches = [], []
    for side in (1.0, -1.0):
        outline, notched = _bar_end(rng, w)
        ends.append(outline)
        if notched:                                          # a side notch near this end
            width, depth = rng.uniform(_GAP, 1.5 * _GAP), rng.uniform(0.003, w - _WALL)
            x = side * (length / 2 - rng.uniform(0.1, 0.3) * length)
            y = rng.choice([-1.0, 1.0]) * w / 2               # the cutter overhangs the edge
            notches.append(shapely.box(x - width / 2, y - depth, x + width / 2, y + depth))
    right = ends[0] + [length / 2, 0.0]                      # bottom -> top at x = +L/2
    left = (ends[1] * [-1.0, 1.0] + [-length / 2, 0.0])[::-1]   # mirrored, top -> bottom
    return shapely.Polygon(np.concatenate([right, left])).difference(shapely.union_all(notches))


def _bar_end(rng: np.random.Generator, w: float) -> tuple[np.ndarray, bool]:
    """Outline (bottom to top) of a bar end at x = 0, the bar at x < 0: plain, chamfered,
    rounded or notched, and whether the bar wants a side notch near it. A notched end is
    forked (a slot in the end face) where the prongs stay >= _WALL, else side-notched where
    the bar keeps >= _WALL under a 3 mm notch, else chamfered."""
    kind = rng.choice(["plain", "chamfer", "round", "notch"])
    slot = 0.007
    if kind == "notch" and w >= 2 * _WALL + slot:           # fork
        slot = rng.uniform(slot, w - 2 * _WALL)
        y0 = rng.uniform(-1, 1) * (w / 2 - _WALL - slot / 2)
        depth = rng.uniform(1.0, 2.0) * slot
        return np.array([[0, -w / 2], [0, y0 - slot / 2], [-depth, y0 - slot / 2],
                         [-depth, y0 + slot / 2], [0, y0 + slot / 2], [0, w / 2]]), False
    if kind == "notch" and w >= _WALL + 0.003:
        return np.array([[0, -w / 2], [0, w / 2]]), True
    if kind in ("chamfer", "notch"):
        c = rng.uniform(0.15, 0.35) * w
        return np.array([[-c, -w / 2], [0, -w / 2 + c], [0, w / 2 - c], [-c, w / 2]]), False
    if kind == "round":
        rho = rng.uniform(0.3, 0.5) * w                      # 0.5: a semicircular end
        t = np.linspace(-np.pi / 2, 0, 5)
        arc = np.stack([rho * np.cos(t) - rho, rho * np.sin(t) - w / 2 + rho], axis=1)
        return np.concatenate([arc, arc[::-1] * [1.0, -1.0]]), False
    return np.array([[0, -w / 2], [0, w / 2]]), False        # plain


def _bracket(rng: np.random.Generator, size: float) -> shapely.Polygon:
    # outer box w x h with the hull diameter hypot(w, h) = size; walls t1 (vertical members)
    # and t2 (horizontal members) in metres, so they stay >= _WALL at every size
    phi = rng.uniform(np.radians(24), np.radians(66))
    w, h = size * np.cos(phi), size * np.sin(phi)
    t1, t2 = (rng.uniform(_WALL, max(_WALL, min(0.014, 0.3 * d))) for d in (w, h))
    kind = rng.choice(["L", "T", "U", "Z", "I"])
    box = shapely.box
    if kind == "L":
        ok = w - t1 >= _GAP and h - t2 >= _GAP
        parts = [box(0, 0, t1, h), box(0, 0, w, t2)]
    elif kind == "T":
        c = w / 2 + rng.uniform(-0.2, 0.2) * (w - t1) / 2           # stem off centre a little
        ok = min(c - t1 / 2, w - c - t1 / 2) >= _WALL and h - t2 >= _GAP
        parts = [box(0, h - t2, w, h), box(c - t1 / 2, 0, c + t1 / 2, h)]
    elif kind == "U":
        ok = w - 2 * t1 >= _GAP and h - t2 >= _WALL
        parts = [box(0, 0, w, t2), box(0, 0, t1, h), box(w - t1, 0, w, h)]
    elif kind == "Z":
        ok = (w - t1) / 2 >= _WALL and h - 2 * t2 >= _GAP
        parts = [box(0, h - t2, (w + t1) / 2, h), box((w - t1) / 2, 0, (w + t1) / 2, h),
                 box((w - t1) / 2, 0, w, t2)]
    else:                                            # I-beam, the top flange maybe narrower
        wt = rng.uniform(0.6, 1.0) * w
        ok = (wt - t1) / 2 >= _WALL and h - 2 * t2 >= _GAP
        parts = [box(0, 0, w, t2), box((w - wt) / 2, h - t2, (w + wt) / 2, h),
                 box((w - t1) / 2, 0, (w + t1) / 2, h)]
    if not ok:
        raise ValueError(f"{kind} bracket walls leave no room for its notches")
    return shapely.union_all(parts)


def _key(rng: np.random.Generator, size: float) -> shapely.Polygon:
    # along +x from the bow (or the tail) to the tip at x = size; features in metres
    ws = rng.uniform(_WALL, 0.010)                              # shank / shaft width
    if rng.random() < 0.35:
        return _arrow(rng, size, ws)
    if rng.random() < 0.5:                                      # round bow
        r_lo = max(ws / 2 + 0.005, 0.15 * size)
        rb = rng.uniform(r_lo, max(r_lo, 0.25 * size))
        bow, bow_end = shapely.Point(rb, 0).buffer(rb, quad_segs=5), 2 * rb
    else:                                                       # rectangular, corners cut
        lb = rng.uniform(0.25, 0.4) * size
        hb = rng.uniform(ws + 2 * _WALL, max(ws + 2 * _WALL, 0.5 * size))
        c = rng.uniform(0.0, 0.25) * min(lb, hb)
        bow = shapely.Polygon([(c, -hb / 2), (lb - c, -hb / 2), (lb, -hb / 2 + c),
                               (lb, hb / 2 - c), (lb - c, hb / 2), (c, hb / 2),
                               (0, hb / 2 - c), (0, -hb / 2 + c)])
        bow_end = lb
    parts = [bow, shapely.box(bow_end / 2, -ws / 2, size, ws / 2)]
    side = rng.choice([-1.0, 1.0])
    if rng.random() < 0.3:                                      # a bit key: 1-2 flag bits
        bw = rng.uniform(0.008, 0.014)
        if size - bw - bow_end < _WALL:                         # some shank between them
            raise ValueError("key shank too short for a bit")
        for sgn in (side, -side)[: int(rng.integers(1, 3))]:
            bh = rng.uniform(_WALL, 0.012)
            parts.append(shapely.box(size - bw, min(0, sgn * (ws / 2 + bh)), size,
                                     max(0, sgn * (ws / 2 + bh))))
    else:                                                       # 1-4 teeth from the tip back
        tw, gap = rng.uniform(_WALL, 0.009, 2)                 # tooth width, gap between
        margin = rng.uniform(0.0, 0.003)                        # tip to the first tooth
        room = size - bow_end - _WALL - margin                  # keep a notch before the bow
        n_max = min(4, int((room + gap) // (tw + gap)))
        if n_max < 1:
            raise ValueError("key shank too short for a tooth")
        for i in range(int(rng.integers(1, n_max + 1))):
            x1 = size - margin - i * (tw + gap)
            th = rng.uniform(0.004, 0.008)
            parts.append(shapely.box(x1 - tw, min(0, side * (ws / 2 + th)), x1,
                                     max(0, side * (ws / 2 + th))))
    return shapely.union_all(parts)


def _arrow(rng: np.random.Generator, size: float, ws: float) -> shapely.Polygon:
    """Shaft of width ``ws`` from x = 0, triangular head with its tip at x = ``size``, and
    maybe a fletched tail with a V nock."""
    wh = rng.uniform(ws + 0.010, max(ws + 0.010, 0.5 * size))
    tip = rng.uniform(np.radians(45), np.radians(100))          # apex angle of the head
    lh = wh / 2 / np.tan(tip / 2)
    if lh > 0.45 * size:
        raise ValueError("arrow head too long")
    xb = size - lh
    head = [(xb, ws / 2), (xb, wh / 2), (size, 0), (xb, -wh / 2), (xb, -ws / 2)]
    if rng.random() < 0.5:                                      # fletching and nock
        wt = rng.uniform(ws + 0.008, ws + 0.016)
        lf = rng.uniform(0.15, 0.3) * size
        nd = rng.uniform(0.2, 0.5) * lf
        tail = [(lf, -ws / 2), (0, -wt / 2), (nd, 0), (0, wt / 2), (lf, ws / 2)]
        if _min_angle(np.array(tail), convex=False) < np.radians(30):
            raise ValueError("arrow fletching too sharp")
    else:
        tail = [(0, -ws / 2), (0, ws / 2)]
    return shapely.Polygon(tail + head)


def _star_polygon(rng: np.random.Generator, size: float) -> shapely.Polygon:
    if rng.random() < 0.6:                                      # star: k points, radii ratio
        k = int(rng.integers(4, 9))
        rho = rng.uniform(0.35, 0.75)
        # tip angle 2 atan(rho sin(pi/k) / (1 - rho cos(pi/k))): >= 36 deg, not bevelled
        half = np.arctan2(rho * np.sin(np.pi / k), 1 - rho * np.cos(np.pi / k))
        if 2 * half < np.radians(36):
            raise ValueError("star tips too sharp")
        t = np.arange(2 * k) * np.pi / k
        r = np.where(np.arange(2 * k) % 2 == 0, 1.0, rho) * size / 2
    else:                                                       # regular polygon, 3-6 sides
        k = int(rng.integers(3, 7))
        t = np.arange(k) * 2 * np.pi / k
        r = np.full(k, size / 2)
    return shapely.Polygon(np.stack([r * np.cos(t), r * np.sin(t)], axis=1))


def _min_angle(v: np.ndarray, convex: bool = True) -> float:
    """Least angle (rad) at the vertices of a closed convex polygon (``convex``), or at
    the inner vertices of an open polyline."""
    a, b = np.roll(v, 1, axis=0) - v, np.roll(v, -1, axis=0) - v
    if not convex:
        a, b = a[1:-1], b[1:-1]
    cos = np.einsum("ij,ij->i", a, b) / np.linalg.norm(a, axis=1) / np.linalg.norm(b, axis=1)
    return float(np.arccos(np.clip(cos, -1, 1)).min())


_DRAW = {"blob": _blob, "rects": _rects, "convex": _convex, "notched": _notched}
_DRAW_SIZED = {"few_vertex": _few_vertex, "bar": _bar, "bracket": _bracket, "key": _key,
               "star_polygon": _star_polygon}
