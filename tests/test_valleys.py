"""Tests of fourpin.valleys: minima, persistence depth on the cylinder, escape, descent."""

import numpy as np
import pytest

from fourpin import shapes
from fourpin.gripper import default_spec
from fourpin.region import Region, Silhouette
from fourpin.valleys import analyse, local_minima

RHO = default_spec().pin_radius


def _region(q: np.ndarray, xs: np.ndarray) -> Region:
    gammas = np.arange(q.shape[0]) * 2 * np.pi / q.shape[0]
    return Region(0.03, 0.03, 0.0, gammas, xs, q, np.zeros_like(q))


def _double_well(n_g: int = 72) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Wells of 0.030 (x = -10 mm) and 0.032 (x = +10 mm), barrier 0.040 at x = 0, plus
    0.01 (1 - cos gamma): turning half a revolution costs 0.02."""
    xs = np.linspace(-0.02, 0.02, 41)
    gam = np.arange(n_g) * 2 * np.pi / n_g
    base = np.where(xs < 0, 0.030 + 0.1 * (xs + 0.01) ** 2, 0.032 + 0.08 * (xs - 0.01) ** 2)
    base[np.abs(xs) < 1e-12] = 0.040
    q = base[None, :] + 0.01 * (1 - np.cos(gam))[:, None]
    return q, xs, gam


def test_double_well_depths_are_saddle_and_winding_levels():
    q, xs, _ = _double_well()
    vm = analyse(_region(q, xs))
    assert len(vm.valleys) == 2
    deep, shallow = vm.valleys
    assert deep.is_global and not shallow.is_global
    assert deep.q == pytest.approx(0.030) and deep.x == pytest.approx(-0.01)
    assert shallow.q == pytest.approx(0.032) and shallow.x == pytest.approx(0.01)
    # the shallow one dies at the barrier 0.040; the global one when it can turn around
    assert shallow.depth == pytest.approx(0.040 - 0.032)
    assert deep.depth == pytest.approx(0.020)
    assert vm.global_valley is deep


def test_escape_to_the_sink_bounds_the_depth():
    q, xs, _ = _double_well()
    q = q.copy()
    q[:, :3] = np.nan                     # the object slides out past x = -18 mm
    q[:, 3] = 0.0305                      # ... over a rim only 0.5 mm above the minimum
    vm = analyse(_region(q, xs))
    deep = next(v for v in vm.valleys if v.x == pytest.approx(-0.01))
    assert deep.depth == pytest.approx(0.0305 - 0.030)


def test_plateau_and_ring_have_no_depth():
    xs = np.linspace(-0.01, 0.01, 21)
    flat = np.full((36, 21), 0.05)
    vm = analyse(_region(flat, xs))
    assert vm.valleys and max(v.depth for v in vm.valleys) == 0.0
    ring = np.tile(0.05 + 10 * xs**2, (36, 1))       # a valley in x, free in gamma
    vm = analyse(_region(ring, xs))
    assert max(v.depth for v in vm.valleys) == pytest.approx(0.0, abs=1e-15)


def test_walls_are_impassable():
    q, xs, _ = _double_well()
    q = q.copy()
    q[:, 20] = np.inf                     # the barrier becomes a wall (q > q_max)
    vm = analyse(_region(q, xs))
    shallow = next(v for v in vm.valleys if v.x == pytest.approx(0.01))
    assert shallow.depth == pytest.approx(0.02)      # only turning around frees it


def test_descend_reaches_the_basin_minimum():
    q, xs, _ = _double_well()
    vm = analyse(_region(q, xs))
    i, j = vm.descend(30, 35)
    assert (i, j) == (0, 30)                          # x = +10 mm, gamma = 0
    i, j = vm.descend(50, 2)
    assert (i, j) == (0, 10)
    q2 = q.copy()
    q2[:, 0] = np.nan
    assert analyse(_region(q2, xs)).descend(3, 0) is None


def test_local_minima_tie_breaking_keeps_one_cell_per_plateau():
    xs = np.linspace(-0.01, 0.01, 21)
    flat = np.full((36, 21), 0.05) + 1e-12 * np.random.default_rng(0).random((36, 21))
    reg = _region(flat, xs)
    assert local_minima(reg).sum() >= 1
    assert local_minima(reg, tie_tol=1e-9).sum() == 1


def test_local_minima_mask():
    q, xs, _ = _double_well()
    mins = local_minima(_region(q, xs))
    assert set(zip(*np.nonzero(mins), strict=True)) == {(0, 10), (0, 30)}


def test_disc_has_no_deep_valley():
    th = np.linspace(0, 2 * np.pi, 96, endpoint=False)
    disc = 0.03 * np.c_[np.cos(th), np.sin(th)]
    sil = Silhouette(disc)
    for p1, p2, r in [(0.03, 0.03, 0.0), (0.02, 0.06, 0.015), (0.07, 0.01, -0.03)]:
        vm = analyse(sil.region(p1, p2, r, 1, 2))
        assert vm.valleys
        assert max(v.depth for v in vm.valleys) < 2e-4   # only the polygon's ripples


def test_square_valleys_at_the_predicted_orientations():
    """Pins at +-15 mm on both palms: the deep valleys are the 45-degree diamonds with the
    square centred, each with q = 2 (20 sqrt 2 - 15 + rho sqrt 2) mm."""
    sil = Silhouette(shapes.get("cube"))
    vm = analyse(sil.region(0.03, 0.03, 0.0, 1, 2))
    deep = [v for v in vm.valleys if v.depth > 1e-3]
    assert len(deep) == 4
    angles = sorted(np.rad2deg(v.gamma) for v in deep)
    np.testing.assert_allclose(angles, [45, 135, 225, 315], atol=1e-9)
    q_pred = 2 * (0.020 * np.sqrt(2) - 0.015 + RHO * np.sqrt(2))
    for v in deep:
        assert v.x == pytest.approx(0.0, abs=1e-12)
        assert v.q == pytest.approx(q_pred, abs=1e-9)
        assert v.depth == pytest.approx(deep[0].depth)
    assert sum(v.is_global for v in vm.valleys) == 1
    assert vm.global_valley.q == pytest.approx(q_pred, abs=1e-9)
