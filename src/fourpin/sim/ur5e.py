"""The simulated UR5e arm: joint state, motor targets and trajectory following in PyBullet.

Kinematics (DH, IK, trajectories) are engine-free in :mod:`fourpin.kinematics`.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import pybullet as pb

from fourpin.kinematics import (
    EFFORT,
    JOINT_NAMES,
    LIMITS,
    MAX_VELOCITY,
    Trajectory,
)


class Reference(NamedTuple):
    """Where the arm's trajectory wants it now: ``positions`` (6,) rad, ``velocities`` (6,)
    rad/s of simulated time (speed scaling included); ``trajectory`` is the one playing
    (None: holding its targets), ``done`` whether its time passed its last point."""

    trajectory: Trajectory | None
    positions: np.ndarray
    velocities: np.ndarray
    done: bool


class UR5e:
    """The arm of a loaded ``ur5e_fourpin`` body: joint state, motor targets, trajectory.

    Position control with the UR limits: each joint's motor force is capped at the UR
    driver's effort (150/28 N m) and its speed at 180 deg/s. Trajectories play at
    ``speed_scaling`` x their own speed (the teach pendant's slider; 1 by default).
    """

    def __init__(self, client: int, body: int, base_pose: np.ndarray, kp: float = 0.3,
                 kd: float = 1.0) -> None:
        """Bind to ``body`` in pybullet ``client``; ``base_pose`` is T_W0 (4, 4), metres."""
        self.client, self.body, self.base_pose = client, body, np.asarray(base_pose, float)
        names = [pb.getJointInfo(body, i, physicsClientId=client)[1].decode()
                 for i in range(pb.getNumJoints(body, physicsClientId=client))]
        self.joints = [names.index(n) for n in JOINT_NAMES]
        self.tool0 = names.index("wrist_3_link-tool0_fixed_joint")
        self.kp, self.kd = kp, kd
        self.trajectory: Trajectory | None = None
        # trajectory time = _tau0 + _rate (now - _now0): _rate is the speed scaling for a
        # scaled trajectory (1 for a stop), re-based whenever the scaling changes
        self._tau0, self._now0, self._rate = 0.0, 0.0, 1.0
        self.speed_scaling = 1.0
        self._scaled = True
        self.targets = self.joint_positions()

    def joint_positions(self) -> np.ndarray:
        """Measured joint angles (6,), rad."""
        st = pb.getJointStates(self.body, self.joints, physicsClientId=self.client)
        return np.array([s[0] for s in st])

    def joint_velocities(self) -> np.ndarray:
        """Measured joint velocities (6,), rad/s."""
        st = pb.getJointStates(self.body, self.joints, physicsClientId=self.client)
        return np.array([s[1] for s in st])

    def joint_efforts(self) -> np.ndarray:
        """Applied motor torques (6,), N m."""
        st = pb.getJointStates(self.body, self.joints, physicsClientId=self.client)
        return np.array([s[3] for s in st])

    def reset(self, q: np.ndarray) -> None:
        """Put the arm at ``q`` (rad) at rest and hold it there (initialisation only)."""
        q = np.asarray(q, float)
        for j, qi in zip(self.joints, q, strict=True):
            pb.resetJointState(self.body, j, qi, 0.0, physicsClientId=self.client)
        self.trajectory = None
        self.set_targets(q)

    def set_targets(self, q: np.ndarray) -> None:
        """Command joint positions ``q`` (6,) rad; the motors move at most at 180 deg/s."""
        q = np.asarray(q, float)
        if q.shape != (6,) or not np.all(np.isfinite(q)):
            raise ValueError(f"arm targets must be 6 finite angles, got {q}")
        if np.any(np.abs(q) > LIMITS + 1e-9):
            raise ValueError(f"arm targets outside the UR5e joint limits: {q}")
        self.targets = q
        for j, qi, f in zip(self.joints, q, EFFORT, strict=True):
            pb.setJointMotorControl2(self.body, j, pb.POSITION_CONTROL, targetPosition=qi,
                                     force=f, maxVelocity=MAX_VELOCITY, positionGain=self.kp,
                                     velocityGain=self.kd, physicsClientId=self.client)

    def follow(self, trajectory: Trajectory, now: float, scaled: bool = True) -> None:
        """Start playing ``trajectory`` at simulated time ``now`` s (replaces any other).

        ``scaled``: its time runs at :attr:`speed_scaling` x the simulated time, as the UR's
        scaled_joint_trajectory_controller plays it (the speed slider); else at 1 x (a stop
        is a physical deceleration, not a planned motion).
        """
        self.trajectory, self._scaled = trajectory, scaled
        self._tau0, self._now0 = 0.0, now
        self._rate = self.speed_scaling if scaled else 1.0

    def set_speed_scaling(self, scaling: float, now: float) -> None:
        """From simulated time ``now`` s on, scaled trajectories advance ``scaling`` (0, 1]
        s of their time per s; the playing one goes on from where it is."""
        if not 0.0 < scaling <= 1.0:
            raise ValueError(f"speed scaling must be in (0, 1], got {scaling}")
        if scaling == self.speed_scaling:  # no re-basing: the same floats as never scaled
            return
        self._tau0, self._now0 = self.trajectory_time(now), now
        self.speed_scaling = float(scaling)
        self._rate = self.speed_scaling if self._scaled else 1.0

    def trajectory_time(self, now: float) -> float:
        """Time (s) along the playing trajectory at simulated time ``now`` s."""
        return self._tau0 + self._rate * (now - self._now0)

    def reference(self, now: float) -> Reference:
        """The playing trajectory's state at simulated time ``now`` s (the desired state)."""
        if self.trajectory is None:
            return Reference(None, self.targets, np.zeros(6), True)
        tau = self.trajectory_time(now)
        return Reference(self.trajectory, self.trajectory.sample(tau),
                         self._rate * self.trajectory.velocity(tau),
                         tau >= self.trajectory.duration)

    def update(self, now: float) -> None:
        """Advance the active trajectory to simulated time ``now`` (call before each step)."""
        if self.trajectory is not None:
            self.set_targets(self.trajectory.sample(self.trajectory_time(now)))

    def flange_pose(self) -> np.ndarray:
        """T_W,tool0 (4, 4) from the physics engine's link state, metres."""
        st = pb.getLinkState(self.body, self.tool0, computeForwardKinematics=True,
                             physicsClientId=self.client)
        t = np.eye(4)
        t[:3, :3] = np.array(pb.getMatrixFromQuaternion(st[5])).reshape(3, 3)
        t[:3, 3] = st[4]
        return t
