"""Inference API of the learned grasp policy: RGB top view in, pre-grasp command out.

``GraspPolicy.load(path)`` reads the PPO policy (``models/policy.zip``), its sidecar
``models/policy.json`` (VAE path, observation pipeline, action ranges, the SHA-256 of the
policy and VAE files), the VAE and the ``aim`` section of config/learn.yaml. The policy
and the VAE are read only when their SHA-256 are those of the sidecar (a policy zip holds
pickles, which run code: :mod:`fourpin.provenance`). ``plan(rgb)`` is the learned method:

1. **propose**: the camera image becomes the observation (canonical centring/alignment,
   crop, resize: :mod:`fourpin.learn.observation`) in each of the ``aim.turns`` of the
   canonical frame, the VAE encodes them (posterior mean) and the actor's mean actions
   become gripper settings (p1, p2, r) and grasp poses in {V};
2. **aim**: the cross-section seen in the same image (:mod:`fourpin.vision.contour`) is
   searched for the deepest verified form-closure valley over the proposed settings
   (:func:`fourpin.planner.aim`), and the grasp is aimed at its bottom: a physical close
   does not slide the object into a valley against friction, so the pose must be the
   valley's own, to the exact contact.

Where none of these proposals has such a valley at least ``aim.good_depth`` deep, the
actor proposes again in the ``aim.fallback_turns`` (a few more views of the same image,
only then) and the deepest valley of all is taken (``PolicyGrasp.source`` "aimed").
Where there is none at all, the synthetic planner searches the seen contour
(``aim.planner_fallback``; source "planner", rare: the planning time's far tail); where
it finds none either, or the contour cannot be read, the first proposal is returned as
it is (source "plain"). ``plan(rgb, aim=False)`` is the plain
VAE+PPO policy (step 1 alone, the paper's method).

What it returns is the *commanded pre-grasp*: q (and the object's final y) come from
closing the real gripper with force (Eq. 6). ``PolicyGrasp.params.q`` is the opening to
descend with (q_max) and ``grasp_in_view`` is the target pose of the gripper frame {G}
expressed in the view frame {V} (the gripper frame when the image was taken).
"""

from __future__ import annotations

import io
import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from stable_baselines3 import PPO

from fourpin import config
from fourpin.gqs import GraspScorer
from fourpin.gripper import GripperParams, GripperSpec, default_spec
from fourpin.learn import vae
from fourpin.learn.action import ActionMap
from fourpin.learn.dataset import make_observer, resolve
from fourpin.learn.observation import Observer, compose
from fourpin.planar import inverse
from fourpin.planner import aim as aim_at_valleys
from fourpin.planner import plan
from fourpin.provenance import file_sha256, read_trusted
from fourpin.vision.contour import polygon_from_image


@dataclass(frozen=True)
class PolicyGrasp:
    """A pre-grasp command: gripper parameters (m) and the grasp pose (m, rad) in {V}.

    ``source``: "aimed" (a proposal at its verified form-closure valley's bottom),
    "planner" (the synthetic planner's, where no proposal had a valley) or "plain" (the
    actor's first proposal as it is); ``depth`` (m) the valley's depth bound (0 when
    plain).
    """

    params: GripperParams
    grasp_in_view: tuple[float, float, float]
    planning_time_s: float
    source: str = "plain"
    depth: float = 0.0

    @property
    def aimed(self) -> bool:
        """The pose is a verified valley's bottom (source "aimed" or "planner")."""
        return self.source != "plain"

    def to_json(self) -> dict[str, Any]:
        """JSON object ``{"p1", "p2", "q", "r", "grasp_in_view": {"x", "y", "gamma"}, ...}``."""
        x, y, g = self.grasp_in_view
        p = self.params
        return {"p1": p.p1, "p2": p.p2, "q": p.q, "r": p.r,
                "grasp_in_view": {"x": x, "y": y, "gamma": g},
                "planning_time_s": self.planning_time_s, "source": self.source,
                "depth": self.depth}


