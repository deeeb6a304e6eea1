"""The paper's figures as PNG files: ``fourpin figures --out docs/figures``.

* ``fig4_region_square.png``: the constraint region q(x, gamma) of the square (``cube``)
  for the planner's (p1, p2, r), valleys marked (paper Figure 4; drawn by
  :func:`fourpin.cli.draw_region`, the ``fourpin region`` picture);
* ``fig5_gqs_examples.png``: Eq. 5 on four grasps drawn as object + pins in {G}: some
  pins on the contour, none on, all on without closure (paper Figure 5 a-c) and a
  form closure, each with its reward;
* ``vae_reconstructions.png``: held-out objects' observation images above the shipped
  VAE's reconstructions (the learning pipeline's own renderer, observer and plot);
* ``ppo_learning_curve.png``: the PPO run's ``progress.csv`` (the learning pipeline's plot);
* ``success_vs_disturbance.png``: physical success against the disturbance force for
  the planner and the policy, from the ``table2_*.json`` files ``fourpin table2 --out``
  wrote, beside the paper's rows.

A figure whose inputs do not exist yet (no trained model, no table JSON) is skipped and
reported, the others are still drawn. Lengths in metres (drawn in mm), forces in N.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

from fourpin import polygon as P
from fourpin.evaluation.table2 import PAPER_ROWS

FIGURES = ("fig4_region_square", "fig5_gqs_examples", "vae_reconstructions",
           "ppo_learning_curve", "success_vs_disturbance")


class MissingInput(Exception):
    """A figure's input artefact does not exist (yet)."""


