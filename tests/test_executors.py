"""Executors (``fourpin.executors``): a process pool and Ray (a local instance
of 2 CPUs) give identical per-trial results, and a Ray run whose driver is killed resumes
from its journal as a pool run does."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from fourpin import cli, executors
from fourpin.evaluation import table2

TABLE = ["table2", "--method", "planner", "--objects", "4", "--trials", "2", "--seed", "3",
         "--workers", "2", "--json", "--no-progress"]
FOURPIN = str(Path(sys.executable).with_name("fourpin"))


def _trials(res: dict) -> list[dict]:
    """The per-trial results, in order, without the (wall-clock) planning time."""
    return sorted(({k: v for k, v in t.items() if k != "planning_time_s"}
                   for t in res["per_trial"]), key=lambda t: (t["object"], t["trial"]))


@pytest.mark.parametrize("kwargs, match", [
    ({"executor": "dask"}, "executor"),
    ({"address": "auto"}, "--address needs --executor ray"),
    ({"workers": 0}, "workers"),
])
def test_bad_executor_settings_are_refused(kwargs: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        table2.run("planner", objects=1, trials=1, progress=False, **kwargs)


@pytest.mark.ray
@pytest.mark.physics
def test_process_pool_and_ray_give_identical_trials(capsys: pytest.CaptureFixture[str]) -> None:
    """The issue's check: the same table2 command on both executors, trial by trial."""
    out = {}
    for ex in ("process", "ray"):
        assert cli.main([*TABLE, "--executor", ex]) == 0
        out[ex] = json.loads(capsys.readouterr().out)
    assert out["ray"]["executor"] == "ray" and out["ray"]["grasps"] == 8
    assert _trials(out["process"]) == _trials(out["ray"])


def _raylets() -> set[int]:
    p = subprocess.run(["pgrep", "-f", "ray/core/src/ray/raylet/raylet"],
                       capture_output=True, text=True)
    return {int(v) for v in p.stdout.split()}


@pytest.mark.ray
@pytest.mark.physics
def test_a_killed_ray_run_resumes_from_its_journal(tmp_path: Path) -> None:
    """Kill the driver after its first finished object; the rerun runs only the rest, and
    the killed driver's local Ray instance goes with it."""
    out = tmp_path / "t2.json"
    journal = out.with_name(out.name + ".partial.jsonl")
    cmd = [FOURPIN, *TABLE[:-2], "--trials", "1", "--executor", "ray", "--out", str(out),
           "--no-progress"]
    before = _raylets()
    driver = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 300
        while not (journal.is_file() and len(journal.read_text().splitlines()) >= 2):
            assert driver.poll() is None and time.monotonic() < deadline, "no object finished"
            time.sleep(0.2)
    finally:
        driver.send_signal(signal.SIGKILL)
        driver.wait(30)
    done = len(journal.read_text().splitlines()) - 1
    assert 1 <= done < 4 and not out.exists()
    deadline = time.monotonic() + 60
    while _raylets() - before:               # Ray's processes follow their driver
        assert time.monotonic() < deadline, "the killed driver's raylet lives on"
        time.sleep(0.5)
    res = table2.run("planner", objects=4, trials=1, seed=3, workers=2, progress=False,
                     journal=journal, executor="ray")
    assert res["resumed_trials"] == done and res["grasps"] == 4
    assert sorted(t["object"] for t in res["per_trial"]) == [0, 1, 2, 3]


def test_without_ray_the_message_says_how_to_install_it(monkeypatch) -> None:
    monkeypatch.setitem(sys.modules, "ray", None)   # import ray raises ImportError
    with pytest.raises(ImportError, match=r"pip install -e \.\[ray\]"):
        executors.run_jobs(len, [((),)], executor="ray")


@pytest.mark.ray
def test_a_dataset_renders_the_same_images_on_ray(tmp_path: Path, monkeypatch) -> None:
    """`fourpin dataset --executor ray`: chunks rendered by Ray actors, same bytes."""
    import copy

    import numpy as np

    from fourpin import config
    from fourpin.learn import dataset

    monkeypatch.setattr(dataset, "CHUNK", 4)            # 10 images: 3 jobs
    out = {}
    for ex, workers in (("process", 1), ("ray", 2)):
        c = copy.deepcopy(config.load("learn"))
        c["dataset"].update(path=str(tmp_path / f"{ex}.npy"), n_images=10, n_objects=3,
                            image_size=64)
        out[ex] = dataset.Dataset.open(dataset.generate(c, progress=False, workers=workers,
                                                        executor=ex))
    a, b = out["process"], out["ray"]
    np.testing.assert_array_equal(a.images, b.images)
    np.testing.assert_array_equal(a.frames, b.frames)
    np.testing.assert_array_equal(a.supports, b.supports)
    assert a.images[:, 20:44, 20:44].mean() < a.images[:, :4, :4].mean()  # objects drawn
