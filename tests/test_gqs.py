"""Tests of fourpin.gqs: Eq. 5 reward, f_GQS ordering, closing, settling, caching."""

import numpy as np
import pytest
import shapely

from fourpin import polygon as P
from fourpin import shapes
from fourpin.gqs import GraspScorer
from fourpin.gripper import GripperParams, default_spec, pins_from_params

RHO = default_spec().pin_radius


@pytest.fixture(scope="module")
def cube():
    return GraspScorer(shapes.get("cube"))


def _diamond_grasp(sc):
    """The cube's global valley for pins at +-15 mm: the 45-degree diamond."""
    p1, p2, r = 0.03, 0.03, 0.0
    x, g = sc.refine(p1, p2, r, 0.0, np.pi / 4)
    q, y = sc.close(p1, p2, r, x, g)
    return np.array([p1, p2, q, r]), (x, y, g)


def _shapely_gaps(poly, params, pose):
    pins = pins_from_params(params)
    obj = shapely.Polygon(P.transform(poly, *pose))
    out = []
    for f in pins:
        pt = shapely.Point(f)
        d = obj.exterior.distance(pt)
        out.append(abs((-d if obj.contains(pt) else d) - RHO))
    return np.array(out)


def test_global_valley_is_form_closure_scored_two(cube):
    params, pose = _diamond_grasp(cube)
    ev = cube.evaluate(params, pose)
    assert ev.on_contour.all() and ev.form_closure
    assert ev.gqs == pytest.approx(2.0) and ev.reward == ev.gqs
    np.testing.assert_array_equal(ev.distances, 0.0)
    assert np.abs(_shapely_gaps(cube.polygon, params, pose)).max() < 1e-6


def test_pin_moved_off_the_contour_lowers_the_reward_by_its_distance(cube):
    """Move only f1, horizontally by D, away from the diamond's 45-degree edge: its
    distance to the contour is D / sqrt 2 and the reward is exactly minus that.
    (dp1 = D, dr = -D / 2 and the object shifted by D / 4 leave f2, f3, f4 in place.)"""
    params, (x, y, g) = _diamond_grasp(cube)
    pins0 = P.inverse_transform_points(pins_from_params(params), x, y, g)
    for big_d in (1e-4 * 2, 5e-4, 1e-3, 2e-3):
        moved = params + np.array([big_d, 0.0, 0.0, -big_d / 2])
        pose = (x + big_d / 4, y, g)
        ev = cube.evaluate(moved, pose)
        pins = P.inverse_transform_points(pins_from_params(moved), *pose)
        np.testing.assert_allclose(pins[1:], pins0[1:], atol=1e-12)
        np.testing.assert_array_equal(ev.on_contour, [False, True, True, True])
        assert ev.distances[0] == pytest.approx(big_d / np.sqrt(2), abs=1e-9)
        assert ev.reward == pytest.approx(-big_d / np.sqrt(2), abs=1e-9)
        assert not ev.form_closure and ev.gqs == 0.0


def test_off_contour_reward_is_minus_the_sum_of_independent_distances():
    poly = shapes.get("star")
    sc = GraspScorer(poly)
    rng = np.random.default_rng(5)
    lo, hi = default_spec().low_high()
    for _ in range(40):
        params = rng.uniform(lo, hi)
        pose = (rng.uniform(-0.01, 0.01), rng.uniform(-0.01, 0.01), rng.uniform(0, 6.3))
        ev = sc.evaluate(params, pose)
        ref = _shapely_gaps(poly, params, pose)
        off = ref > sc.contact_tol + 1e-7
        assert not ev.on_contour[off].any()
        assert ev.reward == pytest.approx(-ref[~ev.on_contour].sum(), abs=1e-7)
        assert ev.reward < 0


def test_non_closure_contacts_score_q_star_over_q(cube):
    """The square face-on between the palms: four contacts, no closure: f = q*/q."""
    params = np.array([0.03, 0.03, 0.040 + 2 * RHO, 0.0])
    ev = cube.evaluate(params, (0.0, 0.0, 0.0))
    assert ev.on_contour.all() and not ev.form_closure
    q_star = cube.q_star(0.03, 0.03, 0.0)
    assert 0 < ev.gqs <= 1
    assert ev.gqs == pytest.approx(q_star / params[2])
    assert ev.reward == ev.gqs


