"""Tests of fourpin.random_objects: seeded, valid, varied, disjoint sets."""

from __future__ import annotations

import numpy as np
import pytest
import shapely

from fourpin import config
from fourpin import polygon as P
from fourpin import random_objects as R


@pytest.fixture(scope="module")
def objects() -> list[np.ndarray]:
    return R.test_set(100)


def test_hundred_objects_valid_centred_and_sized(objects):
    cfg = config.load("objects")["random"]
    lo, hi = cfg["size"]
    for v in objects:
        np.testing.assert_array_equal(P.as_polygon(v), v)
        assert P.area(v) > 0
        np.testing.assert_allclose(P.centroid(v), 0.0, atol=1e-12)
        assert 3 <= len(v) <= cfg["max_vertices"]
        hull = np.asarray(shapely.Polygon(v).convex_hull.exterior.coords)
        diameter = np.max(np.linalg.norm(hull[:, None] - hull[None], axis=-1))
        assert lo - 1e-9 <= diameter <= hi + 1e-9
        assert P.span_orientations(v).size > 0


def test_objects_distinct(objects):
    polys = [shapely.Polygon(v) for v in objects]
    for i in range(len(polys)):
        for j in range(i + 1, len(polys)):
            assert polys[i].symmetric_difference(polys[j]).area > 1e-5, (i, j)


def test_reproducible_from_seed():
    for seed in (0, 7, 123456):
        np.testing.assert_array_equal(R.generate(seed), R.generate(seed))
    assert not np.array_equal(R.generate(1), R.generate(2))
    np.testing.assert_array_equal(R.test_set(3)[2], R.generate(
        config.load("objects")["random"]["test_seed_start"] + 2))


def test_training_and_test_sets_disjoint_and_prefix_stable():
    train, test = R.training_set(30), R.test_set(30)
    assert len(train) == 30 and len(test) == 30
    tp = [shapely.Polygon(v) for v in train]
    for v in test:
        s = shapely.Polygon(v)
        assert all(s.symmetric_difference(t).area > 1e-5 for t in tp)
    np.testing.assert_array_equal(R.training_set(5)[4], train[4])
    for a, b in zip(R.training_set(4, skip=26), train[26:], strict=True):
        np.testing.assert_array_equal(a, b)
    with pytest.raises(ValueError, match="skip"):
        R.training_set(3, skip=-1)
    train[0][:] = 0.0  # a returned list is the caller's copy
    assert P.area(R.training_set(1)[0]) > 0


@pytest.mark.parametrize("family", R.FAMILIES)
def test_every_family_valid(family):
    for seed in range(20):
        v = R.generate(seed, family)
        assert P.area(P.as_polygon(v)) > 0


def test_families_look_like_their_description():
    convex = [R.generate(s, "convex") for s in range(20)]
    for v in convex:  # convex: equal to its hull
        s = shapely.Polygon(v)
        assert s.convex_hull.area == pytest.approx(s.area, rel=1e-6)
    notched = [shapely.Polygon(R.generate(s, "notched")) for s in range(20)]
    assert sum(p.convex_hull.area > 1.02 * p.area for p in notched) >= 15
    rects = [R.generate(s, "rects") for s in range(20)]
    for v in rects:  # rectilinear: every turn is a right angle
        e = np.roll(v, -1, axis=0) - v
        cos = np.einsum("ij,ij->i", e, np.roll(e, -1, axis=0))
        np.testing.assert_allclose(cos / np.linalg.norm(e, axis=1) ** 2, 0.0, atol=1e-6)


def test_family_mix_in_the_test_set():
    fams = [R.FAMILIES[int(np.random.default_rng(R._cfg()["test_seed_start"] + i)
                           .integers(len(R.FAMILIES)))] for i in range(100)]
    assert set(fams) == set(R.FAMILIES)


def test_unknown_family_refused():
    with pytest.raises(ValueError, match="blob, rects, convex, notched"):
        R.generate(0, "spiral")
