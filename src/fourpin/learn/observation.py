"""From the camera's RGB top view to the policy's observation image and its frame.

``canonical: true`` (config/learn.yaml ``dataset``) centres and aligns the view before it
is encoded: the object's pixels (darker than half-way between the table and object
colours of config/objects.yaml) give, by image moments at full resolution, the area
centroid and the principal axis; the image is rotated and shifted so that the centroid
lies at the image centre and the principal axis along +u (the sign chosen so that the
third moment along the axis is >= 0), cropped to the central ``crop`` x ``crop`` m of the
object-top plane (finer pixels for the shape) and area-resized to ``image_size``. The canonical
frame {C} = (x, y, theta) in the view frame {V} (m, rad) goes with the image: the policy
acts in {C}, so it learns shape -> grasp without having to localise the object. With
``canonical: false`` the image is only resized and {C} = {V}.

The observation also carries the silhouette's **support function** in {C}:
``support[k] = max over the object's pixels of (x cos t_k + y sin t_k)`` (m) at
``t_k = k * 2 pi / SUPPORT_ANGLES``, from the convex hull of the object's pixel centres at
full resolution. It sizes the action (:class:`fourpin.learn.action.ActionMap`): the
extent of the object along any direction is ``h(t) + h(t + pi)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from fourpin.planar import wrap_angle
from fourpin.vision.camera import CameraModel, colours_rgb

SUPPORT_ANGLES = 72  # 5 degree steps over the full turn


@dataclass(frozen=True)
class Observation:
    """Observation ``image`` (uint8 (S, S, 3)), ``frame`` {C} in {V} (x, y, theta; m, rad)
    and the silhouette's ``support`` function in {C} (SUPPORT_ANGLES,) (m)."""

    image: np.ndarray
    frame: np.ndarray
    support: np.ndarray


def support_function(points: np.ndarray) -> np.ndarray:
    """h(t_k) = max_i (x_i cos t_k + y_i sin t_k) (m) of (M, 2) points, SUPPORT_ANGLES values."""
    t = np.arange(SUPPORT_ANGLES) * (2 * np.pi / SUPPORT_ANGLES)
    return (np.asarray(points, float) @ np.stack([np.cos(t), np.sin(t)])).max(axis=0)


def support_at(support: np.ndarray, theta: np.ndarray | float) -> np.ndarray:
    """Linearly interpolated support function at angle(s) ``theta`` (rad, periodic)."""
    s = np.mod(np.asarray(theta, float) / (2 * np.pi) * SUPPORT_ANGLES, SUPPORT_ANGLES)
    k = np.floor(s).astype(int)
    f = s - k
    return (1 - f) * support[k % SUPPORT_ANGLES] + f * support[(k + 1) % SUPPORT_ANGLES]


