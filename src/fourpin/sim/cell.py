"""The grasping cell: UR5e + four-pin gripper + table + one object, in one DIRECT world.

Public API for the ROS ``sim_node`` and the evaluators (all SI units, frames as in the
contract; {W} has z up with the UR5e base at its origin on the table top):

- ``reset()``, ``spawn_object(polygon or name, pose)``, ``step(n)``,
- ``camera_image(size)``, ``camera_model(size)``, ``joint_state()``,
- ``follow_trajectory(names, times, positions)``, ``set_arm_targets(q6)``,
  ``set_speed_scaling(s)`` (the UR's speed slider), ``arm_reference()``, ``brake()``,
- ``command_gripper(params, max_effort)``, ``object_pose_in_gripper()``;
- ``push_steps(push, duration)``, ``certification(seed)``: a push one physics step at a
  time and a certification to run in another process, so that a real-time host (sim_node)
  keeps the world moving while they run;
- and the :class:`fourpin.sequence.Cell` interface the grasp sequence runs on in-process
  (``follow``, ``wait``, ``touch``, ``push``, ``certify``, ...), the same sequence that
  grasp_node runs through the ROS graph.

Grasps are executed by the motors only: the arm follows IK trajectories, the palms close
with their force limit, the object moves only through contacts (no teleporting).
"""

from __future__ import annotations

from collections.abc import Generator, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from fourpin import kinematics, shapes
from fourpin import polygon as P
from fourpin.forces import Certification, Push
from fourpin.gripper import JOINT_NAMES as GRIPPER_JOINTS
from fourpin.gripper import GripperParams, default_spec, open_params
from fourpin.planar import deviation
from fourpin.robot_model import CELL_URDF
from fourpin.sim import gripper as G
from fourpin.sim import ur5e
from fourpin.sim.camera import InHandCamera
from fourpin.sim.disturbance import DisturbanceRig
from fourpin.sim.objects import (
    VISUAL_SLAB,
    ObjectFactory,
    SimObject,
    frame_pose,
    planar_pose,
    pose_in_frame,
)
from fourpin.sim.push import exhaust, push_steps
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
class CertificationJob:
    """A grasp read from a cell, to certify (:meth:`GraspCell.certification`); picklable."""

    sim_config: dict[str, Any]
    polygon: np.ndarray
    params: GripperParams
    pose: tuple[float, float, float]   # the object in {G}
    seed: int | tuple[int, ...]

    def run(self, rig: DisturbanceRig) -> Certification:
        """Certify on ``rig`` (a :meth:`DisturbanceRig.certification_rig`)."""
        return rig.certify(self.polygon, self.params, self.pose,
                           np.random.default_rng(self.seed))

    def __call__(self) -> Certification:
        """Certify on this process's own certification rig (built on first use)."""
        return self.run(_certification_rig(self.sim_config))


_process_rig: DisturbanceRig | None = None   # CertificationJob's, one per process


def _certification_rig(sim_config: dict[str, Any]) -> DisturbanceRig:
    global _process_rig
    if _process_rig is None:
        _process_rig = DisturbanceRig.certification_rig(sim_config)
    return _process_rig


