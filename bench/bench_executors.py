"""
Benchmark: the Ray executor against the process pool on this machine (JSON).

Runs the same Table 2 trials (``--method``, the first ``--objects`` test objects x
``--trials``, ``--workers`` workers) with ``--executor process`` and ``--executor ray``
(a local Ray instance) and prints one JSON object: per executor the wall seconds and the
throughput in trials/s; ``ray_vs_pool`` (the throughput ratio; goal >= 0.9 on one
machine); ``overhead_s_per_trial`` (Ray's extra wall time per trial, start-up excluded)
and ``ray_startup_s`` (``ray.init`` + ``ray.shutdown`` of a local instance), from which
the time of N hosts x C cores is about ``startup + trials x (cpu_s_per_trial / (N C) +
overhead)``; and whether both gave identical per-trial results.

Usage: ``python bench/bench_executors.py [--objects 10] [--trials 2] [--workers 2]``.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time


def main(argv: list[str] | None = None) -> int:
    """Run both executors and print one JSON object."""
    from fourpin import provenance
    from fourpin.evaluation import table2
    from fourpin.executors import import_ray

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    ap.add_argument("--method", default="planner", choices=table2.METHODS)
    ap.add_argument("--objects", type=int, default=10)
    ap.add_argument("--trials", type=int, default=2)
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args(argv)
    ray = import_ray()
    t0 = time.perf_counter()
    ray.init(num_cpus=args.workers, include_dashboard=False, log_to_driver=False,
             configure_logging=False, object_store_memory=100 * 2**20)
    ray.shutdown()
    startup = time.perf_counter() - t0
    res, trials = {}, {}
    for ex in ("process", "ray"):
        t0 = time.perf_counter()
        r = table2.run(args.method, args.objects, args.trials, workers=args.workers,
                       progress=False, executor=ex)
        wall = time.perf_counter() - t0
        n = r["grasps"]
        res[ex] = {"wall_s": wall, "trials": n, "trials_per_s": n / wall}
        trials[ex] = sorted(({k: v for k, v in t.items() if k != "planning_time_s"}
                             for t in r["per_trial"]), key=lambda t: (t["object"], t["trial"]))
    n = res["ray"]["trials"]
    out = {
        "method": args.method, "objects": args.objects, "trials": args.trials,
        "workers": args.workers, "cores": os.cpu_count(), **res,
        "ray_vs_pool": res["ray"]["trials_per_s"] / res["process"]["trials_per_s"],
        "target_ray_vs_pool": 0.9,
        "ray_startup_s": startup,
        "overhead_s_per_trial": (res["ray"]["wall_s"] - startup - res["process"]["wall_s"]) / n,
        "cpu_s_per_trial": args.workers * res["process"]["wall_s"] / n,
        "identical": trials["process"] == trials["ray"],
        "ray_version": ray.__version__,
        "command": provenance.command_line("python bench/bench_executors.py"),
    }
    print(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
