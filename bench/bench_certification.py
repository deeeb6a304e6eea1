"""Benchmark of the certification's physics: does the judge's verdict converge? (JSON)

Grasps of validation objects (the planner's, and its search aimed at settings about it,
:func:`fourpin.planner.aim`, on ``families_validation`` and ``validation`` outlines) are
closed on the rig with friction at the cell's physics
(:meth:`fourpin.sim.disturbance.DisturbanceRig.close_on`); each reached grasp with four
pins touching is then certified at several solver settings (PGS iterations at a time
step), from the same reached state with the same push draws. Prints one JSON object:

- ``grasps``: how many were certified;
- ``settings``: per ``"<iterations>@<step> ms"``, ``certified`` (count),
  ``agree_with_reference`` (the fraction of grasps with the verdict of the reference, the
  last setting: the configured iterations at half the step) and
  ``wall_s_per_certification``;
- ``configured``: the certification's setting (``certification.solver_iterations``
  at ``physics.time_step``) and its agreement with the reference.

Target: the configured setting agrees with the reference at least as well as the
neighbouring settings do with each other (the judge is converged where it is run).
Usage: ``python bench/bench_certification.py [--objects 8] [--settings 3]``.
"""

from __future__ import annotations

import argparse
import copy
import json
import sys
import time

import numpy as np
from tqdm import tqdm

from fourpin import config, random_objects
from fourpin.gripper import GripperParams, default_spec
from fourpin.planner import PlannedGrasp, aim, plan
from fourpin.sim.disturbance import DisturbanceRig


def settings() -> list[tuple[int, float]]:
    """(iterations, time step s): the cell's, 100, the configured, twice it, and the
    configured at half the step (the reference, last)."""
    sim = config.load("sim")
    cell, dt = int(sim["physics"]["solver_iterations"]), float(sim["physics"]["time_step"])
    conf = int(sim["certification"]["solver_iterations"])
    its = sorted({cell, 100, conf, 2 * conf})
    return [(i, dt) for i in its] + [(conf, dt / 2)]


def grasps(n_objects: int, n_settings: int, seed: int = 0) -> list[tuple[np.ndarray, PlannedGrasp]]:
    """(outline, grasp) pairs: per object the planner's grasp, and the planner's search aimed
    at ``n_settings - 1`` settings drawn about it (4 mm std on p1, p2 and r), which finds
    other, often shallower valleys."""
    half = -(-n_objects // 2)
    objs = (random_objects.object_set("families_validation", half)
            + random_objects.object_set("validation", n_objects - half))
    rng = np.random.default_rng(seed)
    lo, hi = np.array([default_spec().ranges[k] for k in ("p1", "p2", "r")]).T
    out = []
    for poly in objs:
        g0 = plan(poly)
        if g0 is None:
            continue
        out.append((poly, g0))
        centre = np.array([g0.params.p1, g0.params.p2, g0.params.r])
        for _ in range(n_settings - 1):
            g = aim(poly, np.clip(centre + rng.normal(0.0, 0.004, 3), lo, hi)[None, :])
            if g is not None:
                out.append((poly, g))
    return out


def main() -> None:
    """Parse the arguments, certify every grasp at every setting, print the JSON."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--objects", type=int, default=8)
    ap.add_argument("--settings", type=int, default=3,
                    help="grasps per object: the planner's and settings about it")
    args = ap.parse_args()
    base = DisturbanceRig("normal")
    rigs = {}
    for its, dt in settings():
        cfg = copy.deepcopy(base.cfg)
        cfg["physics"]["solver_iterations"], cfg["physics"]["time_step"] = its, dt
        rigs[f"{its}@{dt * 1e3:g} ms"] = DisturbanceRig("near_zero", cfg)
    verdicts: dict[str, list[bool]] = {k: [] for k in rigs}
    wall = dict.fromkeys(rigs, 0.0)
    for i, (poly, g) in enumerate(tqdm(grasps(args.objects, args.settings),
                                       desc="certify", file=sys.stderr)):
        p = g.params
        closed = base.close_on(poly, p.p1, p.p2, p.r, g.pose)
        if not all(closed.contacts):
            continue
        reached = GripperParams(p.p1, p.p2, closed.q, p.r)
        for k, rig in rigs.items():
            t0 = time.perf_counter()
            c = rig.certify(poly, reached, closed.pose, np.random.default_rng(i))
            wall[k] += time.perf_counter() - t0
            verdicts[k].append(bool(c.certified))
    for rig in (base, *rigs.values()):
        rig.close()
    ref = np.array(verdicts[list(rigs)[-1]])
    n = len(ref)
    out = {k: {"certified": int(sum(v)),
               "agree_with_reference": float(np.mean(np.array(v) == ref)) if n else None,
               "wall_s_per_certification": wall[k] / n if n else None}
           for k, v in verdicts.items()}
    phys, cert = base.cfg["physics"], base.cfg["certification"]
    conf = f"{int(cert['solver_iterations'])}@{float(phys['time_step']) * 1e3:g} ms"
    print(json.dumps({"grasps": n, "settings": out, "reference": list(rigs)[-1],
                      "configured": {"setting": conf, **out[conf]}}))


if __name__ == "__main__":
    main()
