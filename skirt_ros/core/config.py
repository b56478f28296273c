"""
Typed, validated configuration of the simulation, from a flat dict of dotted keys.

PARAMETERS is the single source of every key's default, type, range and meaning; the
ROS node declares its parameters from it and config/skirt.yaml repeats its defaults
(a test keeps them equal). SimConfig.from_flat validates; SimConfig.to_flat inverts it.
"""

from dataclasses import dataclass, replace
import difflib
import math

from skirt_ros.core.rheology import cross_rheology, FilmOil, newtonian_rheology, PAPER_OILS
from skirt_ros.core.rheology import VogelOil


class ConfigError(ValueError):
    """An invalid configuration value; the message names the key and the allowed range."""


@dataclass(frozen=True)
class Parameter:
    """One configuration key: default, value_type (float, int, bool, str, list), range."""

    key: str
    default: object
    value_type: type
    low: float = None
    high: float = None
    choices: tuple = ()
    unit: str = ''
    description: str = ''
    runtime_changeable: bool = False
    low_inclusive: bool = False
    high_inclusive: bool = True

    def range_text(self):
        """Describe the allowed values, e.g. '(0, 0.001] m' or 'one of a, b'."""
        if self.choices:
            return 'one of ' + ', '.join(self.choices)
        if self.low is None and self.high is None:
            return ''
        low = '-inf' if self.low is None else f'{self.low:g}'
        high = 'inf' if self.high is None else f'{self.high:g}'
        text = ('[' if self.low_inclusive else '(') + f'{low}, {high}' + \
            (']' if self.high_inclusive else ')')
        return text + (f' {self.unit}' if self.unit else '')


def _p(key, default, kind, low=None, high=None, unit='', description='', **extra):
    return Parameter(key, default, kind, low, high, unit=unit, description=description,
                     **extra)


_PAPER_OIL_CHOICES = ('SAE-20', 'SAE-30', 'SAE-50', 'custom')
# The oils the reference case of the load basis is trained on (docs/ELASTIC.md).
REFERENCE_OILS = ('SAE-20', 'SAE-30', 'SAE-50')

