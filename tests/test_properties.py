"""Property-based robustness tests of the core (hypothesis).

Random valid and invalid polygons, gripper values and poses go through the core's public
functions: valid input gives results with the documented semantics, invalid input a
ValueError, never another exception. Lengths in metres, angles in radians.
"""

from __future__ import annotations

import functools
import re

import numpy as np
import pytest
import shapely
from hypothesis import HealthCheck, assume, example, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from fourpin import closure, mesh, random_objects, shapes
from fourpin import polygon as P
from fourpin.gqs import GraspScorer
from fourpin.gripper import (
    PARAM_NAMES,
    GripperParams,
    default_spec,
    params_from_pins,
    pins_from_params,
)
from fourpin.planner import plan
from fourpin.vision.camera import CameraModel

# Absurd magnitudes (1e300 m) overflow inside numpy on their way to a clear result.
pytestmark = [pytest.mark.filterwarnings("ignore:overflow encountered:RuntimeWarning"),
              pytest.mark.filterwarnings("ignore:invalid value encountered:RuntimeWarning")]
SPEC = default_spec()
RHO = SPEC.pin_radius
FAST = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
SLOW = settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.too_slow])

finite = st.floats(min_value=-0.2, max_value=0.2, allow_nan=False, allow_infinity=False)
angles = st.floats(min_value=-4 * np.pi, max_value=4 * np.pi, allow_nan=False)
any_float = st.floats(allow_nan=True, allow_infinity=True, width=64)


@st.composite
def star_polygons(draw: st.DrawFn) -> np.ndarray:
    """A simple polygon: vertices at increasing angles about a point, radii 4..30 mm."""
    n = draw(st.integers(3, 16))
    gaps = np.array(draw(st.lists(st.floats(0.2, 1.0), min_size=n, max_size=n)))
    theta = draw(st.floats(0, 2 * np.pi)) + np.cumsum(gaps / gaps.sum() * 2 * np.pi)
    assume(np.max(gaps / gaps.sum()) * 2 * np.pi < 0.9 * np.pi)
    r = np.array(draw(st.lists(st.floats(0.004, 0.030), min_size=n, max_size=n)))
    centre = np.array([draw(st.floats(-0.01, 0.01)), draw(st.floats(-0.01, 0.01))])
    v = centre + np.stack([r * np.cos(theta), r * np.sin(theta)], axis=1)
    return v if draw(st.booleans()) else v[::-1]


def in_range(name: str) -> st.SearchStrategy[float]:
    """Floats inside the configured range of a gripper parameter (m)."""
    lo, hi = SPEC.ranges[name]
    return st.floats(lo, hi, allow_nan=False)


params_in_range = st.tuples(*(in_range(n) for n in PARAM_NAMES)).map(np.array)


def _check_valid_polygon(v: np.ndarray) -> None:
    """What as_polygon promises about its output."""
    assert v.ndim == 2 and v.shape[1] == 2 and len(v) >= 3 and v.dtype == np.float64
    assert np.isfinite(v).all()
    assert P.area(v) > 0                                    # counter-clockwise
    ring = shapely.LinearRing(v)
    assert ring.is_simple
    assert P.span_orientations(v).size > 0                 # fits the grasp window


def _check_polygon_error(v: object, message: str) -> None:
    """An as_polygon refusal of ``v`` names the polygon and what is wrong with it: too many
    vertices, the shape it got, the first vertex that is not finite, too few vertices, or
    one of the documented reasons, with vertex indices that exist in ``v``."""
    assert message.startswith("polygon "), message
    a = np.asarray(v, dtype=float)
    if a.ndim and len(a) > P.max_vertices():                # checked first, in O(1)
        assert f"has {len(a)} vertices, more than max_vertices" in message, message
        return
    if a.ndim != 2 or a.shape[1] != 2:
        assert f"got {a.shape}" in message, message
        return
    bad = np.flatnonzero(~np.isfinite(a).all(axis=1))
    if bad.size:
        assert f"vertex {bad[0]} is not finite: {a[bad[0]].tolist()}" in message, message
    elif len(a) < 3:
        assert f"at least 3 vertices, got {len(a)}" in message, message
    else:
        reasons = ("zero area", "spike at vertex", "not simple", "too large", "too small",
                   "larger than the gripper can span")
        assert any(r in message for r in reasons), message
        for k in re.findall(r"(?:vertex|vertices|edges) (\d+)", message):
            assert int(k) < len(a), message                 # an index into the input


