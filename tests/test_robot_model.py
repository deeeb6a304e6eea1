"""The URDF as a tree of joint transforms (fourpin.robot_model) against the kinematics."""

import numpy as np
import pytest

from fourpin import kinematics
from fourpin.gripper import JOINT_NAMES as GRIPPER_JOINTS
from fourpin.gripper import GripperParams, joint_targets, pins_from_params
from fourpin.robot_model import RobotModel, urdf_path


@pytest.fixture(scope="module")
def model() -> RobotModel:
    return RobotModel.load()


def test_the_arm_chain_is_the_dh_forward_kinematics(model):
    """base_link -> gripper_frame through the URDF joints equals the UR5e's DH FK + housing."""
    arm = kinematics.ArmModel.from_config()
    rng = np.random.default_rng(3)
    for q in rng.uniform(-np.pi, np.pi, (20, 6)):
        t = model.link_pose("gripper_frame", dict(zip(kinematics.JOINT_NAMES, q, strict=True)))
        assert np.abs(arm.base @ t - arm.gripper_pose(q)).max() < 1e-8


def test_the_pin_slides_put_the_pins_where_eq1_says(model):
    """Gripper joint targets of (p1, p2, q, r) move the pin links to Eq. 1's pins in {G}."""
    params = GripperParams(0.03, 0.045, 0.05, -0.01)
    pos = dict(zip(GRIPPER_JOINTS, joint_targets(params), strict=True))
    pos.update(dict.fromkeys(kinematics.JOINT_NAMES, 0.3))
    t_g = model.link_pose("gripper_frame", pos)
    pins = [np.linalg.inv(t_g) @ model.link_pose(f"pin{k}_link", pos)[:, 3] for k in (1, 2, 3, 4)]
    assert np.array(pins)[:, :2] == pytest.approx(pins_from_params(params.as_array()), abs=1e-12)


def test_every_link_hangs_from_the_root_once(model):
    children = [j.child for j in model.joints]
    assert model.root == "base_link" and len(children) == len(set(children))
    moving = {j.name for j in model.joints if j.kind != "fixed"}
    assert moving == set(kinematics.JOINT_NAMES) | set(GRIPPER_JOINTS)
    assert ("gripper_frame", "camera_link") in {(p, c) for p, c, _ in model.fixed_transforms()}
    assert model.text == urdf_path().read_text()


def test_a_missing_joint_position_is_named(model):
    with pytest.raises(KeyError, match="shoulder_pan_joint"):
        model.joint_transforms({})
    with pytest.raises(KeyError, match="wrist_3_joint"):
        model.link_pose("tool0", dict.fromkeys(kinematics.JOINT_NAMES[:5], 0.0))


def test_an_unsupported_joint_type_is_refused():
    urdf = ('<robot name="r"><link name="a"/><link name="b"/><joint name="j" type="planar">'
            '<parent link="a"/><child link="b"/></joint></robot>')
    with pytest.raises(ValueError, match="planar"):
        RobotModel.from_urdf(urdf)
    with pytest.raises(ValueError, match="parent and a child"):
        RobotModel.from_urdf(urdf.replace("planar", "fixed").replace('<child link="b"/>', ""))
    with pytest.raises(ValueError, match="no joints"):
        RobotModel.from_urdf('<robot name="r"><link name="a"/></robot>')
