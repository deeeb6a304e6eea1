"""Planar poses (x, y, theta): wrapping, inversion, composition and deviation (m, rad).

A planar pose of a frame {A} in a frame {B} maps points of {A} to {B} by a rotation of
theta followed by the translation (x, y), as :func:`fourpin.polygon.transform`. Scalar
poses are plain 3-sequences; every function returns floats or (3,) arrays.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np


def wrap_angle(a: float | np.ndarray) -> float | np.ndarray:
    """Wrap angle(s) to [-pi, pi) rad."""
    w = (np.asarray(a, dtype=float) + np.pi) % (2 * np.pi) - np.pi
    return float(w) if w.ndim == 0 else w


def inverse(pose: Sequence[float]) -> tuple[float, float, float]:
    """Inverse of a planar pose: {A} in {B} -> {B} in {A} (m, rad)."""
    x, y, t = (float(v) for v in pose)
    c, s = np.cos(t), np.sin(t)
    return float(-c * x - s * y), float(s * x - c * y), float(wrap_angle(-t))


def compose(a_in_b: Sequence[float], c_in_a: Sequence[float]) -> tuple[float, float, float]:
    """{C} in {B} from {A} in {B} and {C} in {A} (m, rad)."""
    ax, ay, at = (float(v) for v in a_in_b)
    cx, cy, ct = (float(v) for v in c_in_a)
    c, s = np.cos(at), np.sin(at)
    return float(ax + c * cx - s * cy), float(ay + s * cx + c * cy), float(wrap_angle(at + ct))


def deviation(pose: Sequence[float], ref: Sequence[float]) -> tuple[float, float]:
    """(planar distance m, |angle difference| rad) between two poses (x, y, theta)."""
    dg = wrap_angle(float(pose[2]) - float(ref[2]))
    return float(np.hypot(pose[0] - ref[0], pose[1] - ref[1])), float(abs(dg))


def uniform_pose(rng: np.random.Generator, area: dict[str, Sequence[float]]
                 ) -> tuple[float, float, float]:
    """A pose uniform in the box ``area`` ({"x": [lo, hi], "y": ..., "gamma": ...}, m and
    rad; e.g. ``objects.spawn_area`` of config/sim.yaml), drawn x, then y, then theta."""
    return (float(rng.uniform(*area["x"])), float(rng.uniform(*area["y"])),
            float(rng.uniform(*area["gamma"])))
