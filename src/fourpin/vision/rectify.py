"""Any pinhole camera's image -> the canonical top view of ``config/camera.yaml``.

The learned policy and :mod:`fourpin.vision.contour` read the canonical view
(``CameraModel.from_config()``): the image of the plane z = ``view_distance`` in the
gripper frame {G}, taken from {G}'s origin along {G}'s axes. A real (or differently
configured) camera has its own intrinsics K, size and pose T_GC (its optical frame in
{G}, the hand-eye transform). :class:`ViewRectifier` resamples its images into the
canonical view through the homography that the plane z = ``depth`` in {G} induces
between the two cameras:

    q ~ K_s (R_CG d K_c^-1 + t_CG e_3^T) p,

with p = (u, v, 1) a canonical pixel, q the source pixel and (R_CG, t_CG) = T_GC^-1. The
map is exact for any intrinsics and any rotation (then it does not depend on the plane);
with a translated camera it is exact on the plane (the object's top face at the view).
Downsampling does not alias: the canonical image is sampled on an integer-supersampled
grid (bilinear, about one sample per source pixel) and box-averaged down
(``cv2.INTER_AREA``), as the simulated camera's supersampling blends edge pixels by
coverage. Pixel coordinates follow OpenCV and ROS ``camera_info`` (pixel centres at
integers). Lengths in metres.

:func:`render_polygon` is the reference view of a planar cross-section in any such
camera (what :meth:`CameraModel.render_polygon` draws for the canonical one).
"""

from __future__ import annotations

import math

import cv2
import numpy as np
import shapely

from fourpin.vision.camera import CameraModel, colours_rgb

IDENTITY_TOL = 1e-9   # K (px) and pose (m, rotation entries) equal to this: no resampling
MAX_SUPERSAMPLE = 8   # samples per canonical pixel along each axis, at most


def _intrinsics(k: np.ndarray) -> np.ndarray:
    """Validated 3x3 camera matrix (finite, positive focal lengths, last row 0 0 1)."""
    m = np.asarray(k, dtype=float)
    if m.size != 9:
        raise ValueError(f"camera matrix K must have 9 entries (3x3), got shape {m.shape}")
    m = m.reshape(3, 3)
    if not np.isfinite(m).all():
        raise ValueError(f"camera matrix K is not finite: {m.ravel().tolist()}")
    zero_one = np.array([m[1, 0], m[2, 0], m[2, 1], m[2, 2]])
    if not (m[0, 0] > 0 and m[1, 1] > 0) or np.abs(zero_one - (0, 0, 0, 1)).max() > 1e-9:
        raise ValueError("camera matrix K must be [[fx, s, cx], [0, fy, cy], [0, 0, 1]] with "
                         f"fx, fy > 0, got {m.ravel().tolist()}")
    return m


def _pose(t: np.ndarray | None) -> np.ndarray:
    """Validated rigid 4x4 pose (identity for None)."""
    if t is None:
        return np.eye(4)
    m = np.asarray(t, dtype=float)
    if m.shape != (4, 4):
        raise ValueError(f"camera pose T_GC must be 4x4, got shape {m.shape}")
    if not np.isfinite(m).all():
        raise ValueError("camera pose T_GC is not finite")
    r = m[:3, :3]
    if not (np.allclose(r.T @ r, np.eye(3), atol=1e-6) and np.linalg.det(r) > 0
            and np.allclose(m[3], (0, 0, 0, 1))):
        raise ValueError("camera pose T_GC must be a rigid transform (rotation, translation)")
    return m


def _size(width: int, height: int) -> tuple[int, int]:
    w, h = int(width), int(height)
    if w < 1 or h < 1 or w != width or h != height:
        raise ValueError(f"image size must be positive integers, got {width}x{height}")
    return w, h


def plane_homography(k_source: np.ndarray, t_gc: np.ndarray, camera: CameraModel,
                     depth: float | None = None) -> np.ndarray:
    """3x3 homography: canonical pixel (u, v, 1) -> source pixel (homogeneous).

    Through the plane z = ``depth`` (m, default ``camera.view_distance``) of {G}; the
    source camera has intrinsics ``k_source`` (3, 3) and optical-frame pose ``t_gc``
    (4, 4) in {G}. The third component is the point's depth along the source's optical
    axis (m), positive in front of it.
    """
    k_s, t = _intrinsics(k_source), _pose(t_gc)
    d = camera.view_distance if depth is None else float(depth)
    if not (math.isfinite(d) and d > 0):
        raise ValueError(f"plane depth must be a positive number of metres, got {depth}")
    r_cg = t[:3, :3].T
    t_cg = -r_cg @ t[:3, 3]
    plane = d * np.linalg.inv(camera.K)          # canonical pixel -> its point on the plane
    return k_s @ (r_cg @ plane + np.outer(t_cg, (0.0, 0.0, 1.0)))