class Observer:
    """RGB image (camera resolution) -> (observation uint8 (S, S, 3), frame {C} in {V})."""

    def __init__(self, image_size: int, canonical: bool, crop: float | None = None,
                 camera: CameraModel | None = None) -> None:
        self.size, self.canonical = int(image_size), bool(canonical)
        self.camera = camera or CameraModel.from_config()
        self.crop = None if crop is None else float(crop)
        if self.crop is not None and not 0 < self.crop:
            raise ValueError(f"crop must be a positive width in m, got {crop}")
        obj, table = colours_rgb()
        self._obj_grey = float(obj.astype(float).mean())
        self._table_grey = float(table.astype(float).mean())
        self._table = tuple(int(c) for c in table)

    def __call__(self, rgb: np.ndarray, turn: float = 0.0) -> Observation:
        """Return the observation of a camera image (module docstring).

        ``turn`` (rad, canonical only) turns {C} further about its origin: ``pi`` gives
        the view with the principal axis' other sign (what a re-grasp tries). Raises
        ValueError for a non-RGB-uint8 image or when no object is seen.
        """
        return self.observe(rgb, (turn,))[0]

    def observe(self, rgb: np.ndarray, turns: tuple[float, ...]) -> list[Observation]:
        """The observations of one camera image in each of ``turns`` (rad) of {C}, as
        :meth:`__call__` gives them; the segmentation and moments are computed once."""
        img = np.asarray(rgb)
        if img.dtype != np.uint8 or img.ndim != 3 or img.shape[2] != 3:
            raise ValueError(f"expected an RGB uint8 image (H, W, 3), got {img.dtype} {img.shape}")
        cam = self.camera.resize((img.shape[1], img.shape[0]))
        w = self._object_weight(img)
        # the hull of the object's pixel centres = the hull of its outer boundary pixels
        contours, _ = cv2.findContours((w > 0).astype(np.uint8), cv2.RETR_EXTERNAL,
                                       cv2.CHAIN_APPROX_SIMPLE)
        hull = cv2.convexHull(np.concatenate(contours)[:, 0].astype(np.float32))[:, 0]
        hull_v = cam.unproject(hull.astype(float))[:, :2]
        if not self.canonical:
            return [Observation(self._resize(img), np.zeros(3), support_function(hull_v))
                    for _ in turns]
        u, v, theta0 = self._moments(w)
        x, y, _ = cam.unproject(np.array([u, v]))
        side = img.shape[1]
        if self.crop is not None:  # output only the central crop: shift it to the corner
            side = min(int(round(self.crop / cam.metres_per_pixel)), img.shape[1])
        out = []
        for turn in turns:
            theta = float(wrap_angle(theta0 + turn))
            m = cv2.getRotationMatrix2D((u, v), np.degrees(theta), 1.0)
            m[:, 2] += np.array([cam.cx, cam.cy]) - np.array([u, v])
            if self.crop is not None:
                m[:, 2] -= np.array([cam.cx, cam.cy]) - (side - 1) / 2
            warped = cv2.warpAffine(img, m, (side, side), flags=cv2.INTER_LINEAR,
                                    borderMode=cv2.BORDER_CONSTANT, borderValue=self._table)
            frame = np.array([x, y, theta])
            out.append(Observation(self._resize(warped), frame,
                                   support_function(inverse_transform(hull_v, frame))))
        return out

    def _resize(self, img: np.ndarray) -> np.ndarray:
        if img.shape[:2] == (self.size, self.size):
            return np.ascontiguousarray(img)
        return cv2.resize(img, (self.size, self.size), interpolation=cv2.INTER_AREA)

    def _object_weight(self, img: np.ndarray) -> np.ndarray:
        """Per-pixel object weight in [0, 1] (0 on the table); ValueError if no object."""
        grey = cv2.transform(img.astype(np.float32), np.full((1, 3), 1.0 / 3.0))  # mean
        w = np.clip((self._table_grey - grey) / (self._table_grey - self._obj_grey), 0.0, 1.0)
        w[w < 0.5] = 0.0  # table pixels (shading, noise) carry no weight
        if np.count_nonzero(w) < 4:
            raise ValueError("no object found in the image (nothing darker than the table)")
        return w

    @staticmethod
    def _moments(w: np.ndarray) -> tuple[float, float, float]:
        """Centroid (u, v) px and principal-axis angle (rad, {V} = image axes) of the object,
        the axis pointing where the third moment along it is >= 0."""
        mo = cv2.moments(w)
        u, v = mo["m10"] / mo["m00"], mo["m01"] / mo["m00"]
        theta = 0.5 * np.arctan2(2 * mo["mu11"], mo["mu20"] - mo["mu02"])
        c, s = np.cos(theta), np.sin(theta)
        skew = (c**3 * mo["mu30"] + 3 * c * c * s * mo["mu21"] + 3 * c * s * s * mo["mu12"]
                + s**3 * mo["mu03"])
        if skew < 0:
            theta += np.pi
        return float(u), float(v), float(wrap_angle(theta))


def inverse_transform(points: np.ndarray, frame: np.ndarray) -> np.ndarray:
    """(M, 2) points in {V} -> the same points in {C} (m), with {C} = ``frame`` in {V}."""
    cx, cy, ct = np.asarray(frame, dtype=float)
    d = np.asarray(points, dtype=float) - np.array([cx, cy])
    c, s = np.cos(ct), np.sin(ct)
    return np.stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]], axis=1)


def compose(frame: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """Pose (x, y, theta) given in {C} -> the same pose in {V}, with {C} = ``frame`` in {V}."""
    cx, cy, ct = np.asarray(frame, dtype=float)
    x, y, t = np.asarray(pose, dtype=float)
    c, s = np.cos(ct), np.sin(ct)
    theta = wrap_angle(ct + t)
    return np.array([cx + c * x - s * y, cy + s * x + c * y, theta])