# -- polygon validation -------------------------------------------------------------------
@FAST
@given(star_polygons())
def test_valid_polygons_accepted_ccw_same_region(v: np.ndarray) -> None:
    out = P.as_polygon(v)
    _check_valid_polygon(out)
    a, b = shapely.Polygon(v), shapely.Polygon(out)
    assert abs(P.area(out)) == pytest.approx(a.area, rel=1e-9)
    assert a.symmetric_difference(b).area < 1e-12
    np.testing.assert_array_equal(P.as_polygon(out), out)  # idempotent


@FAST
@given(st.one_of(
    hnp.arrays(np.float64, st.tuples(st.integers(0, 8), st.just(2)), elements=any_float),
    hnp.arrays(np.float64, st.tuples(st.integers(0, 8), st.just(2)),
               elements=st.floats(-0.06, 0.06)),
    hnp.arrays(np.float64, hnp.array_shapes(min_dims=1, max_dims=3, max_side=5),
               elements=st.floats(-1, 1)),
))
def test_arbitrary_arrays_valid_or_value_error(v: np.ndarray) -> None:
    try:
        out = P.as_polygon(v)
    except ValueError as e:
        _check_polygon_error(v, str(e))
        return
    _check_valid_polygon(out)


@FAST
@given(star_polygons(), st.integers(0, 15), st.sampled_from(["nan", "inf", "dup", "scale"]))
def test_corrupted_polygons_refused_clearly(v: np.ndarray, k: int, how: str) -> None:
    v = v.copy()
    k %= len(v)
    if how == "nan":
        v[k, k % 2] = np.nan
        match = "not finite"
    elif how == "inf":
        v[k, 0] = -np.inf
        match = "not finite"
    elif how == "dup":                                      # a bow-tie: swap two vertices
        assume(len(v) >= 4)
        j = (k + 2) % len(v)
        v[[k, j]] = v[[j, k]]
        try:
            P.as_polygon(v)
        except ValueError as e:
            assert "simple" in str(e) or "spike" in str(e) or "zero area" in str(e)
        return
    else:                                                   # millimetres instead of metres
        v = v * 1000.0
        match = "larger than the gripper can span"
    with pytest.raises(ValueError, match=match):
        P.as_polygon(v)


@FAST
@given(st.one_of(
    st.fixed_dictionaries({"vertices": st.lists(st.lists(any_float, max_size=3), max_size=6)}),
    st.fixed_dictionaries({"vertices": st.one_of(st.none(), st.text(max_size=5),
                                                 st.integers())}),
    st.dictionaries(st.text(max_size=5), st.integers(), max_size=3),
))
def test_from_json_valid_or_value_error(obj: dict) -> None:
    try:
        out = P.from_json(obj)
    except ValueError as e:
        if "vertices" not in obj:
            assert str(e).startswith('polygon JSON must be an object {"vertices"'), str(e)
            return
        try:
            v = np.asarray(obj["vertices"], dtype=float)
        except (TypeError, ValueError):
            assert str(e).startswith("polygon 'vertices' is not a list of [x, y] numbers"), e
            return
        _check_polygon_error(v, str(e))
        return
    _check_valid_polygon(out)


# -- geometry -----------------------------------------------------------------------------
@FAST
@given(star_polygons(), hnp.arrays(np.float64, st.tuples(st.integers(1, 12), st.just(2)),
                                   elements=st.floats(-0.05, 0.05)))
def test_signed_distance_matches_shapely(v: np.ndarray, pts: np.ndarray) -> None:
    poly = P.as_polygon(v)
    sd = P.signed_distance(poly, pts)
    sp = shapely.Polygon(poly)
    ref = np.array([sp.exterior.distance(shapely.Point(p)) for p in pts])
    np.testing.assert_allclose(np.abs(sd), ref, atol=1e-12)
    clear = ref > 1e-9                                      # sign is only defined off the boundary
    inside = np.array([sp.contains(shapely.Point(p)) for p in pts])
    np.testing.assert_array_equal(sd[clear] < 0, inside[clear])


