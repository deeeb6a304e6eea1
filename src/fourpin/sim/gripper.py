"""The four-pin gripper's joints in physics: p1, p2 (palm gears), q, r (belt centre axes).

Six prismatic URDF joints realise the four parameters the way the paper's four DC motors
couple them: the two centre axes (palm1_q_joint, palm2_q_joint, at q/2 each) are coupled
by the belt (a gear constraint keeps them equal) and force-limited like DC motors: at most
``max_effort`` N per palm at ``max_speed`` m/s (``config/gripper.yaml``), so a squeezed
object can push them open. Each pin slides along x on its palm (pin_i_joint = the pin's x
in {G}); the palm gear (p) and the belt carriage (r) set the four slides together:
x = r/2 -+ p1/2 on palm 1, -r/2 -+ p2/2 on palm 2. These axes are not back-drivable
through their reductions: once a slide has reached its target the pin is fixed to its palm
by a constraint until the next command (a motor alone lets a light pin creep under a 20 N
squeeze). Units: metres, newtons.
"""

from __future__ import annotations

import numpy as np
import pybullet as pb

from fourpin.gripper import (
    JOINT_NAMES,
    GripperParams,
    GripperSpec,
    default_spec,
    joint_targets,
    params_from_joints,
)
from fourpin.sim.pybullet_world import World

PIN_LINKS = ("pin1_link", "pin2_link", "pin3_link", "pin4_link")


LOCK_MAX_FORCE = 1000.0  # N, what a locked (non-back-drivable) slide can resist
BELT_ERP = 0.5  # position correction of the belt (a velocity-only gear lets the palms drift)
_LOCK_TOL = 1e-4  # m, a slide this close to its target gets its limits closed


