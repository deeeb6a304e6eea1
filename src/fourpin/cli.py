"""The ``fourpin`` command line: ``shapes``, ``plan``, ``gqs``, ``region`` (+ extensions).

``--json`` prints exactly one JSON object on stdout and nothing else there. Bad input
(unknown shape, unreadable or invalid polygon, parameters out of range) prints a message
on stderr and exits with status 2; ``plan`` exits with status 1 when no form-closure
grasp exists within the gripper's ranges (and says so). Lengths in metres, angles in rad.

Other modules add sub-commands by a ``register(subparsers)`` function: list the module
in ``_COMMANDS`` (it should import heavy dependencies inside its handlers).
"""

from __future__ import annotations

import argparse
import importlib
import json
import os
import sys
import time
from collections.abc import Sequence
from typing import Any

import numpy as np

# Modules with a ``register(subparsers)`` function, in help order. Add one line per module.
_COMMANDS: list[str] = [
    "fourpin.cli",
    "fourpin.evaluation.table1",
    "fourpin.evaluation.table2",
    "fourpin.evaluation.failures",
    "fourpin.evaluation.figures",
    "fourpin.evaluation.animate",
    "fourpin.learn.cli",
]


class CliError(Exception):
    """A user-facing error: message on stderr, exit status 2."""


def _polygon(args: argparse.Namespace) -> np.ndarray:
    """The cross-section named by ``--shape``, read from ``--polygon`` or cut from ``--mesh``."""
    from fourpin import polygon, shapes
    part = _part(args)
    if part is not None:
        return part.polygon
    if args.shape is not None:
        return shapes.get(args.shape)
    return polygon.from_json(args.polygon)


def _part(args: argparse.Namespace) -> Any:
    """The :class:`fourpin.parts.Part` of ``--mesh`` (``--scale``, ``--pose``), else None.

    Loaded once per command (kept on ``args``)."""
    if getattr(args, "mesh", None) is None:
        if getattr(args, "scale", None) is not None or getattr(args, "pose", None) is not None:
            raise CliError("--scale and --pose go with --mesh")
        return None
    if getattr(args, "_part", None) is None:
        from fourpin import parts
        args._part = parts.load(args.mesh, 1.0 if args.scale is None else args.scale,
                                0 if args.pose is None else args.pose)
    return args._part


def _add_object(p: argparse.ArgumentParser) -> None:
    """``--shape NAME | --polygon FILE | --mesh FILE [--scale S] [--pose K]`` (one required)."""
    g = p.add_mutually_exclusive_group(required=True)
    g.add_argument("--shape", help="one of the paper's shapes (see `fourpin shapes`)")
    g.add_argument("--polygon", help='JSON file {"vertices": [[x, y], ...]} in metres')
    g.add_argument("--mesh", help="STL / OBJ / PLY part: planned on the outline the pins "
                   "meet on its stable pose (fourpin.parts)")
    p.add_argument("--scale", type=float, help="with --mesh: factor to metres "
                   "(0.001 for a millimetre file; default 1)")
    p.add_argument("--pose", type=int, help="with --mesh: stable pose, 0 = the most likely "
                   "(default), 1 the next, ...")


def _emit(args: argparse.Namespace, obj: dict[str, Any], text: str) -> None:
    """Print ``obj`` as one JSON line with ``--json``, else the human-readable ``text``."""
    print(json.dumps(obj) if args.json else text)


def _cmd_shapes(args: argparse.Namespace) -> int:
    from fourpin import shapes
    _emit(args, {"shapes": list(shapes.NAMES)}, "\n".join(shapes.NAMES))
    return 0


def _cmd_plan(args: argparse.Namespace) -> int:
    from fourpin.planner import plan
    poly = _polygon(args)
    part = _part(args)
    extra = {} if part is None else {"part": part.summary()}
    about = "" if part is None else (
        f"part {part.height * 1e3:.1f} mm tall on stable pose {part.pose} "
        f"(p = {part.probability:.2f}), outline of {len(part.polygon)} vertices in the "
        f"contact band {part.band[0] * 1e3:.1f}-{part.band[1] * 1e3:.1f} mm"
        + "".join(f"\n  {n}" for n in part.notes) + "\n")
    t0 = time.perf_counter()
    g = plan(poly)
    if g is None:
        msg = "no form-closure grasp exists within the gripper's ranges"
        _emit(args, {"form_closure": False, "message": msg,
                     "planning_time_s": time.perf_counter() - t0, **extra}, about + msg)
        return 1
    out = {**g.to_json(), **extra}
    x, y, gam = g.pose
    text = about + (
        f"p1 {g.params.p1:.4f}  p2 {g.params.p2:.4f}  q {g.params.q:.4f}  "
        f"r {g.params.r:.4f} m\npose x {x:.4f} y {y:.4f} m  gamma {gam:.4f} rad\n"
        f"gqs {g.gqs:.3f}  form closure {g.form_closure}  valley depth >= "
        f"{g.depth * 1e3:.2f} mm  ({g.planning_time_s:.3f} s)")
    _emit(args, out, text)
    return 0


