"""Validation views for early stopping: objects the policy never trains on, nor is tested on.

PPO on the pool learns corrections that do not carry to new shapes (measured: a run's
49,152-episode checkpoint closed 80 % of 100 unseen objects, its 98,304-episode end 76 %),
so training keeps the checkpoint that closes most validation views. The objects are
``random_objects.training_set(n, skip=n_pool)``: generated like the pool's, disjoint
from it and from the held-out ``test_set``. Views are rendered and observed once, as the
dataset's (config ``dataset``, ``view``); the policy's mean action is executed as the
env's (config ``env.execution``) and judged by that execution's success (analytic: form
closure; physical: all four pins touch after the simulated close).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from fourpin.learn.action import ActionMap, Execution
from fourpin.learn.dataset import make_observer, make_renderer, sample_view_poses
from fourpin.learn.observation import compose
from fourpin.learn.vae import Encoder


class Validator:
    """Fixed validation views; :meth:`success` scores a policy's mean actions on them."""

    def __init__(self, cfg: dict[str, Any], encoder: Encoder, objects: int | None = None,
                 poses_per_object: int | None = None, skip: int | None = None,
                 seed: int | None = None) -> None:
        """Views of ``objects`` training objects after the first ``skip`` (defaults: config
        ``ppo.validation`` and the pool's object count), ``poses_per_object`` each."""
        from fourpin.random_objects import training_set

        v = cfg["ppo"]["validation"]
        n = int(v["objects"] if objects is None else objects)
        k = int(v["poses_per_object"] if poses_per_object is None else poses_per_object)
        if n < 1 or k < 1:
            raise ValueError(f"validation needs objects >= 1 and poses_per_object >= 1, got "
                             f"{n}, {k}")
        n_pool = int(cfg["pool"]["n_objects"] if skip is None else skip)
        self.polygons = training_set(n, skip=n_pool)
        self.ids = np.repeat(np.arange(n), k)
        rng = np.random.default_rng(int(v["seed"] if seed is None else seed))
        self.view_poses = sample_view_poses(self.polygons, self.ids, cfg["view"], rng)
        render, observe = make_renderer(cfg["dataset"]["renderer"]), make_observer(cfg)
        obs = [observe(render(self.polygons[i], p))
               for i, p in zip(self.ids, self.view_poses, strict=True)]
        self.frames = np.stack([o.frame for o in obs])
        self.supports = np.stack([o.support for o in obs])
        self.latents = encoder(np.stack([o.image for o in obs]))
        self.action_map = ActionMap.from_config(cfg["env"])
        self.penalty = float(cfg["env"]["collision_penalty"])
        self.execution = Execution(cfg["env"])

    def __len__(self) -> int:
        return len(self.ids)

    def close(self) -> None:
        """Release the physics rig of a physical execution."""
        self.execution.close()

    @torch.no_grad()
    def success(self, policy: Any) -> float:
        """Fraction of the views that the SB3 ``policy``'s mean action grasps (success of
        the configured execution)."""
        actions = policy._predict(torch.as_tensor(self.latents), deterministic=True).numpy()
        return self.success_of(actions)

    def success_of(self, actions: np.ndarray) -> float:
        """Fraction of the views that the normalised ``actions`` (one (6,) row per view, in
        view order) grasp (success of the configured execution)."""
        from fourpin.gqs import GraspScorer

        actions = np.asarray(actions, dtype=float)
        if actions.shape != (len(self), 6):
            raise ValueError(f"need one (6,) action per view: ({len(self)}, 6), got "
                             f"{actions.shape}")
        hits, scorer, current = 0, None, -1
        for i, a in enumerate(actions):
            j = int(self.ids[i])
            if j != current:  # views are grouped by object: one scorer per object
                scorer, current = GraspScorer(self.polygons[j]), j
            phys = self.action_map.to_physical(a, self.supports[i])
            phys[3:] = compose(self.frames[i], phys[3:])
            hits += self.execution(scorer, self.polygons[j], phys, self.view_poses[i],
                                   self.penalty).success
            scorer.clear_cache()
        return hits / len(actions)
