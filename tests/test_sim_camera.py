"""In-hand camera: K-exact rendering in {G}, segmentable colours, edges blended by coverage,
the small-image option."""

from __future__ import annotations

import numpy as np
import pytest
import shapely

from fourpin import polygon as P
from fourpin import shapes
from fourpin.sim.camera import TopViewRenderer
from fourpin.vision.camera import CameraModel
from fourpin.vision.contour import objectness, polygon_from_image

pytestmark = pytest.mark.physics  # PyBullet's TinyRenderer


@pytest.fixture(scope="module")
def renderer():
    r = TopViewRenderer(CameraModel.from_config())
    yield r
    r.close()


def _dark_centroid(img):
    w = (img[..., 0] < 128).astype(float)
    ys, xs = np.mgrid[:img.shape[0], :img.shape[1]]
    return np.array([(w * xs).sum() / w.sum(), (w * ys).sum() / w.sum()])


@pytest.mark.parametrize("name,pose", [("S", (0.01, -0.005, 0.4)), ("H", (-0.008, 0.004, 2.0))])
def test_render_matches_the_camera_model(renderer, name, pose):
    poly = shapes.get(name)
    cam = renderer.camera.model
    img = renderer(poly, np.array(pose))
    assert img.shape == (cam.height, cam.width, 3) and img.dtype == np.uint8
    ref = cam.render_polygon(P.transform(poly, *pose))
    # same place in the image (to a fraction of a pixel): columns = x_G, rows = y_G
    np.testing.assert_allclose(_dark_centroid(img), _dark_centroid(ref), atol=0.3)
    rec = polygon_from_image(img, cam)
    a, b = shapely.Polygon(rec), shapely.Polygon(P.transform(poly, *pose))
    assert a.intersection(b).area / a.union(b).area > 0.96


def test_small_images_for_training():
    r = TopViewRenderer(CameraModel.from_config(), size=64)
    try:
        img = r(shapes.get("cross"), np.zeros(3))
        assert img.shape == (64, 64, 3)
        assert 0.05 < (img[..., 0] < 128).mean() < 0.5
    finally:
        r.close()


def test_cached_bodies_do_not_leak_into_other_views(renderer):
    a = renderer(shapes.get("cube"), np.zeros(3))
    renderer(shapes.get("star"), np.array([0.01, 0.0, 0.3]))
    b = renderer(shapes.get("cube"), np.zeros(3))
    np.testing.assert_array_equal(a, b)


def test_supersampled_edges_read_the_outline_as_the_reference_rasteriser():
    # a thin bar turned off the pixel axes: one sample per pixel draws staircase edges,
    # whose contour wanders about the true one; 2 x 2 samples blend the edge pixels
    bar = P.as_polygon(np.array([[-0.02, -0.0045], [0.02, -0.0045], [0.02, 0.0045],
                                 [-0.02, 0.0045]]), check_span=False)
    pose = np.array([0.0013, -0.0007, 0.23])
    cam = CameraModel.from_config()
    truth = shapely.Polygon(P.transform(bar, *pose))
    ref = objectness(cam.render_polygon(P.transform(bar, *pose)))
    edge = (ref > 0.02) & (ref < 0.98)
    out = {}
    for s in (1, 2):
        r = TopViewRenderer(cam, supersample=s)
        try:
            img = r(bar, pose)
        finally:
            r.close()
        t = objectness(img)
        seen = shapely.Polygon(polygon_from_image(img, cam))
        out[s] = (np.sum((t > 0.02) & (t < 0.98)) / edge.sum(), np.abs(t - ref)[edge].mean(),
                  seen.symmetric_difference(truth).area / truth.length,
                  len(seen.exterior.coords) - 1)
    assert out[1][0] == 0.0 and out[2][0] > 0.5          # hard edges / blended ones
    assert out[2][1] < 0.5 * out[1][1]                   # coverage near the reference's
    assert out[2][2] < 0.1e-3 and out[2][2] < out[1][2]  # m, mean contour error
    # the staircase's teeth survive the contour's simplification as extra corners
    assert out[2][3] <= 10 < out[1][3]


def test_supersample_must_be_positive():
    with pytest.raises(ValueError, match="supersample"):
        TopViewRenderer(CameraModel.from_config(), supersample=0)
