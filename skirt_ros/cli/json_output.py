"""
Where a command's --json goes: a file, or standard output for ``-``.

The path is checked before the run (a long run must not end in an unwritable path),
and the file is written in one go at the end.
"""

import json
import os
import sys
import tempfile

STDOUT = '-'


def check_output_path(path, option):
    """Return None if a file can be written at path, else the one-line reason naming option."""
    if path is None:
        return None
    if os.path.isdir(path):
        return f'{option} {path}: is a directory'
    folder = os.path.dirname(os.path.abspath(path))
    try:
        with tempfile.TemporaryFile(dir=folder):
            pass
    except OSError as err:
        return f'{option} {path}: cannot write in {folder} ({err.strerror or err})'
    return None


def check_json_path(path):
    """Return None if path (or '-') can be written, else the one-line reason."""
    return None if path == STDOUT else check_output_path(path, '--json')


def write_json(path, data):
    """Write data as JSON to path, or to standard output for '-'."""
    if path == STDOUT:
        json.dump(data, sys.stdout, indent=1)
        sys.stdout.write('\n')
        sys.stdout.flush()
        return
    with open(path, 'w') as f:
        json.dump(data, f, indent=1)