def _cmd_gqs(args: argparse.Namespace) -> int:
    from fourpin.gqs import GraspScorer
    from fourpin.gripper import GripperParams
    params = GripperParams(args.p1, args.p2, args.q, args.r).validate()
    pose = (args.x, args.y, args.gamma)
    if not np.all(np.isfinite(pose)):
        raise CliError(f"pose must be finite, got {pose}")
    ev = GraspScorer(_polygon(args)).evaluate(params, pose)
    text = (f"reward {ev.reward:.6f}  gqs {ev.gqs:.4f}  form closure {ev.form_closure}\n"
            f"on contour {[bool(b) for b in ev.on_contour]}  distances (m) "
            f"{np.round(ev.distances, 6).tolist()}")
    _emit(args, ev.to_json(), text)
    return 0


def _cmd_region(args: argparse.Namespace) -> int:
    from fourpin.gqs import GraspScorer
    from fourpin.gripper import GripperParams
    GripperParams(args.p1, args.p2, 0.05, args.r).validate()
    scorer = GraspScorer(_polygon(args))
    vm = scorer.valleys(args.p1, args.p2, args.r)
    deep = [v for v in vm.valleys if v.depth >= args.min_depth]
    if args.png:
        draw_region(vm, args.png, args.min_depth)
    out = {"png": args.png, "valleys": [
        {"x": v.x, "gamma": v.gamma, "q": v.q, "depth": v.depth, "global": v.is_global}
        for v in deep]}
    text = "\n".join(f"valley gamma {np.rad2deg(v.gamma):7.2f} deg  x {v.x * 1e3:7.2f} mm  "
                     f"q {v.q * 1e3:6.2f} mm  depth {v.depth * 1e3:6.2f} mm"
                     + ("  (global)" if v.is_global else "") for v in deep)
    _emit(args, out, text or "no valley")
    return 0


def draw_region(vm: Any, path: str, min_depth: float = 0.0) -> None:
    """Save q(x, gamma) of a :class:`~fourpin.valleys.ValleyMap` as a PNG (paper Figure 4)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    reg = vm.region
    q = np.where(np.isfinite(reg.q), reg.q, np.nan) * 1e3
    fig, ax = plt.subplots(figsize=(7, 4.5), dpi=120)
    ext = [reg.xs[0] * 1e3, reg.xs[-1] * 1e3, 0.0, 360.0]
    im = ax.imshow(q, origin="lower", aspect="auto", extent=ext, cmap="viridis",
                   interpolation="nearest")
    fig.colorbar(im, ax=ax, label="q (mm)")
    deep = [v for v in vm.valleys if v.depth >= min_depth]
    if deep:
        ax.scatter([v.x * 1e3 for v in deep], [np.rad2deg(v.gamma) for v in deep],
                   s=[10 + 400 * v.depth / max(d.depth for d in deep) for v in deep],
                   facecolors="none", edgecolors="red", label="valleys (size ~ depth)")
    g = vm.global_valley
    if g is not None:
        ax.plot(g.x * 1e3, np.rad2deg(g.gamma), "w*", ms=12, mec="k", label="global valley")
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("gamma (deg)")
    ax.set_title(f"q(x, gamma | p1={reg.p1 * 1e3:.1f}, p2={reg.p2 * 1e3:.1f}, "
                 f"r={reg.r * 1e3:.1f} mm); blank: escaped / out of range")
    ax.legend(loc="upper right", fontsize=7)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def register(sub: argparse._SubParsersAction) -> None:
    """Add the core sub-commands ``shapes``, ``plan``, ``gqs``, ``region``."""
    p = sub.add_parser("shapes", help="list the paper's shapes")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_cmd_shapes)

    p = sub.add_parser("plan", help="plan the best form-closure grasp (synthetic planner)")
    _add_object(p)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_cmd_plan)

    p = sub.add_parser("gqs", help="reward / GQS (Eq. 5) of one grasp")
    _add_object(p)
    for name, what in (("p1", "palm 1 pin spread"), ("p2", "palm 2 pin spread"),
                       ("q", "palm distance"), ("r", "palm offset"),
                       ("x", "object x in {G}"), ("y", "object y in {G}")):
        p.add_argument(f"--{name}", type=float, required=True, help=f"{what} (m)")
    p.add_argument("--gamma", type=float, required=True, help="object rotation (rad)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_cmd_gqs)

    p = sub.add_parser("region", help="constraint region q(x, gamma) and its valleys")
    _add_object(p)
    for name in ("p1", "p2", "r"):
        p.add_argument(f"--{name}", type=float, required=True, help=f"{name} (m)")
    p.add_argument("--png", help="write the picture (paper Figure 4) to this file")
    p.add_argument("--min-depth", type=float, default=0.0005,
                   help="list / mark valleys at least this deep (m, default 0.0005)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_cmd_region)


def build_parser() -> argparse.ArgumentParser:
    """The full parser: every module of ``_COMMANDS`` registers its sub-commands."""
    parser = argparse.ArgumentParser(prog="fourpin", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in _COMMANDS:
        importlib.import_module(name).register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``fourpin``; returns the exit status."""
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args))
    except (ValueError, FileNotFoundError, IsADirectoryError, CliError, KeyError) as e:
        print(f"fourpin {args.command}: error: {e}", file=sys.stderr)
        return 2
    except BrokenPipeError:              # e.g. `fourpin region ... | head`: stop quietly
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 1


if __name__ == "__main__":
    sys.exit(main())
