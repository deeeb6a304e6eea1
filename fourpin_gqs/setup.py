"""Build script of the fourpin_gqs ROS 2 package (ament_python)."""

from glob import glob

from setuptools import find_packages, setup

package_name = 'fourpin_gqs'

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
    description='Grasp quality (/gqs) and planning (/plan_grasp) services: gqs_node.',
    license='Apache-2.0',
    extras_require={'test': ['pytest']},
    entry_points={
        'console_scripts': [
            'gqs_node = fourpin_gqs.gqs_node:main',
        ],
    },
)
