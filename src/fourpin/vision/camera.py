"""Pinhole model of the in-hand top-view camera (``config/camera.yaml``).

The camera sits at the origin of the gripper frame {G} looking along +z_G; its optical
frame has {G}'s axes, so image columns (u) grow with x_G and rows (v) with y_G. Square
pixels, one field of view for both axes: ``fx = fy = (width / 2) / tan(fov / 2)``.
Pixel coordinates follow OpenCV and ROS ``camera_info``: the centre of the pixel in
column i, row j is (u, v) = (i, j), so the principal point is ((width - 1) / 2,
(height - 1) / 2) and the image spans u in [-0.5, width - 0.5]. Lengths in metres.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import cv2
import numpy as np
import shapely

from fourpin import config


def colours_rgb() -> tuple[np.ndarray, np.ndarray]:
    """(object, table) colours as uint8 RGB from ``config/objects.yaml`` ``colours``."""
    c = config.load("objects")["colours"]
    def to8(rgba: list[float]) -> np.ndarray:
        return np.round(np.clip(np.asarray(rgba[:3], float), 0, 1) * 255).astype(np.uint8)
    return to8(c["object_rgba"]), to8(c["table_rgba"])


@dataclass(frozen=True)
class CameraModel:
    """Intrinsics and view geometry of the top-view camera (pixels, radians, metres)."""

    width: int
    height: int
    fov: float              # rad, horizontal = vertical field of view
    view_distance: float    # m, camera centre -> object top face during the pre-grasp view
    near: float = 0.01      # m, clipping planes (for renderers)
    far: float = 1.0

    def __post_init__(self) -> None:
        """Refuse non-positive sizes, a field of view outside (0, pi) and a bad distance."""
        if self.width < 1 or self.height < 1:
            raise ValueError(f"camera size must be positive, got {self.width}x{self.height}")
        if not 0 < self.fov < np.pi:
            raise ValueError(f"camera field of view must be in (0, pi) rad, got {self.fov}")
        if not self.view_distance > 0:
            raise ValueError(f"camera view_distance must be positive, got {self.view_distance}")

    @classmethod
    def from_config(cls) -> CameraModel:
        """The camera of ``config/camera.yaml`` (full resolution)."""
        c = config.load("camera")
        return cls(int(c["width"]), int(c["height"]), float(np.radians(c["fov_deg"])),
                   float(c["view_distance"]), float(c["near"]), float(c["far"]))

    @property
    def fx(self) -> float:
        """Horizontal focal length (px)."""
        return (self.width / 2) / np.tan(self.fov / 2)

    @property
    def fy(self) -> float:
        """Vertical focal length (px); square pixels: the same field of view vertically."""
        return (self.height / 2) / np.tan(self.fov / 2)

    @property
    def cx(self) -> float:
        """Principal point column (px, pixel centres at integers)."""
        return (self.width - 1) / 2

    @property
    def cy(self) -> float:
        """Principal point row (px)."""
        return (self.height - 1) / 2

    @property
    def K(self) -> np.ndarray:  # noqa: N802 (the standard name of the intrinsic matrix)
        """3x3 intrinsic matrix (ROS camera_info ``k``, OpenCV camera matrix)."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @property
    def metres_per_pixel(self) -> float:
        """Size (m) of one pixel on the object-top plane z = view_distance."""
        return self.view_distance / self.fx

    def resize(self, size: int | tuple[int, int]) -> CameraModel:
        """The same camera at another resolution (``size`` px square, or (width, height))."""
        w, h = (size, size) if np.isscalar(size) else size
        return replace(self, width=int(w), height=int(h))

    def project(self, points_G: np.ndarray) -> np.ndarray:
        """(..., 3) points in {G} (m) -> (..., 2) pixel coordinates (u, v).

        (..., 2) points are taken on the object-top plane z = view_distance. Raises
        ValueError for points not in front of the camera (z <= 0).
        """
        p = np.asarray(points_G, dtype=float)
        if p.shape[-1] == 2:
            z = np.full(p.shape[:-1], self.view_distance)
        elif p.shape[-1] == 3:
            z = p[..., 2]
        else:
            raise ValueError(f"points must have shape (..., 2) or (..., 3), got {p.shape}")
        if np.any(z <= 0):
            raise ValueError("cannot project points behind the camera (z_G <= 0)")
        return np.stack([self.fx * p[..., 0] / z + self.cx, self.fy * p[..., 1] / z + self.cy],
                        axis=-1)

    def unproject(self, uv: np.ndarray, depth: float | None = None) -> np.ndarray:
        """(..., 2) pixel coordinates -> (..., 3) points in {G} (m) on the plane z = depth.

        ``depth`` defaults to ``view_distance`` (the object-top plane).
        """
        px = np.asarray(uv, dtype=float)
        if px.shape[-1] != 2:
            raise ValueError(f"pixels must have shape (..., 2), got {px.shape}")
        z = self.view_distance if depth is None else float(depth)
        x = (px[..., 0] - self.cx) / self.fx * z
        y = (px[..., 1] - self.cy) / self.fy * z
        return np.stack([x, y, np.full_like(x, z)], axis=-1)

    def render_polygon(self, poly_G: np.ndarray, size: int | tuple[int, int] | None = None,
                       supersample: int = 4) -> np.ndarray:
        """Reference top view: the cross-section (N, 2) in {G} (m) at z = view_distance.

        Returns (height, width, 3) uint8 RGB: the object colour inside the polygon and the
        table colour elsewhere (``config/objects.yaml``), blended by pixel coverage.
        Coverage is the box average of a ``supersample`` x finer binary fill of the pixels
        whose centres lie inside the polygon. ``size`` renders
        the camera resized to that resolution.
        """
        cam = self if size is None else self.resize(size)
        s = int(supersample)
        if s < 1:
            raise ValueError(f"supersample must be a positive integer, got {supersample}")
        fine = cam.resize((cam.width * s, cam.height * s))
        # cv2.fillPoly fills every pixel whose centre is within about half a pixel of the
        # polygon: erode by that half pixel so coverage is unbiased
        region = shapely.Polygon(fine.project(np.asarray(poly_G, dtype=float)))
        region = region.buffer(-0.5, join_style="mitre")
        shift = 8  # fixed-point bits: sub-pixel vertex positions
        rings = [np.round(np.asarray(g.exterior.coords)[:-1] * (1 << shift)).astype(np.int32)
                 for g in getattr(region, "geoms", [region]) if not g.is_empty]
        mask = np.zeros((fine.height, fine.width), np.uint8)
        if rings:
            cv2.fillPoly(mask, [r.reshape(-1, 1, 2) for r in rings], 255, cv2.LINE_8, shift)
        if s > 1:
            mask = cv2.resize(mask, (cam.width, cam.height), interpolation=cv2.INTER_AREA)
        cover = mask[..., None].astype(np.float32) / 255.0
        obj, table = colours_rgb()
        return np.round(cover * obj + (1.0 - cover) * table).astype(np.uint8)
