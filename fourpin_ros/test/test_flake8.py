"""Style check of the package's Python code with ament_flake8."""

import subprocess
import sys

import pytest


@pytest.mark.flake8
@pytest.mark.linter
def test_flake8():
    """
    The package's Python files pass flake8 with the ament configuration.

    In a process of its own: flake8 forks a pool of workers, and this package's earlier
    tests leave DDS threads in pytest's process; a fork beside them once hung the pool
    (every worker waiting for a task the parent had sent).
    """
    p = subprocess.run([sys.executable, '-m', 'ament_flake8.main'], capture_output=True,
                       text=True, timeout=600)
    assert p.returncode == 0, f'code style errors / warnings:\n{p.stdout}{p.stderr}'
