"""Distillation: the learned method's aim, taught back to the PPO actor (expert iteration).

The learned method (:meth:`fourpin.learn.policy.GraspPolicy.plan`) moves the actor's
proposal to the bottom of a verified form-closure valley on the contour seen in the same
image, because a physical close does not slide the object into the valley against
friction. The actor alone (the plain VAE+PPO policy) does not aim. Here it learns to:

1. **teacher**: views of training objects are rendered as the dataset's (config
   ``dataset``, ``view``); for each, the learned method plans the grasp and the actor's
   own proposal is kept beside it, both as normalised actions in the canonical frame
   (:meth:`fourpin.learn.action.ActionMap.to_normalised`);
2. **local targets**: only aims that stay near the proposal are kept: the same sort of
   setting and a grasp angle within ``distill.window`` (normalised; 0.1 is 9 deg). A far
   aim (another valley, another turn, the planner) depends on detail the latent does not
   hold, and regressing onto it averages valleys (measured: the rig's four-pin rate fell);
3. **fit**: the actor's mean (its two hidden layers and the action head; the VAE, the
   critic and the log-std untouched) regresses onto the targets (mean squared error,
   Adam), with ``distill.val_fraction`` held out for the loss curve.

The result is saved like a PPO policy (zip and sidecar); every load path is unchanged.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tqdm import tqdm

from fourpin.learn.dataset import resolve
from fourpin.provenance import file_sha256

CHUNK = 250  # views per job
_TEACHERS: dict[str, Any] = {}


@dataclass
class Targets:
    """Per view: the VAE latent ``z`` (N, latent), the actor's proposal ``proposal`` and the
    learned method's grasp ``aimed`` (N, 6, normalised) and its ``source`` (N,)."""

    z: np.ndarray
    proposal: np.ndarray
    aimed: np.ndarray
    source: np.ndarray

    def local(self, window: float) -> np.ndarray:
        """Mask of the views whose aim the actor can output (every component in [-1, 1])
        and that stays within ``window`` of the proposal in p1, p2 and theta."""
        d = np.abs(self.aimed - self.proposal)
        return ((self.source == "aimed") & np.all(np.abs(self.aimed) <= 1.0, axis=1)
                & (d[:, [0, 1, 5]].max(axis=1) < window))


def _teach_chunk(policy_path: str, cfg: dict[str, Any], start: int, n: int,
                 seed: int, allow_untrusted: bool = False) -> tuple[np.ndarray, ...]:
    """Teacher targets of views ``start`` .. ``start + n - 1`` (one per training object;
    their poses drawn from ``seed + start``)."""
    from fourpin.learn.dataset import make_renderer, sample_view_poses
    from fourpin.learn.observation import inverse_transform
    from fourpin.learn.policy import GraspPolicy
    from fourpin.random_objects import training_set

    key = f"{policy_path}:{file_sha256(policy_path)}"   # a file distilled in place is new
    if key not in _TEACHERS:    # one per worker process
        _TEACHERS.clear()
        _TEACHERS[key] = GraspPolicy.load(policy_path, cfg, allow_untrusted=allow_untrusted)
    teacher = _TEACHERS[key]
    render = make_renderer(cfg["dataset"]["renderer"])
    polys = training_set(n, skip=start)
    poses = sample_view_poses(polys, np.arange(n), cfg["view"],
                              np.random.default_rng(seed + start))
    rows = []
    for poly, pose in zip(polys, poses, strict=True):
        rgb = render(poly, pose)
        try:
            ob = teacher.observer(rgb)
            g = teacher.plan(rgb)
        except ValueError:   # no object seen: no view to learn from
            continue
        proposal = teacher.act(ob.image)
        gx, gy, gt = g.grasp_in_view
        xy = inverse_transform(np.array([[gx, gy]]), ob.frame)[0]
        p = g.params
        aimed = teacher.action_map.to_normalised(
            (p.p1, p.p2, p.r, xy[0], xy[1], gt - ob.frame[2]), ob.support, near=proposal[5])
        rows.append((teacher.encoder(ob.image), proposal, aimed, g.source))
    return (np.stack([r[0] for r in rows]), np.stack([r[1] for r in rows]),
            np.stack([r[2] for r in rows]), np.array([r[3] for r in rows]))


def teach(cfg: dict[str, Any], policy_path: str | Path, objects: int, seed: int,
          workers: int = 1, executor: str = "process", address: str | None = None,
          progress: bool = True, allow_untrusted: bool = False) -> Targets:
    """The teacher's targets on one view of each of the first ``objects`` training
    objects (the pool's: the actor's own training distribution), on ``workers`` workers;
    the result does not depend on the executor or the worker count. ``allow_untrusted``:
    as :meth:`~fourpin.learn.policy.GraspPolicy.load`."""
    from fourpin.executors import run_jobs

    starts = list(range(0, objects, CHUNK))
    jobs = [(str(policy_path), cfg, a, min(CHUNK, objects - a), seed, allow_untrusted)
            for a in starts]
    parts: list[Any] = [None] * len(jobs)
    bar = tqdm(total=objects, desc="teacher", unit="view", disable=not progress)
    for j, part in run_jobs(_teach_chunk, jobs, workers, executor, address):
        parts[j] = part
        bar.update(jobs[j][3])
    bar.close()
    z, proposal, aimed, source = (np.concatenate(c) for c in zip(*parts, strict=True))
    return Targets(z.astype(np.float32), proposal, aimed, source)


