"""ament_python package skirt_ros: solver core, I/O sinks, ROS nodes and the skirt CLI."""

from glob import glob
import os
import subprocess
import sys

from setuptools import find_packages
from setuptools import setup
from setuptools.command.install import install

package_name = 'skirt_ros'


class InstallWithKernels(install):
    """
    install, then compile the numba kernels into the installed tree.

    A colcon build installs with this command; numba caches a kernel beside its
    source file, so the installed copy needs its own cache, and the first node
    start would otherwise spend about 2 min compiling. Staged installs (--root:
    wheels, Debian packages) skip it, as does SKIRT_ROS_COMPILE_KERNELS=0; a failed
    compile only warns (the node then compiles at its first start and says so).
    """

    def run(self):
        """Install as usual, then run skirt_ros.core.compile_kernels on the install."""
        super().run()
        if self.root is not None or os.environ.get('SKIRT_ROS_COMPILE_KERNELS', '1') == '0':
            return
        lib = os.path.abspath(self.install_lib)
        print('skirt_ros: compiling the solver kernels into the install, about 2 min '
              '(SKIRT_ROS_COMPILE_KERNELS=0 skips it)', flush=True)
        path = os.pathsep.join(p for p in (lib, os.environ.get('PYTHONPATH')) if p)
        # cwd = the install: python -m puts the cwd first, and setup.py runs in the source.
        rc = subprocess.call([sys.executable, '-m', 'skirt_ros.core.compile_kernels',
                              '--require-under', lib], cwd=lib,
                             env=dict(os.environ, PYTHONPATH=path))
        if rc != 0:
            print('skirt_ros: warning: compiling the kernels failed (see above); the node '
                  'compiles them at its first start', flush=True)


setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        (os.path.join('share', package_name, 'config'),
         sorted(glob('config/*.yaml') + glob('config/*.xml'))),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    cmdclass={'install': InstallWithKernels},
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
