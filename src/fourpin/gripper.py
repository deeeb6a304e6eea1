"""The four-pin gripper: parameters (p1, p2, q, r) <-> pin positions (Eq. 1, Pi).

Frame {G} and the pin layout are defined in ``config/gripper.yaml``:
f1, f2 on palm 1 at y = +q/2, x = r/2 -+ p1/2; f3, f4 on palm 2 at y = -q/2,
x = -r/2 -+ p2/2. All lengths in metres.
"""

from __future__ import annotations

from dataclasses import astuple, dataclass

import numpy as np

from fourpin import config

PARAM_NAMES = ("p1", "p2", "q", "r")
JOINT_NAMES = ("palm1_q_joint", "palm2_q_joint",
               "pin1_joint", "pin2_joint", "pin3_joint", "pin4_joint")
"""The gripper's joints as listed in joint states (after the six UR5e joints): the two
centre axes (q/2 each) and the four pin slides (each pin's x in {G}), in metres."""


@dataclass(frozen=True)
class GripperSpec:
    """Pin radius, ranges and force limit of the gripper, as read from config."""

    pin_radius: float
    pin_length: float
    ranges: dict[str, tuple[float, float]]
    max_effort: float
    max_speed: float

    @classmethod
    def from_config(cls) -> GripperSpec:
        """Build the spec from ``config/gripper.yaml``."""
        c = config.load("gripper")
        ranges = {k: (float(v[0]), float(v[1])) for k, v in c["ranges"].items()}
        return cls(float(c["pin_radius"]), float(c["pin_length"]), ranges,
                   float(c["max_effort"]), float(c["max_speed"]))

    def low_high(self, names: tuple[str, ...] = PARAM_NAMES) -> tuple[np.ndarray, np.ndarray]:
        """Return (low, high) arrays of the named parameters' ranges."""
        lo = np.array([self.ranges[n][0] for n in names])
        hi = np.array([self.ranges[n][1] for n in names])
        return lo, hi


@dataclass(frozen=True)
class GripperParams:
    """A gripper configuration (p1, p2, q, r) in metres."""

    p1: float
    p2: float
    q: float
    r: float

    def as_array(self) -> np.ndarray:
        """Return ``[p1, p2, q, r]``."""
        return np.array(astuple(self), dtype=float)

    def validate(self, spec: GripperSpec | None = None) -> GripperParams:
        """Raise ValueError naming the first parameter that is not finite or out of range."""
        spec = spec or default_spec()
        for name, value in zip(PARAM_NAMES, astuple(self), strict=True):
            lo, hi = spec.ranges[name]
            if not np.isfinite(value):
                raise ValueError(f"gripper parameter {name} is not finite: {value}")
            if not lo - 1e-9 <= value <= hi + 1e-9:
                raise ValueError(f"gripper parameter {name}={value:.4g} m is outside "
                                 f"[{lo:.4g}, {hi:.4g}] m")
        return self


_SPEC: GripperSpec | None = None


def default_spec() -> GripperSpec:
    """Return the (cached) spec of ``config/gripper.yaml``."""
    global _SPEC
    if _SPEC is None:
        _SPEC = GripperSpec.from_config()
    return _SPEC


def pins_from_params(params: np.ndarray) -> np.ndarray:
    """Pi^-1: map (..., 4) arrays of [p1, p2, q, r] to (..., 4, 2) pin centres f1..f4 in {G}."""
    p = np.asarray(params, dtype=float)
    p1, p2, q, r = p[..., 0], p[..., 1], p[..., 2], p[..., 3]
    x = np.stack([r / 2 - p1 / 2, r / 2 + p1 / 2, -r / 2 - p2 / 2, -r / 2 + p2 / 2], axis=-1)
    y = np.stack([q / 2, q / 2, -q / 2, -q / 2], axis=-1)
    return np.stack([x, y], axis=-1)


def params_from_pins(pins: np.ndarray, tol: float = 1e-9) -> np.ndarray:
    """Pi: map (..., 4, 2) pin centres in {G} to [p1, p2, q, r].

    Raises ValueError when the pins are not a valid layout in {G} (pairs not on lines
    parallel to x, centre not at the origin, or pins out of order).
    """
    f = np.asarray(pins, dtype=float)
    if f.shape[-2:] != (4, 2):
        raise ValueError(f"pins must have shape (..., 4, 2), got {f.shape}")
    (x1, x2, x3, x4), (y1, y2, y3, y4) = np.moveaxis(f, (-2, -1), (1, 0))
    if (np.any(np.abs(y1 - y2) > tol) or np.any(np.abs(y3 - y4) > tol)
            or np.any(np.abs(y1 + y3) > tol)):
        raise ValueError("pins are not on two palm lines y = +-q/2 of the gripper frame")
    if np.any(x2 < x1 - tol) or np.any(x4 < x3 - tol):
        raise ValueError("pins out of order: need x(f1) <= x(f2) and x(f3) <= x(f4)")
    p1, p2 = x2 - x1, x4 - x3
    q = y1 - y3
    r = (x1 + x2) / 2 - (x3 + x4) / 2
    if np.any(np.abs((x1 + x2 + x3 + x4) / 4) > tol):
        raise ValueError("pin layout not centred on the gripper frame origin")
    return np.stack([p1, p2, q, r], axis=-1)


def joint_targets(params: GripperParams) -> np.ndarray:
    """Joint positions (6,) in ``JOINT_NAMES`` order realising (p1, p2, q, r), metres."""
    q = params.q
    return np.concatenate([[q / 2, q / 2], pins_from_params(params.as_array())[:, 0]])


def params_from_joints(j: np.ndarray) -> GripperParams:
    """(p1, p2, q, r) from the 6 joint positions, metres."""
    j = np.asarray(j, float)
    x1, x2, x3, x4 = j[2:]
    return GripperParams(p1=x2 - x1, p2=x4 - x3, q=j[0] + j[1],
                         r=(x1 + x2) / 2 - (x3 + x4) / 2)


def open_params(p1: float | None = None, p2: float | None = None, r: float | None = None,
                spec: GripperSpec | None = None) -> GripperParams:
    """(p1, p2, q_max, r): palms fully open (defaults: mid spreads, r = 0), metres."""
    rg = (spec or default_spec()).ranges
    mid = (rg["p1"][0] + rg["p1"][1]) / 2
    return GripperParams(mid if p1 is None else p1, mid if p2 is None else p2, rg["q"][1],
                         0.0 if r is None else r)
