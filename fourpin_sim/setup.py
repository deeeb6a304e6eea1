"""Build script of the fourpin_sim ROS 2 package (ament_python)."""

from glob import glob

from setuptools import find_packages, setup

package_name = 'fourpin_sim'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='fourpin developers',
    maintainer_email='fourpin@example.com',
    description='PyBullet grasping cell (UR5e, four-pin gripper, camera): sim_node.',
    license='Apache-2.0',
    extras_require={'test': ['pytest']},
    entry_points={
        'console_scripts': [
            'sim_node = fourpin_sim.sim_node:main',
        ],
    },
)
