"""Table 2 of the paper: ``fourpin table2 [--objects N] [--trials K] --method planner|policy``.

Each of ``N`` objects of a set (``--set``, default the held-out ``random_objects.test_set``)
gets ``K`` trials (default 5) in the PyBullet cell (:class:`fourpin.sim.cell.GraspCell`):
the object is spawned at a seeded random pose in the workspace, then the grasp sequence
runs, :class:`fourpin.sequence.GraspSequence`, the same code that the ROS ``grasp_node``
runs through the graph: locate, view, plan (timed), approach, close, lift, hold (no force,
5 s: success *without disturbance*), push (exactly ``--force`` N, default 5, in a random
planar direction for 5 s: success *with 5 N*), certify (form, not friction: the grasp
closed again without friction, its weight carried, pushed 5 N at and off the centre of
mass, and the closure of the contacts reached: ``certified``), then optionally
(``--beyond F ...``) larger forces on the same grasp for the success-vs-disturbance curve.
Thresholds: the object's pose in {G} moves < 2 mm and < 2 deg (config/sim.yaml).

Success requires all four pins to touch the object after the close (step 5): a grasp on
fewer pins is not a form closure, whatever friction makes of it. The paper counts an
object that "stayed stable"; so a grasp that failed step 5 only on its contacts but
is in the hand after the lift still gets steps 6 and 7, and the result also gives the
rates *any contacts* (``success_rate_any_contacts``, ``success_rate_5n_any_contacts``):
lifted and still, however many pins touch.

``--attempts N`` (default 1, one close per trial as in the paper) lets a trial re-grasp:
after a close on which not all four pins touch, the gripper opens where it is
(:meth:`GraspSequence.release`), backs off and the trial locates, views and plans again,
up to N closes; the last close is lifted whatever its contacts. The policy then sees the
object in a turned canonical frame (``fourpin.methods.REGRASP_TURNS``: its other end
first), as the same view would give the same failed grasp again.

Methods: ``planner`` (the synthetic planner on the camera's contour), ``policy`` (the
learned method: VAE+PPO proposals aimed at their valleys' bottoms,
:meth:`fourpin.learn.policy.GraspPolicy.plan`) and ``plain_policy`` (the VAE+PPO action
alone, as in the paper). Objects come from ``--set`` (:func:`fourpin.random_objects.object_set`:
``test`` by default; ``validation`` and ``families_validation`` for choosing settings;
``test2`` to ``test5``, ``families``, ``families2``, ``families3``, ``families4``,
``family:<name>``).

Trial seeds are ``(seed, object, trial)``, so all methods see the same object poses and
forces. Planning time is the mean wall time of the plan's timed call. The result prints
beside the paper's rows; ``--json`` prints one JSON object with ``success_rate``,
``success_rate_5n``, ``success_rate_certified`` and ``planning_time_s`` (the contract),
plus ``policy_sha256`` for the learned methods and the ``command``; ``--out`` also writes
it and journals finished objects to ``<out>.partial.jsonl``: rerunning a killed command
resumes. Units: m, rad, N, s.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import platform
import time
from collections import Counter
from dataclasses import asdict, fields
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from tqdm import tqdm

from fourpin import provenance
from fourpin.executors import add_arguments as add_executor_arguments
from fourpin.executors import check as check_executor
from fourpin.executors import run_jobs
from fourpin.methods import METHODS, POLICY_METHODS
from fourpin.sequence import Trial

if TYPE_CHECKING:
    from fourpin.sim.cell import GraspCell

# Table 2 of the paper: rates as fractions, planning time in s.
PAPER_ROWS: dict[str, dict[str, Any]] = {
    "[12] synthetic": {"objects": 12, "grasps": 60, "success": 57, "success_5n": 54,
                       "success_rate": 0.950, "success_rate_5n": 0.900,
                       "planning_time_s": 12.0},
    "paper VAE+PPO": {"objects": 100, "grasps": 500, "success": 472, "success_5n": 424,
                      "success_rate": 0.944, "success_rate_5n": 0.848,
                      "planning_time_s": 3.1},
}


class Runner:
    """The method (and, for the policy methods, one loaded policy) that runs trials, each
    in a fresh cell: PyBullet's results depend on the history of its world, so a trial's
    outcome depends on its seeds only, not on what ran before it in the process (which
    worker, which executor, a resumed run)."""

    def __init__(self, method: str, policy_path: str | None = None,
                 attempts: int = 1, allow_untrusted: bool = False) -> None:
        """Load the policy (``models/policy.zip`` by default) if needed; ``attempts``: the
        closes a trial may make (module docstring); ``allow_untrusted``: as
        :meth:`~fourpin.learn.policy.GraspPolicy.load`."""
        from fourpin.methods import GraspMethod
        from fourpin.vision.camera import CameraModel

        if method not in METHODS:
            raise ValueError(f"method must be one of {METHODS}, got {method!r}")
        if attempts < 1:
            raise ValueError(f"attempts must be >= 1, got {attempts}")
        policy = None
        if method in POLICY_METHODS:
            from fourpin.learn.policy import GraspPolicy

            policy = GraspPolicy.load(policy_path, allow_untrusted=allow_untrusted)
        self.method = GraspMethod(method, policy, CameraModel.from_config())
        self.attempts = attempts

    def trial(self, poly: np.ndarray, index: int, k: int, seed: int, force: float,
              beyond: tuple[float, ...] = (), cell: GraspCell | None = None) -> Trial:
        """Spawn object ``index`` (polygon ``poly``) at trial ``k``'s seeded pose in a new
        cell and run the grasp sequence with ``force`` N, then the ``beyond`` forces (N,
        increasing). ``cell``: that new cell made (and closed) by the caller, e.g. a filmed
        one (``fourpin animate``)."""
        from fourpin.sequence import GraspSequence
        from fourpin.sim.cell import GraspCell

        own = cell is None
        cell = GraspCell() if cell is None else cell
        try:
            cell.spawn_object(poly, rng=np.random.default_rng([seed, index, k, 0]))
            return GraspSequence(cell, self.method, self.attempts).trial(index, k, seed, force,
                                                                         beyond)
        finally:
            if own:
                cell.close()


def command_line() -> str:
    """The command that is running, as typed (``fourpin ...``), for a result's record."""
    import shlex
    import sys

    return " ".join(["fourpin", *map(shlex.quote, sys.argv[1:])])