PARAMETERS = (
    # engine: the paper's Table 2 plus our documented defaults (docs/MODEL_CHOICES.md)
    _p('engine.bore_m', 0.083, float, 0.0, 0.5, 'm', 'piston diameter D'),
    _p('engine.crank_radius_m', 0.0418, float, 0.0, 0.5, 'm', 'crank radius r'),
    _p('engine.conrod_length_m', 0.133, float, 0.0, 2.0, 'm', 'connecting-rod length l'),
    _p('engine.pin_offset_m', 0.001, float, -0.01, 0.01, 'm',
       'wrist-pin offset C_p from the piston axis, positive towards the thrust side',
       low_inclusive=True),
    _p('engine.cg_offset_m', 0.002, float, -0.01, 0.01, 'm',
       'lateral offset C_g of the piston centre of gravity, positive towards thrust',
       low_inclusive=True),
    _p('engine.compression_ratio', 9.5, float, 1.0, 30.0, '', 'geometric compression ratio'),
    _p('engine.crankcase_pressure_pa', 101325.0, float, 0.0, 1e6, 'Pa',
       'pressure under the piston', low_inclusive=True),
    _p('engine.speed_rpm', 1000.0, float, 0.0, 20000.0, 'rpm',
       'engine speed when no live speed is given'),
    # pressure_model: single-zone cylinder pressure, Wiebe heat release
    _p('pressure_model.intake_pressure_pa', 100000.0, float, 0.0, 1e7, 'Pa',
       'cylinder pressure on the intake stroke and at the start of compression'),
    _p('pressure_model.exhaust_pressure_pa', 110000.0, float, 0.0, 1e7, 'Pa',
       'cylinder pressure on the exhaust stroke'),
    _p('pressure_model.intake_temperature_k', 320.0, float, 0.0, 2000.0, 'K',
       'charge temperature at the start of compression (gas temperature output only)'),
    _p('pressure_model.polytropic_index', 1.33, float, 1.0, 1.67, '',
       'polytropic index n of compression and expansion, also the first-law gamma'),
    _p('pressure_model.combustion_start_deg', 340.0, float, 270.0, 450.0, 'deg',
       'crank angle of the start of heat release (360 = firing TDC)', low_inclusive=True),
    _p('pressure_model.combustion_duration_deg', 50.0, float, 0.0, 180.0, 'deg',
       'Wiebe combustion duration'),
    _p('pressure_model.wiebe_a', 5.0, float, 0.0, 50.0, '', 'Wiebe efficiency parameter a'),
    _p('pressure_model.wiebe_m', 2.0, float, 0.0, 10.0, '', 'Wiebe form factor m',
       low_inclusive=True),
    _p('pressure_model.heat_release_j', 1000.0, float, 0.0, 1e5, 'J',
       'heat released into the gas per cycle (0 = motored)', low_inclusive=True),
    # piston
    _p('piston.skirt_length_m', 0.0338, float, 0.0, 0.5, 'm', 'skirt length L'),
    _p('piston.skirt_angle_deg', 52.5, float, 0.0, 90.0, 'deg',
       "half arc theta_s of each land (thrust and anti-thrust); the paper's skirt angle "
       "of 37.5 deg read as the gap from each land's edge to the pin axis (docs/PAPER.md)"),
    _p('piston.radial_clearance_m', 20.5e-6, float, 0.0, 1e-3, 'm', 'radial clearance c'),
    _p('piston.pin_to_skirt_top_m', 0.0125, float, -0.5, 0.5, 'm',
       'axial distance a from the skirt top down to the pin axis', low_inclusive=True),
    _p('piston.cg_to_skirt_top_m', 0.0015, float, -0.5, 0.5, 'm',
       'axial distance b from the skirt top down to the centre of gravity',
       low_inclusive=True),
    _p('piston.mass_kg', 0.295, float, 0.0, 100.0, 'kg', 'piston mass m_p',
       low_inclusive=True),
    _p('piston.pin_mass_kg', 0.09, float, 0.0, 100.0, 'kg', 'wrist-pin mass m_a',
       low_inclusive=True),
    _p('piston.rotary_inertia_kg_m2', 3.0e-4, float, 0.0, 10.0, 'kg m^2',
       'piston rotary inertia I_p about its centre of gravity', low_inclusive=True),
    Parameter('piston.profile.kind', 'parabola', str, choices=('parabola', 'table'),
              description='axial skirt profile q(y): parabola or table'),
    _p('piston.profile.min_position_frac', 0.6, float, 0.0, 1.0, '',
       'position of the parabola minimum as a fraction of L', low_inclusive=True),
    _p('piston.profile.rise_m', 20.0e-6, float, 0.0, 1e-3, 'm',
       'parabola rise at the farther skirt end', low_inclusive=True),
    _p('piston.profile.table_axial_position_m', [0.0], list, unit='m',
       description='profile table: axial positions from the skirt top (kind = table)'),
    _p('piston.profile.table_profile_m', [0.0], list, unit='m',
       description='profile table: radial recess q at those positions (kind = table)'),
    # oil (runtime changeable)
    Parameter('oil.name', 'SAE-30', str, choices=_PAPER_OIL_CHOICES,
              description='oil of config/oils.yaml, or custom (datasheet values below)',
              runtime_changeable=True),
    _p('oil.density_kg_m3', 850.0, float, 0.0, 2000.0, 'kg/m^3',
       'custom oil: density', runtime_changeable=True),
    _p('oil.kinematic_viscosity_40c_cst', 100.0, float, 0.0, 1e5, 'cSt',
       'custom oil: kinematic viscosity at 40 degC', runtime_changeable=True),
    _p('oil.kinematic_viscosity_100c_cst', 11.0, float, 0.0, 1e5, 'cSt',
       'custom oil: kinematic viscosity at 100 degC', runtime_changeable=True),
    _p('oil.hths_viscosity_150c_mpa_s', 0.0, float, 0.0, 100.0, 'mPa s',
       'custom oil: HTHS viscosity (150 degC, 10^6 1/s); 0 = a Newtonian single grade',
       low_inclusive=True, runtime_changeable=True),
    # the oil over the film (docs/RHEOLOGY.md)
    Parameter('oil.shear_thinning', True, bool,
              description='Cross shear thinning of an oil with an HTHS viscosity (multigrade)',
              runtime_changeable=True),
    _p('oil.cross_viscosity_ratio', 0.5, float, 0.0, 1.0, '',
       'Cross high-shear limit over the low-shear viscosity, mu_inf / mu_0',
       low_inclusive=True, high_inclusive=False, runtime_changeable=True),
    _p('oil.cross_exponent', 2.0 / 3.0, float, 0.2, 2.0, '', 'Cross exponent m',
       low_inclusive=True, runtime_changeable=True),
    _p('oil.cross_temperature_shift', 1.0, float, 0.0, 2.0, '',
       's in gamma_c(T) = gamma_c(150 degC) (mu_0(150 degC) / mu_0(T))^s',
       low_inclusive=True, runtime_changeable=True),
    _p('oil.pressure_viscosity_coefficient_1_pa', 0.0, float, 0.0, 1e-7, '1/Pa',
       'Roelands pressure-viscosity coefficient alpha; 0 = off', low_inclusive=True,
       runtime_changeable=True),
    # thermal
    _p('thermal.liner_temperature_tdc_c', 120.0, float, -40.0, 400.0, 'degC',
       'Woschni liner temperature at the TDC position', low_inclusive=True),
    _p('thermal.liner_temperature_bdc_c', 92.0, float, -40.0, 400.0, 'degC',
       'Woschni liner temperature at the BDC position', low_inclusive=True),
    # contact
    Parameter('contact.model', 'zhu_cheng', str,
              choices=('zhu_cheng', 'general', 'greenwood_tripp'),
              description='contact: waviness (Zhu-Cheng fit or the general correlation) or '
              'rough-surface asperities (Greenwood-Tripp)'),
    _p('contact.wave_height_m', 3.5e-6, float, 0.0, 1e-4, 'm', 'waviness height Omega'),
    _p('contact.wave_length_m', 1.0e-3, float, 0.0, 0.1, 'm',
       'waviness wave length L_w (general correlation)'),
    _p('contact.composite_modulus_pa', 1.0e11, float, 0.0, 1e13, 'Pa',
       "composite modulus E' of skirt and bore (general correlation)"),
    _p('contact.roughness_m', 0.5e-6, float, 0.0, 1e-5, 'm',
       'composite rms roughness sigma of skirt and bore (Greenwood-Tripp, Patir-Cheng)'),
    _p('contact.asperity_radius_m', 5.0e-4, float, 0.0, 0.1, 'm',
       'asperity radius beta (Greenwood-Tripp)'),
    _p('contact.asperity_density_m2', 1.6e8, float, 0.0, 1e14, '1/m^2',
       'asperity density eta (Greenwood-Tripp)'),
    _p('contact.reduced_modulus_pa', 4.7e10, float, 0.0, 1e12, 'Pa',
       'Hertz reduced modulus E* = [(1-nu1^2)/E1 + (1-nu2^2)/E2]^-1 (Greenwood-Tripp)'),
    Parameter('contact.f52', 'exact', str, choices=('exact', 'fit'),
              description='Greenwood-Tripp F_5/2: closed form (exact) or the published fit '
              '4.4086e-5 (4 - lambda)^6.804'),
    _p('contact.boundary_friction_coefficient', 0.15, float, 0.0, 1.0, '',
       'boundary friction coefficient C_f', low_inclusive=True, runtime_changeable=True),
    # the Reynolds equation of the film (docs/RHEOLOGY.md, Patir-Cheng flow factors)
    Parameter('reynolds.flow_factors', 'none', str, choices=('none', 'patir_cheng'),
              description='average Reynolds equation of rough surfaces: none (smooth) or the '
              'Patir-Cheng pressure and shear flow factors of H = h / contact.roughness_m'),
    _p('reynolds.surface_pattern_gamma', 1.0, float, 1.0 / 9.0, 9.0, '',
       'Peklenik surface pattern gamma: correlation length along the sliding direction over '
       'across it (< 1 transverse ridges, 1 isotropic, > 1 longitudinal; patir_cheng)',
       low_inclusive=True),
    _p('reynolds.skirt_roughness_variance_ratio', 0.5, float, 0.0, 1.0, '',
       "the skirt's share of the roughness variance, (sigma_skirt / sigma)^2; 0.5 = equally "
       'rough surfaces, no shear flow (patir_cheng)', low_inclusive=True),
    # grid
    _p('grid.n_circumferential', 8, int, 4, 200, '', 'nodes per land in theta',
       low_inclusive=True),
    _p('grid.n_axial', 30, int, 4, 400, '', 'nodes along the skirt', low_inclusive=True),
    # solver
    _p('solver.step_deg', 5.0, float, 0.0, 30.0, 'deg',
       'crank step of the published cadence; must divide 720'),
    Parameter('solver.superposition_steps', True, bool,
              description='take a small Newton step from the superposed fields, without '
              'solving the lands again, when they keep the cavitated sets and already settle '
              'the balance to eccentricity_tolerance (false: every accepted step is an exact '
              'land solve)'),
    _p('solver.substeps', 1, int, 1, 100, '', 'solver sub-steps inside one step',
       low_inclusive=True),
    _p('solver.firing_substeps', 3, int, 1, 100, '',
       'sub-steps inside one step in the firing window (contact and fast secondary motion)',
       low_inclusive=True),
    _p('solver.firing_window_deg', [350.0, 450.0], list, unit='deg',
       description='crank-angle window [start, end] of the firing sub-steps; [] = none'),
    _p('solver.time_error_tolerance', 0.0, float, 0.0, 1.0, '',
       'estimated local error of e per step, relative to the clearance, above which the '
       'step is redone with twice the sub-steps (0 = off; experimental)',
       low_inclusive=True),
    _p('solver.max_iterations', 30, int, 1, 10000, '', 'coupled iterations per step',
       low_inclusive=True),
    _p('solver.pressure_tolerance', 1.0e-4, float, 0.0, 1.0, '',
       'superposition steps: a superposed complementarity violation below 10x this '
       '(relative to the peak pressure) is projected instead of re-solved; exact land '
       'solves meet complementarity exactly', high_inclusive=False),
    _p('solver.eccentricity_tolerance', 1.0e-4, float, 0.0, 1.0, '',
       'convergence: a Newton step that moves e_t, e_b (and the deformation) by less than '
       'this times the radial clearance ends the iteration', high_inclusive=False),
    _p('solver.periodic_tolerance', 1.0e-3, float, 0.0, 1.0, '',
       'cycle-to-cycle change of e relative to c that counts as periodic',
       high_inclusive=False),
    _p('solver.max_cycles', 12, int, 1, 1000, '', 'cycles run at most by --until-periodic',
       low_inclusive=True),
    # elastic
    Parameter('elastic.enabled', True, bool,
              description="elastic skirt on (the paper's model) or off (rigid, --rigid)"),
    _p('elastic.youngs_modulus_pa', 7.0e10, float, 0.0, 1e13, 'Pa', 'skirt Young modulus'),
    _p('elastic.poisson_ratio', 0.33, float, 0.0, 0.5, '', 'skirt Poisson ratio',
       low_inclusive=True, high_inclusive=False),
    _p('elastic.wall_thickness_m', 0.004, float, 0.0, 0.1, 'm', 'skirt wall thickness'),
    Parameter('elastic.matrix_path', '', str,
              description='compliance matrix file to import (empty = compute by FE)'),
    _p('elastic.rank', 0, int, 0, 10000, '', 'low-rank compliance rank (0 = dense)',
       low_inclusive=True),
    Parameter('elastic.cache_dir', '', str,
              description='cache directory of computed compliance matrices (empty = none)'),
    _p('elastic.modal_error', 1.0e-2, float, 0.0, 1.0, '',
       'eigenmodes of a dense compliance kept in the step: the fewest with '
       'lambda_(r+1) <= modal_error lambda_1 (the 2-norm error bound, docs/ELASTIC.md)',
       high_inclusive=False),
    _p('elastic.load_modes', 16, int, 0, 10000, '',
       'elastic unknowns of the step: N > 0 = the N leading POD modes of the loads of '
       'periodic cycles run with the eigenmodes (Galerkin compliance, docs/ELASTIC.md); '
       '0 = the eigenmodes of modal_error', low_inclusive=True),
    _p('elastic.load_basis_speeds_rpm', [1000.0, 3000.0, 6000.0], list, 0.0, 20000.0, 'rpm',
       'engine speeds whose periodic cycles train the load basis together, the speed range '
       "of a bench ([] = the training case's engine.speed_rpm alone)"),
    Parameter('elastic.load_basis_case', 'reference', str, choices=('reference', 'configured'),
              description='the case the load basis is trained on: reference = this design '
              "under the defaults' oil, liner temperatures, cylinder pressure and C_f, and "
              "the paper's three oils at the defaults' speed (one basis for every operating "
              'point of a design); configured = this configuration'),
)

