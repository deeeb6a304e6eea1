"""The observation pipeline: canonical centring/alignment and its frame {C} in {V}."""

from __future__ import annotations

import numpy as np
import pytest

from fourpin import polygon as P
from fourpin.learn.observation import (
    Observer,
    compose,
    inverse_transform,
    support_at,
    support_function,
)
from fourpin.random_objects import training_set
from fourpin.vision.camera import CameraModel

CROP = 0.096


def _dark(img: np.ndarray) -> np.ndarray:
    return img.mean(axis=2) < 128


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_canonical_image_is_the_object_drawn_in_its_frame(seed: int) -> None:
    cam = CameraModel.from_config()
    obs = Observer(64, canonical=True, crop=CROP, camera=cam)
    rng = np.random.default_rng(seed)
    poly = training_set(5)[seed]
    pose = np.r_[rng.uniform(-0.02, 0.02, 2), rng.uniform(-np.pi, np.pi)]
    ob = obs(cam.render_polygon(P.transform(poly, *pose)))
    img, frame = ob.image, ob.frame
    # The object in {C} coordinates, drawn by a camera whose field of view is the crop.
    in_c = P.inverse_transform_points(P.transform(poly, *pose), *frame)
    side = round(CROP / cam.metres_per_pixel)
    small = CameraModel(64, 64, 2 * np.arctan(side * cam.metres_per_pixel / 2 / cam.view_distance),
                        cam.view_distance)
    ref = _dark(small.render_polygon(in_c))
    got = _dark(img)
    iou = (ref & got).sum() / (ref | got).sum()
    assert iou > 0.9
    # its centroid is the frame origin: {C} is centred on the object
    np.testing.assert_allclose(frame[:2], P.transform(P.centroid(poly)[None], *pose)[0],
                               atol=2e-4)
    # the support function is the polygon's, in {C}, within a pixel
    np.testing.assert_allclose(ob.support, support_function(in_c), atol=1.5 * cam.metres_per_pixel)


def test_same_object_any_pose_gives_the_same_canonical_image() -> None:
    cam = CameraModel.from_config()
    obs = Observer(64, canonical=True, crop=CROP, camera=cam)
    poly = training_set(1)[0]
    a = obs(cam.render_polygon(P.transform(poly, 0.01, -0.005, 0.3))).image
    b = obs(cam.render_polygon(P.transform(poly, -0.015, 0.01, 2.5))).image
    da, db = _dark(a), _dark(b)
    assert (da & db).sum() / (da | db).sum() > 0.9


def test_a_turned_view_is_the_canonical_one_seen_from_the_other_end() -> None:
    cam = CameraModel.from_config()
    obs = Observer(64, canonical=True, crop=CROP, camera=cam)
    img = cam.render_polygon(P.transform(training_set(3)[2], 0.004, -0.01, 1.1))
    ob, turned = obs(img), obs(img, np.pi)
    np.testing.assert_allclose(turned.frame[:2], ob.frame[:2])
    assert abs((turned.frame[2] - ob.frame[2]) % (2 * np.pi) - np.pi) < 1e-9
    da, dt = _dark(np.rot90(ob.image, 2)), _dark(turned.image)
    assert (da & dt).sum() / (da | dt).sum() > 0.95
    # the same silhouette: the support function is shifted by half a turn
    np.testing.assert_allclose(turned.support, np.roll(ob.support, len(ob.support) // 2),
                               atol=1.5 * cam.metres_per_pixel)


def test_compose_and_inverse_match_polygon_transform() -> None:
    rng = np.random.default_rng(3)
    for _ in range(10):
        frame, pose = rng.uniform(-1, 1, 3), rng.uniform(-1, 1, 3)
        point = rng.uniform(-0.05, 0.05, (1, 2))
        via = P.transform(P.transform(point, *pose), *frame)
        np.testing.assert_allclose(P.transform(point, *compose(frame, pose)), via, atol=1e-12)
        np.testing.assert_allclose(inverse_transform(via, frame), P.transform(point, *pose),
                                   atol=1e-12)


def test_support_interpolation() -> None:
    square = np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]])
    h = support_function(square)
    t = np.array([0.0, np.pi / 4, np.pi / 2, 2 * np.pi + 0.3])
    np.testing.assert_allclose(support_at(h, t[:3]), [1.0, np.sqrt(2), 1.0], atol=1e-12)
    assert support_at(h, t[3]) == pytest.approx(support_at(h, 0.3))


def test_plain_observation_and_errors() -> None:
    cam = CameraModel.from_config()
    img = cam.render_polygon(training_set(1)[0])
    ob = Observer(32, canonical=False, camera=cam)(img)
    assert ob.image.shape == (32, 32, 3) and np.all(ob.frame == 0)
    np.testing.assert_allclose(ob.support, support_function(training_set(1)[0]),
                               atol=1.5 * cam.metres_per_pixel)
    with pytest.raises(ValueError, match="no object"):
        Observer(32, canonical=True, camera=cam)(np.full_like(img, 230))
    with pytest.raises(ValueError, match="RGB uint8"):
        Observer(32, canonical=True, camera=cam)(img.astype(float))


@pytest.mark.physics
def test_sim_camera_gives_the_training_observation() -> None:
    """The PyBullet camera (run time) and the reference rasteriser (training images) agree."""
    from fourpin.learn.dataset import make_renderer

    obs = Observer(64, canonical=True, crop=CROP)
    model, sim = make_renderer("model"), make_renderer("pybullet")
    rng = np.random.default_rng(4)
    for poly in training_set(3):
        pose = np.r_[rng.uniform(-0.02, 0.02, 2), rng.uniform(-np.pi, np.pi)]
        a, b = obs(model(poly, pose)), obs(sim(poly, pose))
        np.testing.assert_allclose(a.frame[:2], b.frame[:2], atol=2e-4)
        assert abs(a.frame[2] - b.frame[2]) < 0.02
        assert np.abs(a.image.astype(int) - b.image).mean() < 4.0
