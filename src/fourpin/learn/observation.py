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
"""

from __future__ import annotations

import cv2
import numpy as np

from fourpin.vision.camera import CameraModel, colours_rgb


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

    def __call__(self, rgb: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Return the observation image and the frame (x, y, theta) of {C} in {V} (m, rad).

        Raises ValueError for a non-RGB-uint8 image or (canonical) when no object is seen.
        """
        img = np.asarray(rgb)
        if img.dtype != np.uint8 or img.ndim != 3 or img.shape[2] != 3:
            raise ValueError(f"expected an RGB uint8 image (H, W, 3), got {img.dtype} {img.shape}")
        if not self.canonical:
            return self._resize(img), np.zeros(3)
        cam = self.camera.resize((img.shape[1], img.shape[0]))
        u, v, theta = self._moments(img)
        m = cv2.getRotationMatrix2D((u, v), np.degrees(theta), 1.0)
        m[:, 2] += np.array([cam.cx, cam.cy]) - np.array([u, v])
        side = img.shape[1]
        if self.crop is not None:  # output only the central crop: shift it to the corner
            side = min(int(round(self.crop / cam.metres_per_pixel)), img.shape[1])
            m[:, 2] -= np.array([cam.cx, cam.cy]) - (side - 1) / 2
        warped = cv2.warpAffine(img, m, (side, side), flags=cv2.INTER_LINEAR,
                                borderMode=cv2.BORDER_CONSTANT, borderValue=self._table)
        x, y, _ = cam.unproject(np.array([u, v]))
        return self._resize(warped), np.array([x, y, theta])

    def _resize(self, img: np.ndarray) -> np.ndarray:
        if img.shape[:2] == (self.size, self.size):
            return np.ascontiguousarray(img)
        return cv2.resize(img, (self.size, self.size), interpolation=cv2.INTER_AREA)

    def _moments(self, img: np.ndarray) -> tuple[float, float, float]:
        """Centroid (u, v) px and principal-axis angle (rad, {V} = image axes) of the object."""
        grey = img.astype(np.float32).mean(axis=2)
        w = np.clip((self._table_grey - grey) / (self._table_grey - self._obj_grey), 0.0, 1.0)
        w[w < 0.5] = 0.0  # table pixels (shading, noise) carry no weight
        mo = cv2.moments(w)
        if mo["m00"] < 4.0:
            raise ValueError("no object found in the image (nothing darker than the table)")
        u, v = mo["m10"] / mo["m00"], mo["m01"] / mo["m00"]
        theta = 0.5 * np.arctan2(2 * mo["mu11"], mo["mu20"] - mo["mu02"])
        vv, uu = np.nonzero(w)
        along = (uu - u) * np.cos(theta) + (vv - v) * np.sin(theta)
        if float(np.sum(w[vv, uu] * along**3)) < 0:
            theta += np.pi
        return float(u), float(v), float((theta + np.pi) % (2 * np.pi) - np.pi)


def compose(frame: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """Pose (x, y, theta) given in {C} -> the same pose in {V}, with {C} = ``frame`` in {V}."""
    cx, cy, ct = np.asarray(frame, dtype=float)
    x, y, t = np.asarray(pose, dtype=float)
    c, s = np.cos(ct), np.sin(ct)
    theta = (ct + t + np.pi) % (2 * np.pi) - np.pi
    return np.array([cx + c * x - s * y, cy + s * x + c * y, theta])
