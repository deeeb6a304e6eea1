"""``fourpin table1``: the Table 1 command runs, reports the contract's keys and the paper's."""

from __future__ import annotations

import json

import pytest

from fourpin import cli
from fourpin.evaluation import table1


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


def test_registered_in_the_cli(capsys):
    with pytest.raises(SystemExit):
        cli.main(["table1", "--help"])
    assert "--trials" in capsys.readouterr().out
