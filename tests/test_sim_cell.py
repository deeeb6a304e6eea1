"""The grasping cell: joint state, trajectories, gripper commands, and the grasp sequence
(``fourpin.sequence``) run on it: a full physical grasp, pushes, certification."""

from __future__ import annotations

from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context

import numpy as np
import pytest

from fourpin import kinematics, shapes
from fourpin.forces import Push
from fourpin.frames import FLIP_X, translation
from fourpin.gripper import GripperParams
from fourpin.planner import plan
from fourpin.sequence import GraspSequence
from fourpin.sim.cell import JOINT_NAMES, GraspCell
from fourpin.sim.objects import frame_pose

pytestmark = pytest.mark.physics  # the PyBullet cell


@pytest.fixture(scope="module")
def cell():
    c = GraspCell()
    yield c
    c.close()


@pytest.fixture(scope="module")
def seq(cell):
    return GraspSequence(cell, plan=lambda _rgb, _attempt: None)


def _truth(cell):
    """The spawned object's frame in {W}: grasps planned on its true outline."""
    return frame_pose(cell.world, cell.object)


def test_joint_state_order_is_the_contracts(cell):
    js = cell.joint_state()
    assert js.names[:6] == kinematics.JOINT_NAMES == (
        "shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint",
        "wrist_2_joint", "wrist_3_joint")
    assert js.names == JOINT_NAMES
    assert js.positions.shape == js.velocities.shape == js.efforts.shape == (len(JOINT_NAMES),)


def test_follow_trajectory_reaches_its_last_point(cell):
    cell.reset()
    q0 = cell.arm.joint_positions()
    goal = q0 + np.array([0.2, -0.1, 0.15, 0.1, -0.2, 0.3])
    names = list(reversed(kinematics.JOINT_NAMES))  # any order, as in a JointTrajectory
    cell.follow_trajectory(names, np.array([0.5, 1.0]),
                           np.array([((q0 + goal) / 2)[::-1], goal[::-1]]))
    cell.step(cell.world.steps_for(1.5))
    np.testing.assert_allclose(cell.arm.joint_positions(), goal, atol=2e-3)


def test_follow_trajectory_rejects_bad_input(cell):
    cell.reset()
    q0 = cell.arm.joint_positions()
    with pytest.raises(ValueError, match="six UR5e joints"):
        cell.follow_trajectory(["elbow_joint"], np.array([1.0]), np.array([[0.0]]))
    with pytest.raises(ValueError, match="speed"):  # 1 rad in 0.1 s
        cell.follow_trajectory(kinematics.JOINT_NAMES, np.array([0.1]), (q0 + 1.0)[None])


def _time_to_reach(cell, goal, duration):
    """Simulated s until the arm is within 1e-3 rad of ``goal`` on a move of ``duration`` s."""
    q0 = cell.arm.joint_positions()
    cell.follow_trajectory(kinematics.JOINT_NAMES, np.array([0.0, duration]),
                           np.stack([q0, goal]))
    t0 = cell.time
    while np.abs(cell.arm.joint_positions() - goal).max() > 1e-3:
        assert cell.time - t0 < 4 * duration, "the arm did not get there"
        cell.step()
    return cell.time - t0


def test_speed_scaling_plays_trajectories_slower(cell):
    """At 0.5 (the UR speed slider) a move takes twice as long; the default is 1."""
    cell.reset()
    assert cell.speed_scaling == 1.0
    goal = cell.arm.joint_positions() + np.array([0.4, -0.2, 0.2, 0.0, 0.0, 0.3])
    full = _time_to_reach(cell, goal, 0.5)
    cell.reset()
    cell.set_speed_scaling(0.5)
    try:
        half = _time_to_reach(cell, goal, 0.5)
        ref = cell.arm_reference()
        assert ref.done and ref.trajectory is not None
    finally:
        cell.set_speed_scaling(1.0)
    assert half == pytest.approx(2 * full, abs=0.02)
    with pytest.raises(ValueError, match="speed scaling"):
        cell.set_speed_scaling(0.0)


def test_speed_scaling_changed_mid_motion_goes_on_from_there(cell):
    """The running trajectory keeps its place: its time runs slower from the change on."""
    cell.reset()
    q0 = cell.arm.joint_positions()
    goal = q0 + 0.4
    cell.follow_trajectory(kinematics.JOINT_NAMES, np.array([0.0, 1.0]), np.stack([q0, goal]))
    cell.wait(0.5)
    before = cell.arm_reference()
    cell.set_speed_scaling(0.25)
    try:
        np.testing.assert_allclose(cell.arm_reference().positions, before.positions)
        np.testing.assert_allclose(cell.arm_reference().velocities, 0.25 * before.velocities)
        cell.wait(1.0)                            # 0.25 s of the trajectory's time
        np.testing.assert_allclose(cell.arm_reference().positions, q0 + 0.4 * 0.75, atol=1e-6)
    finally:
        cell.set_speed_scaling(1.0)


