"""
grasp_node: grasp trials through the ROS graph, with the learned policy or the planner.

The action ``fourpin/execute_grasp`` (and its service twin) runs one trial of the core
grasp sequence, :class:`fourpin.sequence.GraspSequence`, the same code and config values
as ``fourpin table2`` in-process: locate, view, plan, approach, close, lift, hold, push,
certify, then release. This node only adapts ROS to it (:class:`_GraphCell`):

- arm motions are ``JointTrajectory`` messages on
  ``scaled_joint_trajectory_controller/joint_trajectory``, planned by the engine-free
  ``fourpin.kinematics.ArmModel`` from ``joint_states``, waited for in the stamps of
  ``joint_states`` (simulated time);
- the gripper is commanded on ``fourpin_gripper/command``; the images come from
  ``camera/image_raw``;
- every wait counts from when its command took effect in the cell, not from when it was
  sent (under load, delivery eats into the settle and close times otherwise): trajectories
  are stamped with their start (the latest joint state) and the settle counts from their
  end, or from when the arm got within ``GOAL_TOLERANCE`` if it came later, at most
  ``arrival_timeout`` s after the end; an arm that has not left its start by then fails the
  trial (a refused trajectory, which controllers only log); the gripper's waits count from
  sim_node's acknowledgement on ``fourpin_gripper/applied`` (when it publishes one);
- what a simulated cell tells about the grasp comes from the simulator's services:
  ``sim/grasp_state`` (pins touching, the object in {G}), ``sim/disturb`` (exact pushes
  drawn by the sequence from the trial's seeds, and the certification);
- ``method`` ``policy`` runs the learned method on the view image (VAE+PPO proposals aimed
  at their valleys' bottoms), ``plain_policy`` the VAE+PPO action alone, ``planner`` calls
  ``plan_grasp`` with the cross-section recovered from the image
  (``fourpin.methods.GraspMethod``).

Each plan is shown on ``fourpin/grasp_markers`` (latched ``MarkerArray`` in {G}: the outline
seen, the planned pins, the palms, the GQS; the outcome added when the trial ends; cleared
when the next trial starts).

A goal's ``seed``, ``object_index`` and ``trial`` give the trial the seeds of
``fourpin table2`` (its pushes and certification). The outcome is the result and is published
on ``fourpin/grasp_result`` (object name from the simulator's latched ``sim/object``).
Names are relative: a namespace (``--ros-args -r __ns:=/cell1``) moves the whole cell.
Stamps come from the node's clock: simulated time with ``use_sim_time`` (needed when
sim_node runs faster than real time; grasp_cell sets it). An input that falls silent
fails the running trial within ``input_timeout`` s, naming the topic; a service that
vanishes while it should answer fails it too.
"""

from __future__ import annotations

import math
import threading
import time
import traceback
from collections.abc import Callable
from typing import Any

import numpy as np
import rclpy
from fourpin_ros.conversions import (
    CLOCK_MISMATCH,
    msg_to_image,
    points_to_msgs,
    polygon_to_msg,
    seconds,
    to_duration,
    to_time,
)
from fourpin_ros.markers import clear_markers, grasp_markers
from fourpin_ros.node import declare_parameters, run_node
from geometry_msgs.msg import Vector3
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor, SetParametersResult
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.executors import MultiThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, qos_profile_sensor_data
from sensor_msgs.msg import Image, JointState
from std_msgs.msg import Header, String
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint
from visualization_msgs.msg import MarkerArray

from fourpin import config, kinematics
from fourpin import polygon as fp_polygon
from fourpin.forces import Certification, Push, PushOutcome
from fourpin.gqs import GraspScorer
from fourpin.gripper import JOINT_NAMES as GRIPPER_JOINTS
from fourpin.gripper import GripperParams, default_spec, params_from_joints, pins_from_params
from fourpin.methods import METHODS, POLICY_METHODS, GraspMethod
from fourpin.planar import inverse
from fourpin.sequence import GraspSequence, Plan
from fourpin.vision.camera import CameraModel
from fourpin.vision.contour import polygon_from_image
from fourpin_msgs.action import ExecuteGrasp as ExecuteGraspAction
from fourpin_msgs.msg import Grasp, GraspResult, GripperCommand
from fourpin_msgs.srv import Disturb, ExecuteGrasp, GraspState, PlanGrasp