PARAMETER_BY_KEY = {p.key: p for p in PARAMETERS}
DEFAULTS = {p.key: p.default for p in PARAMETERS}


def _in_range(param, value):
    """Tell whether a number lies in param's range (low, high and their inclusiveness)."""
    low_ok = param.low is None or value > param.low or (
        param.low_inclusive and value == param.low)
    high_ok = param.high is None or value < param.high or (
        param.high_inclusive and value == param.high)
    return low_ok and high_ok


def check_value(param, value):
    """Return value typed as param.value_type, or raise ConfigError naming the key and range."""
    head = f'{param.key} = {value!r}: must be'
    rng = param.range_text()
    if param.value_type is bool:
        if not isinstance(value, bool):
            raise ConfigError(f'{head} true or false')
        return value
    if param.value_type is str:
        if not isinstance(value, str):
            raise ConfigError(f'{head} a string' + (f', {rng}' if rng else ''))
        if param.choices and value not in param.choices:
            raise ConfigError(f'{head} {rng}')
        return value
    if param.value_type is list:
        if not isinstance(value, (list, tuple)) or not all(
                isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
                for v in value):
            raise ConfigError(f'{head} a list of finite numbers' + (f' [{param.unit}]'
                                                                    if param.unit else ''))
        if not all(_in_range(param, v) for v in value):
            raise ConfigError(f'{param.key} = {value!r}: each value must be in {rng}')
        return tuple(float(v) for v in value)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        kind = 'an integer' if param.value_type is int else 'a number'
        raise ConfigError(f'{head} {kind} in {rng}')
    if not math.isfinite(value):
        raise ConfigError(f'{head} a finite number in {rng}')
    if param.value_type is int:
        if value != int(value):
            raise ConfigError(f'{head} an integer in {rng}')
        value = int(value)
    else:
        value = float(value)
    if not _in_range(param, value):
        kind = 'an integer in' if param.value_type is int else 'in'
        raise ConfigError(f'{head} {kind} {rng}')
    return value


