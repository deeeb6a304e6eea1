"""Build script of the fourpin_policy ROS 2 package (ament_python)."""

from glob import glob

from setuptools import find_packages, setup

package_name = 'fourpin_policy'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml')),
        ('share/' + package_name + '/rviz', glob('rviz/*.rviz')),
        ('share/' + package_name + '/foxglove', glob('foxglove/*.json')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='fourpin developers',
    maintainer_email='fourpin@example.com',
    description='Grasp cell controller, VAE+PPO policy or planner: grasp_node.',
    license='Apache-2.0',
    extras_require={'test': ['pytest']},
    entry_points={
        'console_scripts': [
            'grasp_node = fourpin_policy.grasp_node:main',
            'grasp_cell = fourpin_policy.grasp_cell:main',
        ],
    },
)
