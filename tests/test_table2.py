"""``fourpin table2``: the trial bookkeeping, and tiny real runs through the PyBullet cell."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from fourpin import cli
from fourpin.evaluation import table2
from fourpin.evaluation.table2 import PAPER_ROWS, Trial, format_table, summarise

CONTRACT_KEYS = {"success_rate", "success_rate_5n", "planning_time_s"}


def _trial(i: int, held: bool, held_5n: bool, t: float = 0.1, failure: str = "",
           beyond: tuple[bool, ...] = (), held_any: bool | None = None,
           held_5n_any: bool | None = None) -> Trial:
    return Trial(object=i, trial=0, planned=True, grasped=True, held=held, held_5n=held_5n,
                 held_beyond=beyond, held_any=held if held_any is None else held_any,
                 held_5n_any=held_5n if held_5n_any is None else held_5n_any, attempts=1,
                 planning_time_s=t, drift=(), failure=failure, message="")


def test_summarise_counts_rates_and_failures() -> None:
    trials = [_trial(0, True, True, 0.1, beyond=(True,)),
              _trial(1, True, False, 0.3, "disturbance", (False,)),
              _trial(2, False, False, 0.2, "contacts", (False,)),
              Trial(object=3, trial=0, planned=False, grasped=False, held=False, held_5n=False,
                    held_beyond=(False,), held_any=False, held_5n_any=False, attempts=1,
                    planning_time_s=math.nan, drift=(), failure="no_grasp", message="")]
    res = summarise("planner", trials, 4, 1, 7, 5.0, 1, 2.0, (10.0,))
    assert CONTRACT_KEYS <= set(res)
    assert res["success_rate"] == 0.5 and res["success_rate_5n"] == 0.25
    assert (res["successes"], res["successes_5n"], res["grasps"]) == (2, 1, 4)
    assert res["planning_time_s"] == pytest.approx(0.2)      # NaN (no plan) not averaged
    assert res["planning_time_max_s"] == pytest.approx(0.3)
    assert res["failures"] == {"disturbance": 1, "contacts": 1, "no_grasp": 1}
    assert res["by_force"] == [{"force_n": 0.0, "success_rate": 0.5},
                               {"force_n": 5.0, "success_rate": 0.25},
                               {"force_n": 10.0, "success_rate": 0.25}]
    assert res["planned_rate"] == 0.75
    assert res["success_rate_any_contacts"] == 0.5          # no grasp on < 4 pins held
    json.dumps(res)                                         # plain JSON


def test_grasps_on_fewer_pins_count_only_by_the_papers_criterion() -> None:
    trials = [_trial(0, True, True),
              _trial(1, False, False, failure="contacts", held_any=True, held_5n_any=True),
              _trial(2, False, False, failure="contacts", held_any=True, held_5n_any=False),
              _trial(3, False, False, failure="contacts")]
    res = summarise("policy", trials, 4, 1, 0, 5.0, 1, 1.0)
    assert (res["successes"], res["successes_5n"]) == (1, 1)
    assert (res["successes_any_contacts"], res["successes_5n_any_contacts"]) == (3, 2)
    assert res["success_rate_any_contacts"] == 0.75
    assert res["success_rate_5n_any_contacts"] == 0.5
    assert res["by_force"][0]["success_rate"] == 0.25       # the curve is four-pin only
    assert "3/4 ( 75.0%)" in format_table(res) and "paper's" in format_table(res)


def test_format_table_shows_paper_rows_beside_ours() -> None:
    res = summarise("policy", [_trial(0, True, True), _trial(1, True, False)], 2, 1, 0, 5.0,
                    1, 1.0)
    text = format_table(res)
    assert "57/60 ( 95.0%)" in text and "424/500 ( 84.8%)" in text
    assert "ours: policy" in text and "2/2 (100.0%)" in text and "1/2 ( 50.0%)" in text
    assert PAPER_ROWS["paper VAE+PPO"]["success_rate_5n"] == 0.848


@pytest.mark.parametrize("kwargs, match", [
    ({"method": "oracle"}, "method"),
    ({"objects": 0}, "objects"),
    ({"objects": 1001}, "objects"),
    ({"object_set": "tests"}, "object set"),
    ({"trials": 0}, "trials"),
    ({"force": -1.0}, "force"),
    ({"force": math.nan}, "force"),
    ({"beyond": (3.0,)}, "beyond"),
    ({"beyond": (20.0, 10.0)}, "beyond"),
    ({"workers": 0}, "workers"),
    ({"attempts": 0}, "attempts"),
])
def test_run_refuses_bad_arguments(kwargs: dict, match: str) -> None:
    args = {"method": "planner", **kwargs}
    with pytest.raises(ValueError, match=match):
        table2.run(progress=False, **args)


def _check_schema(res: dict, method: str, objects: int, trials: int) -> None:
    assert CONTRACT_KEYS <= set(res)
    assert res["method"] == method and res["grasps"] == objects * trials
    assert 0.0 <= res["success_rate_5n"] <= res["success_rate"] <= 1.0
    assert len(res["per_trial"]) == objects * trials
    planned = [t for t in res["per_trial"] if t["planned"]]
    if planned:
        assert res["planning_time_s"] > 0
    for t in res["per_trial"]:
        assert (t["failure"] == "") == t["held_5n"]
        assert t["held_5n"] <= t["held"] <= t["grasped"] <= t["planned"]
        assert t["held"] <= t["held_any"] and t["held_5n"] <= t["held_5n_any"] <= t["held_any"]
    assert res["success_rate"] <= res["success_rate_any_contacts"]
    assert res["by_force"][0]["success_rate"] == res["success_rate"]


@pytest.mark.physics
def test_tiny_planner_run_through_the_cli(capsys: pytest.CaptureFixture[str],
                                          tmp_path: Path) -> None:
    out = tmp_path / "t2.json"
    rc = cli.main(["table2", "--method", "planner", "--objects", "1", "--trials", "1",
                   "--json", "--no-progress", "--out", str(out)])
    stdout = capsys.readouterr().out
    assert rc == 0
    res = json.loads(stdout)                                # exactly one JSON object
    _check_schema(res, "planner", 1, 1)
    assert json.loads(out.read_text()) == res


@pytest.mark.physics
def test_two_workers_run_every_trial() -> None:
    res = table2.run("planner", objects=2, trials=1, workers=2, progress=False)
    _check_schema(res, "planner", 2, 1)
    assert sorted(t["object"] for t in res["per_trial"]) == [0, 1]


@pytest.mark.physics
@pytest.mark.skipif(not (Path(__file__).parents[1] / "models" / "policy.zip").is_file(),
                    reason="no shipped policy (models/policy.zip) yet")
def test_tiny_policy_run_with_the_shipped_policy() -> None:
    res = table2.run("policy", objects=1, trials=1, progress=False)
    _check_schema(res, "policy", 1, 1)
    assert res["planned_rate"] == 1.0                       # the policy always answers


@pytest.mark.physics
@pytest.mark.skipif(not (Path(__file__).parents[1] / "models" / "policy.zip").is_file(),
                    reason="no shipped policy (models/policy.zip) yet")
def test_policy_regrasps_after_a_close_that_misses_a_pin() -> None:
    from fourpin.random_objects import test_set

    # test object 96: the plain policy's first close misses a pin in all five trials
    obj = test_set(97)[96]
    once = table2.Runner("plain_policy", attempts=1).trial(obj, 96, 2, 0, 5.0)
    assert (once.attempts, once.failure) == (1, "contacts") and not all(once.contacts)
    t = table2.Runner("plain_policy", attempts=2).trial(obj, 96, 2, 0, 5.0)
    assert t.attempts == 2 and t.planned
    assert all(t.contacts) and t.failure != "contacts"      # the second close has four pins
    assert t.params != once.params                          # ... and is another grasp


@pytest.mark.physics
def test_journal_resumes_and_refuses_other_settings(tmp_path: Path) -> None:
    journal = tmp_path / "t2.partial.jsonl"
    first = table2.run("planner", objects=1, trials=1, progress=False, journal=journal)
    again = table2.run("planner", objects=2, trials=1, progress=False, journal=journal)
    assert again["resumed_trials"] == 1
    assert again["per_trial"][0] == first["per_trial"][0]   # object 0 read back, not rerun
    assert [t["object"] for t in again["per_trial"]] == [0, 1]
    assert len(journal.read_text().splitlines()) == 3       # settings + one line per object
    more = table2.run("planner", objects=1, trials=2, progress=False, journal=journal)
    assert more["resumed_trials"] == 1                      # only trial 1 of object 0 ran
    assert [(t["object"], t["trial"]) for t in more["per_trial"]] == [(0, 0), (0, 1)]
    assert more["per_trial"][0] == first["per_trial"][0]
    with pytest.raises(ValueError, match="other settings"):
        table2.run("planner", objects=1, trials=1, seed=1, progress=False, journal=journal)


def test_fingerprint_follows_the_policy_weights(tmp_path: Path) -> None:
    from fourpin.learn.dataset import resolve

    shipped = resolve("models/policy.zip")
    copy = tmp_path / "policy.zip"
    copy.write_bytes(shipped.read_bytes())
    assert table2.fingerprint("policy", str(copy)) == table2.fingerprint("policy")
    copy.write_bytes(shipped.read_bytes() + b"retrained")
    assert table2.fingerprint("policy", str(copy)) != table2.fingerprint("policy")
    assert table2.fingerprint("planner") != table2.fingerprint("policy")
