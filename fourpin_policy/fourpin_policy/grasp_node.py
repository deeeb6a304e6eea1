"""
grasp_node: one grasp trial through the ROS graph, with the learned policy or the planner.

Sequence of ``/fourpin/execute_grasp`` (ExecuteGrasp), all through topics and services:

1. locate: the arm goes to a search pose high above the spawn area; the object's
   cross-section is recovered from ``/camera/image_raw`` and its centroid put in {W};
2. view: the gripper frame {V} goes ``view_distance`` (config/camera.yaml) above the
   object's top face, centred on it, and a fresh image is taken;
3. choose the grasp {G} in {V}: ``method`` ``policy`` runs the VAE+PPO policy on the image
   (``fourpin.learn.policy.GraspPolicy``), ``planner`` calls ``/plan_grasp`` with
   the cross-section recovered from this very image (the object frame is then {V}; {G}
   in {V} is the inverse of the planned pose);
4. execute: spread the pins (p1, p2, r) with the palms open, descend straight down to the
   grasp height (UR5e joint targets by analytic IK, ``fourpin.sim.ur5e``) on
   ``/scaled_joint_trajectory_controller/joint_trajectory``, close the palms with the
   force limit on ``/fourpin_gripper/command``, lift;
5. measure: ``/sim/disturb`` with no force (held) and with the requested force
   (held under disturbance); release and go back up.

The outcome is the service's response and is published on ``/fourpin/grasp_result``
(object name from the simulator's latched ``/sim/object``).
Waits are in simulated time (the header stamps of ``/joint_states``) with wall-clock
timeouts, so the node works with a simulator running at any real-time factor.
"""

from __future__ import annotations

import math
import sys
import threading
import time
import traceback
from collections.abc import Callable
from typing import Any

import numpy as np
import rclpy
from builtin_interfaces.msg import Duration
from fourpin_gqs.conversions import msg_to_image, points_to_msgs, polygon_to_msg
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor, SetParametersResult
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup, ReentrantCallbackGroup
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, qos_profile_sensor_data
from sensor_msgs.msg import Image, JointState
from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from fourpin import config
from fourpin import polygon as fp_polygon
from fourpin.gripper import GripperParams, default_spec, pins_from_params
from fourpin.sim import gripper as sim_gripper
from fourpin.sim import ur5e
from fourpin.sim.pybullet_world import FLIP_X, rot_z, translation
from fourpin.vision.camera import CameraModel
from fourpin.vision.contour import polygon_from_image
from fourpin_msgs.msg import Grasp, GraspResult, GripperCommand
from fourpin_msgs.srv import Disturb, ExecuteGrasp, PlanGrasp

METHODS = ('policy', 'planner')
ARRIVAL_GRACE = 1.0  # s of simulated time a blocked arm gets before the trial goes on
LINEAR_SPEED = 0.1  # m/s, straight approach and lift (as config/sim.yaml's cell)
TRANSFER_SPEED = 0.3  # m/s, straight moves to the search and view poses (clear of the table)
STALLED = 0.01  # rad/s: an arm slower than this has stopped
ARRIVAL_TOL = 0.01  # rad, a larger joint error after a move is reported in the message


