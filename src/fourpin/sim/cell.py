"""The grasping cell: UR5e + four-pin gripper + table + one object, in one DIRECT world.

Public API for the ROS ``sim_node`` and the evaluators (all SI units, frames as in the
contract; {W} has z up with the UR5e base at its origin on the table top):

- ``reset()``, ``spawn_object(polygon or name, pose)``, ``step(n)``,
- ``camera_image(size)``, ``camera_model(size)``, ``joint_state()``,
- ``follow_trajectory(names, times, positions)``, ``set_arm_targets(q6)``,
- ``command_gripper(p1, p2, q, r, max_effort)``,
- ``move_to_view(x, y)``, ``view_frame()``, ``execute_grasp(params, pose, frame)``,
- ``disturb(force_range, rng, duration)``, ``certify(rng)``, ``object_pose_in_gripper()``.

Grasps are executed by the motors only: the arm follows IK trajectories, the palms close
with their force limit, the object moves only through contacts (no teleporting).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from fourpin import kinematics, shapes
from fourpin import polygon as P
from fourpin.frames import FLIP_X, rot_z, translation
from fourpin.gripper import JOINT_NAMES as GRIPPER_JOINTS
from fourpin.gripper import GripperParams, default_spec
from fourpin.planar import deviation
from fourpin.sim import gripper as G
from fourpin.sim import ur5e
from fourpin.sim.camera import InHandCamera
from fourpin.sim.disturbance import DisturbanceRig
from fourpin.sim.objects import (
    ObjectFactory,
    SimObject,
    frame_pose,
    planar_pose,
    pose_in_frame,
)
from fourpin.sim.push import Certification, apply_push, random_push
from fourpin.sim.pybullet_world import World
from fourpin.vision.camera import CameraModel

JOINT_NAMES = kinematics.JOINT_NAMES + GRIPPER_JOINTS
"""Joint-state order: the six UR5e joints, then the gripper's six."""


@dataclass(frozen=True)
class JointState:
    """Names, positions (rad or m), velocities (rad/s or m/s), efforts (N m or N)."""

    names: tuple[str, ...]
    positions: np.ndarray
    velocities: np.ndarray
    efforts: np.ndarray


@dataclass(frozen=True)
class GraspOutcome:
    """Result of :meth:`GraspCell.execute_grasp` (SI units)."""

    success: bool                    # all pins touched, object lifted and held still
    params: tuple[float, float, float, float]  # (p1, p2, q, r) executed (maybe the twin)
    pose: tuple[float, float, float]  # planned object pose in the executed {G}
    contacts: tuple[bool, ...]       # pins touching the object after closing
    lifted: bool                     # the object rose with the gripper
    in_hand: bool                    # lifted and held within hold_threshold, any contacts
    q: float                         # m, palm distance measured after closing
    pose_in_gripper: tuple[float, float, float]  # object pose in {G} after closing
    pose_error: tuple[float, float]  # (m, rad) closed pose vs the planned pose
    lift_drift: tuple[float, float]  # (m, rad) object motion in {G} during the lift
    message: str

    def to_json(self) -> dict[str, Any]:
        """Plain-JSON dict of the outcome."""
        d = asdict(self)
        d["contacts"] = [bool(c) for c in self.contacts]
        return d


