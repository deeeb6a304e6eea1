"""
sim_node: the PyBullet grasping cell (``fourpin.sim.cell``) as a ROS 2 node.

Physics is stepped on a wall-clock timer, ``real_time_factor`` times real time (0: as
fast as the CPU allows, in chunks of ``fast_chunk`` s of simulated time); nodes that set
``use_sim_time`` follow its ``/clock``. Publishes
``/camera/image_raw`` + ``/camera/camera_info`` (rgb8, sensor-data QoS, the in-hand
camera; re-rendered only when the joints or the object moved) and ``/joint_states`` (the
six UR5e joints, then the gripper's) at their own rates, and ``/clock``; header stamps
come from the node's clock (the simulated time with ``use_sim_time``). The robot model and
its frames as robot_state_publisher would give them: ``/robot_description`` (the URDF the
simulation loads, latched), ``/tf_static`` (world -> base_link, the URDF's fixed joints,
camera_link -> camera_optical_frame, the frame of the images) and ``/tf`` with the joint
states (the moving joints, and world -> object). Follows
``/scaled_joint_trajectory_controller/joint_trajectory`` (trajectory_msgs, as the UR
driver) and ``/fourpin_gripper/command``; serves ``/sim/spawn_object``, ``/sim/disturb``
(a random or an exact push, or with ``certify`` the certification of the grasp:
``GraspCell.certify``) and ``/sim/grasp_state`` (which pins touch, the object in {G}):
what grasp_node's grasp sequence needs of a simulated cell. The current object's name is
latched on ``/sim/object``. Names are relative (shown here in the root namespace).

A trajectory starts at its ``header.stamp`` (zero: when it arrives), as with the UR
driver's joint_trajectory_controller: one that arrives late is played from where it should
be by then, so it ends at the stamp + its last point's time whatever the delivery took.
Each gripper command taken is acknowledged on ``/fourpin_gripper/applied`` (latched
``std_msgs/Header``, stamped when it took effect): a client times its waits from there.
"""

from __future__ import annotations

import math
import threading
import time
import traceback
from collections.abc import Callable
from typing import Any

import numpy as np
from builtin_interfaces.msg import Time
from fourpin_ros.conversions import (
    CLOCK_MISMATCH,
    camera_info_msg,
    image_to_msg,
    msg_to_polygon,
    polygon_key,
    polygon_to_msg,
    seconds,
    to_time,
    transform_to_msg,
)
from fourpin_ros.node import declare_parameters, run_node, serve
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, qos_profile_sensor_data
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import CameraInfo, Image, JointState
from std_msgs.msg import Header, String
from trajectory_msgs.msg import JointTrajectory

from fourpin import kinematics, random_objects, shapes
from fourpin import polygon as fp_polygon
from fourpin.forces import Push, random_push
from fourpin.gripper import GripperParams
from fourpin.robot_model import RobotModel
from fourpin.sim.cell import GraspCell
from fourpin.sim.objects import frame_pose
from fourpin_msgs.msg import GripperCommand
from fourpin_msgs.srv import Disturb, GraspState, SpawnObject
from tf2_msgs.msg import TFMessage

SCENE_TOL = 1e-5  # m or rad: smaller motions leave the rendered image unchanged
LIFTED = 0.01  # m above the table: the object is off the table, in the gripper


def _range(lo: float, hi: float, text: str, read_only: bool = False) -> ParameterDescriptor:
    return ParameterDescriptor(description=text, read_only=read_only, floating_point_range=[
        FloatingPointRange(from_value=lo, to_value=hi, step=0.0)])


