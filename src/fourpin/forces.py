"""Planar disturbance forces, their seeded draws, and what a certification reports
(N, m, rad; engine-free).

The grasp sequence draws its pushes here and hands them to a cell, in-process or over
ROS, so that both apply the same forces from the same seeds.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from fourpin import config


@dataclass(frozen=True)
class Push:
    """A constant planar force (3,) N in {W} at ``offset`` (3,) m from the centre of mass."""

    force: np.ndarray
    offset: np.ndarray


NO_PUSH = Push(np.zeros(3), np.zeros(3))


def random_push(rng: np.random.Generator, magnitude: tuple[float, float],
                max_offset: float = 0.0) -> Push:
    """A push of magnitude uniform in ``magnitude`` N, direction uniform, acting at a point
    uniform in the disc of radius ``max_offset`` m about the centre of mass (the CoM itself
    when 0; then nothing more is drawn, so the forces of earlier runs are reproduced)."""
    mag, ang = rng.uniform(*magnitude), rng.uniform(-np.pi, np.pi)
    force = np.array([mag * np.cos(ang), mag * np.sin(ang), 0.0])
    offset = np.zeros(3)
    if max_offset > 0:
        rad, phi = max_offset * np.sqrt(rng.uniform()), rng.uniform(-np.pi, np.pi)
        offset[:2] = rad * np.cos(phi), rad * np.sin(phi)
    return Push(force, offset)


def held_within(displacement: float | np.ndarray, rotation: float | np.ndarray,
                disturbance: Mapping[str, Any] | None = None) -> bool | np.ndarray:
    """Whether an object that moved ``displacement`` m and ``rotation`` rad in {G} is
    held: both strictly below ``threshold_position`` and ``threshold_angle`` of
    ``disturbance`` (default: ``disturbance`` of config/sim.yaml, 2 mm and 2 deg).

    Broadcasts: scalars give a bool, arrays a bool array of their broadcast shape.
    """
    d = config.load("sim")["disturbance"] if disturbance is None else disturbance
    out = np.logical_and(np.asarray(displacement, dtype=float) < float(d["threshold_position"]),
                         np.asarray(rotation, dtype=float) < float(d["threshold_angle"]))
    return bool(out) if out.ndim == 0 else out


@dataclass(frozen=True)
class PushOutcome:
    """One certification push: the force (N) and its point (m from the CoM) in {W}, and
    the object's deviation (m, rad) from the certification's start pose after release."""

    force: tuple[float, float]
    offset: tuple[float, float]
    displacement: float
    rotation: float
    held: bool


@dataclass(frozen=True)
class Certification:
    """Outcome of a certification: ``certified`` = ``form_closure`` and both pushes held."""

    certified: bool
    form_closure: bool       # first-order closure of the contacts reached
    touching: tuple[bool, ...]  # pins f1..f4 in contact there
    relaxation: tuple[float, float]  # (m, rad) from the reached pose, squeezed frictionless
    pushes: tuple[PushOutcome, ...]  # at the CoM, then off it (the second only if the first held)

    def to_json(self) -> dict[str, Any]:
        """Plain-JSON dict of the outcome."""
        return asdict(self)
