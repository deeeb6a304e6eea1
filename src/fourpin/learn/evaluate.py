"""Analytic evaluation of the learned policy on the held-out objects.

For each of the test objects (``random_objects.test_set``) and ``poses_per_object`` random
view poses (config ``view``, ``evaluate.seed``), the camera image is rendered with the
dataset's renderer, the policy plans from the image alone, and the grasp is executed
analytically (:func:`fourpin.learn.action.execute`: descend, settle, close, Eq. 5) on the
true polygon. Success = the settled grasp is a form closure (GQS > 1). The same samples
are also scored with two baselines read by the same
:class:`~fourpin.learn.action.ActionMap`: uniformly random actions, and the prior alone
(the action 0, what PPO starts from). ``planner=True`` adds the synthetic planner
(``fourpin.planner.plan`` on the true polygon): the fraction of objects it finds a
form-closure grasp for and its planning time. ``physical=True`` also executes the
policy's and the prior's grasps on the PyBullet rig (:func:`fourpin.learn.action.
execute_physical`, the physical env's execution: success = all four pins touch after the
close). The full physical success (arm, lift, with and without 5 N) is measured through
the sim cell by ``fourpin table2 --method policy``.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
from tqdm import tqdm

from fourpin.learn.action import Execution, execute
from fourpin.learn.dataset import make_renderer, sample_view_poses
from fourpin.learn.observation import compose
from fourpin.learn.policy import GraspPolicy


def evaluate(cfg: dict[str, Any], policy: GraspPolicy, n_objects: int = 100,
             poses_per_object: int | None = None, progress: bool = True,
             planner: bool = False, physical: bool = False) -> dict[str, Any]:
    """Return success rates, mean rewards and planning times (s) as a JSON-able dict."""
    from fourpin.gqs import GraspScorer
    from fourpin.random_objects import test_set

    k = int(poses_per_object or cfg["evaluate"]["poses_per_object"])
    polys = test_set(n_objects)
    rng = np.random.default_rng(int(cfg["evaluate"]["seed"]))
    ids = np.repeat(np.arange(len(polys)), k)
    poses = sample_view_poses(polys, ids, cfg["view"], rng)
    render = make_renderer(cfg["dataset"]["renderer"])
    pen = float(cfg["env"]["collision_penalty"])
    rows: dict[str, list[float]] = {n: [] for n in (
        "success", "reward", "collided", "plan_s", "rand_success", "rand_reward",
        "prior_success", "prior_reward")}
    rig = Execution({"execution": "physical"}) if physical else None
    rig_hits: dict[str, list[bool]] = {"success_rate": [], "prior_success_rate": []}
    per_object = np.zeros(len(polys))
    extra: dict[str, Any] = {}
    scorer = None
    for i in tqdm(range(len(ids)), desc="evaluate", unit="grasp", disable=not progress):
        j = int(ids[i])
        if i % k == 0:
            scorer = GraspScorer(polys[j])
        img = render(polys[j], poses[i])
        t0 = time.perf_counter()
        grasp = policy.plan(img)
        rows["plan_s"].append(time.perf_counter() - t0)
        out = execute(scorer, polys[j], policy.physical_action(grasp), poses[i], pen)
        rows["success"].append(out.form_closure)
        rows["reward"].append(out.reward)
        rows["collided"].append(out.collided)
        per_object[j] += out.form_closure / k
        ob = policy.observer(img)
        prior = _in_view(policy, ob, np.zeros(6))
        for name, phys in (("rand", _in_view(policy, ob, rng.uniform(-1, 1, 6))),
                           ("prior", prior)):
            base = execute(scorer, polys[j], phys, poses[i], pen)
            rows[f"{name}_success"].append(base.form_closure)
            rows[f"{name}_reward"].append(base.reward)
        if rig is not None:
            for name, phys in (("success_rate", policy.physical_action(grasp)),
                               ("prior_success_rate", prior)):
                rig_hits[name].append(rig(scorer, polys[j], phys, poses[i], pen).success)
    if rig is not None:
        rig.close()
        extra["rig"] = {n: float(np.mean(v)) for n, v in rig_hits.items()}
    m = {n: float(np.mean(v)) for n, v in rows.items()}
    if planner:
        from fourpin.planner import plan

        found, times = [], []
        for poly in tqdm(polys, desc="planner", unit="obj", disable=not progress):
            t0 = time.perf_counter()
            g = plan(poly)
            times.append(time.perf_counter() - t0)
            found.append(g is not None and bool(g.form_closure))
        extra["planner"] = {"success_rate": float(np.mean(found)),
                            "planning_time_s": float(np.mean(times))}
    return {**extra, "objects": len(polys), "poses_per_object": k, "grasps": len(ids),
            "success_rate": m["success"], "mean_reward": m["reward"],
            "collision_rate": m["collided"],
            "planning_time_s": m["plan_s"], "planning_time_max_s": float(np.max(rows["plan_s"])),
            "objects_all_success": int(np.sum(per_object == 1.0)),
            "random_policy": {"success_rate": m["rand_success"],
                              "mean_reward": m["rand_reward"]},
            "prior_action": {"success_rate": m["prior_success"],
                             "mean_reward": m["prior_reward"]},
            "timestamp": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}


def _in_view(policy: GraspPolicy, ob: Any, action: np.ndarray) -> np.ndarray:
    """The physical action (grasp pose in {V}) of a normalised ``action`` for the
    observation ``ob``, read by the policy's action map."""
    phys = policy.action_map.to_physical(action, ob.support)
    phys[3:] = compose(ob.frame, phys[3:])
    return phys
