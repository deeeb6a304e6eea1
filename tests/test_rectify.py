"""Tests of fourpin.vision.rectify: any pinhole camera's image -> the canonical top view.

A cross-section is drawn in a source camera (other size, field of view, principal point,
rotation, tilt, offset) by the reference rasteriser, rectified, and its outline recovered
with the contour code; it must match the outline of the same cross-section drawn
directly by the canonical camera. Errors are in canonical pixels (1 px ~ 0.49 mm).
"""

from __future__ import annotations

import numpy as np
import pytest
import shapely
from scipy.spatial.transform import Rotation

from fourpin import shapes
from fourpin.frames import rot_z, translation
from fourpin.vision.camera import CameraModel
from fourpin.vision.contour import objectness, polygon_from_image
from fourpin.vision.rectify import ViewRectifier, plane_homography, render_polygon


@pytest.fixture(scope="module")
def cam() -> CameraModel:
    return CameraModel.from_config()


def rigid(rpy: tuple[float, float, float], xyz: tuple[float, float, float] = (0, 0, 0)):
    """Pose (4, 4) from fixed-axis roll, pitch, yaw (rad) and a translation (m)."""
    t = np.eye(4)
    t[:3, :3] = Rotation.from_euler("xyz", rpy).as_matrix()
    t[:3, 3] = xyz
    return t


def placed(name: str) -> np.ndarray:
    """A shape turned and moved off the view's centre (no symmetry hides a flip)."""
    c, s = np.cos(0.4), np.sin(0.4)
    return shapes.get(name) @ np.array([[c, s], [-s, c]]) + (0.004, -0.003)


def fine_outline(rgb: np.ndarray, cam: CameraModel, depth: float | None = None):
    """The recovered outline, hardly simplified (0.1 px), as a shapely polygon."""
    return shapely.Polygon(polygon_from_image(rgb, cam, epsilon_px=0.1, max_vertices=400,
                                              depth=depth))


def edge_error_px(rgb: np.ndarray, ref: np.ndarray, perimeter_px: float) -> float:
    """Mean edge displacement (px): objectness L1 difference per pixel of outline."""
    return float(np.abs(objectness(rgb) - objectness(ref)).sum() / perimeter_px)


K_OFF = np.array([[520.0, 0.0, 300.0], [0.0, 560.0, 251.0], [0.0, 0.0, 1.0]])  # fx != fy
WIDE = CameraModel(640, 480, np.radians(60.0), 0.15)            # non-square pixels (fx != fy)

SOURCES = {   # name: (K, width, height, T_GC)
    "640x480": (WIDE.K, 640, 480, np.eye(4)),
    "rot_z 90": (WIDE.K, 640, 480, rot_z(np.pi / 2)),
    "rot_z pi": (WIDE.K, 640, 480, rot_z(np.pi)),
    "tilted, offset": (WIDE.K, 640, 480, rigid((0.08, -0.05, 0.3), (0.01, -0.005, 0.0))),
    "off-centre K, tilted": (K_OFF, 640, 480, rigid((-0.06, 0.04, -1.2), (0.0, 0.0, -0.02))),
    "1280x960 rot_z 90": (CameraModel(1280, 960, np.radians(50.0), 0.15).K, 1280, 960,
                          rot_z(-np.pi / 2)),
}


def test_reference_renderer_is_the_canonical_one(cam):
    """render_polygon with the canonical K and {G} draws CameraModel.render_polygon's image."""
    poly = placed("star")
    np.testing.assert_array_equal(render_polygon(poly, cam.K, cam.width, cam.height),
                                  cam.render_polygon(poly))
    np.testing.assert_array_equal(render_polygon(poly, WIDE.K, 640, 480, depth=0.15),
                                  WIDE.render_polygon(poly))


