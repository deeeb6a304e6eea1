"""The grasp methods at the plan step: the planner on the recovered contour, refusals."""

from __future__ import annotations

import numpy as np
import pytest

from fourpin import polygon as P
from fourpin import shapes
from fourpin.gripper import default_spec, pins_from_params
from fourpin.methods import GraspMethod, plan_polygon
from fourpin.sequence import Plan
from fourpin.vision.camera import CameraModel


def test_planner_method_plans_the_cross_section_it_sees() -> None:
    """Image in, the planner's grasp of the recovered outline out (pose of {V} in {G})."""
    cam = CameraModel.from_config()
    poly = shapes.get("cube")
    rgb = cam.render_polygon(poly)
    planned = GraspMethod("planner", camera=cam)(rgb)
    assert isinstance(planned, Plan)
    params, pose, dt, source, depth = planned
    assert (planned.params, planned.pose, planned.planning_time_s, planned.depth) == (
        params, pose, dt, depth)
    assert source == "planner" and dt > 0 and depth > 0
    # its four pins rest on the true outline (the view frame is the object's here)
    pins = P.inverse_transform_points(pins_from_params(params.as_array()), *pose)
    gap = P.signed_distance(poly, pins) - default_spec().pin_radius
    np.testing.assert_allclose(gap, 0.0, atol=1e-3)


def test_plan_polygon_is_none_without_a_closure() -> None:
    """A disc has no form-closure grasp: the planner method answers None."""
    t = np.linspace(0, 2 * np.pi, 64, endpoint=False)
    disc = 0.03 * np.c_[np.cos(t), np.sin(t)]
    assert plan_polygon(disc) is None


@pytest.mark.parametrize("method, match", [("oracle", "method"), ("policy", "policy"),
                                           ("plain_policy", "policy")])
def test_bad_methods_are_refused(method: str, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        GraspMethod(method)
