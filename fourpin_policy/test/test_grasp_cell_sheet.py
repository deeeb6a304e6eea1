"""
grasp_cell draws the contact sheet of its run: real nodes, grasps through the graph.

Private ROS domain (``ROS_DOMAIN_ID`` + 6), discovery on loopback, bounded waits; the
cell stops its node processes itself.
"""

import json
import os
import subprocess

import numpy as np
import pytest
from fourpin_ros.processes import executable
from matplotlib import colors
from matplotlib import image as mpimg

from fourpin.evaluation import contact_sheet as cs

DOMAIN = (int(os.environ.get('ROS_DOMAIN_ID', '100')) + 6) % 232


@pytest.mark.slow
def test_grasp_cell_writes_the_contact_sheet_of_its_run(tmp_path):
    """Two grasps: a two-panel PNG at --sheet, each frame coloured by its row's outcome."""
    sheet = tmp_path / 'demo' / 'contact_sheet.png'
    env = dict(os.environ, ROS_DOMAIN_ID=str(DOMAIN))
    out = subprocess.run([str(executable('fourpin_policy', 'grasp_cell')), '--objects',
                          'cube,H', '--method', 'planner', '--json', '--sheet', str(sheet),
                          '--log-dir', str(tmp_path / 'log')],
                         capture_output=True, text=True, timeout=600, env=env)
    assert out.returncode == 0, out.stderr[-3000:]
    assert f'contact sheet: {sheet}' in out.stderr.splitlines()[-1]
    rows = json.loads(out.stdout)['trials']
    img = mpimg.imread(sheet)
    layout = cs.SheetLayout(len(rows), len(rows))
    assert (img.shape[1], img.shape[0]) == layout.size
    for i, row in enumerate(rows):
        frame = (cs.CERTIFIED if row['certified'] else cs.FRICTION) if row['held'] else \
            cs.DROPPED
        col, r = layout.pixel(i, (-cs.HALF_SPAN, 0.0))
        assert np.abs(img[int(r), int(col), :3] - colors.to_rgb(frame)).max() < 0.08, row