def _plt() -> Any:
    """matplotlib.pyplot on the headless Agg backend."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def region_figure(path: Path) -> dict[str, Any]:
    """Figure 4: q(x, gamma) of the square for its planned (p1, p2, r), valleys marked."""
    from fourpin import shapes
    from fourpin.cli import draw_region
    from fourpin.gqs import GraspScorer
    from fourpin.planner import plan

    scorer = GraspScorer(shapes.get("cube"))
    g = plan(scorer.polygon, scorer)
    if g is None:
        raise RuntimeError("the planner found no form-closure grasp of the cube")
    p = g.params
    vm = scorer.valleys(p.p1, p.p2, p.r)
    min_depth = 0.0005
    draw_region(vm, str(path), min_depth)
    deep = [v for v in vm.valleys if v.depth >= min_depth]
    return {"p1": p.p1, "p2": p.p2, "r": p.r, "valleys": len(deep),
            "global_q": vm.global_valley.q if vm.global_valley else None}


def gqs_examples() -> list[dict[str, Any]]:
    """Four grasps for Figure 5: (object name, polygon, params, pose, label, evaluation).

    Built from planned grasps: (a) the star's grasp with palm 2 opened 10 mm (palm 1 stays
    on: some pins on); (b) the gear's grasp turned by 10 deg and opened 8 mm (none on);
    (c) the square between two pins on each of two parallel edges (all on, the square
    can slide along the palms: no closure); (d) the H's planned form closure.
    """
    from fourpin import shapes
    from fourpin.gqs import GraspScorer
    from fourpin.gripper import GripperParams, default_spec
    from fourpin.planner import plan

    rho = default_spec().pin_radius
    out = []

    def add(name: str, params: GripperParams, pose: tuple[float, float, float],
            label: str) -> None:
        sc = GraspScorer(shapes.get(name))
        ev = sc.evaluate(params, pose)
        out.append({"name": name, "polygon": sc.polygon, "params": params, "pose": pose,
                    "label": label, "eval": ev})

    g = plan(shapes.get("star"))
    p, (x, y, gam) = g.params, g.pose
    # q grows by 10 mm, y shifts by -5 mm: palm 1 (y = +q/2) keeps its contact
    add("star", GripperParams(p.p1, p.p2, p.q + 0.010, p.r), (x, y - 0.005, gam),
        "(a) some pins on the contour")
    g = plan(shapes.get("gear"))
    p, (x, y, gam) = g.params, g.pose
    add("gear", GripperParams(p.p1, p.p2, p.q + 0.008, p.r), (x, y, gam + np.radians(10)),
        "(b) no pin on the contour")
    half = float(np.max(shapes.get("cube")[:, 1]))
    add("cube", GripperParams(0.020, 0.020, 2 * (half + rho), 0.0), (0.0, 0.0, 0.0),
        "(c) all pins on, no form closure")
    g = plan(shapes.get("H"))
    add("H", g.params, g.pose, "(d) form closure (planner)")
    return out


def gqs_figure(path: Path) -> dict[str, Any]:
    """Figure 5 (+ a form closure): the four grasps of :func:`gqs_examples`, rewards in titles."""
    from fourpin.gripper import default_spec, pins_from_params

    plt = _plt()
    rho = default_spec().pin_radius
    cases = gqs_examples()
    fig, axes = plt.subplots(1, len(cases), figsize=(4 * len(cases), 4.4), dpi=110)
    for ax, c in zip(axes, cases, strict=True):
        ev, p = c["eval"], c["params"]
        obj = P.transform(c["polygon"], *c["pose"]) * 1e3
        ax.fill(*np.vstack([obj, obj[:1]]).T, color="0.75", ec="k", lw=1.2)
        pins = pins_from_params(p.as_array()) * 1e3
        for k, (pin, on) in enumerate(zip(pins, ev.on_contour, strict=True)):
            ax.add_patch(plt.Circle(pin, rho * 1e3, color="tab:green" if on else "tab:red",
                                    zorder=3))
            ax.annotate(f"f{k + 1}", pin, xytext=(0, 7 if k < 2 else -12),
                        textcoords="offset points", ha="center", fontsize=8)
        for side in (0, 2):                                  # palm lines
            ax.plot(pins[side:side + 2, 0], pins[side:side + 2, 1], "--", c="tab:blue", lw=1)
        closure = "form closure" if ev.form_closure else "no closure"
        ax.set_title(f"{c['label']}\n{c['name']}: reward {ev.reward:.3f} ({closure})",
                     fontsize=9)
        ax.set_aspect("equal")
        ax.set_xlim(-45, 45)
        ax.set_ylim(-45, 45)
        ax.set_xlabel("$x_G$ (mm)")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("$y_G$ (mm)")
    fig.suptitle("Eq. 5 rewards (green pin: on the contour, red: off; dashed: palm lines)",
                 fontsize=10)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return {c["label"]: {"shape": c["name"], "reward": float(c["eval"].reward),
                         "form_closure": bool(c["eval"].form_closure)} for c in cases}


def vae_figure(path: Path, cfg: dict[str, Any], n: int = 8) -> dict[str, Any]:
    """Held-out objects' observations above the shipped VAE's reconstructions."""
    from fourpin.learn import vae
    from fourpin.learn.dataset import make_observer, make_renderer, resolve, sample_view_poses
    from fourpin.random_objects import test_set

    vae_path = resolve(cfg["vae"]["path"])
    if not vae_path.is_file():
        raise MissingInput(f"no VAE at {vae_path} (run `fourpin train-vae`)")
    model, meta = vae.load(vae_path)
    polys = test_set(n)
    rng = np.random.default_rng(int(cfg["evaluate"]["seed"]))
    poses = sample_view_poses(polys, np.arange(n), cfg["view"], rng)
    render, observe = make_renderer(cfg["dataset"]["renderer"]), make_observer(cfg)
    images = np.stack([observe(render(poly, pose)).image
                       for poly, pose in zip(polys, poses, strict=True)])
    vae.reconstruction_png(model, images, path)
    mse = vae.evaluate_mse(model, images, np.arange(n))
    return {"vae": str(vae_path), "held_out_objects": n, "mse": mse,
            "val_mse": meta.get("val_mse")}


def ppo_curve_figure(path: Path, cfg: dict[str, Any]) -> dict[str, Any]:
    """The PPO learning curve from ``<policy>_progress.csv`` shipped beside the policy (or
    the run directory's ``progress.csv``)."""
    from fourpin.learn.dataset import resolve
    from fourpin.learn.train import plot_curve

    out = resolve(cfg["ppo"]["out"])
    # the log shipped beside the policy first, then the (git-ignored) run directory's
    candidates = [out.with_name(out.stem + "_progress.csv"),
                  resolve(cfg["ppo"]["run_dir"]) / "progress.csv"]
    csv = next((c for c in candidates if c.is_file()), None)
    if csv is None:
        raise MissingInput("no PPO progress.csv at " + ", ".join(map(str, candidates))
                           + " (run `fourpin train-policy`)")
    plot_curve(csv, path)
    return {"progress_csv": str(csv)}


def load_table2(results: Path) -> dict[str, dict[str, Any]]:
    """``{file stem: table2 JSON}`` of every ``table2_*.json`` in ``results`` (sorted)."""
    return {f.stem: json.loads(f.read_text()) for f in sorted(results.glob("table2_*.json"))}


def _label(t: dict[str, Any]) -> str:
    """Legend label of one Table 2 result."""
    extra = ", true contour" if t.get("contour") == "true" else ""
    if t.get("attempts", 1) > 1:
        extra += f", <= {t['attempts']} closes"
    return f"ours: {t['method']}{extra} ({t['objects']} x {t['trials']})"


def disturbance_figure(path: Path, results: Path) -> dict[str, Any]:
    """Success rate against disturbance force, per Table 2 run, beside the paper's rows."""
    tables = load_table2(results)
    if not tables:
        raise MissingInput(f"no table2_*.json in {results} "
                           "(run `fourpin table2 --method ... --out FILE`)")
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.4, 4.2), dpi=110)
    lowest = 100.0
    for t, c in zip(tables.values(), ("tab:blue", "tab:orange", "tab:green", "tab:purple",
                                      "tab:brown"), strict=False):
        f = [row["force_n"] for row in t["by_force"]]
        s = [100 * row["success_rate"] for row in t["by_force"]]
        ax.plot(f, s, "o-", c=c, label=_label(t))
        lowest = min(lowest, *s)
        if "success_rate_any_contacts" in t and t.get("attempts", 1) == 1:  # paper's criterion
            ax.plot([0.0, t["force_n"]], [100 * t["success_rate_any_contacts"],
                                          100 * t["success_rate_5n_any_contacts"]],
                    "^:", c=c, label=f"{_label(t)}, any contacts")
        if "success_rate_certified" in t:                  # form, not friction
            cert = [100 * t["success_rate_certified"], 100 * t["success_rate_5n_certified"]]
            ax.plot([0.0, t["force_n"]], cert, "*-.", c=c, ms=9,
                    label=f"{_label(t)}, certified")
            lowest = min(lowest, *cert)
    for (name, row), c in zip(PAPER_ROWS.items(), ("0.3", "0.6"), strict=True):
        ax.plot([0, 5], [row["success_rate"] * 100, row["success_rate_5n"] * 100], "s--",
                c=c, mfc="none", label=f"paper: {name}")
    ax.set_xlabel("disturbance force (N), random planar direction, 5 s")
    ax.set_ylabel("physical success (%)")
    # where the rows differ, with room for the legend below them
    ax.set_ylim(max(0.0, 10 * np.floor(min(lowest, 84.0) / 10) - 20), 101)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="lower left")
    ax.set_title("Grasp success vs disturbance (Table 2 protocol)")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return {"tables": [str(results / f"{n}.json") for n in tables]}