JOINTS, CAMERA = 'joint_states', 'camera/image_raw'   # the inputs, relative names
APPLIED = 'fourpin_gripper/applied'   # sim_node: when a gripper command took effect
EXECUTE = 'fourpin/execute_grasp'  # the action, and its service twin
STARTUP_GRACE = 5.0  # x input_timeout: the wait for an input's first message (discovery)
# rad: the arm is at a trajectory's end (its tracking lag there is < 8e-3 rad, measured)
GOAL_TOLERANCE = 0.01


class Canceled(Exception):
    """The running goal was canceled."""


class _GraphCell:
    """The :class:`fourpin.sequence.Cell` of the ROS graph, seen from a :class:`GraspNode`."""

    def __init__(self, node: GraspNode) -> None:
        self.node = node
        self._commanded: GripperParams | None = None
        self._sent: float | None = None   # cell time of a gripper command not waited on yet

    def camera_model(self) -> CameraModel:
        return self.node._camera

    def _time(self) -> float:
        """Return the cell's time: the stamp of the latest joint state, s."""
        self.node._state()
        return self.node._stamp(self.node._joints)

    def _until(self, what: str, t: float) -> None:
        """Wait until a joint state stamped at or after ``t`` s has arrived."""
        self.node._wait_for(what, lambda: self.node._stamp(self.node._joints) >= t)

    def follow(self, trajectory: kinematics.Trajectory, settle: float) -> None:
        msg = JointTrajectory(joint_names=list(kinematics.JOINT_NAMES))
        for t, q in zip(trajectory.times, trajectory.positions, strict=True):
            if t <= 0:     # the start: the arm starts where it is, as with the UR driver
                continue
            msg.points.append(JointTrajectoryPoint(positions=q.tolist(),
                                                   time_from_start=to_duration(t)))
        t0 = self._time()
        # played from t0 whenever it arrives (sim_node, the UR driver's controller)
        msg.header.stamp = to_time(t0)
        self.node._publish(self.node._arm_pub, msg)
        start, goal = trajectory.positions[0], trajectory.positions[-1]
        end, first = t0 + trajectory.duration, []
        allowed = self.node.get_parameter('arrival_timeout').value

        def arrived() -> float | None:
            """Return when the settle starts: the end, a late arm's arrival, or the timeout."""
            t = self.node._stamp(self.node._joints)
            if t < end:
                return None
            arm = self.node._state_nowait()[0]
            first.append(np.abs(arm - goal).max() < GOAL_TOLERANCE)
            if first[-1]:
                return end if first[0] else t
            if t - end <= allowed:
                return None
            if np.abs(arm - start).max() < GOAL_TOLERANCE:   # a refusal is only logged
                raise TimeoutError(
                    f'the arm did not follow the trajectory on {self.node._arm_pub.topic_name}'
                    f' ({t - end:.1f} s after its end it is still at its start): the '
                    'controller refused it (sim_node logs why)')
            return t   # held up on the way (a pin on the object): on from here, as in-process

        reached = self.node._wait_for('the arm to reach its target', arrived)
        self._until('the arm to settle', reached + settle)

    def arm_joints(self) -> np.ndarray:
        return self.node._state()[0]

    def gripper_pose(self) -> np.ndarray:
        return self.node._arm.gripper_pose(self.arm_joints())

    def command_gripper(self, params: GripperParams, max_effort: float | None = None) -> None:
        self._sent = self._time()
        with self.node._lock:    # an earlier one (or a restarted sim_node's) is not ours
            self.node._applied = None
        self.node._publish(self.node._gripper_pub, GripperCommand(
            p1=params.p1, p2=params.p2, q=params.q, r=params.r,
            max_effort=0.0 if max_effort is None else float(max_effort)))
        self._commanded = params

    def commanded(self) -> GripperParams:
        if self._commanded is None:
            raise ValueError('the gripper has not been commanded yet')
        return self._commanded

    def wait(self, seconds: float) -> None:
        # in the sequence a wait follows a gripper command (the close): from when it took
        # effect, as in-process; counted from its sending, delivery would shorten the close
        start = self.node._applied_since(self._sent) if self._sent is not None else None
        self._sent = None
        if start is None:
            start = self._time()
        self._until(f'{seconds:.2f} s of simulated time', start + seconds)

    def camera_image(self) -> np.ndarray:
        return self.node._fresh_image()

    def touch(self) -> tuple[tuple[bool, ...], np.ndarray, float, float]:
        r = self.node._sim_call(self.node._state_cli, GraspState.Request())
        return tuple(bool(c) for c in r.contacts), np.array([r.x, r.y, r.gamma]), r.height, r.q

    def push(self, push: Push, duration: float) -> tuple[float, float]:
        f, o = push.force, push.offset
        r = self.node._sim_call(self.node._disturb_cli, Disturb.Request(
            exact=True, duration=duration, force_vector=Vector3(x=float(f[0]), y=float(f[1])),
            offset=Vector3(x=float(o[0]), y=float(o[1]))))
        return r.displacement, r.rotation

    def certify(self, seed: Any) -> Certification:
        r = self.node._sim_call(self.node._disturb_cli, Disturb.Request(
            certify=True, seed_sequence=[int(v) for v in seed]))
        # the service reports the largest motion over the pushes, not each push
        worst = PushOutcome((r.force, 0.0), (0.0, 0.0), r.displacement, r.rotation, r.held)
        return Certification(bool(r.held), bool(r.form_closure), (), (0.0, 0.0), (worst,))

    def stage(self, name: str) -> None:
        self.node._report(name)


