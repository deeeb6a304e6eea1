"""
grasp_node: grasp trials through the ROS graph, with the learned policy or the planner.

The action ``fourpin/execute_grasp`` (and its service twin) runs one trial of the core
grasp sequence, :class:`fourpin.sequence.GraspSequence`, the same code and config values
as ``fourpin table2`` in-process: locate, view, plan, approach, close, lift, hold, push,
certify, then release, on :class:`fourpin_policy.graph_cell.GraphCell` (the cell as the
ROS graph shows it). This node holds the parameters, the action and the results:

- ``method``: ``policy`` (VAE+PPO proposals aimed at their valleys' bottoms), ``plain_policy``
  (the VAE+PPO action alone) or ``planner`` (``plan_grasp`` on the cross-section recovered
  from the view image), as :class:`fourpin.methods.GraspMethod` runs them;
- a goal's ``seed``, ``object_index`` and ``trial`` give the trial the seeds of
  ``fourpin table2`` (its pushes and certification);
- the goal ends SUCCEEDED when the object was held (``certified`` is in the result),
  ABORTED when it was not (the result names the stage that failed), CANCELED on a cancel:
  the arm is stopped through its controller and the palms open;
- the outcome is the result and is published on ``fourpin/grasp_result`` (object name from
  the simulator's latched ``sim/object``); each plan is shown on ``fourpin/grasp_markers``
  (latched, :mod:`fourpin_ros.markers`), its outcome added when the trial ends.

Names are relative: a namespace (``--ros-args -r __ns:=/cell1``) moves the whole cell. The
waits count in the cell's time (the stamps of ``joint_states``), so the node's own clock
(``use_sim_time`` or not) only stamps its results.
"""

from __future__ import annotations

import threading
import time
import traceback
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import numpy as np
from fourpin_ros.conversions import goal_to_trial, polygon_to_msg, trial_to_result
from fourpin_ros.markers import add_outcome, clear_markers, plan_markers
from fourpin_ros.node import declare_parameters, float_range, in_thread, run_node
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile
from visualization_msgs.msg import MarkerArray

from fourpin import config, kinematics
from fourpin.gripper import GripperParams, default_spec
from fourpin.methods import METHODS, POLICY_METHODS, GraspMethod
from fourpin.sequence import GraspSequence, Plan
from fourpin_msgs.action import ExecuteGrasp as ExecuteGraspAction
from fourpin_msgs.msg import GraspResult
from fourpin_msgs.srv import ExecuteGrasp, PlanGrasp
from fourpin_policy.graph_cell import Canceled, GraphCell

EXECUTE = 'fourpin/execute_grasp'  # the action, and its service twin


