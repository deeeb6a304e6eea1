"""Table 2's runner: trials in fresh PyBullet cells, spread over workers, resumable.

:class:`Runner` runs one trial of the grasp sequence (:class:`fourpin.sequence.GraspSequence`)
in a new :class:`fourpin.sim.cell.GraspCell`; :func:`run` runs every trial of a set's
first objects on an executor (:mod:`fourpin.executors`), journals finished objects
(:mod:`fourpin.evaluation.table2.journal`) and summarises them
(:mod:`fourpin.evaluation.table2.report`). Units: m, rad, N, s.
"""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from tqdm import tqdm

from fourpin.evaluation.table2.journal import Journal, fingerprint, policy_sha256
from fourpin.evaluation.table2.report import by_family, summarise
from fourpin.executors import check as check_executor
from fourpin.executors import run_jobs
from fourpin.methods import METHODS, POLICY_METHODS
from fourpin.sequence import Trial

if TYPE_CHECKING:
    from fourpin.sim.cell import GraspCell


class Runner:
    """The method (and, for the policy methods, one loaded policy) that runs trials, each
    in a fresh cell: PyBullet's results depend on the history of its world, so a trial's
    outcome depends on its seeds only, not on what ran before it in the process (which
    worker, which executor, a resumed run)."""

    def __init__(self, method: str, policy_path: str | None = None,
                 attempts: int = 1, allow_untrusted: bool = False) -> None:
        """Load the policy (``models/policy.zip`` by default) if needed; ``attempts``: the
        closes a trial may make (:mod:`fourpin.evaluation.table2`); ``allow_untrusted``:
        as :meth:`~fourpin.learn.policy.GraspPolicy.load`."""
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


def run(method: str, objects: int = 100, trials: int = 5, seed: int = 0, force: float = 5.0,
        workers: int = 1, policy_path: str | None = None, progress: bool = True,
        beyond: tuple[float, ...] = (),
        journal: Path | None = None, attempts: int = 1,
        object_set: str = "test", executor: str = "process",
        address: str | None = None, allow_untrusted: bool = False) -> dict[str, Any]:
    """Run Table 2 for ``method`` on the first ``objects`` of ``object_set``; return the
    JSON-able result (:mod:`fourpin.evaluation.table2`). ``workers`` cells run the
    objects' trials on ``executor`` (:mod:`fourpin.executors`: ``process`` or ``ray``,
    with the Ray cluster's ``address``); the per-trial results do not depend on it.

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
        res["by_family"] = by_family(flat, lambda i: random_objects.family_of(object_set, i))
    res["resumed_trials"] = resumed
    res["executor"] = executor
    if method in POLICY_METHODS:
        res["policy_sha256"] = policy_sha256(policy_path)
    return res
