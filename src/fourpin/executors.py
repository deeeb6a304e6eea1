"""Where an evaluation's jobs run: in this process, a process pool, or Ray.

``--executor process`` (default) runs the jobs in ``workers`` spawned processes on this
machine (one job inline when ``workers`` is 1); ``--executor ray`` runs them on
``workers`` Ray actors, on a local Ray instance (started here with ``workers`` CPUs) or an
existing cluster (``--address``, e.g. ``ray://head:10001`` or ``auto`` on a cluster node:
``ray start --head`` on one host, ``ray start --address=HEAD:6379`` on the others).
Each worker (process or actor) first runs the ``initializer`` (load a policy once), then
jobs one at a time; the jobs' results come back as they finish. A trial's outcome depends
on its seeds only (``fourpin.evaluation.table2.Runner``), so both executors give
identical results. Ray is an optional extra: ``pip install -e .[ray]``.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from multiprocessing import get_context
from typing import Any

EXECUTORS = ("process", "ray")


def run_jobs(fn: Callable[..., Any], jobs: Sequence[tuple[Any, ...]], workers: int = 1,
             executor: str = "process", address: str | None = None,
             initializer: Callable[..., None] | None = None,
             initargs: tuple[Any, ...] = ()) -> Iterator[tuple[int, Any]]:
    """Run ``fn(*job)`` for every job; yield ``(job index, result)`` as each finishes.

    ``fn`` and ``initializer`` must be module-level functions (they are sent to the
    workers by reference). ValueError for a bad executor, worker count, or an address
    without Ray; ImportError with the install command when Ray is missing.
    """
    check(executor, workers, address)
    if executor == "ray":
        import_ray()          # fail here, not at the generator's first step
        return _ray_jobs(fn, jobs, workers, address, initializer, initargs)
    return _process_jobs(fn, jobs, workers, initializer, initargs)


def check(executor: str, workers: int, address: str | None = None) -> None:
    """ValueError unless ``executor``, ``workers`` and ``address`` go together."""
    if executor not in EXECUTORS:
        raise ValueError(f"executor must be one of {', '.join(EXECUTORS)}, got {executor!r}")
    if workers < 1:
        raise ValueError(f"workers must be positive, got {workers}")
    if address and executor != "ray":
        raise ValueError("--address needs --executor ray")


def _process_jobs(fn: Callable[..., Any], jobs: Sequence[tuple[Any, ...]], workers: int,
                  initializer: Callable[..., None] | None,
                  initargs: tuple[Any, ...]) -> Iterator[tuple[int, Any]]:
    """Jobs inline (one worker) or on a pool of spawned processes."""
    if not jobs:
        return
    if workers == 1:
        if initializer is not None:
            initializer(*initargs)
        for i, job in enumerate(jobs):
            yield i, fn(*job)
    else:
        with ProcessPoolExecutor(workers, mp_context=get_context("spawn"),
                                 initializer=initializer, initargs=initargs) as pool:
            futures = {pool.submit(fn, *job): i for i, job in enumerate(jobs)}
            for f in as_completed(futures):
                yield futures[f], f.result()


def add_arguments(p: Any, what: str) -> None:
    """Add ``--workers``, ``--executor`` and ``--address`` to the argparse parser ``p``;
    ``what`` names a worker's unit of work in the help."""
    p.add_argument("--workers", type=int, default=1,
                   help=f"parallel workers, each running {what} at a time (processes or Ray "
                        "actors; default 1)")
    p.add_argument("--executor", choices=EXECUTORS, default="process",
                   help="where the workers run: a process pool here (default) or Ray "
                        "(fourpin.executors); the results are identical")
    p.add_argument("--address", default=None,
                   help="with --executor ray: an existing cluster (e.g. auto, "
                        "ray://HEAD:10001); default: a local Ray instance")


def import_ray() -> Any:
    """The ``ray`` module, or ImportError saying how to install it."""
    try:
        import ray
    except ImportError as e:
        raise ImportError("--executor ray needs Ray: pip install -e .[ray] "
                          "(the version pinned in constraints.txt)") from e
    return ray


class _Worker:
    """A Ray actor: the initializer once, then jobs."""

    def __init__(self, initializer: Callable[..., None] | None,
                 initargs: tuple[Any, ...]) -> None:
        if initializer is not None:
            initializer(*initargs)

    def run(self, fn: Callable[..., Any], i: int, job: tuple[Any, ...]) -> tuple[int, Any]:
        return i, fn(*job)


def _ray_jobs(fn: Callable[..., Any], jobs: Sequence[tuple[Any, ...]], workers: int,
              address: str | None, initializer: Callable[..., None] | None,
              initargs: tuple[Any, ...]) -> Iterator[tuple[int, Any]]:
    """Jobs on ``workers`` actors of one CPU each; at most one job in flight per actor."""
    if not jobs:
        return
    ray = import_ray()
    started = not ray.is_initialized()
    if started:
        # a local instance gets exactly the workers' CPUs; a cluster brings its own
        kwargs = ({"address": address} if address else
                  {"num_cpus": workers, "object_store_memory": 100 * 2**20})
        ray.init(include_dashboard=False, log_to_driver=False, configure_logging=False,
                 **kwargs)
    try:
        worker = ray.remote(num_cpus=1)(_Worker)
        actors = [worker.remote(initializer, initargs) for _ in range(min(workers, len(jobs)))]
        todo, running = list(enumerate(jobs))[::-1], {}

        def submit(actor: Any) -> None:
            i, job = todo.pop()
            running[actor.run.remote(fn, i, job)] = actor

        for a in actors:
            submit(a)
        while running:
            (done,), _ = ray.wait(list(running), num_returns=1)
            actor = running.pop(done)
            if todo:
                submit(actor)
            yield ray.get(done)
    finally:
        if started:
            ray.shutdown()
