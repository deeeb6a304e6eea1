"""PPO training of the grasp policy (paper Sec. 3.2, 4.3, Algorithm 1), resumable.

The run directory (``ppo.run_dir``) holds ``checkpoint.zip`` (weights, optimizer state
and the episode count ``num_timesteps``; one step per episode) and ``checkpoint.json``,
both replaced atomically every ``checkpoint_every`` episodes, TensorBoard logs under
``tb/`` and ``progress.csv`` (one row per rollout, appended). Rerunning :func:`train`
continues from the checkpoint (Algorithm 1, lines 3-7), so a kill -9 loses at most one
checkpoint interval. The finished policy is copied to ``ppo.out``.

The checkpoint is a pickle, so a run resumes only from one it wrote itself:
``checkpoint.sha256`` lists the SHA-256 of the new checkpoint, and of the one it
replaces, before the replacement (a kill in between leaves either, both trusted); any
other file is refused unless ``allow_untrusted``.

With ``ppo.validation`` (:mod:`fourpin.learn.validation`) every checkpoint is also scored
on validation views (``validation.csv``: episodes, success) and the best one so far is
kept as ``best.zip`` / ``best.json`` (atomically); the start of a fresh run is scored too.
``ppo.out`` is then the best checkpoint (early stopping), not the last.
"""

from __future__ import annotations

import csv
import io
import json
import os
import shutil
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecEnv
from tqdm import tqdm

from fourpin.learn.dataset import resolve
from fourpin.provenance import file_sha256, read_trusted

CSV_FIELDS = ("episodes", "mean_reward", "form_closure_rate", "collision_rate", "wall_s")


def make_env(cfg: dict[str, Any], rank: int = 0) -> Any:
    """Build env ``rank`` of ``ppo.n_envs``: its share of the pooled objects, observed
    through the frozen VAE encoder (LatentObservation, latents precomputed)."""
    from fourpin.learn import vae
    from fourpin.learn.env import GraspEnv, LatentObservation, Pool

    torch.set_num_threads(int(cfg["ppo"].get("threads", 1)))
    pool = Pool.from_dataset(cfg["pool"]["path"], int(cfg["pool"]["n_objects"]),
                             (rank, int(cfg["ppo"]["n_envs"])), int(cfg["env"]["max_scorers"]))
    model, _ = vae.load(resolve(cfg["vae"]["path"]))
    env = LatentObservation(GraspEnv(pool, cfg["env"]), vae.Encoder(model), precompute=True)
    env.reset(seed=int(cfg["ppo"]["seed"]) + rank)
    env.action_space.seed(int(cfg["ppo"]["seed"]) + rank)
    return Monitor(env)


class _EnvFactory:
    """Picklable env constructor for SubprocVecEnv."""

    def __init__(self, cfg: dict[str, Any], rank: int) -> None:
        self.cfg, self.rank = cfg, rank

    def __call__(self) -> Any:
        return make_env(self.cfg, self.rank)


def make_vec_env(cfg: dict[str, Any]) -> VecEnv:
    """``ppo.n_envs`` envs in a DummyVecEnv or SubprocVecEnv (``ppo.vec_env``)."""
    p = cfg["ppo"]
    fns = [_EnvFactory(cfg, i) for i in range(int(p["n_envs"]))]
    if p["vec_env"] == "subproc":
        return SubprocVecEnv(fns, start_method="fork")
    if p["vec_env"] == "dummy":
        return DummyVecEnv(fns)
    raise ValueError(f"ppo.vec_env must be 'dummy' or 'subproc', got {p['vec_env']!r}")


def _atomic_save(model: PPO, run_dir: Path) -> None:
    """Write checkpoint.zip then checkpoint.json, each via a temporary file + os.replace."""
    tmp, ckpt = run_dir / "checkpoint.tmp.zip", run_dir / "checkpoint.zip"
    model.save(tmp)
    trusted = [file_sha256(tmp), *([file_sha256(ckpt)] if ckpt.is_file() else [])]
    tmp_sha = run_dir / "checkpoint.tmp.sha256"
    tmp_sha.write_text("\n".join(trusted) + "\n")
    os.replace(tmp_sha, ckpt.with_suffix(".sha256"))
    os.replace(tmp, ckpt)
    meta = {"episodes": int(model.num_timesteps), "time": time.time()}
    tmp_json = run_dir / "checkpoint.tmp.json"
    tmp_json.write_text(json.dumps(meta))
    os.replace(tmp_json, run_dir / "checkpoint.json")


