"""Image -> cross-section: recover the object's polygon in {G} from a top-view image.

The object and the table have the colours of ``config/objects.yaml`` (``colours``); each
pixel gets an objectness in [0, 1] (its place on the table -> object colour line), which
reads blended edges of anti-aliased renders as partial coverage. The map is upsampled and
cut at 0.5; the largest region's outer contour (through boundary pixel centres, half a fine
pixel inside the edge) is simplified with ``cv2.approxPolyDP``, moved out by half a fine
pixel, unprojected onto the object-top plane and validated with
:func:`fourpin.polygon.as_polygon`. Lengths in metres.
"""

from __future__ import annotations

import cv2
import numpy as np
import shapely

from fourpin.polygon import as_polygon
from fourpin.vision.camera import CameraModel, colours_rgb


def objectness(rgb: np.ndarray, object_rgb: np.ndarray | None = None,
               table_rgb: np.ndarray | None = None) -> np.ndarray:
    """float32 (H, W) in [0, 1]: each pixel's position on the table -> object colour line.

    0 is the table colour, 1 the object colour; an edge pixel half covered by the object
    reads about 0.5. Colours default to ``config/objects.yaml``.
    """
    img = np.asarray(rgb)
    if img.ndim != 3 or img.shape[2] < 3:
        raise ValueError(f"expected an (H, W, 3) RGB image, got shape {img.shape}")
    obj_c, table_c = colours_rgb()
    obj_c = (obj_c if object_rgb is None else np.asarray(object_rgb)).astype(np.float32)
    table_c = (table_c if table_rgb is None else np.asarray(table_rgb)).astype(np.float32)
    axis = obj_c - table_c
    t = (img[..., :3].astype(np.float32) - table_c) @ axis / float(axis @ axis)
    return np.clip(t, 0.0, 1.0)


def polygon_from_image(rgb: np.ndarray, camera: CameraModel, *, epsilon_px: float = 0.5,
                       max_vertices: int = 64, depth: float | None = None,
                       object_rgb: np.ndarray | None = None,
                       table_rgb: np.ndarray | None = None,
                       min_area_px: float = 20.0, upsample: int = 4) -> np.ndarray:
    """Cross-section (N, 2) CCW in {G} (m) of the object seen in a top-view RGB image.

    ``camera`` must match the image's resolution (use ``camera.resize``). The objectness
    map (:func:`objectness`) is upsampled ``upsample`` x (bilinear) and cut at 0.5 for a
    sub-pixel edge; the contour is simplified with a tolerance of ``epsilon_px`` pixels,
    raised until at most ``max_vertices`` remain; ``depth`` (m, default
    ``camera.view_distance``) is the distance of the object's top face. Raises ValueError
    when the image size does not match the camera, no object region of at least
    ``min_area_px`` pixels is found, the object touches the image border (cut off), or
    the polygon is invalid.
    """
    img = np.asarray(rgb)
    if img.shape[:2] != (camera.height, camera.width):
        raise ValueError(f"image is {img.shape[1]}x{img.shape[0]} px but the camera is "
                         f"{camera.width}x{camera.height}; use camera.resize")
    s = int(upsample)
    if s < 1:
        raise ValueError(f"upsample must be a positive integer, got {upsample}")
    t = objectness(img, object_rgb, table_rgb)
    rows, cols = np.flatnonzero((t >= 0.5).any(axis=1)), np.flatnonzero((t >= 0.5).any(axis=0))
    if not rows.size:
        raise ValueError("no object found in the image (no pixel has the object colour)")
    # Upsample only the box of the pixels at 0.5 or more, with a margin: a bilinear value
    # >= 0.5 needs such a pixel within one pixel, so the cut is the whole map's, cheaper.
    r0, c0 = max(rows[0] - 2, 0), max(cols[0] - 2, 0)
    r1, c1 = min(rows[-1] + 3, camera.height), min(cols[-1] + 3, camera.width)
    t = t[r0:r1, c0:c1]
    if s > 1:
        t = cv2.resize(t, ((c1 - c0) * s, (r1 - r0) * s), interpolation=cv2.INTER_LINEAR)
    mask = (t >= 0.5).astype(np.uint8)
    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE,
                                   offset=(int(c0) * s, int(r0) * s))
    c = max(contours, key=cv2.contourArea)
    found = cv2.contourArea(c) / s ** 2
    if found < min_area_px:
        raise ValueError(f"no object found in the image: largest region {found:.0f} px "
                         f"< {min_area_px:.0f} px")
    xy = c.reshape(-1, 2)
    if (xy.min(axis=0) <= 0).any() or (xy[:, 0] >= camera.width * s - 1).any() \
            or (xy[:, 1] >= camera.height * s - 1).any():
        raise ValueError("the object touches the image border: its contour is cut off")
    eps = float(epsilon_px) * s
    while True:
        approx = cv2.approxPolyDP(c, eps, True).reshape(-1, 2).astype(float)
        if len(approx) <= max_vertices:
            break
        eps *= 1.25
    ring = shapely.Polygon(approx)
    if not ring.is_valid:  # approxPolyDP can pinch a thin part: simplify keeping topology
        ring = shapely.Polygon(xy.astype(float)).simplify(eps, preserve_topology=True)
    grown = ring.buffer(0.5, join_style="mitre")   # boundary pixel centres -> pixel edges
    if not isinstance(grown, shapely.Polygon):
        raise ValueError("recovered contour is not a single polygon")
    fine = np.asarray(grown.exterior.coords)[:-1]
    uv = (fine + 0.5) / s - 0.5                     # fine pixel grid -> camera pixels
    return as_polygon(camera.unproject(uv, depth)[:, :2])
