"""The in-hand camera drawn in a process of its own, from samples of the cell's state.

A camera is a device beside the robot, not a pause of its physics: an image takes about
60 ms to draw (``config/camera.yaml`` supersampling), several physics ticks. A host that
steps the physics in real time (sim_node) hands each sample of the cell's state (the
robot's joint positions and the object's pose) to :class:`CameraProcess`, which draws it
on another core in a mirror of the cell (:class:`fourpin.sim.cell.GraspCell`: the same
table, robot and object, never stepped) and hands the image back when it is done. The
image is the one the cell's own :meth:`GraspCell.camera_image` gives for that state. The
worker runs at a lower scheduling priority (``NICE``): on a machine with fewer free cores
than processes, a frame comes later instead of the physics running slower (measured on 2
cores: the graph's trial 1.33x the in-process one instead of 1.47x).
"""

from __future__ import annotations

import multiprocessing as mp
import os
import traceback
from typing import Any

import numpy as np
import pybullet as pb

from fourpin.vision.camera import CameraModel

NICE = 10   # the worker's scheduling niceness, above its host's


def _serve(conn: Any, camera: CameraModel | None, sim_config: dict[str, Any] | None) -> None:
    """The worker: draw each frame asked for on ``conn`` until told to close."""
    from fourpin.sim.cell import GraspCell
    from fourpin.sim.objects import set_frame_pose

    # a camera is hardware of its own: it draws in the CPU time the host's physics leaves,
    # so that on a busy machine a frame comes later rather than the world running slower
    os.nice(NICE)

    cell = GraspCell(sim_config=sim_config, camera=camera)
    conn.send(("ready", None))
    obj = None
    c = cell.world.client
    joints = [*cell.arm.joints, *cell.gripper.joints]   # cell.JOINT_NAMES order
    try:
        while True:
            kind, *args = conn.recv()
            if kind == "close":
                return
            try:
                if kind == "object":
                    if obj is not None:
                        cell.objects.remove(obj)
                    obj = None if args[0] is None else cell.objects.spawn(args[0], (0, 0, 0))
                    continue
                positions, t_wo = args
                for j, q in zip(joints, positions, strict=True):
                    pb.resetJointState(cell.robot, j, float(q), 0.0, physicsClientId=c)
                if obj is not None and t_wo is not None:
                    set_frame_pose(cell.world, obj, t_wo)
                conn.send(("image", cell.camera_rgbd()))
            except Exception:  # noqa: BLE001 - reported to the host, the worker goes on
                conn.send(("error", traceback.format_exc()))
    finally:
        cell.close()


class CameraProcess:
    """Draws the cell's in-hand camera images in a worker process (module docstring).

    One frame is drawn at a time: :meth:`submit` a state, :meth:`poll` for its image.
    """

    def __init__(self, camera: CameraModel | None = None,
                 sim_config: dict[str, Any] | None = None, timeout: float = 120.0) -> None:
        """Start the worker with the cell's ``camera`` (default: config) and ``sim_config``;
        return once it can draw (a few seconds: its own cell), so that a host's first
        frames follow its first states. RuntimeError when it cannot within ``timeout`` s."""
        ctx = mp.get_context("spawn")   # no fork of a host's threads (rclpy, DDS)
        self._conn, child = ctx.Pipe()
        self._proc = ctx.Process(target=_serve, args=(child, camera, sim_config),
                                 name="fourpin-camera", daemon=True)
        self._proc.start()
        child.close()
        self._pending: Any = None
        self._busy = False
        try:
            ready = self._conn.poll(timeout) and self._conn.recv()[0] == "ready"
        except EOFError:                      # it died building its cell
            ready = False
        if not ready:
            self.close()
            raise RuntimeError(f"the camera process did not start within {timeout:g} s")

    @property
    def busy(self) -> bool:
        """Whether a frame is being drawn."""
        return self._busy

    def set_object(self, polygon: np.ndarray | None) -> None:
        """Show the object of cross-section ``polygon`` (m) from now on (None: no object)."""
        self._conn.send(("object", None if polygon is None else np.asarray(polygon, float)))

    def submit(self, positions: np.ndarray, t_wo: np.ndarray | None, tag: Any = None) -> None:
        """Draw the cell with the robot's joints at ``positions`` (``cell.JOINT_NAMES``
        order, rad or m) and the object frame at ``t_wo`` (4, 4) in {W}; ``tag`` comes back
        with the image. RuntimeError while a frame is being drawn."""
        if self._busy:
            raise RuntimeError("a camera frame is still being drawn")
        self._conn.send(("frame", np.asarray(positions, float),
                         None if t_wo is None else np.asarray(t_wo, float)))
        self._pending, self._busy = tag, True

    def poll(self, timeout: float = 0.0) -> tuple[Any, np.ndarray, np.ndarray] | None:
        """(tag, image (H, W, 3) uint8 RGB, its depth (H, W) float32 m) of the frame drawn
        (:meth:`GraspCell.camera_rgbd`), or None while it is not done (waiting up to
        ``timeout`` s). RuntimeError when the worker failed."""
        if not self._busy:
            return None
        if not self._conn.poll(timeout):
            if not self._proc.is_alive():
                raise RuntimeError(f"the camera process died (exit code {self._proc.exitcode})")
            return None
        kind, payload = self._conn.recv()
        self._busy = False
        if kind == "error":
            raise RuntimeError(f"the camera process failed to draw a frame:\n{payload}")
        return self._pending, *payload

    def render(self, positions: np.ndarray, t_wo: np.ndarray | None,
               timeout: float = 30.0) -> np.ndarray:
        """Draw one frame and wait for it (:meth:`submit`, :meth:`poll`); TimeoutError."""
        self.submit(positions, t_wo)
        done = self.poll(timeout)
        if done is None:
            raise TimeoutError(f"the camera process drew no frame within {timeout:g} s")
        return done[1]

    def close(self) -> None:
        """Stop the worker."""
        if self._proc.is_alive():
            try:
                self._conn.send(("close",))
            except OSError:
                pass
            self._proc.join(5.0)
        if self._proc.is_alive():
            self._proc.terminate()
            self._proc.join(1.0)
        self._conn.close()