class GraspCell:
    """The simulated cell; one instance owns one physics client."""

    def __init__(self, sim_config: dict[str, Any] | None = None,
                 camera: CameraModel | None = None) -> None:
        """Build the world, the table and the robot at its home pose."""
        self.world = World(sim_config=sim_config)
        self.cfg = self.world.cfg
        self.spec = default_spec()
        self.table = self.world.add_table()
        arm = self.cfg["arm"]
        self.base_pose = translation(*arm["base_xyz"]) @ rot_z(float(arm["base_yaw"]))
        self.robot = self.world.load_urdf("ur5e_fourpin", self.base_pose, fixed=True)
        self.arm = ur5e.UR5e(self.world.client, self.robot, self.base_pose,
                             float(arm["position_gain"]), float(arm["velocity_gain"]))
        self.gripper = G.FourPinGripper(self.world, self.robot, self.spec)
        self.camera = InHandCamera(self.world, camera)
        self.objects = ObjectFactory(self.world)
        self.object: SimObject | None = None
        self._certifier: DisturbanceRig | None = None
        self.t_flange_g = translation(0, 0, float(self.cfg["gripper"]["housing_height"]))
        self.reset()

    # ------------------------------------------------------------------ state
    def reset(self) -> None:
        """Arm at home, gripper fully open, object removed."""
        self.arm.reset(np.asarray(self.cfg["arm"]["home"], float))
        self.gripper.reset(self.open_params())
        if self.object is not None:
            self.objects.remove(self.object)
            self.object = None

    def open_params(self, p1: float | None = None, p2: float | None = None,
                    r: float | None = None) -> GripperParams:
        """(p1, p2, q_max, r): palms fully open (defaults: mid spreads, r = 0), metres."""
        rg = self.spec.ranges
        mid = (rg["p1"][0] + rg["p1"][1]) / 2
        return GripperParams(mid if p1 is None else p1, mid if p2 is None else p2,
                             rg["q"][1], 0.0 if r is None else r)

    def spawn_object(self, polygon: np.ndarray | str,
                     pose: tuple[float, float, float] | None = None,
                     rng: np.random.Generator | None = None) -> SimObject:
        """Replace the object: a named shape or a polygon, standing at world pose
        (x, y, theta) (random in ``objects.spawn_area`` when None)."""
        poly = shapes.get(polygon) if isinstance(polygon, str) else P.as_polygon(polygon)
        if self.object is not None:
            self.objects.remove(self.object)
        if pose is None:
            pose = self.objects.random_pose(rng or np.random.default_rng())
        self.object = self.objects.spawn(poly, pose)
        self.world.step(self.world.steps_for(0.05))  # settle onto the table
        return self.object

    @property
    def time(self) -> float:
        """Simulated time, s."""
        return self.world.time

    def step(self, n: int = 1) -> None:
        """Advance ``n`` physics steps, playing the arm's trajectory."""
        for _ in range(int(n)):
            self.arm.update(self.world.time)
            self.gripper.update()
            self.world.step()

    def joint_state(self) -> JointState:
        """Joint state in ``JOINT_NAMES`` order."""
        return JointState(
            JOINT_NAMES,
            np.concatenate([self.arm.joint_positions(), self.gripper.joint_positions()]),
            np.concatenate([self.arm.joint_velocities(), self.gripper.joint_velocities()]),
            np.concatenate([self.arm.joint_efforts(), self.gripper.joint_efforts()]))

    # ------------------------------------------------------------------ camera
    def camera_model(self, size: int | None = None) -> CameraModel:
        """Intrinsics of the in-hand camera (for CameraInfo), optionally resized."""
        return self.camera.intrinsics(size)

    def camera_image(self, size: int | None = None) -> np.ndarray:
        """(H, W, 3) uint8 RGB from the in-hand camera (256 px default, ``size`` smaller)."""
        return self.camera.render(self.gripper.camera_pose(), size)

    # ------------------------------------------------------------------ commands
    def set_arm_targets(self, q: np.ndarray) -> None:
        """Hold the arm at joint positions ``q`` (6,) rad (cancels a running trajectory)."""
        self.arm.follow(kinematics.Trajectory(np.array([0.0]), np.asarray(q, float)[None]),
                        self.world.time)

    def follow_trajectory(self, names: list[str] | tuple[str, ...], times: np.ndarray,
                          positions: np.ndarray) -> None:
        """Play a JointTrajectory: ``names`` (the six UR5e joints, any order), ``times``
        (K,) s from now, ``positions`` (K, len(names)) rad. Raises ValueError for unknown
        or missing joints, bad shapes, or points exceeding the UR speed limit."""
        names = list(names)
        if sorted(names) != sorted(kinematics.JOINT_NAMES):
            raise ValueError(f"trajectory must name the six UR5e joints {kinematics.JOINT_NAMES}, "
                             f"got {names}")
        pos = np.asarray(positions, float)
        if pos.ndim != 2 or pos.shape[1] != len(names):
            raise ValueError(f"positions must be (K, {len(names)}), got {pos.shape}")
        order = [names.index(n) for n in kinematics.JOINT_NAMES]
        traj = kinematics.Trajectory(np.asarray(times, float), pos[:, order])
        if not traj.velocity_ok(self.arm.joint_positions()):
            raise ValueError("trajectory exceeds the UR5e joint speed limit (3.1416 rad/s)")
        self.arm.follow(traj, self.world.time)

    def command_gripper(self, p1: float, p2: float, q: float, r: float,
                        max_effort: float | None = None) -> None:
        """Drive the gripper to (p1, p2, q, r) m; the centre motors push <= max_effort N."""
        self.gripper.command(GripperParams(p1, p2, q, r), max_effort)

    # ------------------------------------------------------------------ motion
    def gripper_pose(self) -> np.ndarray:
        """World pose T_WG (4, 4) of {G}."""
        return self.gripper.frame_pose()

    def gripper_ik(self, t_wg: np.ndarray, seed: np.ndarray | None = None) -> np.ndarray:
        """Arm joint angles putting {G} at world pose ``t_wg`` (4, 4)."""
        return self.arm.ik_world(t_wg @ np.linalg.inv(self.t_flange_g), seed)

    def move_gripper(self, t_wg: np.ndarray, straight: bool = False,
                     speed: float | None = None, settle: float = 0.3) -> float:
        """Move {G} to ``t_wg`` and wait (stepping physics); return the final position
        error (m). ``straight`` follows a Cartesian line (approach and lift) at 0.1 m/s,
        otherwise a joint-space move at ``arm.max_joint_speed``."""
        q0 = self.arm.joint_positions()
        if straight:
            p0 = self.gripper_pose()[:3, 3]
            n = max(2, int(np.ceil(np.linalg.norm(t_wg[:3, 3] - p0) / 0.01)) + 1)
            qs, seed = [], q0
            for s in np.linspace(0, 1, n)[1:]:
                t = t_wg.copy()
                t[:3, 3] = p0 + s * (t_wg[:3, 3] - p0)
                seed = self.gripper_ik(t, seed)
                qs.append(seed)
            dist = np.linalg.norm(t_wg[:3, 3] - p0)
            duration = max(dist / (speed or 0.1), 0.05)
            traj = kinematics.Trajectory(np.linspace(0, duration, n)[1:], np.array(qs))
        else:
            goal = self.gripper_ik(t_wg, q0)
            speed = speed or float(self.cfg["arm"]["max_joint_speed"])
            traj = kinematics.Trajectory.linear(q0, goal, speed)
        self.arm.follow(traj, self.world.time)
        self.step(self.world.steps_for(traj.duration + settle))
        return float(np.linalg.norm(self.gripper_pose()[:3, 3] - t_wg[:3, 3]))

    def view_pose(self, x: float, y: float) -> np.ndarray:
        """T_WG with the camera looking down at (x, y), the object top at view_distance."""
        h = float(self.world.objects_cfg["height"])
        d = self.camera.model.view_distance
        return translation(x, y, h + d) @ FLIP_X

    def move_to_view(self, x: float | None = None, y: float | None = None) -> float:
        """Open the gripper and put the camera above (x, y) (default: the spawn area's
        centre) for a top view; returns the arm's position error, m."""
        a = self.cfg["objects"]["spawn_area"]
        x = float(np.mean(a["x"])) if x is None else x
        y = float(np.mean(a["y"])) if y is None else y
        self.gripper.command(self.open_params())
        return self.move_gripper(self.view_pose(x, y))

    def view_frame(self) -> np.ndarray:
        """World pose of the frame a polygon recovered from ``camera_image()`` is in.

        ``fourpin.vision.contour.polygon_from_image`` returns the cross-section in {G}
        coordinates on the object-top plane: this is {G} moved to that plane.
        """
        return self.gripper.camera_pose() @ translation(0, 0, self.camera.model.view_distance)

    # ------------------------------------------------------------------ grasping
    def grasp_frame(self, pose: tuple[float, float, float], frame: np.ndarray) -> np.ndarray:
        """T_WG that puts the polygon's frame ``frame`` (world, 4x4, z down on the top face)
        at ``pose`` (x, y, gamma) in {G}, with the pin tips at ``pin_tip_clearance``."""
        depth = self._object_depth()
        return frame @ np.linalg.inv(translation(pose[0], pose[1], depth) @ rot_z(pose[2]))

    def _object_depth(self) -> float:
        """Distance from {G} down to the object's top face while grasping, m."""
        h = float(self.world.objects_cfg["height"])
        return float(self.cfg["grasp"]["pin_tip_clearance"]) + self.spec.pin_length - h

    def execute_grasp(self, params: GripperParams, pose: tuple[float, float, float],
                      frame: np.ndarray | None = None, max_effort: float | None = None,
                      lift_failed: bool = True) -> GraspOutcome:
        """Grasp the object: approach, set p1, p2, r, close q with the force limit, check
        contacts, lift. ``lift_failed=False`` stops before the lift when not all pins touch
        (the gripper stays closed where it is: :meth:`release` it to try again).

        ``pose`` (x, y, gamma) is the planned object pose in {G}; ``frame`` the world pose of
        the frame the planned polygon is expressed in: the spawned object's frame (default,
        ground truth) or ``view_frame()`` for a polygon recovered from the camera image.
        The grasp or its twin with {G} turned by pi (palms swapped) is executed, whichever
        needs less wrist rotation; the outcome reports which.
        """
        if self.object is None:
            raise ValueError("no object spawned: call spawn_object first")
        params.validate(self.spec)
        obj = self.object
        frame = frame_pose(self.world, obj) if frame is None else np.asarray(frame, float)
        g = self.cfg["grasp"]
        params, pose, t_grasp = self._nearest_symmetric(params, pose, frame)
        t_above = translation(0, 0, float(g["approach_height"])) @ t_grasp
        # open to (p1, p2, q_max, r) while moving above the grasp
        self.gripper.command(self.open_params(params.p1, params.p2, params.r))
        err = self.move_gripper(t_above)
        self.move_gripper(t_grasp, straight=True)
        # close the centre axes: target the smallest q, stopped by the object
        self.gripper.command(GripperParams(params.p1, params.p2, self.spec.ranges["q"][0],
                                           params.r), max_effort)
        self.step(self.world.steps_for(float(g["close_time"])))
        contacts = tuple(bool(c) for c in self.gripper.pin_contacts(obj.body))
        q_meas = float(self.gripper.params().q)
        closed = self.object_pose_in_gripper()
        dpose = deviation(closed, np.asarray(pose, float))
        lift = lift_failed or all(contacts)
        lifted, held, drift = False, False, (0.0, 0.0)
        if lift:
            z0 = frame_pose(self.world, obj)[2, 3]
            self.move_gripper(translation(0, 0, float(g["lift_height"])) @ t_grasp,
                              straight=True)
            lifted_by = frame_pose(self.world, obj)[2, 3] - z0
            drift = deviation(self.object_pose_in_gripper(), closed)
            lifted = bool(lifted_by > 0.8 * float(g["lift_height"]))
            held = drift[0] < float(g["hold_threshold"])
        in_hand = bool(lifted and held)
        success = bool(all(contacts) and in_hand)
        msg = ("grasped and lifted" if success else
               "not all pins touch the object" + ("" if lift else " (not lifted)")
               if not all(contacts) else
               "object did not follow the lift" if not lifted else "object slipped in the hand")
        if err > 0.002:
            msg += f" (arm reached the pre-grasp within {err * 1000:.1f} mm only)"
        return GraspOutcome(success, tuple(float(v) for v in params.as_array()),
                            tuple(float(v) for v in pose), contacts, lifted, in_hand, q_meas,
                            tuple(float(v) for v in closed), dpose, drift, msg)

    def release(self) -> None:
        """Open the palms to q_max where they are (p1, p2, r kept) and back the gripper
        straight up by ``grasp.approach_height``, clear of the object: after a close that
        is not lifted."""
        g = self.cfg["grasp"]
        p = self.gripper.target  # as commanded: measured spreads may sit a hair off range
        self.gripper.command(self.open_params(p.p1, p.p2, p.r))
        self.step(self.world.steps_for(float(g["close_time"])))
        self.move_gripper(translation(0, 0, float(g["approach_height"])) @ self.gripper_pose(),
                          straight=True)

    def _nearest_symmetric(self, params: GripperParams, pose: tuple[float, float, float],
                           frame: np.ndarray
                           ) -> tuple[GripperParams, tuple[float, float, float], np.ndarray]:
        """The grasp, or its twin with {G} turned by pi about z_G, whichever the wrist
        reaches with less rotation: turning {G} by pi swaps the palms, so (p1, p2, q, r) at
        (x, y, gamma) is the same grasp as (p2, p1, q, r) at (-x, -y, gamma + pi)."""
        twin = (GripperParams(params.p2, params.p1, params.q, params.r),
                (-pose[0], -pose[1], pose[2] + np.pi))
        q0 = self.arm.joint_positions()
        best, cost = None, np.inf
        for prm, ps in ((params, tuple(pose)), twin):
            t = self.grasp_frame(ps, frame)
            try:
                q = self.gripper_ik(translation(0, 0, 0.1) @ t, q0)
            except ValueError:
                continue
            c = float(np.abs(q - q0)[5])
            if c < cost:
                best, cost = (prm, ps, t), c
        if best is None:
            raise ValueError("grasp pose out of the UR5e's reach (both gripper yaws)")
        return best

    def object_pose_in_gripper(self) -> np.ndarray:
        """Object pose (x, y, gamma) in {G} (m, m, rad)."""
        if self.object is None:
            raise ValueError("no object spawned")
        return planar_pose(pose_in_frame(self.gripper_pose(), frame_pose(self.world,
                                                                          self.object)))

    def object_world_pose(self) -> np.ndarray:
        """Object frame pose (x, y, theta) in {W}: position of the top-face origin, angle of
        its x axis about z_W."""
        if self.object is None:
            raise ValueError("no object spawned")
        t = frame_pose(self.world, self.object)
        return np.array([t[0, 3], t[1, 3], np.arctan2(t[1, 0], t[0, 0])])

    def disturb(self, force_range: tuple[float, float], rng: np.random.Generator,
                duration: float | None = None) -> bool:
        """Push the held object with a constant planar force (random direction, magnitude
        uniform in ``force_range`` N) for ``duration`` s (config: 5 s); True when its pose
        in {G} moved less than the disturbance thresholds."""
        if self.object is None:
            raise ValueError("no object spawned")
        d = self.cfg["disturbance"]
        duration = float(d["duration"]) if duration is None else duration
        ref = self.object_pose_in_gripper()
        apply_push(self.world, self.object.body, random_push(rng, force_range),
                   self.world.steps_for(duration), self.step)
        self.step(self.world.steps_for(float(d["settle_time"])))
        dp, dg = deviation(self.object_pose_in_gripper(), ref)
        return bool(dp < float(d["threshold_position"]) and dg < float(d["threshold_angle"]))

    def certify(self, rng: np.random.Generator) -> Certification:
        """Certify the grasp of the held object where the physics left it: the measured
        gripper parameters and object pose in {G}, closed again and pushed at and off the
        CoM without friction (:meth:`DisturbanceRig.certify`). The cell is not changed."""
        if self.object is None:
            raise ValueError("no object spawned")
        if self._certifier is None:
            self._certifier = DisturbanceRig("near_zero", self.cfg)
        pose = tuple(float(v) for v in self.object_pose_in_gripper())
        return self._certifier.certify(self.object.polygon, self.gripper.params(), pose, rng)

    def close(self) -> None:
        """Release the physics client, temporary files and the certification rig."""
        if self._certifier is not None:
            self._certifier.close()
        self.objects.close()
        self.world.close()

