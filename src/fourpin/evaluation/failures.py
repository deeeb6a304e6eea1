"""Why the certification failed: ``fourpin failures RESULT.json`` on a Table 2 result.

A trial that holds with friction but is not certified is one of two things, and they need
different cures:

- **strength**: the reached grasp is a form closure, too weak for the certification's
  push (a shallow valley, or a deep one that a push at or off the centre of mass breaks);
  a cure is a stronger valley;
- **execution**: the physical close left no form closure to judge (it ended outside the
  valley it aimed at, on a slope that friction held, or with the object squeezed out
  from between the palms); a cure is a better aim or close.

The cell's 5 N test cannot tell them apart, nor can the certification alone. This command
certifies each failed trial's reached state again (its ``params`` and ``object_pose``),
on the same rig but with a gentle push (``--force``, default 0.5 N) in ``--draws`` seeded
directions: a grasp certified in every draw is a strength failure, in none an execution
failure, in some a ``mixed`` one; a trial that was not held is ``not_held``. Each
classified trial also says where its reached pose lies among the true outline's
form-closure valleys of the executed setting (:func:`outline_valley`): in one, beside
them, or at a setting that has none (a valley of the seen contour only). Units: N, m.
"""

from __future__ import annotations

import argparse
import copy
import json
import time
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from fourpin import provenance

CLASSES = ("strength", "execution", "mixed", "not_held")


def gentle_certifier(force: float) -> Any:
    """The certification rig (:meth:`DisturbanceRig.certification_rig`) whose two pushes
    are ``force`` N instead of ``certification.force``."""
    from fourpin import config
    from fourpin.sim.disturbance import DisturbanceRig

    cfg = copy.deepcopy(config.load("sim"))
    cfg["certification"]["force"] = float(force)
    return DisturbanceRig.certification_rig(cfg)


def classify(rig: Any, poly: np.ndarray, params: tuple[float, ...],
             pose: tuple[float, ...], seeds: list[list[int]]) -> dict[str, Any]:
    """Certify a reached grasp (``params`` (p1, p2, q, r) m, the object's ``pose`` (x, y m,
    gamma rad) in {G}) on ``rig`` once per seed; its class (module docstring), how many
    draws it held and whether the contacts reached are a first-order form closure."""
    from fourpin.gripper import GripperParams

    outs = [rig.certify(poly, GripperParams(*params), tuple(pose), np.random.default_rng(s))
            for s in seeds]
    held = sum(c.certified for c in outs)
    cls = "strength" if held == len(outs) else "execution" if held == 0 else "mixed"
    return {"class": cls, "held_draws": held, "draws": len(outs),
            "form_closure": bool(outs[0].form_closure),
            "relaxation": [float(v) for v in outs[0].relaxation]}


def outline_valley(poly: np.ndarray, params: tuple[float, ...],
                   pose: tuple[float, ...]) -> str:
    """Where the reached grasp lies among the true outline's form-closure valleys of its
    setting (p1, p2, r of ``params``; ``pose`` (x, y, gamma) of the object in {G}):
    ``reached`` (its basin's bottom is a form closure at least ``planner.min_depth`` deep),
    ``elsewhere`` (the setting has such valleys, the reached basin is none of them) or
    ``none`` (the setting has none: a valley the seen contour had but the object has not)."""
    from fourpin import config
    from fourpin.gqs import GraspScorer

    sc = GraspScorer(poly)
    p1, p2, _, r = (float(v) for v in params)
    min_depth = float(config.load("planner")["planner"]["min_depth"])
    vm = sc.valleys(p1, p2, r)

    def closure(x: float, gamma: float) -> bool:
        """Whether the refined corner from (x, gamma) is a closure with all pins on."""
        x, gamma = sc.refine(p1, p2, r, x, gamma)
        q, y = sc.close(p1, p2, r, x, gamma)
        if not np.isfinite(q):
            return False
        on, _, _, fc = sc.contacts(np.array([p1, p2, q, r]), (x, y, gamma))
        return bool(on.all() and fc)

    deep = [v for v in vm.valleys if v.depth >= min_depth]
    root = vm.descend(*vm.region.cell(float(pose[0]), float(pose[2])))
    mine = next((v for v in deep if (v.i, v.j) == root), None)
    if mine is not None and closure(mine.x, mine.gamma):
        return "reached"
    return "elsewhere" if any(closure(v.x, v.gamma) for v in deep if v is not mine) else "none"


