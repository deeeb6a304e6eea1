"""
grasp_node: one grasp trial through the ROS graph, with the learned policy or the planner.

Sequence of ``/fourpin/execute_grasp`` (ExecuteGrasp), all through topics and services:

1. locate: the arm goes to a search pose high above the spawn area; the object's
   cross-section is recovered from ``/camera/image_raw`` and its centroid put in {W};
2. view: the gripper frame {V} goes ``view_distance`` (config/camera.yaml) above the
   object's top face, centred on it, and a fresh image is taken;
3. choose the grasp {G} in {V}: ``method`` ``policy`` runs the learned method on the
   image (``fourpin.learn.policy.GraspPolicy``: VAE+PPO proposals aimed at their
   valleys' bottoms), ``plain_policy`` the VAE+PPO action alone, ``planner`` calls
   ``/plan_grasp`` with the cross-section recovered from this very image (the object
   frame is then {V}; {G} in {V} is the inverse of the planned pose);
4. execute: spread the pins (p1, p2, r) with the palms open, descend straight down to the
   grasp height (UR5e joint targets by analytic IK, ``fourpin.sim.ur5e``) on
   ``/scaled_joint_trajectory_controller/joint_trajectory``, close the palms with the
   force limit on ``/fourpin_gripper/command``, lift;
5. measure: ``/sim/disturb`` with no force (held), with the requested force (held under
   disturbance), then in ``certify`` mode (certified: form closure, not friction);
   release and go back up.

The outcome is the service's response and is published on ``/fourpin/grasp_result``
(object name from the simulator's latched ``/sim/object``). Names are relative: a
namespace (``--ros-args -r __ns:=/cell1``) moves the whole cell.
Waits are in the node's clock: simulated time with ``use_sim_time`` (needed when sim_node
runs faster than real time; grasp_cell sets it), with wall-clock limits. An input that
falls silent fails the running trial within ``input_timeout`` s, naming the topic; a
service that vanishes while it should answer fails it too.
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
from builtin_interfaces.msg import Duration
from fourpin_ros.conversions import msg_to_image, points_to_msgs, polygon_to_msg
from fourpin_ros.node import run_node
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor, SetParametersResult
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.executors import MultiThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, qos_profile_sensor_data
from sensor_msgs.msg import Image, JointState
from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from fourpin import config, kinematics
from fourpin import polygon as fp_polygon
from fourpin.frames import rot_z, top_down, translation
from fourpin.gripper import JOINT_NAMES as GRIPPER_JOINTS
from fourpin.gripper import GripperParams, default_spec, params_from_joints, pins_from_params
from fourpin.vision.camera import CameraModel
from fourpin.vision.contour import polygon_from_image
from fourpin_msgs.action import ExecuteGrasp as ExecuteGraspAction
from fourpin_msgs.msg import Grasp, GraspResult, GripperCommand
from fourpin_msgs.srv import Disturb, ExecuteGrasp, PlanGrasp

METHODS = ('policy', 'planner', 'plain_policy')
JOINTS, CAMERA = 'joint_states', 'camera/image_raw'   # the inputs, relative names
EXECUTE = 'fourpin/execute_grasp'  # the action, and its service twin
CLOCK_MISMATCH = 600.0  # s: stamps this far from the node's clock mean another time base
STARTUP_GRACE = 5.0  # x input_timeout: the wait for an input's first message (discovery)
ARRIVAL_GRACE = 1.0  # s of simulated time a blocked arm gets before the trial goes on
LINEAR_SPEED = 0.1  # m/s, straight approach and lift (as config/sim.yaml's cell)
TRANSFER_SPEED = 0.3  # m/s, straight moves to the search and view poses (clear of the table)
STALLED = 0.01  # rad/s: an arm slower than this has stopped
ARRIVAL_TOL = 0.01  # rad, a larger joint error after a move is reported in the message


class Canceled(Exception):
    """The running goal was canceled."""


def grasp_in_view_from_pose(pose: tuple[float, float, float]) -> tuple[float, float, float]:
    """{G} in {V} from the pose (x, y, gamma) of {V} (the object frame) in {G}: its inverse."""
    x, y, g = pose
    gx, gy = fp_polygon.rotate(np.array([-x, -y]), -g)
    return float(gx), float(gy), float(-g)


def half_turn_equivalent(params: GripperParams, g_in_v: tuple[float, float, float]
                         ) -> tuple[GripperParams, tuple[float, float, float]]:
    """
    Return the same grasp with {G} turned by at most pi/2 rad from {V}.

    Turning {G} by pi about z_G swaps the palms: (p1, p2, q, r) -> (p2, p1, q, r) puts the
    same four pins in the same places. A small wrist turn keeps the UR5e's IK on the branch
    of the view pose instead of flipping the shoulder.
    """
    gx, gy, gt = g_in_v
    if abs(gt) <= math.pi / 2:
        return params, g_in_v
    turned = gt - math.copysign(math.pi, gt)
    return GripperParams(params.p2, params.p1, params.q, params.r), (gx, gy, turned)


def _float_param(lo: float, hi: float, text: str) -> ParameterDescriptor:
    return ParameterDescriptor(description=text, floating_point_range=[
        FloatingPointRange(from_value=lo, to_value=hi, step=0.0)])


class GraspNode(Node):
    """Runs grasp trials on request (see the module docstring)."""

    def __init__(self) -> None:
        """Declare parameters, topics, clients and the /fourpin/execute_grasp service."""
        super().__init__('grasp_node')
        sim = config.load('sim')
        self._sim_cfg = sim
        self.declare_parameter('method', 'policy', ParameterDescriptor(
            description='How the grasp is chosen: policy (VAE+PPO proposals aimed at their '
                        'valleys), plain_policy (the VAE+PPO action alone) or planner '
                        '(/plan_grasp on the camera contour).',
            additional_constraints="one of: 'policy', 'planner', 'plain_policy'"))
        self.declare_parameter('policy_path', '', ParameterDescriptor(
            description='PPO policy file (with its .json sidecar); empty: config/learn.yaml.',
            read_only=True))
        self.declare_parameter('joint_speed', float(sim['arm']['max_joint_speed']), _float_param(
            0.05, kinematics.MAX_VELOCITY, 'Fastest joint speed of planned arm motions, rad/s.'))
        self.declare_parameter('search_height', 0.50, _float_param(
            0.25, 0.80, 'Height of {G} above the table in the locating view, m.'))
        self.declare_parameter('motion_timeout', 60.0, _float_param(
            1.0, 600.0, 'Wall-clock limit of each motion or wait, s.'))
        self.declare_parameter('input_timeout', 2.0, _float_param(
            0.2, 60.0, 'Wall-clock silence of joint_states or the camera (while waited on), '
            'or of a service being called, that fails the running trial, s.'))
        self.declare_parameter('close_time', float(sim['grasp']['close_time']), _float_param(
            0.1, 10.0, 'Simulated time the palms get to close, s.'))
        self.declare_parameter('hold_check_time', float(sim['disturbance']['settle_time']),
                               _float_param(0.05, 10.0, 'Simulated time of the no-force hold '
                                            'check after lifting, s.'))
        self.declare_parameter('disturbance_time', float(sim['disturbance']['duration']),
                               _float_param(0.1, 30.0, 'Simulated time the disturbance '
                                            'force acts, s.'))
        self._check_method(self.get_parameter('method').value)
        self.add_on_set_parameters_callback(self._on_set_parameters)

        self._spec = default_spec()
        self._camera = CameraModel.from_config()
        self._housing = translation(0.0, 0.0, float(sim['gripper']['housing_height']))
        bx, by, bz = (float(v) for v in sim['arm']['base_xyz'])
        self._base = translation(bx, by, bz) @ rot_z(float(sim['arm'].get('base_yaw', 0.0)))
        self._policy: Any = None
        self._lock = threading.Condition()
        self._joints: JointState | None = None
        self._image: Image | None = None
        # wall time of the last message on each input (None: none yet)
        self._heard: dict[str, float | None] = {JOINTS: None, CAMERA: None}
        self._trial = 0
        self._object_name = ''

        io = ReentrantCallbackGroup()
        self.create_subscription(JointState, JOINTS, self._on_joints, 10,
                                 callback_group=io)
        self.create_subscription(Image, CAMERA, self._on_image,
                                 qos_profile_sensor_data, callback_group=io)
        latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.create_subscription(String, 'sim/object', self._on_object, latched,
                                 callback_group=io)
        self._arm_pub = self.create_publisher(
            JointTrajectory, 'scaled_joint_trajectory_controller/joint_trajectory', 10)
        self._gripper_pub = self.create_publisher(GripperCommand, 'fourpin_gripper/command', 10)
        self._result_pub = self.create_publisher(GraspResult, 'fourpin/grasp_result', 10)
        self._plan_cli = self.create_client(PlanGrasp, 'plan_grasp', callback_group=io)
        self._disturb_cli = self.create_client(Disturb, 'sim/disturb', callback_group=io)
        self._busy = threading.Lock()       # one trial at a time, goal or service request
        self._stage: Callable[[str], None] = lambda _s: None
        self._cancelled: Callable[[], bool] = lambda: False
        trials = ReentrantCallbackGroup()
        ActionServer(self, ExecuteGraspAction, EXECUTE, self._on_goal,
                     goal_callback=self._on_goal_request,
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

    def _on_image(self, msg: Image) -> None:
        with self._lock:
            self._image = msg
            self._heard[CAMERA] = time.monotonic()
            self._lock.notify_all()

    def _wait_for(self, what: str, ready: Callable[[], Any],
                  inputs: tuple[str, ...] = (JOINTS,)) -> Any:
        """
        Block until ``ready()`` returns a truthy value (checked every message and 0.1 s).

        TimeoutError when one of ``inputs`` (topic names) is silent for ``input_timeout``
        s, or after ``motion_timeout`` s; Canceled when the running goal was canceled.
        """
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
        return msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec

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

    def _sim_sleep(self, seconds: float) -> None:
        """Wait ``seconds`` of the node's clock (with joint states flowing)."""
        t0 = self._now()
        self._wait_for(f'{seconds:.2f} s of simulated time', lambda: self._now() >= t0 + seconds)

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

    # --- motion ---------------------------------------------------------------------
    def _ik(self, t_wg: np.ndarray, seed: np.ndarray) -> np.ndarray:
        """UR5e joint angles placing the gripper frame at world pose ``t_wg``."""
        t06 = np.linalg.inv(self._base) @ t_wg @ np.linalg.inv(self._housing)
        return kinematics.inverse_kinematics(t06, seed)

    def _move(self, poses: list[np.ndarray], linear_speed: float | None = None) -> float:
        """
        Move {G} through world poses (IK waypoints) and wait until the arm is there.

        Segments are timed by ``joint_speed`` and, with ``linear_speed`` (m/s), by the
        Cartesian distance too. The wait ends when the arm is within tolerance after the
        trajectory's duration, or, when it is blocked (a contact), once it has stopped
        ``ARRIVAL_GRACE`` s of simulated time later; returns the remaining joint error (rad).
        """
        q, _ = self._state()
        speed = self.get_parameter('joint_speed').value
        traj = JointTrajectory(joint_names=list(kinematics.JOINT_NAMES))
        t = 0.0
        prev = None
        for pose in poses:
            goal = self._ik(pose, q)
            dt = max(float(np.abs(goal - q).max()) / speed, 0.05)
            if linear_speed and prev is not None:
                dt = max(dt, float(np.linalg.norm(pose[:3, 3] - prev[:3, 3])) / linear_speed)
            t += dt
            traj.points.append(JointTrajectoryPoint(
                positions=goal.tolist(), time_from_start=Duration(
                    sec=int(t), nanosec=int((t % 1.0) * 1e9))))
            q, prev = goal, pose
        t0 = self._now()
        self._publish(self._arm_pub, traj)
        tol = 5 * float(self._sim_cfg['arm']['settle_tolerance'])

        def arrived() -> bool:
            now, (arm, _) = self._now(), self._state_nowait()
            if now < t0 + t:
                return False
            if float(np.abs(arm - q).max()) < tol:
                return True
            vel = np.asarray(self._joints.velocity[:6]) if self._joints.velocity else arm
            return now >= t0 + t + ARRIVAL_GRACE and float(np.abs(vel).max()) < STALLED
        self._wait_for('the arm to reach its target', arrived)
        err = self._state_nowait()[0] - q
        if np.abs(err).max() > ARRIVAL_TOL:
            self.get_logger().warn(f'arm stopped {np.round(err, 3).tolist()} rad short of '
                                   'its target (blocked by a contact?)')
        return float(np.abs(err).max())

    def _gripper_pose(self) -> np.ndarray:
        """World pose T_WG of the gripper frame from the measured joints (forward kinematics)."""
        return self._base @ kinematics.forward_kinematics(self._state()[0]) @ self._housing

    def _line(self, start: np.ndarray, goal: np.ndarray) -> list[np.ndarray]:
        """Waypoints (every 1 cm) of a straight Cartesian line from start to goal."""
        out = []
        n = max(1, int(np.ceil(np.linalg.norm(goal[:3, 3] - start[:3, 3]) / 0.01)))
        for s in np.linspace(0.0, 1.0, n + 1)[1:]:
            p = goal.copy()
            p[:3, 3] = (1 - s) * start[:3, 3] + s * goal[:3, 3]
            out.append(p)
        return out

    def _publish(self, pub: Any, msg: Any) -> None:
        """Publish a command once the simulator (or robot) subscribes to it."""
        self._wait_for(f'a subscriber on {pub.topic_name}', lambda: pub.get_subscription_count())
        pub.publish(msg)

    def _gripper(self, params: GripperParams, settle: float) -> None:
        """Command the gripper and wait ``settle`` s of simulated time."""
        cmd = GripperCommand(p1=params.p1, p2=params.p2, q=params.q, r=params.r,
                             max_effort=self._spec.max_effort)
        self._publish(self._gripper_pub, cmd)
        self._sim_sleep(settle)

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

    def _locate(self) -> tuple[float, float]:
        """World (x, y) of the object's centroid, seen from the search pose."""
        area = self._sim_cfg['objects']['spawn_area']
        top = float(config.load('objects')['height'])
        z = self.get_parameter('search_height').value
        search = top_down(float(np.mean(area['x'])), float(np.mean(area['y'])), z)
        self._move(self._line(self._gripper_pose(), search), TRANSFER_SPEED)
        rgb = self._fresh_image()
        try:
            poly = polygon_from_image(rgb, self._camera, depth=z - top)
        except ValueError as e:
            raise ValueError(f'no object found in the search view: {e}') from e
        c = fp_polygon.centroid(poly)
        return tuple((search @ np.array([c[0], c[1], z - top, 1.0]))[:2])

    def _choose(self, method: str, rgb: np.ndarray) -> tuple[GripperParams, tuple, float]:
        """Choose the pre-grasp: (params with q open, {G} in {V}, planning time s)."""
        if method != 'planner':
            g = self._load_policy().plan(rgb, aim=method == 'policy')
            return g.params, g.grasp_in_view, g.planning_time_s
        t0 = time.perf_counter()
        try:
            poly = polygon_from_image(rgb, self._camera)
        except ValueError as e:
            raise ValueError(f'no object contour in the view image: {e}') from e
        res = self._call(self._plan_cli, PlanGrasp.Request(polygon=polygon_to_msg(poly)))
        if not res.success:
            raise ValueError(f'{self.resolve_service_name(self._plan_cli.srv_name)}: '
                             f'{res.message}')
        g = res.grasp
        q_open = self._spec.ranges['q'][1]
        return (GripperParams(g.p1, g.p2, q_open, g.r),
                grasp_in_view_from_pose((g.x, g.y, g.gamma)), time.perf_counter() - t0)

    def _disturb(self, force: float, duration: float, seed: int) -> Disturb.Response:
        req = Disturb.Request(force_min=force, force_max=force, duration=duration, seed=seed)
        return self._call(self._disturb_cli, req, (JOINTS,))

    def _run_trial(self, method: str, disturb: bool, force: float,
                   result: GraspResult) -> str:
        g = self._sim_cfg['grasp']
        top = float(config.load('objects')['height'])
        view_h = self._camera.view_distance
        self._report('locate')
        cx, cy = self._locate()
        self._report('view')
        view = top_down(cx, cy, top + view_h)
        self._move(self._line(self._gripper_pose(), view), TRANSFER_SPEED)
        rgb = self._fresh_image()
        self._report('plan')
        params, g_in_v, plan_s = self._choose(method, rgb)
        params, (gx, gy, gt) = half_turn_equivalent(params, g_in_v)
        result.planning_time_s = plan_s
        grasp_z = float(g['pin_tip_clearance']) + self._spec.pin_length
        above = view @ translation(gx, gy, 0.0) @ rot_z(gt)
        at = above.copy()
        at[2, 3] = grasp_z
        self._report('approach')
        self._gripper(params, 0.5)
        notes = []
        if self._move([above]) > ARRIVAL_TOL:
            notes.append('pre-grasp not reached')
        if self._move(self._line(above, at), LINEAR_SPEED) > ARRIVAL_TOL:
            notes.append('descent blocked')
        q_min = self._spec.ranges['q'][0]
        self._report('close')
        self._gripper(GripperParams(params.p1, params.p2, q_min, params.r),
                      self.get_parameter('close_time').value)
        _, grip = self._state()
        closed = params_from_joints(grip)
        lifted = at.copy()
        lifted[2, 3] += float(g['lift_height'])
        self._report('lift')
        self._move(self._line(at, lifted), LINEAR_SPEED)
        self._fill_grasp(result.grasp, closed, (gx, gy, gt))
        self._report('hold')
        hold = self._disturb(0.0, self.get_parameter('hold_check_time').value, self._trial)
        result.held = bool(hold.success and hold.held)
        if disturb and result.held:
            self._report('push')
            push = self._disturb(force, self.get_parameter('disturbance_time').value,
                                 self._trial)
            result.held_under_disturbance = bool(push.success and push.held)
            result.disturbance_n = float(push.force)
        if result.held:
            self._report('certify')
            cert = self._call(self._disturb_cli,
                              Disturb.Request(certify=True, seed=self._trial), (JOINTS,))
            result.certified = bool(cert.success and cert.held)
            notes.append(f'certification: {cert.message}')
        self._report('release')
        self._gripper(GripperParams(params.p1, params.p2, self._spec.ranges['q'][1], params.r),
                      0.5)
        self._move([lifted @ translation(0.0, 0.0, -0.05)])  # z_G points down
        notes.append(f'hold check: {hold.message}')
        return (f'{method}: held={result.held} held_under_disturbance='
                f"{result.held_under_disturbance} certified={result.certified} "
                f"({'; '.join(notes)})")

    def _fill_grasp(self, msg: Grasp, params: GripperParams, g_in_v: tuple) -> None:
        """Fill the executed grasp: closed params, {V} (the image's object frame) in {G}."""
        gx, gy, gt = g_in_v
        msg.p1, msg.p2, msg.q, msg.r = (float(v) for v in params.as_array())
        x, y, gamma = grasp_in_view_from_pose((gx, gy, gt))  # the inverse is an involution
        msg.x, msg.y, msg.gamma = x, y, gamma
        pins_v = fp_polygon.transform(pins_from_params(params.as_array()), gx, gy, gt)
        msg.pins = points_to_msgs(pins_v)
        msg.pin_radius = self._spec.pin_radius

    # --- the action and its service twin ---------------------------------------------
    def _on_goal_request(self, goal: Any) -> GoalResponse:
        """One trial at a time: a goal arriving during one is rejected."""
        return GoalResponse.REJECT if self._busy.locked() else GoalResponse.ACCEPT

    def _on_goal(self, handle: Any) -> ExecuteGraspAction.Result:
        """Run the goal's trial, publishing the stages as feedback; a cancel stops it."""
        t0 = self._now()

        def stage(name: str) -> None:
            handle.publish_feedback(ExecuteGraspAction.Feedback(stage=name,
                                                                elapsed=self._now() - t0))

        ok, message, result = self._execute(handle.request, stage,
                                            lambda: handle.is_cancel_requested)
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

    def _execute(self, req: Any, stage: Callable[[str], None], cancelled: Callable[[], bool]
                 ) -> tuple[bool, str, GraspResult]:
        """
        Run one trial of the request (method, disturb, disturbance_n).

        Returns (success, message, result); ``stage(name)`` is told each stage and
        ``cancelled()`` polled.
        """
        result = GraspResult()
        if not self._busy.acquire(blocking=False):
            return False, 'another grasp trial is running', result
        self._stage, self._cancelled = stage, cancelled
        try:
            method = self._check_method(req.method or self.get_parameter('method').value)
            result.method = method
            if req.disturb and not (math.isfinite(req.disturbance_n)
                                    and 0.0 <= req.disturbance_n <= 100.0):
                raise ValueError(f'disturbance_n must be in [0, 100] N, got {req.disturbance_n}')
            self._trial += 1
            ok, message = True, self._run_trial(method, req.disturb, req.disturbance_n, result)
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
        result.header.frame_id = 'world'
        self._result_pub.publish(result)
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
                                                    time_from_start=Duration(nanosec=1)))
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