def _apply(h: np.ndarray, uv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(..., 2) points through homography ``h``: ((..., 2) image points, (...) w)."""
    q = uv @ h[:, :2].T + h[:, 2]
    return q[..., :2] / q[..., 2:], q[..., 2]


class ViewRectifier:
    """Resample one source camera's RGB images into the canonical top view.

    Built once per source camera (K, size, pose); calling it maps an (height, width, 3)
    uint8 image to the canonical (camera.height, camera.width, 3) uint8 image.
    Attributes: ``homography`` (3, 3, canonical pixel -> source pixel), ``identity``
    (the source is the canonical camera: images pass unchanged), ``covers_view`` (the
    source sees every canonical pixel) and ``supersample`` (samples per canonical pixel
    along each axis).
    """

    def __init__(self, k: np.ndarray, width: int, height: int, t_gc: np.ndarray | None = None,
                 camera: CameraModel | None = None, depth: float | None = None,
                 supersample: int | None = None) -> None:
        """Source camera: intrinsics ``k`` (3, 3, px), ``width`` x ``height`` px and optical
        frame pose ``t_gc`` (4, 4, m) in {G} (None: {G} itself); ``camera``: the canonical
        view (default ``CameraModel.from_config()``); ``depth``: the plane z = depth (m) of
        {G} the view is exact on (default ``camera.view_distance``); ``supersample``:
        samples per canonical pixel along each axis (None: about one per source pixel,
        at most ``MAX_SUPERSAMPLE``).

        ValueError for a non-finite or malformed K, a non-rigid pose, a bad size, depth or
        supersample, or a source camera that does not see the canonical view's part of
        the plane in front of it (it looks away from the plane, or is behind it).
        """
        self.camera = camera or CameraModel.from_config()
        self.k = _intrinsics(k)
        self.width, self.height = _size(width, height)
        self.t_gc = _pose(t_gc)
        cam = self.camera
        self.depth = cam.view_distance if depth is None else float(depth)
        self.homography = plane_homography(self.k, self.t_gc, cam, self.depth)
        if not self.t_gc[2, 3] < self.depth:
            raise ValueError(f"the source camera is {self.t_gc[2, 3]:.4g} m along z_G, not in "
                             f"front of the plane z = {self.depth:.4g} m of {{G}}")
        # the canonical image's outer pixel corners: the view is their convex hull
        corners = np.array([[-0.5, -0.5], [cam.width - 0.5, -0.5],
                            [cam.width - 0.5, cam.height - 0.5], [-0.5, cam.height - 0.5]])
        seen, w = _apply(self.homography, corners)
        if not (w > 1e-9 * self.depth).all():
            raise ValueError("the source camera looks away from the plane z = "
                             f"{self.depth:.4g} m of {{G}}: a corner of the canonical view "
                             "lies behind it")
        self.identity = (self.width, self.height) == (cam.width, cam.height) and bool(
            np.allclose(self.k, cam.K, rtol=0, atol=IDENTITY_TOL)
            and np.allclose(self.t_gc, np.eye(4), rtol=0, atol=IDENTITY_TOL))
        lo, hi = -0.5 - 1e-6, np.array([self.width - 0.5, self.height - 0.5]) + 1e-6
        self.covers_view = bool(((seen >= lo) & (seen <= hi)).all())
        if supersample is None:
            s = int(np.clip(math.ceil(self.source_pixels_per_pixel() - 0.1), 1,
                            MAX_SUPERSAMPLE))
        else:
            s = int(supersample)
            if s < 1 or s != supersample:
                raise ValueError(f"supersample must be a positive integer, got {supersample}")
        self.supersample = s
        # fine pixel i has its centre at canonical u = (i + 0.5) / s - 0.5
        o = (1.0 / s - 1.0) / 2
        fine = self.homography @ np.array([[1.0 / s, 0, o], [0, 1.0 / s, o], [0, 0, 1]])
        ii, jj = np.meshgrid(np.arange(cam.width * s, dtype=float),
                             np.arange(cam.height * s, dtype=float))
        uv, _ = _apply(fine, np.stack([ii, jj], axis=-1))
        self._maps = cv2.convertMaps(uv[..., 0].astype(np.float32),
                                     uv[..., 1].astype(np.float32), cv2.CV_16SC2)

    def source_pixels_per_pixel(self) -> float:
        """Largest length (source px) of one canonical pixel step over the view."""
        cam = self.camera
        u, v = np.meshgrid(np.linspace(-0.5, cam.width - 0.5, 9),
                           np.linspace(-0.5, cam.height - 0.5, 9))
        p = np.stack([u, v], axis=-1)
        q0, _ = _apply(self.homography, p)
        du, _ = _apply(self.homography, p + (1.0, 0.0))
        dv, _ = _apply(self.homography, p + (0.0, 1.0))
        jac = np.stack([du - q0, dv - q0], axis=-1)          # (..., 2, 2) finite differences
        return float(np.linalg.svd(jac, compute_uv=False)[..., 0].max())

    def __call__(self, image: np.ndarray) -> np.ndarray:
        """Canonical view (camera.height, camera.width, 3) uint8 of a source RGB image.

        ``image`` is (height, width, 3) uint8. The source camera itself (the canonical
        one): ``image`` is returned unchanged, the same array. Canonical pixels outside
        the source image repeat its nearest border pixel (an object cut off by the source
        border reaches the canonical border: the contour reads it as cut off). ValueError
        for an image of another shape or type.
        """
        img = np.asarray(image)
        if img.shape != (self.height, self.width, 3) or img.dtype != np.uint8:
            raise ValueError(f"expected a ({self.height}, {self.width}, 3) uint8 image from "
                             f"the {self.width}x{self.height} camera, got {img.dtype} "
                             f"{img.shape}")
        if self.identity:
            return image
        fine = cv2.remap(img, self._maps[0], self._maps[1], cv2.INTER_LINEAR,
                         borderMode=cv2.BORDER_REPLICATE)
        if self.supersample == 1:
            return fine
        cam = self.camera
        return cv2.resize(fine, (cam.width, cam.height), interpolation=cv2.INTER_AREA)


def render_polygon(poly_g: np.ndarray, k: np.ndarray, width: int, height: int,
                   t_gc: np.ndarray | None = None, depth: float | None = None,
                   supersample: int = 4) -> np.ndarray:
    """Reference view (height, width, 3) uint8 RGB of a cross-section in any pinhole camera.

    The polygon ``poly_g`` (N, 2) lies on the plane z = ``depth`` (m, default the
    canonical ``view_distance``) of {G}; the camera has intrinsics ``k`` (3, 3) and
    optical-frame pose ``t_gc`` (4, 4) in {G}. Object colour inside, table colour outside
    (``config/objects.yaml``), blended by the coverage of a ``supersample`` x finer fill,
    as :meth:`CameraModel.render_polygon` (which this reproduces for the canonical
    camera). ValueError when a vertex is not in front of the camera.
    """
    k_s, t = _intrinsics(k), _pose(t_gc)
    w, h = _size(width, height)
    s = int(supersample)
    if s < 1 or s != supersample:
        raise ValueError(f"supersample must be a positive integer, got {supersample}")
    d = CameraModel.from_config().view_distance if depth is None else float(depth)
    p = np.asarray(poly_g, dtype=float)
    pts = np.concatenate([p, np.full((len(p), 1), d), np.ones((len(p), 1))], axis=1)
    x_c = (pts @ np.linalg.inv(t).T)[:, :3]
    if not (x_c[:, 2] > 0).all():
        raise ValueError("a vertex of the polygon is not in front of the camera")
    q = x_c @ k_s.T
    uv = q[:, :2] / q[:, 2:]
    fine = (uv + 0.5) * s - 0.5                      # camera pixels -> fine pixel grid
    # cv2.fillPoly fills pixels whose centre is within about half a pixel of the polygon:
    # erode by that half pixel so that coverage is unbiased (as CameraModel.render_polygon)
    region = shapely.Polygon(fine).buffer(-0.5, join_style="mitre")
    shift = 8
    rings = [np.round(np.asarray(g.exterior.coords)[:-1] * (1 << shift)).astype(np.int32)
             for g in getattr(region, "geoms", [region]) if not g.is_empty]
    mask = np.zeros((h * s, w * s), np.uint8)
    if rings:
        cv2.fillPoly(mask, [r.reshape(-1, 1, 2) for r in rings], 255, cv2.LINE_8, shift)
    if s > 1:
        mask = cv2.resize(mask, (w, h), interpolation=cv2.INTER_AREA)
    cover = mask[..., None].astype(np.float32) / 255.0
    obj, table = colours_rgb()
    return np.round(cover * obj + (1.0 - cover) * table).astype(np.uint8)
