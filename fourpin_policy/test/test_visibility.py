"""
The cell as RViz sees it: robot model, frames, markers and parameters over real DDS.

sim_node, gqs_node and grasp_node run as processes; this test subscribes to
/robot_description, /tf_static, /tf, the camera and the grasp's markers, runs one grasp and
checks that the frames form one tree that agrees with the simulator, that every header names
a frame of it, and that the parameters' defaults are those of the installed YAML files.
Private ROS domain (``ROS_DOMAIN_ID`` + 10), discovery on loopback, bounded waits.
"""

import json
import math
import os
from pathlib import Path

import numpy as np
import pytest
import yaml
from ament_index_python.packages import get_package_share_directory
from fourpin_ros.node import defaults_path
from fourpin_ros.processes import ClientGraph
from rcl_interfaces.srv import GetParameters
from rclpy.parameter import parameter_value_to_python
from rclpy.qos import DurabilityPolicy, QoSProfile, qos_profile_sensor_data
from scipy.spatial.transform import Rotation
from sensor_msgs.msg import CameraInfo, Image, JointState
from std_msgs.msg import String
from visualization_msgs.msg import Marker, MarkerArray

from fourpin import config, kinematics
from fourpin.gripper import default_spec
from fourpin.robot_model import RobotModel, urdf_path
from fourpin_msgs.msg import GraspResult
from fourpin_msgs.srv import ExecuteGrasp, GraspState, SpawnObject
from tf2_msgs.msg import TFMessage

pytestmark = [pytest.mark.graph, pytest.mark.slow]   # real nodes, one grasp each
DOMAIN = (int(os.environ.get('ROS_DOMAIN_ID', '100')) + 10) % 232
LATCHED = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
FRAMES = config.load('sim')['frames']


def _matrix(tf) -> np.ndarray:
    t = np.eye(4)
    r, p = tf.transform.rotation, tf.transform.translation
    t[:3, :3] = Rotation.from_quat([r.x, r.y, r.z, r.w]).as_matrix()
    t[:3, 3] = (p.x, p.y, p.z)
    return t


class Graph(ClientGraph):
    """The test's node: the latest of every visible output of the cell."""

    def __init__(self, procs, node, executor):
        """Subscribe to the model, the frames, the camera, the markers and the results."""
        super().__init__(procs, node, executor, timeout=120.0)
        self.static, self.dynamic, self.headers = {}, {}, {}
        self.description, self.markers, self.results, self.joints = [], [], [], []
        node.create_subscription(String, '/robot_description', self.description.append, LATCHED)
        node.create_subscription(TFMessage, '/tf_static', lambda m: self._tf(m, self.static),
                                 LATCHED)
        node.create_subscription(TFMessage, '/tf', lambda m: self._tf(m, self.dynamic), 100)
        node.create_subscription(MarkerArray, '/fourpin/grasp_markers', self.markers.append,
                                 LATCHED)
        node.create_subscription(GraspResult, '/fourpin/grasp_result', self.results.append, 10)
        node.create_subscription(JointState, '/joint_states', self.joints.append, 10)
        for name, kind in (('/camera/image_raw', Image), ('/camera/camera_info', CameraInfo)):
            node.create_subscription(kind, name, lambda m, n=name: self.headers.update(
                {n: m.header.frame_id}), qos_profile_sensor_data)

    @staticmethod
    def _tf(msg, into):
        for t in msg.transforms:
            into[t.child_frame_id] = t

    def pose(self, frame: str) -> np.ndarray:
        """Compose the world pose of ``frame`` from the latest /tf and /tf_static."""
        edges = {**self.static, **self.dynamic}
        t = np.eye(4)
        while frame != FRAMES['world']:
            tf = edges[frame]
            t = _matrix(tf) @ t
            frame = tf.header.frame_id
        return t


@pytest.fixture(scope='module')
def graph(tmp_path_factory):
    """Run the three nodes; stop them afterwards whatever happened."""
    with Graph.private(tmp_path_factory.mktemp('cell'), DOMAIN, 'test_visibility') as g:
        g.procs.start('fourpin_sim', 'sim_node', ['-p', 'camera_rate:=10.0'])
        g.procs.start('fourpin_gqs', 'gqs_node')
        g.procs.start('fourpin_policy', 'grasp_node', ['-p', 'method:=planner',
                                                       '-p', 'input_timeout:=3.5'])
        assert g.spin_until(lambda: g.description and g.static and g.dynamic
                            and len(g.headers) == 2 and g.joints, 90.0), 'no model or frames'
        yield g


def test_robot_description_is_the_urdf_the_simulation_loads(graph):
    """/robot_description carries urdf/ur5e_fourpin.urdf as it is."""
    assert graph.description[-1].data == urdf_path().read_text()


def test_frames_form_one_tree_rooted_at_world_with_every_link(graph):
    """Every URDF link, the optical frame and the object reach world; headers name frames."""
    model = RobotModel.from_urdf(graph.description[-1].data)
    links = {model.root} | {j.child for j in model.joints}
    frames = set(graph.static) | set(graph.dynamic) | {FRAMES['world']}
    assert links | {FRAMES['camera'], FRAMES['object']} <= frames
    for frame in frames:
        graph.pose(frame)               # raises KeyError on a frame that does not reach world
    assert set(graph.headers.values()) == {FRAMES['camera']}   # REP 103 optical frame
    assert set(graph.static) >= {model.root, FRAMES['camera']}  # fixed: sent once, latched
    assert set(graph.dynamic).isdisjoint(graph.static)