@pytest.mark.parametrize("name", ["X", "Z", "star", "gear"])
def test_closure_valleys_score_above_one_and_global_highest(name):
    sc = GraspScorer(shapes.get(name))
    seen, best = 0, 0.0
    for p1, p2, r in [(0.01, 0.01, 0.0), (0.017, 0.017, 0.0), (0.024, 0.024, -0.02),
                      (0.01, 0.0205, 0.0)]:
        q_star = sc.q_star(p1, p2, r)
        for v in sc.valleys(p1, p2, r).valleys[:12]:
            x, g = sc.refine(p1, p2, r, v.x, v.gamma)
            q, y = sc.close(p1, p2, r, x, g)
            ev = sc.evaluate(GripperParams(p1, p2, q, r), (x, y, g))
            if not ev.on_contour.all():
                continue
            seen += 1
            assert ev.form_closure == (ev.gqs > 1)
            assert ev.gqs == pytest.approx(float(ev.form_closure) + min(1.0, q_star / q))
            assert ev.gqs <= 2.0 + 1e-12
            best = max(best, ev.gqs)
    assert seen > 0
    assert best == pytest.approx(2.0)          # some setting's global closure valley


def test_settle_reaches_the_valley_bottom(cube):
    rng = np.random.default_rng(6)
    p1, p2, r = 0.03, 0.03, 0.0
    for _ in range(10):
        x0, g0 = rng.uniform(-0.004, 0.004), np.pi / 4 + rng.uniform(-0.25, 0.25)
        q0, _ = cube.close(p1, p2, r, x0, g0)
        x, g = cube.settle(p1, p2, r, x0, g0)
        q, y = cube.close(p1, p2, r, x, g)
        assert q <= q0 + 1e-12
        assert x == pytest.approx(0.0, abs=1e-6)
        assert np.mod(g - np.pi / 4, np.pi / 2) == pytest.approx(0.0, abs=1e-5) or \
            np.mod(g - np.pi / 4, np.pi / 2) == pytest.approx(np.pi / 2, abs=1e-5)
        ev = cube.evaluate(GripperParams(p1, p2, q, r), (x, y, g))
        assert ev.form_closure and ev.gqs == pytest.approx(2.0, abs=1e-6)
    # a start where the palms miss is left where it is
    assert cube.settle(p1, p2, r, 0.3, 0.1) == (0.3, 0.1)


def test_settle_is_a_local_minimum_of_exact_q():
    sc = GraspScorer(shapes.get("gear"))
    rng = np.random.default_rng(8)
    for _ in range(5):
        p1, p2, r = rng.uniform([0.01, 0.01, -0.04], [0.08, 0.08, 0.04])
        x, g = sc.settle(p1, p2, r, rng.uniform(-0.005, 0.005), rng.uniform(0, 6.3))
        q, _ = sc.close(p1, p2, r, x, g)
        if not np.isfinite(q):
            continue
        h = np.array([-1, 0, 1]) * 2e-5
        qn, _ = sc.close(p1, p2, r, x + h[:, None], g + h[None, :] * 10)
        assert np.nanmin(qn) >= q - 1e-7


def test_close_returns_floats_and_arrays(cube):
    q, y = cube.close(0.03, 0.03, 0.0, 0.0, 0.0)
    assert isinstance(q, float) and isinstance(y, float)
    q, y = cube.close(0.03, 0.03, 0.0, np.zeros(3), np.array([0.0, 0.1, 0.2]))
    assert q.shape == (3,) and y.shape == (3,)


def test_cache_and_json(cube):
    assert cube.region(0.03, 0.03, 0.0) is cube.region(0.03, 0.03, 0.0)
    params, pose = _diamond_grasp(cube)
    js = cube.evaluate(params, pose).to_json()
    assert set(js) == {"reward", "gqs", "form_closure", "on_contour", "distances", "pins"}
    assert len(js["pins"]) == 4 and len(js["on_contour"]) == 4
    with pytest.raises(ValueError, match="params"):
        cube.evaluate(np.array([0.03, 0.03, np.nan, 0.0]), pose)
    with pytest.raises(ValueError):
        GraspScorer(np.array([[0, 0], [1, 1], [0, 1], [1, 0.0]]) * 0.01)   # self-intersecting


def test_clear_cache_recomputes_the_same_scores():
    scorer = GraspScorer(shapes.get("cube"))
    params, pose = _diamond_grasp(scorer)
    before, region = scorer.evaluate(params, pose), scorer.region(0.03, 0.03, 0.0)
    scorer.clear_cache()
    assert scorer.region(0.03, 0.03, 0.0) is not region
    assert scorer.evaluate(params, pose).reward == pytest.approx(before.reward, abs=1e-12)
