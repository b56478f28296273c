"""ament_python package skirt_ros: solver core, I/O sinks, ROS nodes and the skirt CLI."""

from glob import glob
import os

from setuptools import find_packages
from setuptools import setup

package_name = 'skirt_ros'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        (os.path.join('share', package_name, 'config'), sorted(glob('config/*.yaml'))),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='skirt_ros maintainers',
    maintainer_email='maintainers@skirt-ros.org',
    description='Piston-skirt mixed-lubrication solver beside an engine test bench.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'skirt = skirt_ros.cli.main:main',
            'skirt_node = skirt_ros.skirt_node:main',
            'virtual_engine = skirt_ros.virtual_engine:main',
        ],
    },
)
