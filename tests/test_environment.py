"""env.sh, the file users, tests and scripts source: what it puts on the shell."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _sourced(script: str, **extra: str) -> dict[str, str]:
    """Environment of a bash that sourced env.sh (with the ``extra`` variables) and then
    ran ``script`` (prints env)."""
    env = {k: v for k, v in os.environ.items()
           if k not in ("VIRTUAL_ENV", "ROS_DISTRO", "AMENT_PREFIX_PATH", "CMAKE_PREFIX_PATH",
                        "ROS_AUTOMATIC_DISCOVERY_RANGE", "FASTRTPS_DEFAULT_PROFILES_FILE",
                        "FOURPIN_DDS")} | extra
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
def test_env_sh_keeps_dds_on_loopback_unless_asked_for_the_network() -> None:
    """By default the loopback Fast DDS profile; FOURPIN_DDS=network drops it again."""
    profile = str(ROOT / "config/fastdds_loopback.xml")
    env = _sourced("true")
    assert env["FASTRTPS_DEFAULT_PROFILES_FILE"] == profile
    net = _sourced("FOURPIN_DDS=network . ./env.sh")
    assert net["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "SUBNET"
    assert "FASTRTPS_DEFAULT_PROFILES_FILE" not in net
    own = _sourced("true", FASTRTPS_DEFAULT_PROFILES_FILE="/etc/my_dds.xml")
    assert own["FASTRTPS_DEFAULT_PROFILES_FILE"] == "/etc/my_dds.xml"


@pytest.mark.skipif(not (ROOT / ".venv/bin/activate").is_file(), reason="no .venv: make setup")
def test_env_sh_is_idempotent() -> None:
    """Sourcing twice adds no prefix twice."""
    env = _sourced(". ./env.sh")
    for var in ("AMENT_PREFIX_PATH", "CMAKE_PREFIX_PATH"):
        entries = env[var].split(":")
        assert len(entries) == len(set(entries)), f"{var} has duplicates: {entries}"
