"""Planar pushes on a grasped object, and the pushes that certify form closure (SI units).

One push loop (:func:`push_steps`, a generator that yields after each physics step;
:func:`apply_push` runs it through) serves every disturbance of the project: Table 1's
fixed-gripper rig, the cell's hold and 5 N checks (stepped by sim_node's real-time loop
over ROS), and the certification.

**Certification** (:meth:`fourpin.sim.disturbance.DisturbanceRig.certify`) tells form
from friction where the physics left a grasp. The reached state (gripper parameters and
the object's pose in {G}) is closed again on a frictionless rig (pins, object and table
at ``friction.near_zero``), the object's weight carried by a frictionless support along
the column axis (:class:`Support`: the lift needs friction along z, planar form closure
does not). The contacts reached must be a first-order form closure
(:func:`fourpin.closure.pins_form_closure`, Trinkle's LP); then, squeezed again by the
force-limited palms and pushed by :func:`certify_pushes`, the object must stay within
the disturbance thresholds (2 mm, 2 deg relative to {G}, from the reached pose, after
each release) under ``certification.force`` N at its centre of mass, then the same force
at a random point up to ``certification.max_offset`` m from it (a torque), each in a
random planar direction for ``certification.duration`` s. The certification rig solves
with ``certification.solver_iterations``, more than the cell's: the frictionless squeeze
into a pin wedge needs them for a converged verdict; and each of its pins is
``certification.pin_segments`` stacked cylinders, so that a pin's line contact along the
column keeps points over its height when the push starts (``config/sim.yaml``).

Why closed again, not friction switched off in place: Bullet keeps the friction a
contact point was created with, and rebuilding a standing contact set leaves one point
per pin where the close had built a line of them, so the column tilts out (measured).
A grasp that friction held on the slope of a valley slides down it in the frictionless
close, and that slide counts against the thresholds.
"""

from __future__ import annotations

from collections.abc import Callable, Generator
from dataclasses import dataclass
from typing import Any, TypeVar

import numpy as np
import pybullet as pb

from fourpin.forces import NO_PUSH, Push, PushOutcome, held_within, random_push
from fourpin.planar import deviation
from fourpin.sim.objects import SimObject
from fourpin.sim.pybullet_world import World


@dataclass(frozen=True)
class Support:
    """A frictionless support of the object along z_W: its weight plus a critically damped
    spring (natural frequency ``omega`` rad/s) about the centre-of-mass height ``z0`` m.

    It cancels the weight and the small vertical forces of the contacts, which would
    otherwise float a frictionless column up the pins; planar motion stays free.
    """

    mass: float
    gravity: float
    z0: float
    omega: float

    def force(self, z: float, vz: float) -> float:
        """Upward force (N) at height ``z`` m and vertical velocity ``vz`` m/s."""
        m, w = self.mass, self.omega
        return -m * self.gravity - m * w * w * (z - self.z0) - 2.0 * m * w * vz


def push_steps(world: World, body: int, push: Push, steps: int, step: Callable[[], None],
               support: Support | None = None, quasi_static: bool = False, every: int = 0,
               watch: Callable[[], bool | None] | None = None) -> Generator[None, None, None]:
    """Apply ``push`` to ``body`` for ``steps`` physics steps, advanced by ``step()``,
    yielding after each step (a caller interleaves other work between steps).

    ``support`` adds its vertical force at the centre of mass; ``quasi_static`` zeroes the
    body's velocity after every step; ``watch()`` runs every ``every`` steps (e.g. to record
    the largest deviation) and ends the push early by returning True.
    """
    c = world.client
    force = push.force.tolist()
    for k in range(int(steps)):
        pos, _ = pb.getBasePositionAndOrientation(body, physicsClientId=c)
        at = (np.asarray(pos) + push.offset).tolist()
        pb.applyExternalForce(body, -1, force, at, pb.WORLD_FRAME, physicsClientId=c)
        if support is not None:
            vz = pb.getBaseVelocity(body, physicsClientId=c)[0][2]
            pb.applyExternalForce(body, -1, [0.0, 0.0, support.force(pos[2], vz)], pos,
                                  pb.WORLD_FRAME, physicsClientId=c)
        step()
        if quasi_static:
            pb.resetBaseVelocity(body, [0, 0, 0], [0, 0, 0], physicsClientId=c)
        done = watch is not None and every and k % every == 0 and watch()
        yield
        if done:
            return


def apply_push(world: World, body: int, push: Push, steps: int, step: Callable[[], None],
               support: Support | None = None, quasi_static: bool = False, every: int = 0,
               watch: Callable[[], bool | None] | None = None) -> None:
    """:func:`push_steps` run to its end."""
    exhaust(push_steps(world, body, push, steps, step, support, quasi_static, every, watch))


T = TypeVar("T")


def exhaust(steps: Generator[None, None, T]) -> T:
    """Run a generator of physics steps to its end; return its value."""
    while True:
        try:
            next(steps)
        except StopIteration as end:
            return end.value


def certify_pushes(world: World, obj: SimObject, pose: Callable[[], Any],
                   step: Callable[[], None], rng: np.random.Generator,
                   ref: np.ndarray) -> tuple[PushOutcome, ...]:
    """The certification's two pushes (module docstring) on ``obj`` with its weight
    carried, each judged against ``ref`` (x, y, gamma) in {G} after release; the second is
    skipped when the first did not hold. ``pose()`` is the object's pose in {G} now,
    ``step()`` advances the physics one step; directions and points come from ``rng``."""
    cfg = world.cfg
    c, d = cfg["certification"], cfg["disturbance"]
    support = Support(obj.mass, float(cfg["physics"]["gravity"]),
                      pb.getBasePositionAndOrientation(obj.body,
                                                       physicsClientId=world.client)[0][2],
                      float(c["support_frequency"]))
    lost = 10 * float(d["threshold_position"])    # gone: the rest of the push changes nothing
    out: list[PushOutcome] = []
    for max_offset in (0.0, float(c["max_offset"])):
        push = random_push(rng, (float(c["force"]),) * 2, max_offset)
        apply_push(world, obj.body, push, world.steps_for(float(c["duration"])), step,
                   support, every=world.steps_for(0.05),
                   watch=lambda: deviation(pose(), ref)[0] > lost)
        apply_push(world, obj.body, NO_PUSH, world.steps_for(float(d["settle_time"])), step,
                   support)
        dp, dg = deviation(pose(), ref)
        held = held_within(dp, dg, d)
        out.append(PushOutcome((float(push.force[0]), float(push.force[1])),
                               (float(push.offset[0]), float(push.offset[1])), dp, dg,
                               bool(held)))
        if not held:                              # the object is gone: no second push
            break
    return tuple(out)
