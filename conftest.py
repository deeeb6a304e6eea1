"""The test tiers' guard, for every pytest run of the repository's tests.

It applies to tests/, ros2lite/tests/ and (through ``--confcutdir=..`` in their
setup.cfg) the ROS packages' test/ folders. A test that is marked with none of
:data:`TIERS` belongs to the fast tier (``make check``), so its call phase must
finish within :data:`UNMARKED_LIMIT_S`; a slower one fails with its time and what to
mark it with. The markers are registered in pyproject.toml and in the ROS packages'
setup.cfg.
"""

from __future__ import annotations

import os

import pytest

TIERS = ("slow", "physics", "graph", "training", "ray", "build")
"""Markers that take a test out of the fast tier (what each means: pyproject.toml)."""
UNMARKED_LIMIT_S = float(os.environ.get("FOURPIN_UNMARKED_LIMIT_S", "10"))
"""The most seconds the call of an unmarked test may take (env FOURPIN_UNMARKED_LIMIT_S)."""


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item: pytest.Item, call: pytest.CallInfo[None]):
    """Fail an unmarked test whose call took longer than UNMARKED_LIMIT_S."""
    outcome = yield
    report = outcome.get_result()
    if call.when != "call" or not report.passed or call.duration <= UNMARKED_LIMIT_S:
        return
    if any(item.get_closest_marker(name) for name in TIERS):
        return
    report.outcome = "failed"
    report.longrepr = (
        f"{item.nodeid} took {call.duration:.1f} s, over the {UNMARKED_LIMIT_S:g} s of an "
        f"unmarked test: make it faster, or mark it with one of {', '.join(TIERS)} "
        "(pyproject.toml: what each means; `make check` skips them)")
