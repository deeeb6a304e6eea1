"""The grasp env (check_env, one-step episodes, Eq. 5 reward) and the action mapping."""

from __future__ import annotations

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from fourpin import config
from fourpin import polygon as P
from fourpin.gripper import pins_from_params
from fourpin.learn.action import ActionScale, execute, object_in_grasp
from fourpin.learn.dataset import make_renderer, sample_view_poses
from fourpin.learn.env import GraspEnv, LatentObservation, Pool
from fourpin.learn.observation import Observer, compose
from fourpin.learn.vae import ConvVAE, Encoder, VAEConfig
from fourpin.random_objects import training_set

SIZE = 32


@pytest.fixture(scope="module")
def pool() -> Pool:
    polys = training_set(4)
    rng = np.random.default_rng(0)
    ids = np.arange(12) % len(polys)
    poses = sample_view_poses(polys, ids, config.load("learn")["view"], rng)
    render, observe = make_renderer("model"), Observer(SIZE, canonical=True, crop=0.096)
    obs = [observe(render(polys[i], p)) for i, p in zip(ids, poses, strict=True)]
    images, frames = np.stack([o[0] for o in obs]), np.stack([o[1] for o in obs])
    return Pool(images, frames, ids, poses, polys)


def test_check_env_image_and_latent(pool: Pool) -> None:
    env = GraspEnv(pool, config.load("learn")["env"])
    check_env(env, skip_render_check=True)
    latent = LatentObservation(env, Encoder(ConvVAE(VAEConfig(SIZE, 8))))
    check_env(latent, skip_render_check=True)
    obs, _ = latent.reset(seed=1)
    assert obs.shape == (8,) and obs.dtype == np.float32


def test_one_step_episode_reward_is_the_executed_grasp(pool: Pool) -> None:
    env = GraspEnv(pool, config.load("learn")["env"])
    env.reset(seed=3, options={"index": 5})
    action = env.action_space.sample()
    _, reward, terminated, truncated, info = env.step(action)
    assert terminated and not truncated
    oid = int(pool.object_ids[5])
    phys = env.scale.to_physical(action)
    phys[3:] = compose(pool.frames[5], phys[3:])
    out = execute(pool.scorer(oid), pool.polygons[oid], phys, pool.view_poses[5],
                  env.collision_penalty)
    assert reward == pytest.approx(out.reward)
    assert info["form_closure"] == out.form_closure and info["object_id"] == oid
    if info["form_closure"]:
        assert reward > 1.0


def test_action_scale_round_trip_and_ranges() -> None:
    scale = ActionScale.from_config(config.load("learn")["env"])
    a = np.random.default_rng(0).uniform(-1, 1, (50, 6))
    np.testing.assert_allclose(scale.to_normalised(scale.to_physical(a)), a, atol=1e-12)
    np.testing.assert_allclose(scale.to_physical(-np.ones(6)), scale.low)
    np.testing.assert_allclose(scale.to_physical(3 * np.ones(6)), scale.high)  # clipped
    with pytest.raises(ValueError, match="grasp_offset"):
        ActionScale.from_config({"grasp_offset": 0.0, "grasp_rotation": 1.0})


def test_object_in_grasp_composes_frames() -> None:
    rng = np.random.default_rng(1)
    poly = training_set(1)[0]
    for _ in range(20):
        view_pose = rng.uniform([-0.02, -0.02, -np.pi], [0.02, 0.02, np.pi])
        grasp = rng.uniform([-0.02, -0.02, -np.pi / 2], [0.02, 0.02, np.pi / 2])
        in_view = P.transform(poly, *view_pose)
        in_grasp = P.inverse_transform_points(in_view, *grasp)
        np.testing.assert_allclose(P.transform(poly, *object_in_grasp(view_pose, grasp)),
                                   in_grasp, atol=1e-12)


def test_collision_when_a_pin_lands_on_the_object(pool: Pool) -> None:
    import shapely

    env = GraspEnv(pool, config.load("learn")["env"])
    oid = int(pool.object_ids[0])
    poly = pool.polygons[oid]
    inside = np.array(shapely.Polygon(poly).point_on_surface().coords[0])
    phys = np.r_[0.04, 0.04, 0.0, 0.0, 0.0, 0.0]          # grasp frame = view frame
    f1 = pins_from_params(np.array([0.04, 0.04, env.gripper.ranges["q"][1], 0.0]))[0]
    out = execute(pool.scorer(oid), poly, phys, np.r_[f1 - inside, 0.0], 0.05)
    assert out.collided and out.reward < -0.05 and not out.form_closure
    # the same object away from every pin of the open palms descends freely
    free = execute(pool.scorer(oid), poly, phys, np.r_[-P.centroid(poly), 0.0], 0.05)
    assert not free.collided
