"""Tests of fourpin.planner: every paper shape and >= 97 of the 100 held-out random objects
get a grasp that touches and is form closure by an independent (shapely + LP) check."""

import numpy as np
import pytest
import shapely

from fourpin import polygon as P
from fourpin import random_objects, shapes
from fourpin.closure import form_closure_lp
from fourpin.gqs import GraspScorer
from fourpin.gripper import default_spec, pins_from_params
from fourpin.planner import plan

SPEC = default_spec()
RHO = SPEC.pin_radius


def independent_check(poly: np.ndarray, grasp) -> tuple[bool, str]:
    """Shapely gaps (< 0.1 mm, no penetration), Trinkle's LP on shapely's contacts, and
    a perturbation test: every small rigid motion makes some pin penetrate."""
    pins = pins_from_params(grasp.params.as_array())
    x, y, g = grasp.pose
    obj = shapely.Polygon(P.transform(poly, x, y, g))
    pts = shapely.points(pins)
    d = shapely.distance(obj.exterior, pts)
    gaps = np.where(shapely.contains(obj, pts), -d, d) - RHO
    if np.abs(gaps).max() >= 1e-4 or gaps.min() < -1e-6:
        return False, f"gaps {gaps}"
    near = np.array([np.asarray(shapely.shortest_line(obj.exterior, p).coords[0]) for p in pts])
    if not form_closure_lp(near, near - pins):
        return False, "LP says no form closure"
    rng = np.random.default_rng(0)
    dirs = rng.normal(size=(200, 3))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    eps, length = 5e-5, 0.02
    moved = [shapely.Polygon(P.transform(poly, x + eps * a, y + eps * b, g + eps * c / length))
             for a, b, c in dirs]
    moved = np.array(moved)[:, None]
    dist = shapely.distance(shapely.get_exterior_ring(moved), pts[None, :])
    sd = np.where(shapely.contains(moved, pts[None, :]), -dist, dist)
    penetration = (RHO - sd).max(axis=1)
    if penetration.min() <= 1e-9:
        return False, f"a motion escapes (penetration {penetration.min():.2e} m)"
    return True, ""


def _check_planned(poly: np.ndarray) -> tuple[bool, str]:
    grasp = plan(poly)
    if grasp is None:
        return False, "no grasp"
    ok, why = independent_check(poly, grasp)
    if not ok:
        return ok, why
    lo = {k: v[0] for k, v in SPEC.ranges.items()}
    hi = {k: v[1] for k, v in SPEC.ranges.items()}
    p = grasp.params
    for k in ("p1", "p2", "q", "r"):
        if not lo[k] - 1e-12 <= getattr(p, k) <= hi[k] + 1e-12:
            return False, f"{k} out of range"
    if not (grasp.form_closure and grasp.gqs > 1):
        return False, "planner's own verdict"
    pins = P.inverse_transform_points(pins_from_params(p.as_array()), *grasp.pose)
    np.testing.assert_allclose(grasp.pins, pins, atol=1e-12)
    return True, ""


@pytest.mark.parametrize("name", shapes.NAMES)
def test_paper_shapes_get_verified_form_closure(name):
    ok, why = _check_planned(shapes.get(name))
    assert ok, why


@pytest.mark.slow
def test_held_out_random_objects():
    results = [_check_planned(poly) for poly in random_objects.test_set()]
    failures = [(i, why) for i, (ok, why) in enumerate(results) if not ok]
    assert len(failures) <= 3, failures


def test_disc_has_no_form_closure_grasp():
    th = np.linspace(0, 2 * np.pi, 96, endpoint=False)
    assert plan(0.03 * np.c_[np.cos(th), np.sin(th)]) is None


def test_independent_check_rejects_a_non_closure_grasp():
    """A grasp of the square face-on is refused by the independent check."""
    from fourpin.gripper import GripperParams
    from fourpin.planner import PlannedGrasp
    poly = shapes.get("cube")
    params = GripperParams(0.03, 0.03, 0.040 + 2 * RHO, 0.0)
    fake = PlannedGrasp(params, (0.0, 0.0, 0.0), np.zeros((4, 2)), 0.5, False, 0.0, 0.0, RHO)
    ok, why = independent_check(poly, fake)
    assert not ok and "LP" in why


