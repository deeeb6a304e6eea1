"""Tests of fourpin.polygon: validation, frames, distances."""

from __future__ import annotations

import json

import numpy as np
import pytest
import shapely

from fourpin import polygon as P

SQ = np.array([[0.0, 0.0], [0.0, 0.02], [0.02, 0.02], [0.02, 0.0]])  # clockwise 20 mm square


def test_ccw_flip_and_area():
    v = P.as_polygon(SQ)
    assert P.area(v) == pytest.approx(4e-4)
    assert P.area(SQ) == pytest.approx(-4e-4)
    # same vertex set, reversed order
    assert {tuple(p) for p in v} == {tuple(p) for p in SQ}
    np.testing.assert_allclose(P.centroid(v), [0.01, 0.01])


def test_dedupe_repeated_closing_and_collinear():
    raw = [[0, 0], [0, 0], [0.01, 0], [0.02, 0], [0.02, 0.01], [0.02, 0.02], [0.02, 0.02],
           [0, 0.02], [0, 0.01], [0, 0]]
    v = P.as_polygon(raw)
    assert len(v) == 4
    assert P.area(v) == pytest.approx(4e-4)


@pytest.mark.parametrize("verts, message", [
    ([[0, 0], [0.01, 0]], "at least 3 vertices"),
    ([[0, 0], [0.01, 0], [0.02, 0]], "zero area"),
    ([[0, 0], [0.01, 0], [0.01, 0.01], [0, 0]], None),  # valid triangle with closing copy
    ([[0, 0], [np.nan, 0], [0.01, 0.01]], "vertex 1 is not finite"),
    ([[0, 0], [np.inf, 0], [0.01, 0.01]], "vertex 1 is not finite"),
    ([[0, 0], [0.01, 0.01], [0, 0.01], [0.01, 0]], "self-intersection between edges 0 and 2"),
    # vertex 3 touches edge 0 from above
    ([[0, 0], [0.04, 0], [0.04, 0.01], [0.02, 0], [0.02, 0.03], [0, 0.03]],
     "self-intersection between edges 0 and 2"),
    # bow-tie in the middle of a longer ring: edges 1 and 4 cross
    ([[0, 0], [0.03, 0], [0.03, 0.03], [0.02, -0.01], [0.01, 0.03], [0, 0.03]],
     "self-intersection between edges"),
    ([[0, 0], [0.01, 0], [0.01, 0.01], [0.01, 0.005], [0.01, 0.02], [0, 0.02]], "spike"),
    ([[0, 0], [0.2, 0], [0.2, 0.2], [0, 0.2]], "minimum width 0.2 m exceeds"),
    # a 200 mm x 50 mm bar: narrow enough, too long for the pins' reach in any orientation
    ([[0, 0], [0.2, 0], [0.2, 0.05], [0, 0.05]], "grasp window"),
    ([[0, 0], [50, 0], [50, 50], [0, 50]], "in metres"),  # millimetres by mistake
    (np.zeros((4, 3)), "shape"),
])
def test_invalid_refused_with_message(verts, message):
    if message is None:
        assert len(P.as_polygon(verts)) == 3
        return
    with pytest.raises(ValueError, match=message):
        P.as_polygon(verts)


def test_self_intersection_names_the_right_edges():
    # edges 1 ((0.03,0)->(0.03,0.03)) ... the crossing pair is edges 2 and 4
    verts = [[0, 0], [0.03, 0], [0.03, 0.03], [0.02, -0.01], [0.01, 0.03], [0, 0.03]]
    with pytest.raises(ValueError) as e:
        P.as_polygon(verts)
    msg = str(e.value)
    i, k = (int(t) for t in msg.split("between edges ")[1].split(" (")[0].split(" and "))
    a = np.array(verts, float)
    seg = [shapely.LineString([a[j], a[(j + 1) % len(a)]]) for j in (i, k)]
    assert abs(i - k) > 1 and seg[0].intersects(seg[1])


