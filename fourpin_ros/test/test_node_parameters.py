"""declare_parameters: a node's parameter defaults from its package's installed YAML file."""

import os

import pytest
import rclpy
from fourpin_ros.node import declare_parameters
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.context import Context

pytestmark = pytest.mark.graph  # in-process rclpy nodes

DOMAIN = (int(os.environ.get('ROS_DOMAIN_ID', '100')) + 13) % 232


@pytest.fixture()
def share(tmp_path, monkeypatch):
    """Return the config folder of package ``fake_pkg`` in an ament prefix of its own."""
    (tmp_path / 'share/ament_index/resource_index/packages').mkdir(parents=True)
    (tmp_path / 'share/ament_index/resource_index/packages/fake_pkg').touch()
    config = tmp_path / 'share/fake_pkg/config'
    config.mkdir(parents=True)
    monkeypatch.setenv('AMENT_PREFIX_PATH', f"{tmp_path}{os.pathsep}"
                       f"{os.environ.get('AMENT_PREFIX_PATH', '')}")
    return config


@pytest.fixture()
def node():
    """Yield an rclpy node of a private context (loopback, own domain)."""
    ctx = Context()
    rclpy.init(context=ctx, domain_id=DOMAIN)
    n = rclpy.create_node('fake_node', context=ctx, start_parameter_services=False)
    try:
        yield n
    finally:
        n.destroy_node()
        rclpy.try_shutdown(context=ctx)


def test_defaults_come_from_the_file(share, node):
    """Each parameter is declared with the file's value and its descriptor."""
    (share / 'fake_exe.yaml').write_text(
        '/**:\n  ros__parameters:\n    rate: 2.5\n    name: "x"\n')
    declare_parameters(node, 'fake_pkg', 'fake_exe', {
        'rate': ParameterDescriptor(description='Hz'), 'name': ParameterDescriptor()})
    assert node.get_parameter('rate').value == 2.5
    assert node.get_parameter('name').value == 'x'
    assert node.describe_parameter('rate').description == 'Hz'


@pytest.mark.parametrize('text, reason', [
    ('/**:\n  ros__parameters:\n    rate: 2.5\n', r"\['rate'\] are not the node's"),
    ('fake_node:\n  ros__parameters:\n    rate: 2.5\n', 'no /\\*\\*: ros__parameters'),
])
def test_a_file_that_does_not_fit_the_node_is_refused(share, node, text, reason):
    """A parameter missing from the file, or a file of another layout: ValueError."""
    (share / 'fake_exe.yaml').write_text(text)
    with pytest.raises(ValueError, match=reason):
        declare_parameters(node, 'fake_pkg', 'fake_exe', {
            'rate': ParameterDescriptor(), 'name': ParameterDescriptor()})


def test_a_missing_file_is_named(share, node):
    """No file at all: ValueError with its path."""
    with pytest.raises(ValueError, match='fake_exe.yaml'):
        declare_parameters(node, 'fake_pkg', 'fake_exe', {})
