"""
``grasp_cell --record DIR --sheet PNG``: the run's bag, read back by rosbags, and its sheet.

The cell's nodes run as processes on a private ROS domain (``ROS_DOMAIN_ID`` + 9),
discovery on loopback; the bag is decoded by rosbags (not the library that wrote it), the
cell's own message types registered from the bag's schema text.
"""

import json
import os
import signal
import subprocess
import threading
import time

import numpy as np
import pytest
from fourpin_ros.processes import executable
from matplotlib import colors
from matplotlib import image as mpimg

from fourpin import config, kinematics
from fourpin.evaluation import contact_sheet as cs

rosbags = pytest.importorskip('rosbags')
from ros2lite.testing import bag_metadata  # noqa: E402
from ros2lite.testing import read_bag as read_messages  # noqa: E402

pytestmark = [pytest.mark.graph, pytest.mark.slow]   # real nodes, one grasp each
DOMAIN = (int(os.environ.get('ROS_DOMAIN_ID', '100')) + 9) % 232
CELL = ['--objects', 'H', '--trials', '1', '--method', 'planner']


def cell_env():
    """Return the environment of a cell on the test's private domain."""
    return dict(os.environ, ROS_DOMAIN_ID=str(DOMAIN), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')


def read_bag(bag):
    """Return the bag's metadata and its messages by topic, decoded by rosbags."""
    meta = bag_metadata(bag)
    messages = {topic: [m for _, m in ms] for topic, ms in read_messages(bag).items()}
    counts = {t['topic_metadata']['name']: t['message_count']
              for t in meta['topics_with_message_count']}
    assert {topic: len(m) for topic, m in messages.items()} == counts
    return meta, messages


def test_grasp_cell_records_its_run_and_draws_its_contact_sheet(tmp_path):
    """Two grasps: the bag holds the run's topics; the sheet a panel per grasp, its colour."""
    bag, sheet = tmp_path / 'bag', tmp_path / 'demo' / 'contact_sheet.png'
    out = subprocess.run([str(executable('fourpin_policy', 'grasp_cell')), '--objects',
                          'cube,H', '--method', 'planner', '--json', '--record', str(bag),
                          '--sheet', str(sheet), '--log-dir', str(tmp_path / 'logs')],
                         capture_output=True, text=True, timeout=600, env=cell_env())
    assert out.returncode == 0, out.stderr[-3000:]
    rows = json.loads(out.stdout)['trials']
    meta, messages = read_bag(bag)
    assert meta['version'] == 9 and meta['storage_identifier'] == 'mcap'
    assert meta['relative_file_paths'] == ['bag_0.mcap']
    for topic in ('/joint_states', '/camera/image_raw', '/fourpin/grasp_result', '/clock',
                  '/tf', '/tf_static', '/robot_description', '/fourpin/grasp_markers'):
        assert messages.get(topic), f'nothing on {topic}: {sorted(messages)}'
    assert set(kinematics.JOINT_NAMES) <= set(messages['/joint_states'][-1].name)
    image = messages['/camera/image_raw'][-1]
    camera = config.load('camera')
    assert (image.width, image.height) == (camera['width'], camera['height'])
    assert len(image.data) == image.step * image.height
    results = messages['/fourpin/grasp_result']
    assert [(bool(r.held), bool(r.certified)) for r in results] == [
        (row['held'], row['certified']) for row in rows]
    assert all(row['held'] for row in rows), rows

    assert f'contact sheet: {sheet}' in out.stderr.splitlines()[-1]
    img = mpimg.imread(sheet)
    layout = cs.SheetLayout(len(rows), len(rows))
    assert (img.shape[1], img.shape[0]) == layout.size
    for i, row in enumerate(rows):
        frame = cs.CERTIFIED if row['certified'] else cs.FRICTION
        col, r = layout.pixel(i, (-cs.HALF_SPAN, 0.0))
        assert np.abs(img[int(r), int(col), :3] - colors.to_rgb(frame)).max() < 0.08, row


def test_interrupted_grasp_cell_still_finishes_its_bag(tmp_path):
    """Interrupt the cell in the middle of its grasp: exit 130 with a complete bag."""
    bag = tmp_path / 'bag'
    proc = subprocess.Popen([str(executable('fourpin_policy', 'grasp_cell')), *CELL,
                             '--record', str(bag), '--log-dir', str(tmp_path / 'logs')],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            env=cell_env())
    lines = []

    def collect():
        for line in proc.stderr:
            lines.append(line)

    reader = threading.Thread(target=collect, daemon=True)
    reader.start()
    try:
        deadline = time.monotonic() + 300
        # the close stage: the grasp is under way and the recorder, which may discover the
        # cell's topics later than the cell's client does, has had seconds of them
        while not any(line.startswith('[grasp_cell]   close') for line in lines):
            assert proc.poll() is None and time.monotonic() < deadline, ''.join(lines)
            time.sleep(0.1)
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=120) == 130, ''.join(lines)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    reader.join(timeout=10)
    meta, messages = read_bag(bag)
    assert messages.get('/joint_states') and messages.get('/clock'), sorted(messages)
    assert meta['message_count'] == sum(len(m) for m in messages.values())