def _refuse_unknown(keys, known):
    for key in keys:
        if key not in known:
            close = difflib.get_close_matches(key, known, n=1, cutoff=0.6)
            hint = f'; did you mean {close[0]!r}?' if close else ''
            raise ConfigError(f'unknown configuration key {key!r}{hint}')


def oil_name_parameter(oils=None):
    """Return the oil.name Parameter whose choices are the names of oils, plus custom."""
    names = tuple(PAPER_OILS if oils is None else oils) + ('custom',)
    return replace(PARAMETER_BY_KEY['oil.name'], choices=names)


def validated_values(flat, prefix='', oils=None):
    """Return {key: typed value} of every key under prefix, defaults filled in, range-checked."""
    known = [p.key for p in PARAMETERS if p.key.startswith(prefix)]
    _refuse_unknown([k for k in flat if k.startswith(prefix)], known)
    params = {**PARAMETER_BY_KEY, 'oil.name': oil_name_parameter(oils)}
    return {k: check_value(params[k], flat.get(k, DEFAULTS[k])) for k in known}


def _section(values, prefix):
    """Return the values under prefix, keyed by the remaining (undotted) field name."""
    n = len(prefix) + 1
    return {k[n:]: v for k, v in values.items()
            if k.startswith(prefix + '.') and '.' not in k[n:]}


