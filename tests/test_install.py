"""A plain ``colcon build`` (copies, no symlinks) of the node packages, run from another folder.

The installed packages must carry what the nodes read at start-up (their parameter files
under share/) and work without the checkout's builds of them or the current directory: a
node started with ``ros2 run`` from the new install serves its service and takes its
defaults from the installed YAML. The interface packages (C type support, minutes to
build on 2 cores; installed as copies anyway) come from the checkout's install as an
underlay. Real build, real process, real DDS (private domain, loopback).
"""

from __future__ import annotations

import os
import random
import subprocess
from pathlib import Path

import pytest

pytest.importorskip("rclpy")

ROOT = Path(__file__).resolve().parents[1]
BUILD_TIMEOUT = 600  # s
NODE_PACKAGES = ("fourpin_ros", "fourpin_sim", "fourpin_gqs", "fourpin_policy")


def _without_checkout_nodes(env: dict[str, str]) -> dict[str, str]:
    """``env`` with the checkout's installs of the node packages out of every search path."""
    ours = tuple(str(ROOT / "install" / pkg) for pkg in NODE_PACKAGES)
    out = dict(env)
    for key in ("AMENT_PREFIX_PATH", "CMAKE_PREFIX_PATH", "COLCON_PREFIX_PATH", "PYTHONPATH",
                "LD_LIBRARY_PATH", "PATH"):
        if key in out:
            out[key] = os.pathsep.join(p for p in out[key].split(os.pathsep)
                                       if p and not p.startswith(ours))
    return out


@pytest.mark.build
@pytest.mark.slow
def test_a_plain_colcon_build_runs_from_another_directory(tmp_path):
    """Colcon build without --symlink-install; ros2 run from /; defaults from share/."""
    env = _without_checkout_nodes(os.environ)
    ws = tmp_path / "ws"
    build = subprocess.run(
        ["colcon", "--log-base", str(ws / "log"), "build", "--base-paths", str(ROOT),
         "--build-base", str(ws / "build"), "--install-base", str(ws / "install"),
         "--packages-select", *NODE_PACKAGES, "--event-handlers", "console_cohesion-",
         "status-"],
        cwd=tmp_path, env=env, capture_output=True, text=True, timeout=BUILD_TIMEOUT)
    assert build.returncode == 0, build.stdout[-3000:] + build.stderr[-3000:]
    install = ws / "install"
    defaults = install / "fourpin_gqs/share/fourpin_gqs/config/gqs_node.yaml"
    assert defaults.is_file() and not defaults.is_symlink()
    # the installed file is the one read: change the copy, not the source
    defaults.write_text(defaults.read_text().replace("cache_size: 64", "cache_size: 7"))

    run_env = dict(env, ROS_DOMAIN_ID=str(random.SystemRandom().randrange(120, 230)),
                   ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    setup = install / "local_setup.bash"

    def sourced(command: str, **kwargs) -> subprocess.Popen:
        return subprocess.Popen(["bash", "-c", f". '{setup}' && {command}"], cwd="/",
                                env=run_env, text=True, **kwargs)

    node = sourced("exec ros2 run fourpin_gqs gqs_node", stdout=subprocess.PIPE,
                   stderr=subprocess.STDOUT)
    try:
        call = sourced(
            "python -c 'import fourpin_gqs, sys; print(fourpin_gqs.__file__)' && "
            "ros2 service call /gqs fourpin_msgs/srv/EvaluateGrasp "
            "'{shape: cube, p1: 0.03, p2: 0.03, q: 0.05, r: 0.0}' && "
            "python - <<'EOF'\n"
            "import rclpy\n"
            "from rcl_interfaces.srv import GetParameters\n"
            "rclpy.init()\n"
            "n = rclpy.create_node('probe')\n"
            "c = n.create_client(GetParameters, '/gqs_node/get_parameters')\n"
            "assert c.wait_for_service(timeout_sec=30)\n"
            "f = c.call_async(GetParameters.Request(names=['cache_size']))\n"
            "while not f.done():\n"
            "    rclpy.spin_once(n, timeout_sec=0.1)\n"
            "print('cache_size', f.result().values[0].integer_value)\n"
            "EOF",
            stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
        out, _ = call.communicate(timeout=120)
    finally:
        node.terminate()
        try:
            log, _ = node.communicate(timeout=10)
        except subprocess.TimeoutExpired:
            node.kill()
            log, _ = node.communicate()
    assert call.returncode == 0, out + "\n--- gqs_node:\n" + log
    assert str(install) in out.splitlines()[0]          # the installed copy ran
    assert "success=True" in out and "cache_size 7" in out, out
