"""
Cases of a study: one solver run each, with a name and a key that hashes its inputs.

A case carries everything a worker needs to run it, also on another machine: the
full flat configuration, the Vogel constants of its oil, the cylinder-pressure source
(the model, whose keys are in the configuration, or the trace's numbers) and how
many cycles to run. Its key is the SHA-256 of all of that plus a fingerprint of
the solver's source code, so a changed input or a changed solver misses the cache.
"""

from dataclasses import dataclass, field
import functools
import hashlib
import json
from pathlib import Path

from skirt_ros.core.config import SimConfig
from skirt_ros.core.pressure_model import CylinderPressureModel, PressureTrace

# Bump when the meaning or layout of a cached result changes.
CACHE_FORMAT = 1


@functools.lru_cache(maxsize=1)
def code_fingerprint():
    """Return the SHA-256 of the solver's sources (skirt_ros/core) and of execute.py."""
    root = Path(__file__).resolve().parents[1]
    files = sorted((root / 'core').rglob('*.py')) + [root / 'study' / 'execute.py']
    digest = hashlib.sha256()
    for path in files:
        digest.update(str(path.relative_to(root)).encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()


def pressure_spec(source):
    """Describe a pressure source as plain data: the model, or a trace's numbers."""
    if isinstance(source, PressureTrace):
        return {'kind': 'trace',
                'crank_angle_deg': [float(v) for v in source.crank_angle_deg],
                'pressure_pa': [float(v) for v in source.pressure_values_pa]}
    if isinstance(source, CylinderPressureModel):
        return {'kind': 'model'}
    raise TypeError(f'pressure source {source!r}: expected a CylinderPressureModel or '
                    'a PressureTrace')


@dataclass
class Case:
    """
    One solver run of a study.

    flat is the complete flat configuration; oils maps the case's oil name to its
    Vogel entry (empty for a custom oil, whose datasheet keys are in flat);
    cycles = None with until_periodic runs to a periodic cycle. keep_fields asks
    for the film fields of the last cycle; it is not part of the key.
    """

    label: str
    flat: dict
    oils: dict
    pressure: dict
    cycles: int = None
    until_periodic: bool = True
    keep_fields: bool = False
    tags: dict = field(default_factory=dict)

    def key(self):
        """Return the SHA-256 hex digest of the inputs that determine the result."""
        material = {'format': CACHE_FORMAT, 'code': code_fingerprint(), 'flat': self.flat,
                    'oils': self.oils, 'pressure': self.pressure, 'cycles': self.cycles,
                    'until_periodic': self.until_periodic}
        text = json.dumps(material, sort_keys=True, allow_nan=False)
        return hashlib.sha256(text.encode()).hexdigest()

    def config(self):
        """Return the validated SimConfig of the case."""
        return SimConfig.from_flat(self.flat, self.oils)

    def pressure_source(self, config):
        """Return the cylinder-pressure source of the case."""
        if self.pressure['kind'] == 'trace':
            return PressureTrace(self.pressure['crank_angle_deg'],
                                 self.pressure['pressure_pa'], source=self.label)
        return CylinderPressureModel(config.engine, config.pressure_model)


def make_case(base_flat, oils_table, pressure, oil, *, changes=None, label=None, cycles=None,
              until_periodic=True, keep_fields=False, tags=None):
    """
    Return the Case of oil (and of further key changes) on top of base_flat.

    The configuration is validated here, so a bad value fails before any run;
    ConfigError names the key and the allowed values.
    """
    flat = {**base_flat, 'oil.name': oil, **(changes or {})}
    oils = {oil: dict(oils_table[oil])} if oil in oils_table else {}
    case = Case(label=label or oil, flat={}, oils=oils, pressure=pressure, cycles=cycles,
                until_periodic=until_periodic, keep_fields=keep_fields,
                tags={'oil': oil, **(tags or {})})
    # Round trip through SimConfig: validated, typed and complete (defaults filled in).
    case.flat = SimConfig.from_flat(flat, oils).to_flat()
    return case
