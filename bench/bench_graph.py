"""
Benchmark: the same Table 2 trials through the ROS graph and in-process (JSON).

Runs the first ``--count`` objects of ``--set`` x ``--trials`` with ``--method``, seeds
``--seed``, twice: in-process (``fourpin.evaluation.table2.Runner``, one cell) and through
the graph (``ros2 run fourpin_policy grasp_cell --set ...``: sim_node at
``real_time_factor`` 0, every node on sim time, a private ROS domain on loopback). Both run
the one grasp sequence, ``fourpin.sequence.GraspSequence``. Prints one JSON object:

- ``in_process`` / ``graph``: wall seconds per trial after start-up, and the Table 2
  rates (held, held 5 N, certified, any contacts);
- ``ratio``: graph / in-process wall time per trial (target <= 1.3), and the median of the
  trial-by-trial ratios (``trial_wall_s``: each trial's wall s, either way);
- ``agreement``: trials with the same outcome (held, held 5 N, certified), and per rate
  the difference against two binomial standard errors (``within_noise``).

Usage: ``python bench/bench_graph.py [--method planner] [--count 20] [--trials 2]``
(after ``make setup``; ``. ./env.sh``). Each trial is a few seconds of CPU either way.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

import numpy as np
from tqdm import tqdm

RATES = ("success_rate", "success_rate_5n", "success_rate_certified",
         "success_rate_any_contacts")
OUTCOME = ("held", "held_5n", "certified")


def in_process(method: str, set_name: str, count: int, trials: int, seed: int) -> dict:
    """Run the trials in one in-process cell; the Table 2 result plus wall s per trial."""
    from fourpin.evaluation import table2
    from fourpin.random_objects import object_set

    polys = object_set(set_name, count)
    runner = table2.Runner(method)
    out, walls, t0 = [], [], time.perf_counter()
    for i in tqdm(range(count), desc="in-process", file=sys.stderr):
        for k in range(trials):
            start = time.perf_counter()
            out.append(runner.trial(polys[i], i, k, seed, 5.0))
            walls.append(round(time.perf_counter() - start, 3))
    wall = time.perf_counter() - t0
    return {**table2.summarise(method, out, count, trials, seed, 5.0, 1, wall),
            "trial_wall_s": walls}


def through_graph(method: str, set_name: str, count: int, trials: int, seed: int,
                  domain: int) -> dict:
    """Run the trials through the graph (grasp_cell); its Table 2 result (``wall_s``: the
    trials only, after the nodes are up)."""
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    cmd = ["ros2", "run", "fourpin_policy", "grasp_cell", "--set", set_name, "--count",
           str(count), "--trials", str(trials), "--method", method, "--seed", str(seed),
           "--disturbance", "5.0", "--json"]
    p = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=3600)
    if p.returncode != 0:
        raise RuntimeError(f"grasp_cell failed ({p.returncode}): {p.stderr[-2000:]}")
    return json.loads(p.stdout)


def agreement(a: dict, b: dict) -> dict:
    """Per-trial outcome agreement and per-rate differences against binomial noise."""
    key = {(t["object"], t["trial"]): t for t in a["per_trial"]}
    same = sum(all(key[(t["object"], t["trial"])][k] == t[k] for k in OUTCOME)
               for t in b["per_trial"])
    n = a["grasps"]
    rates = {}
    for r in RATES:
        p = (a[r] + b[r]) / 2
        se = float(np.sqrt(max(p * (1 - p), 1.0 / n) * 2 / n))  # two independent proportions
        rates[r] = {"in_process": a[r], "graph": b[r], "difference": b[r] - a[r],
                    "two_sigma": 2 * se, "within_noise": abs(b[r] - a[r]) <= 2 * se}
    return {"same_outcome": same, "trials": n, "rates": rates}


def main(argv: list[str] | None = None) -> int:
    """Run both and print one JSON object."""
    from fourpin import provenance

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    ap.add_argument("--method", default="planner", choices=("planner", "policy", "plain_policy"))
    ap.add_argument("--set", default="test")
    ap.add_argument("--count", type=int, default=20)
    ap.add_argument("--trials", type=int, default=2)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--domain", type=int, default=141, help="private ROS_DOMAIN_ID")
    args = ap.parse_args(argv)
    local = in_process(args.method, args.set, args.count, args.trials, args.seed)
    graph = through_graph(args.method, args.set, args.count, args.trials, args.seed,
                          args.domain)
    n = local["grasps"]
    res = {
        "method": args.method, "set": args.set, "objects": args.count, "trials": args.trials,
        "seed": args.seed,
        "in_process": {"wall_s_per_trial": local["wall_s"] / n,
                       "trial_wall_s": local["trial_wall_s"], **{r: local[r] for r in RATES}},
        "graph": {"wall_s_per_trial": graph["wall_s"] / n,
                  "trial_wall_s": graph["trial_wall_s"], **{r: graph[r] for r in RATES}},
        "ratio": (graph["wall_s"] / n) / (local["wall_s"] / n),
        # the same trial through the graph over in-process, trial by trial
        "ratio_per_trial_median": float(np.median(np.divide(graph["trial_wall_s"],
                                                            local["trial_wall_s"]))),
        "target_ratio": 1.3,
        "agreement": agreement(local, graph),
        "policy_sha256": graph.get("policy_sha256"),
        "command": provenance.command_line("python bench/bench_graph.py"),
        "cores": os.cpu_count(),
    }
    print(json.dumps(res, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
