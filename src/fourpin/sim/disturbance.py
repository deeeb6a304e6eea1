"""The prototype experiment of Table 1 (paper Sec. 4.2): does a grasp hold under a push?

The gripper is fixed above the table with its approach axis pointing down, the object
stands on the table between the open pins, put (by hand, as in the paper: a reset, not a
grasp) at the planned pose in {G} with a small placement error; the centre motors then
close the palms with their force limit and the object settles into its form-closure
state. A constant planar force of random direction and magnitude uniform in a range acts
at the object's centre of mass for ``disturbance.duration`` s (5 s), then is released.
Success: the object's pose relative to {G} after the release moved less than
``threshold_position`` m and ``threshold_angle`` rad from the settled pose.

Friction modes: ``"normal"`` uses the documented pin/table coefficients
(``config/sim.yaml``); ``"near_zero"`` sets pins, table and object to ``near_zero`` so the
only thing able to resist a planar force is the pins' geometry (form). Gravity stays on in
both: the column's weight (along its axis) is carried by the table, which cannot resist
planar motion once frictionless, so the planar hold is by form alone. SI units.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
import pybullet as pb

from fourpin import polygon as P
from fourpin.gripper import GripperParams, default_spec
from fourpin.sim.gripper import FourPinGripper
from fourpin.sim.objects import (
    ObjectFactory,
    SimObject,
    frame_pose,
    planar_pose,
    pose_in_frame,
    set_frame_pose,
)
from fourpin.sim.pybullet_world import FLIP_X, World, rot_z, translation

FRICTION_MODES = ("normal", "near_zero")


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

    def to_json(self) -> dict[str, Any]:
        """Plain-JSON dict of the result."""
        d = asdict(self)
        d["contacts"] = [bool(c) for c in self.contacts]
        return d


class DisturbanceRig:
    """A fixed, downward-pointing gripper over a table: runs disturbance trials."""

    def __init__(self, friction: str = "normal", world: World | None = None) -> None:
        """Build the rig; ``friction`` is ``"normal"`` or ``"near_zero"``."""
        if friction not in FRICTION_MODES:
            raise ValueError(f"friction must be one of {FRICTION_MODES}, got {friction!r}")
        self.world = world or World()
        self.cfg = self.world.cfg
        self.friction = friction
        self.table = self.world.add_table()
        h = float(self.world.objects_cfg["height"])
        g = self.cfg["gripper"]
        pin_len = default_spec().pin_length
        clearance = float(self.cfg["grasp"]["pin_tip_clearance"])
        # {G} above the table so the pin tips end `clearance` above the table top
        self.t_wg = translation(0.0, 0.0, clearance + pin_len) @ FLIP_X
        self.object_depth = clearance + pin_len - h  # object top face below {G}, m
        t_base = self.t_wg @ translation(0.0, 0.0, -float(g["housing_height"]))
        self.body = self.world.load_urdf("fourpin_gripper", t_base, fixed=True)
        self.gripper = FourPinGripper(self.world, self.body)
        self.objects = ObjectFactory(self.world)
        self._obj: SimObject | None = None
        self._poly_key: bytes | None = None
        mu = self.cfg["friction"]
        if friction == "near_zero":
            self.gripper.set_pin_friction(float(mu["near_zero"]))
            self.world.set_friction(self.table, -1, float(mu["near_zero"]))

    def object_for(self, poly: np.ndarray) -> SimObject:
        """The rig's object body for this cross-section (re-spawned when it changes)."""
        poly = P.as_polygon(poly)
        key = poly.tobytes()
        if self._obj is None or key != self._poly_key:
            if self._obj is not None:
                self.objects.remove(self._obj)
            mu = float(self.cfg["friction"]["near_zero"]) if self.friction == "near_zero" \
                else None
            self._obj = self.objects.spawn(poly, (0.0, 0.3, 0.0), friction=mu)
            self._poly_key = key
        return self._obj

    def relative_pose(self, obj: SimObject) -> np.ndarray:
        """Object pose (x, y, gamma) in {G} now."""
        return planar_pose(pose_in_frame(self.gripper.frame_pose(),
                                         frame_pose(self.world, obj)))

    def place(self, poly: np.ndarray, params: GripperParams, pose: tuple[float, float, float],
              rng: np.random.Generator | None = None, noise: tuple[float, float] | None = None
              ) -> SimObject:
        """Open the palms 4 mm beyond q, put the object at ``pose`` in {G} (plus placement
        noise of std (m, rad)), then close the palms with the force limit and settle."""
        spec = default_spec()
        obj = self.object_for(poly)
        q_open = min(params.q + 0.004, spec.ranges["q"][1])
        self.gripper.reset(GripperParams(params.p1, params.p2, q_open, params.r))
        x, y, gamma = pose
        if rng is not None:
            sd_xy, sd_g = noise if noise is not None else self.cfg["disturbance"]["placement_noise"]
            x, y = x + rng.normal(0, sd_xy), y + rng.normal(0, sd_xy)
            gamma = gamma + rng.normal(0, sd_g)
        t_go = translation(x, y, self.object_depth) @ rot_z(gamma)
        set_frame_pose(self.world, obj, self.t_wg @ t_go)
        self.world.step(2)  # let contacts with the table form before the squeeze
        q_close = spec.ranges["q"][0]
        self.gripper.command(GripperParams(params.p1, params.p2, q_close, params.r))
        self.world.step(self.world.steps_for(float(self.cfg["disturbance"]["settle_time"])))
        return obj

    def trial(self, poly: np.ndarray, params: GripperParams, pose: tuple[float, float, float],
              force_range: tuple[float, float], rng: np.random.Generator,
              duration: float | None = None) -> TrialResult:
        """One trial: place and close, push for ``duration`` s (config: 5 s), release, judge."""
        d = self.cfg["disturbance"]
        duration = float(d["duration"]) if duration is None else duration
        obj = self.place(poly, params, pose, rng)
        contacts = tuple(bool(c) for c in self.gripper.pin_contacts(obj.body))
        ref = self.relative_pose(obj)
        magnitude = rng.uniform(*force_range)
        angle = rng.uniform(-np.pi, np.pi)
        force = magnitude * np.array([np.cos(angle), np.sin(angle), 0.0])
        max_dp, max_dg = 0.0, 0.0
        c = self.world.client
        check_every = max(1, self.world.steps_for(0.01))
        for k in range(self.world.steps_for(duration)):
            pos, _ = pb.getBasePositionAndOrientation(obj.body, physicsClientId=c)
            pb.applyExternalForce(obj.body, -1, force.tolist(), pos, pb.WORLD_FRAME,
                                  physicsClientId=c)
            self.world.step()
            if k % check_every == 0:
                dp, dg = deviation(self.relative_pose(obj), ref)
                max_dp, max_dg = max(max_dp, dp), max(max_dg, dg)
        self.world.step(self.world.steps_for(float(d["settle_time"])))
        dp, dg = deviation(self.relative_pose(obj), ref)
        held = bool(dp < float(d["threshold_position"]) and dg < float(d["threshold_angle"]))
        return TrialResult(held, (float(force[0]), float(force[1])), contacts, dp, dg,
                           max(max_dp, dp), max(max_dg, dg), tuple(float(v) for v in ref))

    def close(self) -> None:
        """Release the physics client and temporary files."""
        self.objects.close()
        self.world.close()


def deviation(pose: np.ndarray, ref: np.ndarray) -> tuple[float, float]:
    """(planar distance m, |angle difference| rad) between two (x, y, gamma) poses."""
    dg = (pose[2] - ref[2] + np.pi) % (2 * np.pi) - np.pi
    return float(np.hypot(pose[0] - ref[0], pose[1] - ref[1])), float(abs(dg))
