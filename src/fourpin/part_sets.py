"""Sets of real parts from pybullet_data's meshes: the random_urdfs splits and named meshes.

``random_urdfs/NNN/NNN.obj`` are 1,000 procedural meshes (unions of convex pieces).
Indices 000-099 are RESERVED for an outside check: :func:`mesh_file` and everything
built on it refuse them with a ValueError before a path is even formed, so no code here
loads, opens or lists them. Indices 100-999 are ours, split once and for all in
``meshes.random_urdfs.splits`` of config/objects.yaml (inclusive ranges: train 100-699,
validation 700-799, test 800-999).

Each part is the mesh at its URDF's scale, rested on its most likely stable pose, then
scaled so that its largest horizontal extent is ``size_i`` (:func:`target_size`: a fixed
size per index, well spread over ``meshes.random_urdfs.size``), so that the set spans
the sizes of our random families. Many meshes still make poor parts (too tall, an outline
in pieces, open): :func:`split` lists every index of a split; :func:`usable` loads them
and returns the usable ones with the reason each other one was refused, never skipping
one silently.

``meshes.named_meshes`` names pybullet_data's other meshes (duck, bunny, teddy, jenga, ...)
with a scale and a pose, for a demo (:func:`named`, :func:`named_part`).
"""

from __future__ import annotations

import functools
import re
from pathlib import Path
from typing import Any

import numpy as np

from fourpin import parts
from fourpin.gripper import GripperSpec

_GOLDEN = 0.6180339887498949
_RANGE = (0, 999)


def _cfg() -> dict[str, Any]:
    return parts.mesh_config()["random_urdfs"]


@functools.cache
def data_path() -> Path:
    """pybullet_data's folder."""
    import pybullet_data
    return Path(pybullet_data.getDataPath())


def check_index(index: int) -> int:
    """``index`` as an int; ValueError for one outside 0-999 or among the reserved 000-099."""
    if isinstance(index, bool) or not isinstance(index, int | np.integer):
        raise ValueError(f"random_urdfs index must be an integer, got {index!r}")
    lo, hi = (int(x) for x in _cfg()["reserved"])
    if lo <= index <= hi:
        raise ValueError(f"random_urdfs index {index} is reserved for the outside check "
                         f"({lo:03d}-{hi:03d}, meshes.random_urdfs.reserved of "
                         "config/objects.yaml): never loaded")
    if not _RANGE[0] <= index <= _RANGE[1]:
        raise ValueError(f"random_urdfs index {index} is out of range ({hi + 1}-{_RANGE[1]})")
    return int(index)


def mesh_file(index: int) -> Path:
    """Path of ``random_urdfs/NNN/NNN.obj`` for an index we may use (:func:`check_index`)."""
    i = check_index(index)
    return data_path() / "random_urdfs" / f"{i:03d}" / f"{i:03d}.obj"


def urdf_scale(index: int) -> np.ndarray:
    """(3,) the mesh scale that the index's URDF gives its OBJ."""
    i = check_index(index)
    text = (data_path() / "random_urdfs" / f"{i:03d}" / f"{i:03d}.urdf").read_text()
    m = re.search(r'<mesh\s+filename="[^"]*"\s+scale="([^"]+)"', text)
    return np.array([float(x) for x in m.group(1).split()]) if m else np.ones(3)


def target_size(index: int) -> float:
    """m, the largest horizontal extent of part ``index`` at rest (module docstring)."""
    lo, hi = (float(x) for x in _cfg()["size"])
    return lo + (hi - lo) * ((check_index(index) * _GOLDEN) % 1.0)


def split_names() -> tuple[str, ...]:
    """The split names of config/objects.yaml (train, validation, test)."""
    return tuple(_cfg()["splits"])


def split(name: str) -> list[int]:
    """Every index of split ``name`` (inclusive range of the config), usable or not."""
    splits = _cfg()["splits"]
    if name not in splits:
        raise ValueError(f"unknown mesh split {name!r}: one of {sorted(splits)}")
    lo, hi = (int(x) for x in splits[name])
    return [check_index(i) for i in range(lo, hi + 1)]


def part(index: int, pose: int = 0, spec: GripperSpec | None = None) -> parts.Part:
    """Part ``index`` of random_urdfs, at its :func:`target_size`, on stable pose ``pose``.

    Raises ValueError (naming the index) where the mesh makes no part (module docstring).
    """
    i = check_index(index)
    try:
        m = parts.read_mesh(mesh_file(i), urdf_scale(i))
        t, _ = parts.stable_poses(m)
        if not 0 <= pose < len(t):
            raise ValueError(f"pose {pose} is out of range: {len(t)} stable poses")
        rest = m.copy()
        rest.apply_transform(t[pose])
        k = target_size(i) / float(np.max(rest.extents[:2]))
        m.apply_scale(k)
        scale = urdf_scale(i) * k
        return parts.from_mesh(m, pose, source=f"random_urdfs/{i:03d}", scale=scale,
                               spec=spec)
    except ValueError as e:
        raise ValueError(f"random_urdfs {i:03d}: {e}") from None


def usable(name: str, spec: GripperSpec | None = None
           ) -> tuple[list[int], dict[int, str]]:
    """(the usable indices of split ``name``, {index: why it was refused} for the others).

    Loads every part of the split (:func:`part`); nothing is skipped without its reason.
    """
    ok, refused = [], {}
    for i in split(name):
        try:
            part(i, spec=spec)
        except ValueError as e:
            refused[i] = str(e)
        else:
            ok.append(i)
    return ok, refused


def named() -> list[dict[str, Any]]:
    """``meshes.named_meshes``: [{name, file, scale, pose}] of config/objects.yaml."""
    return [dict(e) for e in parts.mesh_config()["named_meshes"]]


def named_part(name: str, spec: GripperSpec | None = None) -> parts.Part:
    """The named pybullet_data mesh as a part, at its configured scale and pose."""
    entries = {e["name"]: e for e in named()}
    if name not in entries:
        raise ValueError(f"unknown named mesh {name!r}: one of {sorted(entries)}")
    e = entries[name]
    try:
        return parts.load(data_path() / e["file"], e.get("scale", 1.0), int(e.get("pose", 0)),
                          spec=spec)
    except ValueError as err:
        raise ValueError(f"named mesh {name}: {err}") from None
