"""The ``ros2`` command (ros2lite) against a real rclpy node over real DDS.

The node is started with ``ros2 run`` from a temporary ament prefix. Discovery stays
on loopback and the run uses a domain id of its own.
"""

from __future__ import annotations

import os
import random
import re
import signal
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

pytest.importorskip("rclpy")
pytest.importorskip("fourpin_msgs", reason="fourpin_msgs not built: run `make setup; . ./env.sh`")

ROOT = Path(__file__).resolve().parents[1]
HELPER = Path(__file__).with_name("ros2lite_helper_node.py")
TIMEOUT = 60  # s, bound on every command so that a broken graph fails instead of hanging


@pytest.fixture(scope="module")
def env(tmp_path_factory: pytest.TempPathFactory) -> dict[str, str]:
    """Environment with a private domain id, loopback discovery and a test ament prefix.

    The prefix holds package ``ros2lite_test`` with executables ``helper_node`` (the
    helper rclpy node) and ``show_args`` (prints its arguments).
    """
    prefix = tmp_path_factory.mktemp("prefix")
    (prefix / "share/ament_index/resource_index/packages").mkdir(parents=True)
    (prefix / "share/ament_index/resource_index/packages/ros2lite_test").touch()
    lib = prefix / "lib/ros2lite_test"
    lib.mkdir(parents=True)
    scripts = {
        "helper_node": f'#!/bin/sh\nexec "{sys.executable}" "{HELPER}" "$@"\n',
        "show_args": '#!/bin/sh\necho "args: $*"\n',
    }
    for name, text in scripts.items():
        (lib / name).write_text(text)
        (lib / name).chmod(0o755)
    out = dict(os.environ)
    out["ROS_DOMAIN_ID"] = str(random.SystemRandom().randrange(120, 230))
    out["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    out["AMENT_PREFIX_PATH"] = os.pathsep.join(
        p for p in (str(prefix), os.environ.get("AMENT_PREFIX_PATH", "")) if p
    )
    return out


def ros2(env: dict[str, str], *args: str) -> subprocess.CompletedProcess[str]:
    """Run ``ros2 ARGS`` (this interpreter's ros2lite) and capture its output."""
    return subprocess.run(
        [sys.executable, "-m", "ros2lite", *args],
        env=env, capture_output=True, text=True, timeout=TIMEOUT, check=False,
    )