# One runner per worker process, built by the pool's initializer.
_RUNNER: Runner | None = None


def _init_worker(method: str, policy_path: str | None, attempts: int,
                 allow_untrusted: bool) -> None:
    global _RUNNER
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    import torch

    torch.set_num_threads(1)
    _RUNNER = Runner(method, policy_path, attempts, allow_untrusted)


def _object_trials(poly: np.ndarray, index: int, start: int, trials: int, seed: int,
                   force: float, beyond: tuple[float, ...]) -> list[Trial]:
    """Trials ``start`` .. ``trials - 1`` of one object in this worker's runner."""
    assert _RUNNER is not None
    return [_RUNNER.trial(poly, index, k, seed, force, beyond) for k in range(start, trials)]


def _trial_from_json(d: dict[str, Any]) -> Trial:
    """A :class:`Trial` back from its ``asdict`` JSON."""
    d = dict(d, drift=tuple(map(tuple, d["drift"])),
             certify_drift=tuple(map(tuple, d["certify_drift"])))
    return Trial(**{k: tuple(v) if isinstance(v, list) else v for k, v in d.items()})


def fingerprint(method: str, policy_path: str | None = None) -> str:
    """Short SHA-256 of what the trials' outcomes depend on besides the arguments: the sim,
    gripper and planner configs, the trial record's fields and, for the policy, its weights, so a
    journal never mixes trials of a retrained policy, of other physics or of another
    record layout."""
    from fourpin import config

    h = hashlib.sha256(json.dumps([config.load("sim"), config.load("gripper"),
                                   config.load("planner"), [f.name for f in fields(Trial)]],
                                  sort_keys=True).encode())
    if method in POLICY_METHODS:
        h.update(json.dumps(config.load("learn").get("aim"), sort_keys=True).encode())
        digest = policy_sha256(policy_path)
        if digest is not None:
            h.update(digest.encode())
    return h.hexdigest()[:16]