@FAST
@given(hnp.arrays(np.float64, st.tuples(st.integers(1, 6), st.just(2)), elements=finite),
       finite, finite, angles)
def test_transform_round_trip(pts: np.ndarray, x: float, y: float, g: float) -> None:
    back = P.inverse_transform_points(P.transform(pts, x, y, g), x, y, g)
    np.testing.assert_allclose(back, pts, atol=1e-12)
    moved = P.transform(pts, x, y, g)                       # a rigid motion keeps distances
    np.testing.assert_allclose(np.linalg.norm(moved - moved[:1], axis=1),
                               np.linalg.norm(pts - pts[:1], axis=1), atol=1e-12)


@FAST
@given(star_polygons())
def test_convex_pieces_tile_the_polygon(v: np.ndarray) -> None:
    poly = P.as_polygon(v)
    pieces = mesh.convex_pieces(poly)
    areas = [abs(P.area(p)) for p in pieces]
    assert sum(areas) == pytest.approx(P.area(poly), rel=1e-9)
    union = shapely.union_all([shapely.Polygon(p) for p in pieces])
    assert union.symmetric_difference(shapely.Polygon(poly)).area < 1e-10
    for p in pieces:
        hull = shapely.Polygon(p).convex_hull
        assert hull.area == pytest.approx(abs(P.area(p)), rel=1e-9, abs=1e-15)


# -- gripper parameters -------------------------------------------------------------------
@FAST
@given(st.tuples(*([st.one_of(any_float, st.floats(-0.1, 0.15))] * 4)))
def test_gripper_validate_accepts_exactly_the_ranges(values: tuple[float, ...]) -> None:
    ok = all(np.isfinite(v) and SPEC.ranges[n][0] - 1e-9 <= v <= SPEC.ranges[n][1] + 1e-9
             for n, v in zip(PARAM_NAMES, values, strict=True))
    if ok:
        GripperParams(*values).validate()
    else:
        with pytest.raises(ValueError, match="gripper parameter"):
            GripperParams(*values).validate()


@FAST
@given(params_in_range)
def test_pins_params_round_trip(params: np.ndarray) -> None:
    pins = pins_from_params(params)
    np.testing.assert_allclose(params_from_pins(pins), params, atol=1e-15)
    p1, p2, q, r = params
    assert np.linalg.norm(pins[1] - pins[0]) == pytest.approx(p1)
    assert np.linalg.norm(pins[3] - pins[2]) == pytest.approx(p2)
    assert pins[0, 1] - pins[2, 1] == pytest.approx(q)


@FAST
@given(st.one_of(hnp.arrays(np.float64, (4, 2), elements=st.floats(-0.1, 0.1)),
                 hnp.arrays(np.float64, hnp.array_shapes(max_dims=3, max_side=5),
                            elements=st.floats(-0.1, 0.1))))
def test_params_from_arbitrary_pins_valid_or_value_error(pins: np.ndarray) -> None:
    try:
        params = params_from_pins(pins)
    except ValueError as e:
        message = str(e)
        assert message.startswith(("pins ", "pin layout ")), message
        if pins.shape[-2:] != (4, 2):
            assert f"got {pins.shape}" in message, message
        elif "palm lines" in message:                       # the y of the pin pairs
            y = pins[..., 1]
            assert not (np.allclose(y[..., 0], y[..., 1], rtol=0, atol=1e-9)
                        and np.allclose(y[..., 2], y[..., 3], rtol=0, atol=1e-9)
                        and np.allclose(y[..., 0], -y[..., 2], rtol=0, atol=1e-9)), message
        elif "out of order" in message:                     # names the pins and the rule
            assert "x(f1) <= x(f2)" in message and "x(f3) <= x(f4)" in message
            x = pins[..., 0]
            assert ((x[..., 1] < x[..., 0] - 1e-9) | (x[..., 3] < x[..., 2] - 1e-9)).any()
        else:
            assert "not centred on the gripper frame origin" in message, message
            assert (np.abs(pins[..., 0].mean(axis=-1)) > 1e-9).any(), message
        return
    np.testing.assert_allclose(pins_from_params(params), pins, atol=1e-8)


