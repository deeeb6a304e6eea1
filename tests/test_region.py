"""Tests of fourpin.region: silhouette envelopes, exact closing and the grid region."""

import numpy as np
import pytest
import shapely

from fourpin import polygon as P
from fourpin import shapes
from fourpin.gripper import default_spec, pins_from_params
from fourpin.region import Silhouette, pin_abscissae

RHO = default_spec().pin_radius


@pytest.fixture(scope="module")
def sils():
    return {n: Silhouette(shapes.get(n)) for n in ("H", "gear", "star", "cube")}


@pytest.mark.parametrize("name", ["H", "gear", "star", "cube"])
def test_envelopes_match_shapely_dilation(sils, name):
    """Table and exact U/L equal the extent of the buffered polygon on vertical lines
    (within shapely's chord approximation of the arcs)."""
    sil = sils[name]
    poly = shapes.get(name)
    rng = np.random.default_rng(1)
    for _ in range(25):
        gi = int(rng.integers(len(sil.gammas)))
        g = sil.gammas[gi]
        dil = shapely.Polygon(P.transform(poly, 0.0, 0.0, g)).buffer(RHO, quad_segs=128)
        iu = int(rng.integers(sil.upper.shape[1]))
        u = -sil.width + iu * sil.du
        cut = dil.intersection(shapely.LineString([(u, -1.0), (u, 1.0)]))
        if cut.is_empty:
            assert sil.upper[gi, iu] < -1 and sil.lower[gi, iu] > 1
            continue
        _, lo, _, hi = cut.bounds
        assert sil.upper[gi, iu] == pytest.approx(hi, abs=5e-6)
        assert sil.lower[gi, iu] == pytest.approx(lo, abs=5e-6)
        u_off = u + rng.uniform(-0.5, 0.5) * sil.du          # off the grid: exact only
        cut = dil.intersection(shapely.LineString([(u_off, -1.0), (u_off, 1.0)]))
        if not cut.is_empty:
            assert sil.upper_exact(np.array([g]), np.array([[u_off]]))[0, 0] == \
                pytest.approx(cut.bounds[3], abs=5e-6)


