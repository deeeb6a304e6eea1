"""Top-view images of random objects at random poses from the in-hand camera (Sec. 4.3).

Each sample: a random training object (``random_objects.training_set``) at a random
pose in the view frame {V} (config ``view``), rendered by the configured camera at its
resolution, then turned into the observation image by
:class:`fourpin.learn.observation.Observer` (canonical centring/alignment, crop, resize).

Layout on disk (``dataset.path`` of config/learn.yaml, under the git-ignored ``data/``):
``<path>`` is a uint8 ``.npy`` of shape (N, S, S, 3) written as a memmap (the paper's
120,000 x 256 x 256 x 3 never has to fit in memory) and ``<path>.meta.npz`` holds, per
image, ``object_ids``, ``view_poses`` (x, y, gamma) of the object in {V}, ``frames``
(x, y, theta) of the observation's frame {C} in {V} (m, rad) and ``supports``, the
silhouette's support function in {C} (m). The meta file is written last, so a dataset
without it is incomplete.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from fourpin import config
from fourpin import polygon as P
from fourpin.learn.observation import SUPPORT_ANGLES, Observer

Renderer = Callable[[np.ndarray, np.ndarray], np.ndarray]
RENDERERS = ("model", "pybullet")


def resolve(path: str | Path) -> Path:
    """Resolve a config path relative to the repository root."""
    p = Path(path)
    return p if p.is_absolute() else config.repo_root() / p


def make_renderer(name: str) -> Renderer:
    """Return ``render(poly, view_pose) -> uint8 RGB`` at the camera's resolution.

    ``model``: the reference rasteriser ``CameraModel.render_polygon`` (camera.yaml
    intrinsics); ``pybullet``: the sim cell's in-hand camera.
    """
    if name not in RENDERERS:
        raise ValueError(f"unknown renderer '{name}', expected one of {RENDERERS}")
    from fourpin.vision.camera import CameraModel

    camera = CameraModel.from_config()
    if name == "model":
        def raw(poly: np.ndarray, pose: np.ndarray) -> np.ndarray:
            return camera.render_polygon(P.transform(poly, *pose))
    else:
        from fourpin.sim.camera import TopViewRenderer

        raw = TopViewRenderer(camera)
    return raw


def make_observer(cfg: dict[str, Any]) -> Observer:
    """The observation pipeline of ``cfg['dataset']`` (canonical, crop, image_size)."""
    d = cfg["dataset"]
    crop = d.get("crop")
    return Observer(int(d["image_size"]), bool(d.get("canonical", False)),
                    None if crop is None else float(crop))


def sample_view_poses(polys: list[np.ndarray], ids: np.ndarray, view_cfg: dict[str, Any],
                      rng: np.random.Generator) -> np.ndarray:
    """Random object poses (x, y, gamma) in {V}: area centroid within +-xy_jitter m of the axis."""
    n = len(ids)
    g_lo, g_hi = view_cfg["gamma"]
    gamma = rng.uniform(g_lo, g_hi, n)
    jit = float(view_cfg["xy_jitter"])
    c_view = rng.uniform(-jit, jit, (n, 2))
    c_obj = np.array([P.centroid(polys[i]) for i in ids])
    return np.column_stack([c_view - P.rotate(c_obj, gamma), gamma])


@dataclass
class Dataset:
    """Images (memmap or array) with their object ids and view poses."""

    images: np.ndarray
    object_ids: np.ndarray
    view_poses: np.ndarray
    frames: np.ndarray
    supports: np.ndarray
    meta: dict[str, Any] = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.object_ids)

    @classmethod
    def open(cls, path: str | Path) -> Dataset:
        """Open a dataset written by :func:`generate` (images memory-mapped, read-only)."""
        path = resolve(path)
        meta_path = Path(str(path) + ".meta.npz")
        if not meta_path.is_file():
            raise FileNotFoundError(f"no complete dataset at {path} (missing {meta_path.name}); "
                                    "run `fourpin dataset`")
        with np.load(meta_path) as m:
            meta = {k: m[k] for k in m.files}
        images = np.load(path, mmap_mode="r")
        return cls(images, meta.pop("object_ids"), meta.pop("view_poses"), meta.pop("frames"),
                   meta.pop("supports"), meta)


CHUNK = 500  # images per job: a few MB back to the writer
_RENDERERS: dict[str, Renderer] = {}


def _render_chunk(renderer: str, cfg: dict[str, Any], polys: list[np.ndarray],
                  poses: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(images, frames, supports) of the observations of ``polys`` at ``poses`` in {V}."""
    if renderer not in _RENDERERS:       # one per worker process (a physics client each)
        _RENDERERS[renderer] = make_renderer(renderer)
    render, observe = _RENDERERS[renderer], make_observer(cfg)
    obs = [observe(render(p, q)) for p, q in zip(polys, poses, strict=True)]
    return (np.stack([o.image for o in obs]), np.stack([o.frame for o in obs]),
            np.stack([o.support for o in obs]).astype(np.float32))


def generate(cfg: dict[str, Any], overwrite: bool = False, progress: bool = True,
             pool: bool = False, workers: int = 1, executor: str = "process",
             address: str | None = None) -> Path:
    """Render the dataset described by ``cfg`` (config/learn.yaml layout); return its path.

    ``pool=True`` renders the PPO env's pool instead: the ``pool`` section's path, size,
    object count and seed over the ``dataset`` section's camera and observation. Chunks of
    ``CHUNK`` images render on ``workers`` workers of ``executor``
    (:mod:`fourpin.executors`); every object and pose is drawn here first, so the images
    do not depend on the executor.
    """
    from fourpin.executors import check, run_jobs
    from fourpin.random_objects import training_set

    d = {**cfg["dataset"], **cfg["pool"]} if pool else cfg["dataset"]
    path = resolve(d["path"])
    meta_path = Path(str(path) + ".meta.npz")
    if meta_path.is_file() and not overwrite:
        raise FileExistsError(f"dataset {path} exists (use --overwrite)")
    n, size = int(d["n_images"]), int(d["image_size"])
    if n < 1:
        raise ValueError(f"dataset.n_images must be positive, got {n}")
    check(executor, workers, address)
    polys = training_set(int(d["n_objects"]))
    rng = np.random.default_rng(int(d["seed"]))
    ids = rng.permutation(np.arange(n) % len(polys))
    poses = sample_view_poses(polys, ids, cfg["view"], rng)
    path.parent.mkdir(parents=True, exist_ok=True)
    meta_path.unlink(missing_ok=True)
    images = np.lib.format.open_memmap(path, mode="w+", dtype=np.uint8, shape=(n, size, size, 3))
    frames, supports = np.zeros((n, 3)), np.zeros((n, SUPPORT_ANGLES), np.float32)
    starts = range(0, n, CHUNK)
    jobs = [(str(d["renderer"]), cfg, [polys[k] for k in ids[a:a + CHUNK]], poses[a:a + CHUNK])
            for a in starts]
    bar = tqdm(total=n, desc="render", unit="img", disable=not progress)
    for j, (im, fr, su) in run_jobs(_render_chunk, jobs, workers, executor, address):
        a = starts[j]
        images[a:a + len(im)], frames[a:a + len(im)], supports[a:a + len(im)] = im, fr, su
        bar.update(len(im))
    bar.close()
    images.flush()
    del images
    tmp = Path(str(meta_path) + ".tmp.npz")
    np.savez(tmp, object_ids=ids, view_poses=poses, frames=frames, supports=supports,
             image_size=size,
             n_objects=len(polys), seed=int(d["seed"]), renderer=str(d["renderer"]))
    tmp.replace(meta_path)
    return path
