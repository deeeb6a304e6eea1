"""The grasp sequence, once, against a small cell interface (engine-free, ROS-free).

locate -> view -> plan -> approach -> close -> lift -> hold -> push -> certify: what
``fourpin table2`` runs in-process (:class:`fourpin.sim.cell.GraspCell` is a
:class:`Cell`) and what grasp_node runs through the ROS graph (its topics and the
simulator's services are the other :class:`Cell`). The values come from
``config/sim.yaml`` (``grasp``, ``disturbance``, ``certification``) and
``config/camera.yaml``; the pushes are drawn here from the trial's seeds, so both cells
apply the same forces.

1. **locate**: the palms open (mid spreads, q_max), {G} goes ``grasp.search_height``
   above the spawn area's centre looking down; the cross-section recovered from the
   camera image gives the object's centroid in {W};
2. **view**: {G} goes ``view_distance`` above the object's top face, over that centroid:
   the planner's image, in the view frame {V} (that pose moved down to the top face);
3. **plan**: ``plan(rgb, attempt)`` gives the gripper parameters and the pose of {V} in
   {G} (and its planning time, source, valley depth), or None;
4. **approach**: the grasp or its twin with {G} turned by pi (palms swapped), whichever
   the wrist reaches with less rotation; palms open at (p1, p2, q_max, r) while {G} goes
   ``grasp.approach_height`` above the grasp pose (joint move), then straight down;
   (an arm stalled farther than ``grasp.pregrasp_tolerance`` from the pre-grasp pose fails
   the trial before the descent);
5. **close**: the centre axes close with the force limit for ``grasp.close_time``; which
   pins touch, the measured q and the object's pose in {G} are read;
6. **lift**: straight up by ``grasp.lift_height`` (when all pins touch, or on the last
   attempt): lifted (the object rose with the gripper) and held in the hand (it moved less
   than ``grasp.hold_threshold`` in {G});
7. **hold**: no force for ``disturbance.duration``; 8. **push**: exactly ``force`` N in a
   random planar direction, as long (then, optionally, larger ``beyond`` forces); each
   judged by the object's motion in {G} (``disturbance.threshold_*``);
9. **certify**: the cell's certification (form closure, not friction) of the grasp where
   the physics left it, seeded from the trial.

``attempts`` > 1 re-grasps after a close on fewer than four pins: release, then back to
step 1. After a failed or canceled trial, :meth:`GraspSequence.make_safe` leaves the cell
in a known state (arm stopped, an object held up lowered back to the table, palms open,
{G} back at the pre-grasp pose). SI units (m, rad, N, s).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple, Protocol

import numpy as np

from fourpin import config
from fourpin import polygon as P
from fourpin.forces import Certification, Push, held_within, random_push
from fourpin.frames import FLIP_X, rot_z, translation
from fourpin.gripper import GripperParams, default_spec, open_params
from fourpin.kinematics import ArmModel, Trajectory
from fourpin.planar import deviation
from fourpin.vision.camera import CameraModel
from fourpin.vision.contour import polygon_from_image

STAGES = ("locate", "view", "plan", "approach", "close", "lift", "hold", "push", "certify")


class Plan(NamedTuple):
    """What a method's ``plan(rgb, attempt)`` returns (module docstring, step 3)."""

    params: GripperParams              # (p1, p2, q, r) m to approach and close with
    pose: tuple[float, float, float]   # (x, y m, gamma rad) of the view frame {V} in {G}
    planning_time_s: float             # s, wall time of the timed planning call
    source: str                        # planner, aimed or plain (policy)
    depth: float                       # m, the grasp's valley depth bound (0: no valley)


