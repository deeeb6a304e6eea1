"""A grasping cell that films itself from beside it, for ``fourpin animate``.

:class:`FilmedCell` is a :class:`fourpin.sim.cell.GraspCell` whose world calls it after
every physics step (:attr:`fourpin.sim.pybullet_world.World.on_step`): every ``1 / fps`` s
of simulated time it keeps a frame of a :class:`fourpin.sim.camera.ThirdPersonCamera`
aimed above the spawned object. The object's physics body shows its top face only (what
the in-hand camera must see); the film shows the whole column, a visual-only body (no
collision shape, no mass) put on the object for each frame and parked out of sight
between frames. Filming reads the world only, so a filmed trial runs exactly as an
unfilmed one. SI units (m, s).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import pybullet as pb

from fourpin import config
from fourpin.sim.camera import ThirdPersonCamera
from fourpin.sim.cell import GraspCell
from fourpin.sim.objects import SimObject
from fourpin.sim.pybullet_world import World

PARKED = (0.0, 0.0, -10.0)   # m in {W}: the column's place between frames, below the table


class FilmedCell(GraspCell):
    """The cell, filmed from the object's spawn (module docstring); ``frames`` holds the
    (height, width, 3) uint8 RGB frames from the last spawn on."""

    def __init__(self, fps: float, size: tuple[int, int],
                 on_stage: Callable[[str], None] | None = None,
                 sim_config: dict[str, Any] | None = None) -> None:
        """Frames of ``size`` (width, height) px at ``fps`` per simulated second;
        ``on_stage(name)`` hears the grasp sequence's stages (e.g. a progress bar)."""
        if not np.isfinite(fps) or fps <= 0:
            raise ValueError(f"fps must be a positive number, got {fps}")
        self._camera: ThirdPersonCamera | None = None   # before the cell's first reset()
        self._column: int | None = None
        super().__init__(sim_config)
        self.period = 1.0 / float(fps)
        self.size = (int(size[0]), int(size[1]))
        self.on_stage = on_stage
        self.frames: list[np.ndarray] = []
        self._next = 0.0

    def spawn_object(self, polygon: np.ndarray | str,
                     pose: tuple[float, float, float] | None = None,
                     rng: np.random.Generator | None = None) -> SimObject:
        """Spawn as :meth:`GraspCell.spawn_object`, aim the camera above the object and
        start filming (the first frame now)."""
        obj = super().spawn_object(polygon, pose, rng)
        c = self.world.client
        if self._column is not None:
            pb.removeBody(self._column, physicsClientId=c)
        # its frame is the object body's (the CoM), as the body's own shapes are placed
        vis = pb.createVisualShape(pb.GEOM_MESH, fileName=str(self.objects.obj_file(
            obj.polygon, obj.height)), rgbaColor=self.objects.color,
            visualFramePosition=(-obj.com).tolist(), physicsClientId=c)
        self._column = pb.createMultiBody(0.0, -1, vis, PARKED, physicsClientId=c)
        x, y, _ = self.object_world_pose()
        height = float(config.load("camera")["third_person"]["target_height"])
        self._camera = ThirdPersonCamera(self.world, (x, y, height), *self.size)
        self.frames.clear()
        self._next = self.world.time
        self.world.on_step = self._film
        self._film(self.world)
        return obj

    def reset(self) -> None:
        """Reset as :meth:`GraspCell.reset` and stop filming (the frames so far stay)."""
        super().reset()
        self._camera = None
        if self._column is not None:
            pb.removeBody(self._column, physicsClientId=self.world.client)
            self._column = None

    def _film(self, world: World) -> None:
        """Keep a frame when the next one is due (half a step early counts as on time)."""
        if self._camera is None or world.time < self._next - world.time_step / 2:
            return
        c = world.client
        assert self.object is not None and self._column is not None
        pos, quat = pb.getBasePositionAndOrientation(self.object.body, physicsClientId=c)
        pb.resetBasePositionAndOrientation(self._column, pos, quat, physicsClientId=c)
        self.frames.append(self._camera.render())
        pb.resetBasePositionAndOrientation(self._column, PARKED, quat, physicsClientId=c)
        self._next += self.period

    def stage(self, name: str) -> None:
        """The grasp sequence's stage goes to ``on_stage``."""
        if self.on_stage is not None:
            self.on_stage(name)
