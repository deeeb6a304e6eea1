"""The in-hand camera drawn in its own process gives the cell's own image of each state."""

from __future__ import annotations

import numpy as np
import pytest

from fourpin.sim.camera_process import CameraProcess
from fourpin.sim.cell import GraspCell
from fourpin.sim.objects import frame_pose

pytestmark = pytest.mark.physics  # the PyBullet camera in a worker


@pytest.fixture(scope="module")
def worker():
    """One camera process for the module's tests."""
    proc = CameraProcess()
    try:
        yield proc
    finally:
        proc.close()


def test_frames_match_the_cells_own_camera(worker: CameraProcess) -> None:
    """The same state drawn in the worker and by the cell: the same pixels and depths,
    object or not."""
    cell = GraspCell()
    try:
        cell.set_arm_targets(cell.arm_joints() + np.array([0.05, -0.1, 0.1, 0.0, 0.05, 0.2]))
        cell.step(300)
        x, y = cell.gripper_pose()[:2, 3]               # the object below the camera
        cell.spawn_object("X", (x + 0.01, y - 0.01, 0.3))
        worker.set_object(cell.object.polygon)
        cell.step(50)
        state = cell.joint_state().positions
        mine, mine_depth = cell.camera_rgbd()
        worker.submit(state, frame_pose(cell.world, cell.object), "frame 1")
        tag, theirs, depth = worker.poll(30.0)
        assert tag == "frame 1"
        assert theirs.shape == mine.shape and np.array_equal(theirs, mine)
        assert np.array_equal(depth, mine_depth)        # the depth image as well
        worker.set_object(None)
        empty = worker.render(state, None)
        assert not np.array_equal(empty, mine)          # the object is gone from the view
    finally:
        cell.close()


def test_a_bad_frame_is_an_error_and_the_worker_goes_on(worker: CameraProcess) -> None:
    """A state of the wrong size raises in the host; the next frame is drawn."""
    worker.submit(np.zeros(3), None)
    assert worker.busy
    with pytest.raises(RuntimeError, match="failed to draw"):
        worker.poll(30.0)
    assert not worker.busy
    assert worker.render(np.zeros(12), None).shape == (256, 256, 3)
