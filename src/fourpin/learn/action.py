"""The policy's action and its analytic execution (the env's and the evaluator's physics).

Action (normalised to [-1, 1]^6): ``p1, p2, r`` over the ranges of config/gripper.yaml
and the grasp frame {G} expressed in the observation's frame {C}
(:mod:`fourpin.learn.observation`; {C} is the view frame {V}, the gripper frame when the
image was taken, or its canonical frame centred and aligned on the object's image):
``gx, gy`` (m) within +-``grasp_offset`` and ``gtheta`` (rad) within +-``grasp_rotation``
(config/learn.yaml, ``env``). :func:`execute` takes the grasp pose already in {V}.
q and the object's final y are not chosen: the palms close from fully open (q_max) until
they touch, which fixes them (Eq. 6), and the closing squeeze settles the object into the
local minimum of q(x, gamma).

Deviation from the paper: it outputs joint targets tau1..tau6 of the UR5e; here the
planar grasp pose in {V} is the output and the grasp node turns it into joint targets by
inverse kinematics.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from fourpin import polygon as P
from fourpin.gripper import GripperParams, GripperSpec, default_spec, pins_from_params

ACTION_NAMES = ("p1", "p2", "r", "gx", "gy", "gtheta")


@dataclass(frozen=True)
class ActionScale:
    """Affine map between the normalised action [-1, 1]^6 and physical units (m, rad)."""

    low: np.ndarray
    high: np.ndarray

    @classmethod
    def from_config(cls, env_cfg: dict[str, Any], spec: GripperSpec | None = None
                    ) -> ActionScale:
        """Build from the ``env`` section of config/learn.yaml and the gripper ranges."""
        spec = spec or default_spec()
        off, rot = float(env_cfg["grasp_offset"]), float(env_cfg["grasp_rotation"])
        if off <= 0 or not 0 < rot <= np.pi:
            raise ValueError(f"need grasp_offset > 0 m and 0 < grasp_rotation <= pi rad, "
                             f"got {off}, {rot}")
        lo, hi = spec.low_high(("p1", "p2", "r"))
        return cls(np.r_[lo, -off, -off, -rot], np.r_[hi, off, off, rot])

    def to_physical(self, action: np.ndarray) -> np.ndarray:
        """Clip a normalised (..., 6) action to [-1, 1] and map it to physical units."""
        a = np.clip(np.asarray(action, dtype=float), -1.0, 1.0)
        return self.low + (a + 1.0) * 0.5 * (self.high - self.low)

    def to_normalised(self, physical: np.ndarray) -> np.ndarray:
        """Inverse of :meth:`to_physical` (no clipping)."""
        return 2.0 * (np.asarray(physical, dtype=float) - self.low) / (self.high - self.low) - 1.0


def object_in_grasp(view_pose: np.ndarray, grasp_in_view: np.ndarray) -> np.ndarray:
    """Object pose (x, y, gamma) in {G} from its pose in {V} and the pose of {G} in {V}."""
    x0, y0, g0 = np.asarray(view_pose, dtype=float)
    gx, gy, gt = np.asarray(grasp_in_view, dtype=float)
    xy = P.inverse_transform_points(np.array([x0, y0]), gx, gy, gt)
    return np.array([xy[0], xy[1], _wrap(g0 - gt)])


@dataclass(frozen=True)
class Outcome:
    """Result of executing one grasp analytically.

    ``params``: executed (p1, p2, q, r) m; ``pose``: the object's settled (x, y, gamma) in
    {G}; ``collided``: a pin came down on the object's top face (palms fully open).
    """

    reward: float
    form_closure: bool
    gqs: float
    collided: bool
    params: GripperParams
    pose: tuple[float, float, float]


def execute(scorer: Any, poly: np.ndarray, physical: np.ndarray, view_pose: np.ndarray,
            collision_penalty: float, spec: GripperSpec | None = None) -> Outcome:
    """Run a physical action (p1, p2, r, gx, gy, gtheta) on the object at ``view_pose`` in {V}.

    Descend with the palms open at q_max: a pin overlapping the object ends the grasp with
    reward ``-collision_penalty - sum(penetration)`` (m). Otherwise the palms close:
    ``scorer.settle`` gives the settled (x, gamma), ``scorer.close`` q and y (where a palm
    misses the object the palms close to q_min and the object keeps its y), and the
    reward is Eq. 5 from ``scorer.evaluate``. ``scorer``: the object's ``gqs.GraspScorer``.
    """
    spec = spec or default_spec()
    p1, p2, r, gx, gy, gt = (float(v) for v in physical)
    x, y, gamma = object_in_grasp(view_pose, (gx, gy, gt))
    q_open = spec.ranges["q"][1]
    pins = pins_from_params(np.array([p1, p2, q_open, r]))
    depth = spec.pin_radius - P.signed_distance(poly, P.inverse_transform_points(pins, x, y, gamma))
    if np.any(depth > 0):
        params = GripperParams(p1, p2, q_open, r)
        return Outcome(-collision_penalty - float(depth[depth > 0].sum()), False, 0.0, True,
                       params, (x, y, gamma))
    xs, gs = scorer.settle(p1, p2, r, x, gamma)
    q, ys = scorer.close(p1, p2, r, xs, gs)
    q_min = spec.ranges["q"][0]
    if not np.isfinite(q):  # a palm misses: the palms close fully, the object stays put
        q, ys = q_min, y
    params = GripperParams(p1, p2, float(np.clip(q, q_min, q_open)), r)
    ev = scorer.evaluate(params, (float(xs), float(ys), float(gs)))
    return Outcome(float(ev.reward), bool(ev.form_closure), float(ev.gqs), False, params,
                   (float(xs), float(ys), float(gs)))


def _wrap(a: float) -> float:
    """Wrap an angle to [-pi, pi) rad."""
    return float((a + np.pi) % (2 * np.pi) - np.pi)
