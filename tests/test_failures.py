"""``fourpin failures``: a certification failure told apart as strength or execution, by
certifying the reached state again with a gentle push on the real frictionless rig."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from fourpin import cli, random_objects
from fourpin.evaluation.failures import diagnose
from fourpin.gripper import default_spec
from fourpin.planner import plan


def _record(obj: int, trial: int, params: tuple[float, ...], pose: tuple[float, ...],
            held: bool = True) -> dict:
    """A Table 2 per-trial record, as ``fourpin table2 --out`` writes it, not certified."""
    return {"object": obj, "trial": trial, "certified": False, "held_any": held,
            "failure": "" if held else "lift", "source": "planner", "depth": 0.001,
            "params": list(params) if held else [], "object_pose": list(pose) if held else []}


@pytest.fixture(scope="module")
def result() -> dict:
    """Three uncertified trials of validation object 0: its planner grasp (a form closure,
    as if 5 N had broken it), the same pose with the palms wide open (no contact at all:
    no closure) and a trial that was not held."""
    g = plan(random_objects.object_set("validation", 1)[0])
    assert g is not None
    p = g.params
    wide = (p.p1, p.p2, default_spec().ranges["q"][1], p.r)
    return {"object_set": "validation", "method": "planner", "seed": 0,
            "per_trial": [_record(0, 0, (p.p1, p.p2, p.q, p.r), g.pose),
                          _record(0, 1, wide, g.pose), _record(0, 2, (), (), held=False),
                          dict(_record(0, 3, (), (), held=False), certified=True)]}


@pytest.mark.physics
def test_a_weak_closure_a_missed_one_and_a_drop_are_told_apart(result: dict) -> None:
    res = diagnose(result, force=0.5, draws=2, progress=False)
    classes = [r["class"] for r in res["per_trial"]]
    assert classes == ["strength", "execution", "not_held"]      # the certified one: skipped
    first, second = res["per_trial"][:2]
    assert first["form_closure"] and first["held_draws"] == 2
    assert first["outline_valley"] == "reached"                  # the planner's own valley
    assert not second["form_closure"] and second["held_draws"] == 0
    assert res["by_class"] == {"strength": 1, "execution": 1, "mixed": 0, "not_held": 1}
    assert (res["failures"], res["grasps"]) == (3, 4) and res["by_family"] == {}


@pytest.mark.physics
def test_the_command_prints_one_json_object(result: dict, tmp_path: Path, capsys) -> None:
    path = tmp_path / "table2.json"
    path.write_text(json.dumps(dict(result, per_trial=result["per_trial"][1:])))
    out = tmp_path / "failures.json"
    assert cli.main(["failures", str(path), "--draws", "1", "--no-progress", "--json",
                     "--out", str(out)]) == 0
    res = json.loads(capsys.readouterr().out)
    assert res["by_class"]["execution"] == 1 and res["by_class"]["not_held"] == 1
    assert res["command"].startswith("fourpin ") and json.loads(out.read_text()) == res


@pytest.mark.parametrize("args, message", [
    (["--force", "0"], "force must be a positive"),
    (["--draws", "0"], "draws must be >= 1"),
])
def test_bad_arguments_are_refused(result: dict, tmp_path: Path, capsys, args: list[str],
                                   message: str) -> None:
    path = tmp_path / "table2.json"
    path.write_text(json.dumps(result))
    assert cli.main(["failures", str(path), *args]) == 2
    assert message in capsys.readouterr().err


def test_a_file_that_is_no_table2_result_is_refused(tmp_path: Path, capsys) -> None:
    path = tmp_path / "other.json"
    path.write_text(json.dumps({"success_rate": 1.0}))
    assert cli.main(["failures", str(path)]) == 2
    assert "not a Table 2 result" in capsys.readouterr().err
    path.write_text("{")
    assert cli.main(["failures", str(path)]) == 2
    assert "is not JSON" in capsys.readouterr().err
