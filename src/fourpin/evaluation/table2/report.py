"""Table 2's report: the paper's rows, the JSON result of a list of trials, its text table.

:func:`summarise` is the one place that turns :class:`fourpin.sequence.Trial` records
into rates (the in-process run, grasp_cell's run through the graph and the benchmarks
all report through it); :func:`format_table` prints a result beside the paper's rows.
Rates are fractions, times in s, forces in N.
"""

from __future__ import annotations

import os
import platform
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import asdict
from typing import Any

import numpy as np

from fourpin.sequence import Trial

# Table 2 of the paper: rates as fractions, planning time in s.
PAPER_ROWS: dict[str, dict[str, Any]] = {
    "[12] synthetic": {"objects": 12, "grasps": 60, "success": 57, "success_5n": 54,
                       "success_rate": 0.950, "success_rate_5n": 0.900,
                       "planning_time_s": 12.0},
    "paper VAE+PPO": {"objects": 100, "grasps": 500, "success": 472, "success_5n": 424,
                      "success_rate": 0.944, "success_rate_5n": 0.848,
                      "planning_time_s": 3.1},
}


def summarise(method: str, results: list[Trial], objects: int, trials: int, seed: int,
              force: float, workers: int, wall_s: float,
              beyond: tuple[float, ...] = ()) -> dict[str, Any]:
    """The Table 2 JSON object of a list of trials."""
    n = len(results)
    held = sum(t.held for t in results)
    held_f = sum(t.held_5n for t in results)
    any_, any_f = sum(t.held_any for t in results), sum(t.held_5n_any for t in results)
    cert = sum(t.certified for t in results)
    cert_f = sum(t.certified and t.held_5n_any for t in results)
    times = np.array([t.planning_time_s for t in results if np.isfinite(t.planning_time_s)])
    return {
        "method": method, "objects": objects, "trials": trials, "grasps": n, "seed": seed,
        "force_n": force,
        "success_rate": held / n, "success_rate_5n": held_f / n,
        "successes": held, "successes_5n": held_f,
        # the paper's criterion (lifted and still, however many pins touch)
        "success_rate_any_contacts": any_ / n, "success_rate_5n_any_contacts": any_f / n,
        "successes_any_contacts": any_, "successes_5n_any_contacts": any_f,
        # form, not friction: held, then certified (frictionless pushes, reached closure)
        "success_rate_certified": cert / n, "success_rate_5n_certified": cert_f / n,
        "successes_certified": cert, "successes_5n_certified": cert_f,
        "planning_time_s": float(times.mean()) if times.size else None,
        "planning_time_median_s": float(np.median(times)) if times.size else None,
        "planning_time_max_s": float(times.max()) if times.size else None,
        "planned_rate": sum(t.planned for t in results) / n,
        "sources": dict(Counter(t.source for t in results if t.source)),
        "mean_attempts": sum(t.attempts for t in results) / n,
        "successes_after_regrasp": sum(t.held and t.attempts > 1 for t in results),
        "by_force": [{"force_n": 0.0, "success_rate": held / n},
                     {"force_n": force, "success_rate": held_f / n}]
        + [{"force_n": f, "success_rate": sum(t.held_beyond[j] for t in results) / n}
           for j, f in enumerate(beyond)],
        "failures": dict(Counter(t.failure for t in results if t.failure)),
        "paper": PAPER_ROWS,
        "wall_s": wall_s, "workers": workers,
        "machine": {"cpu": platform.processor() or platform.machine(),
                    "cores": os.cpu_count(), "python": platform.python_version()},
        "timestamp": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "per_trial": [asdict(t) for t in results],
    }


def by_family(results: list[Trial], family_of: Callable[[int], str | None]
              ) -> dict[str, dict[str, Any]]:
    """Grasps, success and certified rates per held-out family, ``family_of(object)``
    naming each trial's (:func:`fourpin.random_objects.family_of` of its set)."""
    by: dict[str, list[Trial]] = {}
    for t in results:
        by.setdefault(family_of(t.object), []).append(t)
    return {f: {"grasps": len(ts), "success_rate": sum(t.held for t in ts) / len(ts),
                "success_rate_certified": sum(t.certified for t in ts) / len(ts)}
            for f, ts in by.items()}


def format_table(res: dict[str, Any]) -> str:
    """The result as a text table beside the paper's rows."""
    def row(name: str, objects: int, grasps: int, s: int, s5: int, t: float | None) -> str:
        time_s = "-" if t is None else f"{t:.3g}"
        return (f"{name:<30}{objects:>8}   {f'{s}/{grasps}':>9} ({100 * s / grasps:5.1f}%)"
                f"   {f'{s5}/{grasps}':>9} ({100 * s5 / grasps:5.1f}%)   {time_s:>10}")

    f = res["force_n"]
    lines = [f"{'method':<30}{'objects':>8}   {'no disturbance':>18}   "
             f"{f'{f:g} N disturbance':>18}   {'planning [s]':>12}"]
    for name, p in res["paper"].items():
        lines.append(row(name, p["objects"], p["grasps"], p["success"], p["success_5n"],
                         p["planning_time_s"]))
    name = res["method"]
    if res.get("attempts", 1) > 1:
        name += f", <= {res['attempts']} closes"
    lines.append(row(f"ours: {name}", res["objects"], res["grasps"],
                     res["successes"], res["successes_5n"], res["planning_time_s"]))
    if "successes_any_contacts" in res:
        lines.append(row("  any contacts (paper's)", res["objects"], res["grasps"],
                         res["successes_any_contacts"], res["successes_5n_any_contacts"],
                         None))
    if "successes_certified" in res:
        lines.append(row("  certified (form closure)", res["objects"], res["grasps"],
                         res["successes_certified"], res["successes_5n_certified"], None))
    fails = ", ".join(f"{k} {v}" for k, v in sorted(res["failures"].items())) or "none"
    lines.append(f"failures by stage: {fails}; wall time {res['wall_s']:.0f} s "
                 f"({res['workers']} worker(s))")
    return "\n".join(lines)
