"""The grasp sequence on a scripted in-memory cell (no physics, no ROS).

The cell follows every trajectory to its end (or stops short, to play a stalled arm),
renders a square object where it lies, and answers the touches, pushes and the
certification from a script, so every branch of :meth:`GraspSequence.trial` and the safe
stop run in milliseconds.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pytest

from fourpin import config
from fourpin.forces import Certification, Push, PushOutcome
from fourpin.frames import FLIP_X, translation
from fourpin.gripper import GripperParams, default_spec
from fourpin.kinematics import ArmModel, Trajectory
from fourpin.sequence import STAGES, GraspSequence, Plan, Trial
from fourpin.vision.camera import CameraModel

TOP = float(config.load("objects")["height"])            # the object's top face, m
AREA = config.load("sim")["objects"]["spawn_area"]
OBJECT_XY = np.array([np.mean(AREA["x"]), np.mean(AREA["y"])])   # where the object lies
SQUARE = 0.015 * np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]])  # 30 mm
CAMERA = CameraModel.from_config().resize(128)           # small images: fast renders
HELD, MOVED = (0.0005, 0.001), (0.01, 0.0)              # (m, rad) under / over the limits


@dataclass
class Script:
    """What the scripted cell answers. ``contacts``: pins touching after each close (the
    last one repeats); ``lifts``: the object rises with the gripper; ``slips``: it moves
    1 cm in {G} during the lift; ``pushes``: the object's motion under each push, in
    order; ``visible``: the camera sees the object."""

    contacts: Sequence[tuple[bool, ...]] = ((True,) * 4,)
    lifts: bool = True
    slips: bool = False
    pushes: Sequence[tuple[float, float]] = ()
    visible: bool = True
    certification: Certification = field(default_factory=lambda: CERTIFIED)


CERTIFIED = Certification(True, True, (True,) * 4, (0.0, 0.0),
                          (PushOutcome((5.0, 0.0), (0.0, 0.0), 1e-4, 1e-3, True),
                           PushOutcome((0.0, 5.0), (0.01, 0.0), 2e-4, 2e-3, True)))


class ScriptedCell:
    """A :class:`fourpin.sequence.Cell` whose arm reaches ``reach`` of each motion."""

    def __init__(self, holding: bool = False, reach: float = 1.0,
                 script: Script | None = None) -> None:
        """Arm at home; ``holding``: the object is in the pins (touch says so, when no
        ``script`` is given); ``script``: the answers of a whole trial."""
        self.arm = ArmModel.from_config()
        self.q = np.asarray(config.load("sim")["arm"]["home"], float)
        self.holding, self.reach = holding, reach
        self.script = script
        self.calls: list[tuple[str, Any]] = []
        self._commanded: GripperParams | None = None
        self.closes = 0                       # closes so far (stage "close")
        self.close_z = 0.0                    # gripper height at the last close, m

    def camera_model(self) -> CameraModel:
        return CAMERA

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
        """The square at OBJECT_XY seen from the camera at the origin of {G}."""
        assert self.script is not None, "no script: no camera"
        corners = np.c_[SQUARE + OBJECT_XY, np.full(4, TOP), np.ones(4)]
        in_g = (np.linalg.inv(self.gripper_pose()) @ corners.T).T[:, :3]
        if not self.script.visible:
            in_g[:, :2] += 10.0                          # far outside the view: no object
        # render_polygon draws on the plane z_G = view_distance: scale to the real depth
        return CAMERA.render_polygon(in_g[:, :2] * CAMERA.view_distance / in_g[:, 2:])

    def touch(self) -> tuple[tuple[bool, ...], np.ndarray, float, float]:
        if self.script is None:
            return (self.holding,) * 4, np.zeros(3), 0.0, 0.05
        s = self.script
        contacts = tuple(s.contacts[min(self.closes, len(s.contacts)) - 1])
        up = self.gripper_pose()[2, 3] - self.close_z      # how far the gripper rose
        z = TOP / 2 + (up if s.lifts and any(contacts) else 0.0)
        pose = np.array([0.01 if s.slips and up > 0.05 else 0.0, 0.0, 0.0])
        return contacts, pose, float(z), 0.03

    def push(self, push: Push, duration: float) -> tuple[float, float]:
        assert self.script is not None, "no script: no pushes"
        k = sum(kind == "push" for kind, _ in self.calls)
        self.calls.append(("push", float(np.linalg.norm(push.force))))
        return self.script.pushes[k]

    def certify(self, seed: Any) -> Certification:
        assert self.script is not None, "no script: no certification"
        self.calls.append(("certify", tuple(seed)))
        return self.script.certification

    def stage(self, name: str) -> None:
        self.calls.append(("stage", name))
        if name == "close":
            self.closes += 1
            self.close_z = float(self.gripper_pose()[2, 3])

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


def test_an_emptied_cell_is_opened_and_backed_off_without_a_descent() -> None:
    """The object was removed after the approach (touch: no object): nothing to lower."""
    cell = ScriptedCell(holding=True)
    seq = _sequence(cell)
    seq.execute(GRASP, (0.0, 0.0, 0.0), FRAME)
    seq.move(translation(0, 0, 0.05) @ seq.grasp_pose, straight=True)   # 5 cm up

    def no_object() -> None:
        raise ValueError("no object in the cell")
    cell.touch = no_object
    cell.calls.clear()
    assert "lowered" not in seq.make_safe()
    assert [k for k, _ in cell.calls] == ["stop", "gripper", "wait", "follow"]


def test_an_arm_stalled_short_of_the_pre_grasp_does_not_descend() -> None:
    """The arm gets only 90 % of the way to the pre-grasp pose: the trial fails there."""
    cell = ScriptedCell(reach=0.9)
    seq = _sequence(cell)
    with pytest.raises(ValueError, match="short of the pre-grasp"):
        seq.execute(GRASP, (0.0, 0.0, 0.0), FRAME)
    assert [k for k, _ in cell.calls].count("follow") == 1    # no straight descent


# -- every branch of GraspSequence.trial --------------------------------------------------
MISS = (True, True, True, False)                         # a close that misses pin f4
PLANNED = ("locate", "view", "plan", "approach", "close")
AFTER = ("lift", "hold", "push", "certify")


def _planner(params: GripperParams | None = GRASP,
             pose: tuple[float, float, float] = (0.0, 0.0, 0.0)):
    """A method that plans ``params`` at ``pose`` of the view frame in {G} (None: finds
    nothing); attempt k takes (k + 1) * 10 ms. It checks that it is shown the object."""
    def plan(rgb: np.ndarray, attempt: int):
        assert rgb.shape == (CAMERA.height, CAMERA.width, 3)
        assert (rgb != rgb[0, 0]).any(axis=2).sum() > 100     # the square is in view
        if params is None:
            return None
        return Plan(params=params, pose=pose, planning_time_s=0.01 * (attempt + 1),
                    source="planner", depth=0.002)
    return plan


def _trial(script: Script, params: GripperParams | None = GRASP, attempts: int = 1,
           beyond: tuple[float, ...] = (), pose: tuple[float, float, float] = (0.0, 0.0, 0.0)
           ) -> tuple[Trial, ScriptedCell]:
    cell = ScriptedCell(script=script)
    seq = GraspSequence(cell, _planner(params, pose), attempts=attempts)
    return seq.trial(3, 1, 7, 5.0, beyond), cell


def _stages(cell: ScriptedCell) -> tuple[str, ...]:
    return tuple(v for k, v in cell.calls if k == "stage")


def _pushes(cell: ScriptedCell) -> list[float]:
    return [v for k, v in cell.calls if k == "push"]


def _flags(t: Trial) -> dict[str, Any]:
    return {"planned": t.planned, "grasped": t.grasped, "held": t.held,
            "held_5n": t.held_5n, "held_any": t.held_any, "held_5n_any": t.held_5n_any,
            "certified": t.certified}


FLAGS = ("planned", "grasped", "held", "held_5n", "held_any", "held_5n_any", "certified")


def _expect(*true: str) -> dict[str, bool]:
    assert set(true) <= set(FLAGS), true
    return {name: name in true for name in FLAGS}


@pytest.mark.parametrize("script, failure, flags, stages, pushes", [
    # four pins, lifted and held: still, under 5 N, certified
    (Script(pushes=(HELD, HELD)), "", _expect(*FLAGS), PLANNED + AFTER, [0.0, 5.0]),
    # four pins, but the object moves without force: no push, no certification
    (Script(pushes=(MOVED,)), "hold", _expect("planned", "grasped"),
     PLANNED + ("lift", "hold"), [0.0]),
    # four pins, held still, moved by 5 N: certified all the same (held_any)
    (Script(pushes=(HELD, MOVED)), "disturbance",
     _expect("planned", "grasped", "held", "held_any", "certified"), PLANNED + AFTER,
     [0.0, 5.0]),
    # four pins, the object stays on the table
    (Script(lifts=False), "lift", _expect("planned"), PLANNED + ("lift", "hold"), []),
    # four pins, the object slips 1 cm in the hand during the lift
    (Script(slips=True), "slip", _expect("planned"), PLANNED + ("lift", "hold"), []),
    # three pins, in the hand, held still and under 5 N: the paper's criterion
    (Script(contacts=(MISS,), pushes=(HELD, HELD)), "contacts",
     _expect("planned", "held_any", "held_5n_any", "certified"), PLANNED + AFTER,
     [0.0, 5.0]),
    # three pins, in the hand, held still, not under 5 N
    (Script(contacts=(MISS,), pushes=(HELD, MOVED)), "contacts",
     _expect("planned", "held_any", "certified"), PLANNED + AFTER, [0.0, 5.0]),
    # three pins, in the hand, moves without force: no 5 N push, no certification
    (Script(contacts=(MISS,), pushes=(MOVED,)), "contacts", _expect("planned"),
     PLANNED + ("lift", "hold"), [0.0]),
    # three pins, not lifted: not in the hand, so not pushed at all
    (Script(contacts=(MISS,), lifts=False), "contacts", _expect("planned"),
     PLANNED + ("lift", "hold"), []),
], ids=["held-certified", "moved-without-force", "moved-by-5N", "not-lifted", "slipped",
        "3-pins-held", "3-pins-moved-by-5N", "3-pins-moved-without-force", "3-pins-not-lifted"])
def test_each_outcome_of_a_trial(script: Script, failure: str, flags: dict[str, bool],
                                 stages: tuple[str, ...], pushes: list[float]) -> None:
    t, cell = _trial(script)
    assert (t.failure, _flags(t)) == (failure, flags), t.message
    assert _stages(cell) == stages
    assert _pushes(cell) == pushes
    assert len(t.drift) == len(pushes) and t.drift == tuple(script.pushes[:len(pushes)])
    assert (t.object, t.trial, t.attempts, t.source, t.depth) == (3, 1, 1, "planner", 0.002)
    assert t.planning_time_s == pytest.approx(0.01)
    assert t.contacts == tuple(script.contacts[0]) and len(t.params) == 4
    assert t.params[2] == 0.03                              # q as measured, not as planned
    certified = ("certify", (7, 3, 1, 2)) in cell.calls     # seeded from the trial
    assert certified == ("certify" in stages) == bool(t.certify_drift)
    assert t.reached_closure == certified
    assert (failure == "") == (t.message == "grasped and lifted")


def test_beyond_forces_stop_at_the_first_that_moves_the_object() -> None:
    """Held under 5 N and 7 N, moved by 10 N: 20 N is not tried, and counts as not held."""
    t, cell = _trial(Script(pushes=(HELD, HELD, HELD, MOVED)), beyond=(7.0, 10.0, 20.0))
    assert t.failure == "" and t.held_5n and t.certified
    assert t.held_beyond == (True, False, False)
    assert _pushes(cell) == [0.0, 5.0, 7.0, 10.0]
    assert _stages(cell)[-1] == "certify"                   # the beyond pushes come after it
    assert len(t.drift) == 4


def test_a_failed_trial_holds_no_beyond_force() -> None:
    t, _ = _trial(Script(pushes=(HELD, MOVED)), beyond=(7.0, 10.0))
    assert t.failure == "disturbance" and t.held_beyond == (False, False)


@pytest.mark.parametrize("script, params, pose, failure, stages, planned, says", [
    (Script(visible=False), GRASP, (0, 0, 0), "vision", ("locate",), False,
     "no object"),                                                 # nothing in the image
    (Script(), None, (0, 0, 0), "no_grasp", ("locate", "view", "plan"), False,
     "no form-closure grasp"),                                     # the method fails
    # a grasp the gripper cannot make, or the arm cannot reach: refused before any motion
    (Script(), GripperParams(0.09, 0.03, 0.06, 0.0), (0, 0, 0), "execute",
     ("locate", "view", "plan"), True, "parameter p1"),
    (Script(), GRASP, (2.0, 0.0, 0.0), "execute", ("locate", "view", "plan"), True,
     "out of the UR5e's reach"),
], ids=["nothing-seen", "no-grasp", "out-of-range", "out-of-reach"])
def test_a_trial_that_never_closes(script: Script, params: GripperParams | None,
                                   pose: tuple[float, float, float], failure: str,
                                   stages: tuple[str, ...], planned: bool, says: str) -> None:
    t, cell = _trial(script, params, pose=pose)
    assert t.failure == failure and t.planned == planned and not t.grasped
    assert _stages(cell) == stages and not _pushes(cell)
    assert t.params == () and t.contacts == ()               # no close was made
    assert (t.attempts, t.held_beyond) == (1, ())
    assert np.isnan(t.planning_time_s) != planned
    assert says in t.message


def test_a_sequence_makes_at_least_one_close() -> None:
    with pytest.raises(ValueError, match="attempts must be >= 1, got 0"):
        GraspSequence(ScriptedCell(), _planner(), attempts=0)


def test_a_close_that_misses_a_pin_is_regrasped() -> None:
    """attempts=2: the first close (three pins) is released without a lift, the second
    (four pins) goes on to the lift; the planning time is the mean of both attempts."""
    t, cell = _trial(Script(contacts=(MISS, (True,) * 4), pushes=(HELD, HELD)), attempts=2)
    assert t.failure == "" and t.attempts == 2 and t.certified
    assert _stages(cell) == PLANNED + PLANNED + AFTER
    assert t.planning_time_s == pytest.approx(0.015)
    assert t.contacts == (True,) * 4                          # the last close's
    # between the closes: the palms open where they are, then {G} backs straight up
    first, second = [i for i, c in enumerate(cell.calls) if c == ("stage", "close")]
    between = [k for k, _ in cell.calls[first:second]]
    assert between[:4] == ["stage", "gripper", "wait", "gripper"]
    assert cell.calls[first + 3][1].q == default_spec().ranges["q"][1]


def test_every_close_missing_a_pin_ends_with_a_lift_on_the_last() -> None:
    t, cell = _trial(Script(contacts=(MISS,), pushes=(HELD, HELD)), attempts=2)
    assert t.failure == "contacts" and t.attempts == 2 and t.held_5n_any and not t.held
    assert _stages(cell) == PLANNED + PLANNED + AFTER
    assert t.planning_time_s == pytest.approx(0.015)


def test_the_trial_enters_the_stages_in_order() -> None:
    _, cell = _trial(Script(pushes=(HELD, HELD)))
    assert _stages(cell) == STAGES
