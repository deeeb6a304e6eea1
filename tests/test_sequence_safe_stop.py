"""The grasp sequence's safe stop and stall check on a scripted cell (no physics, no ROS).

The cell follows every trajectory to its end (or stops short, to play a stalled arm),
and records what the sequence asked of it.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from fourpin import config
from fourpin.forces import Certification, Push
from fourpin.frames import FLIP_X, translation
from fourpin.gripper import GripperParams, default_spec
from fourpin.kinematics import ArmModel, Trajectory
from fourpin.sequence import GraspSequence
from fourpin.vision.camera import CameraModel


class ScriptedCell:
    """A :class:`fourpin.sequence.Cell` whose arm reaches ``reach`` of each motion."""

    def __init__(self, holding: bool = False, reach: float = 1.0) -> None:
        """Arm at home; ``holding``: the object is in the pins (touch says so)."""
        self.arm = ArmModel.from_config()
        self.q = np.asarray(config.load("sim")["arm"]["home"], float)
        self.holding, self.reach = holding, reach
        self.calls: list[tuple[str, Any]] = []
        self._commanded: GripperParams | None = None

    def camera_model(self) -> CameraModel:
        return CameraModel.from_config()

    def follow(self, trajectory: Trajectory, settle: float) -> None:
        start, end = trajectory.positions[0], trajectory.positions[-1]
        self.q = start + self.reach * (end - start)
        self.calls.append(("follow", self.gripper_pose()[:3, 3].copy()))

    def arm_joints(self) -> np.ndarray:
        return self.q

    def gripper_pose(self) -> np.ndarray:
        return self.arm.gripper_pose(self.q)

    def command_gripper(self, params: GripperParams, max_effort: float | None = None) -> None:
        self._commanded = params
        self.calls.append(("gripper", params))

    def commanded(self) -> GripperParams:
        if self._commanded is None:
            raise ValueError("never commanded")
        return self._commanded

    def wait(self, seconds: float) -> None:
        self.calls.append(("wait", seconds))

    def camera_image(self) -> np.ndarray:
        raise AssertionError("not used here")

    def touch(self) -> tuple[tuple[bool, ...], np.ndarray, float, float]:
        return (self.holding,) * 4, np.zeros(3), 0.0, 0.05

    def push(self, push: Push, duration: float) -> tuple[float, float]:
        raise AssertionError("not used here")

    def certify(self, seed: Any) -> Certification:
        raise AssertionError("not used here")

    def stage(self, name: str) -> None:
        self.calls.append(("stage", name))

    def stop_arm(self) -> str:
        self.calls.append(("stop", None))
        return "arm stopped"


GRASP = GripperParams(0.03, 0.03, 0.06, 0.0)
FRAME = translation(0.45, 0.0, 0.04) @ FLIP_X   # {V} on the object's top face, z down


def _sequence(cell: ScriptedCell) -> GraspSequence:
    return GraspSequence(cell, lambda _rgb, _attempt: None)


def test_a_held_object_is_lowered_then_released_and_the_arm_backs_off() -> None:
    """After a lift: stop, down to where it was grasped, open, up to the pre-grasp pose."""
    cell = ScriptedCell(holding=True)
    seq = _sequence(cell)
    seq.execute(GRASP, (0.0, 0.0, 0.0), FRAME)
    grasp_z = seq.grasp_pose[2, 3]
    cell.calls.clear()
    said = seq.make_safe()
    kinds = [k for k, _ in cell.calls]
    assert kinds == ["stop", "follow", "gripper", "wait", "follow"], kinds
    lowered, retreated = cell.calls[1][1], cell.calls[4][1]
    g = config.load("sim")["grasp"]
    assert lowered[2] == pytest.approx(grasp_z, abs=1e-4)
    assert retreated[2] == pytest.approx(grasp_z + g["approach_height"], abs=1e-4)
    assert cell.calls[2][1].q == default_spec().ranges["q"][1]          # palms open
    assert said.startswith("arm stopped; object lowered ") and said.endswith(
        "gripper opened; retreated to the pre-grasp pose")


def test_nothing_in_the_hand_is_not_lowered() -> None:
    """No contact after the close: open and back off, no descent first."""
    cell = ScriptedCell(holding=False)
    seq = _sequence(cell)
    seq.execute(GRASP, (0.0, 0.0, 0.0), FRAME)
    cell.calls.clear()
    assert "lowered" not in seq.make_safe()
    assert [k for k, _ in cell.calls] == ["stop", "gripper", "wait", "follow"]


def test_a_trial_that_never_approached_only_stops_and_opens() -> None:
    """Failed before the approach (no grasp pose): the arm stops, the palms open, no motion."""
    cell = ScriptedCell()
    seq = _sequence(cell)
    cell.command_gripper(GRASP)
    cell.calls.clear()
    assert seq.make_safe() == "arm stopped; gripper opened"
    assert [k for k, _ in cell.calls] == ["stop", "gripper", "wait"]
    never = ScriptedCell()
    assert _sequence(never).make_safe() == "arm stopped"     # no command: palms as they are


def test_an_arm_stalled_short_of_the_pre_grasp_does_not_descend() -> None:
    """The arm gets only 90 % of the way to the pre-grasp pose: the trial fails there."""
    cell = ScriptedCell(reach=0.9)
    seq = _sequence(cell)
    with pytest.raises(ValueError, match="short of the pre-grasp"):
        seq.execute(GRASP, (0.0, 0.0, 0.0), FRAME)
    assert [k for k, _ in cell.calls].count("follow") == 1    # no straight descent
