"""The in-hand top-view camera rendered by PyBullet's ER_TINY_RENDERER (CPU, headless).

Intrinsics are those of ``fourpin.vision.camera.CameraModel`` (``config/camera.yaml``):
the OpenGL projection is built from K with the OpenCV pixel-centre convention, so a point
the model projects to (u, v) is drawn in column u, row v. TinyRenderer samples one point
per pixel (hard, staircase edges); a camera's pixel integrates the light over its area, so
each image is drawn ``supersample`` x larger and box-averaged (``config/camera.yaml``): edge
pixels blend the object and table colours by coverage, as the reference rasteriser
``CameraModel.render_polygon`` draws them. The optical frame is {G}
(x right = columns, y down = rows, z along the approach axis). Lighting is flat (ambient
only): the object and table keep exactly the colours of ``config/objects.yaml``, which
``fourpin.vision.contour`` segments. Lengths in metres.

:meth:`InHandCamera.render_rgbd` adds the depth image an RGB-D camera gives, registered to
the colour image (the same K and frame): per pixel the z of the nearest surface in its
footprint along the optical axis, m (REP 118), ``inf`` where nothing is within ``far``.

:class:`ThirdPersonCamera` films the cell from beside it (``fourpin animate``).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import cv2
import numpy as np
import pybullet as pb

from fourpin import config
from fourpin import polygon as P
from fourpin.frames import FLIP_X, rot_z, translation
from fourpin.lru import LruCache
from fourpin.sim.objects import ObjectFactory, SimObject, set_frame_pose
from fourpin.sim.pybullet_world import World
from fourpin.vision.camera import CameraModel

_GL_FROM_OPTICAL = np.diag([1.0, -1.0, -1.0, 1.0])  # OpenGL camera: y up, looking along -z


def projection_matrix(camera: CameraModel) -> list[float]:
    """OpenGL projection (column-major 16 floats) reproducing the camera's K exactly."""
    w, h, n, f = camera.width, camera.height, camera.near, camera.far
    m = np.zeros((4, 4))
    m[0, 0] = 2 * camera.fx / w
    # TinyRenderer samples pixel (i, j) at NDC corner offsets, not pixel centres: the
    # half-pixel terms below put model pixel (u, v) on image column u, row v (measured)
    m[0, 2] = 1 - 2 * camera.cx / w
    m[1, 1] = 2 * camera.fy / h
    m[1, 2] = 2 * (camera.cy + 1) / h - 1
    m[2, 2] = -(f + n) / (f - n)
    m[2, 3] = -2 * f * n / (f - n)
    m[3, 2] = -1.0
    return m.T.flatten().tolist()


def view_matrix(t_w_cam: np.ndarray) -> list[float]:
    """OpenGL view matrix (column-major) for an optical-frame camera at world pose (4, 4)."""
    v = np.linalg.inv(np.asarray(t_w_cam, float) @ _GL_FROM_OPTICAL)
    return v.T.flatten().tolist()