def test_plan_json_and_scorer_reuse():
    poly = shapes.get("cross")
    sc = GraspScorer(poly)
    g = plan(poly, scorer=sc)
    js = g.to_json()
    assert set(js) == {"p1", "p2", "q", "r", "pose", "pins", "pin_radius", "gqs",
                       "form_closure", "planning_time_s"}
    assert set(js["pose"]) == {"x", "y", "gamma"} and len(js["pins"]) == 4
    assert js["pin_radius"] == RHO and js["form_closure"] is True
    ev = sc.evaluate(g.params, g.pose)
    assert ev.gqs == pytest.approx(g.gqs) and ev.form_closure


def test_aim_reaches_a_verified_valley_bottom_of_the_given_settings():
    """aim: the planner's verification on given (p1, p2, r) only, e.g. a policy's proposals."""
    from fourpin.planner import aim

    for poly in (shapes.get("H"), *random_objects.test_set(3)):
        g = plan(poly)
        p = g.params
        near = np.array([[p.p1 * 1.05, p.p2 * 0.95, p.r], [p.p2, p.p1, -p.r]])  # + its twin
        a = aim(poly, near)
        assert a is not None and a.form_closure and np.isnan(a.gqs)
        assert (a.params.p1, a.params.p2, a.params.r) in {tuple(s) for s in near}
        assert a.depth >= 0.0002
        ok, why = independent_check(poly, a)
        assert ok, why


def test_aim_finds_nothing_where_the_settings_have_no_closure():
    from fourpin.planner import aim

    th = np.linspace(0, 2 * np.pi, 96, endpoint=False)
    assert aim(0.03 * np.c_[np.cos(th), np.sin(th)], np.array([[0.03, 0.03, 0.0]])) is None
    # two pins per palm wider than the square: the palms close on its edges only
    assert aim(shapes.get("cube"), np.array([[0.08, 0.08, 0.0]])) is None


def _wedged_bar() -> tuple[np.ndarray, np.ndarray]:
    """A 45 mm bar 11.06 mm wide, and a setting whose pin pairs leave an 11.0 mm gap: each
    end rests on the two pins of a palm by 0.03 mm a side, an analytic valley 2.3 mm deep."""
    w, length = 0.01106, 0.045
    bar = np.array([[-length / 2, -w / 2], [length / 2, -w / 2], [length / 2, w / 2],
                    [-length / 2, w / 2]])
    return bar, np.array([[0.011 + 2 * RHO, 0.011 + 2 * RHO, 0.0]])


def test_aim_rejects_a_valley_that_thinner_pins_slip_through(monkeypatch):
    """The robustness test: a valley must survive pins robust_margin thinner."""
    from fourpin import config
    from fourpin.planner import aim

    bar, wedge = _wedged_bar()
    cfg = config.load("planner")["planner"]
    assert cfg["robust_margin"] >= 0.0001
    assert aim(bar, wedge) is None
    monkeypatch.setitem(cfg, "robust_margin", 0.0)        # the test off: the wedge is found
    g = aim(bar, wedge)
    assert g is not None and g.depth > 0.002 and g.pose[2] == pytest.approx(np.pi / 2)
    # the planner's own grasp of the bar survives the test (it is the one it returns)
    monkeypatch.setitem(cfg, "robust_margin", 0.0002)
    ok, why = independent_check(bar, plan(bar))
    assert ok, why


def test_thinned_scorer_keeps_the_polygon_and_thins_the_pins():
    poly = shapes.get("H")
    sc = GraspScorer(poly)
    thin = sc.thinned(0.0002)
    assert thin is sc.thinned(0.0002)                     # built once
    assert thin.spec.pin_radius == pytest.approx(RHO - 0.0002) and sc.spec.pin_radius == RHO
    np.testing.assert_array_equal(thin.polygon, sc.polygon)
    g = plan(poly)
    q_fat = sc.close(g.params.p1, g.params.p2, g.params.r, g.pose[0], g.pose[2])[0]
    q_thin = thin.close(g.params.p1, g.params.p2, g.params.r, g.pose[0], g.pose[2])[0]
    # each palm closes 0.2 mm / cos(the contact normal's angle to y) further
    assert 0.0004 - 1e-9 <= q_fat - q_thin < 0.002
    # exact envelopes only: a region of it is a clear error, not a missing attribute
    with pytest.raises(ValueError, match="no tables"):
        thin.region(g.params.p1, g.params.p2, g.params.r)
