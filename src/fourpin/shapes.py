"""The paper's eight cross-sections (its Figure 6), sized for the gripper of config/gripper.yaml.

Each shape is a CCW polygon in metres whose object frame has its origin at the area
centroid and its axes along the shape's symmetry axes. Features (notches, gaps between
arms or teeth) are at least 10 mm wide so the 6 mm pins can sit in them, and every shape
fits the gripper's 0.120 m x 0.094 m grasp window (``polygon`` module docstring).

======  ====================================================================  ========  ====
name    construction (mm)                                                     size mm   N
======  ====================================================================  ========  ====
H       two 14 x 50 legs at x = +-18 joined by a 22 x 12 bar; notches         50 x 50  12
        22 wide, 19 deep (open along +-y)
X       two 14 x 60 bars crossed at +-45 deg; 90 deg V-notches between arms   52 x 52  12
S       blocky S, 40 x 60: three 40 x 12 bars at y = 0, +-24 joined by 12 x   40 x 60  12
        12 posts (upper left, lower right); gaps 28 long x 12 high
Z       50 x 12 top and bottom bars joined by a 13 mm thick diagonal;         50 x 50  10
        triangular notches 30 long, opening 26
gear    6 teeth, radius r(t) = 23.5 + 3.5 tanh(2.5 cos 6t) / tanh(2.5):       54 x 50  72
        root 20, tip 27; teeth with curved (tanh-profiled) flanks and rounded
        tips (12 samples per tooth)
cross   plus sign, arms 16 wide, 56 tip to tip; 20 x 20 square notches        56 x 56  12
cube    square 40 x 40                                                        40 x 40   4
star    5 points, outer radius 28, inner radius 12, a point along +y          53 x 51  10
======  ====================================================================  ========  ====
"""

from __future__ import annotations

import functools

import numpy as np
import shapely

from fourpin.polygon import as_polygon, centered

NAMES: tuple[str, ...] = ("H", "X", "S", "Z", "gear", "cross", "cube", "star")

_MM = 1e-3


def get(name: str) -> np.ndarray:
    """Return the named cross-section, (N, 2) CCW metres, centroid at the origin.

    Raises ValueError listing the known names for an unknown one.
    """
    if name not in NAMES:
        raise ValueError(f"unknown shape {name!r}; known shapes: {', '.join(NAMES)}")
    return _build(name).copy()


@functools.cache
def _build(name: str) -> np.ndarray:
    """Construct, centre and validate one named shape (cached)."""
    v = {"H": _h, "X": _x, "S": _s, "Z": _z, "gear": _gear, "cross": _cross,
         "cube": _cube, "star": _star}[name]()
    return as_polygon(centered(np.asarray(v, dtype=float) * _MM))


def _union_of_boxes(boxes: list[tuple[float, float, float, float]]) -> np.ndarray:
    """Exterior of the union of axis-aligned boxes (xmin, ymin, xmax, ymax)."""
    u = shapely.union_all([shapely.box(*b) for b in boxes])
    return np.asarray(u.exterior.coords)[:-1]


def _h() -> np.ndarray:
    return _union_of_boxes([(-25, -25, -11, 25), (11, -25, 25, 25), (-11, -6, 11, 6)])


def _x() -> np.ndarray:
    bar = shapely.box(-30, -7, 30, 7)
    u = shapely.union_all([shapely.affinity.rotate(bar, a, origin=(0, 0)) for a in (45, -45)])
    return np.asarray(u.exterior.coords)[:-1]


def _s() -> np.ndarray:
    return _union_of_boxes([(-20, 18, 20, 30), (-20, 6, -8, 18), (-20, -6, 20, 6),
                            (8, -18, 20, -6), (-20, -30, 20, -18)])


def _z() -> np.ndarray:
    return np.array([(-25, 25), (-25, 13), (5, 13), (-25, -13), (-25, -25), (25, -25),
                     (25, -13), (-5, -13), (25, 13), (25, 25)])


def _gear(teeth: int = 6, samples_per_tooth: int = 12) -> np.ndarray:
    t = np.linspace(0.0, 2 * np.pi, teeth * samples_per_tooth, endpoint=False)
    k = 2.5
    r = 23.5 + 3.5 * np.tanh(k * np.cos(teeth * t)) / np.tanh(k)
    return np.stack([r * np.cos(t), r * np.sin(t)], axis=1)


def _cross() -> np.ndarray:
    return _union_of_boxes([(-28, -8, 28, 8), (-8, -28, 8, 28)])


def _cube() -> np.ndarray:
    return np.array([(-20, -20), (20, -20), (20, 20), (-20, 20)])


def _star(points: int = 5, r_out: float = 28.0, r_in: float = 12.0) -> np.ndarray:
    t = np.pi / 2 + np.arange(2 * points) * np.pi / points
    r = np.where(np.arange(2 * points) % 2 == 0, r_out, r_in)
    return np.stack([r * np.cos(t), r * np.sin(t)], axis=1)
