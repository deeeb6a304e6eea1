"""Distillation of the aimed grasps into the actor: the inverse action map, the local
targets, the regression, and the command end to end on the shipped policy."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from gymnasium import spaces
from stable_baselines3.common.policies import ActorCriticPolicy

from fourpin import config
from fourpin.learn.action import ActionMap
from fourpin.learn.dataset import resolve
from fourpin.learn.distill import Targets, actor_mean, distill, fit_actor
from fourpin.learn.observation import support_function
from fourpin.learn.policy import GraspPolicy
from fourpin.provenance import file_sha256 as sha256
from fourpin.random_objects import training_set


@pytest.fixture(scope="module")
def action_map() -> ActionMap:
    return ActionMap.from_config(config.load("learn")["env"])


def test_to_normalised_inverts_to_physical(action_map: ActionMap) -> None:
    """Actions -> physical -> normalised gives the actions back, also from the same grasp
    turned by pi (p1 and p2 swapped), which is one grasp."""
    rng = np.random.default_rng(0)
    for poly in training_set(6):
        support = support_function(poly - poly.mean(axis=0))
        for a in rng.uniform(-0.9, 0.9, (20, 6)):
            phys = action_map.to_physical(a, support)
            rng_p = action_map.spec.ranges
            if not (rng_p["p1"][0] < phys[0] < rng_p["p1"][1]
                    and rng_p["p2"][0] < phys[1] < rng_p["p2"][1]
                    and rng_p["r"][0] < phys[2] < rng_p["r"][1]):
                continue     # clipped to the gripper's ranges: no inverse
            np.testing.assert_allclose(action_map.to_normalised(phys, support, near=a[5]), a,
                                       atol=1e-9)
            turned = np.array([phys[1], phys[0], phys[2], phys[3], phys[4], phys[5] + np.pi])
            np.testing.assert_allclose(action_map.to_normalised(turned, support, near=a[5]),
                                       a, atol=1e-9)
            far = action_map.to_normalised(phys, support, near=a[5] - 2 * np.sign(a[5]))
            assert abs(far[5] - a[5]) == pytest.approx(2.0)


def test_local_targets_keep_near_reachable_aims_only() -> None:
    """A view is kept only when its aim is the aim's own (not the planner's), reachable,
    and within the window in p1, p2 and theta; x, y and r may move."""
    prop = np.zeros((6, 6))
    aimed = prop.copy()
    aimed[0, 3:5] = 0.5                 # kept: the pose moves, the setting stays
    aimed[1, 5] = 0.2                   # theta beyond the window
    aimed[2, 0] = -0.15                 # p1 beyond it
    aimed[3, 2] = 1.2                   # out of reach
    t = Targets(np.zeros((6, 4), np.float32), prop, aimed,
                np.array(["aimed"] * 4 + ["planner", "aimed"]))
    assert t.local(0.1).tolist() == [True, False, False, False, False, True]


def _small_policy() -> ActorCriticPolicy:
    torch.manual_seed(0)
    return ActorCriticPolicy(spaces.Box(-5, 5, (8,), np.float32),
                             spaces.Box(-1, 1, (6,), np.float32), lambda _: 3e-4,
                             net_arch=[32, 32])


@pytest.mark.training
def test_fit_actor_regresses_the_mean_and_leaves_the_critic() -> None:
    """The actor's mean approaches a smooth target map; the critic is untouched."""
    rng = np.random.default_rng(1)
    z = rng.normal(size=(2000, 8)).astype(np.float32)
    targets = np.tanh(z[:, :6] * 0.5 + 0.1 * z[:, 6:7])
    policy = _small_policy()
    critic = [p.detach().clone() for p in policy.mlp_extractor.value_net.parameters()]
    history = fit_actor(policy, z, targets, epochs=30, batch_size=128, lr=3e-3,
                        val_fraction=0.1, seed=0)
    assert history[-1]["val_loss"] < 0.1 * history[0]["val_loss"]
    for before, after in zip(critic, policy.mlp_extractor.value_net.parameters(),
                             strict=True):
        assert torch.equal(before, after)
    with torch.no_grad():
        mean = actor_mean(policy, torch.as_tensor(z[:5])).numpy()
    assert np.abs(mean - targets[:5]).max() < 0.2


def test_fit_actor_needs_training_targets() -> None:
    with pytest.raises(ValueError, match="no training targets"):
        fit_actor(_small_policy(), np.zeros((1, 8), np.float32), np.zeros((1, 6)), 1, 8,
                  1e-3, 1.0, 0)


@pytest.mark.training
@pytest.mark.slow
@pytest.mark.skipif(not resolve(config.load("learn")["ppo"]["out"]).is_file(),
                    reason="no shipped policy")
def test_distill_command_writes_a_loadable_policy_and_its_log(tmp_path, capsys) -> None:
    """One round on a few training objects through ``fourpin distill-policy``: the learned
    method's aims become targets (the same on two workers as on one), the actor moves
    toward them, the output loads like any policy, and the log records both SHA-256."""
    from fourpin import cli

    cfg = config.load("learn")
    src = resolve(cfg["ppo"]["out"])
    out = tmp_path / "policy.zip"
    assert cli.main(["distill-policy", "--out", str(out), "--objects", "60", "--workers",
                     "2", "--no-progress"]) == 0
    printed = json.loads(capsys.readouterr().out)
    log = json.loads((tmp_path / "policy_distill.json").read_text())
    assert log["views"] == printed["views"] == 60 and 0 < log["local_targets"] <= 60
    assert log["policy_in_sha256"] == sha256(src) != log["policy_out_sha256"] == sha256(out)
    assert log["history"][-1]["train_loss"] < 0.5 * log["history"][1]["train_loss"]
    side = json.loads((tmp_path / "policy.json").read_text())   # the source's, re-hashed
    assert side == json.loads(src.with_suffix(".json").read_text()) | {"sha256": sha256(out)}
    inline = distill(cfg, src, tmp_path / "one" / "policy.zip", objects=60, progress=False)
    assert inline["history"][1:] == log["history"][1:]  # the zip's own bytes carry a time
    before, after = GraspPolicy.load(src, cfg), GraspPolicy.load(out, cfg)
    one = GraspPolicy.load(tmp_path / "one" / "policy.zip", cfg).model.policy.state_dict()
    assert all(torch.equal(v, one[k]) for k, v in after.model.policy.state_dict().items())
    z = torch.zeros((1, *before.model.observation_space.shape))
    with torch.no_grad():
        assert not torch.equal(actor_mean(before.model.policy, z),
                               actor_mean(after.model.policy, z))
        assert torch.equal(before.model.policy.predict_values(z),
                           after.model.policy.predict_values(z))
    with pytest.raises(ValueError, match="at least one object"):
        distill(cfg, src, out, objects=0, progress=False)
