"""Benchmark of the core library (no ROS): region, GQS and planner timings (JSON).

Prints one JSON object:

Times are CPU seconds of the benchmark process (one core; robust to other load on the
machine), except ``planner.median_wall_s``.

- ``silhouette_ms``: building an object's envelope tables (median over the objects);
- ``region_ms``: one constraint region on the default grid (1 deg x 0.5 mm), and
  ``valleys_ms``: its valleys with depths (medians);
- ``gqs_evals_per_s``: ``GraspScorer.evaluate`` on one core for a cached object:
  ``near_contact`` (random settings and poses, palms closed, then the object nudged by
  up to 0.2 mm / 0.5 deg: mostly the off-contour branch) and ``all_on_contour``
  (settled grasps and refined valleys with all four pins on the contour: closure test
  and q* look-up); ``settle_per_s`` (steepest descent + exact refinement);
- ``polygon_check_ms``: ``as_polygon`` on polygons of ``max_vertices`` vertices (convex,
  wavy, self-intersecting, collinear runs) and its refusal of ten times as many (medians);
- ``planner``: ``plan`` time per object (s; median, mean, max, including the
  scorer's construction) over the 8 paper shapes and ``--objects`` held-out random
  objects, with the number that got a form-closure grasp.

Targets (issue 3, this 2-core machine): plan < 0.25 s median, GQS > 2,000 evals/s.
Usage: ``python bench/bench_core.py [--objects 20] [--evals 3000]``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np
from tqdm import tqdm

from fourpin import polygon as P
from fourpin import random_objects, shapes
from fourpin.gqs import GraspScorer
from fourpin.gripper import default_spec
from fourpin.planner import plan
from fourpin.region import Silhouette
from fourpin.valleys import analyse


def _timed(fn, *args) -> tuple[float, object]:
    """(CPU seconds of this process, result) of ``fn(*args)``."""
    t = time.process_time()
    out = fn(*args)
    return time.process_time() - t, out


def bench_region(objects: list[np.ndarray]) -> dict[str, float]:
    """Median silhouette, region and valley times (ms) over the objects."""
    sil_t, reg_t, val_t = [], [], []
    for poly in objects:
        dt, sil = _timed(Silhouette, poly)
        sil_t.append(dt)
        dt, reg = _timed(sil.region, 0.03, 0.03, 0.0, 1, 2)
        reg_t.append(dt)
        val_t.append(_timed(analyse, reg)[0])
    return {"silhouette_ms": 1e3 * float(np.median(sil_t)),
            "region_ms": 1e3 * float(np.median(reg_t)),
            "valleys_ms": 1e3 * float(np.median(val_t))}


def bench_polygon(reps: int = 5) -> dict[str, float]:
    """Median ``as_polygon`` time (ms) of worst-case polygons (module docstring)."""
    n = P.max_vertices()
    t = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)
    circle = 0.03 * np.c_[np.cos(t), np.sin(t)]             # every vertex on the hull
    wavy = circle * (1.0 + 0.13 * np.sin(40 * t))[:, None]
    crossed = wavy.copy()
    crossed[[10, n // 2]] = crossed[[n // 2, 10]]
    s = np.linspace(0.0, 0.02, n // 4, endpoint=False)[:, None]
    square = np.vstack([np.c_[s, 0 * s], np.c_[0 * s + 0.02, s], np.c_[0.02 - s, 0 * s + 0.02],
                        np.c_[0 * s, 0.02 - s]])            # 4 corners, the rest collinear
    t10 = np.linspace(0.0, 2.0 * np.pi, 10 * n, endpoint=False)
    polys = {"convex": circle, "wavy": wavy, "self_intersecting": crossed,
             "collinear": square, "refuse_10x": 0.03 * np.c_[np.cos(t10), np.sin(t10)]}

    def check(poly: np.ndarray) -> None:
        try:
            P.as_polygon(poly)
        except ValueError:
            pass
    out: dict[str, float] = {"max_vertices": n}
    for name, poly in polys.items():
        out[name] = 1e3 * float(np.median([_timed(check, poly)[0] for _ in range(reps)]))
    return out


def bench_gqs(poly: np.ndarray, n: int, seed: int = 0) -> dict[str, float]:
    """Evaluations per second of a cached object (module docstring)."""
    sc = GraspScorer(poly)
    rng = np.random.default_rng(seed)
    lo, hi = default_spec().low_high(("p1", "p2", "r"))
    settings = rng.uniform(lo, hi, size=(8, 3))
    near = []
    while len(near) < n:
        p1, p2, r = settings[rng.integers(len(settings))]
        x, g = rng.uniform(-0.01, 0.01), rng.uniform(0, 2 * np.pi)
        q, y = sc.close(p1, p2, r, x, g)
        if np.isfinite(q):
            pose = (x + rng.uniform(-2e-4, 2e-4), y + rng.uniform(-2e-4, 2e-4),
                    g + np.deg2rad(rng.uniform(-0.5, 0.5)))
            near.append((np.array([p1, p2, q, r]), pose))
    for p1, p2, r in settings:                                # warm the caches
        sc.q_star(p1, p2, r)
    t = time.process_time()
    for params, pose in near:
        sc.evaluate(params, pose)
    near_rate = n / (time.process_time() - t)
    starts = [(settings[rng.integers(len(settings))], rng.uniform(-0.01, 0.01),
               rng.uniform(0, 2 * np.pi)) for _ in range(max(n // 10, 50))]
    t = time.process_time()
    settled = []
    for (p1, p2, r), x, g in starts:
        xs, gs = sc.settle(p1, p2, r, x, g)
        q, y = sc.close(p1, p2, r, xs, gs)
        if np.isfinite(q):
            settled.append((np.array([p1, p2, q, r]), (xs, y, gs)))
    settle_rate = len(starts) / (time.process_time() - t)
    all_on = [s for s in settled if sc.contacts(*s)[0].all()]
    g = plan(poly, scorer=sc)                   # plus the valleys of the planned setting
    if g is not None:
        p1, p2, r = g.params.p1, g.params.p2, g.params.r
        for v in sc.valleys(p1, p2, r).valleys[:20]:
            x, gam = sc.refine(p1, p2, r, v.x, v.gamma)
            q, y = sc.close(p1, p2, r, x, gam)
            if np.isfinite(q) and sc.contacts(np.array([p1, p2, q, r]), (x, y, gam))[0].all():
                all_on.append((np.array([p1, p2, q, r]), (x, y, gam)))
    reps = max(1, n // max(len(all_on), 1))
    t = time.process_time()
    for _ in range(reps):
        for params, pose in all_on:
            sc.evaluate(params, pose)
    on_rate = reps * len(all_on) / max(time.process_time() - t, 1e-9) if all_on else None
    return {"near_contact": near_rate, "all_on_contour": on_rate,
            "all_on_configurations": len(all_on), "settle_per_s": settle_rate}


def bench_planner(objects: list[np.ndarray]) -> dict[str, float]:
    """Planner wall time per object (s) and how many objects got a grasp."""
    cpu, wall, found = [], [], 0
    for poly in tqdm(objects, desc="plan", file=sys.stderr):
        t = time.perf_counter()
        dt, g = _timed(plan, poly)
        wall.append(time.perf_counter() - t)
        cpu.append(dt)
        found += g is not None and g.form_closure
    return {"median_s": float(np.median(cpu)), "mean_s": float(np.mean(cpu)),
            "max_s": float(np.max(cpu)), "median_wall_s": float(np.median(wall)),
            "objects": len(objects), "form_closure": int(found)}


def main(argv: list[str] | None = None) -> None:
    """Run the core benchmarks and print one JSON object."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--objects", type=int, default=20, help="held-out random objects")
    ap.add_argument("--evals", type=int, default=3000, help="GQS evaluations per test")
    args = ap.parse_args(argv)
    objects = [shapes.get(n) for n in shapes.NAMES] + random_objects.test_set()[:args.objects]
    out = bench_region(objects)
    out["polygon_check_ms"] = bench_polygon()
    out["gqs_evals_per_s"] = {name: bench_gqs(shapes.get(name), args.evals)
                              for name in ("H", "gear")}
    out["planner"] = bench_planner(objects)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