def policy_sha256(policy_path: str | None = None) -> str | None:
    """SHA-256 (hex) of the policy file (default ``ppo.out`` of config/learn.yaml), or
    None when it does not exist."""
    from fourpin import config
    from fourpin.learn.dataset import resolve

    path = resolve(policy_path or config.load("learn")["ppo"]["out"])
    return provenance.file_sha256(path) if path.is_file() else None


class Journal:
    """Append-only JSON-lines record of finished objects, so a killed run can resume.

    Line 1 is the run's settings (all but the object and trial counts); every later line
    ``{"object": i, "trials": [...]}`` (a later line for the same object replaces an
    earlier one). Reopening with other settings raises ValueError.
    """

    def __init__(self, path: Path, settings: dict[str, Any]) -> None:
        """Open ``path``, reading the objects a previous run with ``settings`` finished."""
        self.path = path
        self.done: dict[int, list[Trial]] = {}
        if path.is_file() and path.stat().st_size:
            lines = path.read_text().splitlines()
            if json.loads(lines[0]) != settings:
                raise ValueError(f"{path} holds a run with other settings "
                                 f"({lines[0]}); delete it or change --out")
            for line in lines[1:]:
                try:
                    rec = json.loads(line)
                except json.JSONDecodeError:   # a line cut short by the kill
                    continue
                self.done[int(rec["object"])] = [_trial_from_json(t) for t in rec["trials"]]
        else:
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(json.dumps(settings) + "\n")

    def add(self, index: int, trials: list[Trial]) -> None:
        """Record the trials of object ``index``."""
        self.done[index] = trials
        with self.path.open("a") as f:
            f.write(json.dumps({"object": index, "trials": [asdict(t) for t in trials]})
                    + "\n")


def run(method: str, objects: int = 100, trials: int = 5, seed: int = 0, force: float = 5.0,
        workers: int = 1, policy_path: str | None = None, progress: bool = True,
        beyond: tuple[float, ...] = (),
        journal: Path | None = None, attempts: int = 1,
        object_set: str = "test", executor: str = "process",
        address: str | None = None, allow_untrusted: bool = False) -> dict[str, Any]:
    """Run Table 2 for ``method`` on the first ``objects`` of ``object_set``; return the
    JSON-able result (module docstring). ``workers`` cells run the objects' trials on
    ``executor`` (:mod:`fourpin.executors`: ``process`` or ``ray``, with the Ray
    cluster's ``address``); the per-trial results do not depend on it.

    With ``journal`` (a JSON-lines file), finished objects are recorded as they finish
    and a rerun with the same settings only runs the trials still missing (also when it
    asks for more objects or trials than the run that wrote the journal).
    ``allow_untrusted``: as :meth:`~fourpin.learn.policy.GraspPolicy.load`.
    """
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    if objects < 1 or objects > 1000 or trials < 1:
        raise ValueError(f"need 1 <= objects <= 1000 and trials >= 1, got {objects}, {trials}")
    if not np.isfinite(force) or force < 0:
        raise ValueError(f"force must be a non-negative number of newtons, got {force}")
    beyond = tuple(float(f) for f in beyond)
    if any(not np.isfinite(f) for f in beyond) or list(beyond) != sorted(set(beyond)) or (
            beyond and beyond[0] <= force):
        raise ValueError(f"beyond forces must be increasing and larger than {force} N, "
                         f"got {beyond}")
    check_executor(executor, workers, address)
    if attempts < 1:
        raise ValueError(f"attempts must be >= 1, got {attempts}")
    from fourpin import random_objects

    polys = random_objects.object_set(object_set, objects)   # ValueError for a bad name
    settings = {"method": method, "seed": seed, "force_n": force, "beyond": list(beyond),
                "policy": policy_path, "attempts": attempts,
                "object_set": object_set, "fingerprint": fingerprint(method, policy_path)}
    log = Journal(journal, settings) if journal is not None else None
    results = {} if log is None else {i: t[:trials] for i, t in log.done.items() if i < objects}
    todo = [i for i in range(objects) if len(results.get(i, [])) < trials]
    resumed = sum(len(t) for t in results.values())
    t0 = time.monotonic()
    bar = tqdm(total=objects * trials, initial=resumed, desc=f"table2 {method}",
               unit="trial", disable=not progress)

    def finished(i: int, new: list[Trial]) -> None:
        results[i] = results.get(i, []) + new
        if log is not None:
            log.add(i, results[i])
        bar.update(len(new))

    def job(i: int) -> tuple[Any, ...]:
        return polys[i], i, len(results.get(i, [])), trials, seed, force, beyond

    for j, new in run_jobs(_object_trials, [job(i) for i in todo], workers, executor, address,
                           _init_worker, (method, policy_path, attempts, allow_untrusted)):
        finished(todo[j], new)
    bar.close()
    flat = [t for i in sorted(results) for t in results[i]]
    res = summarise(method, flat, objects, trials, seed, force, workers,
                    time.monotonic() - t0, beyond)
    res["attempts"] = attempts
    res["object_set"] = object_set
    if random_objects.family_of(object_set, 0) is not None:
        by: dict[str, list[Trial]] = {}
        for t in flat:
            by.setdefault(random_objects.family_of(object_set, t.object), []).append(t)
        res["by_family"] = {f: {"grasps": len(ts),
                                "success_rate": sum(t.held for t in ts) / len(ts),
                                "success_rate_certified": sum(t.certified for t in ts) / len(ts)}
                            for f, ts in by.items()}
    res["resumed_trials"] = resumed
    res["executor"] = executor
    if method in POLICY_METHODS:
        res["policy_sha256"] = policy_sha256(policy_path)
    return res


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