class TrainCallback(BaseCallback):
    """tqdm bar, per-rollout CSV/TensorBoard statistics and periodic atomic checkpoints."""

    def __init__(self, run_dir: Path, total: int, every: int, wall_s: float,
                 progress: bool = True, validator: Any = None) -> None:
        super().__init__()
        self.run_dir, self.total, self.every = run_dir, total, every
        self.wall0, self.progress = wall_s, progress
        self.validator = validator
        self.rewards: list[float] = []
        self.closure: list[bool] = []
        self.collided: list[bool] = []

    def _on_training_start(self) -> None:
        self.t0 = time.monotonic()
        self.last_save = self.num_timesteps
        if self.validator is not None and not (self.run_dir / "best.json").is_file():
            self.validate()  # the starting point (the prior) is a candidate too
        self.bar = tqdm(total=self.total, initial=self.num_timesteps, desc="ppo",
                        unit="ep", disable=not self.progress)

    def _on_step(self) -> bool:
        self.rewards += [float(r) for r in self.locals["rewards"]]
        for info in self.locals["infos"]:
            self.closure.append(bool(info.get("form_closure", False)))
            self.collided.append(bool(info.get("collided", False)))
        self.bar.update(len(self.locals["rewards"]))
        return True

    def wall_s(self) -> float:
        """Training wall time (s) over all runs of this run directory."""
        return self.wall0 + time.monotonic() - self.t0

    def _on_rollout_end(self) -> None:
        row = {"episodes": self.num_timesteps, "mean_reward": float(np.mean(self.rewards)),
               "form_closure_rate": float(np.mean(self.closure)),
               "collision_rate": float(np.mean(self.collided)), "wall_s": self.wall_s()}
        path = self.run_dir / "progress.csv"
        new = not path.is_file()
        with path.open("a", newline="") as f:
            w = csv.DictWriter(f, CSV_FIELDS)
            if new:
                w.writeheader()
            w.writerow(row)
        self.logger.record("grasp/form_closure_rate", row["form_closure_rate"])
        self.logger.record("grasp/collision_rate", row["collision_rate"])
        self.logger.record("grasp/mean_reward", row["mean_reward"])
        self.bar.set_postfix(rew=f"{row['mean_reward']:.3f}",
                             fc=f"{row['form_closure_rate']:.2f}")
        self.rewards, self.closure, self.collided = [], [], []

    def _on_rollout_start(self) -> None:
        # After a policy update: the weights and optimizer are consistent here.
        if self.num_timesteps - self.last_save >= self.every:
            self.save()

    def save(self) -> None:
        """Write the atomic checkpoint now."""
        self.model.wall_s = self.wall_s()  # type: ignore[attr-defined]
        _atomic_save(self.model, self.run_dir)
        self.last_save = self.num_timesteps
        if self.validator is not None:
            self.validate()

    def validate(self) -> float:
        """Score the current policy on the validation views; keep it if it is the best."""
        success = self.validator.success(self.model.policy)
        path = self.run_dir / "validation.csv"
        new = not path.is_file()
        with path.open("a") as f:
            f.write(("episodes,success\n" if new else "")
                    + f"{self.num_timesteps},{success:.6f}\n")
        self.logger.record("grasp/validation_success", success)
        best = self.run_dir / "best.json"
        if not best.is_file() or success > json.loads(best.read_text())["success"]:
            tmp = self.run_dir / "best.tmp.zip"
            self.model.save(tmp)
            os.replace(tmp, self.run_dir / "best.zip")
            tmp_json = self.run_dir / "best.tmp.json"
            tmp_json.write_text(json.dumps({"episodes": int(self.num_timesteps),
                                            "success": success, "views": len(self.validator)}))
            os.replace(tmp_json, best)
        return success

    def _on_training_end(self) -> None:
        self.bar.close()


def _truncate_progress(path: Path, episodes: int) -> None:
    """Drop progress rows logged after the checkpoint (their episodes are trained again)."""
    if not path.is_file():
        return
    with path.open() as f:
        rows = [r for r in csv.DictReader(f) if int(r["episodes"]) <= episodes]
    tmp = path.with_suffix(".tmp")
    with tmp.open("w", newline="") as f:
        w = csv.DictWriter(f, CSV_FIELDS)
        w.writeheader()
        w.writerows(rows)
    os.replace(tmp, path)


