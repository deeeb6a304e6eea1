"""One grasp trial as an animated GIF: ``fourpin animate --object H --out trial.gif``.

The real grasp sequence runs in-process as one trial of ``fourpin table2``
(:meth:`fourpin.evaluation.table2.Runner.trial`, with its seeds: ``--object test:3 --seed 0
--trial 0`` films table2's trial 0 of test object 3) in a cell that films itself
(:class:`fourpin.sim.film.FilmedCell`): a third-person camera beside the object's spawn
place (``third_person`` of config/camera.yaml) takes a frame every ``1 / fps`` s of
simulated time. The certification runs in a world of its own and is not filmed. Pillow
writes the GIF with one palette for all frames; it merges identical consecutive frames
(the still hold) into one longer frame. A trial is ~18 s simulated: at the default 10 fps
and 320x240 px, ~180 frames of ~20 ms each beside the trial's ~10 s of physics, a GIF of
~0.2 MB.
"""

from __future__ import annotations

import argparse
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from fourpin import provenance
from fourpin.methods import METHODS
from fourpin.sequence import STAGES, Trial

MAX_FPS = 50.0          # GIF frame delays are counted in 10 ms
MAX_SIDE = 1920         # px


@dataclass(frozen=True)
class Animation:
    """What :func:`animate` wrote (sizes in px, times in s)."""

    path: Path
    frames: int                 # frames rendered
    gif_frames: int             # frames in the file (identical neighbours merged)
    size: tuple[int, int]       # (width, height)
    bytes: int
    duration_s: float           # play time: the simulated time filmed
    trial: Trial


def resolve_object(spec: str) -> tuple[int, np.ndarray]:
    """(index, polygon m) of ``spec``: a shape name (its index in ``shapes.NAMES``) or
    ``SET:I``, object I of an object set (``fourpin.random_objects.object_set``, e.g.
    ``test:3``). ValueError for anything else."""
    from fourpin import random_objects, shapes

    if spec in shapes.NAMES:
        return shapes.NAMES.index(spec), shapes.get(spec)
    name, _, index = spec.rpartition(":")
    if not name or not index.isdigit():
        raise ValueError(f"unknown object {spec!r}: a shape ({', '.join(shapes.NAMES)}) or "
                         "SET:I (e.g. test:3)")
    i = int(index)
    return i, random_objects.object_set(name, i + 1)[i]


def write_gif(frames: list[np.ndarray], path: Path, fps: float) -> int:
    """Write (H, W, 3) uint8 RGB ``frames`` as a looping GIF at ``fps``; its frame count.

    One palette (median cut of up to 8 frames spread over the film) for all frames, no
    dithering: colours do not flicker and unchanged regions compress away."""
    from PIL import Image

    if not frames:
        raise ValueError("no frames to write")
    images = [Image.fromarray(f) for f in frames]
    sample = np.concatenate([frames[i] for i in
                             np.linspace(0, len(frames) - 1, min(8, len(frames))).astype(int)])
    palette = Image.fromarray(sample).quantize(255, method=Image.Quantize.MEDIANCUT)
    indexed = [im.quantize(palette=palette, dither=Image.Dither.NONE) for im in images]
    path.parent.mkdir(parents=True, exist_ok=True)
    indexed[0].save(path, save_all=True, append_images=indexed[1:], loop=0,
                    duration=round(1000 / fps))
    with Image.open(path) as gif:
        return int(gif.n_frames)


