"""The Table 1 rig: planned form closure holds under 5 N without friction, non-closure slips;
the certification tells form closure from a friction grasp."""

from __future__ import annotations

import copy

import numpy as np
import pybullet as pb
import pytest

from fourpin import shapes
from fourpin.gripper import GripperParams
from fourpin.planner import plan
from fourpin.sim.disturbance import DisturbanceRig

pytestmark = pytest.mark.physics  # the PyBullet disturbance rig


@pytest.fixture(scope="module")
def rig():
    r = DisturbanceRig("near_zero")
    yield r
    r.close()


@pytest.fixture(scope="module")
def cube_plan():
    g = plan(shapes.get("cube"))
    assert g is not None and g.form_closure
    return g


def test_planned_closure_holds_5n_by_form_alone(rig, cube_plan):
    rng = np.random.default_rng(0)
    for _ in range(2):
        r = rig.trial(shapes.get("cube"), cube_plan.params, cube_plan.pose, (5.0, 5.0), rng)
        assert all(r.contacts), "the closed palms should touch with all four pins"
        assert r.held, f"moved {r.displacement * 1e3:.2f} mm / {np.degrees(r.rotation):.2f} deg"
        assert np.hypot(*r.force) == pytest.approx(5.0)


def test_planned_closure_of_a_concave_shape_holds_5n_by_form_alone(rig):
    g = plan(shapes.get("H"))
    r = rig.trial(shapes.get("H"), g.params, g.pose, (5.0, 5.0), np.random.default_rng(3))
    assert all(r.contacts) and r.held


def test_two_pins_on_each_of_two_parallel_edges_slip_under_5n(rig):
    # an axis-aligned cube between the palms: pins on the top and bottom edges only, free
    # to slide along x without friction
    bad = GripperParams(0.02, 0.02, 0.046, 0.0)
    rng = np.random.default_rng(1)
    slipped = [not rig.trial(shapes.get("cube"), bad, (0.0, 0.0, 0.0), (5.0, 5.0), rng).held
               for _ in range(2)]
    assert all(slipped)


def test_settled_state_is_the_planned_one(rig, cube_plan):
    obj = rig.place(shapes.get("cube"), cube_plan.params, cube_plan.pose,
                    np.random.default_rng(2))
    x, y, g = rig.relative_pose(obj)
    px, py, pg = cube_plan.pose
    assert np.hypot(x - px, y - py) < 1e-3
    assert abs((g - pg + np.pi / 4) % (np.pi / 2) - np.pi / 4) < 0.02  # cube: 90 deg symmetric
    assert rig.q() == pytest.approx(cube_plan.params.q, abs=5e-4)


def test_friction_mode_is_checked():
    with pytest.raises(ValueError, match="friction"):
        DisturbanceRig("sticky")


def test_close_on_from_fully_open_palms_reaches_the_planned_closure(cube_plan):
    rig = DisturbanceRig()
    try:
        p = cube_plan.params
        closed = rig.close_on(shapes.get("cube"), p.p1, p.p2, p.r, cube_plan.pose)
        assert all(closed.contacts)
        assert np.hypot(closed.pose[0] - cube_plan.pose[0],
                        closed.pose[1] - cube_plan.pose[1]) < 1e-3
        assert closed.q == pytest.approx(p.q, abs=5e-4)
        # the cube beside the palms: they close on nothing
        missed = rig.close_on(shapes.get("cube"), p.p1, p.p2, p.r, (0.07, 0.0, 0.0))
        assert not any(missed.contacts)
        assert missed.q == pytest.approx(rig.spec.ranges["q"][0], abs=1e-3)
    finally:
        rig.close()


def test_a_planner_grasp_is_certified_from_a_friction_close():
    """Planner control: closed with friction, then judged without it."""
    rig = DisturbanceRig()
    try:
        for name in ("H", "cube"):
            g = plan(shapes.get(name))
            r = rig.trial(shapes.get(name), g.params, g.pose, (5.0, 5.0),
                          np.random.default_rng(4))
            c = r.certification
            assert r.held and r.certified, c
            assert c.form_closure and all(c.touching)
            assert len(c.pushes) == 2 and c.pushes[1].offset != (0.0, 0.0)  # off the CoM
            assert np.hypot(*c.pushes[1].offset) <= rig.cfg["certification"]["max_offset"]
            assert all(np.hypot(*p.force) == pytest.approx(5.0) for p in c.pushes)
    finally:
        rig.close()


def test_four_pins_on_two_parallel_edges_hold_by_friction_but_are_not_certified():
    """Negative control: four pins touch and friction holds it, but it is no form closure."""
    rig = DisturbanceRig()
    try:
        bad = GripperParams(0.02, 0.02, 0.046, 0.0)
        for seed in range(3):
            r = rig.trial(shapes.get("cube"), bad, (0.0, 0.0, 0.0), (0.0, 0.0),
                          np.random.default_rng(seed))
            assert all(r.contacts) and r.held           # the old criteria pass it
            assert not r.certified and not r.certification.form_closure
    finally:
        rig.close()


