"""
Benchmark of the learned method's planning time, image in -> pre-grasp out (JSON).

Loads the shipped policy (``models/policy.zip`` + ``models/vae.pt``), renders top views of
validation objects (``random_objects.validation_set``) with the configured camera and
prints one JSON object: ``plan_ms`` p50/p99/mean/max of ``GraspPolicy.plan`` (the learned
method: proposals aimed at their valleys; target: median < 20 ms per grasp) and
``plain_plan_ms`` of ``plan(aim=False)`` (the plain VAE+PPO policy) over ``--calls``
calls, the grasps' sources (aimed, planner fallback, plain), the torch thread count
and the image size.

Usage: ``python bench/bench_policy.py [--calls 500] [--threads 1]``.
"""

from __future__ import annotations

import argparse
import json

import numpy as np
import torch

from fourpin import config
from fourpin.learn.dataset import make_renderer, sample_view_poses
from fourpin.learn.policy import GraspPolicy
from fourpin.random_objects import validation_set


def main() -> None:
    """Parse arguments, time ``plan`` and print the JSON summary."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    ap.add_argument("--calls", type=int, default=500)
    ap.add_argument("--threads", type=int, default=1)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    cfg = config.load("learn")
    policy = GraspPolicy.load(None, cfg)
    polys = validation_set(20)
    rng = np.random.default_rng(0)
    ids = rng.integers(0, len(polys), args.calls)
    poses = sample_view_poses(polys, ids, cfg["view"], rng)
    render = make_renderer(cfg["dataset"]["renderer"])
    images = [render(polys[i], p) for i, p in zip(ids, poses, strict=True)]
    policy.plan(images[0])  # warm-up
    aimed = [policy.plan(img) for img in images]
    plain = [policy.plan(img, aim=False) for img in images]
    print(json.dumps({"plan_ms": _stats([g.planning_time_s for g in aimed]),
                      "plain_plan_ms": _stats([g.planning_time_s for g in plain]),
                      "sources": {k: sum(g.source == k for g in aimed)
                                  for k in ("aimed", "planner", "plain")},
                      "calls": args.calls, "threads": args.threads,
                      "image": list(images[0].shape)}))


def _stats(seconds: list[float]) -> dict[str, float]:
    """p50, p99, mean and max in ms."""
    ms = np.array(seconds) * 1e3
    return {"p50": float(np.median(ms)), "p99": float(np.percentile(ms, 99)),
            "mean": float(ms.mean()), "max": float(ms.max())}


if __name__ == "__main__":
    main()
