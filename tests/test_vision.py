"""Tests of fourpin.vision: the pinhole camera, the reference rasteriser, image -> polygon."""

from __future__ import annotations

import numpy as np
import pytest
import shapely

from fourpin import polygon as P
from fourpin import random_objects as R
from fourpin import shapes
from fourpin.vision.camera import CameraModel, colours_rgb
from fourpin.vision.contour import objectness, polygon_from_image


@pytest.fixture(scope="module")
def cam() -> CameraModel:
    return CameraModel.from_config()


def test_intrinsics_from_fov(cam):
    assert cam.fx == pytest.approx((cam.width / 2) / np.tan(cam.fov / 2))
    assert cam.fx == pytest.approx(cam.fy)
    K = cam.K
    np.testing.assert_allclose(K[:, 2], [(cam.width - 1) / 2, (cam.height - 1) / 2, 1.0])
    assert K[0, 1] == 0 and K[1, 0] == 0 and K[2, 0] == 0 and K[2, 1] == 0
    assert cam.metres_per_pixel == pytest.approx(cam.view_distance / cam.fx)


def test_projection_axes_and_field_of_view(cam):
    z = cam.view_distance
    c = cam.project(np.array([0.0, 0.0, z]))
    np.testing.assert_allclose(c, [cam.cx, cam.cy])
    # columns grow with x_G, rows with y_G (optical frame = {G}'s axes)
    u, v = cam.project(np.array([[0.01, 0.0, z], [0.0, 0.01, z]])).T
    assert u[0] > cam.cx and v[0] == pytest.approx(cam.cy)
    assert v[1] > cam.cy and u[1] == pytest.approx(cam.cx)
    # a ray at half the field of view meets the outer edge of the last pixel column
    edge = cam.project(np.array([z * np.tan(cam.fov / 2), 0.0, z]))
    assert edge[0] == pytest.approx(cam.width - 0.5)
    # 2-d points lie on the object-top plane
    np.testing.assert_allclose(cam.project(np.array([0.01, 0.02])),
                               cam.project(np.array([0.01, 0.02, z])))
    with pytest.raises(ValueError, match="behind the camera"):
        cam.project(np.array([0.0, 0.0, -0.1]))


def test_unproject_inverts_project(cam):
    rng = np.random.default_rng(0)
    pts = np.column_stack([rng.uniform(-0.05, 0.05, (20, 2)), np.full(20, cam.view_distance)])
    np.testing.assert_allclose(cam.unproject(cam.project(pts)), pts, atol=1e-15)
    deep = cam.unproject(np.array([cam.width - 1.0, 0.0]), depth=0.3)
    assert deep[2] == 0.3
    np.testing.assert_allclose(cam.project(deep), [cam.width - 1.0, 0.0])


def test_resize_keeps_field_of_view(cam):
    small = cam.resize(64)
    assert (small.width, small.height) == (64, 64)
    assert small.fx == pytest.approx(cam.fx * 64 / cam.width)
    p = np.array([0.02, -0.01, cam.view_distance])
    # the same point lands on the same place of the image, in proportion
    np.testing.assert_allclose((small.project(p) + 0.5) / 64,
                               (cam.project(p) + 0.5) / cam.width)
    with pytest.raises(ValueError, match="size must be positive"):
        cam.resize(0)


def test_render_colours_size_and_coverage(cam):
    obj, table = colours_rgb()
    v = P.transform(shapes.get("cube"), 0.005, 0.0, 0.3)
    img = cam.render_polygon(v)
    assert img.shape == (cam.height, cam.width, 3) and img.dtype == np.uint8
    np.testing.assert_array_equal(img[0, 0], table)
    centre = np.round(cam.project(np.array([0.005, 0.0]))).astype(int)
    np.testing.assert_array_equal(img[centre[1], centre[0]], obj)
    cover = objectness(img)
    assert cover.sum() * cam.metres_per_pixel ** 2 == pytest.approx(P.area(v), rel=0.005)
    assert cam.render_polygon(v, size=64).shape == (64, 64, 3)


CASES = [(n, shapes.get(n)) for n in shapes.NAMES] + \
    [(f"random{i}", v) for i, v in enumerate(R.test_set(6))]


@pytest.mark.parametrize("size, area_tol", [(256, 0.02), (64, 0.05)])
@pytest.mark.parametrize("name, poly", CASES, ids=[c[0] for c in CASES])
def test_polygon_recovered_from_rendered_image(cam, name, poly, size, area_tol):
    camera = cam.resize(size)
    pose = (0.006, -0.004, 0.7)
    truth = P.transform(poly, *pose)
    got = polygon_from_image(camera.render_polygon(truth), camera)
    a, b = shapely.Polygon(truth), shapely.Polygon(got)
    assert a.hausdorff_distance(b) < 2 * camera.metres_per_pixel
    assert b.area == pytest.approx(a.area, rel=area_tol)
    assert P.area(got) > 0 and len(got) <= 64


def test_max_vertices_is_respected(cam):
    got = polygon_from_image(cam.render_polygon(shapes.get("gear")), cam, max_vertices=12)
    assert len(got) <= 12


def test_contour_errors(cam):
    blank = np.broadcast_to(colours_rgb()[1], (cam.height, cam.width, 3)).copy()
    with pytest.raises(ValueError, match="no object"):
        polygon_from_image(blank, cam)
    with pytest.raises(ValueError, match="use camera.resize"):
        polygon_from_image(cam.render_polygon(shapes.get("H"), size=64), cam)
    off = P.transform(shapes.get("H"), 0.05, 0.0, 0.0)  # half out of view
    with pytest.raises(ValueError, match="image border"):
        polygon_from_image(cam.render_polygon(off), cam)
