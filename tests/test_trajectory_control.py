"""The joint trajectory controller's maths (fourpin.trajectory_control) and the stop."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fourpin.kinematics import JOINT_NAMES, MAX_VELOCITY, Trajectory
from fourpin.trajectory_control import (
    MAX_START_DELAY,
    Code,
    GoalError,
    check_stamp,
    joint_order,
    playback,
    tolerances,
    violation,
)

NAMES = list(JOINT_NAMES)
NOW = np.zeros(6)


def _refused(code: Code, match: str, fn, *args):
    with pytest.raises(GoalError, match=match) as e:
        fn(*args)
    assert e.value.code == code
    return e.value


def test_joint_order_maps_any_order_and_refuses_other_sets():
    names = NAMES[::-1]
    np.testing.assert_array_equal(np.array(names)[joint_order(names)], NAMES)
    _refused(Code.INVALID_JOINTS, "repeats elbow_joint", joint_order,
             [*NAMES[:5], "elbow_joint"])
    _refused(Code.INVALID_JOINTS, "lacks wrist_3_joint", joint_order, NAMES[:5])
    _refused(Code.INVALID_JOINTS, "unknown gripper_joint", joint_order,
             [*NAMES, "gripper_joint"])


def test_stamps_too_old_or_too_far_ahead_are_refused():
    check_stamp(0.0, 600.0)
    check_stamp(599.0, 600.0)                     # late: played from its stamp
    check_stamp(-MAX_START_DELAY, 600.0)          # starts a little later
    _refused(Code.OLD_HEADER_TIMESTAMP, "601.0 s behind", check_stamp, 601.0, 600.0)
    e = _refused(Code.OLD_HEADER_TIMESTAMP, "100.0 s ahead", check_stamp, -100.0, 600.0)
    assert f"at most {MAX_START_DELAY:g} s" in str(e)


def test_a_late_trajectory_keeps_the_end_time_of_its_stamp():
    """Played from its stamp: the points already past go, the last one keeps its time."""
    times, pos = [1.0, 2.0], [[0.5] * 6, [1.0] * 6]
    t = playback(NAMES, times, pos, NOW, 0.3)                 # ends 1.7 s from now
    np.testing.assert_allclose(t.times, [0.0, 0.7, 1.7])
    np.testing.assert_allclose(t.positions[:, 0], [0.0, 0.5, 1.0])
    np.testing.assert_allclose(playback(NAMES, times, pos, NOW, 1.5).times, [0.0, 0.5])
    late = playback(NAMES, times, pos, NOW, 5.0)              # past its end: the driver's speed
    assert late.duration == pytest.approx(1.0 / MAX_VELOCITY)
    np.testing.assert_allclose(playback(NAMES, times, pos, NOW, -0.5).times, [0.0, 1.5, 2.5])
    reordered = playback(NAMES[::-1], times, [p[::-1] for p in pos], NOW)
    np.testing.assert_allclose(reordered.positions, playback(NAMES, times, pos, NOW).positions)


@pytest.mark.parametrize("times, positions, match", [
    ([], [], "points is empty"),
    ([1.0], [[0.1] * 5], r"points\[0\].positions has 5 values for 6 joints"),
    ([1.0, 2.0], [[0.1] * 6, [0.1, math.nan, 0, 0, 0, 0]], r"points\[1\].positions is not fin"),
    ([1.0, 1.0], [[0.1] * 6, [0.2] * 6], "increase strictly"),
    ([-1.0], [[0.1] * 6], "increase strictly"),
    ([0.1], [[1.0] * 6], r"speed limit.*shoulder_pan_joint moves 1.000 rad in 0.100 s"),
    ([10.0], [[7.0] * 6], "limits"),
])
def test_invalid_points_are_refused_naming_the_field(times, positions, match):
    _refused(Code.INVALID_GOAL, match, playback, NAMES, times, positions, NOW)


def test_tolerances_default_override_and_unchecked():
    tol = tolerances("goal_tolerance", ["elbow_joint", "wrist_1_joint", "wrist_2_joint"],
                     [0.05, 0.0, -1.0], 0.01)
    np.testing.assert_array_equal(tol, [0.01, 0.01, 0.05, 0.01, math.inf, 0.01])
    _refused(Code.INVALID_JOINTS, "goal_tolerance names unknown joint 'x'", tolerances,
             "goal_tolerance", ["x"], [0.1], 0.01)
    _refused(Code.INVALID_GOAL, "not finite", tolerances, "path_tolerance", ["elbow_joint"],
             [math.nan], 0.01)


def test_violation_names_the_worst_joint():
    tol = np.full(6, 0.01)
    assert violation(np.full(6, 0.009), tol) is None
    err = np.array([0.0, 0.02, -0.05, 0.0, 0.0, 0.0])
    assert violation(err, tol) == "elbow_joint is off by -0.0500 rad (tolerance 0.01 rad)"
    assert violation(err, np.array([1, 1, math.inf, 1, 1, 1])) is None


@pytest.mark.parametrize("v", [
    [1.0, -0.5, 0.2, 0.0, 0.0, 3.0],
    [4.0, 0.0, 0.0, 0.0, 0.0, 0.0],               # measured above the limit: capped
    [0.003, 0.0, 0.0, 0.0, 0.0, 0.0],             # nearly at rest
])
def test_the_stop_brakes_within_the_limit_to_rest(v):
    q, v, a = np.linspace(-1.0, 1.0, 6), np.asarray(v), 4.0
    stop = Trajectory.stopping(q, v, a)
    assert stop.velocity_ok(q)                    # the controller's own check accepts it
    np.testing.assert_allclose(stop.positions[0], q)      # from where the arm is
    dt = np.diff(stop.times)
    speeds = np.diff(stop.positions, axis=0) / dt[:, None]
    assert np.abs(speeds).max() <= min(np.abs(v).max(), MAX_VELOCITY) + 1e-9
    assert np.all(np.sign(speeds) * np.sign(v) >= 0)      # keeps its direction, no reversal
    assert np.all(np.abs(np.diff(speeds, axis=0)) / dt[1:, None] <= a + 1e-6)
    assert stop.duration == pytest.approx(min(np.abs(v).max(), MAX_VELOCITY) / a)
    np.testing.assert_array_equal(stop.velocity(stop.duration + 0.1), np.zeros(6))
    np.testing.assert_allclose(stop.sample(stop.duration + 1.0), stop.positions[-1])


def test_the_stop_at_rest_holds_where_the_arm_is():
    q = np.full(6, 0.3)
    stop = Trajectory.stopping(q, np.zeros(6), 4.0)
    assert stop.velocity_ok(q)
    np.testing.assert_array_equal(stop.positions, [q])
    assert stop.duration == 0.0


def test_velocity_is_the_segment_slope():
    t = Trajectory(np.array([0.0, 1.0, 3.0]), np.array([[0.0] * 6, [1.0] * 6, [0.0] * 6]))
    np.testing.assert_allclose(t.velocity(0.5), np.ones(6))
    np.testing.assert_allclose(t.velocity(2.0), -0.5 * np.ones(6))
    np.testing.assert_allclose(t.velocity(3.5), np.zeros(6))