class GraspNode(Node):
    """Runs grasp trials on request (see the module docstring)."""

    def __init__(self) -> None:
        """Declare parameters, topics, clients and the /fourpin/execute_grasp service."""
        super().__init__('grasp_node')
        self._sim_cfg = sim = config.load('sim')   # the grasp sequence's values, as in-process
        declare_parameters(self, 'fourpin_policy', 'grasp_node', {
            'method': ParameterDescriptor(
                description='How the grasp is chosen: policy (VAE+PPO proposals aimed at '
                            'their valleys), plain_policy (the VAE+PPO action alone) or '
                            'planner (/plan_grasp on the camera contour).',
                additional_constraints="one of: 'policy', 'planner', 'plain_policy'"),
            'policy_path': ParameterDescriptor(
                description='PPO policy file (with its .json sidecar); empty: '
                            'config/learn.yaml.', read_only=True),
            'allow_untrusted_policy': ParameterDescriptor(
                description='Load a policy file whose SHA-256 is not the one its sidecar '
                            'records (it is unpickled: only for files you trust).',
                read_only=True),
            'arm_controller': ParameterDescriptor(
                description='The arm\'s trajectory controller: its action '
                            '<arm_controller>/follow_joint_trajectory moves the arm (relative '
                            'names; the UR driver\'s scaled_joint_trajectory_controller).',
                read_only=True),
            'motion_timeout': float_range(1.0, 600.0, 'Wall-clock guard of each wait, s (a '
                                          'motion adds its duration over the speed '
                                          'scaling).'),
            'arrival_timeout': float_range(
                0.1, 600.0, 'Cell time after a trajectory\'s end the arm may take to reach its '
                'target (the goal\'s goal_time_tolerance); later, the controller reports it '
                'held up and the trial goes on from there, s.'),
            'input_timeout': float_range(
                0.2, 60.0, 'Wall-clock silence of joint_states or the camera (while waited '
                'on), or of a service being called, that fails the running trial, s.'),
        })
        self._check_method(self.get_parameter('method').value)
        self.add_on_set_parameters_callback(self._on_set_parameters)

        self._spec = default_spec()
        self._policy: Any = None
        self.cell = GraphCell(self, kinematics.ArmModel.from_config(sim))
        latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self._result_pub = self.create_publisher(GraspResult, 'fourpin/grasp_result', 10)
        self._marker_pub = self.create_publisher(MarkerArray, 'fourpin/grasp_markers', latched)
        self._markers: MarkerArray | None = None   # of the running trial's plan
        self._plan_cli = self.create_client(PlanGrasp, 'plan_grasp',
                                            callback_group=ReentrantCallbackGroup())
        self._busy = threading.Lock()       # one trial at a time, goal or service request
        # trials wait on threads of their own (a second is refused at once, not queued)
        self._trials = ThreadPoolExecutor(2, thread_name_prefix='trial')
        self._reserved: bytes | None = None  # the accepted goal that holds _busy, not yet run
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
                self._policy = GraspPolicy.load(
                    path, allow_untrusted=self.get_parameter('allow_untrusted_policy').value)
            except (FileNotFoundError, OSError) as e:
                raise ValueError(f'cannot load the policy: {e}') from e
        return self._policy

    def _plan_service(self, poly: np.ndarray) -> Plan | None:
        """Plan with the planner through ``plan_grasp`` (timed: the round trip)."""
        t0 = time.perf_counter()
        res = self.cell.call(self._plan_cli, PlanGrasp.Request(polygon=polygon_to_msg(poly)))
        dt = time.perf_counter() - t0
        if not res.success:
            self.get_logger().info(f'{self.resolve_service_name(self._plan_cli.srv_name)}: '
                                   f'{res.message}')
            return None
        g = res.grasp
        return Plan(params=GripperParams(g.p1, g.p2, self._spec.ranges['q'][1], g.r),
                    pose=(g.x, g.y, g.gamma), planning_time_s=dt, source='planner', depth=0.0)

    def _sequence(self, method: str) -> GraspSequence:
        """Build the grasp sequence of ``method`` on the graph's cell (markers per plan)."""
        policy = self._load_policy() if method in POLICY_METHODS else None
        method_plan = GraspMethod(method, policy, self.cell.camera_model(), self._plan_service)

        def plan(rgb: np.ndarray, attempt: int) -> Plan | None:
            planned = method_plan(rgb, attempt)
            if planned is not None:
                self._show_plan(rgb, planned, seq.grasp_depth)
            return planned

        seq = GraspSequence(self.cell, plan, sim_config=self._sim_cfg)
        return seq

    def _run_trial(self, seq: GraspSequence, method: str, args: tuple,
                   result: GraspResult) -> str:
        """Run one trial (``args``: :func:`goal_to_trial`) on the graph; fill ``result``."""
        self._markers = None
        self._marker_pub.publish(clear_markers())       # the last trial's plan goes
        index, k, seed, force = args
        t = seq.trial(index, k, seed, force or 0.0)
        if t.held:                     # else the safe stop puts the object down
            self.cell.stage('release')
            seq.release()
        trial_to_result(t, force, self._spec.pin_radius, result)
        return (f'{method}: held={result.held} held_under_disturbance='
                f'{result.held_under_disturbance} certified={result.certified} '
                f"({t.failure or 'all stages passed'}: {t.message})")

    def _make_safe(self, seq: GraspSequence) -> str:
        """After a trial that did not hold: the sequence's safe stop, never an exception."""
        self.cell.on_stage, self.cell.cancelled = (lambda _s: None), (lambda: False)
        try:
            return seq.make_safe()
        except (ValueError, TimeoutError) as e:
            self.get_logger().error(f'the cell could not be made safe: {e}')
            return f'could not make the cell safe: {e}'

    def _show_plan(self, rgb: np.ndarray, planned: Plan, depth: float) -> None:
        """Publish the markers of a plan (outside the timed planning: its GQS, ~25 ms)."""
        self._markers, why = plan_markers(
            self._sim_cfg['frames']['gripper'], self.get_clock().now().to_msg(), rgb,
            self.cell.camera_model(), planned, depth, self._spec)
        if why:
            self.get_logger().info(f'grasp markers without a GQS: {why}')
        self._marker_pub.publish(self._markers)

    # --- the action and its service twin ---------------------------------------------
    def _on_goal_request(self, goal: Any) -> GoalResponse:
        """One trial at a time: a goal arriving during one is rejected."""
        return GoalResponse.REJECT if self._busy.locked() else GoalResponse.ACCEPT

    def _on_goal_accepted(self, handle: Any) -> None:
        """Take the trial as the goal is accepted (not later: a second goal could pass)."""
        if self._busy.acquire(blocking=False):
            self._reserved = bytes(handle.goal_id.uuid)
        handle.execute()

    async def _on_goal(self, handle: Any) -> ExecuteGraspAction.Result:
        """Run the goal's trial, publishing the stages as feedback; a cancel stops it."""
        reserved = self._reserved == bytes(handle.goal_id.uuid)
        if reserved:
            self._reserved = None
        t0 = self.get_clock().now()   # the node's clock (simulated with use_sim_time)

        def stage(name: str) -> None:
            elapsed = (self.get_clock().now() - t0).nanoseconds * 1e-9
            handle.publish_feedback(ExecuteGraspAction.Feedback(stage=name, elapsed=elapsed))

        ok, message, result = await in_thread(self, self._trials, lambda: self._execute(
            handle.request, stage, lambda: handle.is_cancel_requested, reserved))
        if handle.is_cancel_requested:
            handle.canceled()
        elif result.held:      # SUCCEEDED means held; certified is in the result
            handle.succeed()
        else:                  # not held: the result names the stage that failed
            handle.abort()
        return ExecuteGraspAction.Result(success=ok, message=message, result=result)

    async def _on_execute(self, req: ExecuteGrasp.Request,
                          res: ExecuteGrasp.Response) -> ExecuteGrasp.Response:
        """Serve the action as a plain service (no feedback, no cancel): ros2 service call."""
        res.success, res.message, res.result = await in_thread(
            self, self._trials, lambda: self._execute(req, lambda _s: None, lambda: False))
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
        self.cell.on_stage, self.cell.cancelled = stage, cancelled
        seq = None
        try:
            method = self._check_method(req.method or self.get_parameter('method').value)
            result.method = method
            args = goal_to_trial(req)
            seq = self._sequence(method)
            ok, message = True, self._run_trial(seq, method, args, result)
        except (Canceled, ValueError, TimeoutError) as e:
            ok, message = False, str(e)
            self.get_logger().warn(f'{self.resolve_service_name(EXECUTE)}: {e}')
        except Exception as e:  # noqa: BLE001 - a failed trial must not kill the node
            ok, message = False, f'internal error: {type(e).__name__}: {e}'
            self.get_logger().error(traceback.format_exc())
        try:
            if seq is not None and not result.held:   # the trial lock is still ours
                result.safe_stop = self._make_safe(seq)
                message = f'{message}; {result.safe_stop}'
        finally:
            self.cell.on_stage, self.cell.cancelled = (lambda _s: None), (lambda: False)
            self._busy.release()
        result.success, result.message = ok, message
        result.object_name = self.cell.object_name   # latched: surely here by the trial's end
        result.header.stamp = self.get_clock().now().to_msg()
        result.header.frame_id = self._sim_cfg['frames']['world']
        self._result_pub.publish(result)
        if self._markers is not None:   # the plan's markers get the outcome
            self._marker_pub.publish(add_outcome(self._markers, result.held, result.certified))
        return ok, message, result


def main(args: list[str] | None = None) -> None:
    """Run grasp_node (one executor thread; the trials on their own)."""
    run_node(GraspNode, 'grasp_node', args)


if __name__ == '__main__':
    main()
