"""Objects in physics: concave collision geometry, mass, upright stable state, spawning."""

from __future__ import annotations

import numpy as np
import pybullet as pb
import pytest

from fourpin import polygon as P
from fourpin import shapes
from fourpin.sim.objects import ObjectFactory, frame_pose, planar_pose
from fourpin.sim.pybullet_world import World

pytestmark = pytest.mark.physics  # PyBullet bodies


@pytest.fixture(scope="module")
def factory():
    w = World()
    w.add_table()
    f = ObjectFactory(w)
    yield f
    f.close()
    w.close()


def _vertical_ray_hits(world, body, xy_world):
    h = float(world.objects_cfg["height"])
    starts = [[x, y, h + 0.05] for x, y in xy_world]
    ends = [[x, y, h / 2] for x, y in xy_world]
    return np.array([r[0] == body for r in pb.rayTestBatch(starts, ends,
                                                            physicsClientId=world.client)])


@pytest.mark.parametrize("name", shapes.NAMES)
def test_collision_geometry_follows_the_cross_section(factory, name):
    """Rays down onto the object hit exactly where the cross-section is (notches open)."""
    poly = shapes.get(name)
    pose = (0.45, 0.05, 0.7)
    obj = factory.spawn(poly, pose)
    try:
        rng = np.random.default_rng(0)
        pts = rng.uniform(-0.035, 0.035, (300, 2))
        d = P.signed_distance(poly, pts)
        # away from the boundary: Bullet's ray casts see the hulls' default ~1 mm margin
        # (contacts use the 0.1 mm margin of config/sim.yaml)
        pts = pts[np.abs(d) > 0.0015]
        world_xy = (frame_pose(factory.world, obj) @ np.c_[pts, np.zeros((len(pts), 1)),
                                                          np.ones((len(pts), 1))].T).T[:, :2]
        hits = _vertical_ray_hits(factory.world, obj.body, world_xy)
        np.testing.assert_array_equal(hits, P.contains(poly, pts))
    finally:
        factory.remove(obj)


def test_ray_into_the_notch_of_the_h_misses(factory):
    poly = shapes.get("H")
    obj = factory.spawn(poly, (0.45, 0.0, 0.0))
    try:
        # the H's notches open along +-y: (0, +-0.02) is inside a notch, (0, 0) the bar,
        # and the centroid is inside the convex hull either way
        notch = np.array([[0.0, 0.02], [0.0, -0.02]])
        assert not P.contains(poly, notch).any() and P.contains(P._hull(poly), notch).all()
        t = frame_pose(factory.world, obj)
        xy = (t @ np.array([[0.0, 0.02, 0, 1], [0.0, -0.02, 0, 1], [0, 0, 0, 1]]).T).T[:, :2]
        assert list(_vertical_ray_hits(factory.world, obj.body, xy)) == [False, False, True]
    finally:
        factory.remove(obj)


def test_mass_and_upright_stable_state(factory):
    poly = shapes.get("star")
    obj = factory.spawn(poly, (0.5, -0.05, 1.2))
    try:
        rho, h = factory.density, factory.height
        assert obj.mass == pytest.approx(rho * P.area(poly) * h)
        factory.world.step(factory.world.steps_for(1.0))
        t = frame_pose(factory.world, obj)
        assert t[2, 3] == pytest.approx(h, abs=5e-4)          # top face at the height
        assert t[2, 2] == pytest.approx(-1.0, abs=1e-4)       # frame z points down (column)
        x, y, _ = planar_pose(t)
        assert (x, y) == pytest.approx((0.5, -0.05), abs=5e-4)  # standing still
        assert np.arctan2(t[1, 0], t[0, 0]) == pytest.approx(1.2, abs=1e-3)
    finally:
        factory.remove(obj)


def test_random_pose_lies_in_the_spawn_area(factory):
    area = factory.world.cfg["objects"]["spawn_area"]
    rng = np.random.default_rng(5)
    poses = np.array([factory.random_pose(rng) for _ in range(200)])
    for k, key in enumerate(("x", "y", "gamma")):
        assert area[key][0] <= poses[:, k].min() and poses[:, k].max() <= area[key][1]
    assert np.ptp(poses[:, 0]) > 0.5 * (area["x"][1] - area["x"][0])