def build_model(cfg: dict[str, Any], env: VecEnv, run_dir: Path) -> PPO:
    """A fresh PPO with the paper's hyper-parameters from ``cfg['ppo']``."""
    p = cfg["ppo"]
    n_envs = int(p["n_envs"])
    if int(p["buffer_size"]) % n_envs:
        raise ValueError(f"ppo.buffer_size {p['buffer_size']} is not a multiple of n_envs {n_envs}")
    arch = [int(n) for n in p["net_arch"]]
    return PPO("MlpPolicy", env, n_steps=int(p["buffer_size"]) // n_envs,
               batch_size=int(p["batch_size"]), clip_range=float(p["clip_range"]),
               learning_rate=float(p["learning_rate"]), n_epochs=int(p["n_epochs"]),
               gamma=float(p["gamma"]), ent_coef=float(p["ent_coef"]),
               policy_kwargs={"net_arch": {"pi": arch, "vf": arch},
                              "log_std_init": float(p.get("log_std_init", 0.0))},
               tensorboard_log=str(run_dir / "tb"), seed=int(p["seed"]), device="cpu",
               verbose=0)


def _trusted_checkpoint(ckpt: Path, allow_untrusted: bool) -> bytes:
    """The bytes of the run's checkpoint once its SHA-256 is one the run recorded
    (``checkpoint.sha256``); UntrustedFileError otherwise, unless ``allow_untrusted``."""
    record = ckpt.with_suffix(".sha256")
    known = record.read_text().split() if record.is_file() else []
    actual = file_sha256(ckpt)
    recorded = actual if actual in known else (known[0] if known else None)
    return read_trusted(ckpt, recorded, record, allow_untrusted)


def train(cfg: dict[str, Any], total_episodes: int | None = None,
          progress: bool = True, allow_untrusted: bool = False) -> PPO:
    """Train (or continue training) the policy up to ``total_episodes`` (default from config).

    Returns the model; also writes the final checkpoint and copies it to ``ppo.out``. A
    checkpoint this run did not write is refused (UntrustedFileError) unless
    ``allow_untrusted`` (module docstring).
    """
    p = cfg["ppo"]
    total = int(total_episodes if total_episodes is not None else p["total_episodes"])
    run_dir = resolve(p["run_dir"])
    run_dir.mkdir(parents=True, exist_ok=True)
    torch.set_num_threads(int(p.get("threads", 1)))
    env = make_vec_env(cfg)
    ckpt = run_dir / "checkpoint.zip"
    if ckpt.is_file():  # Algorithm 1, line 4: previous weights and episode count
        model = PPO.load(io.BytesIO(_trusted_checkpoint(ckpt, allow_untrusted)), env=env,
                         device="cpu", tensorboard_log=str(run_dir / "tb"))
        model._last_obs = None  # force a reset on the new envs
        _truncate_progress(run_dir / "progress.csv", int(model.num_timesteps))
    else:
        model = build_model(cfg, env, run_dir)
    wall = float(getattr(model, "wall_s", 0.0))
    validator = None
    if p.get("validation"):
        from fourpin.learn import vae
        from fourpin.learn.validation import Validator

        validator = Validator(cfg, vae.Encoder(vae.load(resolve(cfg["vae"]["path"]))[0]))
    cb = TrainCallback(run_dir, total, int(p["checkpoint_every"]), wall, progress, validator)
    remaining = total - int(model.num_timesteps)
    if remaining > 0:
        model.learn(remaining, callback=cb, reset_num_timesteps=False, tb_log_name="ppo")
        cb.save()
    env.close()
    if validator is not None:
        validator.close()
    out = resolve(p["out"])
    out.parent.mkdir(parents=True, exist_ok=True)
    best = run_dir / "best.zip"
    shutil.copyfile(best if validator is not None and best.is_file() else ckpt,
                    Path(str(out) + ".tmp"))
    os.replace(Path(str(out) + ".tmp"), out)
    return model


def plot_curve(csv_path: str | Path, png_path: str | Path, window: int = 10) -> None:
    """Plot mean reward and form-closure rate per rollout (moving average) to a PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    with Path(csv_path).open() as f:
        rows = list(csv.DictReader(f))
    ep = np.array([float(r["episodes"]) for r in rows])
    rew = np.array([float(r["mean_reward"]) for r in rows])
    fc = np.array([float(r["form_closure_rate"]) for r in rows])
    k = np.ones(min(window, len(rows))) / min(window, len(rows))
    fig, ax = plt.subplots(1, 2, figsize=(10, 3.5))
    for a, y, name in zip(ax, (rew, fc), ("mean reward (Eq. 5)", "form-closure rate"),
                             strict=True):
        a.plot(ep, y, alpha=0.3, color="C0")
        a.plot(ep[len(k) - 1:], np.convolve(y, k, mode="valid"), color="C0")
        a.set_xlabel("episodes")
        a.set_ylabel(name)
        a.grid(alpha=0.3)
    fig.suptitle("PPO training (per rollout of 512 episodes; line: moving average)")
    fig.tight_layout()
    fig.savefig(png_path, dpi=100)
    plt.close(fig)