class Cell(Protocol):
    """What the sequence needs of a cell: motion, the gripper, the camera and what a
    simulated cell can tell about the grasp (which pins touch, where the object is)."""

    def camera_model(self) -> CameraModel:
        """The in-hand camera's intrinsics, at the size of :meth:`camera_image`."""

    def follow(self, trajectory: Trajectory, settle: float) -> None:
        """Play the arm ``trajectory`` from now, then wait its duration + ``settle`` s."""

    def arm_joints(self) -> np.ndarray:
        """The arm's joint angles (6,) rad now."""

    def gripper_pose(self) -> np.ndarray:
        """T_WG (4, 4) of the gripper frame now."""

    def command_gripper(self, params: GripperParams, max_effort: float | None = None) -> None:
        """Command the gripper to ``params``; the centre motors push <= ``max_effort`` N."""

    def commanded(self) -> GripperParams:
        """The gripper's last command."""

    def wait(self, seconds: float) -> None:
        """Let ``seconds`` of the cell's time pass."""

    def camera_image(self) -> np.ndarray:
        """A camera image (H, W, 3) uint8 RGB taken now."""

    def touch(self) -> tuple[tuple[bool, ...], np.ndarray, float, float]:
        """(pins f1..f4 touching the object, its pose (x, y, gamma) in {G}, the height of
        its frame in {W} (m), the measured palm distance q (m))."""

    def push(self, push: Push, duration: float) -> tuple[float, float]:
        """Apply ``push`` to the object for ``duration`` s, release, settle
        (``disturbance.settle_time``); the object's motion (m, rad) in {G} meanwhile."""

    def certify(self, seed: Sequence[int]) -> Certification:
        """The certification of the grasp as it is (randomness from ``seed``)."""

    def stage(self, name: str) -> None:
        """The sequence enters stage ``name`` (feedback; may raise to cancel the trial)."""

    def stop_arm(self) -> str:
        """Stop the arm where it is, decelerating within its limits; what was measured."""


@dataclass(frozen=True, kw_only=True)
class GraspOutcome:
    """Result of :meth:`GraspSequence.execute` (SI units)."""

    success: bool                    # all pins touched, object lifted and held still
    params: tuple[float, float, float, float]  # (p1, p2, q, r) executed (maybe the twin)
    pose: tuple[float, float, float]  # planned pose of {V} in the executed {G}
    contacts: tuple[bool, ...]       # pins touching the object after closing
    lifted: bool                     # the object rose with the gripper
    in_hand: bool                    # lifted and held within hold_threshold, any contacts
    q: float                         # m, palm distance measured after closing
    pose_in_gripper: tuple[float, float, float]  # object pose in {G} after closing
    lift_drift: tuple[float, float]  # (m, rad) object motion in {G} during the lift
    message: str


@dataclass(frozen=True, kw_only=True)
class Trial:
    """Outcome of one trial of the sequence (times in s)."""

    object: int
    trial: int
    planned: bool              # the method produced a grasp
    grasped: bool              # all pins touched, lifted, held in the lift
    held: bool                 # ... and held still without force (success, no disturbance)
    held_5n: bool              # ... and held under the disturbance force
    held_beyond: tuple[bool, ...]  # ... and held under each larger ``beyond`` force
    # the paper's criterion: lifted and held still (without force / under it), however
    # many pins touch; for a four-pin grasp the same as held / held_5n
    held_any: bool
    held_5n_any: bool
    attempts: int              # closes made (> 1 only with re-grasps)
    planning_time_s: float
    drift: tuple[tuple[float, float], ...]  # (m, rad) object motion in {G}: hold, 5 N, ...
    failure: str               # "" on full success, else the first stage that failed
    message: str
    # form, not friction: held without force, then frictionless pushes at and off the CoM
    # held and the reached contacts are a form closure; only for held_any grasps
    certified: bool = False
    reached_closure: bool = False
    certify_drift: tuple[tuple[float, float], ...] = ()  # (m, rad) after each push
    source: str = ""           # where the grasp came from: planner, aimed or plain (policy)
    depth: float = 0.0         # m, its valley's depth bound (0: plain, no valley)
    params: tuple[float, ...] = ()    # (p1, p2, q, r) m of the last close, q as measured
    pose: tuple[float, ...] = ()      # its planned pose of {V} in the executed {G}
    contacts: tuple[bool, ...] = ()   # pins f1..f4 touching the object after that close
    object_pose: tuple[float, ...] = ()  # (x, y m, gamma rad) object frame in {G} after it