def actor_mean(policy: Any, z: torch.Tensor) -> torch.Tensor:
    """The SB3 actor-critic ``policy``'s mean action (unclipped) for latents ``z``."""
    features = policy.extract_features(z, policy.pi_features_extractor)
    return policy.action_net(policy.mlp_extractor.forward_actor(features))


def fit_actor(policy: Any, z: np.ndarray, targets: np.ndarray, epochs: int,
              batch_size: int, lr: float, val_fraction: float, seed: int
              ) -> list[dict[str, float]]:
    """Regress the actor's mean onto ``targets`` (N, 6) for latents ``z`` (N, latent) in
    place; return the per-epoch losses (mean squared error, normalised units)."""
    rng = np.random.default_rng(seed)
    perm = rng.permutation(len(z))
    n_val = int(len(z) * val_fraction)
    val, train = perm[:n_val], perm[n_val:]
    if len(train) == 0:
        raise ValueError(f"no training targets ({len(z)} views, val_fraction {val_fraction})")
    zt = torch.as_tensor(np.asarray(z, dtype=np.float32))
    tt = torch.as_tensor(np.asarray(targets, dtype=np.float32))
    params = [*policy.mlp_extractor.policy_net.parameters(), *policy.action_net.parameters()]
    opt = torch.optim.Adam(params, lr=lr)

    def val_loss() -> float:
        """The held-out loss of the clipped mean (what inference outputs)."""
        if n_val == 0:
            return float("nan")
        with torch.no_grad():
            return float(((actor_mean(policy, zt[val]).clamp(-1, 1) - tt[val]) ** 2).mean())

    history = [{"epoch": 0, "train_loss": float("nan"), "val_loss": val_loss()}]
    for epoch in range(1, epochs + 1):
        order, total = rng.permutation(train), 0.0
        for k in range(0, len(order), batch_size):
            b = order[k:k + batch_size]
            loss = ((actor_mean(policy, zt[b]) - tt[b]) ** 2).mean()
            opt.zero_grad()
            loss.backward()
            opt.step()
            total += loss.item() * len(b)
        history.append({"epoch": epoch, "train_loss": total / len(train),
                        "val_loss": val_loss()})
    return history


def distill(cfg: dict[str, Any], policy_path: str | Path | None = None,
            out: str | Path | None = None, objects: int | None = None, workers: int = 1,
            executor: str = "process", address: str | None = None,
            progress: bool = True, allow_untrusted: bool = False) -> dict[str, Any]:
    """One round of distillation (module docstring) of ``policy_path`` (default ``ppo.out``)
    into ``out`` (default: the same file) with its sidecar (the new file's SHA-256);
    config ``distill``. ``allow_untrusted``: as
    :meth:`~fourpin.learn.policy.GraspPolicy.load`.

    Returns the log, also written beside ``out`` as ``<out stem>_distill.json``.
    """
    from fourpin.learn.policy import load_ppo, write_sidecar

    torch.set_num_threads(int(cfg["ppo"].get("threads", 1)))
    d = cfg["distill"]
    src = resolve(policy_path or cfg["ppo"]["out"])
    dst = resolve(out or src)
    n = int(objects if objects is not None else d["objects"])
    if n < 1:
        raise ValueError(f"distillation needs at least one object, got {n}")
    t0 = time.monotonic()
    src_sha = file_sha256(src)
    targets = teach(cfg, src, n, int(d["seed"]), workers, executor, address, progress,
                    allow_untrusted)
    keep = targets.local(float(d["window"]))
    if not keep.any():
        raise ValueError(f"no local targets among {len(keep)} views "
                         f"(distill.window {d['window']})")
    t_teach = time.monotonic() - t0
    model, meta = load_ppo(src, allow_untrusted)
    history = fit_actor(model.policy, targets.z[keep], targets.aimed[keep], int(d["epochs"]),
                        int(d["batch_size"]), float(d["lr"]), float(d["val_fraction"]),
                        int(d["fit_seed"]))
    dst.parent.mkdir(parents=True, exist_ok=True)
    model.save(dst)
    write_sidecar(dst, cfg, meta)
    log = {"policy_in": str(policy_path or cfg["ppo"]["out"]), "policy_in_sha256": src_sha,
           "policy_out_sha256": file_sha256(dst), "config": d, "views": len(keep),
           "sources": {s: int((targets.source == s).sum()) for s in np.unique(targets.source)},
           "local_targets": int(keep.sum()), "teacher_wall_s": t_teach,
           "wall_s": time.monotonic() - t0, "history": history}
    dst.with_name(dst.stem + "_distill.json").write_text(json.dumps(log, indent=1))
    return log