@dataclass(frozen=True)
class EngineConfig:
    """Engine geometry and speed (engine.*)."""

    bore_m: float
    crank_radius_m: float
    conrod_length_m: float
    pin_offset_m: float
    cg_offset_m: float
    compression_ratio: float
    crankcase_pressure_pa: float
    speed_rpm: float

    @property
    def stroke_m(self):
        """Stroke S = 2 r."""
        return 2.0 * self.crank_radius_m

    @property
    def radius_m(self):
        """Bore radius R = D / 2."""
        return 0.5 * self.bore_m

    @property
    def piston_area_m2(self):
        """Piston crown area pi R^2."""
        return math.pi * self.radius_m ** 2

    @property
    def displacement_m3(self):
        """Swept volume V_d = pi R^2 S."""
        return self.piston_area_m2 * self.stroke_m

    @classmethod
    def from_flat(cls, flat):
        """Validate the engine.* keys of flat (other prefixes are ignored)."""
        cfg = cls(**_section(validated_values(flat, 'engine.'), 'engine'))
        if cfg.conrod_length_m <= cfg.crank_radius_m + abs(cfg.pin_offset_m):
            raise ConfigError(
                f'engine.conrod_length_m = {cfg.conrod_length_m!r}: must be > '
                f'engine.crank_radius_m + |engine.pin_offset_m| = '
                f'{cfg.crank_radius_m + abs(cfg.pin_offset_m):g} m (else the crank locks)')
        return cfg


