"""Test infrastructure shared by the ros2lite tests: the ``ros2`` command and node processes."""

from __future__ import annotations

import select
import signal
import subprocess
import sys
from pathlib import Path

TIMEOUT = 60  # s, bound on every command so that a broken graph fails instead of hanging


def ros2(env: dict[str, str], *args: str, cwd: Path | None = None,
         timeout: float = TIMEOUT) -> subprocess.CompletedProcess[str]:
    """Run ``ros2 ARGS`` (this interpreter's ros2lite) and capture its output."""
    return subprocess.run([sys.executable, "-m", "ros2lite", *args], env=env, cwd=cwd,
                          capture_output=True, text=True, timeout=timeout, check=False)


def start_ready(env: dict[str, str], *cmd: str) -> subprocess.Popen[str]:
    """Start a node process and wait (at most TIMEOUT s) for its ``ready`` line; a process
    that does not say it is stopped."""
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, text=True)
    assert proc.stdout is not None
    said = select.select([proc.stdout], [], [], TIMEOUT)[0] and proc.stdout.readline().strip()
    if said != "ready":
        stop(proc)
        raise AssertionError(f"{' '.join(cmd)} did not start (said {said!r})")
    return proc


def stop(proc: subprocess.Popen[str]) -> None:
    """Stop a started process with SIGINT (killed if it does not end)."""
    proc.send_signal(signal.SIGINT)
    try:
        proc.wait(timeout=10)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
