"""
Point the wheels' exported CMake targets at this interpreter's include dirs.

The ros-jazzy-* message wheels were built with /opt/python/cp311-cp311; their
share/*/cmake/*.cmake files name its Python and numpy include directories,
which do not exist here, and CMake's generate step fails (ROS_WHEELS.md trap 2).
Run with the venv's python: ``python tools/fix_cmake_paths.py <prefix>``.
"""

import glob
import os
import sys
import sysconfig

import numpy

BUILDER_PREFIX = '/opt/python/cp311-cp311'
BUILDER_PYTHON_INCLUDE = BUILDER_PREFIX + '/include/python3.11'
BUILDER_NUMPY_INCLUDE = BUILDER_PREFIX + '/lib/python3.11/site-packages/numpy/_core/include'


def fix_file(path, python_include, numpy_include):
    """Rewrite the builder's include paths in one file; return True if it changed."""
    with open(path, encoding='utf-8') as f:
        text = f.read()
    new = text.replace(BUILDER_NUMPY_INCLUDE, numpy_include)
    new = new.replace(BUILDER_PYTHON_INCLUDE, python_include)
    if new == text:
        return False
    with open(path, 'w', encoding='utf-8') as f:
        f.write(new)
    return True


def main(argv=None):
    """Fix every <prefix>/share/*/cmake/*.cmake; fail if builder paths remain."""
    argv = sys.argv[1:] if argv is None else argv
    prefix = argv[0] if argv else sys.prefix
    python_include = sysconfig.get_paths()['include']
    numpy_include = numpy.get_include()
    if not os.path.isfile(os.path.join(python_include, 'Python.h')):
        print(f'fix_cmake_paths: no Python.h in {python_include}; install the Python '
              'headers (Debian: apt-get install -y python3-dev)', file=sys.stderr)
        return 1
    files = sorted(glob.glob(os.path.join(prefix, 'share', '*', 'cmake', '*.cmake')))
    changed = [p for p in files if fix_file(p, python_include, numpy_include)]
    left = []
    for path in files:
        with open(path, encoding='utf-8') as f:
            if BUILDER_PREFIX in f.read():
                left.append(path)
    if left:
        print('fix_cmake_paths: builder paths still named in:\n  ' + '\n  '.join(left),
              file=sys.stderr)
        return 1
    print(f'fix_cmake_paths: rewrote {len(changed)} of {len(files)} cmake files under {prefix}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