@dataclass(frozen=True)
class PressureModelConfig:
    """Single-zone cylinder pressure with Wiebe heat release (pressure_model.*)."""

    intake_pressure_pa: float
    exhaust_pressure_pa: float
    intake_temperature_k: float
    polytropic_index: float
    combustion_start_deg: float
    combustion_duration_deg: float
    wiebe_a: float
    wiebe_m: float
    heat_release_j: float

    @classmethod
    def from_flat(cls, flat):
        """Validate the pressure_model.* keys of flat (other prefixes are ignored)."""
        return cls(**_section(validated_values(flat, 'pressure_model.'), 'pressure_model'))


@dataclass(frozen=True)
class ProfileConfig:
    """Axial skirt profile q(y) (piston.profile.*); names match geometry.axial_profile_m."""

    kind: str
    min_position_frac: float
    rise_m: float
    table_axial_position_m: tuple
    table_profile_m: tuple


@dataclass(frozen=True)
class PistonConfig:
    """Piston and skirt (piston.*), with its profile."""

    skirt_length_m: float
    skirt_angle_deg: float
    radial_clearance_m: float
    pin_to_skirt_top_m: float
    cg_to_skirt_top_m: float
    mass_kg: float
    pin_mass_kg: float
    rotary_inertia_kg_m2: float
    profile: ProfileConfig


@dataclass(frozen=True)
class OilConfig:
    """The oil (oil.*) as configured, and what it resolves to (film: a rheology.FilmOil)."""

    name: str
    density_kg_m3: float
    kinematic_viscosity_40c_cst: float
    kinematic_viscosity_100c_cst: float
    hths_viscosity_150c_mpa_s: float
    shear_thinning: bool
    cross_viscosity_ratio: float
    cross_exponent: float
    cross_temperature_shift: float
    pressure_viscosity_coefficient_1_pa: float
    film: FilmOil

    @property
    def vogel(self):
        """Return the low-shear VogelOil (film.vogel)."""
        return self.film.vogel


@dataclass(frozen=True)
class ThermalConfig:
    """Woschni liner temperatures (thermal.*)."""

    liner_temperature_tdc_c: float
    liner_temperature_bdc_c: float


