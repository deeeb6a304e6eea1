"""
The UR driver's ``scaled_joint_trajectory_controller`` on the simulated arm.

Follows ``scaled_joint_trajectory_controller/joint_trajectory`` (trajectory_msgs) and serves
``scaled_joint_trajectory_controller/follow_joint_trajectory``
(control_msgs/action/FollowJointTrajectory) as ros2_controllers' joint_trajectory_controller
does. Both take a trajectory through one conversion (:func:`trajectory_from_msg`, the core's
``fourpin.trajectory_control.playback``): the whole trajectory is checked before the arm
moves, and it plays from its header stamp (zero: now), a late one from where it should be
by then. Each plays at the cell's speed scaling. A goal:

- invalid: ABORTED at once with INVALID_JOINTS, INVALID_GOAL or OLD_HEADER_TIMESTAMP and an
  error_string naming the field; the arm is untouched;
- feedback (desired, actual, error) at every joint state sample;
- SUCCEEDED once every joint is within its goal tolerance after the trajectory's (scaled)
  end; not within ``goal_time_tolerance`` s of cell time after it: ABORTED
  GOAL_TOLERANCE_VIOLATED naming the worst joint, and the arm holds where it is;
- a path tolerance violated before the end: the arm stops, ABORTED PATH_TOLERANCE_VIOLATED;
- a new goal or a trajectory on the topic preempts it: ABORTED, saying so;
- cancelled: the arm stops for real (every joint brakes from its measured velocity within
  ``arm.max_acceleration``, config/sim.yaml), CANCELED once the measured joint speed is near
  0, the error_string stating the stop.

Everything here runs on the node's executor thread (pybullet is not thread safe): the
goal's execute coroutine awaits a Future that :meth:`TrajectoryController.update` completes
from sim_node's physics loop.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from builtin_interfaces.msg import Time
from fourpin_ros.conversions import CLOCK_MISMATCH, seconds
from rclpy.action import ActionServer, CancelResponse
from rclpy.action.server import ServerGoalHandle
from rclpy.callback_groups import CallbackGroup
from rclpy.node import Node
from rclpy.task import Future
from trajectory_msgs.msg import JointTrajectory

from control_msgs.action import FollowJointTrajectory
from fourpin.kinematics import JOINT_NAMES, Trajectory
from fourpin.sim.cell import GraspCell
from fourpin.trajectory_control import (
    STOPPED,
    Code,
    GoalError,
    check_stamp,
    playback,
    tolerances,
    violation,
)

PREFIX = 'scaled_joint_trajectory_controller/'


def trajectory_from_msg(msg: JointTrajectory, current: np.ndarray,
                        late: float = 0.0) -> Trajectory:
    """
    Convert a JointTrajectory (any joint order, positions only) to the trajectory played.

    The core's ``playback``: UR5e joint order, times from now, the arm's ``current``
    positions (6,) rad at t = 0, ``late`` s of the trajectory's time already past its
    stamp. GoalError (a ValueError with the action's error code) when it is invalid.
    """
    return playback(msg.joint_names, [seconds(p.time_from_start) for p in msg.points],
                    [p.positions for p in msg.points], current, late)


@dataclass
class _Goal:
    """A FollowJointTrajectory goal the arm is playing."""

    handle: ServerGoalHandle
    trajectory: Trajectory
    goal_tolerance: np.ndarray     # (6,) rad
    path_tolerance: np.ndarray     # (6,) rad, inf: not checked
    time_tolerance: float          # s of cell time after the end
    done: Future                   # (status method, Code, error_string)
    end: float | None = None       # cell time s when the trajectory's time passed its end
    # cancelled: cell times s when the stop began and by when the arm must be at rest
    stopping: tuple[float, float] | None = None


class TrajectoryController:
    """The arm's trajectory topic and FollowJointTrajectory action on ``node``."""

    def __init__(self, node: Node, cell: GraspCell, stamp: Callable[[], Time],
                 group: CallbackGroup) -> None:
        """
        Subscribe and serve on ``node`` (relative names); ``stamp()`` is the cell clock.

        ``group`` (reentrant) takes the action: its goals await their end.
        """
        self._node, self._cell, self._stamp = node, cell, stamp
        self._goal: _Goal | None = None
        node.create_subscription(JointTrajectory, PREFIX + 'joint_trajectory',
                                 self._on_trajectory, 10)
        self._server = ActionServer(node, FollowJointTrajectory,
                                    PREFIX + 'follow_joint_trajectory', self._execute,
                                    callback_group=group,
                                    cancel_callback=lambda _goal: CancelResponse.ACCEPT)

    def _plan(self, msg: JointTrajectory) -> Trajectory:
        """Check ``msg`` whole and return the trajectory to play now (GoalError)."""
        stamp = msg.header.stamp
        late = 0.0 if stamp.sec == 0 and stamp.nanosec == 0 else (
            seconds(self._stamp()) - seconds(stamp))
        check_stamp(late, CLOCK_MISMATCH)
        if late > 0.1:
            self._node.get_logger().info(f'joint trajectory arrived {late:.2f} s after its '
                                         'stamp: played from the stamp')
        # the trajectory's own time runs at the speed scaling since its stamp
        return trajectory_from_msg(msg, self._cell.arm_joints(),
                                   late * self._cell.speed_scaling)

    def _play(self, trajectory: Trajectory) -> Trajectory:
        return self._cell.follow_trajectory(JOINT_NAMES, trajectory.times, trajectory.positions)

    def _on_trajectory(self, msg: JointTrajectory) -> None:
        try:
            trajectory = self._plan(msg)
        except GoalError as e:
            self._node.get_logger().warn(f'rejected joint trajectory: {e}')
            return
        self._preempt(f'preempted by a trajectory on {PREFIX}joint_trajectory')
        self._play(trajectory)

    def _preempt(self, why: str) -> None:
        if self._goal is not None:
            self._finish(self._goal, 'abort', Code.INVALID_GOAL, why)

    async def _execute(self, handle: ServerGoalHandle) -> FollowJointTrajectory.Result:
        """Check the goal, play it, and await its end (completed by :meth:`update`)."""
        req = handle.request
        param = self._node.get_parameter
        try:
            trajectory = self._plan(req.trajectory)
            goal_tol = tolerances('goal_tolerance', [t.name for t in req.goal_tolerance],
                                  [t.position for t in req.goal_tolerance],
                                  param('goal_tolerance').value)
            path_tol = tolerances('path_tolerance', [t.name for t in req.path_tolerance],
                                  [t.position for t in req.path_tolerance], math.inf)
        except GoalError as e:
            self._node.get_logger().warn(f'aborted FollowJointTrajectory goal: {e}')
            handle.abort()
            return FollowJointTrajectory.Result(error_code=int(e.code), error_string=str(e))
        time_tol = seconds(req.goal_time_tolerance)
        self._preempt('preempted by a new goal')
        goal = _Goal(handle, self._play(trajectory), goal_tol, path_tol,
                     time_tol if time_tol > 0 else param('goal_time_tolerance').value,
                     Future(executor=self._node.executor))
        self._goal = goal
        status, code, text = await goal.done
        getattr(handle, status)()
        return FollowJointTrajectory.Result(error_code=int(code), error_string=text)

    def _finish(self, goal: _Goal, status: str, code: Code, text: str) -> None:
        """End ``goal``: ``status`` is the goal handle's method (succeed, abort, canceled)."""
        if self._goal is goal:
            self._goal = None
        if not goal.done.done():
            goal.done.set_result((status, code, text))

    def update(self) -> None:
        """Supervise the running goal at a joint state sample: feedback, its end, a cancel."""
        goal = self._goal
        if goal is None:
            return
        cell, now = self._cell, self._cell.time
        q, v = cell.arm_joints(), cell.arm.joint_velocities()
        speed = float(np.abs(v).max())
        if goal.stopping is not None:
            began, deadline = goal.stopping
            if speed <= STOPPED or now > deadline:
                self._finish(goal, 'canceled', Code.SUCCESSFUL, (
                    f'canceled: the arm stopped in {now - began:.2f} s' if speed <= STOPPED
                    else f'canceled: the arm still moves {now - began:.2f} s after the stop')
                    + f' at {np.array2string(q, precision=4)} rad, measured joint speed '
                    f'{speed:.4f} rad/s')
            return
        ref = cell.arm_reference()
        if ref.trajectory is not goal.trajectory:
            self._finish(goal, 'abort', Code.INVALID_GOAL,
                         'the arm was reset (sim/spawn_object reset_robot)')
            return
        if goal.handle.is_cancel_requested:
            stop = self._stop_arm()
            goal.stopping = now, now + stop.duration + goal.time_tolerance
            return
        self._feedback(goal, ref.positions, ref.velocities, q, v)
        if not ref.done:
            off = violation(ref.positions - q, goal.path_tolerance)
            if off is not None:
                self._stop_arm()
                self._finish(goal, 'abort', Code.PATH_TOLERANCE_VIOLATED,
                             f'path tolerance violated: {off}; the arm stopped')
            return
        if goal.end is None:
            goal.end = now
        off = violation(goal.trajectory.positions[-1] - q, goal.goal_tolerance)
        if off is None:
            self._finish(goal, 'succeed', Code.SUCCESSFUL,
                         f'reached the goal {now - goal.end:.2f} s after the trajectory\'s end')
        elif now - goal.end > goal.time_tolerance:
            self._stop_arm()   # hold where it is
            self._finish(goal, 'abort', Code.GOAL_TOLERANCE_VIOLATED,
                         f'goal tolerance violated {goal.time_tolerance:g} s after the '
                         f'trajectory\'s end: {off}')

    def _stop_arm(self) -> Trajectory:
        return self._cell.brake(float(self._cell.cfg['arm']['max_acceleration']))

    def _feedback(self, goal: _Goal, desired: np.ndarray, desired_v: np.ndarray,
                  q: np.ndarray, v: np.ndarray) -> None:
        fb = FollowJointTrajectory.Feedback(joint_names=list(JOINT_NAMES))
        fb.header.stamp = self._stamp()
        fb.desired.positions, fb.desired.velocities = desired.tolist(), desired_v.tolist()
        fb.actual.positions, fb.actual.velocities = q.tolist(), v.tolist()
        fb.error.positions = (desired - q).tolist()
        fb.error.velocities = (desired_v - v).tolist()
        goal.handle.publish_feedback(fb)

    def destroy(self) -> None:
        """Destroy the action server (before the node)."""
        self._server.destroy()