def test_tf_agrees_with_the_kinematics_and_the_simulator(graph):
    """The TF of gripper_frame is the forward kinematics; the object is where sim says."""
    def paired():   # a joint state and the /tf of the same sample
        return graph.joints and graph.dynamic['shoulder_link'] \
            .header.stamp == graph.joints[-1].header.stamp
    assert graph.spin_until(paired, 10.0), 'no /tf stamped as the latest joint state'
    pos = dict(zip(graph.joints[-1].name, graph.joints[-1].position, strict=True))
    q = np.array([pos[n] for n in kinematics.JOINT_NAMES])
    t_wg = graph.pose(FRAMES['gripper'])
    assert np.abs(t_wg - kinematics.ArmModel.from_config().gripper_pose(q)).max() < 1e-6
    state = graph.call(GraspState, '/sim/grasp_state', GraspState.Request())
    assert state.success, state.message
    t_go = np.linalg.inv(t_wg) @ graph.pose(FRAMES['object'])
    assert t_go[:2, 3] == pytest.approx([state.x, state.y], abs=1e-5)
    yaw = math.atan2(t_go[1, 0], t_go[0, 0])
    assert math.remainder(yaw - state.gamma, 2 * math.pi) == pytest.approx(0.0, abs=1e-4)


def test_a_grasp_is_shown_as_markers_with_its_outcome(graph):
    """A planner grasp publishes outline, 4 pins, 2 palms and the GQS text, then the outcome."""
    spawn = graph.call(SpawnObject, '/sim/spawn_object',
                       SpawnObject.Request(shape='cross', seed=3, random_pose=True))
    assert spawn.success, spawn.message
    before = len(graph.markers)
    res = graph.call(ExecuteGrasp, '/fourpin/execute_grasp',
                     ExecuteGrasp.Request(method='planner', disturb=True, disturbance_n=5.0),
                     timeout=240.0)
    assert res.success, res.message
    assert graph.spin_until(lambda: graph.markers and 'certified' in
                            graph.markers[-1].markers[-1].text, 10.0)
    # the trial first clears what the last one showed
    assert [m.action for m in graph.markers[before].markers] == [Marker.DELETEALL]
    markers = graph.markers[-1].markers
    kinds = [m.type for m in markers]
    assert kinds == [Marker.LINE_STRIP] + [Marker.CYLINDER] * 4 + [Marker.CUBE] * 2 + [
        Marker.TEXT_VIEW_FACING]
    assert {m.header.frame_id for m in markers} == {FRAMES['gripper']}
    spec = default_spec()
    pins = markers[1:5]
    assert all(m.scale.x == pytest.approx(2 * spec.pin_radius) for m in pins)
    # palm 1 holds f1 f2 at y = +q/2, palm 2 f3 f4 at -q/2 ({G}, GripperCommand.msg)
    assert min(m.pose.position.y for m in pins[:2]) > max(m.pose.position.y for m in pins[2:])
    outline = np.array([(p.x, p.y) for p in markers[0].points])
    assert len(outline) > 4 and np.allclose(outline[0], outline[-1])
    text = markers[-1].text
    certified = 'yes' if res.result.certified else 'no'
    assert 'GQS' in text and f'certified {certified}' in text
    result = graph.results[-1]
    assert result.header.frame_id == FRAMES['world']
    # the object sits between the palms, near where the plan put the view frame {V}
    o, g = result.object_in_gripper, result.grasp
    assert abs(o.y) < g.q / 2 and math.hypot(o.x - g.x, o.y - g.y) < 0.01, (o, g)


@pytest.mark.parametrize('pkg, node', [('fourpin_sim', 'sim_node'),
                                       ('fourpin_gqs', 'gqs_node'),
                                       ('fourpin_policy', 'grasp_node')])
def test_parameter_defaults_come_from_the_installed_yaml(graph, pkg, node):
    """Each node's parameters are those of share/<pkg>/config/<node>.yaml (or -p)."""
    path = defaults_path(pkg, node)
    expected = yaml.safe_load(path.read_text())['/**']['ros__parameters']
    overridden = {'sim_node': {'camera_rate': 10.0},
                  'grasp_node': {'method': 'planner', 'input_timeout': 3.5}}.get(node, {})
    expected.update(overridden)
    res = graph.call(GetParameters, f'/{node}/get_parameters',
                     GetParameters.Request(names=list(expected)))
    got = dict(zip(expected, (parameter_value_to_python(v) for v in res.values), strict=True))
    assert got == expected


def test_the_shipped_rviz_and_foxglove_views_show_what_the_cell_publishes(graph):
    """The installed RViz config and Foxglove layout name topics and a frame that exist."""
    share = Path(get_package_share_directory('fourpin_policy'))
    rviz = yaml.safe_load((share / 'rviz/fourpin_cell.rviz').read_text())
    manager = rviz['Visualization Manager']
    rviz_topics = {d[k]['Value'] for d in manager['Displays']
                   for k in ('Topic', 'Description Topic') if k in d}
    layout = json.loads((share / 'foxglove/fourpin_cell.json').read_text())
    panels = layout['configById'].values()
    fox_topics = {t for p in panels for t in p.get('topics', {})}
    fox_topics |= {layer['topic'] for p in panels for layer in p.get('layers', {}).values()
                   if 'topic' in layer}
    fox_topics |= {p['imageMode']['imageTopic'] for p in panels if 'imageMode' in p}
    fox_topics |= {p['topicPath'] for p in panels if 'topicPath' in p}
    wanted = rviz_topics | fox_topics
    assert {'/robot_description', '/fourpin/grasp_markers', '/camera/image_raw'} <= wanted
    assert graph.spin_until(lambda: wanted <= {
        n for n, _ in graph.node.get_topic_names_and_types()}, 10.0), wanted
    assert manager['Global Options']['Fixed Frame'] == FRAMES['world']
