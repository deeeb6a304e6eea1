"""``ros2 bag record|info`` (ros2lite) against real publishers over real DDS.

The bags our command writes are read back with other libraries than the one that wrote
them: rosbags (its own rosbag2 and MCAP readers, CDR from its type system, types
registered from the bag's schema text) and mcap's reader with mcap_ros2's decoder.
Discovery stays on loopback, on a domain id of the run's own.
"""

from __future__ import annotations

import datetime
import os
import re
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

pytest.importorskip("rclpy")
pytest.importorskip("rosbags")
pytest.importorskip("mcap_ros2")

import yaml  # noqa: E402
from mcap.reader import make_reader  # noqa: E402
from mcap_ros2.decoder import DecoderFactory  # noqa: E402
from ros2lite_procs import TIMEOUT, ros2, start_ready, stop  # noqa: E402

from ros2lite.testing import bag_metadata, read_bag  # noqa: E402

pytestmark = pytest.mark.graph  # real publisher and recorder processes

HELPER = Path(__file__).with_name("ros2lite_helper_node.py")
CHATTER = "/ros2lite_test/chatter"
# A best-effort sensor_msgs/Image stream ("img N", 2x3 mono8 pixels of value N % 256) and
# a latched (transient local) std_msgs/String published once, under the prefix argv[1].
PUBLISHER = '''
import sys
import rclpy
from rclpy.qos import DurabilityPolicy, QoSProfile, qos_profile_sensor_data
from sensor_msgs.msg import Image
from std_msgs.msg import String

rclpy.init()
node = rclpy.create_node("ros2lite_bag_publisher")
prefix = sys.argv[1]
image = node.create_publisher(Image, prefix + "/image", qos_profile_sensor_data)
latched = node.create_publisher(
    String, prefix + "/latched", QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL))
latched.publish(String(data="latched " + prefix))
count = [0]

def tick():
    count[0] += 1
    n = count[0]
    msg = Image(height=2, width=3, encoding="mono8", step=3, data=bytes([n % 256]) * 6)
    msg.header.frame_id = f"img {n}"
    image.publish(msg)

node.create_timer(0.05, tick)
print("ready", flush=True)
try:
    rclpy.spin(node)
except Exception:
    pass
'''


