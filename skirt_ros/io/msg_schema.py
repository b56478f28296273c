r"""
ros2msg schema text and RIHS01 type hashes, from the installed .msg / .json files.

`full_text('sensor_msgs/msg/FluidPressure')` is the text rosbag2 (Jazzy) stores as
the MCAP schema: the type's .msg file, then each dependency, depth first in sorted
order of the names as written, after "\n" + 80 "=" + "\nMSG: <name>\n".
"""

import json
import os
from pathlib import Path
import re
import sys

SEPARATOR = '=' * 80
PRIMITIVE_TYPES = frozenset((
    'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16',
    'int32', 'uint32', 'int64', 'uint64', 'string'))
# A field type at the start of a line: "pkg/Type" in "pkg/Type[] name" (rosbag2's rule).
_FIELD_TYPE = re.compile(r'(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+')
_TYPE_NAME = re.compile(r'^([a-zA-Z][a-zA-Z0-9_]*)/(?:([a-zA-Z][a-zA-Z0-9_]*)/)?'
                        r'([a-zA-Z][a-zA-Z0-9_]*)$')


class SchemaError(LookupError):
    """A message type whose definition cannot be found or parsed."""


def prefixes():
    """Install prefixes searched for share/<pkg>: AMENT_PREFIX_PATH, then this Python's."""
    found = [p for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
    return found + [sys.prefix]


def split_type_name(type_name):
    """Split 'pkg/Type' or 'pkg/msg/Type' into (pkg, 'msg', Type)."""
    match = _TYPE_NAME.match(type_name)
    if match is None:
        raise SchemaError(f'invalid message type name {type_name!r} (want pkg/msg/Type)')
    pkg, namespace, name = match.groups()
    return pkg, namespace or 'msg', name


def interface_file(type_name, extension):
    """Path of share/<pkg>/<ns>/<Type><extension> in the first prefix that has it."""
    pkg, namespace, name = split_type_name(type_name)
    for prefix in prefixes():
        path = Path(prefix, 'share', pkg, namespace, name + extension)
        if path.is_file():
            return path
    raise SchemaError(
        f'no {name}{extension} for {type_name!r} under share/{pkg}/{namespace} of '
        f'{prefixes()} (is the interface package installed?)')


def msg_dependencies(text, package):
    """Sorted complex field types of one .msg text, as written (package-qualified)."""
    deps = set()
    for match in _FIELD_TYPE.finditer(text):
        name = match.group(1)
        if name in PRIMITIVE_TYPES:
            continue
        deps.add(name if '/' in name else f'{package}/{name}')
    return sorted(deps)


def full_text(type_name):
    """Return the complete ros2msg definition of a type, byte for byte as rosbag2 writes it."""
    seen = set()

    def append(name, depth):
        if depth <= 0:
            raise SchemaError(f'definition of {type_name!r} nests too deep')
        text = interface_file(name, '.msg').read_text(encoding='utf-8')
        out = text
        for dep in msg_dependencies(text, split_type_name(name)[0]):
            if dep not in seen:
                seen.add(dep)
                out += f'\n{SEPARATOR}\nMSG: {dep}\n' + append(dep, depth - 1)
        return out

    return append(type_name, 50)


def type_hash(type_name):
    """RIHS01 hash string of a type from its generated .json description, '' if unknown."""
    pkg, namespace, name = split_type_name(type_name)
    wanted = f'{pkg}/{namespace}/{name}'
    try:
        doc = json.loads(interface_file(type_name, '.json').read_text(encoding='utf-8'))
    except (SchemaError, ValueError):
        return ''
    for entry in doc.get('type_hashes', ()):
        if entry.get('type_name') == wanted:
            return entry.get('hash_string', '')
    return ''


def type_name_of(msg_class):
    """Canonical 'pkg/msg/Type' of a generated rclpy message class."""
    module = msg_class.__module__.split('.')
    if len(module) < 2:
        raise SchemaError(f'{msg_class!r} is not a generated ROS message class')
    return f'{module[0]}/{module[1]}/{msg_class.__name__}'