def test_lower_is_upper_rotated_by_pi(sils):
    sil = sils["star"]
    g = np.array([0.3, 2.0])
    u = np.array([[-0.01, 0.004], [0.0, 0.02]])
    low = -sil.upper_exact(g + np.pi, -u)
    gi = 17
    assert np.allclose(sil.lower[gi], -sil.upper[(gi + len(sil.gammas) // 2) % len(sil.gammas)]
                       [::-1])
    assert np.all(np.isfinite(low))


@pytest.mark.parametrize("name", ["H", "gear", "star"])
def test_close_touches_without_penetration(sils, name):
    """At any pose where both palms hold, the stopping pin of each palm touches (gap ~ 0)
    and no pin penetrates the object."""
    sil = sils[name]
    poly = shapes.get(name)
    rng = np.random.default_rng(2)
    lo, hi = default_spec().low_high(("p1", "p2", "r"))
    checked = 0
    for _ in range(60):
        p1, p2, r = rng.uniform(lo, hi)
        x, g = rng.uniform(-0.02, 0.02), rng.uniform(0, 2 * np.pi)
        q, y = sil.close(p1, p2, r, x, g)
        if not np.isfinite(q):
            continue
        pins = P.inverse_transform_points(pins_from_params([p1, p2, float(q), r]), x, y, g)
        gap = P.signed_distance(poly, pins) - RHO
        assert gap.min() > -1e-9                            # no penetration
        assert min(gap[0], gap[1]) < 1e-9                   # palm 1 touches
        assert min(gap[2], gap[3]) < 1e-9                   # palm 2 touches
        checked += 1
    assert checked > 20


def test_grid_region_matches_exact_close_on_the_grid(sils):
    sil = sils["gear"]
    for p1, p2, r in [(0.03, 0.03, 0.0), (0.08, 0.01, -0.04), (0.012, 0.07, 0.035)]:
        reg = sil.region(p1, p2, r, 2, 3)
        rng = np.random.default_rng(3)
        i = rng.integers(0, reg.q.shape[0], 500)
        j = rng.integers(0, reg.q.shape[1], 500)
        q_ex = sil.classify(sil.close(p1, p2, r, reg.xs[j], reg.gammas[i])[0])
        fin = np.isfinite(reg.q[i, j])
        assert np.array_equal(fin, np.isfinite(q_ex))
        assert np.abs(reg.q[i, j][fin] - q_ex[fin]).max() < 1e-9
        # the x window has an escaped margin on both sides
        assert np.isnan(reg.q[:, 0]).all() and np.isnan(reg.q[:, -1]).all()


def test_region_interpolates_off_grid_pins(sils):
    """Pin abscissae between table columns: the lerped region is close to exact."""
    sil = sils["cube"]
    p1, p2, r = 0.0301234, 0.0298765, 0.0011111
    reg = sil.region(p1, p2, r, 1, 2)
    q_ex = sil.classify(sil.close(p1, p2, r, reg.xs[None, :], reg.gammas[:, None])[0])
    both = np.isfinite(reg.q) & np.isfinite(q_ex)
    assert both.mean() > 0.5
    assert np.median(np.abs(reg.q[both] - q_ex[both])) < 1e-5


def test_region_is_periodic_and_square_symmetric(sils):
    sil = sils["cube"]
    reg = sil.region(0.03, 0.03, 0.0, 1, 2)
    n = len(reg.gammas)
    # a square looks the same every 90 degrees
    np.testing.assert_allclose(np.roll(reg.q, -n // 4, axis=0), reg.q, atol=1e-9)
    q0, _ = sil.close(0.03, 0.03, 0.0, 0.004, 0.2)
    q1, _ = sil.close(0.03, 0.03, 0.0, 0.004, 0.2 + 2 * np.pi)
    assert q0 == pytest.approx(q1, abs=1e-12)


def test_square_closing_geometry():
    """A 40 mm square at gamma = 0 centred: q = 40 mm + 2 rho; at 45 deg with pins at
    +-15 mm: the pins sit on the diamond's edges, q = 2 (20 sqrt 2 - 15 + rho sqrt 2)."""
    sil = Silhouette(shapes.get("cube"))
    q, y = sil.close(0.03, 0.03, 0.0, 0.0, 0.0)
    assert q == pytest.approx(0.040 + 2 * RHO, abs=1e-12)
    assert y == pytest.approx(0.0, abs=1e-12)
    q, _ = sil.close(0.03, 0.03, 0.0, 0.0, np.pi / 4)
    assert q == pytest.approx(2 * (0.020 * np.sqrt(2) - 0.015 + RHO * np.sqrt(2)), abs=1e-12)
    # far along x the palms miss the object
    q, y = sil.close(0.03, 0.03, 0.0, 0.2, 0.0)
    assert np.isnan(q) and np.isnan(y)


def test_classify_and_cells(sils):
    sil = sils["cube"]
    q_lo, q_hi = default_spec().ranges["q"]
    out = sil.classify(np.array([q_lo / 2, (q_lo + q_hi) / 2, 2 * q_hi]))
    assert np.isnan(out[0]) and np.isfinite(out[1]) and np.isposinf(out[2])
    reg = sil.region(0.03, 0.03, 0.0, 1, 2)
    i, j = reg.cell(reg.xs[5], reg.gammas[7] + 2 * np.pi)
    assert (i, j) == (7, 5)
    best = reg.global_min()
    assert best is not None and best[0] == pytest.approx(np.nanmin(reg.q[reg.valid]))


def test_pin_abscissae_match_pi():
    np.testing.assert_allclose(pin_abscissae(0.02, 0.05, 0.01),
                               pins_from_params([0.02, 0.05, 0.04, 0.01])[:, 0])


def test_bad_input_is_refused():
    with pytest.raises(ValueError, match="even"):
        Silhouette(shapes.get("cube"), gamma_step=2 * np.pi / 7)
    with pytest.raises(ValueError, match="shape"):
        Silhouette(np.zeros((2, 2)))
    with pytest.raises(ValueError, match="stride"):
        Silhouette(shapes.get("cube")).region(0.03, 0.03, 0.0, gamma_stride=7)


def test_random_objects_close_exactly():
    """Held-out random objects: the grid region equals exact closing on the grid, and
    exact closing touches without penetration."""
    from fourpin import random_objects
    rng = np.random.default_rng(11)
    for poly in random_objects.test_set()[:5]:
        sil = Silhouette(poly)
        p1, p2, r = rng.uniform([0.01, 0.01, -0.04], [0.08, 0.08, 0.04])
        reg = sil.region(p1, p2, r, 3, 4)
        q_ex = sil.classify(sil.close(p1, p2, r, reg.xs[None, :], reg.gammas[:, None])[0])
        both = np.isfinite(reg.q) & np.isfinite(q_ex)
        assert np.median(np.abs(reg.q[both] - q_ex[both])) < 2e-5
        i, j = np.nonzero(both)
        k = rng.choice(len(i), size=min(30, len(i)), replace=False)
        x, g = reg.xs[j[k]], reg.gammas[i[k]]
        q, y = sil.close(p1, p2, r, x, g)
        for xx, yy, gg, qq in zip(x, y, g, q, strict=True):
            pins = P.inverse_transform_points(pins_from_params([p1, p2, qq, r]), xx, yy, gg)
            gap = P.signed_distance(poly, pins) - RHO
            assert gap.min() > -1e-9 and min(gap[:2]) < 1e-9 and min(gap[2:]) < 1e-9


def test_swapping_palms_is_a_half_turn(sils):
    """(p2, p1, r) is (p1, p2, r) turned by pi: q'(x, gamma) = q(-x, gamma + pi) (the
    planner sweeps p1 <= p2 only)."""
    sil = sils["star"]
    rng = np.random.default_rng(12)
    x, g = rng.uniform(-0.02, 0.02, 50), rng.uniform(0, 2 * np.pi, 50)
    q1, _ = sil.close(0.02, 0.05, 0.013, x, g)
    q2, _ = sil.close(0.05, 0.02, 0.013, -x, g + np.pi)
    np.testing.assert_allclose(q1, q2, atol=1e-12)
