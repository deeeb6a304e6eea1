"""UR5e kinematics, no engine: DH forward kinematics, analytic inverse kinematics, and
the joint trajectories the UR driver plays.

Kinematics are UR's official DH table (metres, radians); ``base_link`` of
``urdf/ur5e_fourpin.urdf`` is DH frame 0 and ``tool0`` the flange (frame 6). Joint names
and limits are the UR driver's, so a ``trajectory_msgs/JointTrajectory`` for the real arm
plays here unchanged. Used by the simulated arm (:mod:`fourpin.sim.ur5e`) and by the
controller (grasp_node), which must not import an engine.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fourpin.planar import wrap_angle

JOINT_NAMES = ("shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint",
               "wrist_1_joint", "wrist_2_joint", "wrist_3_joint")
D = np.array([0.1625, 0.0, 0.0, 0.1333, 0.0997, 0.0996])
A = np.array([0.0, -0.425, -0.3922, 0.0, 0.0, 0.0])
ALPHA = np.array([np.pi / 2, 0.0, 0.0, np.pi / 2, -np.pi / 2, 0.0])
EFFORT = np.array([150.0, 150.0, 150.0, 28.0, 28.0, 28.0])  # N m
MAX_VELOCITY = 3.1416  # rad/s, every joint (180 deg/s)
_IK_WEIGHTS = np.array([4.0, 4.0, 4.0, 1.0, 1.0, 1.0])
LIMITS = np.array([2 * np.pi, 2 * np.pi, np.pi, 2 * np.pi, 2 * np.pi, 2 * np.pi])  # +- rad


def _dh(theta: np.ndarray, d: float, a: float, alpha: float) -> np.ndarray:
    """Rz(theta) Tz(d) Tx(a) Rx(alpha) for an array of theta: (..., 4, 4)."""
    ct, st = np.cos(theta), np.sin(theta)
    ca, sa = np.cos(alpha), np.sin(alpha)
    t = np.zeros(theta.shape + (4, 4))
    t[..., 0, 0], t[..., 0, 1], t[..., 0, 2], t[..., 0, 3] = ct, -st * ca, st * sa, a * ct
    t[..., 1, 0], t[..., 1, 1], t[..., 1, 2], t[..., 1, 3] = st, ct * ca, -ct * sa, a * st
    t[..., 2, 1], t[..., 2, 2], t[..., 2, 3] = sa, ca, d
    t[..., 3, 3] = 1.0
    return t


def forward_kinematics(q: np.ndarray) -> np.ndarray:
    """DH forward kinematics: joint angles (..., 6) rad -> flange pose T_06 (..., 4, 4), metres."""
    q = np.asarray(q, dtype=float)
    if q.shape[-1] != 6:
        raise ValueError(f"UR5e joint vector must have 6 entries, got shape {q.shape}")
    t = _dh(q[..., 0], D[0], A[0], ALPHA[0])
    for i in range(1, 6):
        t = t @ _dh(q[..., i], D[i], A[i], ALPHA[i])
    return t


def ik_solutions(t06: np.ndarray) -> np.ndarray:
    """All analytic IK solutions (k <= 8, 6) in (-pi, pi] for a flange pose T_06 (4, 4).

    The closed form of Hawkins (2013) for UR arms; returns an empty (0, 6) array when the
    pose is out of reach. Solutions are polished by two Newton steps (sub-micrometre).
    """
    t = np.asarray(t06, dtype=float)
    if t.shape != (4, 4):
        raise ValueError(f"IK target must be a 4x4 homogeneous transform, got {t.shape}")
    p05 = t @ np.array([0.0, 0.0, -D[5], 1.0])
    rxy = np.hypot(p05[0], p05[1])
    if rxy < abs(D[3]):
        return np.zeros((0, 6))
    sols = []
    phi = np.arctan2(p05[1], p05[0])
    psi = np.arccos(np.clip(D[3] / rxy, -1.0, 1.0))
    t60 = np.linalg.inv(t)
    for th1 in (phi + psi + np.pi / 2, phi - psi + np.pi / 2):
        s1, c1 = np.sin(th1), np.cos(th1)
        c5 = (t[0, 3] * s1 - t[1, 3] * c1 - D[3]) / D[5]
        if abs(c5) > 1.0 + 1e-9:
            continue
        for th5 in (np.arccos(np.clip(c5, -1, 1)), -np.arccos(np.clip(c5, -1, 1))):
            s5 = np.sin(th5)
            if abs(s5) < 1e-9:  # wrist singularity: th6 is free, keep it at 0
                th6 = 0.0
            else:
                th6 = np.arctan2((-t60[1, 0] * s1 + t60[1, 1] * c1) / s5,
                                 (t60[0, 0] * s1 - t60[0, 1] * c1) / s5)
            t01 = _dh(np.array(th1), D[0], A[0], ALPHA[0])
            t45 = _dh(np.array(th5), D[4], A[4], ALPHA[4])
            t56 = _dh(np.array(th6), D[5], A[5], ALPHA[5])
            t14 = np.linalg.inv(t01) @ t @ np.linalg.inv(t45 @ t56)
            px, pz = t14[0, 3], t14[1, 3]  # frame 1's x and (after alpha1) -y: the arm plane
            r2 = px * px + pz * pz
            c3 = (r2 - A[1] ** 2 - A[2] ** 2) / (2 * A[1] * A[2])
            if abs(c3) > 1.0 + 1e-9:
                continue
            for th3 in (np.arccos(np.clip(c3, -1, 1)), -np.arccos(np.clip(c3, -1, 1))):
                th2 = np.arctan2(pz, px) - np.arctan2(A[2] * np.sin(th3),
                                                      A[1] + A[2] * np.cos(th3))
                t12 = _dh(np.array(th2), D[1], A[1], ALPHA[1])
                t23 = _dh(np.array(th3), D[2], A[2], ALPHA[2])
                t34 = np.linalg.inv(t12 @ t23) @ t14
                th4 = np.arctan2(t34[1, 0], t34[0, 0])
                sols.append([th1, th2, th3, th4, th5, th6])
    if not sols:
        return np.zeros((0, 6))
    q = wrap_angle(np.array(sols))
    q = np.array([_newton(t, qi, steps=2) for qi in q])
    err = np.array([pose_error(forward_kinematics(qi), t) for qi in q])
    return wrap_angle(q[err[:, 0] < 1e-4])


def pose_error(t: np.ndarray, target: np.ndarray) -> np.ndarray:
    """(position error m, rotation error rad) between two 4x4 poses."""
    dp = np.linalg.norm(t[:3, 3] - target[:3, 3])
    c = (np.trace(t[:3, :3].T @ target[:3, :3]) - 1) / 2
    return np.array([dp, np.arccos(np.clip(c, -1.0, 1.0))])


def jacobian(q: np.ndarray) -> np.ndarray:
    """Geometric Jacobian (6, 6) of the flange in the base frame: [linear; angular]."""
    t = np.eye(4)
    frames = [t]
    for i in range(6):
        t = t @ _dh(np.array(q[i]), D[i], A[i], ALPHA[i])
        frames.append(t)
    p = frames[-1][:3, 3]
    jac = np.zeros((6, 6))
    for i in range(6):
        z, o = frames[i][:3, 2], frames[i][:3, 3]
        jac[:3, i], jac[3:, i] = np.cross(z, p - o), z
    return jac


def _newton(target: np.ndarray, q: np.ndarray, steps: int = 20, tol: float = 1e-10) -> np.ndarray:
    """Damped least-squares refinement of q towards the flange pose ``target``."""
    q = np.array(q, dtype=float)
    for _ in range(steps):
        t = forward_kinematics(q)
        dp = target[:3, 3] - t[:3, 3]
        r = target[:3, :3] @ t[:3, :3].T
        dw = 0.5 * np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]])
        err = np.concatenate([dp, dw])
        if np.linalg.norm(err) < tol:
            break
        jac = jacobian(q)
        q += jac.T @ np.linalg.solve(jac @ jac.T + 1e-10 * np.eye(6), err)
    return q


def inverse_kinematics(t06: np.ndarray, seed: np.ndarray | None = None) -> np.ndarray:
    """The IK solution closest to ``seed`` (rad, default zeros) for flange pose T_06 (metres).

    Angles are unwrapped to the branch nearest the seed within the joint limits; raises
    ValueError when the pose is out of reach.
    """
    sols = ik_solutions(t06)
    if len(sols) == 0:
        raise ValueError("IK target out of the UR5e's reach: "
                         f"flange position {np.round(np.asarray(t06)[:3, 3], 4).tolist()} m")
    seed = np.zeros(6) if seed is None else np.asarray(seed, dtype=float)
    sols = seed + wrap_angle(sols - seed)  # same angles, 2 pi branch nearest the seed
    ok = np.all(np.abs(sols) <= LIMITS + 1e-9, axis=1)
    if not np.any(ok):
        raise ValueError("every IK solution violates the UR5e joint limits")
    sols = sols[ok]
    # nearest in a metric that keeps the arm's configuration (shoulder, elbow) over the wrist
    cost = ((sols - seed) ** 2 * _IK_WEIGHTS).sum(axis=1)
    return sols[np.argmin(cost)]


@dataclass(frozen=True)
class Trajectory:
    """A joint trajectory: ``times`` (K,) s from its start, ``positions`` (K, 6) rad.

    Played by linear interpolation between points (positions held after the last one), as
    the UR driver's joint_trajectory_controller does with position-only points.
    """

    times: np.ndarray
    positions: np.ndarray

    def __post_init__(self) -> None:
        """Validate shapes, monotone times and the UR position limits."""
        t, p = np.asarray(self.times, float), np.asarray(self.positions, float)
        if t.ndim != 1 or p.shape != (len(t), 6) or len(t) == 0:
            raise ValueError(f"trajectory needs times (K,) and positions (K, 6); got "
                             f"{t.shape} and {p.shape}")
        if np.any(np.diff(t) <= 0) or t[0] < 0:
            raise ValueError("trajectory times must start >= 0 and increase strictly")
        if not np.all(np.isfinite(p)) or np.any(np.abs(p) > LIMITS + 1e-9):
            raise ValueError("trajectory positions must be finite and within the UR5e limits")
        object.__setattr__(self, "times", t)
        object.__setattr__(self, "positions", p)

    @classmethod
    def linear(cls, start: np.ndarray, goal: np.ndarray, speed: float) -> Trajectory:
        """Straight joint-space move from ``start`` to ``goal`` with the fastest joint at
        ``speed`` rad/s (capped at the UR limit)."""
        start, goal = np.asarray(start, float), np.asarray(goal, float)
        duration = max(np.abs(goal - start).max() / min(speed, MAX_VELOCITY), 1e-3)
        return cls(np.array([0.0, duration]), np.stack([start, goal]))

    @classmethod
    def stopping(cls, q: np.ndarray, v: np.ndarray, max_acceleration: float,
                 resolution: float = 0.01) -> Trajectory:
        """Stop from joint angles ``q`` (6,) rad moving at ``v`` (6,) rad/s: every joint
        decelerates uniformly and all come to rest together, in ``max |v| / max_acceleration``
        s (so no joint decelerates faster than ``max_acceleration`` rad/s^2 and the joints
        keep the direction they were moving in), then hold there. Points from ``q`` at t = 0
        every about ``resolution`` s of the parabola (the trajectory interpolates linearly
        between them); ``v`` is capped at the UR speed limit and the stopping point at the
        joint limits. At rest (``v`` = 0): a hold at ``q``."""
        q = np.asarray(q, float)
        v = np.clip(np.asarray(v, float), -MAX_VELOCITY, MAX_VELOCITY)
        if not max_acceleration > 0:
            raise ValueError(f"max_acceleration must be positive, got {max_acceleration}")
        stop = float(np.abs(v).max()) / max_acceleration
        if stop == 0.0:
            return cls(np.zeros(1), q[None])
        # from q at t = 0 (a first point later would be held until then: a jump)
        t = np.linspace(0.0, stop, int(np.ceil(stop / resolution)) + 1)
        pos = q + v * (t - t * t / (2 * stop))[:, None]    # v(t) = v (1 - t / stop)
        return cls(t, np.clip(pos, -LIMITS, LIMITS))

    @property
    def duration(self) -> float:
        """Time of the last point, s."""
        return float(self.times[-1])

    def sample(self, t: float) -> np.ndarray:
        """Joint positions (6,) at time ``t`` s after the start."""
        return np.array([np.interp(t, self.times, self.positions[:, j]) for j in range(6)])

    def velocity(self, t: float) -> np.ndarray:
        """Joint velocities (6,) rad/s at time ``t`` s after the start: the slope of the
        segment there (0 before the first point and after the last, which :meth:`sample`
        holds)."""
        k = int(np.searchsorted(self.times, t, side="right"))
        if k == 0 or k == len(self.times):
            return np.zeros(6)
        return ((self.positions[k] - self.positions[k - 1])
                / (self.times[k] - self.times[k - 1]))

    def velocity_ok(self, start: np.ndarray) -> bool:
        """True when no segment (including the one from ``start``) exceeds 180 deg/s."""
        p = np.vstack([start, self.positions])
        t = np.concatenate([[0.0], self.times])
        dt = np.diff(t)
        v = np.abs(np.diff(p, axis=0))
        return bool(np.all(v <= MAX_VELOCITY * np.maximum(dt, 1e-12)[:, None] + 1e-9))


@dataclass(frozen=True)
class ArmModel:
    """Where the UR5e stands and what it carries: its base pose ``base`` = T_W0 and the
    flange -> gripper frame offset ``flange_to_g`` (4, 4, m), and ``joint_speed`` (rad/s)
    of planned joint moves; ``config/sim.yaml`` ``arm`` and ``gripper.housing_height``."""

    base: np.ndarray
    flange_to_g: np.ndarray
    joint_speed: float

    @classmethod
    def from_config(cls, sim_cfg: dict | None = None) -> ArmModel:
        """The cell's arm from ``config/sim.yaml`` (or ``sim_cfg`` of the same layout)."""
        from fourpin import config
        from fourpin.frames import rot_z, translation

        cfg = sim_cfg or config.load("sim")
        arm = cfg["arm"]
        base = translation(*(float(v) for v in arm["base_xyz"])) @ rot_z(float(arm["base_yaw"]))
        return cls(base, translation(0.0, 0.0, float(cfg["gripper"]["housing_height"])),
                   float(arm["max_joint_speed"]))

    def gripper_pose(self, q: np.ndarray) -> np.ndarray:
        """T_WG (4, 4) of the gripper frame at joint angles ``q`` (6,) rad."""
        return self.base @ forward_kinematics(q) @ self.flange_to_g

    def ik(self, t_wg: np.ndarray, seed: np.ndarray) -> np.ndarray:
        """Joint angles (6,) putting the gripper frame at world pose ``t_wg``, nearest ``seed``."""
        t_w6 = t_wg @ np.linalg.inv(self.flange_to_g)
        return inverse_kinematics(np.linalg.inv(self.base) @ t_w6, seed)

    def motion(self, q0: np.ndarray, start: np.ndarray, goal: np.ndarray,
               straight: bool = False, speed: float | None = None) -> Trajectory:
        """The trajectory moving {G} from world pose ``start`` (the arm at ``q0``) to ``goal``.

        ``straight``: a Cartesian line, IK every 1 cm, at ``speed`` m/s (default 0.1: the
        approach and the lift); otherwise a joint-space move whose fastest joint runs at
        ``speed`` rad/s (default ``joint_speed``).
        """
        q0 = np.asarray(q0, float)
        if not straight:
            return Trajectory.linear(q0, self.ik(goal, q0), speed or self.joint_speed)
        p0 = start[:3, 3]
        n = max(2, int(np.ceil(np.linalg.norm(goal[:3, 3] - p0) / 0.01)) + 1)
        qs, seed = [], q0
        for s in np.linspace(0, 1, n)[1:]:
            t = goal.copy()
            t[:3, 3] = p0 + s * (goal[:3, 3] - p0)
            seed = self.ik(t, seed)
            qs.append(seed)
        duration = max(np.linalg.norm(goal[:3, 3] - p0) / (speed or 0.1), 0.05)
        return Trajectory(np.linspace(0, duration, n)[1:], np.array(qs))