def test_brake_stops_the_measured_motion_at_rest(cell):
    """A cancel's stop: from full motion to rest within the acceleration limit's time."""
    cell.reset()
    q0 = cell.arm.joint_positions()
    goal = q0 + np.array([1.0, 0.5, 0.0, 0.0, 0.0, 0.0])
    cell.follow_trajectory(kinematics.JOINT_NAMES, np.array([0.0, 1.0]), np.stack([q0, goal]))
    cell.wait(0.5)
    v = cell.arm.joint_velocities()
    assert np.abs(v).max() > 0.9
    stop = cell.brake(4.0)
    assert stop.velocity_ok(cell.arm.joint_positions())
    assert stop.duration == pytest.approx(np.abs(v).max() / 4.0)
    cell.wait(stop.duration + 0.02)
    assert np.abs(cell.arm.joint_velocities()).max() < 0.01
    np.testing.assert_allclose(cell.arm.joint_positions(), stop.positions[-1], atol=1e-4)


def test_gripper_command_is_reached_and_validated(cell):
    cell.reset()
    cell.command_gripper(GripperParams(0.03, 0.05, 0.06, -0.01))
    cell.step(cell.world.steps_for(1.5))
    np.testing.assert_allclose(cell.gripper.params().as_array(), [0.03, 0.05, 0.06, -0.01],
                               atol=2e-4)
    with pytest.raises(ValueError, match="q"):
        cell.command_gripper(GripperParams(0.03, 0.05, 0.5, 0.0))


def test_move_places_the_gripper_within_1mm(cell, seq):
    cell.reset()
    goal = translation(0.5, 0.05, 0.3) @ FLIP_X
    assert seq.move(goal) < 1e-3
    np.testing.assert_allclose(cell.gripper_pose()[:3, :3], FLIP_X[:3, :3], atol=1e-3)  # down
    assert seq.move(translation(0, 0, 0.05) @ goal, straight=True) < 1e-3


def test_camera_sees_the_object_under_it(cell, seq):
    cell.reset()
    cell.spawn_object("cross", (0.5, 0.05, 0.3))
    img, frame = seq.view(0.5, 0.05)
    np.testing.assert_allclose(frame[:3, 3], [0.5, 0.05, seq.top], atol=1e-3)  # the top face
    x, y = seq.locate()      # from the search view: the cross's centroid is its origin
    assert np.hypot(x - 0.5, y - 0.05) < 2e-3
    assert img.shape == (256, 256, 3)
    dark = img[..., 0] < 128
    ys, xs = np.nonzero(dark)
    assert 0.05 < dark.mean() < 0.5
    assert abs(xs.mean() - 127.5) < 3 and abs(ys.mean() - 127.5) < 3
    assert cell.camera_image(size=64).shape == (64, 64, 3)


def test_planned_grasp_is_executed_by_the_motors(cell, seq):
    cell.reset()
    poly = shapes.get("cube")
    g = plan(poly)
    cell.spawn_object(poly, (0.47, -0.04, 0.9))
    start = _truth(cell)
    out = seq.execute(g.params, g.pose, start, max_effort=15.0)
    assert out.success, out.message
    # each centre motor pushes at its force limit against the object
    np.testing.assert_allclose(cell.gripper.joint_efforts()[:2], [-15.0, -15.0], atol=0.5)
    assert all(out.contacts) and out.lifted and out.in_hand
    # the object was closed on where it was planned (or at the palm-swapped twin pose)
    assert min(np.hypot(*(np.subtract(out.pose_in_gripper[:2], p[:2])))
               for p in (g.pose, (-g.pose[0], -g.pose[1]))) < 2e-3
    # the object was lifted by the gripper from where it stood, not put there
    end = frame_pose(cell.world, cell.object)
    assert end[2, 3] - start[2, 3] == pytest.approx(cell.cfg["grasp"]["lift_height"], abs=5e-3)
    assert np.hypot(*(end[:2, 3] - start[:2, 3])) < 5e-3
    moved = cell.push(Push(np.array([5.0, 0.0, 0.0]), np.zeros(3)), 1.0)
    assert moved[0] < 2e-3 and moved[1] < np.radians(2)
    held_at = cell.object_pose_in_gripper()
    c = cell.certify((0, 0, 0, 2))
    assert c.certified and c.form_closure, c
    np.testing.assert_allclose(cell.object_pose_in_gripper(), held_at, atol=1e-9)  # untouched
    with ProcessPoolExecutor(1, mp_context=get_context("spawn")) as worker:   # as sim_node
        assert worker.submit(cell.certification((0, 0, 0, 2))).result() == c   # runs it