@pytest.mark.parametrize("shape", ["cube", "star", "H"])
@pytest.mark.parametrize("source", list(SOURCES))
def test_rectified_outline_matches_the_canonical_view(cam, source, shape):
    """The outline seen through another camera matches the canonical camera's within
    ~0.5 px (Hausdorff), a mean displacement of at most 0.2 px; both outlines are recovered
    by the same contour code from their images."""
    k, w, h, t_gc = SOURCES[source]
    poly = placed(shape)
    ref_img = cam.render_polygon(poly)
    ref = fine_outline(ref_img, cam)
    rect = ViewRectifier(k, w, h, t_gc, cam)
    out = rect(render_polygon(poly, k, w, h, t_gc))
    assert out.shape == (cam.height, cam.width, 3) and out.dtype == np.uint8
    assert not rect.identity
    got = fine_outline(out, cam)
    perimeter = ref.length / cam.metres_per_pixel
    assert got.hausdorff_distance(ref) / cam.metres_per_pixel < 0.75
    assert got.symmetric_difference(ref).area / cam.metres_per_pixel ** 2 / perimeter < 0.2
    assert edge_error_px(out, ref_img, perimeter) < 0.2
    # the contour code's defaults read it as they read the canonical image
    default = shapely.Polygon(polygon_from_image(out, cam))
    assert default.symmetric_difference(shapely.Polygon(polygon_from_image(ref_img, cam))
                                        ).area / cam.metres_per_pixel ** 2 / perimeter < 0.3


def test_a_translated_camera_is_exact_on_the_chosen_plane(cam):
    """With a hand-eye offset the view is exact on the plane z = depth: rectified for the
    object's top face at 0.12 m, the outline is the cross-section's there."""
    poly, depth = placed("gear"), 0.12
    t_gc = rigid((0.05, 0.0, 0.1), (0.015, 0.01, -0.01))
    img = render_polygon(poly, WIDE.K, 640, 480, t_gc, depth=depth)
    out = ViewRectifier(WIDE.K, 640, 480, t_gc, cam, depth=depth)(img)
    ref_img = render_polygon(poly, cam.K, cam.width, cam.height, depth=depth)
    ref, got = fine_outline(ref_img, cam, depth), fine_outline(out, cam, depth)
    px = cam.metres_per_pixel * depth / cam.view_distance
    assert got.hausdorff_distance(ref) / px < 0.75
    assert got.symmetric_difference(ref).area / px / ref.length < 0.2
    # the default plane (view_distance) is the wrong one for this image: visibly off
    wrong = fine_outline(ViewRectifier(WIDE.K, 640, 480, t_gc, cam)(img), cam, depth)
    assert wrong.hausdorff_distance(ref) / px > 2.0


def test_a_pure_rotation_does_not_depend_on_the_plane(cam):
    """Rotation about the optical centre: the homography is the same for every depth."""
    t_gc = rigid((0.1, -0.2, 0.7))
    a = plane_homography(K_OFF, t_gc, cam, 0.1)
    b = plane_homography(K_OFF, t_gc, cam, 0.4)
    np.testing.assert_allclose(a / a[2, 2], b / b[2, 2], rtol=1e-12, atol=1e-12)


def test_downsampling_does_not_alias(cam):
    """A 2048 x 1536 camera is 7.1 source px per canonical px: the automatic supersampling
    averages them (edges within 0.1 px); one sample per canonical pixel aliases."""
    big = CameraModel(2048, 1536, np.radians(50.0), 0.15)
    poly = placed("star")
    ref_img = cam.render_polygon(poly)
    perimeter = fine_outline(ref_img, cam).length / cam.metres_per_pixel
    img = render_polygon(poly, big.K, big.width, big.height, supersample=2)
    rect = ViewRectifier(big.K, big.width, big.height, camera=cam)
    assert rect.supersample == 8 and rect.source_pixels_per_pixel() == pytest.approx(7.1, 0.01)
    assert edge_error_px(rect(img), ref_img, perimeter) < 0.1
    point = ViewRectifier(big.K, big.width, big.height, camera=cam, supersample=1)
    assert edge_error_px(point(img), ref_img, perimeter) > 0.15