def prepare_certification(sim_config: dict[str, Any]) -> None:
    """Build this process's certification rig for :class:`CertificationJob` now (a worker
    process before its first job)."""
    _certification_rig(sim_config)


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
        self.arm_model = kinematics.ArmModel.from_config(self.cfg)
        self.robot = self.world.load_urdf(CELL_URDF, self.arm_model.base, fixed=True)
        self.arm = ur5e.UR5e(self.world.client, self.robot, self.arm_model.base,
                             float(arm["position_gain"]), float(arm["velocity_gain"]))
        self.gripper = G.FourPinGripper(self.world, self.robot, self.spec)
        self.camera = InHandCamera(self.world, camera)
        self.objects = ObjectFactory(self.world)
        self.object: SimObject | None = None
        self._certifier: DisturbanceRig | None = None
        self.reset()

    # ------------------------------------------------------------------ state
    def reset(self) -> None:
        """Arm at home, gripper fully open, object removed."""
        self.arm.reset(np.asarray(self.cfg["arm"]["home"], float))
        self.gripper.reset(open_params(spec=self.spec))
        if self.object is not None:
            self.objects.remove(self.object)
            self.object = None

    def prepare_object(self, polygon: np.ndarray) -> np.ndarray:
        """Check ``polygon`` (ValueError) and write the files that :meth:`spawn_object`
        loads; the polygon as spawn_object takes it. No PyBullet call, so it may run beside
        the physics: a first 512-vertex polygon spends ~0.1 s here, its spawn then ~0.02 s."""
        poly = P.as_polygon(polygon)
        for height in (self.objects.height, VISUAL_SLAB):
            self.objects.obj_file(poly, height)
        return poly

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

    def camera_rgbd(self) -> tuple[np.ndarray, np.ndarray]:
        """(:meth:`camera_image`, its registered depth image (H, W) float32 m), one drawing
        (:meth:`fourpin.sim.camera.InHandCamera.render_rgbd`)."""
        return self.camera.render_rgbd(self.gripper.camera_pose())

    # ------------------------------------------------------------------ commands
    @property
    def speed_scaling(self) -> float:
        """The fraction (0, 1] of their own speed at which trajectories play."""
        return self.arm.speed_scaling

    def set_speed_scaling(self, scaling: float) -> None:
        """Play trajectories ``scaling`` (0, 1] x slower from now on, the running one too: its
        time advances ``scaling`` s per simulated s (the UR's speed slider)."""
        self.arm.set_speed_scaling(scaling, self.world.time)

    def arm_reference(self) -> ur5e.Reference:
        """Where the arm's trajectory wants it now (:class:`fourpin.sim.ur5e.Reference`)."""
        return self.arm.reference(self.world.time)

    def brake(self, max_acceleration: float) -> kinematics.Trajectory:
        """Stop the arm from its measured state, each joint decelerating within
        ``max_acceleration`` rad/s^2 (:meth:`kinematics.Trajectory.stopping`), then hold
        there; played at full speed whatever the speed scaling. Returns the stop."""
        stop = kinematics.Trajectory.stopping(self.arm.joint_positions(),
                                              self.arm.joint_velocities(), max_acceleration)
        self.arm.follow(stop, self.world.time, scaled=False)
        return stop

    def stop_arm(self) -> str:
        """Brake the arm within ``arm.max_acceleration`` and step until it has stopped;
        what was measured (the grasp sequence's safe stop)."""
        stop = self.brake(float(self.cfg["arm"]["max_acceleration"]))
        self.step(self.world.steps_for(stop.duration + 0.02))
        return (f"arm stopped (measured joint speed "
                f"{float(np.abs(self.arm.joint_velocities()).max()):.1e} rad/s)")

    def set_arm_targets(self, q: np.ndarray) -> None:
        """Hold the arm at joint positions ``q`` (6,) rad (cancels a running trajectory)."""
        self.arm.follow(kinematics.Trajectory(np.array([0.0]), np.asarray(q, float)[None]),
                        self.world.time)

    def follow_trajectory(self, names: list[str] | tuple[str, ...], times: np.ndarray,
                          positions: np.ndarray) -> kinematics.Trajectory:
        """Play a JointTrajectory: ``names`` (the six UR5e joints, any order), ``times``
        (K,) s from now, ``positions`` (K, len(names)) rad; returns the trajectory played.
        Raises ValueError for unknown or missing joints, bad shapes, or points exceeding
        the UR speed limit."""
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
        return traj

    def command_gripper(self, params: GripperParams, max_effort: float | None = None) -> None:
        """Drive the gripper to (p1, p2, q, r) m; the centre motors push <= max_effort N."""
        self.gripper.command(params, max_effort)

    def commanded(self) -> GripperParams:
        """The gripper's last command (p1, p2, q, r), metres."""
        return self.gripper.target

    # ------------------------------------------------------------------ motion
    def gripper_pose(self) -> np.ndarray:
        """World pose T_WG (4, 4) of {G}."""
        return self.gripper.frame_pose()

    def arm_joints(self) -> np.ndarray:
        """The arm's joint angles (6,) rad."""
        return self.arm.joint_positions()

    def follow(self, trajectory: kinematics.Trajectory, settle: float) -> None:
        """Play ``trajectory`` from now and step the physics through it and ``settle`` s."""
        self.arm.follow(trajectory, self.world.time)
        self.step(self.world.steps_for(trajectory.duration + settle))

    def wait(self, seconds: float) -> None:
        """Step the physics for ``seconds`` s."""
        self.step(self.world.steps_for(seconds))

    def touch(self) -> tuple[tuple[bool, ...], np.ndarray, float, float]:
        """(pins f1..f4 touching the object, its pose (x, y, gamma) in {G}, the height of
        its frame in {W} (m), the measured palm distance q (m))."""
        if self.object is None:
            raise ValueError("no object spawned: call spawn_object first")
        contacts = tuple(bool(c) for c in self.gripper.pin_contacts(self.object.body))
        return (contacts, self.object_pose_in_gripper(),
                float(frame_pose(self.world, self.object)[2, 3]), float(self.gripper.params().q))

    def stage(self, name: str) -> None:
        """The grasp sequence's stage: nothing to report in-process."""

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

    def push(self, push: Push, duration: float) -> tuple[float, float]:
        """Apply ``push`` to the object for ``duration`` s, release, settle
        (``disturbance.settle_time``); the object's motion (m, rad) in {G} meanwhile."""
        return exhaust(self.push_steps(push, duration))

    def push_steps(self, push: Push, duration: float
                   ) -> Generator[None, None, tuple[float, float]]:
        """:meth:`push` one physics step per ``next()``; its value (StopIteration) is the
        object's motion (m, rad) in {G} from where it was at the first step. ValueError
        now when no object is spawned."""
        if self.object is None:
            raise ValueError("no object spawned")
        return self._push_steps(self.object, push, duration)

    def _push_steps(self, obj: SimObject, push: Push, duration: float
                    ) -> Generator[None, None, tuple[float, float]]:
        ref = self.object_pose_in_gripper()
        yield from push_steps(self.world, obj.body, push, self.world.steps_for(duration),
                              self.step)
        for _ in range(self.world.steps_for(float(self.cfg["disturbance"]["settle_time"]))):
            self.step()
            yield
        return deviation(self.object_pose_in_gripper(), ref)

    def certify(self, seed: int | Sequence[int]) -> Certification:
        """Certify the grasp of the held object where the physics left it: the measured
        gripper parameters and object pose in {G}, closed again and pushed at and off the
        CoM without friction (:meth:`DisturbanceRig.certify`; directions and points from
        ``np.random.default_rng(seed)``). The cell is not changed."""
        if self._certifier is None:
            self._certifier = DisturbanceRig.certification_rig(self.cfg)
        return self.certification(seed).run(self._certifier)

    def certification(self, seed: int | Sequence[int]) -> CertificationJob:
        """:meth:`certify` in two parts: the grasp is read now (ValueError when no object is
        spawned) into a job that certifies it on any certification rig: called, on one of
        its process's own, so that it may run in another process (or thread) while this
        cell steps."""
        if self.object is None:
            raise ValueError("no object spawned")
        return CertificationJob(self.cfg, self.object.polygon, self.gripper.params(),
                                tuple(float(v) for v in self.object_pose_in_gripper()),
                                seed if isinstance(seed, int) else tuple(int(v) for v in seed))

    def close(self) -> None:
        """Release the physics client, temporary files and the certification rig."""
        if self._certifier is not None:
            self._certifier.close()
        self.objects.close()
        self.world.close()

