"""env.sh, the file users, tests and scripts source: what it puts on the shell."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _sourced(script: str) -> dict[str, str]:
    """Environment of a bash that sourced env.sh and then ran ``script`` (prints env)."""
    env = {k: v for k, v in os.environ.items() if k not in ("VIRTUAL_ENV", "ROS_DISTRO")}
    env.pop("AMENT_PREFIX_PATH", None)
    env.pop("CMAKE_PREFIX_PATH", None)
    env.pop("ROS_AUTOMATIC_DISCOVERY_RANGE", None)
    out = subprocess.run(
        ["bash", "-c", f". ./env.sh; {script}; env -0"], cwd=ROOT, env=env,
        capture_output=True, text=True, timeout=60, check=True,
    ).stdout
    return dict(item.split("=", 1) for item in out.split("\0") if "=" in item)


@pytest.mark.skipif(not (ROOT / ".venv/bin/activate").is_file(), reason="no .venv: make setup")
def test_env_sh_puts_the_environment_on_the_shell() -> None:
    """The venv, loopback discovery, the venv as ament prefix and the built workspace."""
    env = _sourced("true")
    assert env["VIRTUAL_ENV"] == str(ROOT / ".venv")
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    prefixes = env["AMENT_PREFIX_PATH"].split(":")
    assert str(ROOT / ".venv") in prefixes
    if (ROOT / "install/local_setup.bash").is_file():
        assert str(ROOT / "install/fourpin_msgs") in prefixes
    assert env["PATH"].split(":")[0] == str(ROOT / ".venv/bin")


@pytest.mark.skipif(not (ROOT / ".venv/bin/activate").is_file(), reason="no .venv: make setup")
def test_env_sh_is_idempotent() -> None:
    """Sourcing twice adds no prefix twice."""
    env = _sourced(". ./env.sh")
    for var in ("AMENT_PREFIX_PATH", "CMAKE_PREFIX_PATH"):
        entries = env[var].split(":")
        assert len(entries) == len(set(entries)), f"{var} has duplicates: {entries}"
