"""The policy's action and its execution: analytic, or physical on the fixed-gripper rig.

Action ``a`` (normalised to [-1, 1]^6), read by :class:`ActionMap` relative to the
silhouette seen in the image (a prior: ``a = 0`` is a sensible grasp of any object):

* ``theta = grasp_rotation * a5``: orientation of the grasp frame {G} in the observation
  frame {C} (:mod:`fourpin.learn.observation`); a half turn suffices, since turning the
  gripper by pi swaps p1 and p2;
* ``L``, ``W``: the silhouette's extents along x_G and y_G (from its support function),
  ``m_x``, ``m_y``: the mid-points of those extents;
* ``p1, p2 = L * (p_scale + p_span * a0|a1)``, ``r = r_span * L * a2`` (clipped to the
  ranges of config/gripper.yaml);
* the origin of {G} at ``(m_x + offset_span * L * a3, m_y + offset_span * W * a4)`` along
  (x_G, y_G).

The physical action is (p1, p2, r, gx, gy, gtheta): gripper parameters (m) and the pose
of {G} in {C} (m, rad); :func:`execute` takes it with the pose already mapped to {V}.
q and the object's final y are not chosen: the palms close from fully open (q_max) until
they touch, which fixes them (Eq. 6). Two executions (config ``env.execution``):

* ``analytic`` (:func:`execute`): the closing squeeze settles the object into the local
  minimum of q(x, gamma) (frictionless steepest descent); success = form closure;
* ``physical`` (:func:`execute_physical`): the close runs in PyBullet on
  :class:`fourpin.sim.disturbance.DisturbanceRig` (the cell's gripper, friction and force
  limit, without the arm) and Eq. 5 is evaluated on the pose the physics reached;
  success = all four pins touch, the cell's criterion before the lift. Reason: the
  frictionless settle agrees with the cell's outcome for only 70 % of perturbed policy
  grasps (friction stops the object on a slope, or it turns into another basin),
  the rig for 87 %.

Deviation from the paper: it outputs joint targets tau1..tau6 of the UR5e; here the
planar grasp pose is the output and the grasp node turns it into joint targets by
inverse kinematics.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from fourpin import polygon as P
from fourpin.gripper import GripperParams, GripperSpec, default_spec, pins_from_params
from fourpin.learn.observation import support_at
from fourpin.planar import wrap_angle

ACTION_NAMES = ("p1", "p2", "r", "x", "y", "theta")


@dataclass(frozen=True)
class ActionMap:
    """Normalised action + silhouette support -> physical action (module docstring)."""

    p_scale: float
    p_span: float
    r_span: float
    offset_span: float
    rotation: float
    spec: GripperSpec

    @classmethod
    def from_config(cls, env_cfg: dict[str, Any], spec: GripperSpec | None = None
                    ) -> ActionMap:
        """Build from the ``env`` section of config/learn.yaml and the gripper ranges."""
        pr = env_cfg["prior"]
        rot = float(env_cfg["grasp_rotation"])
        if not 0 < rot <= np.pi:
            raise ValueError(f"need 0 < grasp_rotation <= pi rad, got {rot}")
        vals = [float(pr[k]) for k in ("p_scale", "p_span", "r_span", "offset_span")]
        if min(vals) < 0 or vals[0] <= 0:
            raise ValueError(f"prior spans must be >= 0 and p_scale > 0, got {vals}")
        return cls(*vals, rot, spec or default_spec())

    def to_physical(self, action: np.ndarray, support: np.ndarray) -> np.ndarray:
        """Clip ``action`` (6,) to [-1, 1]; return (p1, p2, r, gx, gy, gtheta) with the grasp
        pose in {C} (m, rad), sized by the silhouette ``support`` (SUPPORT_ANGLES,) in {C}."""
        a = np.clip(np.asarray(action, dtype=float), -1.0, 1.0)
        th = self.rotation * a[5]
        h = support_at(support, th + np.array([0.0, np.pi, np.pi / 2, -np.pi / 2]))
        length, width = h[0] + h[1], h[2] + h[3]
        mx, my = (h[0] - h[1]) / 2, (h[2] - h[3]) / 2
        rng = self.spec.ranges
        p1 = np.clip(length * (self.p_scale + self.p_span * a[0]), *rng["p1"])
        p2 = np.clip(length * (self.p_scale + self.p_span * a[1]), *rng["p2"])
        r = np.clip(self.r_span * length * a[2], *rng["r"])
        ox = mx + self.offset_span * length * a[3]
        oy = my + self.offset_span * width * a[4]
        c, s = np.cos(th), np.sin(th)
        return np.array([p1, p2, r, c * ox - s * oy, s * ox + c * oy, th])

    def to_normalised(self, physical: np.ndarray, support: np.ndarray,
                      near: float = 0.0) -> np.ndarray:
        """The inverse of :meth:`to_physical`, unclipped: the action (6,) giving the physical
        action (p1, p2, r, gx, gy, gtheta) (m, rad; pose in {C}) for ``support``.

        A grasp and the same grasp turned by pi with p1 and p2 swapped are one; the one
        whose theta is nearer ``near`` (normalised, as ``a5``) is returned. Components
        outside [-1, 1] mean that the actor cannot output that grasp.
        """
        p1, p2, r, gx, gy, gt = (float(v) for v in physical)
        th, alt = float(wrap_angle(gt)), float(wrap_angle(gt + np.pi))
        if abs(alt - near * self.rotation) < abs(th - near * self.rotation):
            th, p1, p2 = alt, p2, p1
        h = support_at(support, th + np.array([0.0, np.pi, np.pi / 2, -np.pi / 2]))
        length, width = h[0] + h[1], h[2] + h[3]
        mx, my = (h[0] - h[1]) / 2, (h[2] - h[3]) / 2
        c, s = np.cos(th), np.sin(th)
        ox, oy = c * gx + s * gy, -s * gx + c * gy
        return np.array([(p1 / length - self.p_scale) / self.p_span,
                         (p2 / length - self.p_scale) / self.p_span,
                         r / (self.r_span * length), (ox - mx) / (self.offset_span * length),
                         (oy - my) / (self.offset_span * width), th / self.rotation])


def object_in_grasp(view_pose: np.ndarray, grasp_in_view: np.ndarray) -> np.ndarray:
    """Object pose (x, y, gamma) in {G} from its pose in {V} and the pose of {G} in {V}."""
    x0, y0, g0 = np.asarray(view_pose, dtype=float)
    gx, gy, gt = np.asarray(grasp_in_view, dtype=float)
    xy = P.inverse_transform_points(np.array([x0, y0]), gx, gy, gt)
    return np.array([xy[0], xy[1], wrap_angle(g0 - gt)])


@dataclass(frozen=True)
class Outcome:
    """Result of executing one grasp (analytically or on the rig).

    ``params``: executed (p1, p2, q, r) m; ``pose``: the object's settled (x, y, gamma) in
    {G}; ``collided``: a pin came down on the object's top face (palms fully open);
    ``success``: the execution's criterion (module docstring).
    """

    reward: float
    form_closure: bool
    gqs: float
    collided: bool
    params: GripperParams
    pose: tuple[float, float, float]
    success: bool          # analytic: form closure; physical: all four pins touch


def _descend(poly: np.ndarray, physical: np.ndarray, view_pose: np.ndarray,
             collision_penalty: float, spec: GripperSpec
             ) -> tuple[float, float, float, tuple[float, float, float], Outcome | None]:
    """(p1, p2, r, the object's start pose in {G}, the failed outcome when a pin of the
    open palms (q_max) comes down on the object, else None) of a physical action."""
    p1, p2, r, gx, gy, gt = (float(v) for v in physical)
    pose = tuple(float(v) for v in object_in_grasp(view_pose, (gx, gy, gt)))
    q_open = spec.ranges["q"][1]
    pins = pins_from_params(np.array([p1, p2, q_open, r]))
    depth = spec.pin_radius - P.signed_distance(poly, P.inverse_transform_points(pins, *pose))
    if not np.any(depth > 0):
        return p1, p2, r, pose, None
    return p1, p2, r, pose, Outcome(-collision_penalty - float(depth[depth > 0].sum()),
                                    False, 0.0, True, GripperParams(p1, p2, q_open, r),
                                    pose, False)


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
    p1, p2, r, (x, y, gamma), landed = _descend(poly, physical, view_pose, collision_penalty,
                                                spec)
    if landed is not None:
        return landed
    xs, gs = scorer.settle(p1, p2, r, x, gamma)
    q, ys = scorer.close(p1, p2, r, xs, gs)
    q_min, q_open = spec.ranges["q"]
    if not np.isfinite(q):  # a palm misses: the palms close fully, the object stays put
        q, ys = q_min, y
    params = GripperParams(p1, p2, float(np.clip(q, q_min, q_open)), r)
    ev = scorer.evaluate(params, (float(xs), float(ys), float(gs)))
    return Outcome(float(ev.reward), bool(ev.form_closure), float(ev.gqs), False, params,
                   (float(xs), float(ys), float(gs)), bool(ev.form_closure))


def execute_physical(rig: Any, scorer: Any, poly: np.ndarray, physical: np.ndarray,
                     view_pose: np.ndarray, collision_penalty: float,
                     spec: GripperSpec | None = None) -> Outcome:
    """:func:`execute` with the close simulated: ``rig.close_on`` (a
    :class:`fourpin.sim.disturbance.DisturbanceRig`) closes the palms on the object.

    Where all four pins touch, the reached pose is refined to exact contact
    (``scorer.refine``, local) and scored by Eq. 5 (> 1 for form closure, q*/q otherwise);
    else the reward is Eq. 5's ``-sum l_i`` over the pins that do not touch, their gaps at
    the reached pose and measured q. Success = all four pins touch.
    """
    spec = spec or default_spec()
    p1, p2, r, pose, landed = _descend(poly, physical, view_pose, collision_penalty, spec)
    if landed is not None:
        return landed
    closed = rig.close_on(poly, p1, p2, r, pose)
    q_min, q_open = spec.ranges["q"]
    xp, _, gp = closed.pose
    if all(closed.contacts):
        xs, gs = scorer.refine(p1, p2, r, xp, gp)
        q, ys = scorer.close(p1, p2, r, xs, gs)
        if np.isfinite(q):
            params = GripperParams(p1, p2, float(np.clip(q, q_min, q_open)), r)
            ev = scorer.evaluate(params, (float(xs), float(ys), float(gs)))
            return Outcome(float(ev.reward), bool(ev.form_closure), float(ev.gqs), False,
                           params, (float(xs), float(ys), float(gs)), True)
    params = GripperParams(p1, p2, float(np.clip(closed.q, q_min, q_open)), r)
    _, distances, _, _ = scorer.contacts(params.as_array(), closed.pose)
    gaps = np.where(np.asarray(closed.contacts), 0.0, distances)
    return Outcome(-float(gaps.sum()), False, 0.0, False, params, closed.pose,
                   bool(all(closed.contacts)))


class Execution:
    """Callable ``(scorer, polygon, physical, view_pose, penalty) -> Outcome`` of config
    ``env.execution``: ``analytic`` (default) or ``physical`` (a
    :class:`~fourpin.sim.disturbance.DisturbanceRig`, built on first use)."""

    KINDS = ("analytic", "physical")

    def __init__(self, env_cfg: dict[str, Any], spec: GripperSpec | None = None) -> None:
        self.kind = str(env_cfg.get("execution", "analytic"))
        if self.kind not in self.KINDS:
            raise ValueError(f"env.execution must be one of {self.KINDS}, got {self.kind!r}")
        self.spec = spec or default_spec()
        self._rig: Any = None

    def __call__(self, scorer: Any, poly: np.ndarray, physical: np.ndarray,
                 view_pose: np.ndarray, penalty: float) -> Outcome:
        """Execute ``physical`` on the object at ``view_pose`` (see :func:`execute`)."""
        if self.kind == "analytic":
            return execute(scorer, poly, physical, view_pose, penalty, self.spec)
        if self._rig is None:
            from fourpin.sim.disturbance import DisturbanceRig

            self._rig = DisturbanceRig()
        return execute_physical(self._rig, scorer, poly, physical, view_pose, penalty,
                                self.spec)

    def close(self) -> None:
        """Release the rig's physics client."""
        if self._rig is not None:
            self._rig.close()
            self._rig = None