def test_span_check_can_be_disabled_and_limit_is_q_max():
    big = [[0, 0], [0.2, 0], [0.2, 0.2], [0, 0.2]]
    assert len(P.as_polygon(big, check_span=False)) == 4
    length, width = P.grasp_window()
    assert width == pytest.approx(0.100 - 2 * 0.003)
    assert length == pytest.approx(0.080 + 0.040)
    ok = [[0, 0], [width - 1e-4, 0], [width - 1e-4, width - 1e-4], [0, width - 1e-4]]
    P.as_polygon(ok)
    too = [[0, 0], [width + 1e-3, 0], [width + 1e-3, width + 1e-3], [0, width + 1e-3]]
    with pytest.raises(ValueError, match="larger than the gripper"):
        P.as_polygon(too)


def test_span_orientations_of_a_long_bar():
    bar = P.as_polygon([[0, 0], [0.11, 0], [0.11, 0.01], [0, 0.01]])
    g = P.span_orientations(bar)
    # the 110 mm x 10 mm bar fits along the palms (x_G) and tilted while its extent
    # across them, 0.110 sin(g) + 0.010 cos(g), stays <= 0.094 m; never across them
    assert g.size > 0 and 0.0 in g
    tilt = np.minimum(g, np.pi - g)
    assert np.all(0.110 * np.sin(tilt) + 0.010 * np.cos(tilt) <= 0.094 + 1e-9)
    assert tilt.max() > np.radians(50)


def test_min_width_of_square_and_triangle():
    assert P.min_width(P.as_polygon(SQ)) == pytest.approx(0.02)
    tri = P.as_polygon([[0, 0], [0.03, 0], [0, 0.04]])
    assert P.min_width(tri) == pytest.approx(0.03 * 0.04 / 0.05)  # height onto hypotenuse


def test_signed_distance_unit_square_known_answers():
    sq = P.as_polygon([[0, 0], [1e-2, 0], [1e-2, 1e-2], [0, 1e-2]])
    pts = np.array([[0.005, 0.005], [0.002, 0.005], [0.015, 0.005], [0.013, 0.014],
                    [-0.003, -0.004], [0.01, 0.004], [0.0, 0.0]])
    want = [-0.005, -0.002, 0.005, 0.005, 0.005, 0.0, 0.0]
    np.testing.assert_allclose(P.signed_distance(sq, pts), want, atol=1e-15)
    assert P.signed_distance(sq, np.array([0.005, 0.02])) == pytest.approx(0.01)


def test_signed_distance_matches_shapely_on_random_points():
    rng = np.random.default_rng(0)
    poly = P.as_polygon([[0, 0], [0.04, 0], [0.04, 0.04], [0.03, 0.04], [0.03, 0.01],
                         [0.01, 0.01], [0.01, 0.04], [0, 0.04]])  # U shape
    pts = rng.uniform(-0.01, 0.05, size=(500, 2))
    sp = shapely.Polygon(poly)
    d = np.array([sp.exterior.distance(shapely.Point(p)) for p in pts])
    inside = np.array([sp.contains(shapely.Point(p)) for p in pts])
    np.testing.assert_allclose(P.signed_distance(poly, pts), np.where(inside, -d, d), atol=1e-12)


def test_nearest_boundary_points_lie_on_the_reported_edge():
    poly = P.as_polygon([[0, 0], [0.03, 0], [0, 0.04]])
    pts = np.array([[0.05, 0.05], [0.01, 0.01], [-0.01, 0.02]])
    dist, closest, edge = P.nearest_boundary(poly, pts)
    np.testing.assert_allclose(np.linalg.norm(pts - closest, axis=1), dist)
    a, b = poly[edge], np.roll(poly, -1, axis=0)[edge]
    cross = (b - a)[:, 0] * (closest - a)[:, 1] - (b - a)[:, 1] * (closest - a)[:, 0]
    np.testing.assert_allclose(cross, 0.0, atol=1e-15)