def trajectory_from_msg(msg: JointTrajectory, current: np.ndarray, late: float = 0.0
                        ) -> tuple[np.ndarray, np.ndarray]:
    """
    Convert a JointTrajectory (any joint order, positions only) to UR5e-ordered arrays.

    Returns (times (K,) s from now, positions (K, 6) rad in ``kinematics.JOINT_NAMES`` order).
    The arm's ``current`` positions become the point at t = 0 when the first point lies
    later (the UR driver starts from where the arm is). ``late`` s: how long ago the
    trajectory should have started (its header stamp; < 0: it starts later); the points
    keep their times from that start (those already past are dropped), the first one left
    no sooner than the UR speed limit lets the arm get there. Raises ValueError for missing
    joints, no points or a point with the wrong number of positions.
    """
    names = list(msg.joint_names)
    missing = [n for n in kinematics.JOINT_NAMES if n not in names]
    if missing:
        raise ValueError(f"trajectory lacks joints {', '.join(missing)}")
    if not msg.points:
        raise ValueError('trajectory has no points')
    order = [names.index(n) for n in kinematics.JOINT_NAMES]
    pos, times = [], []
    for k, p in enumerate(msg.points):
        if len(p.positions) != len(names):
            raise ValueError(f'point {k} has {len(p.positions)} positions for '
                             f'{len(names)} joints')
        pos.append(np.asarray(p.positions, dtype=float)[order])
        times.append(seconds(p.time_from_start))
    times_a, pos_a = np.array(times), np.array(pos)
    if late:
        keep = times_a > late
        keep[-1] = True             # past its end: straight to the last point
        times_a, pos_a = times_a[keep] - late, pos_a[keep]
        # no faster than the driver allows: the first point waits for the arm
        reach = np.abs(pos_a[0] - current).max() / kinematics.MAX_VELOCITY
        times_a = times_a + max(0.0, reach - times_a[0])
    if times_a[0] > 0:
        times_a, pos_a = np.r_[0.0, times_a], np.vstack([current, pos_a])
    return times_a, pos_a


