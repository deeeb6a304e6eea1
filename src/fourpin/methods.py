"""The grasp methods, view image in, plan out: the plan step of the grasp sequence.

One :class:`GraspMethod` is what ``fourpin table2`` and grasp_node call at step 3 of
:class:`fourpin.sequence.GraspSequence`:

- ``planner``: the synthetic planner (:func:`fourpin.planner.plan`) on the cross-section
  recovered from the image (:func:`fourpin.vision.contour.polygon_from_image`); grasp_node
  hands in its ``plan_grasp`` service instead of the in-process call;
- ``policy``: the learned method, VAE+PPO proposals aimed at their valleys' bottoms
  (:meth:`fourpin.learn.policy.GraspPolicy.plan`);
- ``plain_policy``: the VAE+PPO action alone, as in the paper.

A re-grasp (``attempt`` > 0) of a policy sees the object in a turned canonical frame
(``REGRASP_TURNS``), as the same view would give the same failed grasp again; the planner
plans the same way again.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import numpy as np

from fourpin.planar import inverse
from fourpin.sequence import Plan
from fourpin.vision.camera import CameraModel

METHODS = ("planner", "policy", "plain_policy")
POLICY_METHODS = ("policy", "plain_policy")
# rad, turn of the policy's canonical frame per attempt: a re-grasp of the same view
# repeats a failed close (measured on the rig: 600 unseen objects, 86.0 % in one close,
# 92.5 % in two with the turned view, 94.5 % in three)
REGRASP_TURNS = (0.0, np.pi, 0.1)


def plan_polygon(poly: np.ndarray) -> Plan | None:
    """The synthetic planner's plan of ``poly`` (m; the pose is that of the polygon's frame
    in {G}; the time is the planner's call), or None when it finds none."""
    from fourpin.planner import plan

    t0 = time.perf_counter()
    g = plan(poly)
    dt = time.perf_counter() - t0
    return None if g is None else Plan(params=g.params, pose=g.pose, planning_time_s=dt,
                                       source="planner", depth=g.depth)


class GraspMethod:
    """A method of :data:`METHODS` as the sequence's ``plan(rgb, attempt)`` callable."""

    def __init__(self, method: str, policy: Any = None, camera: CameraModel | None = None,
                 planner: Callable[[np.ndarray], Plan | None] = plan_polygon) -> None:
        """``policy``: a loaded :class:`fourpin.learn.policy.GraspPolicy` (needed by the
        policy methods); ``camera``: the view image's intrinsics (default from config);
        ``planner(polygon)``: how the planner method plans a recovered cross-section."""
        if method not in METHODS:
            raise ValueError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
        if method in POLICY_METHODS and policy is None:
            raise ValueError(f"method {method!r} needs a loaded policy")
        self.method, self.policy, self.planner = method, policy, planner
        self.camera = camera or CameraModel.from_config()

    def __call__(self, rgb: np.ndarray, attempt: int = 0) -> Plan | None:
        """The plan for the view image ``rgb`` (H, W, 3) uint8 (:data:`fourpin.sequence.Plan`:
        the pose is that of the view frame in {G}), or None."""
        if self.method == "planner":
            from fourpin.vision.contour import polygon_from_image

            return self.planner(polygon_from_image(rgb, self.camera))
        g = self.policy.plan(rgb, REGRASP_TURNS[attempt % len(REGRASP_TURNS)],
                             aim=self.method == "policy")
        return Plan(params=g.params, pose=inverse(g.grasp_in_view),
                    planning_time_s=float(g.planning_time_s), source=g.source, depth=g.depth)
