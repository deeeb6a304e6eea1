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
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
import yaml
from ros2lite_procs import TIMEOUT, ros2, start_ready, stop

pytest.importorskip("rclpy")
pytest.importorskip("fourpin_msgs", reason="fourpin_msgs not built: run `make setup; . ./env.sh`")

pytestmark = pytest.mark.graph  # a real helper node and ros2lite processes

REPO = Path(__file__).resolve().parents[2]  # the fourpin checkout: fourpin_msgs, tools/ros2
HELPER = Path(__file__).with_name("ros2lite_helper_node.py")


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


@pytest.fixture(scope="module")
def helper(env: dict[str, str]) -> Iterator[subprocess.Popen[str]]:
    """The helper node, started by ``ros2 run ros2lite_test helper_node``."""
    proc = start_ready(env, sys.executable, "-m", "ros2lite", "run", "ros2lite_test",
                       "helper_node")
    try:
        yield proc
    finally:
        stop(proc)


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
    source = (REPO / "fourpin_msgs/srv/EvaluateGrasp.srv").read_text().splitlines()
    shown = result.stdout.splitlines()
    assert [line for line in shown if not line.startswith("\t")] == source
    assert "\tPoint32[] points" in shown and "\t\tfloat32 x" in shown


def test_launcher_runs_ros2lite(env: dict[str, str]) -> None:
    """tools/ros2 (what bootstrap installs as .venv/bin/ros2) runs this command."""
    result = subprocess.run([str(REPO / "tools/ros2"), "topic", "echo", "--help"], env=env,
                            capture_output=True, text=True, timeout=TIMEOUT, check=False)
    assert result.returncode == 0, result.stderr
    assert "usage: ros2 topic echo" in result.stdout and "--once" in result.stdout


def test_topic_echo_best_effort_publisher_with_type_given(env: dict[str, str], helper) -> None:
    """With the type given, echo still adapts to a best-effort publisher and receives."""
    echo = ros2(env, "topic", "echo", "--once", "/ros2lite_test/sensor", "std_msgs/msg/String",
                timeout=30)
    assert echo.returncode == 0, echo.stderr
    assert re.fullmatch(r"data: sensor \d+\n---\n", echo.stdout)


def test_topic_echo_without_type_of_an_unknown_topic_fails(env: dict[str, str]) -> None:
    """As ros2cli: without a type and no publisher, a warning and then an error (exit 1)."""
    echo = ros2(env, "topic", "echo", "--spin-time", "1", "/ros2lite_test/nobody")
    assert echo.returncode == 1
    assert "WARNING: topic [/ros2lite_test/nobody] does not appear to be published yet" in (
        echo.stdout)
    assert "Could not determine the type for the passed topic" in echo.stderr