class SimNode(Node):
    """Runs the cell and bridges it to the UR driver's and the gripper's ROS interface."""

    def __init__(self) -> None:
        """Declare parameters, build the cell, create publishers, timers, services."""
        super().__init__('sim_node')
        declare_parameters(self, 'fourpin_sim', 'sim_node', {
            'real_time_factor': _range(0.0, 100.0, (
                'Simulated seconds per wall second (>= 1: real time or faster; 0: as fast '
                'as the CPU allows; then run the other nodes with use_sim_time).')),
            'fast_chunk': _range(0.002, 1.0, 'Simulated seconds per physics tick at '
                                 'real_time_factor 0.', read_only=True),
            'step_rate': _range(10.0, 1000.0, 'Physics timer rate, Hz of wall time.',
                                read_only=True),
            'camera_rate': _range(0.0, 120.0, 'Camera image rate, Hz of wall time (0: no '
                                  'images).', read_only=True),
            'joint_state_rate': _range(1.0, 500.0, 'Joint state (and /tf) rate, Hz of wall '
                                       'time.', read_only=True),
            'seed': ParameterDescriptor(
                description='Seed of the initial object pose.', read_only=True,
                integer_range=[IntegerRange(from_value=0, to_value=2**31 - 1, step=1)]),
            'initial_object': ParameterDescriptor(
                description="Shape spawned at start-up (a name of fourpin.shapes; '' for "
                            'none).', read_only=True),
        })

        self.cell = GraspCell()
        self._frames = self.cell.cfg['frames']
        self._model = RobotModel.load()
        # the latest physics sample: (joint state, T_WO of the object or None), one tuple
        # so that the heartbeat thread reads a consistent pair
        self._sample: tuple[JointState, np.ndarray | None] | None = None
        self._behind_warned = False
        self._frame: tuple[np.ndarray, Image] | None = None
        obj_qos = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self._image_pub = self.create_publisher(Image, 'camera/image_raw',
                                                qos_profile_sensor_data)
        self._info_pub = self.create_publisher(CameraInfo, 'camera/camera_info',
                                               qos_profile_sensor_data)
        self._joint_pub = self.create_publisher(JointState, 'joint_states', 10)
        self._clock_pub = self.create_publisher(ClockMsg, 'clock', 10)  # relative: one per cell
        self._object_pub = self.create_publisher(String, 'sim/object', obj_qos)
        self._applied_pub = self.create_publisher(Header, 'fourpin_gripper/applied', obj_qos)
        # as robot_state_publisher and tf2_ros's broadcasters: latched description and
        # static frames (one message holds them all), /tf reliable with depth 100
        self._description_pub = self.create_publisher(String, 'robot_description', obj_qos)
        self._tf_static_pub = self.create_publisher(TFMessage, 'tf_static', obj_qos)
        self._tf_pub = self.create_publisher(TFMessage, 'tf', 100)
        self.create_subscription(JointTrajectory,
                                 'scaled_joint_trajectory_controller/joint_trajectory',
                                 self._on_trajectory, 10)
        self.create_subscription(GripperCommand, 'fourpin_gripper/command',
                                 self._on_gripper, 10)
        self.create_service(SpawnObject, 'sim/spawn_object', self._on_spawn)
        self.create_service(Disturb, 'sim/disturb', self._on_disturb)
        self.create_service(GraspState, 'sim/grasp_state', self._on_grasp_state)

        cam = self.cell.camera_model()
        self._info = camera_info_msg(cam.K, cam.width, cam.height,
                                     frame_id=self._frames['camera'])
        self._publish_model()
        self._wall0, self._sim0 = time.monotonic(), self.cell.time
        # wall-clock timers: with use_sim_time the node clock is the /clock this node drives
        wall = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(1.0 / self.get_parameter('step_rate').value, self._on_step,
                          clock=wall)
        # joint states are published from their own thread, the latest state the physics
        # left: they keep flowing (the cell's heartbeat) while a service runs the physics
        self._stop = threading.Event()
        period = 1.0 / self.get_parameter('joint_state_rate').value
        self._heartbeat = threading.Thread(target=self._publish_joints, args=(period,),
                                           daemon=True)
        self._heartbeat.start()
        rate = self.get_parameter('camera_rate').value
        if rate > 0:
            self.create_timer(1.0 / rate, self._publish_camera, clock=wall)
        first = self.get_parameter('initial_object').value
        if first:
            res = self._on_spawn(SpawnObject.Request(shape=first, random_pose=True,
                                                     seed=self.get_parameter('seed').value),
                                 SpawnObject.Response())
            if not res.success:
                self.get_logger().error(f'initial object: {res.message}')
        self.get_logger().info('cell running')

    # --- time -----------------------------------------------------------------------
    def _on_step(self) -> None:
        """
        Advance physics to real_time_factor x the wall time elapsed since the last sync.

        At factor 0: in ``fast_chunk`` s steps for most of the tick, which then returns so
        that messages get served.
        """
        rtf = self.get_parameter('real_time_factor').value
        period = 1.0 / self.get_parameter('step_rate').value
        if rtf == 0.0:  # step for most of a tick, then let the executor serve messages
            chunk = self.cell.world.steps_for(self.get_parameter('fast_chunk').value)
            end = time.monotonic() + 0.8 * period
            while time.monotonic() < end:
                self.cell.step(chunk)
            self._clock_pub.publish(ClockMsg(clock=to_time(self.cell.time)))
            self._sample_joints()
            self._resync()
            return
        target = self._sim0 + rtf * (time.monotonic() - self._wall0)
        dt = self.cell.world.time_step
        n = int((target - self.cell.time) / dt)
        cap = max(1, int(2 * rtf * period / dt))  # at most two ticks' worth: no time jumps
        if n > cap:
            if not self._behind_warned:
                self.get_logger().warn(f'physics cannot keep {rtf:g}x real time; running slower')
                self._behind_warned = True
            self._wall0, self._sim0 = time.monotonic(), self.cell.time + cap * dt
            n = cap
        if n > 0:
            self.cell.step(n)
            self._clock_pub.publish(ClockMsg(clock=to_time(self.cell.time)))
        self._sample_joints()

    def _resync(self) -> None:
        """Restart real-time pacing after a service advanced the physics by itself."""
        self._wall0, self._sim0 = time.monotonic(), self.cell.time

    # --- outputs --------------------------------------------------------------------
    def _stamp(self) -> Time:
        """
        Header stamps from the node's clock.

        With use_sim_time the simulated time itself (the clock this node publishes), else
        the wall clock.
        """
        if self.get_parameter('use_sim_time').value:
            return to_time(self.cell.time)
        return self.get_clock().now().to_msg()

    def _late(self, stamp: Time) -> float:
        """Return how long ago (s, node clock) ``stamp`` was; 0 for a zero stamp (now)."""
        if stamp.sec == 0 and stamp.nanosec == 0:
            return 0.0
        return seconds(self._stamp()) - seconds(stamp)

    def _publish_model(self) -> None:
        """Publish ``robot_description`` and the static frames (both latched)."""
        self._description_pub.publish(String(data=self._model.text))
        f, stamp = self._frames, self._stamp()
        static = [(f['world'], self._model.root, self.cell.arm_model.base),
                  *self._model.fixed_transforms(),
                  (f['camera_mount'], f['camera'], np.eye(4))]
        self._tf_static_pub.publish(TFMessage(transforms=[
            transform_to_msg(parent, child, t, stamp) for parent, child, t in static]))

    def _sample_joints(self) -> None:
        """Keep the joint state (and the object pose) the physics is in now."""
        js = self.cell.joint_state()
        msg = JointState(name=list(js.names), position=js.positions.tolist(),
                         velocity=js.velocities.tolist(), effort=js.efforts.tolist())
        msg.header.stamp = self._stamp()
        obj = self.cell.object
        self._sample = msg, None if obj is None else frame_pose(self.cell.world, obj)

    def _publish_joints(self, period: float) -> None:
        """
        Publish the latest joint state every ``period`` s (wall) until stopped, and its /tf.

        The joint states are the heartbeat (re-sent while a service runs the physics); /tf
        goes out once per stamp, as robot_state_publisher's (tf2 warns of repeated stamps).
        """
        sent = None
        while not self._stop.wait(period):
            sample = self._sample
            if sample is None:
                continue
            msg, t_wo = sample
            try:
                self._joint_pub.publish(msg)
                stamp = (msg.header.stamp.sec, msg.header.stamp.nanosec)
                if stamp != sent:
                    self._tf_pub.publish(self._tf_of(msg, t_wo))
                    sent = stamp
            except Exception:  # noqa: BLE001 - the heartbeat must outlive a bad sample
                self.get_logger().error(f'joint states / tf: {traceback.format_exc()}')

    def _tf_of(self, msg: JointState, t_wo: np.ndarray | None) -> TFMessage:
        """Build the /tf of a sample: the moving joints, and world -> object if there is one."""
        moving = self._model.joint_transforms(dict(zip(msg.name, msg.position, strict=True)))
        if t_wo is not None:
            moving.append((self._frames['world'], self._frames['object'], t_wo))
        return TFMessage(transforms=[transform_to_msg(parent, child, t, msg.header.stamp)
                                     for parent, child, t in moving])

    def _scene(self) -> np.ndarray:
        """Return what the camera view depends on: the joint positions and the object pose."""
        parts = [self.cell.joint_state().positions]
        if self.cell.object is not None:
            parts.append(frame_pose(self.cell.world, self.cell.object).ravel())
        return np.concatenate(parts)

    def _publish_camera(self) -> None:
        stamp = self._stamp()
        scene = self._scene()
        if (self._frame is None or self._frame[0].shape != scene.shape
                or np.abs(self._frame[0] - scene).max() > SCENE_TOL):  # render what changed
            self._frame = (scene, image_to_msg(self.cell.camera_image(),
                                               frame_id=self._frames['camera']))
        msg = self._frame[1]
        msg.header.stamp = stamp
        self._image_pub.publish(msg)
        self._info.header.stamp = stamp
        self._info_pub.publish(self._info)

    # --- commands -------------------------------------------------------------------
    def _on_trajectory(self, msg: JointTrajectory) -> None:
        try:
            # from its stamp: the client times its wait from there, not from the delivery
            late = self._late(msg.header.stamp)
            if abs(late) > CLOCK_MISMATCH:
                raise ValueError(f'stamped {-late:.0f} s from this node\'s clock: run every '
                                 'node with the same use_sim_time')
            if late > 0.1:
                self.get_logger().info(f'joint trajectory arrived {late:.2f} s after its '
                                       'stamp: played from the stamp')
            times, pos = trajectory_from_msg(msg, self.cell.arm.joint_positions(), late)
            self.cell.follow_trajectory(kinematics.JOINT_NAMES, times, pos)
        except ValueError as e:
            self.get_logger().warn(f'rejected joint trajectory: {e}')

    def _on_gripper(self, msg: GripperCommand) -> None:
        try:
            params = GripperParams(msg.p1, msg.p2, msg.q, msg.r)
            params.validate()
            if not math.isfinite(msg.max_effort):
                raise ValueError(f'max_effort is not finite: {msg.max_effort}')
            self.cell.command_gripper(params, msg.max_effort if msg.max_effort > 0 else None)
            self._applied_pub.publish(Header(stamp=self._stamp(),
                                             frame_id=self._frames['gripper']))
        except ValueError as e:
            self.get_logger().warn(f'rejected gripper command: {e}')

    # --- services -------------------------------------------------------------------
    def _on_spawn(self, req: SpawnObject.Request,
                  res: SpawnObject.Response) -> SpawnObject.Response:
        def work() -> str:
            if req.reset_robot:
                self.cell.reset()
            if req.shape and req.polygon.points:
                raise ValueError('give a shape or a polygon, not both')
            if req.shape:
                poly, name = shapes.get(req.shape), req.shape
            elif req.polygon.points:
                poly = fp_polygon.as_polygon(msg_to_polygon(req.polygon))
                name = f'polygon_{polygon_key(poly)[:8]}'
            else:
                poly, name = random_objects.generate(req.seed), f'random_{req.seed}'
            pose = None
            if not req.random_pose:
                if not all(math.isfinite(v) for v in (req.x, req.y, req.yaw)):
                    raise ValueError(f'pose is not finite: x={req.x} y={req.y} yaw={req.yaw}')
                self._check_on_table(req.x, req.y)
                pose = (req.x, req.y, req.yaw)
            self.cell.spawn_object(poly, pose, np.random.default_rng(req.seed))
            pose = self.cell.object_world_pose()
            res.object_name, res.polygon = name, polygon_to_msg(poly)
            res.x, res.y, res.yaw = (float(v) for v in pose)
            self._object_pub.publish(String(data=name))
            return f'spawned {name} at x={res.x:.3f} y={res.y:.3f} yaw={res.yaw:.3f}'
        return self._serve('sim/spawn_object', work, res)

    def _lifted_by(self) -> float:
        """Height (m) of the object's base above the table top."""
        top = frame_pose(self.cell.world, self.cell.object)[2, 3]
        return float(top - self.cell.object.height)

    def _check_on_table(self, x: float, y: float) -> None:
        """Raise ValueError when (x, y) m in {W} is off the table top."""
        t = self.cell.world.cfg['table']
        (cx, cy), (sx, sy) = t['centre_xy'], t['size'][:2]
        if abs(x - cx) > sx / 2 or abs(y - cy) > sy / 2:
            raise ValueError(f'pose x={x:.3f} y={y:.3f} m is off the table '
                             f'(x in [{cx - sx / 2:.2f}, {cx + sx / 2:.2f}], '
                             f'y in [{cy - sy / 2:.2f}, {cy + sy / 2:.2f}] m)')

    def _on_disturb(self, req: Disturb.Request, res: Disturb.Response) -> Disturb.Response:
        def work() -> str:
            if req.certify:
                return certify()
            dur = req.duration
            if not (math.isfinite(dur) and 0.0 < dur <= 60.0):
                raise ValueError(f'duration must be in (0, 60] s, got {dur}')
            if req.exact:
                push = Push(vector(req.force_vector, 'force_vector', 100.0),
                            vector(req.offset, 'offset', 0.1))
                if self.cell.object is None:
                    raise ValueError('no object spawned')
            else:
                lo, hi = req.force_min, req.force_max
                if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 <= lo <= hi <= 100.0):
                    raise ValueError(f'need 0 <= force_min <= force_max <= 100 N, got {lo}, {hi}')
                self._check_grasped()
                push = random_push(np.random.default_rng(req.seed), (lo, hi))
            res.force = float(np.linalg.norm(push.force))
            res.displacement, res.rotation = self.cell.push(push, dur)
            d = self.cell.cfg['disturbance']
            res.held = bool(res.displacement < float(d['threshold_position'])
                            and res.rotation < float(d['threshold_angle'])
                            and self._lifted_by() >= LIFTED)
            return (f'held={res.held} after {res.force:.2f} N for {dur:g} s: moved '
                    f'{1e3 * res.displacement:.2f} mm, {math.degrees(res.rotation):.2f} deg')

        def vector(v: Any, name: str, limit: float) -> np.ndarray:
            out = np.array([v.x, v.y, 0.0])  # planar: z is not used
            if not (np.all(np.isfinite(out)) and np.linalg.norm(out) <= limit):
                raise ValueError(f'{name} must be finite and at most {limit:g} long, got '
                                 f'({v.x}, {v.y})')
            return out

        def certify() -> str:
            self._check_grasped()
            c = self.cell.certify(tuple(req.seed_sequence) or req.seed)
            res.held, res.form_closure = bool(c.certified), bool(c.form_closure)
            res.force = float(self.cell.cfg['certification']['force'])
            res.displacement = max((p.displacement for p in c.pushes), default=0.0)
            res.rotation = max((p.rotation for p in c.pushes), default=0.0)
            return (f'certified={c.certified}: form closure {c.form_closure}, '
                    f'{len(c.pushes)} of 2 pushes of {res.force:g} N without friction, '
                    f'moved up to {1e3 * res.displacement:.2f} mm, '
                    f'{math.degrees(res.rotation):.2f} deg')
        return self._serve('sim/disturb', work, res)

    def _on_grasp_state(self, req: GraspState.Request,
                        res: GraspState.Response) -> GraspState.Response:
        def work() -> str:
            if self.cell.object is None:
                raise ValueError('no object spawned')
            contacts, pose, height, q = self.cell.touch()
            res.contacts = list(contacts)
            res.x, res.y, res.gamma = (float(v) for v in pose)
            res.height, res.q = height, q
            return f'{sum(contacts)} of 4 pins touch the object'
        return self._serve('sim/grasp_state', work, res)

    def _check_grasped(self) -> None:
        """Raise ValueError unless an object is lifted in the gripper."""
        if self.cell.object is None:
            raise ValueError('no object spawned')
        lift = self._lifted_by()
        if lift < LIFTED:
            raise ValueError(f'nothing is grasped: the object is {1e3 * lift:.1f} mm '
                             'above the table')

    def _serve(self, name: str, work: Callable[[], str], res: Any) -> Any:
        """Run a request (``fourpin_ros.node.serve``); then resync the physics clock."""
        serve(self, name, work, res)
        self._sample_joints()
        self._resync()
        return res

    def destroy_node(self) -> None:
        """Stop the joint states, release the physics client with the node."""
        self._stop.set()
        self._heartbeat.join(1.0)
        self.cell.close()
        super().destroy_node()


def main(args: list[str] | None = None) -> None:
    """Run sim_node until Ctrl-C or shutdown."""
    run_node(SimNode, 'sim_node', args)


if __name__ == '__main__':
    main()
