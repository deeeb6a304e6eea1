"""URDFs load, are up to date, and realise the UR5e's DH model and the gripper's Eq. 1."""

from __future__ import annotations

import importlib.util
import xml.etree.ElementTree as ET

import numpy as np
import pybullet as pb
import pytest

from fourpin import config, kinematics
from fourpin.gripper import GripperParams, params_from_joints, pins_from_params
from fourpin.sim import ur5e
from fourpin.sim.gripper import FourPinGripper
from fourpin.sim.pybullet_world import URDF_DIR, World

pytestmark = pytest.mark.physics  # the URDFs in PyBullet

NAMES = ("ur5e", "fourpin_gripper", "ur5e_fourpin")


def _generator():
    spec = importlib.util.spec_from_file_location("urdf_generate", URDF_DIR / "generate.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def world():
    w = World(gravity=False)
    yield w
    w.close()


def test_tracked_urdfs_match_the_generator():
    for fname, text in _generator().documents().items():
        assert (URDF_DIR / fname).read_text() == text, f"{fname} stale: python urdf/generate.py"


@pytest.mark.parametrize("name", NAMES)
def test_urdf_loads(world, name):
    body = world.load_urdf(name)
    assert pb.getNumJoints(body, physicsClientId=world.client) > 0


def test_ur5e_joint_names_limits_and_masses():
    root = ET.parse(URDF_DIR / "ur5e.urdf").getroot()
    joints = {j.get("name"): j for j in root.iter("joint") if j.get("type") == "revolute"}
    assert tuple(joints) == kinematics.JOINT_NAMES
    for (name, j), effort, lim in zip(joints.items(), kinematics.EFFORT, kinematics.LIMITS,
                                      strict=True):
        limit = j.find("limit")
        assert float(limit.get("effort")) == effort
        assert float(limit.get("velocity")) == pytest.approx(np.pi, abs=1e-3)
        assert float(limit.get("upper")) == pytest.approx(lim, abs=1e-5), name
    masses = [float(link.find("inertial/mass").get("value")) for link in root.iter("link")
              if link.get("name") != "tool0"]
    assert masses == [4.0, 3.761, 8.058, 2.846, 1.37, 1.3, 0.365]


def test_fk_of_urdf_matches_dh(world):
    body = world.load_urdf("ur5e")
    arm = ur5e.UR5e(world.client, body, np.eye(4))
    rng = np.random.default_rng(1)
    for _ in range(20):
        q = rng.uniform(-kinematics.LIMITS, kinematics.LIMITS)
        arm.reset(q)
        t_pb, t_dh = arm.flange_pose(), kinematics.forward_kinematics(q)
        assert np.linalg.norm(t_pb[:3, 3] - t_dh[:3, 3]) < 1e-4  # 0.1 mm
        assert np.abs(t_pb[:3, :3] - t_dh[:3, :3]).max() < 1e-5


def test_ik_reaches_random_targets_within_1mm(world):
    body = world.load_urdf("ur5e")
    arm = ur5e.UR5e(world.client, body, np.eye(4))
    rng = np.random.default_rng(2)
    for _ in range(20):
        target = kinematics.forward_kinematics(rng.uniform(-np.pi, np.pi, 6))
        q = kinematics.inverse_kinematics(target, seed=rng.uniform(-np.pi, np.pi, 6))
        arm.reset(q)  # check in the physics engine, not only in the DH model
        dp, dr = kinematics.pose_error(arm.flange_pose(), target)
        assert dp < 1e-3 and dr < 1e-3


def test_ik_refuses_an_unreachable_pose():
    target = np.eye(4)
    target[:3, 3] = (2.0, 0.0, 0.3)
    with pytest.raises(ValueError, match="reach"):
        kinematics.inverse_kinematics(target)


def test_gripper_joints_realise_eq1(world):
    body = world.load_urdf("fourpin_gripper")
    grip = FourPinGripper(world, body)
    rng = np.random.default_rng(3)
    lo, hi = grip.spec.low_high()
    for _ in range(10):
        p = GripperParams(*rng.uniform(lo, hi))
        grip.reset(p)
        np.testing.assert_allclose(grip.pin_centres(), pins_from_params(p.as_array()),
                                   atol=1e-6)
        np.testing.assert_allclose(params_from_joints(grip.joint_positions()).as_array(),
                                   p.as_array(), atol=1e-9)


def test_gripper_frame_and_camera_sit_below_the_flange(world):
    body = world.load_urdf("ur5e_fourpin")
    arm = ur5e.UR5e(world.client, body, np.eye(4))
    grip = FourPinGripper(world, body)
    arm.reset(np.array(config.load("sim")["arm"]["home"]))
    rel = np.linalg.inv(arm.flange_pose()) @ grip.frame_pose()
    np.testing.assert_allclose(rel[:3, :3], np.eye(3), atol=1e-6)
    np.testing.assert_allclose(rel[:3, 3], [0, 0, config.load("sim")["gripper"]
                                            ["housing_height"]], atol=1e-6)
    np.testing.assert_allclose(grip.camera_pose(), grip.frame_pose(), atol=1e-6)
