"""
Read config/skirt.yaml (ROS 2 params-file format) and config/oils.yaml into a SimConfig.

load_params merges the "/**" section and the node's own section as rcl does, then
flattens nested keys to the dotted vocabulary of skirt_ros.core.config. Numbers are read
as rcl reads them: 2e-5 is a float even without a decimal point (PyYAML's YAML 1.1 would
make it a string).
"""

import difflib
from pathlib import Path
import re
import sys

from skirt_ros.core.config import ConfigError, PARAMETER_BY_KEY, SimConfig
from skirt_ros.core.oil_table import table_entry
import yaml


class _Loader(yaml.SafeLoader):
    """SafeLoader whose floats follow YAML 1.2 / rcl: exponents need no decimal point."""


_FLOAT = re.compile(r"""^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
    |[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
    |\.[0-9_]+(?:[eE][-+]?[0-9]+)?
    |[-+]?\.(?:inf|Inf|INF)
    |\.(?:nan|NaN|NAN))$""", re.X)
_Loader.yaml_implicit_resolvers = {
    k: [(tag, rx) for tag, rx in v if tag != 'tag:yaml.org,2002:float']
    for k, v in yaml.SafeLoader.yaml_implicit_resolvers.items()}
_Loader.add_implicit_resolver('tag:yaml.org,2002:float', _FLOAT, list('-+0123456789.'))


def default_config_dir():
    """
    Return the directory of the packaged skirt.yaml and oils.yaml.

    As ROS packages find their data: share/skirt_ros/config of the ament index
    (AMENT_PREFIX_PATH: a colcon install, /opt/ros, the venv), whatever the
    interpreter; then the interpreter's own share/ (the venv without
    AMENT_PREFIX_PATH); then the source tree's config/.
    """
    candidates = []
    try:
        from ament_index_python.packages import get_package_share_directory
        candidates.append(Path(get_package_share_directory('skirt_ros')) / 'config')
    except (ImportError, KeyError, OSError, ValueError):   # no index, or not in it
        pass
    candidates.append(Path(sys.prefix) / 'share' / 'skirt_ros' / 'config')
    for directory in candidates:
        if (directory / 'skirt.yaml').is_file():
            return directory
    return Path(__file__).resolve().parents[2] / 'config'


def _read_yaml(path):
    path = Path(path)
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise ConfigError(f'{path}: configuration file not found') from None
    except OSError as err:
        raise ConfigError(f'{path}: cannot read ({err.strerror})') from None
    except UnicodeDecodeError:
        raise ConfigError(f'{path}: not a text (UTF-8) YAML file') from None
    try:
        return yaml.load(text, Loader=_Loader)
    except yaml.MarkedYAMLError as err:
        mark = err.problem_mark or err.context_mark
        line = f':{mark.line + 1}' if mark is not None else ''
        raise ConfigError(f'{path}{line}: malformed YAML: {err.problem}') from None
    except yaml.YAMLError as err:
        raise ConfigError(f'{path}: malformed YAML: {err}') from None


def _flatten(tree, prefix, out):
    for key, value in tree.items():
        dotted = f'{prefix}{key}'
        if isinstance(value, dict):
            _flatten(value, dotted + '.', out)
        else:
            out[dotted] = value
    return out


def load_params(path=None, node_name='skirt_solver', require_section=False):
    """
    Return the flat {dotted key: value} dict of "/**" merged with node_name's section.

    require_section: refuse a file with neither section (empty, or written for another
    node), whose values would silently apply to nothing: `skirt --config` does.
    """
    path = Path(path) if path is not None else default_config_dir() / 'skirt.yaml'
    doc = _read_yaml(path)
    if doc is None and not require_section:
        return {}
    if doc is not None and not isinstance(doc, dict):
        raise ConfigError(f'{path}: a params file must map node names to sections')
    sections = ('/**', node_name, '/' + node_name.lstrip('/'))
    if require_section and not any(section in (doc or {}) for section in sections):
        found = f'its sections: {", ".join(map(str, doc))}' if doc else 'it is empty'
        raise ConfigError(f'{path}: no {node_name!r} or "/**" section ({found}), so none of '
                          'its values would apply')
    flat = {}
    for section in sections:
        if section not in doc:
            continue
        body = doc[section]
        params = body.get('ros__parameters') if isinstance(body, dict) else None
        if not isinstance(params, dict):
            raise ConfigError(f'{path}: section {section!r} needs a ros__parameters mapping')
        flat.update(_flatten(params, '', {}))
    return flat


def load_oils(path=None):
    """
    Return {oil name: {density_kg_m3, vogel_a0_cst, vogel_theta1_c, vogel_theta2_c, ...}}.

    Each entry is Vogel constants or a datasheet (core/oil_table.py); a datasheet's
    Vogel constants are fitted, its numbers and an HTHS viscosity kept beside them.
    """
    path = Path(path) if path is not None else default_config_dir() / 'oils.yaml'
    doc = _read_yaml(path)
    if not isinstance(doc, dict) or not doc:
        raise ConfigError(f'{path}: expected a mapping of oil names to Vogel constants')
    oils = {}
    for name, entry in doc.items():
        try:
            oils[str(name)] = table_entry(entry)
        except ValueError as err:
            raise ConfigError(f'{path}: oil {name!r} {err}') from None
    return oils


def parse_override(text):
    """Split 'key=value' and type the value as YAML (rcl rules); raise ConfigError if malformed."""
    key, sep, raw = text.partition('=')
    key = key.strip()
    if not sep or not key or any(c.isspace() for c in key):
        raise ConfigError(f'override {text!r}: expected key=value, e.g. '
                          'piston.radial_clearance_m=2e-5')
    try:
        value = yaml.load(raw, Loader=_Loader) if raw.strip() else ''
    except yaml.YAMLError:
        raise ConfigError(f'override {text!r}: the value is not valid YAML') from None
    return key, value


def nearest_key_hint(key, known):
    """Return "; did you mean 'KEY'?" for the known key nearest to key, or ''."""
    close = difflib.get_close_matches(key, known, n=1, cutoff=0.6)
    return f'; did you mean {close[0]!r}?' if close else ''


def apply_overrides(flat, overrides):
    """Return a copy of flat with each 'key=value' of overrides applied; unknown keys refused."""
    out = dict(flat)
    known = sorted(set(flat) | set(PARAMETER_BY_KEY))
    for text in overrides:
        key, value = parse_override(text)
        if key not in known:
            raise ConfigError(f'override {text!r}: unknown configuration key {key!r}'
                              f'{nearest_key_hint(key, known)}')
        out[key] = value
    return out


def load_sim_config(path=None, overrides=(), oils_path=None, node_name='skirt_solver'):
    """Load, override and validate: the SimConfig of a params file (default: packaged)."""
    flat = apply_overrides(load_params(path, node_name, require_section=path is not None),
                           overrides)
    return SimConfig.from_flat(flat, load_oils(oils_path))