def diagnose(result: dict[str, Any], force: float = 0.5, draws: int = 4,
             progress: bool = True) -> dict[str, Any]:
    """Classify every trial of a Table 2 ``result`` (its JSON object, with ``per_trial``
    and ``object_set``) that was not certified; the counts by class, by family and by
    :func:`outline_valley`."""
    from fourpin import random_objects

    if not np.isfinite(force) or force <= 0:
        raise ValueError(f"force must be a positive number of newtons, got {force}")
    if draws < 1:
        raise ValueError(f"draws must be >= 1, got {draws}")
    if "per_trial" not in result or "object_set" not in result:
        raise ValueError("not a Table 2 result: it needs per_trial and object_set "
                         "(fourpin table2 --out FILE writes one)")
    name = result["object_set"]
    failed = [t for t in result["per_trial"] if not t["certified"]]
    polys = random_objects.object_set(name, max((t["object"] for t in failed), default=0) + 1)
    seed = int(result.get("seed", 0))
    rows = []
    rig = gentle_certifier(force) if failed else None
    try:
        for t in tqdm(failed, desc="failures", unit="trial", disable=not progress):
            row = {"object": t["object"], "trial": t["trial"],
                   "family": random_objects.family_of(name, t["object"]),
                   "source": t.get("source", ""), "depth": t.get("depth", 0.0),
                   "params": t.get("params", []), "failure": t["failure"]}
            if not t["held_any"] or not t.get("params") or not t.get("object_pose"):
                row.update({"class": "not_held", "held_draws": 0, "draws": 0})
            else:
                seeds = [[seed, t["object"], t["trial"], 3, d] for d in range(draws)]
                poly = polys[t["object"]]
                row.update(classify(rig, poly, t["params"], t["object_pose"], seeds),
                           outline_valley=outline_valley(poly, t["params"], t["object_pose"]))
            rows.append(row)
    finally:
        if rig is not None:
            rig.close()
    by_family: dict[str, Counter[str]] = {}
    for r in rows:
        if r["family"] is not None:
            by_family.setdefault(r["family"], Counter())[r["class"]] += 1
    return {"object_set": name, "method": result.get("method"),
            "policy_sha256": result.get("policy_sha256"), "grasps": len(result["per_trial"]),
            "failures": len(rows), "force_n": float(force), "draws": draws,
            "by_class": {c: sum(r["class"] == c for r in rows) for c in CLASSES},
            "by_family": {f: dict(c) for f, c in sorted(by_family.items())},
            "by_outline_valley": dict(Counter(r["outline_valley"] for r in rows
                                              if "outline_valley" in r)),
            "per_trial": rows}


def _cmd_failures(args: argparse.Namespace) -> int:
    path = Path(args.result)
    try:
        result = json.loads(path.read_text())
    except json.JSONDecodeError as e:
        raise ValueError(f"{path} is not JSON: {e}") from e
    t0 = time.perf_counter()
    res = diagnose(result, args.force, args.draws, not args.no_progress)
    res.update(result=str(path), wall_s=time.perf_counter() - t0,
               command=provenance.command_line())
    if args.out:
        Path(args.out).write_text(json.dumps(res, indent=1))
    if args.json:
        print(json.dumps(res))
    else:
        counts = ", ".join(f"{c} {n}" for c, n in res["by_class"].items())
        lines = [f"{res['failures']} of {res['grasps']} grasps not certified ({counts}; "
                 f"gentle push {res['force_n']:g} N, {res['draws']} draws)"]
        lines += [f"  {f}: " + ", ".join(f"{c} {n}" for c, n in sorted(c_.items()))
                  for f, c_ in res["by_family"].items()]
        lines.append("  the true outline's valley at the executed setting: " + ", ".join(
            f"{v} {n}" for v, n in sorted(res["by_outline_valley"].items())))
        print("\n".join(lines))
    return 0


def register(subparsers: Any) -> None:
    """Add ``fourpin failures`` to the command line."""
    p = subparsers.add_parser("failures", help="why a Table 2 run's grasps were not "
                                               "certified: strength or execution")
    p.add_argument("result", help="a Table 2 result JSON (fourpin table2 --out FILE)")
    p.add_argument("--force", type=float, default=0.5,
                   help="the gentle push that tells a weak closure from none (N, default 0.5)")
    p.add_argument("--draws", type=int, default=4,
                   help="seeded push draws per failed trial (default 4)")
    p.add_argument("--out", help="also write the JSON object to this file")
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_cmd_failures)
