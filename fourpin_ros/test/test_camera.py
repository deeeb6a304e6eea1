"""
CameraInput: intrinsics from camera_info, pose from /tf_static, canonical images out.

The chain composition is pure maths; CameraInput runs with real rclpy publishers in this
process, on a private ROS domain (``ROS_DOMAIN_ID`` + 17) with discovery on loopback.
Every wait is bounded.
"""

import os
import time

import numpy as np
import pytest
import rclpy
import shapely
from fourpin_ros.camera import STATIC_QOS, CameraInput
from fourpin_ros.conversions import camera_info_msg, image_to_msg, msg_to_image, transform_to_msg
from fourpin_ros.processes import spin_until
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile, qos_profile_sensor_data
from scipy.spatial.transform import Rotation
from sensor_msgs.msg import CameraInfo, Image

from fourpin import shapes
from fourpin.frames import chain_pose, pose_from_quat, quat_from_matrix, rot_z, translation
from fourpin.vision.camera import CameraModel
from fourpin.vision.contour import polygon_from_image
from fourpin.vision.rectify import render_polygon
from tf2_msgs.msg import TFMessage

DOMAIN = (int(os.environ.get('ROS_DOMAIN_ID', '100')) + 17) % 232
NS = 'cell7'
WAIT = 10.0   # s, at most, for any one message


def rigid(rpy, xyz=(0.0, 0.0, 0.0)):
    """Return the pose (4, 4) of fixed-axis roll, pitch, yaw (rad) and a translation (m)."""
    t = np.eye(4)
    t[:3, :3] = Rotation.from_euler('xyz', rpy).as_matrix()
    t[:3, 3] = xyz
    return t


# REP 103: a camera body frame (x forward, z up) -> its optical frame (z forward, x right)
LINK_TO_OPTICAL = rigid((-np.pi / 2, 0.0, -np.pi / 2))


# --- chain composition (fourpin.frames) --------------------------------------------------
def test_chain_pose_goes_down_and_up_the_tree():
    """Parent -> child edges compose down the tree and invert up it, across branches."""
    a, b, c = rigid((0.1, 0.2, 0.3), (1, 2, 3)), rigid((0.5, 0, 0), (0, 0, 1)), rot_z(0.7)
    tree = [('world', 'base', a), ('base', 'tool', b), ('base', 'camera', c)]
    np.testing.assert_allclose(chain_pose(tree, 'world', 'tool'), a @ b, atol=1e-12)
    np.testing.assert_allclose(chain_pose(tree, 'tool', 'world'), np.linalg.inv(a @ b),
                               atol=1e-12)
    np.testing.assert_allclose(chain_pose(tree, 'tool', 'camera'), np.linalg.inv(b) @ c,
                               atol=1e-12)
    np.testing.assert_array_equal(chain_pose(tree, 'tool', 'tool'), np.eye(4))
    np.testing.assert_array_equal(chain_pose([], 'x', 'x'), np.eye(4))
    with pytest.raises(ValueError, match="'tool' and 'elsewhere'"):
        chain_pose(tree + [('other', 'elsewhere', a)], 'tool', 'elsewhere')


def test_pose_from_quat_inverts_quat_from_matrix():
    """A pose survives matrix -> (xyz, quaternion) -> matrix; a zero quaternion is refused."""
    t = rigid((0.3, -1.2, 2.5), (0.1, -0.2, 0.3))
    np.testing.assert_allclose(pose_from_quat(t[:3, 3], quat_from_matrix(t[:3, :3])), t,
                               atol=1e-12)
    np.testing.assert_allclose(pose_from_quat(np.zeros(3), [0, 0, 0, 2.0]), np.eye(4))
    with pytest.raises(ValueError, match='not a rotation'):
        pose_from_quat(np.zeros(3), np.zeros(4))
    with pytest.raises(ValueError, match='not finite'):
        pose_from_quat(np.zeros(3), [0, 0, np.nan, 1])


# --- CameraInput over DDS ----------------------------------------------------------------
class Graph:
    """A CameraInput node and a publisher node of one private context."""

    def __init__(self):
        self.ctx = Context()
        rclpy.init(context=self.ctx, domain_id=DOMAIN)
        self.node = rclpy.create_node('camera_input_test', namespace=NS, context=self.ctx,
                                      start_parameter_services=False)
        self.pub = rclpy.create_node('camera_driver', namespace=NS, context=self.ctx,
                                     start_parameter_services=False)
        self.executor = SingleThreadedExecutor(context=self.ctx)
        self.executor.add_node(self.node)
        self.executor.add_node(self.pub)
        self.camera = CameraInput(self.node)
        self.info_pub = self.pub.create_publisher(CameraInfo, 'camera/camera_info',
                                                  qos_profile_sensor_data)
        # two static broadcasters (each latched, depth 1), as a driver and the URDF's
        self.static_a = self.pub.create_publisher(TFMessage, 'tf_static', STATIC_QOS)
        self.static_b = self.pub.create_publisher(TFMessage, 'tf_static', STATIC_QOS)
        self.image_pub = self.pub.create_publisher(Image, 'camera/image_raw',
                                                   QoSProfile(depth=1))
        self.images = []
        self.node.create_subscription(Image, 'camera/image_raw', self.images.append,
                                      QoSProfile(depth=1))

    def spin_until(self, done, what, publish=None):
        """Spin until ``done()``; ``publish()`` again every 0.1 s (best effort may drop)."""
        last = [0.0]

        def again():
            if publish is not None and time.monotonic() - last[0] > 0.1:
                publish()
                last[0] = time.monotonic()
        if not spin_until(self.executor, done, WAIT, again):
            raise TimeoutError(f'no {what} within {WAIT} s')

    def static(self, pub, chain):
        """Publish one latched batch of (parent, child, T) and wait until it is kept."""
        pub.publish(TFMessage(transforms=[transform_to_msg(p, c, t) for p, c, t in chain]))
        self.spin_until(lambda: all(self.camera._static.get(c, ('', None))[0] == p
                                    for p, c, _ in chain), 'tf_static')

    def info(self, k, width, height, frame='camera_optical_frame'):
        """Publish camera_info until it has arrived."""
        msg = camera_info_msg(k, width, height, frame_id=frame)
        self.camera._info = None
        self.spin_until(lambda: self.camera.has_info, 'camera_info',
                        lambda: self.info_pub.publish(msg))

    def image(self, rgb, frame='camera_optical_frame'):
        """Publish an image and return it as this node received it."""
        self.images.clear()
        self.image_pub.publish(image_to_msg(rgb, frame_id=frame))
        self.spin_until(lambda: self.images, 'image')
        return self.images[-1]

    def close(self):
        self.executor.shutdown()
        self.pub.destroy_node()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.ctx)