def make_figures(out: Path, results: Path, cfg: dict[str, Any] | None = None,
                 only: tuple[str, ...] = FIGURES) -> dict[str, Any]:
    """Draw the ``only`` figures into ``out``; returns ``{name: info}`` (with ``path``, or
    ``skipped`` and why when the inputs are missing)."""
    from fourpin import config

    cfg = cfg or config.load("learn")
    unknown = set(only) - set(FIGURES)
    if unknown:
        raise ValueError(f"unknown figures {sorted(unknown)}; known: {', '.join(FIGURES)}")
    out.mkdir(parents=True, exist_ok=True)
    draw = {"fig4_region_square": region_figure, "fig5_gqs_examples": gqs_figure,
            "vae_reconstructions": lambda p: vae_figure(p, cfg),
            "ppo_learning_curve": lambda p: ppo_curve_figure(p, cfg),
            "success_vs_disturbance": lambda p: disturbance_figure(p, results)}
    report: dict[str, Any] = {}
    for name in only:
        path = out / f"{name}.png"
        try:
            info = draw[name](path)
        except MissingInput as e:
            report[name] = {"skipped": str(e)}
            continue
        report[name] = {"path": str(path), **info}
    return report


def _cmd_figures(args: argparse.Namespace) -> int:
    from fourpin.learn.cli import load_config

    only = tuple(args.only) if args.only else FIGURES
    report = make_figures(Path(args.out), Path(args.results), load_config(args.config), only)
    for name, info in report.items():
        if "skipped" in info:
            print(f"fourpin figures: skipped {name}: {info['skipped']}", file=sys.stderr)
    if args.json:
        print(json.dumps(report, default=float))
    else:
        print("\n".join(f"{n}: {i.get('path', 'skipped')}" for n, i in report.items()))
    return 0


def register(subparsers: Any) -> None:
    """Add ``fourpin figures`` to the command line."""
    p = subparsers.add_parser("figures", help="draw the paper's figures as PNG files")
    p.add_argument("--out", default="docs/figures", help="output folder (default docs/figures)")
    p.add_argument("--results", default="docs/results",
                   help="folder with table2_*.json files (default docs/results)")
    p.add_argument("--config", help="learning config YAML (default config/learn.yaml)")
    p.add_argument("--only", nargs="+", choices=FIGURES, help="draw only these figures")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_cmd_figures)