class InHandCamera:
    """Renders RGB images of a world from a camera pose with the model's intrinsics."""

    def __init__(self, world: World, camera: CameraModel | None = None,
                 supersample: int | None = None) -> None:
        """Bind to ``world``; ``camera`` defaults to ``CameraModel.from_config()``,
        ``supersample`` (samples per pixel along each axis) to ``config/camera.yaml``."""
        self.world = world
        self.model = camera or CameraModel.from_config()
        s = int(config.load("camera")["supersample"] if supersample is None else supersample)
        if s < 1:
            raise ValueError(f"supersample must be a positive integer, got {s}")
        self.supersample = s
        self._proj: dict[tuple[int, int], list[float]] = {}

    def intrinsics(self, size: int | None = None) -> CameraModel:
        """The camera model at ``size`` px square (None: full resolution)."""
        return self.model if size is None else self.model.resize(size)

    def render(self, t_w_cam: np.ndarray, size: int | None = None) -> np.ndarray:
        """(H, W, 3) uint8 RGB image seen from optical-frame pose ``t_w_cam`` (4, 4).

        ``size`` renders a smaller square image (e.g. 64 for training) with K scaled to it.
        """
        return self.render_rgbd(t_w_cam, size)[0]

    def render_rgbd(self, t_w_cam: np.ndarray,
                    size: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(RGB as :meth:`render`, depth (H, W) float32 m: module docstring), one drawing."""
        cam = self.intrinsics(size)
        s = self.supersample
        # the s x finer camera's pixel centres average onto this one's: the same K scaled
        fine = cam.resize((cam.width * s, cam.height * s))
        key = (fine.width, fine.height)
        if key not in self._proj:
            self._proj[key] = projection_matrix(fine)
        _, _, rgba, depth, _ = pb.getCameraImage(
            fine.width, fine.height, viewMatrix=view_matrix(t_w_cam),
            projectionMatrix=self._proj[key], renderer=pb.ER_TINY_RENDERER, shadow=0,
            lightAmbientCoeff=1.0, lightDiffuseCoeff=0.0, lightSpecularCoeff=0.0,
            flags=pb.ER_NO_SEGMENTATION_MASK, physicsClientId=self.world.client)
        rgb = np.asarray(rgba, np.uint8).reshape(fine.height, fine.width, 4)[..., :3]
        buf = np.asarray(depth, np.float64).reshape(fine.height, fine.width)
        n, f = fine.near, fine.far
        with np.errstate(divide="ignore"):   # the far plane: 1 / 0, no surface
            z = np.where(buf < 1.0, f * n / (f - (f - n) * buf), np.inf)
        # the nearest surface of each pixel's s x s footprint
        z = z.reshape(cam.height, s, cam.width, s).min(axis=(1, 3)).astype(np.float32)
        if s > 1:
            return cv2.resize(rgb, (cam.width, cam.height), interpolation=cv2.INTER_AREA), z
        return rgb.copy(), z


class TopViewRenderer:
    """Physics-free top views for datasets: ``renderer(poly, (x, y, gamma)) -> RGB``.

    A private world holds a table and the object; the camera looks down with the object's
    top face at ``view_distance`` and the object frame at (x, y, gamma) in {G}. Bodies are
    cached per cross-section (the most recent ``cache_size``).
    """

    def __init__(self, camera: CameraModel | None = None, size: int | None = None,
                 cache_size: int = 16, supersample: int | None = None) -> None:
        """Build the world; ``size`` renders square images of that many pixels,
        ``supersample`` as :class:`InHandCamera`'s."""
        self.world = World(gravity=False)
        try:
            self.camera = InHandCamera(self.world, camera, supersample)
        except ValueError:
            self.world.close()
            raise
        self.world.add_table()
        self.size = size
        self.objects = ObjectFactory(self.world)
        if int(cache_size) < 1:
            raise ValueError(f"cache_size must be >= 1, got {cache_size}")
        self.cache_size = int(cache_size)
        self._cache: LruCache[bytes, SimObject] = LruCache(self.cache_size,
                                                           on_evict=self.objects.remove)
        cx, cy = self.world.cfg["table"]["centre_xy"]
        h = self.objects.height
        d = self.camera.model.view_distance
        self.t_w_cam = translation(cx, cy, h + d) @ FLIP_X

    def _object(self, poly: np.ndarray) -> SimObject:
        key = np.ascontiguousarray(poly, float).tobytes()
        return self._cache.get(key, lambda: self.objects.spawn(
            P.as_polygon(poly, check_span=False), (0.0, 0.0, 0.0)))

    def __call__(self, poly: np.ndarray, pose: np.ndarray) -> np.ndarray:
        """Render the cross-section ``poly`` (object frame, m) at ``pose`` (x, y, gamma) in {G}."""
        obj = self._object(poly)
        hidden = [o for o in self._cache.values() if o is not obj]
        for o in hidden:  # park the other cached bodies out of view
            set_frame_pose(self.world, o, translation(0.0, 0.0, -10.0) @ FLIP_X)
        x, y, gamma = np.asarray(pose, float)
        d = self.camera.model.view_distance
        set_frame_pose(self.world, obj, self.t_w_cam @ translation(x, y, d) @ rot_z(gamma))
        return self.camera.render(self.t_w_cam, self.size)

    def close(self) -> None:
        """Release the private world."""
        self.objects.close()
        self.world.close()


class ThirdPersonCamera:
    """A camera fixed beside the cell, looking at a point: ``third_person`` of
    ``config/camera.yaml``. TinyRenderer (CPU, headless) shaded by its light, no shadows:
    the arm, the pins and the object read in 3D at ~20 ms per 320x240 frame."""

    def __init__(self, world: World, target: Sequence[float], width: int, height: int,
                 cfg: dict[str, Any] | None = None) -> None:
        """Look at ``target`` (x, y, z) m in {W} from ``eye_offset`` away; images of
        ``width`` x ``height`` px."""
        c = cfg or config.load("camera")["third_person"]
        if width < 1 or height < 1:
            raise ValueError(f"image size must be positive, got {width}x{height}")
        self.world, self.width, self.height = world, int(width), int(height)
        aim = np.asarray(target, float)
        eye = aim + np.asarray(c["eye_offset"], float)
        self._view = pb.computeViewMatrix(eye.tolist(), aim.tolist(), [0.0, 0.0, 1.0],
                                          physicsClientId=world.client)
        self._proj = pb.computeProjectionMatrixFOV(
            float(c["fov_deg"]), self.width / self.height, float(c["near"]), float(c["far"]),
            physicsClientId=world.client)
        self._light = [float(v) for v in c["light_direction"]]
        self._ambient, self._diffuse, self._specular = (float(v) for v in c["light"])

    def render(self) -> np.ndarray:
        """(height, width, 3) uint8 RGB of the world now."""
        _, _, rgba, _, _ = pb.getCameraImage(
            self.width, self.height, viewMatrix=self._view, projectionMatrix=self._proj,
            renderer=pb.ER_TINY_RENDERER, shadow=0, lightDirection=self._light,
            lightAmbientCoeff=self._ambient, lightDiffuseCoeff=self._diffuse,
            lightSpecularCoeff=self._specular, flags=pb.ER_NO_SEGMENTATION_MASK,
            physicsClientId=self.world.client)
        return np.asarray(rgba, np.uint8).reshape(self.height, self.width, 4)[..., :3].copy()