class FourPinGripper:
    """The gripper of a loaded ``fourpin_gripper`` or ``ur5e_fourpin`` body."""

    def __init__(self, world: World, body: int, spec: GripperSpec | None = None) -> None:
        """Bind to the gripper joints of ``body`` and set the pins' friction."""
        self.world, self.body = world, body
        self.spec = spec or default_spec()
        c = world.client
        n = pb.getNumJoints(body, physicsClientId=c)
        names = [pb.getJointInfo(body, i, physicsClientId=c)[1].decode() for i in range(n)]
        links = [pb.getJointInfo(body, i, physicsClientId=c)[12].decode() for i in range(n)]
        self.joints = [names.index(nm) for nm in JOINT_NAMES]
        self.pins = [links.index(nm) for nm in PIN_LINKS]
        frames = world.cfg["frames"]          # the URDF link names, config/sim.yaml
        self.frame_link = links.index(frames["gripper"])
        self.camera_link = links.index(frames["camera_mount"])
        g = world.cfg["gripper"]
        self.stiff_force = float(g["spread_max_force"])
        self.stiff_speed = float(g["spread_speed"])
        self.kp = float(g["position_gain"])
        self.set_pin_friction(float(world.cfg["friction"]["pin"]))
        # the belt: both palms' centre axes move together (q1 = q2), so a push on the
        # object moves both palms rather than sliding the pair across {G}
        self.belt = pb.createConstraint(body, self.joints[0], body, self.joints[1],
                                        pb.JOINT_GEAR, [0, 1, 0], [0, 0, 0], [0, 0, 0],
                                        physicsClientId=c)
        pb.changeConstraint(self.belt, gearRatio=-1.0, maxForce=float(g["belt_max_force"]),
                            relativePositionTarget=0.0, erp=BELT_ERP, physicsClientId=c)
        self.max_effort = self.spec.max_effort
        self._slide_target = self.joint_positions()[2:]
        self._locks: list[int | None] = [None] * 4
        self.target = self.params()

    def set_pin_friction(self, mu: float) -> None:
        """Coulomb friction coefficient of the four pins."""
        for link in self.pins:
            self.world.set_friction(self.body, link, mu)

    def joint_positions(self) -> np.ndarray:
        """Measured joint positions (6,) in ``JOINT_NAMES`` order, metres."""
        st = pb.getJointStates(self.body, self.joints, physicsClientId=self.world.client)
        return np.array([s[0] for s in st])

    def joint_velocities(self) -> np.ndarray:
        """Measured joint velocities (6,), m/s."""
        st = pb.getJointStates(self.body, self.joints, physicsClientId=self.world.client)
        return np.array([s[1] for s in st])

    def joint_efforts(self) -> np.ndarray:
        """Applied joint forces (6,), N."""
        st = pb.getJointStates(self.body, self.joints, physicsClientId=self.world.client)
        return np.array([s[3] for s in st])

    def params(self) -> GripperParams:
        """Measured (p1, p2, q, r), metres."""
        return params_from_joints(self.joint_positions())

    def reset(self, params: GripperParams) -> None:
        """Put the joints at ``params`` at rest and hold them (initialisation only)."""
        for j, v in zip(self.joints, joint_targets(params), strict=True):
            pb.resetJointState(self.body, j, v, 0.0, physicsClientId=self.world.client)
        self.command(params)
        self.update()

    def command(self, params: GripperParams, max_effort: float | None = None) -> None:
        """Drive towards (p1, p2, q, r); the centre motors push with at most ``max_effort`` N.

        ``q`` may lie below the object's width: the palms then close until blocked and keep
        squeezing with the force limit (how a grasp is closed). Raises ValueError for
        parameters outside the gripper's ranges or a non-positive effort.
        """
        params.validate(self.spec)
        effort = self.spec.max_effort if max_effort is None else float(max_effort)
        if not np.isfinite(effort) or effort <= 0:
            raise ValueError(f"max_effort must be a positive force in N, got {max_effort}")
        self.target, self.max_effort = params, effort
        t = joint_targets(params)
        forces = [effort, effort] + [self.stiff_force] * 4
        speeds = [self.spec.max_speed] * 2 + [self.stiff_speed] * 4
        for j, v, f, s in zip(self.joints, t, forces, speeds, strict=True):
            pb.setJointMotorControl2(self.body, j, pb.POSITION_CONTROL, targetPosition=v,
                                     force=f, maxVelocity=s, positionGain=self.kp,
                                     velocityGain=1.0, physicsClientId=self.world.client)
        moved = np.abs(t[2:] - self._slide_target) > 1e-9
        self._slide_target = t[2:]
        for k in np.nonzero(moved)[0]:  # free the slide; locked again on arrival
            self._unlock(k)

    def update(self) -> None:
        """Lock the slides that reached their targets (call once per step)."""
        if all(c is not None for c in self._locks):
            return
        cur = self.joint_positions()[2:]
        for k in range(4):
            if self._locks[k] is None and abs(cur[k] - self._slide_target[k]) < _LOCK_TOL:
                self._lock(k)

    def _lock(self, k: int) -> None:
        """Fix pin k to its palm at the slide's target (a hard constraint, the gear)."""
        c = self.world.client
        palm = pb.getJointInfo(self.body, self.joints[2 + k], physicsClientId=c)[16]
        # constraint frames are given relative to the links' inertial (CoM) frames
        palm_com = np.array(pb.getDynamicsInfo(self.body, palm, physicsClientId=c)[3])
        pin_com = np.array(pb.getDynamicsInfo(self.body, self.pins[k], physicsClientId=c)[3])
        at = np.array([float(self._slide_target[k]), 0.0, 0.0]) - palm_com
        cid = pb.createConstraint(self.body, palm, self.body, self.pins[k], pb.JOINT_FIXED,
                                  [0, 0, 0], at.tolist(), (-pin_com).tolist(),
                                  physicsClientId=c)
        pb.changeConstraint(cid, maxForce=LOCK_MAX_FORCE, physicsClientId=c)
        self._locks[k] = cid

    def _unlock(self, k: int) -> None:
        """Release pin k's lock so its slide motor can move it."""
        if self._locks[k] is not None:
            pb.removeConstraint(self._locks[k], physicsClientId=self.world.client)
            self._locks[k] = None

    def frame_pose(self) -> np.ndarray:
        """World pose T_WG (4, 4) of the gripper frame {G}."""
        return self.world.link_pose(self.body, self.frame_link)

    def camera_pose(self) -> np.ndarray:
        """World pose (4, 4) of the in-hand camera (optical axes = {G}'s axes)."""
        return self.world.link_pose(self.body, self.camera_link)

    def pin_centres(self) -> np.ndarray:
        """Pin axes' positions f1..f4 in {G} (4, 2), measured from the links, metres."""
        inv = np.linalg.inv(self.frame_pose())
        pts = np.array([(inv @ self.world.link_pose(self.body, k))[:2, 3] for k in self.pins])
        return pts

    def pin_contacts(self, body: int, distance: float | None = None) -> np.ndarray:
        """(4,) bool: which pins touch ``body`` (closer than ``gripper.contact_distance``)."""
        d = float(self.world.cfg["gripper"]["contact_distance"]) if distance is None \
            else distance
        out = []
        for k in self.pins:
            pts = pb.getClosestPoints(self.body, body, d, linkIndexA=k,
                                      physicsClientId=self.world.client)
            out.append(len(pts) > 0)
        return np.array(out)

    def pin_forces(self, body: int) -> np.ndarray:
        """(4,) total normal contact force of each pin on ``body``, N."""
        out = []
        for k in self.pins:
            cps = pb.getContactPoints(self.body, body, linkIndexA=k,
                                      physicsClientId=self.world.client)
            out.append(sum(cp[9] for cp in cps))
        return np.array(out)
