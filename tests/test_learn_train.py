"""PPO training on a tiny pool: it beats a random policy, and a rerun resumes (Algorithm 1)."""

from __future__ import annotations

import copy
import csv
import json
import shutil
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from stable_baselines3 import PPO

from fourpin import config
from fourpin.learn import dataset, train, vae
from fourpin.learn.policy import GraspPolicy, write_sidecar
from fourpin.provenance import UntrustedFileError

pytestmark = pytest.mark.training  # PPO training runs


@pytest.fixture(scope="module")
def cfg(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    d = tmp_path_factory.mktemp("learn")
    c = copy.deepcopy(config.load("learn"))
    c["dataset"].update(path=str(d / "ds.npy"), n_images=48, n_objects=4, image_size=32)
    c["vae"].update(path=str(d / "vae.pt"), run_dir=str(d / "vae_run"), image_size=32, epochs=2,
                    batch_size=16)
    c["pool"].update(path=str(d / "ds.npy"), n_objects=4)  # the env samples the dataset
    c["ppo"].update(run_dir=str(d / "run"), out=str(d / "policy.zip"), checkpoint_every=512,
                    n_envs=2, vec_env="dummy",
                    validation={"objects": 3, "poses_per_object": 1, "seed": 0})
    dataset.generate(c, progress=False)
    vae.train(c, progress=False)
    return c


def _mean_rewards(c: dict[str, Any], policy: GraspPolicy) -> tuple[float, float]:
    """Mean reward of the policy's mean action and of uniform random actions, every sample."""
    env = train.make_env(c).unwrapped
    rng = np.random.default_rng(0)
    ours, rand = [], []
    for i in range(len(env.pool)):
        obs, _ = env.reset(options={"index": i})
        ours.append(env.step(policy.act(obs))[1])
        env.reset(options={"index": i})
        rand.append(np.mean([env.step(rng.uniform(-1, 1, 6))[1] for _ in range(4)]))
    return float(np.mean(ours)), float(np.mean(rand))


def test_short_training_beats_random_and_resumes(cfg: dict[str, Any]) -> None:
    run = Path(cfg["ppo"]["run_dir"])
    model = train.train(cfg, total_episodes=1024, progress=False)
    assert model.num_timesteps == 1024
    assert json.loads((run / "checkpoint.json").read_text())["episodes"] == 1024
    # A row logged after the checkpoint (as by a run killed mid-interval) is dropped on
    # resume; rerunning the command continues from the checkpoint's episode count.
    with (run / "progress.csv").open("a") as f:
        f.write("1536,0.0,0.0,0.0,0.0\n")
    model = train.train(cfg, total_episodes=2048, progress=False)
    assert model.num_timesteps == 2048
    with (run / "progress.csv").open() as f:
        episodes = [int(r["episodes"]) for r in csv.DictReader(f)]
    assert episodes == list(range(512, 2049, 512))
    write_sidecar(cfg["ppo"]["out"], cfg)
    ours, rand = _mean_rewards(cfg, GraspPolicy.load(cfg["ppo"]["out"], cfg))
    assert ours > rand


def test_validation_keeps_the_best_checkpoint(cfg: dict[str, Any]) -> None:
    run = Path(cfg["ppo"]["run_dir"])
    if not (run / "checkpoint.zip").is_file():
        train.train(cfg, total_episodes=1024, progress=False)
    with (run / "validation.csv").open() as f:
        rows = [(int(r["episodes"]), float(r["success"])) for r in csv.DictReader(f)]
    # the fresh run's start (episode 0) and every checkpoint were scored
    assert rows[0][0] == 0 and {512, 1024} <= {e for e, _ in rows}
    best = json.loads((run / "best.json").read_text())
    assert best["views"] == 3
    top = max(s for _, s in rows)
    assert best["success"] == pytest.approx(top)
    assert best["episodes"] == next(e for e, s in rows if s == top)  # the first best
    # `out` is the best checkpoint, which scores what it was recorded with
    from fourpin.learn.validation import Validator

    encoder = vae.Encoder(vae.load(cfg["vae"]["path"])[0])
    model = PPO.load(cfg["ppo"]["out"], device="cpu")
    assert Validator(cfg, encoder).success(model.policy) == pytest.approx(best["success"])


def test_rerun_after_completion_trains_nothing(cfg: dict[str, Any]) -> None:
    run = Path(cfg["ppo"]["run_dir"])
    if not (run / "checkpoint.zip").is_file():
        train.train(cfg, total_episodes=512, progress=False)
    before = json.loads((run / "checkpoint.json").read_text())["episodes"]
    model = train.train(cfg, total_episodes=before, progress=False)
    assert model.num_timesteps == before


def test_a_checkpoint_the_run_did_not_write_is_refused(cfg: dict[str, Any],
                                                      tmp_path: Path) -> None:
    """Resuming unpickles the checkpoint: one whose SHA-256 the run did not record is
    refused, naming the file (``allow_untrusted`` loads it)."""
    run = Path(cfg["ppo"]["run_dir"])
    if not (run / "checkpoint.zip").is_file():
        train.train(cfg, total_episodes=512, progress=False)
    c = copy.deepcopy(cfg)
    c["ppo"]["run_dir"] = str(tmp_path / "run")
    shutil.copytree(run, tmp_path / "run")
    ckpt = tmp_path / "run" / "checkpoint.zip"
    episodes = json.loads((run / "checkpoint.json").read_text())["episodes"]
    with zipfile.ZipFile(ckpt, "a") as z:      # still a valid checkpoint, other bytes
        z.writestr("extra.txt", "not written by the run")
    with pytest.raises(UntrustedFileError, match="checkpoint.zip"):
        train.train(c, total_episodes=episodes, progress=False)
    model = train.train(c, total_episodes=episodes, progress=False, allow_untrusted=True)
    assert model.num_timesteps == episodes


def test_parallel_envs_hold_disjoint_objects(cfg: dict[str, Any]) -> None:
    from fourpin.learn.env import Pool

    parts = [Pool.from_dataset(cfg["dataset"]["path"], 4, (k, 2)) for k in range(2)]
    ids = [set(p.object_ids.tolist()) for p in parts]
    assert ids[0].isdisjoint(ids[1]) and ids[0] | ids[1] == {0, 1, 2, 3}
    assert sum(len(p) for p in parts) == cfg["dataset"]["n_images"]
    with pytest.raises(ValueError, match="part"):
        Pool.from_dataset(cfg["dataset"]["path"], 4, (2, 2))


def test_compare_policies_scores_each_policy_and_the_prior(
        cfg: dict[str, Any], tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    import yaml

    from fourpin import cli
    from fourpin.learn.validation import Validator

    out = Path(cfg["ppo"]["out"])
    if not out.is_file():
        train.train(cfg, total_episodes=512, progress=False)
    write_sidecar(out, cfg)
    cfg_file = tmp_path / "learn.yaml"
    cfg_file.write_text(yaml.safe_dump(cfg))
    argv = ["compare-policies", "--config", str(cfg_file), str(out), "--objects", "3",
            "--skip", "10", "--seed", "5"]
    assert cli.main(argv) == 0
    res = json.loads(capsys.readouterr().out)["success_rate"]
    # the views are objects 10..12 of the training set, one seeded view pose each
    val = Validator(cfg, GraspPolicy.load(out, cfg).encoder, 3, 1, 10, 5)
    assert len(val) == 3
    assert res[str(out)] == pytest.approx(val.success(PPO.load(out).policy))
    assert res["prior"] == pytest.approx(val.success_of(np.zeros((3, 6))))
    with pytest.raises(ValueError, match="one"):
        val.success_of(np.zeros((2, 6)))


def test_evaluate_adds_the_rig_without_changing_the_analytic_numbers(
        cfg: dict[str, Any]) -> None:
    from fourpin.learn.evaluate import evaluate

    out = Path(cfg["ppo"]["out"])
    if not out.is_file():
        train.train(cfg, total_episodes=512, progress=False)
    write_sidecar(out, cfg)
    policy = GraspPolicy.load(out, cfg)
    plain = evaluate(cfg, policy, n_objects=2, poses_per_object=2, progress=False)
    both = evaluate(cfg, policy, n_objects=2, poses_per_object=2, progress=False,
                    physical=True)
    assert "rig" not in plain
    for key in ("success_rate", "mean_reward", "random_policy", "prior_action"):
        assert both[key] == plain[key]
    for rate in both["rig"].values():
        assert rate in (0.0, 0.25, 0.5, 0.75, 1.0)