def animate(obj: str, out: Path, method: str = "planner", seed: int = 0, trial: int = 0,
            fps: float = 10.0, size: tuple[int, int] = (320, 240), force: float = 5.0,
            policy_path: str | None = None, progress: bool = True,
            allow_untrusted: bool = False) -> Animation:
    """Run trial ``trial`` of object ``obj`` (:func:`resolve_object`) with ``method`` and
    ``force`` N, filmed at ``fps`` per simulated second in ``size`` (width, height) px
    frames, and write the GIF to ``out`` (module docstring). ``allow_untrusted``: as
    :meth:`~fourpin.learn.policy.GraspPolicy.load`."""
    from tqdm import tqdm

    from fourpin.evaluation.table2 import Runner
    from fourpin.sim.film import FilmedCell

    if not np.isfinite(fps) or not 0 < fps <= MAX_FPS:
        raise ValueError(f"fps must be in (0, {MAX_FPS:g}], got {fps}")
    if not all(1 <= s <= MAX_SIDE for s in size):
        raise ValueError(f"frame size must be 1..{MAX_SIDE} px a side, got {size}")
    index, poly = resolve_object(obj)
    runner = Runner(method, policy_path, allow_untrusted=allow_untrusted)
    bar = tqdm(total=len(STAGES), desc=f"animate {obj}", unit="stage", disable=not progress)

    def staged(name: str) -> None:
        bar.n = STAGES.index(name) + 1
        bar.set_postfix_str(f"{name}, {len(cell.frames)} frames")

    cell = FilmedCell(fps, size, staged)
    try:
        result = runner.trial(poly, index, trial, seed, force, cell=cell)
        frames = cell.frames
    finally:
        cell.close()
        bar.close()
    written = write_gif(frames, out, fps)
    return Animation(out, len(frames), written, (int(size[0]), int(size[1])),
                     out.stat().st_size, len(frames) / fps, result)


def parse_size(text: str) -> tuple[int, int]:
    """``WxH`` (px) -> (width, height); ValueError when malformed."""
    w, sep, h = text.lower().partition("x")
    if not sep or not w.isdigit() or not h.isdigit():
        raise ValueError(f"size must be WIDTHxHEIGHT in px (e.g. 320x240), got {text!r}")
    return int(w), int(h)


def _cmd_animate(args: argparse.Namespace) -> int:
    a = animate(args.object, Path(args.out), args.method, args.seed, args.trial, args.fps,
                parse_size(args.size), args.force, args.policy, not args.no_progress,
                args.allow_untrusted)
    t = a.trial
    out = {"gif": str(a.path), "frames": a.frames, "gif_frames": a.gif_frames,
           "width": a.size[0], "height": a.size[1], "bytes": a.bytes,
           "duration_s": a.duration_s, "object": args.object, "method": args.method,
           "held": t.held, "held_5n": t.held_5n, "certified": t.certified,
           "failure": t.failure, "message": t.message}
    if args.json:
        print(json.dumps(out))
    else:
        print(f"{a.path}: {a.frames} frames ({a.gif_frames} in the GIF), "
              f"{a.size[0]}x{a.size[1]} px, {a.bytes / 1e6:.2f} MB, {a.duration_s:.1f} s "
              f"simulated\n{args.object} ({args.method}): held {t.held}, held {args.force:g} N "
              f"{t.held_5n}, certified {t.certified}: {t.message}")
    return 0


def register(subparsers: Any) -> None:
    """Add ``fourpin animate`` to the command line."""
    p = subparsers.add_parser("animate", help="one physics trial as an animated GIF from a "
                                              "third-person camera")
    p.add_argument("--object", required=True,
                   help="a shape (see `fourpin shapes`) or SET:I, object I of an object set "
                        "(e.g. test:3, as in `fourpin table2 --set`)")
    p.add_argument("--method", choices=METHODS, default="planner",
                   help="grasp source (default planner)")
    p.add_argument("--seed", type=int, default=0, help="trial seed (default 0)")
    p.add_argument("--trial", type=int, default=0, help="trial number (default 0)")
    p.add_argument("--force", type=float, default=5.0, help="disturbance force, N (default 5)")
    p.add_argument("--policy", help="policy zip for the policy methods (default "
                                    "models/policy.zip)")
    provenance.add_argument(p)
    p.add_argument("--out", required=True, help="the GIF file to write")
    p.add_argument("--fps", type=float, default=10.0,
                   help=f"frames per simulated second (default 10, at most {MAX_FPS:g})")
    p.add_argument("--size", default="320x240", help="frame size WxH px (default 320x240)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_cmd_animate)
