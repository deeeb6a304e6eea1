"""The grasp env (check_env, one-step episodes, Eq. 5 reward) and the action mapping."""

from __future__ import annotations

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from fourpin import config, shapes
from fourpin import polygon as P
from fourpin.gqs import GraspScorer
from fourpin.gripper import pins_from_params
from fourpin.learn.action import ActionMap, Execution, execute, execute_physical, object_in_grasp
from fourpin.learn.dataset import make_renderer, sample_view_poses
from fourpin.learn.env import GraspEnv, LatentObservation, Pool
from fourpin.learn.observation import Observer, compose, support_function
from fourpin.learn.vae import ConvVAE, Encoder, VAEConfig
from fourpin.planner import plan
from fourpin.random_objects import training_set
from fourpin.sim.disturbance import DisturbanceRig

SIZE = 32


@pytest.fixture(scope="module")
def pool() -> Pool:
    polys = training_set(4)
    rng = np.random.default_rng(0)
    ids = np.arange(12) % len(polys)
    poses = sample_view_poses(polys, ids, config.load("learn")["view"], rng)
    render, observe = make_renderer("model"), Observer(SIZE, canonical=True, crop=0.096)
    obs = [observe(render(polys[i], p)) for i, p in zip(ids, poses, strict=True)]
    return Pool(np.stack([o.image for o in obs]), np.stack([o.frame for o in obs]),
                np.stack([o.support for o in obs]), ids, poses, polys)


def test_check_env_image_and_latent(pool: Pool) -> None:
    env = GraspEnv(pool, config.load("learn")["env"])
    check_env(env, skip_render_check=True)
    latent = LatentObservation(env, Encoder(ConvVAE(VAEConfig(SIZE, 8))))
    check_env(latent, skip_render_check=True)
    obs, _ = latent.reset(seed=1)
    assert obs.shape == (8,) and obs.dtype == np.float32
    # the precomputed pool latents are the encoder's own
    fast = LatentObservation(env, latent.encoder, precompute=True)
    for i in (0, 7):
        np.testing.assert_allclose(fast.reset(options={"index": i})[0],
                                   latent.encoder(pool.images[i]), rtol=1e-5, atol=1e-6)


def test_one_step_episode_reward_is_the_executed_grasp(pool: Pool) -> None:
    env = GraspEnv(pool, {**config.load("learn")["env"], "execution": "analytic"})
    env.reset(seed=3, options={"index": 5})
    action = env.action_space.sample()
    _, reward, terminated, truncated, info = env.step(action)
    assert terminated and not truncated
    oid = int(pool.object_ids[5])
    phys = env.action_map.to_physical(action, pool.supports[5])
    phys[3:] = compose(pool.frames[5], phys[3:])
    out = execute(pool.scorer(oid), pool.polygons[oid], phys, pool.view_poses[5],
                  env.collision_penalty)
    assert reward == pytest.approx(out.reward)
    assert info["form_closure"] == out.form_closure and info["object_id"] == oid
    if info["form_closure"]:
        assert reward > 1.0


def test_action_map_is_relative_to_the_silhouette() -> None:
    env_cfg = config.load("learn")["env"]
    amap = ActionMap.from_config(env_cfg)
    # a 0.05 x 0.03 m rectangle whose extents are centred at (0.004, -0.002) in {C}
    rect = np.array([[-0.025, -0.015], [0.025, -0.015], [0.025, 0.015], [-0.025, 0.015]])
    support = support_function(rect + [0.004, -0.002])
    p1, p2, r, gx, gy, th = amap.to_physical(np.zeros(6), support)
    pr = env_cfg["prior"]
    np.testing.assert_allclose([p1, p2, r, gx, gy, th],
                               [0.05 * pr["p_scale"]] * 2 + [0.0, 0.004, -0.002, 0.0], atol=1e-9)
    # theta = pi/2: the grasp's x axis runs along the rectangle's short side
    a = np.r_[1.0, -1.0, 0.0, 0.0, 0.0, 1.0]
    p1, p2, r, gx, gy, th = amap.to_physical(a, support)
    assert th == pytest.approx(env_cfg["grasp_rotation"])
    assert p1 == pytest.approx(np.clip(0.03 * (pr["p_scale"] + pr["p_span"]), 0.01, 0.08))
    assert p2 == pytest.approx(max(0.03 * (pr["p_scale"] - pr["p_span"]), 0.01))
    np.testing.assert_allclose([gx, gy], [0.004, -0.002], atol=1e-9)
    # out-of-range actions are clipped, and every output lies in the gripper's ranges
    wild = amap.to_physical(np.full(6, 5.0), support)
    np.testing.assert_allclose(wild, amap.to_physical(np.ones(6), support))
    with pytest.raises(ValueError, match="grasp_rotation"):
        ActionMap.from_config({**env_cfg, "grasp_rotation": 0.0})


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


@pytest.mark.physics
def test_physical_execution_scores_the_pose_the_simulated_close_reaches() -> None:
    cube = shapes.get("cube")
    g = plan(cube)
    scorer, rig = GraspScorer(cube), DisturbanceRig()
    try:
        p = g.params
        # the view frame is {G}: the object starts at the planned valley floor
        out = execute_physical(rig, scorer, cube, np.r_[p.p1, p.p2, p.r, 0.0, 0.0, 0.0],
                               np.asarray(g.pose), 0.05)
        assert out.success and out.form_closure and out.reward > 1.0
        assert out.params.q == pytest.approx(p.q, abs=1e-4)
        # beside the palms: they close on nothing, the reward is minus the pins' gaps
        away = execute_physical(rig, scorer, cube, np.r_[p.p1, p.p2, p.r, 0.0, 0.0, 0.0],
                                np.r_[0.07, 0.0, 0.0], 0.05)
        assert not away.success and not away.form_closure and not away.collided
        assert away.reward < -0.1
    finally:
        rig.close()


@pytest.mark.physics
def test_env_with_physical_execution(pool: Pool) -> None:
    env_cfg = {**config.load("learn")["env"], "execution": "physical"}
    env = GraspEnv(pool, env_cfg)
    try:
        check_env(env, skip_render_check=True)
        env.reset(seed=0, options={"index": 2})
        _, reward, terminated, _, info = env.step(np.zeros(6, np.float32))
        assert terminated
        if not info["success"]:    # a pin does not touch: minus its gap
            assert reward < 0.0 and not info["form_closure"]
        if info["form_closure"]:
            assert info["success"] and reward > 1.0
    finally:
        env.close()
    with pytest.raises(ValueError, match="env.execution"):
        Execution({**env_cfg, "execution": "webots"})