def test_the_canonical_camera_is_passed_through_unchanged(cam):
    """The source camera that is the canonical one: the same array back, bit for bit."""
    img = cam.render_polygon(placed("star"))
    rect = ViewRectifier(cam.K, cam.width, cam.height, np.eye(4), cam)
    assert rect.identity and rect.covers_view and rect(img) is img
    nearly = np.eye(4)
    nearly[0, 3] = 1e-10
    assert ViewRectifier(cam.K + 1e-10, cam.width, cam.height, nearly, cam)(img) is img
    nearly[0, 3] = 1e-6          # a micrometre: resampled (and nearly the same image)
    moved = ViewRectifier(cam.K, cam.width, cam.height, nearly, cam)
    assert not moved.identity and moved(img) is not img
    assert np.abs(moved(img).astype(int) - img).max() <= 1


def test_coverage_and_the_border(cam):
    """covers_view says whether the source sees all of the canonical view; what it does
    not see repeats its border, so an object cut off by it reads as cut off."""
    assert ViewRectifier(WIDE.K, 640, 480, camera=cam).covers_view
    narrow = CameraModel(640, 480, np.radians(30.0), 0.15)
    rect = ViewRectifier(narrow.K, 640, 480, camera=cam)
    assert not rect.covers_view
    poly = shapes.get("cube") + (0.035, 0.0)          # inside the canonical view only
    out = rect(render_polygon(poly, narrow.K, 640, 480))
    polygon_from_image(cam.render_polygon(poly), cam)  # whole in the canonical view
    with pytest.raises(ValueError, match="border"):
        polygon_from_image(out, cam)


@pytest.mark.parametrize("k, match", [
    (np.full((3, 3), np.nan), "not finite"),
    (np.eye(2), "9 entries"),
    (np.diag([-300.0, 300.0, 1.0]), "fx, fy > 0"),
    (np.array([[300.0, 0, 320], [0, 300, 240], [0, 0, 2]]), "0, 0, 1"),
])
def test_bad_intrinsics_are_refused(cam, k, match):
    with pytest.raises(ValueError, match=match):
        ViewRectifier(k, 640, 480, camera=cam)


@pytest.mark.parametrize("t_gc, match", [
    (rigid((np.pi, 0.0, 0.0)), "looks away"),                 # optical axis along -z_G
    (rigid((np.pi / 2, 0.0, 0.0)), "looks away"),             # sideways: half the view behind
    (translation(0.0, 0.0, 0.2), "not in front of the plane"),  # beyond the object's face
    (rigid((np.pi, 0.0, 0.0), (0.0, 0.0, 0.3)), "not in front of the plane"),  # looking back
    (np.diag([2.0, 2.0, 2.0, 1.0]), "rigid"),
    (np.full((4, 4), np.inf), "not finite"),
    (np.eye(3), "4x4"),
])
def test_bad_poses_are_refused(cam, t_gc, match):
    with pytest.raises(ValueError, match=match):
        ViewRectifier(WIDE.K, 640, 480, t_gc, cam)


def test_bad_sizes_images_and_settings_are_refused(cam):
    with pytest.raises(ValueError, match="positive integers"):
        ViewRectifier(WIDE.K, 0, 480, camera=cam)
    with pytest.raises(ValueError, match="depth"):
        ViewRectifier(WIDE.K, 640, 480, camera=cam, depth=-0.1)
    with pytest.raises(ValueError, match="supersample"):
        ViewRectifier(WIDE.K, 640, 480, camera=cam, supersample=0)
    rect = ViewRectifier(WIDE.K, 640, 480, camera=cam)
    for bad in (np.zeros((640, 480, 3), np.uint8), np.zeros((480, 640), np.uint8),
                np.zeros((480, 640, 3), np.float32)):
        with pytest.raises(ValueError, match=r"\(480, 640, 3\) uint8"):
            rect(bad)
    ident = ViewRectifier(cam.K, cam.width, cam.height, camera=cam)   # checked there too
    with pytest.raises(ValueError, match="uint8"):
        ident(np.zeros((cam.height, cam.width, 3), np.float64))
    with pytest.raises(ValueError, match="in front of the camera"):
        render_polygon(placed("cube"), WIDE.K, 640, 480, rigid((np.pi, 0.0, 0.0)))
