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


def test_the_depth_image_is_the_distance_to_the_object_top_and_the_table():
    """The registered depth image: per pixel the z along the optical axis of the surface
    seen, m; the object's top face under the image centre, the table in a corner."""
    from fourpin.sim.cell import GraspCell
    from fourpin.sim.objects import frame_pose

    cell = GraspCell()
    try:
        t_wc = cell.gripper.camera_pose()
        # the table top is z_W = 0; the object under the optical axis
        ray = t_wc[:3, 2]
        ground = t_wc[:3, 3] + ray * (0.0 - t_wc[2, 3]) / ray[2]
        cell.spawn_object("cube", (ground[0], ground[1], 0.2))
        rgb, depth = cell.camera_rgbd()
        assert np.array_equal(rgb, cell.camera_image())        # the same drawing
        cam = cell.camera_model()
        assert depth.shape == (cam.height, cam.width) and depth.dtype == np.float32

        def expected(u: float, v: float, z_world: float) -> float:
            d = t_wc[:3, :3] @ np.linalg.solve(cam.K, [u + 0.5, v + 0.5, 1.0])  # z_cam 1
            return (z_world - t_wc[2, 3]) / d[2]
        top = frame_pose(cell.world, cell.object)[2, 3]
        v, u = cam.height // 2, cam.width // 2
        assert depth[v, u] == pytest.approx(expected(u, v, top), abs=1e-3)
        assert depth[2, 2] == pytest.approx(expected(2, 2, 0.0), abs=1e-3)
        assert depth[2, 2] > depth[v, u]                          # the table is further
    finally:
        cell.close()