def echo_while_publishing(env: dict[str, str], topic: str, *pub_args: str) -> dict:
    """One message of ``topic`` (PointStamped) received while ``topic pub`` sends it at
    5 Hz. Not ``--once``: the writer can match the echo's best-effort reader before the
    reader matches it, and the one message is then lost (seen under load)."""
    kind = "geometry_msgs/msg/PointStamped"
    cmd = [sys.executable, "-m", "ros2lite", "topic"]
    echo = subprocess.Popen([*cmd, "echo", "--once", topic, kind], env=env,
                            stdout=subprocess.PIPE, text=True)
    pub = subprocess.Popen([*cmd, "pub", "-r", "5", *pub_args, topic, kind,
                            "{header: auto, point: {x: 1.5}}"], env=env,
                           stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        out, _ = echo.communicate(timeout=30)
        assert pub.poll() is None, pub.communicate()[1]
    finally:
        for proc in (echo, pub):
            if proc.poll() is None:
                stop(proc)
    return yaml.safe_load(out.split("---")[0])


def test_topic_pub_header_auto_is_stamped_with_the_nodes_clock(env: dict[str, str],
                                                                 helper) -> None:
    """``header: auto`` takes the current time; with ``-s`` the helper's /clock (from 1000 s)."""
    before = time.time()
    msg = echo_while_publishing(env, "/ros2lite_test/stamped")
    assert before - 1 <= msg["header"]["stamp"]["sec"] <= time.time() + 1
    assert msg["header"]["frame_id"] == "" and msg["point"]["x"] == 1.5
    sim = echo_while_publishing(env, "/ros2lite_test/stamped_sim", "-s")
    assert 1000 < sim["header"]["stamp"]["sec"] < 1_000_000  # simulated, not wall time


def rate_of(result: subprocess.CompletedProcess[str]) -> tuple[float, int]:
    """(rate, window) of the last ``average rate`` block of a ``topic hz`` output."""
    blocks = re.findall(r"average rate: (\d+\.\d{3})\n\tmin: .*s window: (\d+)", result.stdout)
    assert result.returncode == 0 and blocks, (result.stdout, result.stderr)
    return float(blocks[-1][0]), int(blocks[-1][1])


def test_topic_hz_window_counts_intervals(env: dict[str, str], helper) -> None:
    """``-w 5`` bounds the window to 5 intervals (ros2cli counts intervals, not messages)."""
    rate, window = rate_of(ros2(env, "topic", "hz", "--reports", "1", "-w", "5",
                                "/ros2lite_test/chatter"))
    assert window == 5 and 10 < rate < 40
    bad = ros2(env, "topic", "hz", "-w", "0", "/ros2lite_test/chatter")
    assert bad.returncode == 2 and "positive integer" in bad.stderr


def test_topic_hz_simulated_time(env: dict[str, str], helper) -> None:
    """``-s`` measures with /clock (twice as fast as the wall: half the rate); --wall-time not."""
    sim, _ = rate_of(ros2(env, "topic", "hz", "--reports", "2", "-s", "/ros2lite_test/chatter"))
    assert 7 < sim < 14  # 20 Hz on a clock running twice as fast
    wall, _ = rate_of(ros2(env, "topic", "hz", "--reports", "1", "-s", "--wall-time",
                           "/ros2lite_test/chatter"))
    assert 14 < wall < 30


def test_topic_info_counts_and_verbose_qos(env: dict[str, str], helper) -> None:
    """``topic info``: type and counts; ``-v``: each endpoint with its QoS profile block."""
    result = ros2(env, "topic", "info", "--spin-time", "5", "/ros2lite_test/in")
    assert result.stdout == ("Type: std_msgs/msg/String\nPublisher count: 0\n"
                             "Subscription count: 1\n"), result.stderr
    verbose = ros2(env, "topic", "info", "-v", "--spin-time", "5", "/ros2lite_test/sensor")
    assert verbose.returncode == 0, verbose.stderr
    text = verbose.stdout
    assert text.startswith("Type: std_msgs/msg/String\n\nPublisher count: 1\n\n"
                           "Node name: ros2lite_test_node\nNode namespace: /\n"
                           "Topic type: std_msgs/msg/String\nTopic type hash: RIHS01_")
    for line in ("Endpoint type: PUBLISHER", "QoS profile:", "  Reliability: BEST_EFFORT",
                 "  Durability: VOLATILE", "  Lifespan: Infinite", "  Deadline: Infinite",
                 "  Liveliness: AUTOMATIC", "  Liveliness lease duration: Infinite"):
        assert line in text.splitlines()
    assert re.search(r"^GID: ([0-9a-f]{2}\.){15}[0-9a-f]{2}$", text, re.M)
    assert text.endswith("\n\nSubscription count: 0\n\n")
    unknown = ros2(env, "topic", "info", "--spin-time", "1", "/ros2lite_test/nobody")
    assert unknown.returncode == 1 and "Unknown topic '/ros2lite_test/nobody'" in unknown.stderr


def test_node_info_sections(env: dict[str, str], helper) -> None:
    """``node info`` lists the node's endpoints in ros2node's six sections."""
    result = ros2(env, "node", "info", "--spin-time", "5", "/ros2lite_test_node")
    assert result.returncode == 0, result.stderr
    lines = result.stdout.splitlines()
    titles = ["  Subscribers:", "  Publishers:", "  Service Servers:", "  Service Clients:",
              "  Action Servers:", "  Action Clients:"]
    assert lines[0] == "/ros2lite_test_node"
    assert [line for line in lines if line.startswith("  ") and line.endswith(":")] == titles
    assert "    /ros2lite_test/in: std_msgs/msg/String" in lines
    assert "    /ros2lite_test/chatter: std_msgs/msg/String" in lines
    assert "    /ros2lite_test/last: std_srvs/srv/Trigger" in lines
    assert "    /ros2lite_test/execute: fourpin_msgs/action/ExecuteGrasp" in lines
    assert not [line for line in lines if "/_action/" in line]  # hidden by default
    clients = lines.index("  Service Clients:")
    assert lines[clients + 1] == ""  # an empty section prints a blank line, as ros2node
    missing = ros2(env, "node", "info", "--spin-time", "1", "/nobody")
    assert missing.returncode == 1 and "Unable to find node '/nobody'" in missing.stderr


NODE = "/ros2lite_test_node"


def test_param_list_and_get(env: dict[str, str], helper) -> None:
    """``param list --param-type`` and ``param get`` with ros2param's labels per type."""
    listed = ros2(env, "param", "list", NODE, "--param-type")
    assert listed.returncode == 0, listed.stderr
    lines = listed.stdout.splitlines()
    assert "  count (type: integer)" in lines and "  gains (type: double array)" in lines
    assert "  limits.speed (type: double)" in lines and lines == sorted(lines)
    filtered = ros2(env, "param", "list", NODE, "--filter", "li.*")
    assert filtered.stdout == "  limits.speed\n", filtered.stderr
    expected = {"flag": "Boolean value is: True", "names": "String values are: ['a', 'b']",
                "sizes": "Integer values are: [1, 2, 3]"}
    for name, line in expected.items():
        got = ros2(env, "param", "get", NODE, name)
        assert got.stdout == line + "\n", got.stderr
    unset = ros2(env, "param", "get", NODE, "nope")
    assert unset.returncode == 1 and "Parameter not set" in unset.stderr


def test_param_set_round_trip(env: dict[str, str], helper) -> None:
    """A set value is read back; out of range and read-only sets fail as rclpy reports."""
    try:
        done = ros2(env, "param", "set", NODE, "count", "7")
        assert done.stdout == "Set parameter successful\n", done.stderr
        assert ros2(env, "param", "get", NODE, "--hide-type", "count").stdout == "7\n"
        high = ros2(env, "param", "set", NODE, "count", "11")
        assert high.returncode == 1
        assert high.stderr == ("Setting parameter failed: Parameter count out of range. "
                               "Min: 0, Max: 10, value: 11\n")
        fixed = ros2(env, "param", "set", NODE, "mode", "other")
        assert fixed.returncode == 1
        assert "Setting parameter failed: Trying to set a read-only parameter: mode." in (
            fixed.stderr)
    finally:
        ros2(env, "param", "set", NODE, "count", "3")


def test_param_describe_and_dump(env: dict[str, str], helper) -> None:
    """``param describe`` prints ros2param's block; ``param dump`` the node's YAML file."""
    described = ros2(env, "param", "describe", NODE, "count", "mode")
    assert described.stdout == (
        "Parameter name: count\n  Type: integer\n  Description: A bounded integer\n"
        "  Constraints:\n    Min value: 0\n    Max value: 10\n    Step: 1\n"
        "Parameter name: mode\n  Type: string\n  Description: Set at start only\n"
        "  Constraints:\n    Read only: true\n"), described.stderr
    dumped = ros2(env, "param", "dump", NODE)
    assert dumped.returncode == 0, dumped.stderr
    params = yaml.safe_load(dumped.stdout)[NODE]["ros__parameters"]
    assert params["limits"] == {"speed": 2.0} and params["names"] == ["a", "b"]
    assert params["gains"] == [0.5, 1.5] and params["flag"] is True and params["count"] == 3
    assert dumped.stdout.startswith(f"{NODE}:\n  ros__parameters:\n    count: 3\n")


def test_action_list_and_info(env: dict[str, str], helper) -> None:
    """``action list -t`` and ``action info -t`` find the helper's action server."""
    listed = ros2(env, "action", "list", "-t", "--spin-time", "5")
    assert "/ros2lite_test/execute [fourpin_msgs/action/ExecuteGrasp]" in listed.stdout.split("\n")
    info = ros2(env, "action", "info", "-t", "--spin-time", "5", "/ros2lite_test/execute")
    assert info.stdout == ("Action: /ros2lite_test/execute\nAction clients: 0\n"
                           "Action servers: 1\n"
                           "    /ros2lite_test_node [fourpin_msgs/action/ExecuteGrasp]\n")


def test_action_send_goal_with_feedback(env: dict[str, str], helper) -> None:
    """``action send_goal -f`` prints the goal, its ID, both feedbacks, result and status."""
    sent = ros2(env, "action", "send_goal", "-f", "/ros2lite_test/execute",
                "fourpin_msgs/action/ExecuteGrasp", "{method: planner, seed: 7}")
    assert sent.returncode == 0, sent.stderr
    out = sent.stdout
    assert out.startswith("Waiting for an action server to become available...\n"
                          "Sending goal:\n     method: planner\n")
    assert re.search(r"^Goal accepted with ID: [0-9a-f]{32}\n\n", out, re.M)
    assert out.count("Feedback:\n") == 2
    assert "Feedback:\n    stage: plan\n" in out and "Feedback:\n    stage: close\n" in out
    assert "Result:\n    success: true\nmessage: planner:7\n" in out
    assert out.endswith("Goal finished with status: SUCCEEDED\n")
    bad = ros2(env, "action", "send_goal", "/ros2lite_test/execute",
               "fourpin_msgs/action/ExecuteGrasp", "{nope: 1}")
    assert bad.returncode == 1 and "Failed to populate message fields" in bad.stderr


def test_action_send_goal_ctrl_c_cancels(env: dict[str, str], helper) -> None:
    """Ctrl-C of ``action send_goal`` cancels the running goal and prints its outcome."""
    proc = subprocess.Popen([sys.executable, "-m", "ros2lite", "action", "send_goal",
                             "/ros2lite_test/execute", "fourpin_msgs/action/ExecuteGrasp",
                             "{method: wait}"], env=env, stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout is not None
        lines = []
        end = time.monotonic() + TIMEOUT
        while not any(line.startswith("Goal accepted") for line in lines):
            assert time.monotonic() < end and proc.poll() is None, "".join(lines)
            lines.append(proc.stdout.readline())
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=TIMEOUT)   # its output is far below a pipe's buffer
        # read through the text buffer: communicate() would skip what readline buffered
        out = proc.stdout.read()
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, out
    # the blank line that ends the "Goal accepted" print comes first
    assert out.startswith("\nCanceling goal...\nGoal canceled.\n"), out
    assert "message: canceled while waiting" in out
    assert out.endswith("Goal finished with status: CANCELED\n"), out


def test_param_of_the_gqs_node(env: dict[str, str]) -> None:
    """``param list``/``get``/``set`` against fourpin's real gqs_node (read-only cache_size)."""
    pytest.importorskip("fourpin_gqs", reason="fourpin_gqs not built: run `make setup`")
    proc = subprocess.Popen([sys.executable, "-m", "ros2lite", "run", "fourpin_gqs", "gqs_node"],
                            env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        got = ros2(env, "param", "get", "--timeout", "30", "/gqs_node", "cache_size")
        assert got.stdout == "Integer value is: 64\n", got.stderr
        denied = ros2(env, "param", "set", "/gqs_node", "cache_size", "8")
        assert denied.returncode == 1
        assert "Trying to set a read-only parameter: cache_size." in denied.stderr
        everyone = ros2(env, "param", "list", "--spin-time", "5")  # all nodes, under their name
        assert "/gqs_node:\n  cache_size\n" in everyone.stdout, everyone.stderr
    finally:
        stop(proc)
