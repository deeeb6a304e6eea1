"""Inference API of the learned grasp policy: RGB top view in, pre-grasp command out.

``GraspPolicy.load(path)`` reads the PPO policy (``models/policy.zip``), its sidecar
``models/policy.json`` (VAE path, observation pipeline, action ranges) and the VAE;
``plan(rgb)`` turns the camera image into the observation (canonical centring/alignment,
crop, resize: :mod:`fourpin.learn.observation`), encodes it (posterior mean), takes the
actor's mean action (deterministic) and maps its grasp pose from {C} back to {V}.
What it returns is the *commanded pre-grasp*, not the final grasp: the policy never sees
the object's polygon, so q (and the object's final y) come from closing the real gripper
with force (Eq. 6). ``PolicyGrasp.params.q`` is the opening to
descend with (q_max) and ``grasp_in_view`` is the target pose of the gripper frame {G}
expressed in the view frame {V} (the gripper frame when the image was taken).
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from stable_baselines3 import PPO

from fourpin import config
from fourpin.gripper import GripperParams, GripperSpec, default_spec
from fourpin.learn import vae
from fourpin.learn.action import ActionMap
from fourpin.learn.dataset import make_observer, resolve
from fourpin.learn.observation import Observer, compose


@dataclass(frozen=True)
class PolicyGrasp:
    """A pre-grasp command: gripper parameters (m) and the grasp pose (m, rad) in {V}."""

    params: GripperParams
    grasp_in_view: tuple[float, float, float]
    planning_time_s: float

    def to_json(self) -> dict[str, Any]:
        """JSON object ``{"p1", "p2", "q", "r", "grasp_in_view": {"x", "y", "gamma"}, ...}``."""
        x, y, g = self.grasp_in_view
        p = self.params
        return {"p1": p.p1, "p2": p.p2, "q": p.q, "r": p.r,
                "grasp_in_view": {"x": x, "y": y, "gamma": g},
                "planning_time_s": self.planning_time_s}


def write_sidecar(policy_path: str | Path, cfg: dict[str, Any]) -> Path:
    """Write ``<policy>.json``: what :meth:`GraspPolicy.load` needs besides the weights."""
    side = Path(policy_path).with_suffix(".json")
    side.write_text(json.dumps({"vae": str(cfg["vae"]["path"]), "env": cfg["env"],
                                "dataset": cfg["dataset"]}, indent=1))
    return side


class GraspPolicy:
    """Frozen VAE encoder + PPO actor mean; see the module docstring for the output."""

    def __init__(self, model: PPO, encoder: vae.Encoder, observer: Observer,
                 action_map: ActionMap, spec: GripperSpec | None = None) -> None:
        if observer.size != encoder.image_size:
            raise ValueError(f"observation size {observer.size} px != encoder input "
                             f"{encoder.image_size} px")
        self.model, self.encoder, self.observer = model, encoder, observer
        self.action_map = action_map
        self.spec = spec or default_spec()
        self.model.policy.set_training_mode(False)

    @classmethod
    def load(cls, path: str | Path | None = None, cfg: dict[str, Any] | None = None
             ) -> GraspPolicy:
        """Load ``path`` (default ``ppo.out`` of config/learn.yaml) and its sidecar/config."""
        torch.set_num_threads(1)  # a small network: extra threads only spin (cores shared)
        cfg = cfg or config.load("learn")
        path = resolve(path or cfg["ppo"]["out"])
        if not path.is_file():
            raise FileNotFoundError(f"no policy at {path}; run `fourpin train-policy`")
        side = path.with_suffix(".json")
        meta = json.loads(side.read_text()) if side.is_file() else {
            "vae": cfg["vae"]["path"], "env": cfg["env"], "dataset": cfg["dataset"]}
        model = PPO.load(path, device="cpu")
        encoder = vae.Encoder(vae.load(resolve(meta["vae"]))[0])
        return cls(model, encoder, make_observer(meta), ActionMap.from_config(meta["env"]))

    @torch.no_grad()
    def act(self, observation: np.ndarray) -> np.ndarray:
        """The actor's mean action (normalised to [-1, 1]^6) for an observation image."""
        z = torch.from_numpy(self.encoder(observation))[None]
        a = self.model.policy._predict(z, deterministic=True)
        return np.clip(a.numpy()[0], -1.0, 1.0)

    def plan(self, rgb: np.ndarray, turn: float = 0.0) -> PolicyGrasp:
        """Plan the pre-grasp for the camera's top view ``rgb`` (uint8 RGB, camera size).

        ``turn`` (rad) turns the canonical frame the policy sees the object in
        (:class:`~fourpin.learn.observation.Observer`): 0 is the view it was trained on;
        ``pi`` sees the object from its other end and gives another grasp, for a re-grasp
        after a failed close. Raises ValueError for a bad image or (canonical
        observations) when it shows no object.
        """
        t0 = time.perf_counter()
        ob = self.observer(rgb, turn)
        p1, p2, r, gx, gy, gt = self.action_map.to_physical(self.act(ob.image), ob.support)
        pose = compose(ob.frame, (gx, gy, gt))
        q_open = self.spec.ranges["q"][1]
        return PolicyGrasp(GripperParams(float(p1), float(p2), q_open, float(r)),
                           (float(pose[0]), float(pose[1]), float(pose[2])),
                           time.perf_counter() - t0)

    def physical_action(self, grasp: PolicyGrasp) -> np.ndarray:
        """(p1, p2, r, gx, gy, gtheta) of a planned grasp, as :func:`action.execute` takes."""
        p = grasp.params
        return np.array([p.p1, p.p2, p.r, *grasp.grasp_in_view])
