"""``fourpin table1``: the Table 1 command runs, reports the contract's keys and the paper's."""

from __future__ import annotations

import functools
import json
import re
import sys
from pathlib import Path

import pytest

from fourpin import cli
from fourpin.evaluation import table1


@pytest.mark.physics
def test_run_reports_rates_rows_and_planning_time():
    res = table1.run(trials=1, names=("cube",), friction="near_zero", progress=False)
    for key in ("success_rate", "success_rate_1n", "success_rate_5n", "success_rate_overall",
                "success_rate_certified", "success_rate_5n_certified", "planning_time_s"):
        assert 0.0 <= res[key] <= (1.0 if key != "planning_time_s" else 60.0)
    (row,) = res["rows"]
    assert row["shape"] == "cube" and row["planned"]
    assert row["paper"] == {"none": 20, "1n": 20, "5n": 20}
    assert res["success_rate"] == row["none"]
    assert res["success_rate_certified"] == row["none_certified"] <= row["none"]
    json.dumps(res)
    text = table1.format_table(res)
    assert "cube" in text and "vs 20/20" in text


def test_paper_overall_is_the_tables_mean():
    assert table1._paper_overall() == pytest.approx(472 / 480)


def test_unknown_shape_and_bad_trials_are_refused():
    with pytest.raises(ValueError, match="unknown shapes"):
        table1.run(trials=1, names=("blob",), progress=False)
    with pytest.raises(ValueError, match="trials"):
        table1.run(trials=0, progress=False)


@pytest.mark.physics
def test_a_tiny_table1_through_the_cli(capsys: pytest.CaptureFixture[str], tmp_path: Path,
                                      monkeypatch: pytest.MonkeyPatch) -> None:
    """``fourpin table1 --trials 1 --friction near_zero --out F`` on the cube alone: the
    printed table and the JSON file report the same counts, and the JSON its command."""
    monkeypatch.setattr(table1, "run", functools.partial(table1.run, names=("cube",)))
    out = tmp_path / "t1.json"
    argv = ["table1", "--trials", "1", "--friction", "near_zero", "--out", str(out)]
    monkeypatch.setattr(sys, "argv", ["fourpin", *argv])
    assert cli.main(argv) == 0
    text = capsys.readouterr().out
    res = json.loads(out.read_text())
    assert res["command"] == "fourpin " + " ".join(argv)
    assert (res["trials"], res["friction"]) == (1, "near_zero")
    (row,) = res["rows"]
    assert row["shape"] == "cube" and row["planned"]
    counts = [row[c] for c in table1.COLUMNS]
    assert all(n in (0, 1) for n in counts)
    assert res["success_rate_overall"] == pytest.approx(sum(counts) / 3)
    lines = text.splitlines()
    assert lines[0].startswith("Table 1 (near_zero friction): this simulation vs paper")
    (cube,) = [ln for ln in lines if ln.startswith("cube ")]
    assert [int(n) for n in re.findall(r"(\d+)/1 +vs 20/20", cube)] == counts
    assert f"overall {res['success_rate_overall']:.1%}" in text
    assert f"mean planning time {res['planning_time_s']:.2f} s" in text