# -- GQS (Eq. 5) ----------------------------------------------------------------------------
@functools.cache
def _scorer(index: int) -> GraspScorer:
    """Scorers of a few paper shapes and held-out random objects, built once."""
    polys = [shapes.get("H"), shapes.get("star"), shapes.get("cube"),
             *random_objects.test_set(3)]
    return GraspScorer(polys[index])


def _check_reward_semantics(sc: GraspScorer, params: np.ndarray,
                            pose: tuple[float, float, float]) -> bool:
    """Eq. 5's documented semantics for one evaluation; True when all pins touched."""
    ev = sc.evaluate(params, pose)
    assert np.isfinite([ev.reward, ev.gqs]).all()
    assert ev.on_contour.shape == (4,) and ev.distances.shape == (4,)
    # the pins are the gripper's pins seen from the object
    pins = P.inverse_transform_points(pins_from_params(params), *pose)
    np.testing.assert_allclose(ev.pins, pins, atol=1e-12)
    # l_i = | d_i - rho | against shapely, 0 on the contour
    sp = shapely.Polygon(sc.polygon)
    d = np.array([sp.exterior.distance(shapely.Point(p)) * (-1 if sp.contains(shapely.Point(p))
                                                             else 1) for p in pins])
    gap = np.abs(d - RHO)
    np.testing.assert_array_equal(ev.on_contour, gap <= sc.contact_tol)
    np.testing.assert_allclose(ev.distances, np.where(ev.on_contour, 0.0, gap), atol=1e-12)
    assert (ev.reward <= 0) == (not ev.on_contour.all())
    if not ev.on_contour.all():
        assert ev.reward == pytest.approx(-ev.distances.sum(), abs=1e-15)
        assert ev.gqs == 0.0 and not ev.form_closure
        return False
    assert ev.reward == ev.gqs
    assert 0.0 < ev.gqs <= 2.0 + 1e-12
    assert ev.form_closure == (ev.gqs > 1.0)
    return True


@FAST
@given(st.integers(0, 5), params_in_range, st.floats(-0.03, 0.03), st.floats(-0.03, 0.03),
       angles)
def test_gqs_random_poses_reward_semantics(k: int, params: np.ndarray, x: float, y: float,
                                           g: float) -> None:
    _check_reward_semantics(_scorer(k), params, (x, y, g))


@FAST
@given(st.integers(0, 5), in_range("p1"), in_range("p2"), in_range("r"),
       st.floats(-0.02, 0.02), angles)
def test_gqs_closed_and_settled_grasps_reward_semantics(k: int, p1: float, p2: float,
                                                        r: float, x: float, g: float) -> None:
    # Closing and settling put pins on the contour, exercising the f_GQS branch too.
    sc = _scorer(k)
    xs, gs = sc.settle(p1, p2, r, x, g)
    for xx, gg in ((x, g), (xs, gs)):
        q, y = sc.close(p1, p2, r, xx, gg)
        assume(np.isfinite(q) and SPEC.ranges["q"][0] <= q <= SPEC.ranges["q"][1])
        _check_reward_semantics(sc, np.array([p1, p2, q, r]), (xx, y, gg))


@FAST
@given(st.integers(0, 5), hnp.arrays(np.float64, (7,), elements=finite), st.integers(0, 6),
       st.sampled_from([np.nan, np.inf, -np.inf]))
def test_gqs_non_finite_input_value_error(k: int, values: np.ndarray, i: int,
                                          bad: float) -> None:
    values[i] = bad
    with pytest.raises(ValueError, match="finite"):
        _scorer(k).evaluate(values[:4], tuple(values[4:]))


@FAST
@given(st.integers(0, 5), params_in_range,
       st.tuples(*[st.floats(allow_nan=False, allow_infinity=False)] * 3))