def sidecar_meta(cfg: dict[str, Any]) -> dict[str, Any]:
    """The sidecar's fields from a learning config: VAE path, observation pipeline (the
    ``dataset`` section) and action map (``env``)."""
    return {"vae": str(cfg["vae"]["path"]), "env": cfg["env"], "dataset": cfg["dataset"]}


def write_sidecar(policy_path: str | Path, cfg: dict[str, Any],
                  meta: dict[str, Any] | None = None) -> Path:
    """Write ``<policy>.json``: what :meth:`GraspPolicy.load` needs besides the weights.

    ``meta`` (default :func:`sidecar_meta` of ``cfg``) plus the SHA-256 of the policy file
    and of its VAE as they are now (``sha256``, ``vae_sha256``): call it whenever the
    policy file is (re)written, as :meth:`GraspPolicy.load` refuses another file.
    """
    meta = {k: v for k, v in (meta or sidecar_meta(cfg)).items()
            if k not in ("sha256", "vae_sha256")}
    side = Path(policy_path).with_suffix(".json")
    hashes = {"sha256": file_sha256(policy_path), "vae_sha256": file_sha256(resolve(meta["vae"]))}
    side.write_text(json.dumps(meta | hashes, indent=1))
    return side


def load_ppo(path: str | Path, allow_untrusted: bool = False) -> tuple[PPO, dict | None]:
    """``PPO.load`` of the policy zip ``path`` (CPU) and its sidecar (None when it has none).

    The zip is unpickled only when its SHA-256 is the sidecar's ``sha256``: else
    :class:`~fourpin.provenance.UntrustedFileError` (a ValueError) naming the file and
    both hashes, unless ``allow_untrusted``.
    """
    path = Path(path)
    side = path.with_suffix(".json")
    meta = json.loads(side.read_text()) if side.is_file() else None
    data = read_trusted(path, (meta or {}).get("sha256"), side, allow_untrusted)
    return PPO.load(io.BytesIO(data), device="cpu"), meta


