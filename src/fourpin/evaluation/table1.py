"""Table 1 of the paper: ``fourpin table1 [--trials N] [--friction normal|near_zero] --json``.

The prototype experiment (paper Sec. 4.2) in physics (:mod:`fourpin.sim.disturbance`):
each of the eight shapes gets its planner grasp (:func:`fourpin.planner.plan`, timed),
then ``N`` trials (default 20) per column: no disturbance, a random planar force of
0-1 N, of 1-5 N, for 5 s on the object held by the fixed gripper. A trial succeeds when
the object's pose relative to {G} moved less than 2 mm and 2 deg (``config/sim.yaml``).
Trials differ by the placement error and the force (direction uniform, magnitude uniform
in the column's range), seeded by ``(seed, shape, column, trial)``.

``--friction near_zero`` repeats the experiment with frictionless pins and table: holds
then come from form alone. Every trial is also *certified* where the push left it
(:meth:`fourpin.sim.disturbance.DisturbanceRig.certify`: closed again without friction,
5 N at and off the centre of mass, closure of the contacts): ``certified`` = held and
certified. The table prints beside the paper's; ``--json`` prints one JSON object with
``success_rate`` (no disturbance), ``success_rate_1n``, ``success_rate_5n``,
``success_rate_overall``, their ``*_certified`` twins, per-shape ``rows`` and
``planning_time_s`` (mean). Units: m, rad, N, s.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from fourpin import provenance
from fourpin.executors import add_arguments as add_executor_arguments
from fourpin.executors import check as check_executor
from fourpin.executors import run_jobs

COLUMNS = ("none", "1n", "5n")
COLUMN_TITLES = {"none": "No Disturbance", "1n": "1.0 N Disturbance", "5n": "5.0 N Disturbance"}
# Table 1 of the paper: successful trials out of 20.
PAPER: dict[str, tuple[int, int, int]] = {
    "H": (20, 20, 20), "X": (20, 20, 20), "S": (20, 20, 19), "Z": (20, 19, 19),
    "gear": (19, 19, 18), "cross": (20, 20, 20), "cube": (20, 20, 20), "star": (20, 20, 19),
}
PAPER_TRIALS = 20


def plan_all(names: tuple[str, ...]) -> dict[str, Any]:
    """Planner grasp and planning time (s) per shape: ``{name: (PlannedGrasp | None, t)}``."""
    from fourpin import shapes
    from fourpin.planner import plan

    out = {}
    for name in names:
        t0 = time.perf_counter()
        g = plan(shapes.get(name))
        out[name] = (g, time.perf_counter() - t0)
    return out


def _run_shape(name: str, grasp: Any, trials: int, seed: int,
               friction: str) -> dict[str, Any]:
    """All trials of one shape (one executor job): ``{column: [TrialResult json]}``."""
    from fourpin import shapes
    from fourpin.shapes import NAMES
    from fourpin.sim.disturbance import DisturbanceRig

    rig = DisturbanceRig(friction)
    ranges = rig.cfg["disturbance"]["ranges"]
    res: dict[str, list[dict[str, Any]]] = {}
    try:
        for ci, col in enumerate(COLUMNS):
            res[col] = []
            for k in range(trials):
                rng = np.random.default_rng([seed, NAMES.index(name), ci, k])
                r = rig.trial(shapes.get(name), grasp.params, grasp.pose,
                              tuple(ranges[col]), rng)
                res[col].append(r.to_json())
    finally:
        rig.close()
    return res


def run(trials: int = 20, seed: int = 0, friction: str = "normal", workers: int = 1,
        progress: bool = True, names: tuple[str, ...] | None = None,
        executor: str = "process", address: str | None = None) -> dict[str, Any]:
    """Run the experiment (on ``names``, default the paper's eight shapes); return the
    JSON-ready result (see the module docstring). ``workers`` rigs run one shape at a time
    on ``executor`` (:mod:`fourpin.executors`, with a Ray cluster's
    ``address``)."""
    from fourpin.shapes import NAMES

    check_executor(executor, workers, address)
    if trials < 1:
        raise ValueError(f"trials must be >= 1, got {trials}")
    names = NAMES if names is None else tuple(names)
    unknown = [n for n in names if n not in PAPER]
    if unknown:
        raise ValueError(f"unknown shapes {unknown}; Table 1 has {', '.join(NAMES)}")
    plans = plan_all(names)
    jobs = [(n, plans[n][0], trials, seed, friction) for n in names if plans[n][0] is not None]
    bar = tqdm(total=len(jobs), desc=f"table1 ({friction})", unit="shape",
               disable=not progress)
    results: dict[str, dict[str, list[dict[str, Any]]]] = {}
    for j, res in run_jobs(_run_shape, jobs, workers, executor, address):
        results[jobs[j][0]] = res
        bar.update()
    bar.close()
    rows = []
    for name in names:
        g, t = plans[name]
        row: dict[str, Any] = {"shape": name, "planning_time_s": t, "planned": g is not None,
                               "paper": dict(zip(COLUMNS, PAPER[name], strict=True))}
        if g is not None:
            row["gqs"] = g.gqs
            row["grasp"] = {"p1": g.params.p1, "p2": g.params.p2, "q": g.params.q,
                            "r": g.params.r, "pose": list(map(float, g.pose))}
        for col in COLUMNS:
            trials_ = results.get(name, {}).get(col, [])
            row[col] = sum(bool(r["held"]) for r in trials_)
            row[f"{col}_certified"] = sum(bool(r["certified"]) for r in trials_)
            row[f"{col}_max_displacement_m"] = max((r["displacement"] for r in trials_),
                                                  default=float("nan"))
            row[f"{col}_max_push_displacement_m"] = max(
                (r["max_displacement"] for r in trials_), default=float("nan"))
        rows.append(row)
    total = len(names) * trials
    rate = {col: sum(r[col] for r in rows) / total for col in COLUMNS}
    cert = {col: sum(r[f"{col}_certified"] for r in rows) / total for col in COLUMNS}
    return {
        "friction": friction, "trials": trials, "seed": seed, "executor": executor,
        "success_rate": rate["none"], "success_rate_1n": rate["1n"],
        "success_rate_5n": rate["5n"],
        "success_rate_overall": sum(rate.values()) / len(COLUMNS),
        "success_rate_certified": cert["none"], "success_rate_1n_certified": cert["1n"],
        "success_rate_5n_certified": cert["5n"],
        "success_rate_overall_certified": sum(cert.values()) / len(COLUMNS),
        "planning_time_s": float(np.mean([plans[n][1] for n in names])),
        "paper": {"success_rate_overall": _paper_overall(),
                  "rows": {n: dict(zip(COLUMNS, v, strict=True)) for n, v in PAPER.items()}},
        "rows": rows,
    }


def _paper_overall() -> float:
    """Overall success of the paper's Table 1 (all cells)."""
    return sum(sum(v) for v in PAPER.values()) / (len(PAPER) * len(COLUMNS) * PAPER_TRIALS)


def format_table(res: dict[str, Any]) -> str:
    """The result beside the paper's numbers, as text."""
    n = res["trials"]
    head = f"{'Object':<8}" + "".join(f"{COLUMN_TITLES[c]:>26}" for c in COLUMNS)
    lines = [f"Table 1 ({res['friction']} friction): this simulation vs paper "
             f"[successful/total]", head]
    for r in res["rows"]:
        cells = "".join(f"{r[c]:>11}/{n:<3} vs {r['paper'][c]:>2}/{PAPER_TRIALS:<5}"
                        for c in COLUMNS)
        lines.append(f"{r['shape']:<8}{cells}")
    lines.append(f"success: none {res['success_rate']:.1%}, 0-1 N {res['success_rate_1n']:.1%},"
                 f" 1-5 N {res['success_rate_5n']:.1%}, overall "
                 f"{res['success_rate_overall']:.1%} (paper overall "
                 f"{res['paper']['success_rate_overall']:.1%}, 'all objects' 95.0%)")
    lines.append(f"certified (form, not friction): none {res['success_rate_certified']:.1%}, "
                 f"0-1 N {res['success_rate_1n_certified']:.1%}, 1-5 N "
                 f"{res['success_rate_5n_certified']:.1%}, overall "
                 f"{res['success_rate_overall_certified']:.1%}")
    lines.append(f"mean planning time {res['planning_time_s']:.2f} s")
    return "\n".join(lines)


def _cmd(args: argparse.Namespace) -> int:
    res = run(args.trials, args.seed, args.friction, args.workers, progress=True,
              executor=args.executor, address=args.address)
    res["command"] = provenance.command_line()
    if args.out:
        Path(args.out).write_text(json.dumps(res, indent=1))
    print(json.dumps(res) if args.json else format_table(res))
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add ``fourpin table1`` to the CLI."""
    p = subparsers.add_parser("table1", help="Table 1: disturbance test of planned grasps "
                              "on the 8 shapes (physics)")
    p.add_argument("--trials", type=int, default=20, help="trials per shape and column")
    p.add_argument("--friction", choices=("normal", "near_zero"), default="normal",
                   help="near_zero: frictionless pins and table (holds by form alone)")
    p.add_argument("--seed", type=int, default=0)
    add_executor_arguments(p, "one shape")
    p.add_argument("--out", help="also write the JSON result to this file")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_cmd)