@pytest.fixture(scope="module")
def helper(env: dict[str, str]) -> Iterator[subprocess.Popen[str]]:
    """The helper node, started by ``ros2 run ros2lite_test helper_node``."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "ros2lite", "run", "ros2lite_test", "helper_node"],
        env=env, stdout=subprocess.PIPE, text=True,
    )
    try:
        assert proc.stdout is not None
        assert proc.stdout.readline().strip() == "ready"
        yield proc
    finally:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def test_run_passes_arguments(env: dict[str, str]) -> None:
    """``ros2 run`` finds lib/<pkg>/<exe> on AMENT_PREFIX_PATH and passes argv through."""
    result = ros2(env, "run", "ros2lite_test", "show_args", "a", "--ros-args", "-p", "x:=1")
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "args: a --ros-args -p x:=1"
    missing = ros2(env, "run", "ros2lite_test", "nope")
    assert missing.returncode == 1
    assert "show_args" in missing.stderr


def test_service_call_trigger_after_topic_pub(env: dict[str, str], helper) -> None:
    """A message published with ``topic pub --once`` comes back through a Trigger call."""
    # --keep-alive: time for the reliable delivery on a loaded machine
    pub = ros2(env, "topic", "pub", "--once", "--keep-alive", "1", "/ros2lite_test/in",
               "std_msgs/msg/String", "{data: ping 42}")
    assert pub.returncode == 0, pub.stderr
    assert "publishing #1: std_msgs.msg.String(data='ping 42')" in pub.stdout
    call = ros2(env, "service", "call", "--timeout", "30", "/ros2lite_test/last",
                "std_srvs/srv/Trigger")
    assert call.returncode == 0, call.stderr
    assert "requester: making request: std_srvs.srv.Trigger_Request()" in call.stdout
    response = call.stdout.split("response:\n", 1)[1]
    assert response.startswith("std_srvs.srv.Trigger_Response(success=True, message='ping 42')")


def test_service_call_fourpin_request_with_nested_values(env: dict[str, str], helper) -> None:
    """Nested messages and sequences in the YAML reach the server and come back."""
    values = ("{shape: H, polygon: {points: [{x: 0.5, y: 0.25}, {x: -0.5, y: 0.125}, "
              "{x: 0.0, y: -0.75}]}, p1: 0.5, p2: 0.25}")
    call = ros2(env, "service", "call", "--timeout", "30", "/ros2lite_test/evaluate",
                "fourpin_msgs/srv/EvaluateGrasp", values)
    assert call.returncode == 0, call.stderr
    response = call.stdout.split("response:\n", 1)[1]
    assert "message='H:3'" in response
    assert "reward=1.0" in response
    assert "geometry_msgs.msg.Point(x=-0.5, y=0.125, z=0.0)" in response
    assert re.search(r"on_contour=\[True, True, True, False\]", response)


def test_bad_yaml_values_fail_with_the_field_named(env: dict[str, str]) -> None:
    """An unknown field or a wrong value type is refused before any request is sent."""
    unknown = ros2(env, "service", "call", "/ros2lite_test/evaluate",
                   "fourpin_msgs/srv/EvaluateGrasp", "{shape: H, polygon: {pts: []}}")
    assert unknown.returncode == 1
    assert "polygon.pts" in unknown.stderr and "points" in unknown.stderr
    assert "making request" not in unknown.stdout
    wrong = ros2(env, "topic", "pub", "--once", "/x", "std_msgs/msg/Float64", "{data: abc}")
    assert wrong.returncode == 1
    assert "'data'" in wrong.stderr and "number" in wrong.stderr
    bad_type = ros2(env, "topic", "pub", "/x", "std_msgs/msg/Nope")
    assert bad_type.returncode == 1
    assert "std_msgs/msg/Nope" in bad_type.stderr


def test_topic_echo_once(env: dict[str, str], helper) -> None:
    """``topic echo --once`` prints one message as YAML and a ``---`` line, then exits."""
    echo = ros2(env, "topic", "echo", "--once", "/ros2lite_test/chatter")
    assert echo.returncode == 0, echo.stderr
    assert re.fullmatch(r"data: hello \d+\n---\n", echo.stdout)
    field = ros2(env, "topic", "echo", "--once", "--field", "data", "/ros2lite_test/chatter",
                 "std_msgs/msg/String")
    assert field.returncode == 0, field.stderr
    assert re.fullmatch(r"hello \d+\n---\n", field.stdout)


def test_topic_hz_reports_a_rate(env: dict[str, str], helper) -> None:
    """``topic hz`` prints ros2cli's ``average rate`` block; ``--reports`` bounds it."""
    result = ros2(env, "topic", "hz", "--reports", "1", "/ros2lite_test/chatter")
    assert result.returncode == 0, result.stderr
    match = re.search(r"average rate: (\d+\.\d{3})\n\tmin: .*s window: (\d+)", result.stdout)
    assert match, result.stdout
    assert float(match.group(1)) > 0 and int(match.group(2)) >= 2


def test_graph_listings(env: dict[str, str], helper) -> None:
    """``topic list -t``, ``service list -t``, ``service type`` and ``node list``."""
    topics = ros2(env, "topic", "list", "-t", "--spin-time", "5")
    assert "/ros2lite_test/chatter [std_msgs/msg/String]" in topics.stdout.splitlines()
    services = ros2(env, "service", "list", "-t", "--spin-time", "5").stdout.splitlines()
    assert "/ros2lite_test/evaluate [fourpin_msgs/srv/EvaluateGrasp]" in services
    assert "/ros2lite_test/last [std_srvs/srv/Trigger]" in services
    assert services == sorted(services)
    kind = ros2(env, "service", "type", "--spin-time", "5", "/ros2lite_test/last")
    assert kind.stdout == "std_srvs/srv/Trigger\n"
    nodes = ros2(env, "node", "list", "--spin-time", "5").stdout.splitlines()
    assert "/ros2lite_test_node" in nodes
    assert not [n for n in nodes if "_ros2lite" in n]  # the command's own node is hidden


def test_interface_show_prints_the_definition(env: dict[str, str]) -> None:
    """``interface show`` prints the .srv file, message fields expanded beneath."""
    result = ros2(env, "interface", "show", "fourpin_msgs/srv/EvaluateGrasp")
    assert result.returncode == 0, result.stderr
    source = (ROOT / "fourpin_msgs/srv/EvaluateGrasp.srv").read_text().splitlines()
    shown = result.stdout.splitlines()
    assert [line for line in shown if not line.startswith("\t")] == source
    assert "\tPoint32[] points" in shown and "\t\tfloat32 x" in shown


def test_launcher_runs_ros2lite(env: dict[str, str]) -> None:
    """tools/ros2 (what bootstrap installs as .venv/bin/ros2) runs this command."""
    result = subprocess.run([str(ROOT / "tools/ros2"), "topic", "echo", "--help"], env=env,
                            capture_output=True, text=True, timeout=TIMEOUT, check=False)
    assert result.returncode == 0, result.stderr
    assert "usage: ros2 topic echo" in result.stdout and "--once" in result.stdout
