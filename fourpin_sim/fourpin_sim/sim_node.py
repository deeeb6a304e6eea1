"""
sim_node: the PyBullet grasping cell (``fourpin.sim.cell``) as a ROS 2 node, in real time.

It behaves as the UR driver of a real UR5e beside a camera and the gripper. Publishes
``/camera/image_raw`` + ``/camera/camera_info`` (rgb8, sensor-data QoS, the in-hand camera
of ``camera_width`` x ``camera_height`` px and ``camera_fov``, drawn in a process of its
own (:class:`fourpin.sim.camera_process.CameraProcess`) from a sample of the scene and
stamped with the sample's time; re-drawn only when the joints or the object moved),
``/camera/depth/image_raw`` + ``/camera/depth/camera_info`` (32FC1, m, registered to the
colour image as an RGB-D driver gives it; published while someone subscribes),
``/joint_states`` (the six UR5e joints, then the gripper's),
``/speed_scaling_state_broadcaster/speed_scaling`` (std_msgs/Float64, the fraction 0..1 of
the ``speed_scaling`` parameter, the UR's speed slider) and ``/clock``. The robot model
and its frames as robot_state_publisher would give them: ``/robot_description`` (the URDF
the simulation loads, latched), ``/tf_static`` (world -> base_link, the URDF's fixed
joints, camera_link -> camera_optical_frame, the frame of the images) and ``/tf`` with the
joint states (the moving joints, and world -> object). The arm takes trajectories as the
UR driver's ``scaled_joint_trajectory_controller``
(:mod:`fourpin_sim.trajectory_controller`: the ``joint_trajectory`` topic and the
``follow_joint_trajectory`` action), played ``speed_scaling`` x slower. Follows
``/fourpin_gripper/command``; serves ``/sim/spawn_object``, ``/sim/disturb`` (a random or
an exact push, or with ``certify`` the certification of the grasp: ``GraspCell.certify``)
and ``/sim/grasp_state`` (which pins touch, the object in {G}): what grasp_node's grasp
sequence needs of a simulated cell. The current object's name is latched on
``/sim/object``. Names are relative (shown here in the root namespace). Each gripper
command taken is acknowledged on ``/fourpin_gripper/applied`` (latched
``std_msgs/Header``, stamped when it took effect): a client times its waits from there.

**One clock.** The cell's clock is an epoch + the simulated time, the epoch being the wall
time when the node started (when its paced physics starts, the cell built). Every stamp
the node gives (joint states, /tf, /tf_static, images, camera_info, the gripper's
acknowledgement, the action's feedback) and ``/clock`` are this clock, with or without
``use_sim_time``, and trajectory stamps are read in it.
The physics is paced at ``real_time_factor`` x wall time (0: as fast as the CPU allows);
when it cannot keep up it runs slower and says so once, and its stamps then honestly lag
wall time: a lagging physics has no state to give at a wall-time stamp. So nodes with
``use_sim_time`` agree with the cell exactly, the others (wall clock) within that lag
(none at factor 1 when the physics keeps pace), and a trajectory plays from its stamp
either way.

**Nothing blocks the world.** One single-threaded executor runs everything that touches
the physics (pybullet is not thread safe): the stepping timer, the camera timer, the
commands and the services (the coroutine ones, sim/spawn_object, sim/disturb and the
action, in a reentrant callback group, so that one waiting holds no other back; with one
thread, still one callback at a time). A spawn's polygon is checked, and its mesh files
written, on a worker thread (``fourpin_ros.node.in_thread``: no pybullet there). The
stepping timer advances the physics in real time and publishes a sample (/clock, joint
states, /tf, the action's feedback and checks) every ``1 / joint_state_rate`` s of wall
time's worth of simulated time; images are drawn on another core, so a render (~60 ms)
does not stall it. A push of ``sim/disturb`` runs inside that loop one physics step at a
time (``GraspCell.push_steps``), and a certification in a worker process of its own, on a
certification rig from a snapshot of the grasp (``GraspCell.certification``: the same
verdict as in-process; meanwhile a world at factor 0 runs at ``CERTIFY_PACE`` x real
time, as it only holds, so that the worker has the CPU); the service callback is a
coroutine that checks the whole request first and then awaits a Future that the stepping
timer completes. So joint states, /tf, /clock and images keep coming, fresh, while a
disturbance runs; one disturbance at a time (a spawn ends a running push).

A trajectory starts at its ``header.stamp`` (zero: when it arrives), as with the UR
driver's joint_trajectory_controller: one that arrives late is played from where it should
be by then, so it ends at the stamp + its last point's (scaled) time whatever the delivery
took.
"""

