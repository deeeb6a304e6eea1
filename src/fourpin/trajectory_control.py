"""The UR driver's joint trajectory controller without ROS or an engine: what a trajectory
must be before the arm moves, how it plays from its header stamp, and the tolerances its
end is judged by (ros2_controllers' joint_trajectory_controller, as the UR driver's
``scaled_joint_trajectory_controller`` runs it).

sim_node's FollowJointTrajectory action and its JointTrajectory topic both convert a
message with :func:`playback`; a refusal is a :class:`GoalError` whose ``code`` is the
action result's error code (:class:`Code`, control_msgs' names and values). Joint order is
``kinematics.JOINT_NAMES``; rad, rad/s, s.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from enum import IntEnum

import numpy as np

from fourpin.kinematics import JOINT_NAMES, MAX_VELOCITY, Trajectory

MAX_START_DELAY = 5.0  # s: a trajectory stamped to start later than this is refused
STOPPED = 0.01  # rad/s: a joint at most this fast is at rest (a cancelled goal's end)


class Code(IntEnum):
    """control_msgs/action/FollowJointTrajectory result error codes (same names, values)."""

    SUCCESSFUL = 0
    INVALID_GOAL = -1
    INVALID_JOINTS = -2
    OLD_HEADER_TIMESTAMP = -3
    PATH_TOLERANCE_VIOLATED = -4
    GOAL_TOLERANCE_VIOLATED = -5


class GoalError(ValueError):
    """A trajectory refused before anything moved; ``code`` (:class:`Code`) says why."""

    def __init__(self, code: Code, message: str) -> None:
        """Keep the code beside the message (which names the field and its values)."""
        super().__init__(message)
        self.code = code


def _brief(values: np.ndarray) -> str:
    return np.array2string(np.asarray(values, float), precision=3, threshold=8,
                           suppress_small=True)


def joint_order(names: Sequence[str]) -> np.ndarray:
    """Indices (6,) that put values given for ``names`` in ``JOINT_NAMES`` order.

    GoalError INVALID_JOINTS unless ``names`` are the six UR5e joints, each once.
    """
    names = list(names)
    repeated = sorted({n for n in names if names.count(n) > 1})
    if repeated:
        raise GoalError(Code.INVALID_JOINTS, f"joint_names repeats {', '.join(repeated)}")
    unknown = [n for n in names if n not in JOINT_NAMES]
    missing = [n for n in JOINT_NAMES if n not in names]
    if unknown or missing:
        raise GoalError(Code.INVALID_JOINTS, "joint_names " + "; ".join(
            [f"has unknown {', '.join(unknown)}"] * bool(unknown)
            + [f"lacks {', '.join(missing)}"] * bool(missing))
            + f" (the UR5e's are {', '.join(JOINT_NAMES)})")
    return np.array([names.index(n) for n in JOINT_NAMES])


def check_stamp(late: float, mismatch: float) -> None:
    """Refuse a header stamp ``late`` s behind the controller's clock (< 0: ahead of it).

    GoalError OLD_HEADER_TIMESTAMP when it is more than ``mismatch`` s behind (another time
    base, or stale) or more than :data:`MAX_START_DELAY` s ahead.
    """
    hint = ": another time base? Run every node with the same use_sim_time"
    if late > mismatch:
        raise GoalError(Code.OLD_HEADER_TIMESTAMP, f"header.stamp is {late:.1f} s behind the "
                        f"controller's clock (at most {mismatch:g} s){hint}")
    if -late > MAX_START_DELAY:
        raise GoalError(Code.OLD_HEADER_TIMESTAMP, f"header.stamp is {-late:.1f} s ahead of the "
                        f"controller's clock (a trajectory starts at most {MAX_START_DELAY:g} s "
                        f"ahead){hint if -late > mismatch else ''}")


def playback(names: Sequence[str], times: Sequence[float],
             positions: Sequence[Sequence[float]], current: np.ndarray,
             late: float = 0.0) -> Trajectory:
    """The trajectory the arm plays from now: ``JOINT_NAMES`` order, times from now.

    ``names``, ``times`` (K,) s (time_from_start) and ``positions`` (K, len(names)) rad are a
    JointTrajectory's (positions only); ``current`` (6,) rad is where the arm is. The arm's
    position becomes the point at t = 0 when the first point lies later (the UR driver
    starts from where the arm is). ``late`` s: how much of the trajectory's own time has
    passed since its header stamp (< 0: it starts later); the points keep their times from
    that start (those already past are dropped), the first one left no sooner than the UR
    speed limit lets the arm get there, so a late trajectory still ends when it should.
    GoalError: INVALID_JOINTS (:func:`joint_order`), INVALID_GOAL for no points, a point with
    the wrong number of positions, one not finite or outside the joint limits, times not
    increasing strictly from >= 0, or a segment faster than the UR speed limit.
    """
    order = joint_order(names)
    if len(positions) == 0:
        raise GoalError(Code.INVALID_GOAL, "points is empty")
    sizes = np.array([len(p) for p in positions])
    if np.any(sizes != len(order)):
        k = int(np.argmax(sizes != len(order)))
        raise GoalError(Code.INVALID_GOAL, f"points[{k}].positions has {sizes[k]} values for "
                        f"{len(order)} joints")
    pos = np.asarray(positions, float)[:, order]
    if not np.all(np.isfinite(pos)):
        k = int(np.argmin(np.all(np.isfinite(pos), axis=1)))
        raise GoalError(Code.INVALID_GOAL, f"points[{k}].positions is not finite: "
                        f"{_brief(pos[k])}")
    t = np.asarray(times, float)
    if t[0] < 0 or np.any(np.diff(t) <= 0):
        raise GoalError(Code.INVALID_GOAL, "points[].time_from_start must increase strictly "
                        f"from >= 0 s, got {_brief(t)}")
    if late:
        keep = t > late
        keep[-1] = True             # past its end: straight to the last point
        t, pos = t[keep] - late, pos[keep]
        # no faster than the driver allows: the first point waits for the arm
        reach = np.abs(pos[0] - current).max() / MAX_VELOCITY
        t = t + max(0.0, reach - t[0])
    if t[0] > 0:
        t, pos = np.r_[0.0, t], np.vstack([current, pos])
    try:
        traj = Trajectory(t, pos)
    except ValueError as e:         # outside the joint limits
        raise GoalError(Code.INVALID_GOAL, f"points: {e}") from e
    if not traj.velocity_ok(current):
        dt = np.diff(np.r_[0.0, traj.times])
        speed = np.abs(np.diff(np.vstack([current, traj.positions]), axis=0))
        k, j = np.unravel_index(np.argmax(speed / np.maximum(dt, 1e-12)[:, None]),
                                speed.shape)
        raise GoalError(Code.INVALID_GOAL, f"points exceed the UR5e joint speed limit "
                        f"({MAX_VELOCITY:g} rad/s): {JOINT_NAMES[j]} moves {speed[k, j]:.3f} "
                        f"rad in {dt[k]:.3f} s (to t = {traj.times[k]:.3f} s from now)")
    return traj


def tolerances(field: str, names: Sequence[str], values: Sequence[float],
               default: float) -> np.ndarray:
    """Per-joint position tolerances (6,) rad in ``JOINT_NAMES`` order from a goal's
    JointTolerance list ``field`` (``names``, ``values``: their positions): a value > 0 is
    the joint's, 0 or a joint not named takes ``default``, < 0 is not checked (inf, as the
    joint_trajectory_controller's -1). GoalError INVALID_JOINTS for an unknown joint,
    INVALID_GOAL for a value that is not finite."""
    tol = np.full(6, float(default))
    for name, value in zip(names, values, strict=True):
        if name not in JOINT_NAMES:
            raise GoalError(Code.INVALID_JOINTS, f"{field} names unknown joint '{name}'")
        if not math.isfinite(value):
            raise GoalError(Code.INVALID_GOAL, f"{field} of {name} is not finite: {value}")
        if value != 0:
            tol[JOINT_NAMES.index(name)] = value if value > 0 else math.inf
    return tol


def violation(error: np.ndarray, tolerance: np.ndarray) -> str | None:
    """Name the joint furthest beyond its tolerance (relative) and its error (6,) rad, or
    None when every joint is within its tolerance (6,) rad."""
    excess = np.abs(np.asarray(error, float)) / np.asarray(tolerance, float)
    j = int(np.argmax(excess))
    if excess[j] <= 1.0:
        return None
    return f"{JOINT_NAMES[j]} is off by {error[j]:+.4f} rad (tolerance {tolerance[j]:g} rad)"