@pytest.fixture(scope="module")
def env() -> dict[str, str]:
    """Environment with a private domain id and loopback discovery."""
    out = dict(os.environ)
    out["ROS_DOMAIN_ID"] = str((int(os.environ.get("ROS_DOMAIN_ID", "100")) + 11) % 232)
    out["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    return out


@pytest.fixture(scope="module")
def publishers(env: dict[str, str], tmp_path_factory: pytest.TempPathFactory
               ) -> Iterator[Callable[[str], subprocess.Popen[str]]]:
    """The helper node (chatter) runs; the fixture starts publishers of PUBLISHER by prefix."""
    script = tmp_path_factory.mktemp("pub") / "publisher.py"
    script.write_text(PUBLISHER)
    procs: list[subprocess.Popen[str]] = []

    def start(prefix: str) -> subprocess.Popen[str]:
        procs.append(start_ready(env, sys.executable, str(script), prefix))
        return procs[-1]

    try:
        procs.append(start_ready(env, sys.executable, str(HELPER)))
        yield start
    finally:
        for proc in procs:
            stop(proc)


class Recorder:
    """``ros2 bag record ARGS`` as a process; its log lines are collected as they come."""

    def __init__(self, env: dict[str, str], cwd: Path, *args: str) -> None:
        """Start the command in ``cwd``."""
        self.proc = subprocess.Popen([sys.executable, "-m", "ros2lite", "bag", "record", *args],
                                     env=env, cwd=cwd, stderr=subprocess.PIPE, text=True)
        self.lines: list[str] = []
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        assert self.proc.stderr is not None
        for line in self.proc.stderr:
            self.lines.append(line)

    def wait_for(self, text: str) -> None:
        """Wait until a log line contains ``text``."""
        deadline = time.monotonic() + TIMEOUT
        while not any(text in line for line in self.lines):
            assert self.proc.poll() is None, "".join(self.lines)
            assert time.monotonic() < deadline, f"no '{text}' in:\n{''.join(self.lines)}"
            time.sleep(0.05)

    def stop(self, sig: int = signal.SIGINT) -> None:
        """Stop it with ``sig``; it must exit 0."""
        self.proc.send_signal(sig)
        assert self.proc.wait(timeout=TIMEOUT) == 0, "".join(self.lines)
        self._reader.join(timeout=TIMEOUT)


def test_record_topics_reads_back_with_rosbags_and_mcap(env, publishers, tmp_path):
    """Record three topics; rosbags and mcap_ros2 decode what metadata.yaml counts."""
    publishers("/ros2lite_bag_test")
    image, latched = "/ros2lite_bag_test/image", "/ros2lite_bag_test/latched"
    rec = Recorder(env, tmp_path, "-o", "bag", CHATTER, image, latched)
    rec.wait_for("All requested topics are subscribed")
    time.sleep(3.0)
    rec.stop(signal.SIGINT)
    bag = tmp_path / "bag"
    meta = bag_metadata(bag)
    assert meta["version"] == 9 and meta["storage_identifier"] == "mcap"
    assert meta["relative_file_paths"] == ["bag_0.mcap"] and meta["ros_distro"]
    assert meta["compression_format"] == "" and meta["compression_mode"] == ""
    topics = {t["topic_metadata"]["name"]: t for t in meta["topics_with_message_count"]}
    assert set(topics) == {CHATTER, image, latched}
    qos = {name: t["topic_metadata"]["offered_qos_profiles"][0] for name, t in topics.items()}
    assert qos[CHATTER]["reliability"] == "reliable"
    assert qos[image]["reliability"] == "best_effort"
    assert qos[latched]["durability"] == "transient_local"
    for t in topics.values():
        assert t["topic_metadata"]["serialization_format"] == "cdr"
        assert t["topic_metadata"]["type_description_hash"].startswith("RIHS01_")
    counts = {name: t["message_count"] for name, t in topics.items()}
    assert counts[CHATTER] >= 20 and counts[image] >= 20 and counts[latched] == 1, counts
    assert meta["message_count"] == sum(counts.values()) == meta["files"][0]["message_count"]

    messages = read_bag(bag)
    assert {name: len(m) for name, m in messages.items()} == counts
    start = meta["starting_time"]["nanoseconds_since_epoch"]
    stamps = sorted(s for m in messages.values() for s, _ in m)
    assert stamps[0] == start and stamps[-1] == start + meta["duration"]["nanoseconds"]
    chatter = [int(m.data.split()[1]) for _, m in messages[CHATTER]]
    assert chatter == sorted(set(chatter)) and all(
        m.data.startswith("hello ") for _, m in messages[CHATTER])
    for _, msg in messages[image]:
        n = int(msg.header.frame_id.split()[1])
        assert (msg.height, msg.width, msg.encoding) == (2, 3, "mono8")
        assert bytes(msg.data) == bytes([n % 256]) * 6
    assert messages[latched][0][1].data == "latched /ros2lite_bag_test"

    # the MCAP file itself, with mcap's reader and mcap_ros2's decoder
    with (bag / "bag_0.mcap").open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
        assert summary is not None
        schemas = {s.name: s for s in summary.schemas.values()}
        assert len(schemas) == len(summary.schemas) == 2  # one per type: String, Image
        assert {s.encoding for s in schemas.values()} == {"ros2msg"}
        text = schemas["sensor_msgs/msg/Image"].data.decode()
        assert "\n" + "=" * 80 + "\nMSG: std_msgs/Header\n" in text
        assert "\nMSG: builtin_interfaces/Time\n" in text
        for channel in summary.channels.values():
            assert channel.message_encoding == "cdr"
            offered = yaml.safe_load(channel.metadata["offered_qos_profiles"])
            assert offered == topics[channel.topic]["topic_metadata"]["offered_qos_profiles"]
            assert channel.metadata["topic_type_hash"] == \
                topics[channel.topic]["topic_metadata"]["type_description_hash"]
        assert [m.metadata for m in reader.iter_metadata()] == [
            {"ROS_DISTRO": meta["ros_distro"]}]
        decoded = [(c.topic, d) for _, c, _, d in reader.iter_decoded_messages(topics=[CHATTER])]
    assert [d.data for _, d in decoded] == [m.data for _, m in messages[CHATTER]]

    out = ros2(env, "bag", "info", str(bag))
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    size = sum(p.stat().st_size for p in bag.iterdir())
    assert lines[1] == "Files:             bag_0.mcap"
    assert re.fullmatch(r"Bag size:          \d+\.\d KiB", lines[2]) and size > 1024
    assert lines[3:5] == ["Storage id:        mcap", f"ROS Distro:        {meta['ros_distro']}"]
    duration = meta["duration"]["nanoseconds"]
    assert lines[5] == f"Duration:          {duration // 10**9}.{duration % 10**9:09d}s"
    first = datetime.datetime.fromtimestamp(start // 10**9).strftime("%b %e %Y %H:%M:%S")
    assert lines[6] == (f"Start:             {first}.{start % 10**9:09d} "
                        f"({start // 10**9}.{start % 10**9:09d})")
    assert lines[8] == f"Messages:          {meta['message_count']}"
    topic_lines = [line.strip() for line in lines[9:12]]
    assert topic_lines[0].startswith("Topic information: ")
    topic_lines[0] = topic_lines[0][len("Topic information: "):]
    assert sorted(topic_lines) == sorted(
        f"Topic: {name} | Type: {t['topic_metadata']['type']} | Count: {counts[name]} | "
        "Serialization Format: cdr" for name, t in topics.items())
    assert lines[12:14] == ["Service:           0", "Service information: "]
    names = ros2(env, "bag", "info", "-t", str(bag)).stdout.split()
    assert sorted(names) == sorted(topics)


def test_record_all_finds_later_topics_and_splits(env, publishers, tmp_path):
    """-a subscribes to a publisher started later, --exclude-regex drops chatter, -d splits."""
    rec = Recorder(env, tmp_path, "-a", "--exclude-regex", "chatter", "-d", "1",
                   "-o", "split")
    rec.wait_for("Recording...")
    publishers("/ros2lite_bag_later")
    rec.wait_for("Subscribed to topic '/ros2lite_bag_later/image'")
    time.sleep(3.5)
    rec.stop(signal.SIGTERM)
    bag = tmp_path / "split"
    meta = bag_metadata(bag)
    names = {t["topic_metadata"]["name"] for t in meta["topics_with_message_count"]}
    assert {"/ros2lite_bag_later/image", "/ros2lite_bag_later/latched"} <= names
    assert CHATTER not in names and not any("/_" in n for n in names), names
    files = meta["relative_file_paths"]
    assert len(files) >= 3 and files == [f"split_{i}.mcap" for i in range(len(files))]
    assert [f["path"] for f in meta["files"]] == files
    assert sum(f["message_count"] for f in meta["files"]) == meta["message_count"]
    for f in meta["files"]:
        assert f["duration"]["nanoseconds"] <= 1_000_000_000  # split after 1 s
    messages = read_bag(bag)
    counts = {t["topic_metadata"]["name"]: t["message_count"]
              for t in meta["topics_with_message_count"]}
    assert {name: len(m) for name, m in messages.items()} == counts
    assert messages["/ros2lite_bag_later/latched"][0][1].data == "latched /ros2lite_bag_later"


def test_record_names_the_bag_by_time_by_default(env, publishers, tmp_path):
    """Without -o the bag is rosbag2_YYYY_MM_DD-HH_MM_SS in the current directory."""
    rec = Recorder(env, tmp_path, "--topics", CHATTER,
                   "--custom-data", "a=1", "b=two words", "a=3")
    rec.wait_for("Subscribed to topic")
    time.sleep(0.5)
    rec.stop()
    (bag,) = tmp_path.iterdir()
    assert re.fullmatch(r"rosbag2_\d{4}_\d\d_\d\d-\d\d_\d\d_\d\d", bag.name)
    assert (bag / f"{bag.name}_0.mcap").is_file()
    assert len(read_bag(bag)[CHATTER]) == bag_metadata(bag)["message_count"] > 0
    assert bag_metadata(bag)["custom_data"] == {"a": "3", "b": "two words"}


@pytest.mark.parametrize("args, message", [
    ((), "Need to specify at least one option"),
    (("-a", "-s", "sqlite3"), "storage 'sqlite3' is not available"),
    (("-a", "-o", "exists"), "Output folder 'exists' already exists."),
    (("-a", "-b", "100", "-o", "new"), "Invalid bag splitting size given"),
    (("-e", "(", "-o", "new"), "invalid regular expression"),
    (("-a", "--custom-data", "novalue"), "expected KEY=VALUE"),
    (("-a", "--qos-profile-overrides-path", "qos.yaml"), "invalid QoS policy reliability"),
])
def test_record_refuses_bad_input(env, tmp_path, args, message):
    """Bad options exit 1 with a clear message and leave no bag behind."""
    (tmp_path / "exists").mkdir()
    (tmp_path / "qos.yaml").write_text("/chatter:\n  reliability: sometimes\n")
    out = ros2(env, "bag", "record", *args, cwd=tmp_path)
    assert out.returncode == 1 and message in out.stderr, out.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["exists", "qos.yaml"]


def test_info_refuses_what_is_not_a_bag(env, tmp_path):
    """``ros2 bag info`` of a folder without metadata.yaml exits 1 and says so."""
    out = ros2(env, "bag", "info", str(tmp_path))
    assert out.returncode == 1 and "no metadata.yaml" in out.stderr


def test_message_definition_concatenates_dependencies_as_rosbag2():
    """A schema is the .msg text, then each dependency after a separator, depth first."""
    from ament_index_python.packages import get_package_share_directory as share

    from ros2lite.mcap_writer import message_definition

    def text(pkg: str, name: str) -> str:
        return (Path(share(pkg)) / "msg" / f"{name}.msg").read_text()

    sep = "\n" + "=" * 80 + "\n"
    assert message_definition("sensor_msgs/msg/Image") == ("ros2msg", (
        text("sensor_msgs", "Image") + sep + "MSG: std_msgs/Header\n" + text("std_msgs", "Header")
        + sep + "MSG: builtin_interfaces/Time\n" + text("builtin_interfaces", "Time")))
    assert message_definition("std_msgs/msg/String") == ("ros2msg", text("std_msgs", "String"))
    assert message_definition("nothing_msgs/msg/Nothing") == ("unknown", "")


def test_qos_overrides_file_sets_the_policies(tmp_path):
    """--qos-profile-overrides-path takes ros2 bag's keys; unset policies keep defaults."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, ReliabilityPolicy

    from ros2lite.bag import _qos_overrides

    path = tmp_path / "qos.yaml"
    path.write_text("/camera:\n  reliability: best_effort\n  history: keep_last\n  depth: 3\n"
                    "  deadline:\n    sec: 1\n    nsec: 500\n/tf_static:\n"
                    "  durability: transient_local\n")
    qos = _qos_overrides(path)
    assert qos["/camera"].reliability == ReliabilityPolicy.BEST_EFFORT
    assert (qos["/camera"].history, qos["/camera"].depth) == (HistoryPolicy.KEEP_LAST, 3)
    assert qos["/camera"].deadline.nanoseconds == 1_000_000_500
    assert qos["/tf_static"].durability == DurabilityPolicy.TRANSIENT_LOCAL
    assert qos["/tf_static"].reliability == ReliabilityPolicy.RELIABLE


def test_recording_reports_a_recorder_that_stopped_early(env, tmp_path):
    """An error in the recorder's thread (here a callback of its node) fails the block."""
    import rclpy

    from ros2lite.bag import recording

    rclpy.init(domain_id=int(env["ROS_DOMAIN_ID"]))
    try:
        with pytest.raises(RuntimeError, match="stopped early .*disk full"):
            with recording(tmp_path / "bag") as rec:
                def boom() -> None:
                    raise OSError("disk full")

                rec.node.create_timer(0.01, boom)
                time.sleep(1.0)
        assert (tmp_path / "bag" / "metadata.yaml").is_file()     # finished all the same
    finally:
        rclpy.shutdown()