def top_down(x: float, y: float, z: float, yaw: float = 0.0) -> np.ndarray:
    """World pose of a gripper frame at (x, y, z) m looking down (z_G = -z_W), turned by yaw."""
    return translation(x, y, z) @ rot_z(yaw) @ FLIP_X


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
            description='How the grasp is chosen: policy (VAE+PPO on the image) or planner '
                        '(/plan_grasp on the camera contour).',
            additional_constraints="one of: 'policy', 'planner'"))
        self.declare_parameter('policy_path', '', ParameterDescriptor(
            description='PPO policy file (with its .json sidecar); empty: config/learn.yaml.',
            read_only=True))
        self.declare_parameter('joint_speed', float(sim['arm']['max_joint_speed']), _float_param(
            0.05, ur5e.MAX_VELOCITY, 'Fastest joint speed of planned arm motions, rad/s.'))
        self.declare_parameter('search_height', 0.50, _float_param(
            0.25, 0.80, 'Height of {G} above the table in the locating view, m.'))
        self.declare_parameter('motion_timeout', 60.0, _float_param(
            1.0, 600.0, 'Wall-clock limit of each motion or wait, s.'))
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
        self._trial = 0
        self._object_name = ''

        io = ReentrantCallbackGroup()
        self.create_subscription(JointState, '/joint_states', self._on_joints, 10,
                                 callback_group=io)
        self.create_subscription(Image, '/camera/image_raw', self._on_image,
                                 qos_profile_sensor_data, callback_group=io)
        latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.create_subscription(String, '/sim/object', self._on_object, latched,
                                 callback_group=io)
        self._arm_pub = self.create_publisher(
            JointTrajectory, '/scaled_joint_trajectory_controller/joint_trajectory', 10)
        self._gripper_pub = self.create_publisher(GripperCommand, '/fourpin_gripper/command', 10)
        self._result_pub = self.create_publisher(GraspResult, '/fourpin/grasp_result', 10)
        self._plan_cli = self.create_client(PlanGrasp, '/plan_grasp', callback_group=io)
        self._disturb_cli = self.create_client(Disturb, '/sim/disturb', callback_group=io)
        self.create_service(ExecuteGrasp, '/fourpin/execute_grasp', self._on_execute,
                            callback_group=MutuallyExclusiveCallbackGroup())
        if self.get_parameter('method').value == 'policy':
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
            self._lock.notify_all()

    def _on_object(self, msg: String) -> None:
        self._object_name = msg.data

    def _on_image(self, msg: Image) -> None:
        with self._lock:
            self._image = msg
            self._lock.notify_all()

    def _wait_for(self, what: str, ready: Callable[[], Any]) -> Any:
        """Block until ``ready()`` returns a truthy value (checked on every new message)."""
        timeout = self.get_parameter('motion_timeout').value
        deadline = time.monotonic() + timeout
        with self._lock:
            while True:
                value = ready()
                if value:
                    return value
                left = deadline - time.monotonic()
                if left <= 0 or not rclpy.ok(context=self.context):
                    raise TimeoutError(f'timed out after {timeout:.0f} s waiting for {what}')
                self._lock.wait(min(left, 0.5))

    @staticmethod
    def _stamp(msg: Any) -> float:
        return msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec

    def _state(self) -> tuple[float, np.ndarray, np.ndarray]:
        """(sim time s, arm joints (6,) rad, gripper joints (8,) m) of the latest joint state."""
        msg = self._wait_for('/joint_states', lambda: self._joints)
        pos = dict(zip(msg.name, msg.position, strict=True))
        try:
            arm = np.array([pos[n] for n in ur5e.JOINT_NAMES])
            grip = np.array([pos[n] for n in sim_gripper.JOINT_NAMES])
        except KeyError as e:
            raise ValueError(f'/joint_states lacks joint {e}') from e
        return self._stamp(msg), arm, grip

    def _sim_sleep(self, seconds: float) -> None:
        """Wait ``seconds`` of simulated time."""
        t0 = self._state()[0]
        self._wait_for(f'{seconds:.2f} s of simulated time',
                       lambda: self._stamp(self._joints) >= t0 + seconds)

    def _fresh_image(self) -> np.ndarray:
        """Wait for the first camera image taken after now (simulated time) and return it."""
        t0 = self._state()[0]
        msg = self._wait_for('a fresh /camera/image_raw', lambda: self._image is not None
                             and self._stamp(self._image) >= t0 and self._image)
        return msg_to_image(msg)

    # --- motion ---------------------------------------------------------------------
    def _ik(self, t_wg: np.ndarray, seed: np.ndarray) -> np.ndarray:
        """UR5e joint angles placing the gripper frame at world pose ``t_wg``."""
        t06 = np.linalg.inv(self._base) @ t_wg @ np.linalg.inv(self._housing)
        return ur5e.inverse_kinematics(t06, seed)

    def _move(self, poses: list[np.ndarray], linear_speed: float | None = None) -> float:
        """
        Move {G} through world poses (IK waypoints) and wait until the arm is there.

        Segments are timed by ``joint_speed`` and, with ``linear_speed`` (m/s), by the
        Cartesian distance too. The wait ends when the arm is within tolerance after the
        trajectory's duration, or, when it is blocked (a contact), once it has stopped
        ``ARRIVAL_GRACE`` s of simulated time later; returns the remaining joint error (rad).
        """
        _, q, _ = self._state()
        speed = self.get_parameter('joint_speed').value
        traj = JointTrajectory(joint_names=list(ur5e.JOINT_NAMES))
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
        t0 = self._state()[0]
        self._publish(self._arm_pub, traj)
        tol = 5 * float(self._sim_cfg['arm']['settle_tolerance'])

        def arrived() -> bool:
            now, arm, _ = self._state_nowait()
            if now < t0 + t:
                return False
            if float(np.abs(arm - q).max()) < tol:
                return True
            vel = np.asarray(self._joints.velocity[:6]) if self._joints.velocity else arm
            return now >= t0 + t + ARRIVAL_GRACE and float(np.abs(vel).max()) < STALLED
        self._wait_for('the arm to reach its target', arrived)
        err = self._state_nowait()[1] - q
        if np.abs(err).max() > ARRIVAL_TOL:
            self.get_logger().warn(f'arm stopped {np.round(err, 3).tolist()} rad short of '
                                   'its target (blocked by a contact?)')
        return float(np.abs(err).max())

    def _state_nowait(self) -> tuple[float, np.ndarray, np.ndarray]:
        pos = dict(zip(self._joints.name, self._joints.position, strict=True))
        return (self._stamp(self._joints), np.array([pos[n] for n in ur5e.JOINT_NAMES]),
                np.array([pos[n] for n in sim_gripper.JOINT_NAMES]))

    def _gripper_pose(self) -> np.ndarray:
        """World pose T_WG of the gripper frame from the measured joints (forward kinematics)."""
        return self._base @ ur5e.forward_kinematics(self._state()[1]) @ self._housing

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

    def _call(self, client: Any, request: Any, name: str) -> Any:
        """Call a service from inside a callback (other threads spin the response)."""
        timeout = self.get_parameter('motion_timeout').value
        if not client.wait_for_service(timeout_sec=min(timeout, 10.0)):
            raise TimeoutError(f'service {name} is not available')
        done = threading.Event()
        future = client.call_async(request)
        future.add_done_callback(lambda _f: done.set())
        if not done.wait(timeout):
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
        if method == 'policy':
            g = self._load_policy().plan(rgb)
            return g.params, g.grasp_in_view, g.planning_time_s
        t0 = time.perf_counter()
        try:
            poly = polygon_from_image(rgb, self._camera)
        except ValueError as e:
            raise ValueError(f'no object contour in the view image: {e}') from e
        res = self._call(self._plan_cli, PlanGrasp.Request(polygon=polygon_to_msg(poly)),
                         '/plan_grasp')
        if not res.success:
            raise ValueError(f'/plan_grasp: {res.message}')
        g = res.grasp
        q_open = self._spec.ranges['q'][1]
        return (GripperParams(g.p1, g.p2, q_open, g.r),
                grasp_in_view_from_pose((g.x, g.y, g.gamma)), time.perf_counter() - t0)

    def _disturb(self, force: float, duration: float, seed: int) -> Disturb.Response:
        req = Disturb.Request(force_min=force, force_max=force, duration=duration, seed=seed)
        return self._call(self._disturb_cli, req, '/sim/disturb')

    def _run_trial(self, method: str, disturb: bool, force: float,
                   result: GraspResult) -> str:
        g = self._sim_cfg['grasp']
        top = float(config.load('objects')['height'])
        view_h = self._camera.view_distance
        cx, cy = self._locate()
        view = top_down(cx, cy, top + view_h)
        self._move(self._line(self._gripper_pose(), view), TRANSFER_SPEED)
        rgb = self._fresh_image()
        params, g_in_v, plan_s = self._choose(method, rgb)
        params, (gx, gy, gt) = half_turn_equivalent(params, g_in_v)
        result.planning_time_s = plan_s
        grasp_z = float(g['pin_tip_clearance']) + self._spec.pin_length
        above = view @ translation(gx, gy, 0.0) @ rot_z(gt)
        at = above.copy()
        at[2, 3] = grasp_z
        self._gripper(params, 0.5)
        notes = []
        if self._move([above]) > ARRIVAL_TOL:
            notes.append('pre-grasp not reached')
        if self._move(self._line(above, at), LINEAR_SPEED) > ARRIVAL_TOL:
            notes.append('descent blocked')
        q_min = self._spec.ranges['q'][0]
        self._gripper(GripperParams(params.p1, params.p2, q_min, params.r),
                      self.get_parameter('close_time').value)
        _, _, grip = self._state()
        closed = sim_gripper.params_from_joints(grip)
        lifted = at.copy()
        lifted[2, 3] += float(g['lift_height'])
        self._move(self._line(at, lifted), LINEAR_SPEED)
        self._fill_grasp(result.grasp, closed, (gx, gy, gt))
        hold = self._disturb(0.0, self.get_parameter('hold_check_time').value, self._trial)
        result.held = bool(hold.success and hold.held)
        if disturb and result.held:
            push = self._disturb(force, self.get_parameter('disturbance_time').value,
                                 self._trial)
            result.held_under_disturbance = bool(push.success and push.held)
            result.disturbance_n = float(push.force)
        self._gripper(GripperParams(params.p1, params.p2, self._spec.ranges['q'][1], params.r),
                      0.5)
        self._move([lifted @ translation(0.0, 0.0, -0.05)])  # z_G points down
        notes.append(f'hold check: {hold.message}')
        return (f'{method}: held={result.held} held_under_disturbance='
                f"{result.held_under_disturbance} ({'; '.join(notes)})")

    def _fill_grasp(self, msg: Grasp, params: GripperParams, g_in_v: tuple) -> None:
        """Fill the executed grasp: closed params, {V} (the image's object frame) in {G}."""
        gx, gy, gt = g_in_v
        msg.p1, msg.p2, msg.q, msg.r = (float(v) for v in params.as_array())
        x, y, gamma = grasp_in_view_from_pose((gx, gy, gt))  # the inverse is an involution
        msg.x, msg.y, msg.gamma = x, y, gamma
        pins_v = fp_polygon.transform(pins_from_params(params.as_array()), gx, gy, gt)
        msg.pins = points_to_msgs(pins_v)
        msg.pin_radius = self._spec.pin_radius

    def _on_execute(self, req: ExecuteGrasp.Request,
                    res: ExecuteGrasp.Response) -> ExecuteGrasp.Response:
        result = res.result
        try:
            method = self._check_method(req.method or self.get_parameter('method').value)
            result.method = method
            result.object_name = self._object_name
            if req.disturb and not (math.isfinite(req.disturbance_n)
                                    and 0.0 <= req.disturbance_n <= 100.0):
                raise ValueError(f'disturbance_n must be in [0, 100] N, got {req.disturbance_n}')
            self._trial += 1  # trials run one at a time (mutually exclusive callback group)
            res.message = self._run_trial(method, req.disturb, req.disturbance_n, result)
            res.success = True
        except (ValueError, TimeoutError) as e:
            res.success, res.message = False, str(e)
            self.get_logger().warn(f'/fourpin/execute_grasp: {e}')
        except Exception as e:  # noqa: BLE001 - a failed trial must not kill the node
            res.success, res.message = False, f'internal error: {type(e).__name__}: {e}'
            self.get_logger().error(traceback.format_exc())
        result.success, result.message = res.success, res.message
        result.grasp.planning_time_s = result.planning_time_s
        result.header.stamp = self.get_clock().now().to_msg()
        result.header.frame_id = 'world'
        self._result_pub.publish(result)
        return res


def main(args: list[str] | None = None) -> None:
    """Run grasp_node (multi-threaded: trials block while messages keep flowing)."""
    rclpy.init(args=args)
    node = None
    try:
        node = GraspNode()
        executor = MultiThreadedExecutor(num_threads=4)
        executor.add_node(node)
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (ValueError, ParameterException) as e:  # a bad parameter at start-up
        print(f'grasp_node: {e}', file=sys.stderr)
        raise SystemExit(2) from e
    except Exception:
        if rclpy.ok():
            raise
        # else: a callback raced the Ctrl-C shutdown of the context; that is a clean exit
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
