"""
Log files are never overwritten: a file already at the path is rotated first.

``run.mcap`` that exists is renamed to ``run.1.mcap`` (or ``run.N.mcap``, N one more
than the highest number there), so the path always names the newest log and the older
ones keep increasing numbers in the order they were written. The rename never replaces
a file (a hard link that fails on an existing name, then the unlink of the old name).
"""

import errno
import os
import re


def rotated_name(path, number):
    """Return the numbered name of path: run.mcap, 3 -> run.3.mcap."""
    head, ext = os.path.splitext(os.fspath(path))
    return f'{head}.{number}{ext}'


def _next_number(path):
    folder, base = os.path.split(os.fspath(path))
    head, ext = os.path.splitext(base)
    pattern = re.compile(re.escape(head) + r'\.(\d+)' + re.escape(ext) + '$')
    numbers = [int(m.group(1)) for m in map(pattern.match, os.listdir(folder or '.')) if m]
    return max(numbers, default=0) + 1


def rotate_existing(path, attempts=20):
    """
    Move an existing file at path to its next numbered name; return that name, or None.

    Raises OSError when the file cannot be moved (the caller refuses to start then).
    """
    path = os.fspath(path)
    if not os.path.lexists(path):
        return None
    if os.path.isdir(path):
        raise IsADirectoryError(errno.EISDIR, 'is a directory', path)
    for _ in range(attempts):
        target = rotated_name(path, _next_number(path))
        try:
            os.link(path, target)
        except FileExistsError:
            continue    # another writer took this number meanwhile
        except OSError as err:
            if err.errno not in (errno.EPERM, errno.EOPNOTSUPP, errno.EXDEV, errno.EMLINK):
                raise
            if os.path.lexists(target):
                continue
            os.rename(path, target)     # no hard links on this file system
            return target
        os.unlink(path)
        return target
    raise FileExistsError(errno.EEXIST, f'no free numbered name after {attempts} tries', path)