class GraspSequence:
    """The grasp sequence on one :class:`Cell` (module docstring)."""

    def __init__(self, cell: Cell, plan: Callable[[np.ndarray, int], Plan | None],
                 attempts: int = 1, arm: ArmModel | None = None,
                 sim_config: dict[str, Any] | None = None) -> None:
        """``plan(rgb, attempt)``: the method (module docstring, step 3); ``attempts``: the
        closes a trial may make; ``arm``: the UR5e's placement (default from config)."""
        if attempts < 1:
            raise ValueError(f"attempts must be >= 1, got {attempts}")
        self.cell, self.plan, self.attempts = cell, plan, int(attempts)
        self.cfg = sim_config or config.load("sim")
        self.arm = arm or ArmModel.from_config(self.cfg)
        self.spec = default_spec()
        objects = config.load("objects")
        self.top = float(objects["height"])        # the object's top face above the table
        # {G} above the top face while grasping: pins' tips pin_tip_clearance over the table
        self.grasp_depth = (float(self.cfg["grasp"]["pin_tip_clearance"])
                            + self.spec.pin_length - self.top)
        self.grasp_pose: np.ndarray | None = None   # T_WG of the last close, once approached

    # ------------------------------------------------------------------ motion
    def move(self, t_wg: np.ndarray, straight: bool = False, settle: float = 0.3) -> float:
        """Move {G} to ``t_wg`` (:meth:`ArmModel.motion`) and wait; the position error (m)."""
        traj = self.arm.motion(self.cell.arm_joints(), self.cell.gripper_pose(), t_wg, straight)
        self.cell.follow(traj, settle)
        return float(np.linalg.norm(self.cell.gripper_pose()[:3, 3] - t_wg[:3, 3]))

    def locate(self) -> np.ndarray:
        """World (x, y) of the object's area centroid, from the high search view."""
        area = self.cfg["objects"]["spawn_area"]
        height = float(self.cfg["grasp"]["search_height"])
        self.cell.command_gripper(open_params(spec=self.spec))
        self.move(translation(float(np.mean(area["x"])), float(np.mean(area["y"])), height)
                  @ FLIP_X)
        depth = height - self.top
        poly = polygon_from_image(self.cell.camera_image(), self.cell.camera_model(), depth=depth)
        c = P.centroid(poly)
        return (self.cell.gripper_pose() @ np.array([c[0], c[1], depth, 1.0]))[:2]

    def view(self, x: float, y: float) -> tuple[np.ndarray, np.ndarray]:
        """(the top view image, the world pose of its frame {V}) with the camera
        ``view_distance`` above the object's top face at (x, y)."""
        d = self.cell.camera_model().view_distance
        self.cell.command_gripper(open_params(spec=self.spec))
        self.move(translation(x, y, self.top + d) @ FLIP_X)
        rgb = self.cell.camera_image()
        return rgb, self.cell.gripper_pose() @ translation(0, 0, d)

    def grasp_frame(self, pose: tuple[float, float, float], frame: np.ndarray) -> np.ndarray:
        """T_WG that puts the frame ``frame`` (world, 4x4, z down on the top face) at
        ``pose`` (x, y, gamma) in {G}, with the pin tips at ``pin_tip_clearance``."""
        return frame @ np.linalg.inv(translation(pose[0], pose[1], self.grasp_depth)
                                     @ rot_z(pose[2]))

    def nearest_symmetric(self, params: GripperParams, pose: tuple[float, float, float],
                          frame: np.ndarray
                          ) -> tuple[GripperParams, tuple[float, float, float], np.ndarray]:
        """The grasp, or its twin with {G} turned by pi about z_G, whichever the wrist
        reaches with less rotation: turning {G} by pi swaps the palms, so (p1, p2, q, r) at
        (x, y, gamma) is the same grasp as (p2, p1, q, r) at (-x, -y, gamma + pi)."""
        twin = (GripperParams(params.p2, params.p1, params.q, params.r),
                (-pose[0], -pose[1], pose[2] + np.pi))
        q0 = self.cell.arm_joints()
        best, cost = None, np.inf
        for prm, ps in ((params, tuple(pose)), twin):
            t = self.grasp_frame(ps, frame)
            try:
                q = self.arm.ik(translation(0, 0, 0.1) @ t, q0)
            except ValueError:
                continue
            c = float(np.abs(q - q0)[5])
            if c < cost:
                best, cost = (prm, ps, t), c
        if best is None:
            raise ValueError("grasp pose out of the UR5e's reach (both gripper yaws)")
        return best

    def execute(self, params: GripperParams, pose: tuple[float, float, float],
                frame: np.ndarray, max_effort: float | None = None,
                lift_failed: bool = True) -> GraspOutcome:
        """Approach, close and lift (module docstring, steps 4-6): ``pose`` is the planned
        pose of ``frame`` (world, 4x4) in {G}. ``lift_failed=False`` stops before the lift
        when not all pins touch (the gripper stays closed: :meth:`release` it)."""
        params.validate(self.spec)
        g = self.cfg["grasp"]
        params, pose, t_grasp = self.nearest_symmetric(params, pose, frame)
        self.cell.stage("approach")
        self.cell.command_gripper(open_params(params.p1, params.p2, params.r, self.spec))
        self.grasp_pose = t_grasp
        err = self.move(translation(0, 0, float(g["approach_height"])) @ t_grasp)
        if err > float(g["pregrasp_tolerance"]):   # stalled on the way: do not descend
            raise ValueError(f"the arm stopped {err * 1000:.1f} mm short of the pre-grasp "
                             "pose: not descending onto the object")
        self.move(t_grasp, straight=True)
        self.cell.stage("close")
        self.cell.command_gripper(GripperParams(params.p1, params.p2, self.spec.ranges["q"][0],
                                        params.r), max_effort)
        self.cell.wait(float(g["close_time"]))
        contacts, closed, z0, q_meas = self.cell.touch()
        lift = lift_failed or all(contacts)
        lifted, held, drift = False, False, (0.0, 0.0)
        if lift:
            self.cell.stage("lift")
            self.move(translation(0, 0, float(g["lift_height"])) @ t_grasp, straight=True)
            _, after, z1, _ = self.cell.touch()
            drift = deviation(after, closed)
            lifted = bool(z1 - z0 > 0.8 * float(g["lift_height"]))
            held = drift[0] < float(g["hold_threshold"])
        in_hand = bool(lifted and held)
        success = bool(all(contacts) and in_hand)
        msg = ("grasped and lifted" if success else
               "not all pins touch the object" + ("" if lift else " (not lifted)")
               if not all(contacts) else
               "object did not follow the lift" if not lifted else "object slipped in the hand")
        return GraspOutcome(success=success,
                            params=tuple(float(v) for v in params.as_array()),
                            pose=tuple(float(v) for v in pose), contacts=tuple(contacts),
                            lifted=lifted, in_hand=in_hand, q=float(q_meas),
                            pose_in_gripper=tuple(float(v) for v in closed), lift_drift=drift,
                            message=msg)

    def release(self) -> None:
        """Open the palms to q_max where they are (p1, p2, r as commanded) and back {G}
        straight up by ``grasp.approach_height``, clear of the object."""
        g = self.cfg["grasp"]
        p = self.cell.commanded()  # measured spreads may sit a hair off range
        self.cell.command_gripper(open_params(p.p1, p.p2, p.r, self.spec))
        self.cell.wait(float(g["close_time"]))
        self.move(translation(0, 0, float(g["approach_height"])) @ self.cell.gripper_pose(),
                  straight=True)

    def make_safe(self) -> str:
        """After a failed or canceled trial, leave the cell in a known state: the arm
        stopped; an object held above the table lowered back to where it was grasped; the
        palms opened; {G} back at the pre-grasp pose (``grasp.approach_height`` above the
        grasp), or where it is when the trial never approached. Returns what was done."""
        done = [self.cell.stop_arm()]
        g = self.cfg["grasp"]
        if self.grasp_pose is not None:
            try:
                contacts = self.cell.touch()[0]
            except ValueError:                # no object in the cell
                contacts = ()
            up = float(self.cell.gripper_pose()[2, 3] - self.grasp_pose[2, 3])
            if any(contacts) and up > 0.005:  # held above the table: put it back down
                self.move(self.grasp_pose, straight=True)
                done.append(f"object lowered {up * 1000:.0f} mm to the table")
        try:
            p = self.cell.commanded()
        except ValueError:                    # never commanded: the palms are as they were
            p = None
        if p is not None:
            self.cell.command_gripper(open_params(p.p1, p.p2, p.r, self.spec))
            self.cell.wait(float(g["close_time"]))
            done.append("gripper opened")
        if self.grasp_pose is not None:
            self.move(translation(0, 0, float(g["approach_height"])) @ self.grasp_pose,
                      straight=True)
            done.append("retreated to the pre-grasp pose")
        return "; ".join(done)

    # ------------------------------------------------------------------ the trial
    def trial(self, index: int, k: int, seed: int, force: float,
              beyond: tuple[float, ...] = ()) -> Trial:
        """Run trial ``k`` of object ``index`` on the object in the cell: steps 1-9 with
        ``force`` N, then the ``beyond`` forces (N, increasing). Seeds: the pushes from
        ``(seed, index, k, 1)``, the certification from ``(seed, index, k, 2)``."""
        cell, d = self.cell, self.cfg["disturbance"]
        forces = np.random.default_rng([seed, index, k, 1])
        drift: list[tuple[float, float]] = []

        def push(f: float) -> bool:
            """Exactly ``f`` N for the disturbance duration; record the object's motion."""
            moved = cell.push(random_push(forces, (f, f)), float(d["duration"]))
            drift.append(moved)
            return held_within(*moved, d)

        def certify() -> Certification:
            cell.stage("certify")
            return cell.certify((seed, index, k, 2))

        times: list[float] = []
        source, depth = "", 0.0
        out: GraspOutcome | None = None

        def executed() -> dict[str, Any]:
            if out is None:
                return {}
            p1, p2, _, r = out.params
            return {"params": (p1, p2, out.q, r), "pose": out.pose, "contacts": out.contacts,
                    "object_pose": out.pose_in_gripper}

        def fail(stage: str, msg: str, t: float = float("nan"), planned: bool = False,
                 grasped: bool = False, held: bool = False, held_any: bool = False,
                 held_5n_any: bool = False, cert: Certification | None = None) -> Trial:
            return Trial(object=index, trial=k, planned=planned, grasped=grasped, held=held,
                         held_5n=False, held_beyond=(False,) * len(beyond), held_any=held_any,
                         held_5n_any=held_5n_any, attempts=max(len(times), 1),
                         planning_time_s=t, drift=tuple(drift), failure=stage, message=msg,
                         **_certified(cert), source=source, depth=depth, **executed())

        for attempt in range(self.attempts):
            if attempt:                       # the last close missed a pin: open, back off
                self.release()
            try:
                cell.stage("locate")
                x, y = self.locate()
                cell.stage("view")
                rgb, frame = self.view(x, y)
                cell.stage("plan")
                planned = self.plan(rgb, attempt)
            except ValueError as e:           # no object seen / invalid recovered contour
                return fail("vision", str(e))
            if planned is None:
                return fail("no_grasp", "the planner found no form-closure grasp")
            source, depth = planned.source, planned.depth
            times.append(planned.planning_time_s)
            dt = float(np.mean(times))
            last = attempt == self.attempts - 1
            try:
                out = self.execute(planned.params, planned.pose, frame, lift_failed=last)
            except ValueError as e:           # unreachable or out-of-range grasp
                return fail("execute", str(e), dt, planned=True)
            if all(out.contacts):
                break
        if not out.success:
            stage = ("contacts" if not all(out.contacts) else
                     "lift" if not out.lifted else "slip")
            # in the hand on fewer than four pins: still scored by the paper's criterion
            cell.stage("hold")
            held_any = out.in_hand and push(0.0)
            if held_any:
                cell.stage("push")
            held_5n_any = held_any and push(force)
            return fail(stage, out.message, dt, planned=True, held_any=held_any,
                        held_5n_any=held_5n_any, cert=certify() if held_any else None)
        cell.stage("hold")
        if not push(0.0):
            return fail("hold", "moved without force", dt, planned=True, grasped=True)
        cell.stage("push")
        if not push(force):
            return fail("disturbance", f"moved under {force:g} N", dt, planned=True,
                        grasped=True, held=True, held_any=True, cert=certify())
        cert = certify()
        held_beyond, still = [], True
        for f in beyond:
            still = still and push(f)
            held_beyond.append(still)
        return Trial(object=index, trial=k, planned=True, grasped=True, held=True,
                     held_5n=True, held_beyond=tuple(held_beyond), held_any=True,
                     held_5n_any=True, attempts=len(times), planning_time_s=dt,
                     drift=tuple(drift), failure="", message=out.message, **_certified(cert),
                     source=source, depth=depth, **executed())


def _certified(cert: Certification | None) -> dict[str, Any]:
    """The :class:`Trial` fields ``certified``, ``reached_closure`` and ``certify_drift``
    (m, rad per push) of a certification, or of none."""
    if cert is None:
        return {"certified": False, "reached_closure": False, "certify_drift": ()}
    return {"certified": cert.certified, "reached_closure": cert.form_closure,
            "certify_drift": tuple((p.displacement, p.rotation) for p in cert.pushes)}
