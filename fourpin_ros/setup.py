"""Build script of the fourpin_ros ROS 2 package (ament_python)."""

from setuptools import find_packages, setup

package_name = 'fourpin_ros'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='fourpin developers',
    maintainer_email='fourpin@example.com',
    description='rclpy helpers shared by the fourpin nodes: conversions, node main, processes.',
    license='Apache-2.0',
    extras_require={'test': ['pytest']},
)