@pytest.fixture()
def graph():
    g = Graph()
    try:
        yield g
    finally:
        g.close()


@pytest.mark.graph
def test_a_640x480_camera_on_a_tf_chain_is_rectified_to_the_canonical_view(graph):
    """
    A 640x480 camera turned 90 deg about z_G and tilted, 1 cm off {G}'s origin.

    The hand-eye chain gripper_frame -> camera_link -> camera_optical_frame comes from two
    latched broadcasters, one of which later sends another partial batch. The
    rectified image is 256x256 and its outline is the canonical camera's.
    """
    cam = CameraModel.from_config()
    src = CameraModel(640, 480, np.radians(60.0), cam.view_distance)
    t_gc = rot_z(np.pi / 2) @ rigid((0.05, -0.03, 0.0), (0.01, 0.0, 0.0))
    g_to_link = t_gc @ np.linalg.inv(LINK_TO_OPTICAL)
    with pytest.raises(ValueError, match=f'no /{NS}/camera/camera_info'):
        graph.camera.rectify(image_to_msg(np.zeros((480, 640, 3), np.uint8),
                                          frame_id='camera_optical_frame'))
    graph.info(src.K, 640, 480)
    with pytest.raises(ValueError, match=f"/{NS}/tf_static has no chain .* 'gripper_frame'"):
        graph.camera.rectify(image_to_msg(np.zeros((480, 640, 3), np.uint8),
                                          frame_id='camera_optical_frame'))
    graph.static(graph.static_a, [('gripper_frame', 'camera_link', g_to_link)])
    graph.static(graph.static_b, [('camera_link', 'camera_optical_frame', LINK_TO_OPTICAL),
                                  ('world', 'base_link', translation(0, 0, 0.8))])
    # a later batch of the first broadcaster replaces its latched message, not the tree
    graph.static(graph.static_a, [('base_link', 'base', rot_z(np.pi))])
    np.testing.assert_allclose(graph.camera.camera_pose('camera_optical_frame'), t_gc,
                               atol=1e-9)

    poly = shapes.get('star') + (0.003, -0.004)
    msg = graph.image(render_polygon(poly, src.K, 640, 480, t_gc))
    out = graph.camera.rectify(msg)
    assert out.shape == (256, 256, 3) and out.dtype == np.uint8
    assert graph.camera.camera_model() == cam
    got = shapely.Polygon(polygon_from_image(out, cam))
    ref = shapely.Polygon(polygon_from_image(cam.render_polygon(poly), cam))
    px = cam.metres_per_pixel
    assert got.hausdorff_distance(ref) / px < 1.0
    assert got.symmetric_difference(ref).area / px / ref.length < 0.3
    assert graph.camera.rectify(msg) is not out and len(graph.camera._rectifiers) == 1

    with pytest.raises(ValueError, match=f'320x240 px but /{NS}/camera/camera_info says '
                                         '640x480'):
        graph.camera.rectify(image_to_msg(np.zeros((240, 320, 3), np.uint8),
                                          frame_id='camera_optical_frame'))
    with pytest.raises(ValueError, match="to the camera frame 'nowhere'"):
        graph.camera.rectify(image_to_msg(np.zeros((480, 640, 3), np.uint8),
                                          frame_id='nowhere'))


@pytest.mark.graph
def test_the_canonical_camera_passes_through_unchanged(graph):
    """sim_node's default camera (256x256, identity hand-eye): the received pixels as they are."""
    cam = CameraModel.from_config()
    graph.info(cam.K, cam.width, cam.height)
    graph.static(graph.static_a, [('gripper_frame', 'camera_link', np.eye(4)),
                                  ('camera_link', 'camera_optical_frame', np.eye(4))])
    rgb = cam.render_polygon(shapes.get('cube'))
    msg = graph.image(rgb)
    out = graph.camera.rectify(msg)
    np.testing.assert_array_equal(out, rgb)
    assert np.shares_memory(out, msg_to_image(msg))      # a view of the message: no copy