def test_certification_needs_a_frictionless_rig(rig, cube_plan):
    with pytest.raises(ValueError, match="near_zero"):
        DisturbanceRig().certify(shapes.get("cube"), cube_plan.params, cube_plan.pose,
                                 np.random.default_rng(0))


def test_the_certifier_solves_with_the_certification_iterations(rig):
    """Table 1's frictionless rig runs at the cell's solver iterations; its grasps are
    certified by a rig of its own at ``certification.solver_iterations``, which certifies
    with itself."""
    def iterations(r: DisturbanceRig) -> int:
        """Return the PGS iterations of the rig's physics client."""
        return pb.getPhysicsEngineParameters(physicsClientId=r.world.client)["numSolverIterations"]

    cert = rig.certifier()
    assert cert is not rig and cert.friction == "near_zero"
    assert iterations(rig) == rig.cfg["physics"]["solver_iterations"]
    assert iterations(cert) == rig.cfg["certification"]["solver_iterations"] != iterations(rig)
    assert cert.certifier() is cert and rig.certifier() is cert


# families_validation bar 31 as a policy trial left it (rounded to 1 um): a chamfered bar
# in a valley 1.9 mm deep, pins on both chamfers of each end
_BAR = np.array([[-0.008884, 0.01628], [-0.014325, 0.01619], [-0.016655, 0.013781],
                 [-0.016565, 0.008341], [0.008934, -0.016327], [0.014091, -0.016242],
                 [0.016699, -0.013546], [0.016614, -0.008388]])
_BAR_GRASP = (GripperParams(0.040559, 0.040407, 0.014195, -0.000301),
              (-0.0000215, 0.0001496, 0.757620))


def test_stacked_pin_cylinders_keep_a_line_contact_under_the_push():
    """Why the certification rig stacks ``certification.pin_segments`` cylinders per pin:
    with one, the push's onset collapses a pin's contact manifold and the frictionless
    bar is flung out of its valley in one of these draws; stacked, every draw holds it
    within the thresholds."""
    from fourpin import config

    cfg = config.load("sim")
    assert cfg["certification"]["pin_segments"] > 1
    one = copy.deepcopy(cfg)
    one["certification"]["pin_segments"] = 1
    outcomes = {}
    for name, c in (("one", one), ("stacked", cfg)):
        rig = DisturbanceRig.certification_rig(c)
        try:
            assert rig.pin_segments == c["certification"]["pin_segments"]
            outcomes[name] = [rig.certify(_BAR, *_BAR_GRASP, np.random.default_rng(s))
                              for s in range(4)]
        finally:
            rig.close()
    assert all(o.form_closure for os_ in outcomes.values() for o in os_)
    assert not all(o.certified for o in outcomes["one"])
    assert max(p.displacement for o in outcomes["one"] for p in o.pushes) > 0.02
    assert all(o.certified for o in outcomes["stacked"])


def test_pin_segments_are_checked():
    with pytest.raises(ValueError, match="pin_segments"):
        DisturbanceRig("near_zero", pin_segments=0)


def test_a_valley_that_needs_a_finer_fit_than_the_physics_is_no_grasp(monkeypatch):
    """Why the planner tests its valleys with thinner pins (planner.robust_margin): a bar
    end resting on two pins by 0.03 mm a side is an analytic valley 2.3 mm deep, but the
    frictionless squeeze pushes the bar through the gap; the planner's robust grasp of the
    same bar, closed the same way, stays where it was planned."""
    from fourpin import config
    from fourpin.planar import deviation
    from fourpin.planner import aim

    w, length, rho = 0.01106, 0.045, 0.003
    bar = np.array([[-length / 2, -w / 2], [length / 2, -w / 2], [length / 2, w / 2],
                    [-length / 2, w / 2]])
    monkeypatch.setitem(config.load("planner")["planner"], "robust_margin", 0.0)
    wedge = aim(bar, np.array([[0.011 + 2 * rho, 0.011 + 2 * rho, 0.0]]))
    monkeypatch.undo()
    robust = plan(bar)
    frictionless = DisturbanceRig("near_zero")
    try:
        moved = []
        for g in (wedge, robust):
            obj = frictionless.place(bar, g.params, g.pose, q_open=g.params.q + 0.0005,
                                     duration=1.0)
            moved.append(deviation(frictionless.relative_pose(obj), np.array(g.pose)))
        assert moved[0][0] > 0.005 or moved[0][1] > 0.1          # through the gap
        assert moved[1][0] < 0.001 and moved[1][1] < np.radians(1.0)
    finally:
        frictionless.close()
