"""
The grasp sequence's cell through the ROS graph, as a controller on a real UR5e sees it.

:class:`GraphCell` is the :class:`fourpin.sequence.Cell` that grasp_node runs the one grasp
sequence on. It owns the node's inputs, commands and waits; every wait is closed-loop on
what the robot reports, with wall-clock timeouts only as guards:

- the arm follows ``<arm_controller>/follow_joint_trajectory`` (control_msgs/action/
  FollowJointTrajectory, the UR driver's action; ``arm_controller`` a parameter of the node,
  by default ``scaled_joint_trajectory_controller`` as the UR driver has it: rclpy does not
  remap action names): a motion is done
  when the controller reports the arm within ``GOAL_TOLERANCE`` of its target (SUCCESSFUL),
  or held up on its way (GOAL_TOLERANCE_VIOLATED ``arrival_timeout`` s after the end: a pin
  on the object; the sequence goes on from there, as in-process); a refused goal fails the
  trial with the controller's reason. A slower robot (the speed slider,
  ``speed_scaling_state_broadcaster/speed_scaling``) only takes longer: the guard grows
  with the trajectory's duration over the reported speed scaling;
- the settle after a motion and the gripper's close count in the cell's time, the stamps
  of ``joint_states``; a close waits from sim_node's acknowledgement on
  ``fourpin_gripper/applied`` (when one is published) until the palms have stopped;
- images come from ``camera/image_raw`` (the first one stamped after the arm settled),
  rectified into the policy's canonical view with ``camera/camera_info`` and the camera's
  pose in {G} from ``/tf_static`` (:class:`fourpin_ros.camera.CameraInput`);
- what a simulated cell tells about the grasp comes from its services ``sim/grasp_state``
  and ``sim/disturb``.

An input that falls silent for ``input_timeout`` s (a parameter of the node) while waited
on fails the trial naming it; so does a service that vanishes while it should answer.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import rclpy
from fourpin_ros.action_client import ThreadSafeActionClient
from fourpin_ros.camera import CameraInput
from fourpin_ros.conversions import seconds, to_duration
from geometry_msgs.msg import Vector3
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, qos_profile_sensor_data
from sensor_msgs.msg import Image, JointState
from std_msgs.msg import Float64, Header, String
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from control_msgs.action import FollowJointTrajectory
from control_msgs.msg import JointTolerance
from fourpin import kinematics
from fourpin.forces import Certification, Push, PushOutcome
from fourpin.gripper import JOINT_NAMES as GRIPPER_JOINTS
from fourpin.gripper import GripperParams
from fourpin.vision.camera import CameraModel
from fourpin_msgs.msg import GripperCommand
from fourpin_msgs.srv import Disturb, GraspState

JOINTS, CAMERA = 'joint_states', 'camera/image_raw'   # the inputs, relative names
APPLIED = 'fourpin_gripper/applied'   # sim_node: when a gripper command took effect
FOLLOW = 'follow_joint_trajectory'   # the action, under the node's arm_controller
SPEED_SCALING = 'speed_scaling_state_broadcaster/speed_scaling'
STARTUP_GRACE = 5.0  # x input_timeout: the wait for an input's first message (discovery)
# rad: the arm is at a trajectory's end (its tracking lag there is < 8e-3 rad, measured)
GOAL_TOLERANCE = 0.01
PALMS_STOPPED = 2e-3  # m/s: the palms' speed below which a close has come to rest
STOP_TIMEOUT = 5.0  # s (wall): bound on the wait for a canceled motion to stop
Result = FollowJointTrajectory.Result


class Canceled(Exception):
    """The running goal was canceled."""


class GraphCell:
    """The :class:`fourpin.sequence.Cell` of the ROS graph (module docstring)."""

    def __init__(self, node: Node, arm: kinematics.ArmModel) -> None:
        """
        Subscribe to the cell's inputs and create its command endpoints on ``node``.

        ``node`` declares the parameters ``arm_controller``, ``motion_timeout``,
        ``input_timeout`` and ``arrival_timeout``; ``arm`` is the UR5e's placement (frames
        from config).
        """
        self.node, self._arm = node, arm
        self._lock = threading.Condition()
        self._joints: JointState | None = None
        self._image: Image | None = None
        self._applied: Header | None = None   # sim_node's latest gripper acknowledgement
        self._speed = 1.0                     # the robot's reported speed scaling
        # wall time of the last message on each input (None: none yet)
        self._heard: dict[str, float | None] = {JOINTS: None, CAMERA: None}
        self.object_name = ''                 # the simulator's latched sim/object
        self._served: set[str] = set()        # services that have answered this node
        self._commanded: GripperParams | None = None
        self._sent: float | None = None   # cell time of a gripper command not waited on yet
        self._motion: Any = None          # the FollowJointTrajectory goal running now
        self.cancelled: Callable[[], bool] = lambda: False   # polled by every wait
        self.on_stage: Callable[[str], None] = lambda _s: None

        io = ReentrantCallbackGroup()
        node.create_subscription(JointState, JOINTS, self._on_joints, 10, callback_group=io)
        node.create_subscription(Image, CAMERA, self._on_image, qos_profile_sensor_data,
                                 callback_group=io)
        latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        node.create_subscription(String, 'sim/object', self._on_object, latched,
                                 callback_group=io)
        node.create_subscription(Header, APPLIED, self._on_applied, latched, callback_group=io)
        node.create_subscription(Float64, SPEED_SCALING, self._on_speed, 10, callback_group=io)
        self.camera = CameraInput(node, callback_group=io)
        self._gripper_pub = node.create_publisher(GripperCommand, 'fourpin_gripper/command', 10)
        follow = f"{node.get_parameter('arm_controller').value.rstrip('/')}/{FOLLOW}"
        self._follow = ThreadSafeActionClient(node, FollowJointTrajectory, follow,
                                              callback_group=io)
        self._follow_name = node.resolve_topic_name(follow)
        self._disturb_cli = node.create_client(Disturb, 'sim/disturb', callback_group=io)
        self._state_cli = node.create_client(GraspState, 'sim/grasp_state', callback_group=io)

    # --- inputs -------------------------------------------------------------------------
    def _notify(self, **fields: Any) -> None:
        with self._lock:
            for name, value in fields.items():
                setattr(self, name, value)
            self._lock.notify_all()

    def _on_joints(self, msg: JointState) -> None:
        self._heard[JOINTS] = time.monotonic()
        with self._lock:
            last = self._joints
            if last is not None and seconds(msg.header.stamp) < seconds(last.header.stamp):
                # the cell's clock went back: a restarted cell, whose clock starts at the
                # wall time, behind a fast one's; its predecessor's image and
                # acknowledgement would pass for fresh
                self._image = self._applied = None
            self._joints = msg
            self._lock.notify_all()

    def _on_image(self, msg: Image) -> None:
        self._heard[CAMERA] = time.monotonic()
        self._notify(_image=msg)

    def _on_applied(self, msg: Header) -> None:
        self._notify(_applied=msg)

    def _on_object(self, msg: String) -> None:
        self.object_name = msg.data

    def _on_speed(self, msg: Float64) -> None:
        if 0.0 < msg.data <= 1.0:
            self._speed = float(msg.data)

    def _param(self, name: str) -> float:
        return float(self.node.get_parameter(name).value)

    def _topic(self, name: str) -> str:
        return self.node.resolve_topic_name(name)

    # --- waits --------------------------------------------------------------------------
    def wait_for(self, what: str, ready: Callable[[], Any],
                 inputs: tuple[str, ...] = (JOINTS,), timeout: float | None = None) -> Any:
        """
        Block until ``ready()`` returns a truthy value (checked every message and 0.1 s).

        TimeoutError when one of ``inputs`` (topic names) is silent for ``input_timeout``
        s, or after ``timeout`` s (default ``motion_timeout``); Canceled when the running
        goal was canceled.
        """
        if timeout is None:
            timeout = self._param('motion_timeout')
        silent = self._param('input_timeout')
        start = time.monotonic()
        deadline = start + timeout
        with self._lock:
            while True:
                value = ready()
                if value:
                    return value
                if self.cancelled():
                    raise Canceled(f'canceled while waiting for {what}')
                now = time.monotonic()
                for topic in inputs:     # silence counts from the wait's start at the earliest
                    heard = self._heard[topic]
                    quiet = now - max(heard or start, start)
                    # before an input's first message, discovery gets longer
                    if quiet > (silent if heard is not None else STARTUP_GRACE * silent):
                        raise TimeoutError(
                            f'no {self._topic(topic)} for {quiet:.1f} s while waiting for '
                            f'{what} (is sim_node running?)')
                left = deadline - now
                if left <= 0 or not rclpy.ok(context=self.node.context):
                    raise TimeoutError(f'timed out after {timeout:.0f} s waiting for {what}')
                self._lock.wait(min(left, 0.1))

    def _done(self, future: Any, what: str, timeout: float | None = None) -> Any:
        """Wait (``wait_for``) until an rclpy future is done; its result."""
        future.add_done_callback(lambda _f: self._notify())
        self.wait_for(what, future.done, timeout=timeout)
        return future.result()

    def call(self, client: Any, request: Any, inputs: tuple[str, ...] = ()) -> Any:
        """
        Call a service from a trial thread (the executor thread takes the response).

        TimeoutError when it is not there, vanishes from the graph while it should answer
        (its node died: DDS drops it within its lease, ~1.5 s with env.sh's profile), when
        one of ``inputs`` (the topics of its node) falls silent for ``input_timeout`` s, or
        when it does not answer within ``motion_timeout`` s.
        """
        name = self.node.resolve_service_name(client.srv_name)
        timeout, silent = self._param('motion_timeout'), self._param('input_timeout')
        # discovery of a service never seen takes longer than noticing one that went
        if not client.wait_for_service(timeout_sec=silent if name in self._served else
                                       STARTUP_GRACE * silent):
            raise TimeoutError(f'service {name} is not available (is its node running?)')
        self._served.add(name)
        future = client.call_async(request)
        sent = time.monotonic()

        def answered() -> bool:
            if future.done():
                return True
            if not client.service_is_ready():
                raise TimeoutError(f'service {name} vanished while it should answer: its '
                                   'node left the graph (noticed '
                                   f'{time.monotonic() - sent:.1f} s after the request)')
            return False
        future.add_done_callback(lambda _f: self._notify())
        try:
            self.wait_for(f'{name} to answer', answered, inputs, timeout)
        except (TimeoutError, Canceled):
            client.remove_pending_request(future)
            raise
        return future.result()

    def _sim_call(self, client: Any, request: Any) -> Any:
        """Call a simulator service; ValueError with its message when it refuses."""
        res = self.call(client, request, (JOINTS,))
        if not res.success:
            raise ValueError(f'{self.node.resolve_service_name(client.srv_name)}: {res.message}')
        return res

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        """(arm joints (6,) rad, gripper joints (6,) m) of the latest joint state."""
        msg = self.wait_for(self._topic(JOINTS), lambda: self._joints)
        pos = dict(zip(msg.name, msg.position, strict=True))
        try:
            return (np.array([pos[n] for n in kinematics.JOINT_NAMES]),
                    np.array([pos[n] for n in GRIPPER_JOINTS]))
        except KeyError as e:
            raise ValueError(f'{self._topic(JOINTS)} lacks joint {e}') from e

    def _speeds(self, names: Sequence[str]) -> np.ndarray:
        """Measured speeds of ``names`` in the latest joint state (inf when not reported)."""
        msg = self._joints
        if msg is None or len(msg.velocity) != len(msg.name):
            return np.full(len(names), np.inf)
        vel = dict(zip(msg.name, msg.velocity, strict=True))
        return np.abs([vel.get(n, np.inf) for n in names])

    def _time(self) -> float:
        """Return the cell's time: the stamp of the latest joint state, s."""
        self.state()
        return seconds(self._joints.header.stamp)

    def _until(self, what: str, t: float) -> None:
        """Wait until a joint state stamped at or after ``t`` s has arrived."""
        self.wait_for(what, lambda: seconds(self._joints.header.stamp) >= t)

    # --- the Cell -----------------------------------------------------------------------
    def camera_model(self) -> CameraModel:
        """Return the view the images are rectified to (the policy's canonical camera)."""
        return self.camera.camera_model()

    def follow(self, trajectory: kinematics.Trajectory, settle: float) -> None:
        """Play ``trajectory`` through the controller's action, then settle ``settle`` s."""
        msg = JointTrajectory(joint_names=list(kinematics.JOINT_NAMES))
        for t, q in zip(trajectory.times, trajectory.positions, strict=True):
            if t > 0:     # the start: the arm starts where it is, as with the UR driver
                msg.points.append(JointTrajectoryPoint(positions=q.tolist(),
                                                       time_from_start=to_duration(t)))
        name = self._follow_name
        goal = FollowJointTrajectory.Goal(
            trajectory=msg, goal_time_tolerance=to_duration(self._param('arrival_timeout')),
            goal_tolerance=[JointTolerance(name=n, position=GOAL_TOLERANCE)
                            for n in kinematics.JOINT_NAMES])
        silent = self._param('input_timeout')
        if not self._follow.wait_for_server(timeout_sec=max(silent, 5.0)):
            raise TimeoutError(f'action {name} is not available (is sim_node or the UR '
                               'driver running?)')
        handle = self._done(self._follow.send_goal_async(goal), f'{name} to take the goal')
        if not handle.accepted:
            raise ValueError(f'{name} rejected the trajectory')
        self._motion = handle
        # a guard only: a robot slowed down by its speed slider takes longer
        guard = self._param('motion_timeout') + trajectory.duration / self._speed
        res = self._done(handle.get_result_async(), f'the arm to follow the trajectory ({name})',
                         guard).result
        self._motion = None
        if res.error_code == Result.GOAL_TOLERANCE_VIOLATED:
            # held up on its way (a pin on the object): on from here, as in-process
            self.node.get_logger().info(f'{name}: {res.error_string}')
        elif res.error_code != Result.SUCCESSFUL:
            raise ValueError(f'the controller refused the trajectory on {name}: '
                             f'{res.error_string} (error_code {res.error_code})')
        self._until('the arm to settle', self._time() + settle)

    def stop_arm(self) -> str:
        """
        Cancel the running motion (the controller decelerates the arm) and wait until it stopped.

        Returns what was measured, for the result's message.
        """
        handle, self._motion = self._motion, None
        if handle is not None:
            handle.cancel_goal_async()
        try:
            self.wait_for('the arm to stop', lambda: self._speeds(kinematics.JOINT_NAMES).max()
                          < 1e-3, timeout=STOP_TIMEOUT)
        except TimeoutError as e:
            return f'the arm did not stop: {e}'
        speed = float(self._speeds(kinematics.JOINT_NAMES).max())
        return f'arm stopped (measured joint speed {speed:.1e} rad/s)'

    def arm_joints(self) -> np.ndarray:
        """Return the arm's measured joint angles (6,) rad."""
        return self.state()[0]

    def gripper_pose(self) -> np.ndarray:
        """T_WG (4, 4) from the measured joints."""
        return self._arm.gripper_pose(self.arm_joints())

    def command_gripper(self, params: GripperParams, max_effort: float | None = None) -> None:
        """Command the palms; the wait that follows counts from when the cell took it."""
        self._sent = self._time()
        with self._lock:    # an earlier one (or a restarted sim_node's) is not ours
            self._applied = None
        self.publish(self._gripper_pub, GripperCommand(
            p1=params.p1, p2=params.p2, q=params.q, r=params.r,
            max_effort=0.0 if max_effort is None else float(max_effort)))
        self._commanded = params

    def commanded(self) -> GripperParams:
        """Return the gripper's last command."""
        if self._commanded is None:
            raise ValueError('the gripper has not been commanded yet')
        return self._commanded

    def wait(self, duration: float) -> None:
        """
        Let ``duration`` s of cell time pass since the last gripper command took effect.

        Then wait until the palms have stopped (at most as long again).
        """
        start = self._applied_since(self._sent) if self._sent is not None else None
        self._sent = None
        if start is None:
            start = self._time()
        self._until(f'{duration:.2f} s of cell time', start + duration)
        self.wait_for('the palms to stop', lambda: (
            self._speeds(GRIPPER_JOINTS).max() < PALMS_STOPPED
            or seconds(self._joints.header.stamp) >= start + 2 * duration))
        if self._speeds(GRIPPER_JOINTS).max() >= PALMS_STOPPED:
            self.node.get_logger().info('the palms still move after '
                                        f'{2 * duration:.2f} s: going on')

    def _applied_since(self, sent: float) -> float | None:
        """
        Wait for the cell time at which a gripper command sent at ``sent`` s took effect.

        None when nothing acknowledges gripper commands (another simulator, a real cell).
        """
        if not self.node.count_publishers(self._topic(APPLIED)):
            return None
        # the command is taken at or after the cell time of the joint state it was sent at;
        # none within an input's first-message grace: sim_node refused it (it logs why)
        msg = self.wait_for(f'{self._topic(APPLIED)} (the gripper command taken; sim_node '
                            'logs a refused one)',
                            lambda: self._applied is not None
                            and seconds(self._applied.stamp) >= sent and self._applied,
                            timeout=STARTUP_GRACE * self._param('input_timeout'))
        return seconds(msg.stamp)

    def camera_image(self) -> np.ndarray:
        """Return the first image taken after the latest joint state, in the canonical view."""
        t0 = self._time()   # the arm has settled where the image must be taken
        msg = self.wait_for(f'a fresh {self._topic(CAMERA)}', lambda: (
            self._image is not None and seconds(self._image.header.stamp) >= t0
            and self._image), (JOINTS, CAMERA))
        return self.camera.rectify(msg)

    def touch(self) -> tuple[tuple[bool, ...], np.ndarray, float, float]:
        """(pins touching, the object in {G}, its frame's height in {W}, measured q)."""
        r = self._sim_call(self._state_cli, GraspState.Request())
        return tuple(bool(c) for c in r.contacts), np.array([r.x, r.y, r.gamma]), r.height, r.q

    def push(self, push: Push, duration: float) -> tuple[float, float]:
        """Push the held object exactly (``sim/disturb``); its motion (m, rad) in {G}."""
        f, o = push.force, push.offset
        r = self._sim_call(self._disturb_cli, Disturb.Request(
            exact=True, duration=duration, force_vector=Vector3(x=float(f[0]), y=float(f[1])),
            offset=Vector3(x=float(o[0]), y=float(o[1]))))
        return r.displacement, r.rotation

    def certify(self, seed: Any) -> Certification:
        """Return the simulator's certification of the grasp as it is."""
        r = self._sim_call(self._disturb_cli, Disturb.Request(
            certify=True, seed_sequence=[int(v) for v in seed]))
        pushes = tuple(PushOutcome((f.x, f.y), (o.x, o.y), float(d), float(a), bool(h))
                       for f, o, d, a, h in zip(r.push_forces, r.push_offsets,
                                                r.push_displacements, r.push_rotations,
                                                r.push_held, strict=True))
        # the service does not report the contacts and relaxation of the frictionless close
        return Certification(bool(r.held), bool(r.form_closure), (), (0.0, 0.0), pushes)

    def stage(self, name: str) -> None:
        """Enter stage ``name``: tell the goal, or stop here when it was canceled."""
        if self.cancelled():
            raise Canceled(f'canceled before {name}')
        self.node.get_logger().debug(f'stage {name}')    # a wall-clock timeline in the log
        self.on_stage(name)

    def publish(self, pub: Any, msg: Any) -> None:
        """Publish a command once the simulator (or robot) subscribes to it."""
        self.wait_for(f'a subscriber on {pub.topic_name}', pub.get_subscription_count)
        pub.publish(msg)
