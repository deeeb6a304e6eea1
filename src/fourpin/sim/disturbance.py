"""The prototype experiment of Table 1 (paper Sec. 4.2): does a grasp hold under a push?

The gripper is fixed with its approach axis pointing down; the object is put (by hand, as
in the paper: a reset, not a grasp) at the planned pose in {G}, with a small placement
error, between the open palms; the centre motors then close the palms with their force
limit and the object settles into its form-closure state. A constant planar force of
random direction and magnitude uniform in a range acts at the object's centre of mass for
``disturbance.duration`` s (5 s), then is released. Success: the object's pose relative
to {G} after the release moved less than ``threshold_position`` m and
``threshold_angle`` rad from the settled pose.

The rig's gripper is the four-pin gripper with its pin slides (p1, p2, r) fused at the
planned values: those axes are not back-drivable (gear and belt reductions), so they act
as rigid parts of the palms; the two centre axes (q) stay force-limited motors coupled by
the belt, exactly as in ``fourpin.sim.gripper``. The column stands on the table under the
fixed gripper (the pin tips ``pin_tip_clearance`` above it, as in a grasp before the lift),
so gravity along the column axis is balanced by the table. Friction modes:

- ``"normal"``: pins at ``friction.pin``, table at ``friction.table``;
- ``"near_zero"``: pins, table and object at ``friction.near_zero``: the table still carries
  the weight but resists no planar motion, so only the pins' geometry can hold the object
  against the planar force: a hold shows form closure, not friction.

Every trial then certifies the grasp where the push left it
(:meth:`DisturbanceRig.certify` on a frictionless rig, :mod:`fourpin.sim.push`): closed
again without friction, the weight carried, 5 N at and off the centre of mass, closure of
the contacts. :meth:`DisturbanceRig.close_on` is the cell's close alone (palms fully open around the
object, force-limited close, no push): the physical execution of the learning env.

SI units (m, rad, N, s).
"""

from __future__ import annotations

import copy
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
import pybullet as pb

from fourpin import config
from fourpin import polygon as P
from fourpin.closure import pins_form_closure
from fourpin.forces import Certification, held_within, random_push
from fourpin.frames import FLIP_X, rot_z, translation
from fourpin.gripper import GripperParams, default_spec, pins_from_params
from fourpin.planar import deviation
from fourpin.sim.gripper import BELT_ERP
from fourpin.sim.objects import (
    ObjectFactory,
    SimObject,
    frame_pose,
    planar_pose,
    pose_in_frame,
    set_frame_pose,
)
from fourpin.sim.push import apply_push, certify_pushes
from fourpin.sim.pybullet_world import World, pose_to_pb

FRICTION_MODES = ("normal", "near_zero")
_PALM_MASS = 0.08  # kg, palm + its two pins


@dataclass(frozen=True)
class TrialResult:
    """Outcome of one disturbance trial (SI units)."""

    held: bool
    force: tuple[float, float]      # N, planar force in {W}
    contacts: tuple[bool, ...]      # pins touching the object after closing
    displacement: float             # m, |delta (x, y)| relative to {G}, after release
    rotation: float                 # rad, |delta gamma| after release
    max_displacement: float         # m, largest during the push
    max_rotation: float             # rad
    settled_pose: tuple[float, float, float]  # (x, y, gamma) in {G} before the push
    certification: Certification    # form, not friction, judged after the push

    @property
    def certified(self) -> bool:
        """The grasp held and passed the certification (:mod:`fourpin.sim.push`)."""
        return self.held and self.certification.certified

    def to_json(self) -> dict[str, Any]:
        """Plain-JSON dict of the result (with ``certified``)."""
        d = asdict(self)
        d["contacts"] = [bool(c) for c in self.contacts]
        d["certified"] = self.certified
        return d


@dataclass(frozen=True)
class ClosedGrasp:
    """State after :meth:`DisturbanceRig.close_on` (SI units)."""

    contacts: tuple[bool, ...]               # pins f1..f4 touching the object
    pose: tuple[float, float, float]         # object (x, y, gamma) in {G}
    q: float                                 # m, palm distance measured


