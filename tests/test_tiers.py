"""The test tiers: every tier marker is registered where pytest reads it, `make check`
leaves out exactly those markers, and conftest.py's guard fails an unmarked slow test."""

from __future__ import annotations

import configparser
import importlib.util
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("root_conftest", ROOT / "conftest.py")
assert _spec is not None and _spec.loader is not None
_conftest = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_conftest)
TIERS: tuple[str, ...] = _conftest.TIERS
ROS_PACKAGES = ("fourpin_ros", "fourpin_sim", "fourpin_gqs", "fourpin_policy")


def _names(lines: list[str]) -> set[str]:
    return {line.split(":", 1)[0].strip() for line in lines if line.strip()}


def test_the_tiers_are_registered_for_the_core_and_the_ros_packages(
        pytestconfig: pytest.Config) -> None:
    assert pytestconfig.inipath == ROOT / "pyproject.toml"
    assert _names(pytestconfig.getini("markers")) >= set(TIERS)
    assert {"tests", "ros2lite/tests"} <= set(pytestconfig.getini("testpaths"))
    for pkg in ROS_PACKAGES:
        cfg = configparser.ConfigParser()
        cfg.read(ROOT / pkg / "setup.cfg")
        section = cfg["tool:pytest"]
        assert {"slow", "graph", "physics"} <= _names(section["markers"].splitlines()), pkg
        assert "--confcutdir=.." in section["addopts"], pkg     # the guard applies there


def test_make_check_leaves_out_exactly_the_tiers() -> None:
    fast = re.search(r"^FAST := not \((.*)\)$", (ROOT / "Makefile").read_text(), re.M)
    assert fast is not None
    assert fast.group(1).split(" or ") == list(TIERS)


def test_the_guard_fails_only_an_unmarked_slow_test(tmp_path: Path) -> None:
    (tmp_path / "conftest.py").write_text((ROOT / "conftest.py").read_text())
    (tmp_path / "pytest.ini").write_text(
        "[pytest]\nmarkers =\n" + "".join(f"    {t}: tier\n" for t in TIERS))
    (tmp_path / "test_x.py").write_text(
        "import time\n\nimport pytest\n\n\n"
        "def test_unmarked_slow():\n    time.sleep(0.3)\n\n\n"
        "def test_unmarked_fast():\n    pass\n\n\n"
        "@pytest.mark.physics\ndef test_marked_slow():\n    time.sleep(0.3)\n\n\n"
        "def test_unmarked_failing_slow():\n    time.sleep(0.3)\n    assert False, 'own'\n")
    env = dict(os.environ, FOURPIN_UNMARKED_LIMIT_S="0.2")
    run = subprocess.run([sys.executable, "-m", "pytest", "-q", "-rA", "-p", "no:cacheprovider",
                          "test_x.py"], cwd=tmp_path, env=env, capture_output=True,
                         text=True, timeout=120)
    out = run.stdout
    assert run.returncode == 1, out
    assert "PASSED test_x.py::test_unmarked_fast" in out
    assert "PASSED test_x.py::test_marked_slow" in out
    assert "FAILED test_x.py::test_unmarked_slow" in out
    assert re.search(r"test_unmarked_slow took 0\.\d s, over the 0\.2 s of an unmarked test",
                     out), out
    assert "AssertionError: own" in out                       # its own failure is kept
    assert "2 failed, 2 passed" in out
