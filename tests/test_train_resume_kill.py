"""Algorithm 1's resumability under a hard kill: ``fourpin train-policy`` killed with SIGKILL
after a checkpoint, then rerun, continues from that checkpoint's episode count and loses
at most one checkpoint interval (issue 7, robustness)."""

from __future__ import annotations

import copy
import csv
import json
import os
import signal
import subprocess
import sys
import time
import zipfile
from pathlib import Path
from typing import Any

import pytest
import yaml

from fourpin import config
from fourpin.learn import dataset, vae

pytestmark = pytest.mark.training  # a training run, killed and resumed

EVERY = 512       # episodes between checkpoints (one rollout)
BUFFER = 512      # episodes per rollout (one progress.csv row each)


@pytest.fixture(scope="module")
def cfg_file(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, Any]]:
    """A tiny learning config (dataset, VAE built here) written as a YAML file."""
    d = tmp_path_factory.mktemp("resume_kill")
    c = copy.deepcopy(config.load("learn"))
    c["dataset"].update(path=str(d / "ds.npy"), n_images=64, n_objects=4, image_size=32)
    c["vae"].update(path=str(d / "vae.pt"), run_dir=str(d / "vae_run"), image_size=32,
                    epochs=1, batch_size=32)
    c["pool"].update(path=str(d / "ds.npy"), n_objects=4)
    c["ppo"].update(run_dir=str(d / "run"), out=str(d / "policy.zip"), buffer_size=BUFFER,
                    checkpoint_every=EVERY, n_envs=2, vec_env="dummy")
    c["ppo"].pop("validation")  # early stopping is tested in test_learn_train.py
    c["env"]["execution"] = "analytic"  # resuming is what is tested: the fast reward
    dataset.generate(c, progress=False)
    vae.train(c, progress=False)
    path = d / "learn.yaml"
    path.write_text(yaml.safe_dump(c))
    return path, c


def _csv_episodes(run: Path) -> list[int]:
    path = run / "progress.csv"
    if not path.is_file():
        return []
    with path.open() as f:
        return [int(r["episodes"]) for r in csv.DictReader(f) if r.get("episodes")]


def _checkpoint_episodes(run: Path) -> int:
    """Episode count stored in checkpoint.zip itself (SB3's ``data`` entry)."""
    with zipfile.ZipFile(run / "checkpoint.zip") as z:
        return int(json.loads(z.read("data"))["num_timesteps"])


def _train(cfg_path: Path, episodes: int) -> subprocess.Popen:
    cmd = [sys.executable, "-m", "fourpin.cli", "train-policy", "--config", str(cfg_path),
           "--episodes", str(episodes)]
    env = dict(os.environ, OMP_NUM_THREADS="1")
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, env=env,
                            start_new_session=True, text=True)


def test_sigkill_after_checkpoint_then_rerun_resumes(cfg_file: tuple[Path, dict]) -> None:
    cfg_path, c = cfg_file
    run = Path(c["ppo"]["run_dir"])
    proc = _train(cfg_path, 100 * EVERY)
    try:
        # wait for a checkpoint and at least one more rollout after it, then kill -9
        deadline = time.monotonic() + 150
        while time.monotonic() < deadline and proc.poll() is None:
            ckpt = run / "checkpoint.json"
            if ckpt.is_file() and max(_csv_episodes(run), default=0) > \
                    json.loads(ckpt.read_text())["episodes"]:
                break
            time.sleep(0.2)
        assert proc.poll() is None, "training ended before it could be killed"
        assert time.monotonic() < deadline, "no checkpoint within 150 s"
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(30)
    assert proc.returncode == -signal.SIGKILL
    saved = _checkpoint_episodes(run)
    before = _csv_episodes(run)
    assert saved >= EVERY and saved % BUFFER == 0
    assert 0 < max(before) - saved <= EVERY          # the kill lost at most one interval
    assert json.loads((run / "checkpoint.json").read_text())["episodes"] in (saved, saved - EVERY)

    target = saved + BUFFER
    proc = _train(cfg_path, target)
    out, _ = proc.communicate(timeout=180)
    assert proc.returncode == 0
    assert json.loads(out.strip().splitlines()[-1])["episodes"] == target
    # the rerun trained only the missing rollouts, continuing the checkpoint's count
    # (progress rows logged after the checkpoint are dropped on resume: retrained)
    assert _csv_episodes(run) == [e for e in before if e <= saved] + [target]
    assert _checkpoint_episodes(run) == target
    assert json.loads((run / "checkpoint.json").read_text())["episodes"] == target
