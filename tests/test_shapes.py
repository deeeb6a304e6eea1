"""Tests of fourpin.shapes: the paper's eight cross-sections."""

from __future__ import annotations

import numpy as np
import pytest
import shapely

from fourpin import polygon as P
from fourpin import shapes
from fourpin.gripper import default_spec


def test_names_are_the_papers_eight():
    assert shapes.NAMES == ("H", "X", "S", "Z", "gear", "cross", "cube", "star")


@pytest.mark.parametrize("name", shapes.NAMES)
def test_shape_valid_centred_and_spannable(name):
    v = shapes.get(name)
    np.testing.assert_array_equal(P.as_polygon(v), v)  # already canonical
    assert P.area(v) > 0
    np.testing.assert_allclose(P.centroid(v), 0.0, atol=1e-12)
    assert P.span_orientations(v).size > 0
    ext = v.max(axis=0) - v.min(axis=0)
    assert 0.035 <= ext.min() and ext.max() <= 0.065  # sized 40-60 mm
    assert len(v) <= 72


@pytest.mark.parametrize("name", ["H", "S", "cross", "gear", "star", "X", "Z"])
def test_concave_features_admit_a_pin(name):
    # a pin (disc) fits in the concavity: some point of the convex hull minus the
    # shape is at least pin_radius away from the shape
    v = shapes.get(name)
    poly = shapely.Polygon(v)
    pockets = poly.convex_hull.difference(poly.buffer(default_spec().pin_radius))
    assert not pockets.is_empty and pockets.area > 0


def test_get_returns_a_copy_and_unknown_lists_names():
    a = shapes.get("H")
    a[:] = 0
    assert P.area(shapes.get("H")) > 0
    with pytest.raises(ValueError, match="known shapes: H, X, S, Z, gear, cross, cube, star"):
        shapes.get("banana")


def test_gear_has_curved_flanks():
    g = shapes.get("gear")
    r = np.hypot(*g.T)
    assert r.min() == pytest.approx(0.020, abs=1e-4) and r.max() == pytest.approx(0.027, abs=1e-4)
    # curved: many distinct radii, not a two-level (straight radial flank) profile
    assert len(np.unique(np.round(r, 5))) >= 5


def test_h_notch_dimensions():
    h = shapes.get("H")
    poly = shapely.Polygon(h)
    assert not poly.contains(shapely.Point(0.0, 0.015))  # in the notch
    assert poly.contains(shapely.Point(0.0, 0.0))        # on the bar
    assert poly.area == pytest.approx(2 * 0.014 * 0.05 + 0.022 * 0.012)
