"""The filmed cell keeps a third-person frame every 1/fps s of simulated time."""

from __future__ import annotations

import numpy as np
import pytest

from fourpin.gripper import GripperParams
from fourpin.sim.film import FilmedCell

pytestmark = pytest.mark.physics  # a filmed PyBullet cell


def test_frames_come_every_period_at_the_size_asked() -> None:
    cell = FilmedCell(10.0, (48, 32))
    try:
        cell.spawn_object("H", rng=np.random.default_rng(0))
        assert len(cell.frames) == 1                   # filming starts at the spawn
        cell.wait(1.0)
        assert len(cell.frames) == 11
        assert all(f.shape == (32, 48, 3) and f.dtype == np.uint8 for f in cell.frames)
        assert cell.frames[0].std() > 1                # a picture, not a blank
        cell.command_gripper(GripperParams(0.02, 0.02, 0.05, 0.0))
        cell.wait(0.5)                                 # the palms move: the picture changes
        assert not np.array_equal(cell.frames[-1], cell.frames[10])
        kept = len(cell.frames)
        cell.reset()                                   # no object: filming stops
        cell.wait(0.5)
        assert len(cell.frames) == kept
        cell.spawn_object("cube", rng=np.random.default_rng(1))
        cell.wait(0.2)
        assert len(cell.frames) == 3                   # a new film from the new spawn
    finally:
        cell.close()


def test_fps_must_be_positive() -> None:
    with pytest.raises(ValueError, match="fps"):
        FilmedCell(0.0, (48, 32))