def test_transform_round_trip_and_broadcast():
    rng = np.random.default_rng(1)
    pts = rng.normal(size=(7, 2)) * 0.02
    g = P.transform(pts, 0.01, -0.02, 0.7)
    np.testing.assert_allclose(P.inverse_transform_points(g, 0.01, -0.02, 0.7), pts)
    # rotation by 90 deg maps x to y, then translation
    np.testing.assert_allclose(P.transform(np.array([1.0, 0.0]), 1.0, 2.0, np.pi / 2),
                               [1.0, 3.0], atol=1e-15)
    gam = np.array([0.0, 0.5, 1.0])[:, None]
    many = P.transform(pts, 0.0, 0.0, gam)
    assert many.shape == (3, 7, 2)
    np.testing.assert_allclose(many[1], P.rotate(pts, 0.5))
    # distances are preserved
    np.testing.assert_allclose(np.linalg.norm(many, axis=-1),
                               np.broadcast_to(np.linalg.norm(pts, axis=-1), (3, 7)))


def test_contains_scalar_and_vector():
    sq = P.as_polygon(SQ)
    assert P.contains(sq, np.array([0.01, 0.01])) is True
    np.testing.assert_array_equal(P.contains(sq, np.array([[0.01, 0.01], [0.03, 0.01]])),
                                  [True, False])


def test_from_json_dict_text_and_file(tmp_path):
    obj = {"vertices": SQ.tolist()}
    path = tmp_path / "sq.json"
    path.write_text(json.dumps(obj))
    for src in (obj, json.dumps(obj), str(path), path):
        v = P.from_json(src)
        assert P.area(v) == pytest.approx(4e-4)
    assert P.to_json(P.from_json(obj))["vertices"][0] == list(P.from_json(obj)[0])
    with pytest.raises(ValueError, match="vertices"):
        P.from_json({"points": []})
    with pytest.raises(FileNotFoundError):
        P.from_json(str(tmp_path / "missing.json"))


def test_centered_puts_centroid_at_origin():
    tri = P.as_polygon([[0, 0], [0.03, 0], [0, 0.03]])
    np.testing.assert_allclose(P.centroid(P.centered(tri)), 0.0, atol=1e-15)
    np.testing.assert_allclose(P.centroid(tri), [0.01, 0.01])


def test_too_many_vertices_refused_before_any_check():
    # a 10 kHz-sampled circle: valid but for its count (as_polygon took 16.6 s on 5,000)
    n = 5000
    t = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)
    with pytest.raises(ValueError, match=f"5000 vertices, more than max_vertices = "
                                         f"{P.max_vertices()}"):
        P.as_polygon(0.03 * np.c_[np.cos(t), np.sin(t)])
    with pytest.raises(ValueError, match="max_vertices"):  # a list, refused by its len
        P.as_polygon([[0.0, 0.0]] * n)
    limit = P.max_vertices()
    t = np.linspace(0.0, 2.0 * np.pi, limit, endpoint=False)
    assert len(P.as_polygon(0.03 * np.c_[np.cos(t), np.sin(t)])) == limit


def test_too_small_refused_naming_size_and_minimum():
    width, extent = P.min_size()
    assert 1e-3 < width < extent == pytest.approx(0.010 - 2 * 0.003)
    mm = 1e-3 * np.array([[0, 0], [1, 0], [1, 1], [0, 1]])
    with pytest.raises(ValueError, match=rf"too small: its minimum width 0.001 m is below "
                                         rf"{width:.3g} m"):
        P.as_polygon(mm)
    # wide enough for the camera, shorter than the gap between a palm's two pins
    with pytest.raises(ValueError, match=rf"largest extent 0.00361 m is below .* = {extent:.3g}"):
        P.as_polygon([[0, 0], [0.003, 0], [0.003, 0.002], [0, 0.002]])
    assert len(P.as_polygon(mm, check_span=False)) == 4


def test_huge_values_printed_briefly():
    with pytest.raises(ValueError) as e:
        P.as_polygon([[0, 0], [1e150, 0], [1e150, 1e150], [0, 1e150]])
    assert "1e+150 m" in str(e.value) and len(str(e.value)) < 200