def _cmd_table2(args: argparse.Namespace) -> int:
    out = Path(args.out) if args.out else None
    journal = None if out is None else out.with_name(out.name + ".partial.jsonl")
    res = run(args.method, args.objects, args.trials, args.seed, args.force, args.workers,
              args.policy, not args.no_progress, tuple(args.beyond), journal,
              args.attempts, args.set, args.executor, args.address, args.allow_untrusted)
    res["command"] = command_line()
    if out is not None:
        out.write_text(json.dumps(res, indent=1))
        if res["objects"] == 100 and res["trials"] >= 5:  # the full table: no more resuming
            journal.unlink()
    if args.json:
        print(json.dumps(res))
    else:
        print(format_table(res))
    return 0


def register(subparsers: Any) -> None:
    """Add ``fourpin table2`` to the command line."""
    p = subparsers.add_parser("table2", help="physics Table 2: planner or policy on held-out "
                                             "objects, with and without 5 N, certified")
    p.add_argument("--method", choices=METHODS, required=True, help="grasp source")
    p.add_argument("--objects", type=int, default=100, help="objects of the set (1-1000, "
                                                            "default 100)")
    p.add_argument("--set", default="test",
                   help="object set: test (default), test2, test3, test4, test5, validation, "
                        "training, families (the held-out families in turn), "
                        "families_validation, families2, families3, families4 or family:NAME "
                        "(fourpin.random_objects.object_set)")
    p.add_argument("--trials", type=int, default=5, help="trials per object (default 5)")
    p.add_argument("--force", type=float, default=5.0, help="disturbance force, N (default 5)")
    p.add_argument("--beyond", type=float, nargs="+", default=(), metavar="F",
                   help="larger forces (N, increasing) applied after the 5 N push, for the "
                        "success-vs-disturbance curve")
    p.add_argument("--attempts", type=int, default=1,
                   help="closes per trial (default 1, the paper's protocol): after a close "
                        "on which not all four pins touch, open, look and plan again")
    p.add_argument("--seed", type=int, default=0, help="trial seed (default 0)")
    add_executor_arguments(p, "one object's trials")
    p.add_argument("--policy", help="policy zip for the policy methods (default "
                                    "models/policy.zip)")
    provenance.add_argument(p)
    p.add_argument("--out", help="also write the JSON object to this file; finished objects "
                                 "go to FILE.partial.jsonl as they finish and a rerun of "
                                 "the same command resumes from it")
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_cmd_table2)