class GraspPolicy:
    """Frozen VAE encoder + PPO actor mean, aimed at the valleys of the seen contour; see
    the module docstring for the output."""

    def __init__(self, model: PPO, encoder: vae.Encoder, observer: Observer,
                 action_map: ActionMap, spec: GripperSpec | None = None,
                 aim: dict[str, Any] | None = None) -> None:
        """``aim``: the ``aim`` section of config/learn.yaml (None: plain policy only)."""
        if observer.size != encoder.image_size:
            raise ValueError(f"observation size {observer.size} px != encoder input "
                             f"{encoder.image_size} px")
        self.model, self.encoder, self.observer = model, encoder, observer
        self.action_map = action_map
        self.spec = spec or default_spec()
        self.aim = aim
        self.model.policy.set_training_mode(False)

    @classmethod
    def load(cls, path: str | Path | None = None, cfg: dict[str, Any] | None = None, *,
             allow_untrusted: bool = False) -> GraspPolicy:
        """Load ``path`` (default ``ppo.out`` of config/learn.yaml) and its sidecar/config.

        The policy and its VAE are read only when their SHA-256 are the sidecar's
        (:func:`load_ppo`); ``allow_untrusted`` loads them without (a file without a
        sidecar then takes the VAE and pipeline of ``cfg``).
        """
        torch.set_num_threads(1)  # a small network: extra threads only spin (cores shared)
        cfg = cfg or config.load("learn")
        path = resolve(path or cfg["ppo"]["out"])
        if not path.is_file():
            raise FileNotFoundError(f"no policy at {path}; run `fourpin train-policy`")
        model, meta = load_ppo(path, allow_untrusted)
        meta = meta or sidecar_meta(cfg)
        vae_path = resolve(meta["vae"])
        read_trusted(vae_path, meta.get("vae_sha256"), path.with_suffix(".json"),
                     allow_untrusted)
        encoder = vae.Encoder(vae.load(vae_path)[0])
        return cls(model, encoder, make_observer(meta), ActionMap.from_config(meta["env"]),
                   aim=cfg.get("aim"))

    @torch.no_grad()
    def act(self, observation: np.ndarray) -> np.ndarray:
        """The actor's mean actions (normalised to [-1, 1]^6): (6,) for one observation
        image (S, S, 3), (B, 6) for a batch (B, S, S, 3)."""
        single = np.asarray(observation).ndim == 3
        z = torch.from_numpy(self.encoder(observation))
        a = self.model.policy._predict(z[None] if single else z, deterministic=True)
        a = np.clip(a.numpy(), -1.0, 1.0)
        return a[0] if single else a

    def plan(self, rgb: np.ndarray, turn: float = 0.0, aim: bool = True) -> PolicyGrasp:
        """Plan the pre-grasp for the camera's top view ``rgb`` (uint8 RGB, camera size).

        ``turn`` (rad) turns the canonical frame the policy sees the object in
        (:class:`~fourpin.learn.observation.Observer`): 0 is the view it was trained on;
        ``pi`` sees the object from its other end and gives another grasp, for a re-grasp
        after a failed close. ``aim`` False (or no ``aim`` config) gives the plain policy's
        grasp. Raises ValueError for a bad image or (canonical observations) when it shows
        no object.
        """
        t0 = time.perf_counter()
        q_open = self.spec.ranges["q"][1]
        stages = ([self.aim["turns"], self.aim["fallback_turns"]]
                  if aim and self.aim is not None else [[0.0]])
        first, seen, best = None, None, None
        for k, turns in enumerate(stages):
            props, frames = self._propose(rgb, [turn + float(t) for t in turns])
            if first is None:
                first = props[0], frames[0]
            if len(stages) == 1:
                break
            if k == 0:
                seen = self._contour_scorer(rgb)
                if seen is None:    # no readable contour: the proposal as it is
                    break
            g = aim_at_valleys(seen[0], props[:, :3], seen[1])
            if g is not None and (best is None or g.depth > best.depth):
                best = g
            if best is not None and best.depth >= float(self.aim["good_depth"]):
                break
        source = "aimed"
        below = float(self.aim.get("planner_below", 0.0))
        if (seen is not None and self.aim.get("planner_fallback")
                and (best is None or best.depth < below)):
            searched = plan(seen[0], scorer=seen[1])
            if searched is not None and (best is None or searched.depth > best.depth):
                best, source = searched, "planner"
        if best is not None:
            return PolicyGrasp(GripperParams(best.params.p1, best.params.p2, q_open,
                                             best.params.r),
                               inverse(best.pose), time.perf_counter() - t0, source,
                               best.depth)
        (p1, p2, r, gx, gy, gt), frame = first
        pose = compose(frame, (gx, gy, gt))
        return PolicyGrasp(GripperParams(float(p1), float(p2), q_open, float(r)),
                           (float(pose[0]), float(pose[1]), float(pose[2])),
                           time.perf_counter() - t0)

    def _propose(self, rgb: np.ndarray, turns: list[float]
                 ) -> tuple[np.ndarray, list[np.ndarray]]:
        """The actor's proposals (K, 6) (p1, p2, r m and the grasp pose in {C}) and their
        frames {C} in {V}, one per turn (rad) of the canonical frame."""
        obs = self.observer.observe(rgb, tuple(turns))
        actions = self.act(np.stack([ob.image for ob in obs]))
        props = np.array([self.action_map.to_physical(a, ob.support)
                          for a, ob in zip(actions, obs, strict=True)])
        return props, [ob.frame for ob in obs]

    def _contour_scorer(self, rgb: np.ndarray) -> tuple[np.ndarray, GraspScorer] | None:
        """The cross-section seen in the image (view frame, m) and its scorer on the aim's
        tables, or None when no valid contour can be read."""
        cam = self.observer.camera.resize((rgb.shape[1], rgb.shape[0]))
        try:
            poly = polygon_from_image(rgb, cam)
            return poly, GraspScorer(poly, gamma_step=np.deg2rad(float(self.aim["gamma_step_deg"])),
                                     du=float(self.aim["du"]), validated=True)
        except ValueError:
            return None

    def physical_action(self, grasp: PolicyGrasp) -> np.ndarray:
        """(p1, p2, r, gx, gy, gtheta) of a planned grasp, as :func:`action.execute` takes."""
        p = grasp.params
        return np.array([p.p1, p.p2, p.r, *grasp.grasp_in_view])