def test_gqs_any_finite_pose_finite_reward_or_value_error(k: int, params: np.ndarray,
                                                         pose: tuple[float, ...]) -> None:
    # Far-away (but finite) poses must not give an infinite reward.
    try:
        _check_reward_semantics(_scorer(k), params, pose)
    except ValueError as e:
        assert "too far" in str(e)


@FAST
@given(hnp.arrays(np.float64, st.tuples(st.integers(0, 6), st.just(2)), elements=any_float))
@example(np.array([[0.0, 0.0], [1.0, -8.98846567e307], [-1.0, 1.0], [3.0, 1.0]]))  # hull: a line
def test_scorer_valid_or_value_error(v: np.ndarray) -> None:
    try:
        sc = GraspScorer(v)
    except ValueError as e:
        _check_polygon_error(v, str(e))
        return
    _check_valid_polygon(sc.polygon)


# -- closure ------------------------------------------------------------------------------
@FAST
@given(hnp.arrays(np.float64, (4, 2), elements=st.floats(-0.03, 0.03)),
       hnp.arrays(np.float64, (4,), elements=st.floats(0, 2 * np.pi)))
def test_closure_closed_form_agrees_with_trinkle_lp(points: np.ndarray,
                                                    phi: np.ndarray) -> None:
    normals = np.stack([np.cos(phi), np.sin(phi)], axis=1)
    g = closure.wrench_matrix(points, normals)
    exact, lp = float(closure.closure_margin_exact(g)), closure.lp_margin(g)
    assume(abs(exact) > 1e-4 and abs(lp) > 1e-4)           # away from the decision boundary
    assert (exact > 0) == (lp > 0)
    assert closure.is_form_closure(points, normals) == closure.is_form_closure(
        points, normals, method="lp")
    if exact > 0:
        assert lp == pytest.approx(exact, rel=1e-5)


# -- planner ------------------------------------------------------------------------------
@SLOW
@given(st.integers(0, 10**6 - 1))
def test_planner_output_pins_touch_in_closure(seed: int) -> None:
    poly = random_objects.generate(seed)
    grasp = plan(poly)
    if grasp is None:
        return
    grasp.params.validate()
    sc = GraspScorer(poly)
    ev = sc.evaluate(grasp.params, grasp.pose)
    assert ev.on_contour.all() and ev.form_closure and grasp.form_closure
    sp = shapely.Polygon(poly)
    gaps = [sp.exterior.distance(shapely.Point(p)) - RHO for p in grasp.pins]
    np.testing.assert_allclose(gaps, 0.0, atol=sc.contact_tol)
    assert not any(sp.contains(shapely.Point(p)) for p in grasp.pins)
    np.testing.assert_allclose(grasp.pins, ev.pins, atol=1e-12)
    assert 1.0 < grasp.gqs <= 2.0 + 1e-12 and grasp.planning_time_s > 0
    j = grasp.to_json()
    assert set(j) == {"p1", "p2", "q", "r", "pose", "pins", "pin_radius", "gqs",
                      "form_closure", "planning_time_s"}
    assert set(j["pose"]) == {"x", "y", "gamma"} and len(j["pins"]) == 4


@SLOW
@given(st.integers(0, 10**7))
def test_random_objects_deterministic_and_valid(seed: int) -> None:
    a, b = random_objects.generate(seed), random_objects.generate(seed)
    np.testing.assert_array_equal(a, b)
    _check_valid_polygon(a)
    np.testing.assert_allclose(P.centroid(a), 0.0, atol=1e-9)


# -- camera -------------------------------------------------------------------------------
@FAST
@given(hnp.arrays(np.float64, st.tuples(st.integers(1, 8), st.just(2)),
                  elements=st.floats(-0.05, 0.05)))
def test_camera_project_unproject_round_trip(xy: np.ndarray) -> None:
    cam = CameraModel.from_config()
    pts = np.column_stack([xy, np.full(len(xy), cam.view_distance)])
    back = cam.unproject(cam.project(pts))
    np.testing.assert_allclose(np.asarray(back)[..., :2], xy, atol=1e-12)
