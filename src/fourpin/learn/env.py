"""Gymnasium env of one grasp per episode, and the frozen-encoder observation wrapper.

``GraspEnv`` observes the observation image (:mod:`fourpin.learn.observation`) of an
object's top view drawn from a pool of pre-rendered (image, frame {C}, object, view pose)
samples and takes the normalised grasp action of :mod:`fourpin.learn.action`, whose grasp
pose is read in {C}; the reward is Eq. 5 of the grasp executed as config
``env.execution`` says (analytic, or the close simulated on the PyBullet rig:
:mod:`fourpin.learn.action`). Every
episode is one step (``terminated=True``). ``LatentObservation`` replaces the image by the
frozen VAE encoder's posterior mean, the paper's observation.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from fourpin.gripper import GripperSpec, default_spec
from fourpin.learn.action import ActionMap, Execution
from fourpin.learn.observation import compose
from fourpin.learn.vae import Encoder
from fourpin.lru import LruCache


class Pool:
    """Pre-rendered samples plus lazily cached GraspScorers.

    Per sample: observation ``images`` (uint8), ``frames`` (x, y, theta) of the image's
    frame {C} in {V}, the silhouette ``supports`` in {C}, ``object_ids`` (into
    ``polygons``) and the object's ``view_poses`` (x, y, gamma) in {V} (m, rad).
    """

    def __init__(self, images: np.ndarray, frames: np.ndarray, supports: np.ndarray,
                 object_ids: np.ndarray, view_poses: np.ndarray,
                 polygons: list[np.ndarray], max_scorers: int = 256) -> None:
        if not (len(images) == len(frames) == len(supports) == len(object_ids)
                == len(view_poses) > 0):
            raise ValueError("pool needs equally many (>0) images, frames, supports, object "
                             "ids and view poses")
        if int(np.max(object_ids)) >= len(polygons):
            raise ValueError(f"object id {int(np.max(object_ids))} has no polygon "
                             f"({len(polygons)} given)")
        self.images, self.frames, self.supports = images, frames, supports
        self.object_ids, self.view_poses = object_ids, view_poses
        self.polygons = polygons
        self.max_scorers = int(max_scorers)
        self._scorers: LruCache[int, Any] = LruCache(self.max_scorers)

    def __len__(self) -> int:
        return len(self.object_ids)

    @classmethod
    def from_dataset(cls, path: str, max_objects: int | None = None,
                     part: tuple[int, int] = (0, 1), max_scorers: int = 256) -> Pool:
        """Pool of a dataset's samples whose object id is below ``max_objects`` (all if None)
        and, with ``part = (k, n)``, is k modulo n: parallel envs then hold disjoint objects
        (a GraspScorer takes ~9 MB, so each env caches only its share)."""
        from fourpin.learn.dataset import Dataset
        from fourpin.random_objects import training_set

        k, n = part
        if not 0 <= k < n:
            raise ValueError(f"part must be (k, n) with 0 <= k < n, got {part}")
        ds = Dataset.open(path)
        n_obj = int(ds.meta["n_objects"]) if max_objects is None else min(
            int(max_objects), int(ds.meta["n_objects"]))
        keep = np.flatnonzero((ds.object_ids < n_obj) & (ds.object_ids % n == k))
        if len(keep) == 0:
            raise ValueError(f"no samples of objects < {n_obj} in part {part}")
        return cls(ds.images[keep], ds.frames[keep], ds.supports[keep], ds.object_ids[keep],
                   ds.view_poses[keep], training_set(n_obj), max_scorers)

    def scorer(self, object_id: int) -> Any:
        """The object's ``GraspScorer``: built on first use, kept in an LRU of
        ``max_scorers`` (each holds ~9 MB of envelope tables)."""
        from fourpin.gqs import GraspScorer

        return self._scorers.get(object_id, lambda: GraspScorer(self.polygons[object_id]))


class GraspEnv(gym.Env):
    """One grasp per episode on a pooled top-view image; reward = Eq. 5 (see module doc).

    ``info`` of a step: ``form_closure``, ``gqs``, ``collided``, ``object_id``, ``index``,
    the executed ``params`` [p1, p2, q, r] (m) and the settled ``pose`` (x, y, gamma) in {G}.
    """

    metadata = {"render_modes": []}

    def __init__(self, pool: Pool, env_cfg: dict[str, Any],
                 spec: GripperSpec | None = None) -> None:
        self.pool = pool
        self.gripper = spec or default_spec()
        self.action_map = ActionMap.from_config(env_cfg, self.gripper)
        self.collision_penalty = float(env_cfg["collision_penalty"])
        self.execution = Execution(env_cfg, self.gripper)
        self.observation_space = spaces.Box(0, 255, pool.images.shape[1:], np.uint8)
        self.action_space = spaces.Box(-1.0, 1.0, (6,), np.float32)
        self.index = 0

    def _obs(self) -> np.ndarray:
        return np.array(self.pool.images[self.index], dtype=np.uint8)  # a copy, never a view

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[np.ndarray, dict[str, Any]]:
        """Draw a pooled sample (``options={"index": i}`` picks one) and return its image."""
        super().reset(seed=seed)
        if options and "index" in options:
            self.index = int(options["index"]) % len(self.pool)
        else:
            self.index = int(self.np_random.integers(len(self.pool)))
        return self._obs(), {"index": self.index}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Execute the grasp on the current sample; the episode always terminates."""
        i = self.index
        oid = int(self.pool.object_ids[i])
        phys = self.action_map.to_physical(action, self.pool.supports[i])
        phys[3:] = compose(self.pool.frames[i], phys[3:])  # grasp pose {C} -> {V}
        scorer = self.pool.scorer(oid)
        out = self.execution(scorer, self.pool.polygons[oid], phys, self.pool.view_poses[i],
                             self.collision_penalty)
        # Every action is a new (p1, p2, r): the scorer's region cache (~3 MB an entry)
        # would only grow, so drop it after the step.
        scorer.clear_cache()
        info = {"form_closure": out.form_closure, "gqs": out.gqs, "collided": out.collided,
                "success": out.success,
                "object_id": oid, "index": self.index, "params": out.params.as_array(),
                "pose": np.array(out.pose)}
        return self._obs(), out.reward, True, False, info

    def close(self) -> None:
        """Release the physics rig, if one was built."""
        self.execution.close()


class LatentObservation(gym.ObservationWrapper):
    """Replace the image observation by the frozen VAE encoder's latent mean (float32).

    Over a :class:`GraspEnv`, ``precompute=True`` encodes the whole pool once (batched) and
    then looks the current sample's latent up: the same numbers, without a network pass
    per step.
    """

    def __init__(self, env: gym.Env, encoder: Encoder, precompute: bool = False,
                 batch: int = 512) -> None:
        super().__init__(env)
        self.encoder = encoder
        self.observation_space = spaces.Box(-np.inf, np.inf, (encoder.latent_dim,), np.float32)
        self._table: np.ndarray | None = None
        if precompute:
            images = env.unwrapped.pool.images
            self._table = np.concatenate([encoder(np.asarray(images[k:k + batch]))
                                          for k in range(0, len(images), batch)])

    def observation(self, observation: np.ndarray) -> np.ndarray:
        """The latent of one uint8 image (of the current pool sample when precomputed)."""
        if self._table is not None:
            return self._table[self.env.unwrapped.index].copy()
        return self.encoder(observation)