class DisturbanceRig:
    """A fixed, downward-pointing four-pin gripper: runs disturbance trials."""

    def __init__(self, friction: str = "normal",
                 sim_config: dict[str, Any] | None = None, pin_segments: int = 1) -> None:
        """Build the rig; ``friction`` is ``"normal"`` or ``"near_zero"``; each pin is
        ``pin_segments`` stacked cylinders (one contact manifold each) of its length."""
        if friction not in FRICTION_MODES:
            raise ValueError(f"friction must be one of {FRICTION_MODES}, got {friction!r}")
        if int(pin_segments) < 1 or int(pin_segments) != pin_segments:
            raise ValueError(f"pin_segments must be a positive integer, got {pin_segments!r}")
        self.pin_segments = int(pin_segments)
        self.world = World(sim_config=sim_config)
        self.cfg = self.world.cfg
        self.friction = friction
        self.spec = default_spec()
        mu = self.cfg["friction"]
        self.pin_mu = float(mu["pin"] if friction == "normal" else mu["near_zero"])
        self.object_mu = float(mu["object"] if friction == "normal" else mu["near_zero"])
        self.table = self.world.add_table()
        if friction == "near_zero":
            self.world.set_friction(self.table, -1, float(mu["near_zero"]))
        clearance = float(self.cfg["grasp"]["pin_tip_clearance"])
        h = float(self.world.objects_cfg["height"])
        # {G} so that the pin tips end `clearance` above the table top, as in a grasp
        self.t_wg = translation(0.0, 0.0, clearance + self.spec.pin_length) @ FLIP_X
        self.object_depth = clearance + self.spec.pin_length - h  # top face below {G}, m
        self.objects = ObjectFactory(self.world)
        self.body: int | None = None
        self._pins_key: bytes | None = None
        self._obj: SimObject | None = None
        self._certifier: DisturbanceRig | None = None

    # ------------------------------------------------------------------ building
    def _gripper_for(self, params: GripperParams) -> int:
        """The rig gripper with pins at (p1, p2, r); rebuilt when they change."""
        pins = pins_from_params(params.as_array())
        key = np.round(pins[:, 0], 9).tobytes()
        if self.body is not None and key == self._pins_key:
            return self.body
        c = self.world.client
        if self.body is not None:
            pb.removeBody(self.body, physicsClientId=c)
        r, length, n = self.spec.pin_radius, self.spec.pin_length, self.pin_segments
        seg = length / n
        shapes_ = [pb.createCollisionShapeArray(
            [pb.GEOM_CYLINDER] * (2 * n), radii=[r] * (2 * n), lengths=[seg] * (2 * n),
            collisionFramePositions=[[x, 0.0, (i + 0.5) * seg]
                                     for x in pins[2 * k:2 * k + 2, 0] for i in range(n)],
            physicsClientId=c) for k in (0, 1)]
        pos, quat = pose_to_pb(self.t_wg)
        body = pb.createMultiBody(
            0.0, -1, -1, pos, quat, linkMasses=[_PALM_MASS] * 2,
            linkCollisionShapeIndices=shapes_, linkVisualShapeIndices=[-1, -1],
            linkPositions=[[0, 0, 0]] * 2, linkOrientations=[[0, 0, 0, 1]] * 2,
            linkInertialFramePositions=[[0, 0, length / 2]] * 2,
            linkInertialFrameOrientations=[[0, 0, 0, 1]] * 2, linkParentIndices=[0, 0],
            linkJointTypes=[pb.JOINT_PRISMATIC] * 2, linkJointAxis=[[0, 1, 0], [0, -1, 0]],
            physicsClientId=c)
        q_lo, q_hi = self.spec.ranges["q"]
        for k in (0, 1):
            self.world.set_friction(body, k, self.pin_mu)
            pb.changeDynamics(body, k, jointLowerLimit=q_lo / 2, jointUpperLimit=q_hi / 2,
                              physicsClientId=c)
        belt = pb.createConstraint(body, 0, body, 1, pb.JOINT_GEAR, [0, 1, 0], [0, 0, 0],
                                   [0, 0, 0], physicsClientId=c)
        pb.changeConstraint(belt, gearRatio=-1.0,
                            maxForce=float(self.cfg["gripper"]["belt_max_force"]),
                            relativePositionTarget=0.0, erp=BELT_ERP,
                            physicsClientId=c)
        self.body, self._pins_key = body, key
        return body

    def object_for(self, poly: np.ndarray) -> SimObject:
        """A fresh object body for this cross-section (no contact state from a last trial)."""
        if self._obj is not None:
            self.objects.remove(self._obj)
        self._obj = self.objects.spawn(P.as_polygon(poly), (0.3, 0.3, 0.0),
                                       friction=self.object_mu)
        return self._obj

    # ------------------------------------------------------------------ measuring
    def relative_pose(self, obj: SimObject) -> np.ndarray:
        """Object pose (x, y, gamma) in {G} now."""
        return planar_pose(pose_in_frame(self.t_wg, frame_pose(self.world, obj)))

    def q(self) -> float:
        """Measured palm distance q, m."""
        st = pb.getJointStates(self.body, [0, 1], physicsClientId=self.world.client)
        return float(st[0][0] + st[1][0])

    def contact_points(self, obj: SimObject) -> np.ndarray:
        """(K, 2) m in {G}: where the pins touch the object (closer than
        ``contact_distance``), as the physics reports them, projected on the plane."""
        d = float(self.cfg["gripper"]["contact_distance"])
        inv = np.linalg.inv(self.t_wg)
        pts = [(inv @ np.array([*cp[6], 1.0]))[:2] for k in (0, 1)
               for cp in pb.getClosestPoints(self.body, obj.body, d, linkIndexA=k,
                                             physicsClientId=self.world.client)]
        return np.array(pts).reshape(-1, 2)

    def pin_contacts(self, obj: SimObject) -> np.ndarray:
        """(4,) bool: which pins f1..f4 touch the object (within ``contact_distance``)."""
        d = float(self.cfg["gripper"]["contact_distance"])
        c = self.world.client
        pins = pins_from_params(self._params.as_array())
        out = np.zeros(4, bool)
        for k in (0, 1):
            for cp in pb.getClosestPoints(self.body, obj.body, d, linkIndexA=k,
                                          physicsClientId=c):
                x = (np.linalg.inv(self.t_wg) @ np.array([*cp[5], 1.0]))[0]
                i = 2 * k + int(np.argmin(np.abs(pins[2 * k:2 * k + 2, 0] - x)))
                out[i] = True
        return out

    # ------------------------------------------------------------------ the experiment
    def place(self, poly: np.ndarray, params: GripperParams, pose: tuple[float, float, float],
              rng: np.random.Generator | None = None,
              noise: tuple[float, float] | None = None, q_open: float | None = None,
              duration: float | None = None) -> SimObject:
        """Open the palms to ``q_open`` (default 4 mm beyond q), put the object at ``pose``
        in {G} (plus placement noise of std (m, rad) when ``rng`` is given), close with the
        force limit for ``duration`` s (default ``disturbance.settle_time``; 0: no step)."""
        params.validate(self.spec)
        self._params = params
        body = self._gripper_for(params)
        obj = self.object_for(poly)
        c = self.world.client
        q_hi = self.spec.ranges["q"][1]
        q_open = min(params.q + 0.004, q_hi) if q_open is None else float(q_open)
        if not params.q <= q_open <= q_hi:
            raise ValueError(f"q_open must lie in [q, q_max] = [{params.q}, {q_hi}] m, got "
                             f"{q_open}")
        for k in (0, 1):
            pb.resetJointState(body, k, q_open / 2, 0.0, physicsClientId=c)
            pb.setJointMotorControl2(body, k, pb.VELOCITY_CONTROL, targetVelocity=0.0,
                                     force=0.0, physicsClientId=c)
        x, y, gamma = pose
        if rng is not None:
            sd_xy, sd_g = noise if noise is not None else self.cfg["disturbance"]["placement_noise"]
            x, y = x + rng.normal(0, sd_xy), y + rng.normal(0, sd_xy)
            gamma = gamma + rng.normal(0, sd_g)
        set_frame_pose(self.world, obj,
                       self.t_wg @ translation(x, y, self.object_depth) @ rot_z(gamma))
        q_close = self.spec.ranges["q"][0]
        for k in (0, 1):  # the centre motors: force-limited position control, closing
            pb.setJointMotorControl2(body, k, pb.POSITION_CONTROL, targetPosition=q_close / 2,
                                     force=self.spec.max_effort, maxVelocity=self.spec.max_speed,
                                     positionGain=float(self.cfg["gripper"]["position_gain"]),
                                     velocityGain=1.0, physicsClientId=c)
        if duration is None:
            duration = float(self.cfg["disturbance"]["settle_time"])
        if duration > 0:
            self.world.step(self.world.steps_for(duration))
        return obj

    def close_on(self, poly: np.ndarray, p1: float, p2: float, r: float,
                 pose: tuple[float, float, float]) -> ClosedGrasp:
        """The cell's close without the arm: palms fully open (q_max) around the object at
        ``pose`` (x, y, gamma) in {G}, closed with the force limit for ``grasp.close_time``
        s. Measured: it reproduces the cell's contact outcome in 87 % of 100 policy grasps
        (median pose difference 0.07 mm, 0.3 deg) at ~0.05 s wall per close."""
        q_open = self.spec.ranges["q"][1]
        obj = self.place(poly, GripperParams(p1, p2, q_open, r), pose, q_open=q_open,
                         duration=float(self.cfg["grasp"]["close_time"]))
        contacts = tuple(bool(c) for c in self.pin_contacts(obj))
        return ClosedGrasp(contacts, tuple(float(v) for v in self.relative_pose(obj)),
                           self.q())

    def trial(self, poly: np.ndarray, params: GripperParams, pose: tuple[float, float, float],
              force_range: tuple[float, float], rng: np.random.Generator,
              duration: float | None = None) -> TrialResult:
        """One trial: place and close, push for ``duration`` s (config: 5 s), release, judge,
        then certify where the push left the grasp (:meth:`certify`)."""
        d = self.cfg["disturbance"]
        duration = float(d["duration"]) if duration is None else duration
        obj = self.place(poly, params, pose, rng)
        contacts = tuple(bool(c) for c in self.pin_contacts(obj))
        ref = self.relative_pose(obj)
        push = random_push(rng, force_range)
        worst = [0.0, 0.0]

        def watch() -> None:
            dp, dg = deviation(self.relative_pose(obj), ref)
            worst[:] = max(worst[0], dp), max(worst[1], dg)

        apply_push(self.world, obj.body, push, self.world.steps_for(duration), self.world.step,
                   every=self.world.steps_for(0.01), watch=watch)
        self.world.step(self.world.steps_for(float(d["settle_time"])))
        dp, dg = deviation(self.relative_pose(obj), ref)
        held = held_within(dp, dg, d)
        reached = GripperParams(params.p1, params.p2, self.q(), params.r)
        cert = self.certifier().certify(poly, reached, self.relative_pose(obj), rng)
        return TrialResult(held, (float(push.force[0]), float(push.force[1])), contacts, dp,
                           dg, max(worst[0], dp), max(worst[1], dg),
                           tuple(float(v) for v in ref), cert)

    def pin_centres(self) -> np.ndarray:
        """Pin axes f1..f4 in {G} (4, 2) m: the fixed slides at the measured palm positions."""
        st = pb.getJointStates(self.body, [0, 1], physicsClientId=self.world.client)
        pins = pins_from_params(self._params.as_array())
        pins[:2, 1], pins[2:, 1] = st[0][0], -st[1][0]   # palm 1 moves along +y, palm 2 -y
        return pins

    @classmethod
    def certification_rig(cls, sim_config: dict[str, Any] | None = None) -> DisturbanceRig:
        """The frictionless rig that certifies grasps: ``near_zero`` friction, solved with
        ``certification.solver_iterations`` (``config/sim.yaml``) instead of the cell's,
        each pin ``certification.pin_segments`` stacked cylinders."""
        cfg = copy.deepcopy(sim_config or config.load("sim"))
        cfg["physics"]["solver_iterations"] = int(cfg["certification"]["solver_iterations"])
        return cls("near_zero", cfg, int(cfg["certification"]["pin_segments"]))

    def certifier(self) -> DisturbanceRig:
        """The rig that certifies this rig's grasps: itself when it is a
        :meth:`certification_rig`, else one built on first use (closed with this one)."""
        phys, cert = self.cfg["physics"], self.cfg["certification"]
        if (self.friction == "near_zero"
                and phys["solver_iterations"] == cert["solver_iterations"]
                and self.pin_segments == cert["pin_segments"]):
            return self
        if self._certifier is None:
            self._certifier = DisturbanceRig.certification_rig(self.cfg)
        return self._certifier

    def certify(self, poly: np.ndarray, params: GripperParams,
                pose: tuple[float, float, float], rng: np.random.Generator) -> Certification:
        """Certify a reached grasp (:mod:`fourpin.sim.push`): ``params`` (p1, p2, q, r) m as
        measured and the object's ``pose`` (x, y, gamma) in {G}, where the physics left
        them. On this frictionless rig the object is put back at ``pose`` between the
        palms at the reached q: the closure of the contacts there is judged; the palms then
        squeeze it with their force limit and the two pushes, with the weight carried, are
        judged against ``pose``. Directions and points from ``rng``. (Closing again from
        wider palms would test a new close, not the reached grasp: a pin meeting a seam of
        the convex pieces then slips into the object now and then, measured.)
        """
        if self.friction != "near_zero":
            raise ValueError("certification needs a near_zero rig: use certifier()")
        rg = self.spec.ranges
        p = GripperParams(*(float(np.clip(v, *rg[n]))
                            for n, v in zip(("p1", "p2", "q", "r"), params.as_array(),
                                            strict=True)))
        obj = self.place(poly, p, pose, q_open=p.q, duration=0.0)
        ref = np.asarray(pose, float)
        touching = self.pin_contacts(obj)                     # the contacts reached
        centres = P.inverse_transform_points(self.pin_centres(), *ref)
        closure = pins_form_closure(obj.polygon, centres,
                                    P.inverse_transform_points(self.contact_points(obj), *ref))
        self.world.step(self.world.steps_for(float(self.cfg["disturbance"]["settle_time"])))
        now = self.relative_pose(obj)
        pushes = certify_pushes(self.world, obj, lambda: self.relative_pose(obj),
                                self.world.step, rng, ref)
        ok = closure and len(pushes) == 2 and all(o.held for o in pushes)
        return Certification(bool(ok), bool(closure), tuple(bool(t) for t in touching),
                             deviation(now, ref), pushes)

    def close(self) -> None:
        """Release the physics client, temporary files and the certifier."""
        if self._certifier is not None:
            self._certifier.close()
        self.objects.close()
        self.world.close()