@dataclass(frozen=True)
class ContactConfig:
    """Waviness contact and boundary friction (contact.*)."""

    model: str
    wave_height_m: float
    wave_length_m: float
    composite_modulus_pa: float
    roughness_m: float
    asperity_radius_m: float
    asperity_density_m2: float
    reduced_modulus_pa: float
    f52: str
    boundary_friction_coefficient: float


@dataclass(frozen=True)
class ReynoldsConfig:
    """The film's Reynolds equation: smooth or with flow factors (reynolds.*)."""

    flow_factors: str
    surface_pattern_gamma: float
    skirt_roughness_variance_ratio: float


@dataclass(frozen=True)
class GridConfig:
    """Skirt grid sizes (grid.*)."""

    n_circumferential: int
    n_axial: int


@dataclass(frozen=True)
class SolverConfig:
    """Stepper cadence and convergence (solver.*)."""

    step_deg: float
    superposition_steps: bool
    substeps: int
    firing_substeps: int
    firing_window_deg: tuple
    time_error_tolerance: float
    max_iterations: int
    pressure_tolerance: float
    eccentricity_tolerance: float
    periodic_tolerance: float
    max_cycles: int

    @property
    def steps_per_cycle(self):
        """Whole number of steps in the 720 deg cycle."""
        return int(round(720.0 / self.step_deg))


@dataclass(frozen=True)
class ElasticConfig:
    """Elastic skirt (elastic.*)."""

    enabled: bool
    youngs_modulus_pa: float
    poisson_ratio: float
    wall_thickness_m: float
    matrix_path: str
    rank: int
    cache_dir: str
    modal_error: float
    load_modes: int
    load_basis_speeds_rpm: tuple
    load_basis_case: str


def resolve_oil(values, oils=None):
    """
    Return the rheology.FilmOil of values: oil.name's Vogel oil (or the custom datasheet's).

    Its rheology over the film: Cross fitted to the oil's HTHS viscosity (the custom
    key, or the table entry's hths_viscosity_150c_mpa_s) if it has one and
    oil.shear_thinning is on, else Newtonian; Roelands with oil.pressure_viscosity_*.
    """
    oils = PAPER_OILS if oils is None else oils
    name = values['oil.name']
    if name == 'custom':
        try:
            vogel = VogelOil.from_datasheet(values['oil.density_kg_m3'],
                                            values['oil.kinematic_viscosity_40c_cst'],
                                            values['oil.kinematic_viscosity_100c_cst'])
        except ValueError as err:
            raise ConfigError(f'oil.kinematic_viscosity_40c_cst / oil.kinematic_viscosity_'
                              f'100c_cst: {err}') from None
        hths, where = values['oil.hths_viscosity_150c_mpa_s'], 'oil.hths_viscosity_150c_mpa_s'
    else:
        try:
            vogel = VogelOil.from_table(oils[name])
            hths = float(oils[name].get('hths_viscosity_150c_mpa_s', 0.0))
        except (AttributeError, KeyError, TypeError, ValueError) as err:
            raise ConfigError(f'oil.name = {name!r}: bad oils table entry ({err})') from None
        where = f'oil {name!r}: hths_viscosity_150c_mpa_s'
    alpha = values['oil.pressure_viscosity_coefficient_1_pa']
    if not (hths > 0.0 and values['oil.shear_thinning']):
        return FilmOil(vogel, newtonian_rheology(alpha))
    try:
        film = cross_rheology(vogel, hths, values['oil.cross_viscosity_ratio'],
                              values['oil.cross_exponent'],
                              values['oil.cross_temperature_shift'], alpha)
    except ValueError as err:
        raise ConfigError(f'{where} = {hths:g}: {err} (or lower oil.cross_viscosity_ratio, or '
                          'set oil.shear_thinning false)') from None
    return FilmOil(vogel, film)


