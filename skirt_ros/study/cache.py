"""
Results of study cases on disk, one entry per case key.

An entry is <key>.json (the case's inputs for a reader, its cycle summaries and the
per-step series of its last cycle) and, when the case kept them, <key>.npz (the
film fields of the last cycle). Files are written to a temporary name and renamed,
so a reader never sees half a file; an entry that does not load (truncated,
edited, from another format) counts as missing and is recomputed.
"""

import json
import os
from pathlib import Path
import sys
import tempfile
import zipfile

import numpy as np

from skirt_ros.core.results import CYCLE_SCALAR_NAMES
from skirt_ros.study.cases import CACHE_FORMAT
from skirt_ros.study.execute import CaseResult, FIELD_NAMES, SERIES_NAMES

GRID_NAMES = ('axial_position_m', 'theta_rad')
# What reading a damaged entry can raise (JSONDecodeError and UnicodeDecodeError are
# ValueErrors; a truncated .npz raises BadZipFile or EOFError).
UNREADABLE = (OSError, ValueError, KeyError, TypeError, EOFError, zipfile.BadZipFile)


class CorruptEntry(ValueError):
    """A cache entry that exists but does not hold a valid result."""


def _atomic_write(path, write):
    """Write through write(handle) to a temporary file, then rename it to path."""
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name + '.', suffix='.tmp')
    try:
        with os.fdopen(fd, 'wb') as handle:
            write(handle)
        os.chmod(tmp, 0o644)  # mkstemp makes 0600; an entry is as readable as a result
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


class ResultCache:
    """A directory of cached CaseResults."""

    def __init__(self, directory, log=None):
        self.directory = Path(directory)
        self.log = log if log is not None else sys.stderr

    def paths(self, key):
        """Return the (json, npz) paths of a key's entry."""
        return self.directory / f'{key}.json', self.directory / f'{key}.npz'

    def store(self, case, result):
        """Write result as the entry of case."""
        self.directory.mkdir(parents=True, exist_ok=True)
        json_path, npz_path = self.paths(result.key)
        if result.fields is not None:
            _atomic_write(npz_path, lambda h: np.savez_compressed(h, **result.fields))
        doc = {'format': CACHE_FORMAT, 'key': result.key, 'label': result.label,
               'case': {'flat': case.flat, 'oils': case.oils,
                        'pressure': case.pressure['kind'], 'cycles': case.cycles,
                        'until_periodic': case.until_periodic},
               'converged': result.converged, 'wall_s': result.wall_s,
               'has_fields': result.fields is not None, 'cycles': result.cycles,
               'series': {k: v.tolist() for k, v in result.series.items()}}
        text = json.dumps(doc, indent=1)  # NaN/inf kept as NaN/Infinity: read back exactly
        _atomic_write(json_path, lambda h: h.write(text.encode()))

    def load(self, case):
        """Return the cached CaseResult of case, or None (missing, corrupt, lacks fields)."""
        key = case.key()
        json_path, npz_path = self.paths(key)
        if not json_path.is_file():
            return None
        try:
            result = self._read(key, json_path)
            if case.keep_fields:
                if not result['has_fields']:
                    return None
                result['fields'] = self._read_fields(npz_path, result)
        except UNREADABLE as err:
            self.log.write(f'cache: entry {key[:12]} ({case.label}) is unreadable ({err}); '
                           'recomputing\n')
            return None
        result.pop('has_fields')
        return CaseResult(key=key, label=case.label, from_cache=True, **result)

    @staticmethod
    def _read(key, path):
        doc = json.loads(path.read_text())
        if doc.get('format') != CACHE_FORMAT or doc.get('key') != key:
            raise CorruptEntry('format or key differ')
        cycles = doc['cycles']
        if not cycles or any(sorted(c) != sorted(CYCLE_SCALAR_NAMES) for c in cycles):
            raise CorruptEntry('bad cycle summaries')
        series = {name: np.asarray(doc['series'][name], dtype=float) for name in SERIES_NAMES}
        lengths = {v.shape for v in series.values()}
        if len(lengths) != 1 or len(next(iter(lengths))) != 1 or not next(iter(lengths))[0]:
            raise CorruptEntry('series of unequal length')
        return {'converged': bool(doc['converged']), 'cycles': cycles, 'series': series,
                'wall_s': float(doc['wall_s']), 'has_fields': bool(doc['has_fields'])}

    @staticmethod
    def _read_fields(path, result):
        with np.load(path, allow_pickle=False) as data:
            fields = {name: np.array(data[name]) for name in FIELD_NAMES + GRID_NAMES}
        n_steps = result['series']['crank_angle_deg'].size
        shape = (n_steps, fields['axial_position_m'].size, fields['theta_rad'].size)
        if any(fields[name].shape != shape for name in FIELD_NAMES):
            raise CorruptEntry(f'fields are not of shape {shape}')
        return fields