def test_a_push_runs_one_physics_step_at_a_time(cell):
    """push_steps: one step per next() (a host keeps the world moving between them), the
    arm following its trajectory meanwhile; its value is push()'s motion."""
    cell.reset()
    cell.spawn_object("cube", (0.45, 0.05, 0.3))
    q0 = cell.arm.joint_positions()
    cell.follow_trajectory(kinematics.JOINT_NAMES, np.array([0.0, 1.0]),
                           np.stack([q0, q0 + 0.1]))
    steps = cell.push_steps(Push(np.array([5.0, 0.0, 0.0]), np.zeros(3)), 0.2)
    times, joints = [], []
    while True:
        try:
            next(steps)
        except StopIteration as end:
            moved = end.value
            break
        times.append(cell.time)
        joints.append(cell.arm.joint_positions()[0])
    dt = cell.world.time_step
    settle = cell.world.steps_for(float(cell.cfg["disturbance"]["settle_time"]))
    assert len(times) == cell.world.steps_for(0.2) + settle
    np.testing.assert_allclose(np.diff(times), dt)
    assert joints[-1] - joints[0] > 0.05               # the arm moved on during the push
    assert moved[0] > 1e-3                             # the cube slid along the table
    with pytest.raises(ValueError, match="no object"):
        cell.reset()
        cell.push_steps(Push(np.zeros(3), np.zeros(3)), 0.1)


def test_a_certification_in_another_process_gives_the_same_verdict(cell):
    """certification(seed)() in a worker process (its own rig), the cell stepping
    meanwhile, is certify() here."""
    cell.reset()
    cell.spawn_object("cube", (0.47, -0.04, 0.0))
    job = cell.certification(5)
    here = cell.certify(5)
    with ProcessPoolExecutor(1, mp_context=get_context("spawn")) as worker:
        there = worker.submit(job)
        while not there.done():
            cell.step(5)
        assert there.result() == here


def test_a_friction_grasp_on_parallel_edges_is_lifted_but_not_certified(cell, seq):
    """Negative control in the cell: two pins on each of two parallel edges of the cube."""
    cell.reset()
    cell.spawn_object("cube", (0.47, -0.04, 0.0))
    out = seq.execute(GripperParams(0.02, 0.02, 0.046, 0.0), (0.0, 0.0, 0.0), _truth(cell))
    assert out.success and all(out.contacts), out.message   # four pins, lifted, held
    c = cell.certify(0)
    assert not c.certified and not c.form_closure


def _grasp_beside_the_cube(cell, seq, **kwargs):
    """Spawn the cube, close the gripper 0.14 m beside it: (outcome, the cube's spawn pose)."""
    cell.reset()
    cell.spawn_object("cube", (0.42, 0.1, 0.0))
    start = _truth(cell)
    frame = translation(0.52, -0.1, 0.04) @ FLIP_X
    return seq.execute(GripperParams(0.02, 0.02, 0.046, 0.0), (0.0, 0.0, 0.0), frame,
                       **kwargs), start


def test_grasp_of_nothing_fails_cleanly(cell, seq):
    out, _ = _grasp_beside_the_cube(cell, seq)
    assert not out.success and not any(out.contacts) and not out.lifted and not out.in_hand


def test_a_missed_close_is_released_without_a_lift(cell, seq):
    out, start = _grasp_beside_the_cube(cell, seq, lift_failed=False)
    assert not out.success and not out.lifted and "not lifted" in out.message
    closed_at = cell.gripper_pose()
    assert cell.gripper.params().q < 0.02                 # the palms closed on nothing
    seq.release()
    assert cell.gripper.params().q == pytest.approx(cell.spec.ranges["q"][1], abs=1e-3)
    up = cell.gripper_pose()[:3, 3] - closed_at[:3, 3]
    np.testing.assert_allclose(up, [0.0, 0.0, cell.cfg["grasp"]["approach_height"]], atol=2e-3)
    np.testing.assert_allclose(frame_pose(cell.world, cell.object), start, atol=1e-4)


def test_a_trial_runs_every_stage_and_certifies_the_planners_grasp(cell, monkeypatch):
    """The whole sequence on the cell: stages in order, the planner's cube grasp certified."""
    from fourpin.methods import GraspMethod

    stages = []
    monkeypatch.setattr(cell, "stage", stages.append)
    cell.reset()
    cell.spawn_object("cube", (0.47, -0.04, 0.4))
    t = GraspSequence(cell, GraspMethod("planner", camera=cell.camera_model())).trial(
        0, 0, 0, 5.0)
    assert t.held and t.held_5n and t.certified and t.reached_closure, t.message
    assert t.failure == "" and all(t.contacts) and t.source == "planner"
    assert len(t.drift) == 2 and len(t.certify_drift) == 2      # hold, 5 N; two pushes
    assert stages == ["locate", "view", "plan", "approach", "close", "lift", "hold", "push",
                      "certify"]
