"""
On-disk cache of compliance matrices, keyed by a hash of what determines them.

A cache file holds the matrix, its key and a SHA-256 of its bytes; a file whose
key, shape or checksum does not match (or that cannot be read) is reported as
a miss so the caller rebuilds it. Files are written atomically (temporary file
+ rename), so a concurrent reader sees either the old file or the new one.
"""

import hashlib
import json
import os
from pathlib import Path
import tempfile
import zipfile

import numpy as np

# Bump when the FE model changes in a way the parameters do not capture.
CACHE_FORMAT_VERSION = 1


def default_cache_dir():
    """Return the per-user cache directory: $XDG_CACHE_HOME/skirt_ros or ~/.cache/skirt_ros."""
    base = os.environ.get('XDG_CACHE_HOME') or os.path.join(os.path.expanduser('~'), '.cache')
    return Path(base) / 'skirt_ros'


def cache_key(params):
    """Return a hex SHA-256 of a dict of numbers, strings and arrays (order-independent)."""
    def plain(value):
        if isinstance(value, np.ndarray):
            return [float(v).hex() for v in value.ravel()]
        if isinstance(value, float):
            return value.hex()
        return value

    canonical = {'version': CACHE_FORMAT_VERSION}
    canonical.update({k: plain(v) for k, v in params.items()})
    text = json.dumps(canonical, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()


def _checksum(array):
    return hashlib.sha256(np.ascontiguousarray(array, dtype=np.float64).tobytes()).hexdigest()


def cache_path(cache_dir, key, prefix='compliance'):
    """Return the cache file path of a key."""
    return Path(cache_dir) / f'{prefix}_{key[:32]}.npz'


def load_cached(path, key, shape):
    """Return (array, None) on a valid hit, (None, reason) on a miss or a bad file."""
    path = Path(path)
    if not path.exists():
        return None, 'no cache file'
    try:
        with np.load(path, allow_pickle=False) as data:
            stored_key = str(data['key'])
            stored_sum = str(data['sha256'])
            array = np.array(data['matrix'], dtype=np.float64)
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as err:
        return None, f'unreadable cache file {path}: {err}'
    if stored_key != key:
        return None, f'cache file {path} belongs to another model'
    if array.shape != tuple(shape):
        return None, f'cache file {path} holds shape {array.shape}, expected {tuple(shape)}'
    if _checksum(array) != stored_sum:
        return None, f'cache file {path} fails its checksum'
    return array, None


def store(path, key, array):
    """Write array with its key and checksum to path, atomically."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.stem, suffix='.tmp')
    try:
        with os.fdopen(fd, 'wb') as f:
            np.savez(f, matrix=array, key=np.array(key), sha256=np.array(_checksum(array)))
        os.replace(tmp, path)
    finally:
        # Only left behind when writing or renaming failed.
        if os.path.exists(tmp):
            os.unlink(tmp)