from __future__ import annotations

import math
import time
from collections.abc import Generator
from concurrent.futures import Future as WorkFuture
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor
from dataclasses import dataclass, replace
from multiprocessing import get_context
from typing import Any

import numpy as np
from builtin_interfaces.msg import Time
from fourpin_ros.conversions import (
    NS,
    camera_info_msg,
    depth_to_msg,
    image_to_msg,
    msg_to_polygon,
    polygon_key,
    polygon_to_msg,
    transforms_to_msgs,
)
from fourpin_ros.node import (
    declare_parameters,
    float_range,
    in_thread,
    run_node,
    serve,
    serve_async,
)
from geometry_msgs.msg import Vector3
from rcl_interfaces.msg import IntegerRange, ParameterDescriptor
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, qos_profile_sensor_data
from rclpy.task import Future
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import CameraInfo, Image, JointState
from std_msgs.msg import Float64, Header, String

from fourpin import polygon as fp_polygon
from fourpin import random_objects, shapes
from fourpin.forces import Push, held_within, random_push
from fourpin.gripper import GripperParams
from fourpin.robot_model import RobotModel
from fourpin.sim.camera_process import CameraProcess
from fourpin.sim.cell import GraspCell, prepare_certification
from fourpin.sim.objects import frame_pose
from fourpin.vision.camera import CameraModel
from fourpin_msgs.msg import GripperCommand
from fourpin_msgs.srv import Disturb, GraspState, SpawnObject
from fourpin_sim.trajectory_controller import TrajectoryController
from tf2_msgs.msg import TFMessage

SCENE_TOL = 1e-5  # m or rad: smaller motions leave the rendered image unchanged
LIFTED = 0.01  # m above the table: the object is off the table, in the gripper
# s of wall time: a stall this long (an image render, a spawn) is made up by stepping
# faster; a longer lag is lost (the physics runs slower than real time)
CATCH_UP = 0.3
SPEED_SCALING_RATE = 10.0  # Hz (wall) of speed_scaling_state_broadcaster/speed_scaling
BUSY = 0.9  # share of a physics tick spent stepping at most: the rest serves messages
# x real time of a world at factor 0 while it certifies: it only holds the grasp, and the
# certification's worker needs the CPU (at 1x this world takes ~30 % of a core)
CERTIFY_PACE = 0.2


def _pixels(text: str) -> ParameterDescriptor:
    return ParameterDescriptor(description=text, read_only=True, integer_range=[
        IntegerRange(from_value=16, to_value=4096, step=1)])


@dataclass
class _Disturbance:
    """The running ``sim/disturb``: ``done`` completes on the executor thread."""

    done: Future
    steps: Generator[None, None, Any] | None = None  # a push, one physics step per next()
    work: WorkFuture | None = None                   # a certification in the worker process