def _check_cross_keys(values):
    """Refuse combinations of valid values that are invalid together."""
    window = values['solver.firing_window_deg']
    if len(window) not in (0, 2) or (len(window) == 2 and not (
            0.0 <= window[0] < window[1] <= 720.0)):
        raise ConfigError(f'solver.firing_window_deg = {list(window)!r}: must be [] or '
                          '[start, end] with 0 <= start < end <= 720 deg')
    step = values['solver.step_deg']
    n = 720.0 / step
    if abs(n - round(n)) > 1e-9 * n:
        raise ConfigError(f'solver.step_deg = {step!r}: must divide 720 into a whole number '
                          f'of steps, in (0, 30] deg (e.g. 5, 2.5, 1)')
    speeds = values['elastic.load_basis_speeds_rpm']
    load_modes = values['elastic.load_modes']
    # The reference case trains on the oils of REFERENCE_OILS other than its own
    # (load_basis.training_cases), at one speed each.
    extra_oils = sum(name != DEFAULTS['oil.name'] for name in REFERENCE_OILS) \
        if values['elastic.load_basis_case'] == 'reference' else 0
    n_samples = round(n) * (max(1, len(speeds)) + extra_oils)
    if load_modes > n_samples:
        raise ConfigError(f'elastic.load_modes = {load_modes}: must be in '
                          f'[0, {n_samples}], at most the steps of the cycles it is trained '
                          'on (720 / solver.step_deg per speed of elastic.load_basis_speeds_rpm, '
                          'and per extra oil of the reference case)')
    if values['piston.profile.kind'] == 'table':
        ys = values['piston.profile.table_axial_position_m']
        qs = values['piston.profile.table_profile_m']
        if len(ys) < 2 or len(ys) != len(qs):
            raise ConfigError(
                f'piston.profile.table_axial_position_m / table_profile_m: need two lists of '
                f'the same length >= 2 when kind = table, got {len(ys)} and {len(qs)} values')
        if any(b <= a for a, b in zip(ys, ys[1:])):
            raise ConfigError(f'piston.profile.table_axial_position_m = {list(ys)!r}: must be '
                              'strictly increasing [m]')


@dataclass(frozen=True)
class SimConfig:
    """The whole validated configuration, one dataclass per key prefix."""

    engine: EngineConfig
    pressure_model: PressureModelConfig
    piston: PistonConfig
    oil: OilConfig
    thermal: ThermalConfig
    contact: ContactConfig
    reynolds: ReynoldsConfig
    grid: GridConfig
    solver: SolverConfig
    elastic: ElasticConfig

    @classmethod
    def from_flat(cls, flat, oils=None):
        """
        Validate a flat {dotted key: value} dict; missing keys take their defaults.

        oils maps oil names to Vogel entries (config/oils.yaml); None = the paper's Table 1.
        """
        _refuse_unknown(flat, list(PARAMETER_BY_KEY))
        values = validated_values(flat, oils=oils)
        _check_cross_keys(values)
        profile = ProfileConfig(**_section(values, 'piston.profile'))
        oil = _section(values, 'oil')
        return cls(
            engine=EngineConfig.from_flat(values),
            pressure_model=PressureModelConfig.from_flat(values),
            piston=PistonConfig(profile=profile, **_section(values, 'piston')),
            oil=OilConfig(film=resolve_oil(values, oils), **oil),
            thermal=ThermalConfig(**_section(values, 'thermal')),
            contact=ContactConfig(**_section(values, 'contact')),
            reynolds=ReynoldsConfig(**_section(values, 'reynolds')),
            grid=GridConfig(**_section(values, 'grid')),
            solver=SolverConfig(**_section(values, 'solver')),
            elastic=ElasticConfig(**_section(values, 'elastic')),
        )

    def to_flat(self):
        """Return the flat {dotted key: value} dict that from_flat turns back into self."""
        flat = {}
        for param in PARAMETERS:
            obj = self
            for part in param.key.split('.'):
                obj = getattr(obj, part)
            flat[param.key] = list(obj) if param.value_type is list else obj
        return flat

    def updated(self, changes, oils=None):
        """Return a new SimConfig with some keys changed (validated like from_flat)."""
        return SimConfig.from_flat({**self.to_flat(), **changes}, oils)