def _float_param(lo: float, hi: float, text: str) -> ParameterDescriptor:
    return ParameterDescriptor(description=text, floating_point_range=[
        FloatingPointRange(from_value=lo, to_value=hi, step=0.0)])


class GraspNode(Node):
    """Runs grasp trials on request (see the module docstring)."""

    def __init__(self) -> None:
        """Declare parameters, topics, clients and the /fourpin/execute_grasp service."""
        super().__init__('grasp_node')
        sim = config.load('sim')   # the grasp sequence's values, as in-process
        self._sim_cfg = sim
        declare_parameters(self, 'fourpin_policy', 'grasp_node', {
            'method': ParameterDescriptor(
                description='How the grasp is chosen: policy (VAE+PPO proposals aimed at '
                            'their valleys), plain_policy (the VAE+PPO action alone) or '
                            'planner (/plan_grasp on the camera contour).',
                additional_constraints="one of: 'policy', 'planner', 'plain_policy'"),
            'policy_path': ParameterDescriptor(
                description='PPO policy file (with its .json sidecar); empty: '
                            'config/learn.yaml.', read_only=True),
            'motion_timeout': _float_param(1.0, 600.0, 'Wall-clock limit of each motion or '
                                           'wait, s.'),
            'arrival_timeout': _float_param(
                0.1, 600.0, 'How long after a trajectory\'s end (joint_states stamps) the arm '
                'may take to reach its target before the trial goes on (fails if the arm never '
                'left its start), s.'),
            'input_timeout': _float_param(
                0.2, 60.0, 'Wall-clock silence of joint_states or the camera (while waited '
                'on), or of a service being called, that fails the running trial, s.'),
        })
        self._check_method(self.get_parameter('method').value)
        self.add_on_set_parameters_callback(self._on_set_parameters)

        self._spec = default_spec()
        self._camera = CameraModel.from_config()
        self._arm = kinematics.ArmModel.from_config(sim)
        self._policy: Any = None
        self._lock = threading.Condition()
        self._joints: JointState | None = None
        self._image: Image | None = None
        self._applied: Header | None = None   # sim_node's latest gripper acknowledgement
        # wall time of the last message on each input (None: none yet)
        self._heard: dict[str, float | None] = {JOINTS: None, CAMERA: None}
        self._object_name = ''

        io = ReentrantCallbackGroup()
        self.create_subscription(JointState, JOINTS, self._on_joints, 10,
                                 callback_group=io)
        self.create_subscription(Image, CAMERA, self._on_image,
                                 qos_profile_sensor_data, callback_group=io)
        latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.create_subscription(String, 'sim/object', self._on_object, latched,
                                 callback_group=io)
        self.create_subscription(Header, APPLIED, self._on_applied, latched, callback_group=io)
        self._arm_pub = self.create_publisher(
            JointTrajectory, 'scaled_joint_trajectory_controller/joint_trajectory', 10)
        self._gripper_pub = self.create_publisher(GripperCommand, 'fourpin_gripper/command', 10)
        self._result_pub = self.create_publisher(GraspResult, 'fourpin/grasp_result', 10)
        self._marker_pub = self.create_publisher(MarkerArray, 'fourpin/grasp_markers', latched)
        self._markers: MarkerArray | None = None   # of the running trial's plan
        self._plan_cli = self.create_client(PlanGrasp, 'plan_grasp', callback_group=io)
        self._disturb_cli = self.create_client(Disturb, 'sim/disturb', callback_group=io)
        self._state_cli = self.create_client(GraspState, 'sim/grasp_state', callback_group=io)
        self._busy = threading.Lock()       # one trial at a time, goal or service request
        self._reserved: bytes | None = None  # the accepted goal that holds _busy, not yet run
        self._stage: Callable[[str], None] = lambda _s: None
        self._cancelled: Callable[[], bool] = lambda: False
        trials = ReentrantCallbackGroup()
        ActionServer(self, ExecuteGraspAction, EXECUTE, self._on_goal,
                     goal_callback=self._on_goal_request,
                     handle_accepted_callback=self._on_goal_accepted,
                     cancel_callback=lambda _goal: CancelResponse.ACCEPT, callback_group=trials)
        self.create_service(ExecuteGrasp, EXECUTE, self._on_execute, callback_group=trials)
        if self.get_parameter('method').value != 'planner':
            try:  # load now (torch, SB3) rather than inside the first trial
                self._load_policy()
            except ValueError as e:
                self.get_logger().warn(f'{e}; policy trials will fail until it exists')
        self.get_logger().info('serving /fourpin/execute_grasp')

    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        """Refuse an unknown ``method`` at run time (ranges are checked by rclpy)."""
        for p in params:
            if p.name == 'method' and p.value not in METHODS:
                return SetParametersResult(successful=False, reason=(
                    f"method must be one of {', '.join(METHODS)}, got '{p.value}'"))
        return SetParametersResult(successful=True)

    # --- inputs -------------------------------------------------------------------------
    def _on_joints(self, msg: JointState) -> None:
        with self._lock:
            self._joints = msg
            self._heard[JOINTS] = time.monotonic()
            self._lock.notify_all()

    def _on_object(self, msg: String) -> None:
        self._object_name = msg.data

    def _on_applied(self, msg: Header) -> None:
        with self._lock:
            self._applied = msg
            self._lock.notify_all()

    def _applied_since(self, sent: float) -> float | None:
        """
        Wait for the cell time at which a gripper command sent at ``sent`` s took effect.

        None when nothing acknowledges gripper commands (another simulator, a real cell).
        """
        if not self.count_publishers(self.resolve_topic_name(APPLIED)):
            return None
        # the command is taken at or after the cell time of the joint state it was sent at;
        # none within an input's first-message grace: sim_node refused it (it logs why)
        msg = self._wait_for(f'{self.resolve_topic_name(APPLIED)} (the gripper command taken; '
                             'sim_node logs a refused one)',
                             lambda: self._applied is not None
                             and seconds(self._applied.stamp) >= sent and self._applied,
                             timeout=STARTUP_GRACE * self.get_parameter('input_timeout').value)
        return seconds(msg.stamp)

    def _on_image(self, msg: Image) -> None:
        with self._lock:
            self._image = msg
            self._heard[CAMERA] = time.monotonic()
            self._lock.notify_all()

    def _wait_for(self, what: str, ready: Callable[[], Any],
                  inputs: tuple[str, ...] = (JOINTS,), timeout: float | None = None) -> Any:
        """
        Block until ``ready()`` returns a truthy value (checked every message and 0.1 s).

        TimeoutError when one of ``inputs`` (topic names) is silent for ``input_timeout``
        s, or after ``timeout`` s (default ``motion_timeout``); Canceled when the running
        goal was canceled.
        """
        if timeout is None:
            timeout = self.get_parameter('motion_timeout').value
        silent = self.get_parameter('input_timeout').value
        start = time.monotonic()
        deadline = start + timeout
        with self._lock:
            while True:
                value = ready()
                if value:
                    return value
                if self._cancelled():
                    raise Canceled(f'canceled while waiting for {what}: arm stopped, '
                                   'gripper opened')
                now = time.monotonic()
                for topic in inputs:     # silence counts from the wait's start at the earliest
                    heard = self._heard[topic]
                    quiet = now - max(heard or start, start)
                    # before an input's first message, discovery gets longer
                    if quiet > (silent if heard is not None else STARTUP_GRACE * silent):
                        raise TimeoutError(
                            f'no {self.resolve_topic_name(topic)} for {quiet:.1f} s while '
                            f'waiting for {what} (is sim_node running?)')
                left = deadline - now
                if left <= 0 or not rclpy.ok(context=self.context):
                    raise TimeoutError(f'timed out after {timeout:.0f} s waiting for {what}')
                self._lock.wait(min(left, 0.1))

    def _now(self) -> float:
        """Return the node's clock, s (simulated time with use_sim_time)."""
        return self.get_clock().now().nanoseconds * 1e-9

    @staticmethod
    def _stamp(msg: Any) -> float:
        return seconds(msg.header.stamp)

    def _state(self) -> tuple[np.ndarray, np.ndarray]:
        """(arm joints (6,) rad, gripper joints (6,) m) of the latest joint state."""
        self._wait_for('joint_states', lambda: self._joints)
        return self._state_nowait()

    def _state_nowait(self) -> tuple[np.ndarray, np.ndarray]:
        pos = dict(zip(self._joints.name, self._joints.position, strict=True))
        try:
            return (np.array([pos[n] for n in kinematics.JOINT_NAMES]),
                    np.array([pos[n] for n in GRIPPER_JOINTS]))
        except KeyError as e:
            raise ValueError(f'{self.resolve_topic_name(JOINTS)} lacks joint {e}') from e

    def _fresh_image(self) -> np.ndarray:
        """
        Wait for the first camera image stamped after now (the node's clock); return it.

        ValueError when the image stamps and this clock are far apart: then sim_node and
        this node disagree on use_sim_time.
        """
        # not before the latest joint state either: this clock follows /clock with a lag,
        # and the joint state is the one that showed the arm where the image must be taken
        t0 = max(self._now(), self._stamp(self._joints) if self._joints is not None else 0.0)

        def fresh() -> Image | None:
            if self._image is None:
                return None
            lag = self._stamp(self._image) - t0
            if abs(lag) > CLOCK_MISMATCH:
                raise ValueError(f'camera images are stamped {lag:.0f} s from this node\'s '
                                 'clock: run every node with the same use_sim_time')
            return self._image if lag >= 0 else None

        msg = self._wait_for(f'a fresh {self.resolve_topic_name(CAMERA)}', fresh,
                             (JOINTS, CAMERA))
        return msg_to_image(msg)

    def _publish(self, pub: Any, msg: Any) -> None:
        """Publish a command once the simulator (or robot) subscribes to it."""
        self._wait_for(f'a subscriber on {pub.topic_name}', lambda: pub.get_subscription_count())
        pub.publish(msg)

    def _call(self, client: Any, request: Any, inputs: tuple[str, ...] = ()) -> Any:
        """
        Call a service from inside a callback (other threads spin the response).

        TimeoutError when it is not there, vanishes for ``input_timeout`` s while it should
        answer (or one of ``inputs``, the topics of its node, falls silent that long), or
        does not answer within ``motion_timeout`` s.
        """
        name = self.resolve_service_name(client.srv_name)
        timeout = self.get_parameter('motion_timeout').value
        silent = self.get_parameter('input_timeout').value
        if not client.wait_for_service(timeout_sec=max(silent, 5.0)):
            raise TimeoutError(f'service {name} is not available (is its node running?)')
        done = threading.Event()
        future = client.call_async(request)
        future.add_done_callback(lambda _f: done.set())
        start = time.monotonic()
        deadline, seen = start + timeout, start
        while not done.wait(0.1):
            now = time.monotonic()
            if client.service_is_ready():
                seen = now
            elif now - seen > silent:
                client.remove_pending_request(future)
                raise TimeoutError(f'service {name} vanished while it should answer '
                                   f'(gone for {now - seen:.1f} s)')
            for topic in inputs:
                quiet = now - max(self._heard[topic] or start, start)
                if quiet > silent:
                    client.remove_pending_request(future)
                    raise TimeoutError(f'no {self.resolve_topic_name(topic)} for {quiet:.1f} s '
                                       f'while waiting for {name} (is sim_node running?)')
            if now > deadline:
                client.remove_pending_request(future)
                raise TimeoutError(f'{name} did not answer within {timeout:.0f} s')
        return future.result()

    def _sim_call(self, client: Any, request: Any) -> Any:
        """Call a simulator service; ValueError with its message when it refuses."""
        res = self._call(client, request, (JOINTS,))
        if not res.success:
            raise ValueError(f'{self.resolve_service_name(client.srv_name)}: {res.message}')
        return res

    # --- the trial ------------------------------------------------------------------
    def _check_method(self, method: str) -> str:
        if method not in METHODS:
            raise ValueError(f"method must be one of {', '.join(METHODS)}, got '{method}'")
        return method

    def _load_policy(self) -> Any:
        if self._policy is None:
            from fourpin.learn.policy import GraspPolicy

            path = self.get_parameter('policy_path').value or None
            try:
                self._policy = GraspPolicy.load(path)
            except (FileNotFoundError, OSError) as e:
                raise ValueError(f'cannot load the policy: {e}') from e
        return self._policy

    def _plan_service(self, poly: np.ndarray) -> Plan | None:
        """Plan with the planner through ``plan_grasp`` (timed: the round trip)."""
        t0 = time.perf_counter()
        res = self._call(self._plan_cli, PlanGrasp.Request(polygon=polygon_to_msg(poly)))
        dt = time.perf_counter() - t0
        if not res.success:
            self.get_logger().info(f'{self.resolve_service_name(self._plan_cli.srv_name)}: '
                                   f'{res.message}')
            return None
        g = res.grasp
        q_open = self._spec.ranges['q'][1]
        return (GripperParams(g.p1, g.p2, q_open, g.r), (g.x, g.y, g.gamma), dt, 'planner',
                0.0)

    def _run_trial(self, method: str, req: Any, result: GraspResult) -> str:
        """Run the core grasp sequence through the graph; fill ``result`` from its trial."""
        policy = self._load_policy() if method in POLICY_METHODS else None
        method_plan = GraspMethod(method, policy, self._camera, self._plan_service)

        def plan(rgb: np.ndarray, attempt: int) -> Plan | None:
            planned = method_plan(rgb, attempt)
            if planned is not None:
                self._show_plan(rgb, planned, seq.grasp_depth)
            return planned

        self._markers = None
        self._marker_pub.publish(clear_markers())       # the last trial's plan goes
        seq = GraspSequence(_GraphCell(self), plan, sim_config=self._sim_cfg)
        t = seq.trial(req.object_index, req.trial, req.seed,
                      req.disturbance_n if req.disturb else 0.0)
        self._report('release')
        seq.release()
        result.planning_time_s = t.planning_time_s if t.planned else 0.0
        result.held, result.held_under_disturbance = t.held, t.held_5n and req.disturb
        result.held_any = t.held_any
        result.held_under_disturbance_any = t.held_5n_any and req.disturb
        result.certified, result.reached_closure = t.certified, t.reached_closure
        result.grasped, result.failure = t.grasped, t.failure
        result.disturbance_n = float(req.disturbance_n) if req.disturb else 0.0
        if t.contacts:
            result.contacts = list(t.contacts)
            result.object_in_gripper.x, result.object_in_gripper.y = t.object_pose[:2]
            result.object_in_gripper.theta = t.object_pose[2]
            self._fill_grasp(result.grasp, GripperParams(*t.params), t.pose)
        return (f'{method}: held={result.held} held_under_disturbance='
                f'{result.held_under_disturbance} certified={result.certified} '
                f"({t.failure or 'all stages passed'}: {t.message})")

    def _show_plan(self, rgb: np.ndarray, planned: Plan, depth: float) -> None:
        """
        Publish the markers of a plan: the outline seen, the planned pins, its GQS.

        Outside the timed planning (Eq. 5 on the recovered outline: the score the plan is
        judged by, ~25 ms); an outline that cannot be recovered or scored shows no outline.
        """
        params, pose, _dt, source, _depth = planned
        try:
            seen = polygon_from_image(rgb, self._camera)          # in the view frame {V}
            ev = GraspScorer(seen).evaluate(params, pose)
            outline = fp_polygon.transform(seen, *pose)
            text = (f'{source}: GQS {ev.gqs:.3f}, '
                    f"{'form closure' if ev.form_closure else 'no closure'}")
        except ValueError as e:
            self.get_logger().info(f'grasp markers without a GQS: {e}')
            outline, text = np.zeros((1, 2)), f'{source}: no GQS ({e})'
        self._markers = grasp_markers(
            self._sim_cfg['frames']['gripper'], self.get_clock().now().to_msg(), outline,
            depth, pins_from_params(params.as_array()), self._spec.pin_radius,
            self._spec.pin_length, text)
        self._marker_pub.publish(self._markers)

    def _fill_grasp(self, msg: Grasp, params: GripperParams, pose: tuple) -> None:
        """Fill the executed grasp: closed params, {V} (the image's object frame) in {G}."""
        msg.p1, msg.p2, msg.q, msg.r = (float(v) for v in params.as_array())
        msg.x, msg.y, msg.gamma = (float(v) for v in pose)
        pins_v = fp_polygon.transform(pins_from_params(params.as_array()), *inverse(pose))
        msg.pins = points_to_msgs(pins_v)
        msg.pin_radius = self._spec.pin_radius

    # --- the action and its service twin ---------------------------------------------
    def _on_goal_request(self, goal: Any) -> GoalResponse:
        """One trial at a time: a goal arriving during one is rejected."""
        return GoalResponse.REJECT if self._busy.locked() else GoalResponse.ACCEPT

    def _on_goal_accepted(self, handle: Any) -> None:
        """
        Take the trial for a goal as it is accepted, then schedule its execution.

        Taken only when the execution starts, a goal that arrives before the executor runs
        the first goal's callback would be accepted too.
        """
        if self._busy.acquire(blocking=False):
            self._reserved = bytes(handle.goal_id.uuid)
        handle.execute()

    def _on_goal(self, handle: Any) -> ExecuteGraspAction.Result:
        """Run the goal's trial, publishing the stages as feedback; a cancel stops it."""
        reserved = self._reserved == bytes(handle.goal_id.uuid)
        if reserved:
            self._reserved = None
        t0 = self._now()

        def stage(name: str) -> None:
            handle.publish_feedback(ExecuteGraspAction.Feedback(stage=name,
                                                                elapsed=self._now() - t0))

        ok, message, result = self._execute(handle.request, stage,
                                            lambda: handle.is_cancel_requested, reserved)
        if handle.is_cancel_requested:
            handle.canceled()
        else:
            handle.succeed()
        return ExecuteGraspAction.Result(success=ok, message=message, result=result)

    def _on_execute(self, req: ExecuteGrasp.Request,
                    res: ExecuteGrasp.Response) -> ExecuteGrasp.Response:
        """Serve the action as a plain service (no feedback, no cancel): ros2 service call."""
        res.success, res.message, res.result = self._execute(req, lambda _s: None,
                                                             lambda: False)
        return res

    def _execute(self, req: Any, stage: Callable[[str], None], cancelled: Callable[[], bool],
                 reserved: bool = False) -> tuple[bool, str, GraspResult]:
        """
        Run one trial of the request (method, disturb, disturbance_n, seeds).

        Returns (success, message, result); ``stage(name)`` is told each stage and
        ``cancelled()`` polled. ``reserved``: the caller already holds the trial lock.
        """
        result = GraspResult()
        if not (reserved or self._busy.acquire(blocking=False)):
            return False, 'another grasp trial is running', result
        self._stage, self._cancelled = stage, cancelled
        try:
            method = self._check_method(req.method or self.get_parameter('method').value)
            result.method = method
            if req.disturb and not (math.isfinite(req.disturbance_n)
                                    and 0.0 <= req.disturbance_n <= 100.0):
                raise ValueError(f'disturbance_n must be in [0, 100] N, got {req.disturbance_n}')
            if min(req.seed, req.object_index, req.trial) < 0:
                raise ValueError('seed, object_index and trial must be >= 0, got '
                                 f'{req.seed}, {req.object_index}, {req.trial}')
            ok, message = True, self._run_trial(method, req, result)
        except Canceled as e:
            ok, message = False, str(e)
            self._stop()
        except (ValueError, TimeoutError) as e:
            ok, message = False, str(e)
            self.get_logger().warn(f'{self.resolve_service_name(EXECUTE)}: {e}')
        except Exception as e:  # noqa: BLE001 - a failed trial must not kill the node
            ok, message = False, f'internal error: {type(e).__name__}: {e}'
            self.get_logger().error(traceback.format_exc())
        finally:
            self._stage, self._cancelled = (lambda _s: None), (lambda: False)
            self._busy.release()
        result.success, result.message = ok, message
        result.object_name = self._object_name   # latched: surely here by the trial's end
        result.grasp.planning_time_s = result.planning_time_s
        result.header.stamp = self.get_clock().now().to_msg()
        result.header.frame_id = self._sim_cfg['frames']['world']
        self._result_pub.publish(result)
        if self._markers is not None:   # the plan's markers get the outcome
            label = self._markers.markers[-1]
            label.text += (f"\nheld {'yes' if result.held else 'no'}, "
                           f"certified {'yes' if result.certified else 'no'}")
            self._marker_pub.publish(self._markers)
        return ok, message, result

    def _report(self, name: str) -> None:
        """Enter stage ``name``: tell the goal, or stop here when it was canceled."""
        if self._cancelled():
            raise Canceled(f'canceled before {name}: arm stopped, gripper opened')
        self._stage(name)

    def _stop(self) -> None:
        """After a cancel: hold the arm where it is and open the gripper (best effort)."""
        try:
            q, grip = self._state_nowait()
            hold = JointTrajectory(joint_names=list(kinematics.JOINT_NAMES))
            hold.points.append(JointTrajectoryPoint(positions=q.tolist(),
                                                    time_from_start=to_duration(1e-9)))
            self._arm_pub.publish(hold)
            p = params_from_joints(grip)
            rg = self._spec.ranges
            self._gripper_pub.publish(GripperCommand(
                p1=float(np.clip(p.p1, *rg['p1'])), p2=float(np.clip(p.p2, *rg['p2'])),
                q=rg['q'][1], r=float(np.clip(p.r, *rg['r'])), max_effort=0.0))
        except (TypeError, AttributeError, ValueError) as e:   # no joint state yet
            self.get_logger().warn(f'could not stop the arm after a cancel: {e}')


def main(args: list[str] | None = None) -> None:
    """Run grasp_node (multi-threaded: trials block while messages keep flowing)."""
    run_node(GraspNode, 'grasp_node', args, lambda: MultiThreadedExecutor(num_threads=4))


if __name__ == '__main__':
    main()