class SimNode(Node):
    """Runs the cell and bridges it to the UR driver's and the gripper's ROS interface."""

    def __init__(self) -> None:
        """Declare parameters, build the cell, create publishers, timers, services."""
        super().__init__('sim_node')
        declare_parameters(self, 'fourpin_sim', 'sim_node', {
            'real_time_factor': float_range(0.0, 100.0, (
                'Simulated seconds per wall second (>= 1: real time or faster; 0: as fast '
                'as the CPU allows; then run the other nodes with use_sim_time).')),
            'fast_chunk': float_range(
                0.002, 1.0, 'Simulated seconds per physics tick at real_time_factor 0.',
                read_only=True),
            'step_rate': float_range(10.0, 1000.0, 'Physics timer rate, Hz of wall time.',
                                     read_only=True),
            'camera_rate': float_range(
                0.0, 120.0, 'Camera image rate, Hz of wall time (0: no images).',
                read_only=True),
            'joint_state_rate': float_range(
                1.0, 500.0, 'Joint state (and /tf, speed scaling, action feedback) rate, Hz '
                'of wall time.', read_only=True),
            'speed_scaling': float_range(
                0.1, 1.0, 'Fraction of their own speed at which trajectories play (the UR '
                'speed slider).'),
            'goal_tolerance': float_range(
                0.0001, 1.0, 'rad, the FollowJointTrajectory goal tolerance of a joint the '
                'goal gives none.'),
            'goal_time_tolerance': float_range(
                0.0, 60.0, 's of cell time a FollowJointTrajectory goal may take beyond its '
                'end, when it gives none.'),
            'camera_width': _pixels('Image width, px.'),
            'camera_height': _pixels('Image height, px.'),
            'camera_fov': float_range(0.01, 3.1, 'rad, the camera\'s field of view (both axes).',
                                      read_only=True),
            'seed': ParameterDescriptor(
                description='Seed of the initial object pose.', read_only=True,
                integer_range=[IntegerRange(from_value=0, to_value=2**31 - 1, step=1)]),
            'initial_object': ParameterDescriptor(
                description="Shape spawned at start-up (a name of fourpin.shapes; '' for "
                            'none).', read_only=True),
        })
        param = self.get_parameter
        cam = replace(CameraModel.from_config(), width=param('camera_width').value,
                      height=param('camera_height').value, fov=param('camera_fov').value)
        self.cell = GraspCell(camera=cam)
        # images are drawn on another core: a render (~60 ms) would stall the physics
        self._camera: CameraProcess | None = CameraProcess(cam)
        self._frames = self.cell.cfg['frames']
        self._model = RobotModel.load()
        self._behind_warned = False
        self._frame: tuple[np.ndarray, Image, Image] | None = None  # scene, colour, depth
        self._clocked: float | None = None    # the simulated time last on /clock
        self._tf_stamp: Time | None = None
        self._disturbance: _Disturbance | None = None
        # certifications run in a process of their own: on a thread they would share the
        # interpreter lock with the physics loop and take twice as long
        self._worker = ProcessPoolExecutor(max_workers=1, mp_context=get_context('spawn'))
        self._preparer = ThreadPoolExecutor(1, thread_name_prefix='spawn')   # no pybullet
        self._worker.submit(prepare_certification, self.cell.cfg)   # built meanwhile
        obj_qos = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self._image_pub = self.create_publisher(Image, 'camera/image_raw',
                                                qos_profile_sensor_data)
        self._info_pub = self.create_publisher(CameraInfo, 'camera/camera_info',
                                               qos_profile_sensor_data)
        # as an RGB-D driver: the depth registered to the colour image, its own camera_info
        self._depth_pub = self.create_publisher(Image, 'camera/depth/image_raw',
                                                qos_profile_sensor_data)
        self._depth_info_pub = self.create_publisher(CameraInfo, 'camera/depth/camera_info',
                                                     qos_profile_sensor_data)
        self._joint_pub = self.create_publisher(JointState, 'joint_states', 10)
        self._speed_pub = self.create_publisher(
            Float64, 'speed_scaling_state_broadcaster/speed_scaling', 10)
        self._clock_pub = self.create_publisher(ClockMsg, 'clock', 10)  # relative: one per cell
        self._object_pub = self.create_publisher(String, 'sim/object', obj_qos)
        self._applied_pub = self.create_publisher(Header, 'fourpin_gripper/applied', obj_qos)
        # as robot_state_publisher and tf2_ros's broadcasters: latched description and
        # static frames (one message holds them all), /tf reliable with depth 100
        self._description_pub = self.create_publisher(String, 'robot_description', obj_qos)
        self._tf_static_pub = self.create_publisher(TFMessage, 'tf_static', obj_qos)
        self._tf_pub = self.create_publisher(TFMessage, 'tf', 100)
        # coroutine callbacks: a pending one would hold the node's default (mutually
        # exclusive) callback group, and the stepping timer with it. One thread runs them
        # all, so reentrant here still means one callback at a time
        waiting = ReentrantCallbackGroup()
        self.controller = TrajectoryController(self, self.cell, self._stamp, waiting)
        self.create_subscription(GripperCommand, 'fourpin_gripper/command',
                                 self._on_gripper, 10)
        self.create_service(SpawnObject, 'sim/spawn_object', self._on_spawn,
                            callback_group=waiting)
        self.create_service(Disturb, 'sim/disturb', self._on_disturb, callback_group=waiting)
        self.create_service(GraspState, 'sim/grasp_state', self._on_grasp_state)

        cam = self.cell.camera_model()
        self._info = camera_info_msg(cam.K, cam.width, cam.height,
                                     frame_id=self._frames['camera'])
        first = param('initial_object').value
        if first:
            try:
                self._place(self.cell.prepare_object(shapes.get(first)), first, None,
                            SpawnObject.Request(seed=param('seed').value),
                            SpawnObject.Response())
            except ValueError as e:
                self.get_logger().error(f'initial object: {e}')
        if self.cell.object is None:   # a restarted cell: no object is no stale name
            self._object_pub.publish(String(data=''))
        # the cell clock (ns): it reads the wall time now, as the paced physics starts
        self._epoch = time.time_ns() - round(self.cell.time * 1e9)
        self._publish_model()
        self._rtf = param('real_time_factor').value
        self._wall0, self._sim0 = time.monotonic(), self.cell.time
        self._since_sample, self._sampled_at = 0, time.monotonic()
        # wall-clock timers: with use_sim_time the node clock is the /clock this node drives
        wall = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(1.0 / param('step_rate').value, self._on_step, clock=wall)
        # as ur_controllers' speed_scaling_state_broadcaster, at its own (lower) rate: every
        # message costs each subscribing rclpy node a wake-up
        self.create_timer(1.0 / SPEED_SCALING_RATE, lambda: self._speed_pub.publish(
            Float64(data=self.cell.speed_scaling)), clock=wall)
        rate = param('camera_rate').value
        if rate > 0:
            self.create_timer(1.0 / rate, self._publish_camera, clock=wall)
        else:
            self._camera.close()
            self._camera = None
        self._sample()
        self.get_logger().info('cell running')

    # --- time -----------------------------------------------------------------------
    def _on_step(self) -> None:
        """
        Advance the physics to real_time_factor x the wall time since the last sync.

        Samples on the way (:meth:`_sample`); at factor 0 in ``fast_chunk`` s steps. Each
        tick steps for at most ``BUSY`` of its period (at factor 0 all of it: the next tick
        is then due at once, and the messages that arrived meanwhile are served between
        the two), then returns so that messages get served; a lag up to ``CATCH_UP`` s is
        made up over the next ticks.
        """
        self._collect_certification()
        self._collect_image()
        param = self.get_parameter
        scaling = param('speed_scaling').value
        if scaling != self.cell.speed_scaling:
            self.cell.set_speed_scaling(scaling)
        rtf, rate = param('real_time_factor').value, param('joint_state_rate').value
        job = self._disturbance
        if rtf == 0.0 and job is not None and job.work is not None:
            rtf = CERTIFY_PACE
        now = time.monotonic()
        deadline = now + (1.0 if rtf == 0.0 else BUSY) / param('step_rate').value
        if rtf != self._rtf:  # a new factor paces from now on
            self._rtf, self._wall0, self._sim0 = rtf, now, self.cell.time
        if rtf == 0.0:
            chunk = self.cell.world.steps_for(param('fast_chunk').value)
            while time.monotonic() < deadline:
                self._physics(chunk)
                if time.monotonic() - self._sampled_at >= 1.0 / rate:
                    self._sample()
        else:
            dt = self.cell.world.time_step
            lag = self._sim0 + rtf * (now - self._wall0) - self.cell.time
            if lag > rtf * CATCH_UP:
                if not self._behind_warned:
                    self.get_logger().warn(f'physics cannot keep {rtf:g}x real time; '
                                           'running slower')
                    self._behind_warned = True
                self._wall0, self._sim0, lag = now, self.cell.time, 0.0
            steps = int(lag / dt)
            every = max(1, round(rtf / rate / dt))   # physics steps per sample
            while steps > 0 and time.monotonic() < deadline:
                n = min(steps, max(1, every - self._since_sample))
                self._physics(n)
                steps -= n
                self._since_sample += n
                if self._since_sample >= every:
                    self._sample()

    def _physics(self, n: int) -> None:
        """Advance ``n`` physics steps: the running push's first, then the cell's own."""
        job = self._disturbance
        while n > 0 and job is not None and job.steps is not None:
            try:
                next(job.steps)
                n -= 1
            except StopIteration as end:
                self._end_disturbance(result=end.value)
                job = None
            except Exception as e:  # noqa: BLE001 - the service reports it, the world goes on
                self._end_disturbance(error=e)
                job = None
        if n > 0:
            self.cell.step(n)

    def _stamp(self) -> Time:
        """Return the cell clock now: the epoch (wall time at start) + the simulated time."""
        sec, nanosec = divmod(self._epoch + round(self.cell.time * 1e9), NS)
        return Time(sec=sec, nanosec=nanosec)

    def _publish_clock(self) -> Time:
        """Publish the cell clock on /clock when it moved; return it (for stamps)."""
        stamp = self._stamp()
        if self.cell.time != self._clocked:
            self._clock_pub.publish(ClockMsg(clock=stamp))
            self._clocked = self.cell.time
        return stamp

    # --- outputs --------------------------------------------------------------------
    def _publish_model(self) -> None:
        """Publish ``robot_description`` and the static frames (both latched)."""
        self._description_pub.publish(String(data=self._model.text))
        f, stamp = self._frames, self._stamp()
        static = [(f['world'], self._model.root, self.cell.arm_model.base),
                  *self._model.fixed_transforms(),
                  (f['camera_mount'], f['camera'], np.eye(4))]
        self._tf_static_pub.publish(TFMessage(transforms=transforms_to_msgs(static, stamp)))

    def _sample(self) -> None:
        """
        Publish the physics' state now: /clock, joint states, /tf.

        The trajectory controller then gives its feedback and checks its goal. /tf goes out
        once per stamp, as robot_state_publisher's (tf2 warns of repeated stamps), and only
        while someone listens: its transforms are a tenth of the loop's time at factor 0.
        """
        self._since_sample, self._sampled_at = 0, time.monotonic()
        stamp = self._publish_clock()
        js = self.cell.joint_state()
        msg = JointState(name=list(js.names), position=js.positions.tolist(),
                         velocity=js.velocities.tolist(), effort=js.efforts.tolist())
        msg.header.stamp = stamp
        self._joint_pub.publish(msg)
        if stamp != self._tf_stamp and self._tf_pub.get_subscription_count():
            self._tf_pub.publish(self._tf_of(msg))
            self._tf_stamp = stamp
        self.controller.update()

    def _tf_of(self, msg: JointState) -> TFMessage:
        """Build the /tf of a sample: the moving joints, and world -> object if there is one."""
        moving = self._model.joint_transforms(dict(zip(msg.name, msg.position, strict=True)))
        if self.cell.object is not None:
            moving.append((self._frames['world'], self._frames['object'],
                           frame_pose(self.cell.world, self.cell.object)))
        return TFMessage(transforms=transforms_to_msgs(moving, msg.header.stamp))

    def _scene(self) -> np.ndarray:
        """Return what the camera view depends on: the joint positions and the object pose."""
        parts = [self.cell.joint_state().positions]
        if self.cell.object is not None:
            parts.append(frame_pose(self.cell.world, self.cell.object).ravel())
        return np.concatenate(parts)

    def _publish_image(self, stamp: Time) -> None:
        """Publish the frame (colour, and depth while someone listens) stamped ``stamp``."""
        _, rgb, depth = self._frame
        pairs = [(self._image_pub, rgb, self._info_pub)]
        if self._depth_pub.get_subscription_count():
            pairs.append((self._depth_pub, depth, self._depth_info_pub))
        self._info.header.stamp = stamp
        for pub, msg, info_pub in pairs:
            msg.header.stamp = stamp
            pub.publish(msg)
            info_pub.publish(self._info)

    def _collect_image(self) -> None:
        """Publish a frame the camera process has drawn, stamped when its scene was sampled."""
        done = self._camera.poll() if self._camera is not None else None
        if done is not None:
            (scene, stamp), rgb, depth = done
            frame = self._frames['camera']
            self._frame = (scene, image_to_msg(rgb, frame_id=frame),
                           depth_to_msg(depth, frame_id=frame))
            self._publish_image(stamp)

    def _publish_camera(self) -> None:
        """
        Run the camera's tick.

        A moved scene goes to the camera process to be drawn (published when done); an
        unchanged one is published again, stamped now.
        """
        scene = self._scene()
        stamp = self._publish_clock()
        if (self._frame is not None and self._frame[0].shape == scene.shape
                and np.abs(self._frame[0] - scene).max() <= SCENE_TOL):
            self._publish_image(stamp)      # the view has not changed
        elif not self._camera.busy:         # else the camera is still drawing the last one
            obj = self.cell.object
            self._camera.submit(self.cell.joint_state().positions,
                                None if obj is None else frame_pose(self.cell.world, obj),
                                (scene, stamp))

    # --- commands -------------------------------------------------------------------
    def _on_gripper(self, msg: GripperCommand) -> None:
        try:
            params = GripperParams(msg.p1, msg.p2, msg.q, msg.r)
            params.validate()
            limit = self.cell.spec.max_effort
            if not (math.isfinite(msg.max_effort) and msg.max_effort <= limit):
                raise ValueError(f'max_effort must be finite and at most the motors\' '
                                 f'{limit:g} N (0: that limit), got {msg.max_effort:.4g} N')
            self.cell.command_gripper(params, msg.max_effort if msg.max_effort > 0 else None)
            self._applied_pub.publish(Header(stamp=self._stamp(),
                                             frame_id=self._frames['gripper']))
        except ValueError as e:
            self.get_logger().warn(f'rejected gripper command: {e}')

    # --- services -------------------------------------------------------------------
    async def _on_spawn(self, req: SpawnObject.Request,
                        res: SpawnObject.Response) -> SpawnObject.Response:
        async def work() -> str:
            if req.shape and req.polygon.points:
                raise ValueError('give a shape or a polygon, not both')
            pose = None
            if not req.random_pose:
                if not all(math.isfinite(v) for v in (req.x, req.y, req.yaw)):
                    raise ValueError(f'pose is not finite: x={req.x} y={req.y} yaw={req.yaw}')
                self._check_on_table(req.x, req.y)
                pose = (req.x, req.y, req.yaw)
            if req.shape:
                poly, name = shapes.get(req.shape), req.shape
            elif req.polygon.points:
                fp_polygon.check_vertex_count(len(req.polygon.points))   # before any work
                poly = msg_to_polygon(req.polygon)
                name = ''
            else:
                poly, name = random_objects.generate(req.seed), f'random_{req.seed}'
            # checked, and its files written, beside the physics; the world steps meanwhile
            poly = await in_thread(self, self._preparer, lambda: self.cell.prepare_object(poly))
            name = name or f'polygon_{polygon_key(poly)[:8]}'
            return self._place(poly, name, pose, req, res)
        return await serve_async(self, 'sim/spawn_object', work, res)

    def _place(self, poly: np.ndarray, name: str, pose: tuple[float, float, float] | None,
               req: SpawnObject.Request, res: SpawnObject.Response) -> str:
        """Replace the object by the prepared ``poly`` (the request is checked); a message."""
        if self._disturbance is not None and self._disturbance.steps is not None:
            # a push of the object replaced ends (a certification has its snapshot)
            self._end_disturbance(error=ValueError('the object was replaced (sim/spawn_'
                                                   'object) during the push'))
        if req.reset_robot:
            self.cell.reset()
        self.cell.spawn_object(poly, pose, np.random.default_rng(req.seed))
        if self._camera is not None:
            self._camera.set_object(poly)
        pose = self.cell.object_world_pose()
        res.object_name, res.polygon = name, polygon_to_msg(poly)
        res.x, res.y, res.yaw = (float(v) for v in pose)
        self._object_pub.publish(String(data=name))
        return f'spawned {name} at x={res.x:.3f} y={res.y:.3f} yaw={res.yaw:.3f}'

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

    async def _on_disturb(self, req: Disturb.Request,
                          res: Disturb.Response) -> Disturb.Response:
        async def work() -> str:
            # the whole request is checked before anything runs
            if self._disturbance is not None:
                raise ValueError('another sim/disturb request is running: one at a time')
            if req.certify:
                return await certify()
            dur = req.duration
            if not (math.isfinite(dur) and 0.0 < dur <= 60.0):
                raise ValueError(f'duration must be in (0, 60] s, got {dur}')
            if req.exact:
                push = Push(vector(req.force_vector, 'force_vector', 100.0),
                            vector(req.offset, 'offset', 0.1))
            else:
                lo, hi = req.force_min, req.force_max
                if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 <= lo <= hi <= 100.0):
                    raise ValueError(f'need 0 <= force_min <= force_max <= 100 N, got {lo}, {hi}')
                push = random_push(np.random.default_rng(req.seed), (lo, hi))
            self._check_grasped()   # a push of an object on the table would throw it away
            res.force = float(np.linalg.norm(push.force))
            res.displacement, res.rotation = await self._disturb(
                steps=self.cell.push_steps(push, dur))
            res.held = (held_within(res.displacement, res.rotation,
                                    self.cell.cfg['disturbance'])
                        and self._lifted_by() >= LIFTED)
            return (f'held={res.held} after {res.force:.2f} N for {dur:g} s: moved '
                    f'{1e3 * res.displacement:.2f} mm, {math.degrees(res.rotation):.2f} deg')

        def vector(v: Any, name: str, limit: float) -> np.ndarray:
            out = np.array([v.x, v.y, 0.0])  # planar: z is not used
            if not (np.all(np.isfinite(out)) and np.linalg.norm(out) <= limit):
                raise ValueError(f'{name} must be finite and at most {limit:g} long, got '
                                 f'({v.x}, {v.y})')
            return out

        async def certify() -> str:
            self._check_grasped()
            c = await self._disturb(work=self._worker.submit(
                self.cell.certification(tuple(req.seed_sequence) or req.seed)))
            res.held, res.form_closure = bool(c.certified), bool(c.form_closure)
            res.force = float(self.cell.cfg['certification']['force'])
            res.displacement = max((p.displacement for p in c.pushes), default=0.0)
            res.rotation = max((p.rotation for p in c.pushes), default=0.0)
            res.push_forces = [Vector3(x=p.force[0], y=p.force[1]) for p in c.pushes]
            res.push_offsets = [Vector3(x=p.offset[0], y=p.offset[1]) for p in c.pushes]
            res.push_displacements = [float(p.displacement) for p in c.pushes]
            res.push_rotations = [float(p.rotation) for p in c.pushes]
            res.push_held = [bool(p.held) for p in c.pushes]
            return (f'certified={c.certified}: form closure {c.form_closure}, '
                    f'{len(c.pushes)} of 2 pushes of {res.force:g} N without friction, '
                    f'moved up to {1e3 * res.displacement:.2f} mm, '
                    f'{math.degrees(res.rotation):.2f} deg')
        return await serve_async(self, 'sim/disturb', work, res)

    async def _disturb(self, steps: Generator[None, None, Any] | None = None,
                       work: WorkFuture | None = None) -> Any:
        """Run a push in the physics loop, or await a certification; return its value."""
        job = _Disturbance(Future(executor=self.executor), steps, work)
        self._disturbance = job
        return await job.done

    def _end_disturbance(self, result: Any = None, error: BaseException | None = None) -> None:
        """Complete the running disturbance (on the executor thread)."""
        job, self._disturbance = self._disturbance, None
        if error is not None:
            job.done.set_exception(error)
        else:
            job.done.set_result(result)

    def _collect_certification(self) -> None:
        """Hand a certification finished in the worker process to its service callback."""
        job = self._disturbance
        if job is not None and job.work is not None and job.work.done():
            error = job.work.exception()
            self._end_disturbance(None if error else job.work.result(), error)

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
        return serve(self, 'sim/grasp_state', work, res)

    def _check_grasped(self) -> None:
        """Raise ValueError unless an object is lifted in the gripper."""
        if self.cell.object is None:
            raise ValueError('no object spawned')
        lift = self._lifted_by()
        if lift < LIFTED:
            raise ValueError(f'nothing is grasped: the object is {1e3 * lift:.1f} mm '
                             'above the table')

    def destroy_node(self) -> None:
        """Finish a running certification, release the physics clients with the node."""
        self._worker.shutdown(wait=True, cancel_futures=True)
        self._preparer.shutdown(cancel_futures=True)
        if self._camera is not None:
            self._camera.close()
        self.controller.destroy()
        self.cell.close()
        super().destroy_node()


def main(args: list[str] | None = None) -> None:
    """Run sim_node until Ctrl-C or shutdown."""
    run_node(SimNode, 'sim_node', args)


if __name__ == '__main__':
    main()
