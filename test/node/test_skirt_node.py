"""
skirt_node across processes: steps, stamps, cycles, values, parameters and bad input.

Every test runs the real node (and, for the live run, the real virtual_engine) as
subprocesses on an isolated ROS domain with localhost discovery, on a small grid.
"""

import math
import os
from pathlib import Path
import re
import subprocess
import sys
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
import numpy as np
import pytest
from rcl_interfaces.msg import ParameterType
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import FluidPressure
from skirt_msgs.msg import CrankAngle, CrankPressureBlock, CycleSummary, FilmField, SkirtState

from skirt_ros import node_status
from skirt_ros.core.config import resolve_oil, validated_values
from skirt_ros.core.pressure_model import CylinderPressureModel
from skirt_ros.core.results import STATE_SCALAR_NAMES
from skirt_ros.core.simulation import Simulation
from skirt_ros.io import mcap_read
from skirt_ros.io.config_file import load_oils, load_sim_config
from skirt_ros.io.messages import cycle_msg_to_summary, state_msg_to_dict, time_from_ns
from skirt_ros.io.messages import time_to_ns
from skirt_ros.processes import stop_process as stop
from skirt_ros.spun_node import SpunNode

REPO = Path(__file__).resolve().parents[2]
CONFIG = str(REPO / 'config' / 'skirt.yaml')
GRID = ('grid.n_axial:=12', 'grid.n_circumferential:=8')
RPM = 1000.0
NS_PER_DEG = 1e9 / (6.0 * RPM)
STEP_NS = 5.0 * NS_PER_DEG
OUT_QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
IN_QOS = QoSProfile(depth=5000, reliability=ReliabilityPolicy.BEST_EFFORT)


def ros_cmd(module, *params):
    cmd = [sys.executable, '-m', module, '--ros-args', '--params-file', CONFIG]
    for p in params:
        cmd += ['-p', p]
    return cmd


# When the latest node process was started: a status heard before it is an older node's.
STARTED = {'at': 0.0}


def start(module, log_path, *params):
    """Start a node process; its output goes to log_path."""
    log = open(log_path, 'w')
    STARTED['at'] = time.monotonic()
    return subprocess.Popen(ros_cmd(module, *params), env=os.environ.copy(), stdout=log,
                            stderr=subprocess.STDOUT, text=True)


def run_engine(*params):
    """Run the virtual engine to its end; it starts once the node hears it, the probe listens."""
    engine = subprocess.run(
        ros_cmd('skirt_ros.virtual_engine', *params, 'wait_for_subscribers:=2',
                'wait_for_node:=true'),
        env=os.environ.copy(), capture_output=True, text=True, timeout=60)
    assert engine.returncode == 0, engine.stderr


def sim_config(*params):
    return load_sim_config(CONFIG, [p.replace(':=', '=') for p in params])


class Probe(SpunNode):
    """A test node: records the node's outputs and /engine/crank_angle; publishes inputs."""

    def __init__(self, context):
        super().__init__(context, 'probe')
        self.states, self.films, self.cycles, self.crank, self.diags = [], [], [], [], []
        sub = self.node.create_subscription
        sub(SkirtState, '/skirt/state', self.states.append, OUT_QOS)
        sub(FilmField, '/skirt/film', self.films.append, OUT_QOS)
        sub(CycleSummary, '/skirt/cycle', self.cycles.append, OUT_QOS)
        sub(CrankAngle, '/engine/crank_angle', self.crank.append, IN_QOS)
        # subscribed to both inputs, so the engine's wait_for_subscribers:=2 waits for the probe
        sub(FluidPressure, '/engine/cylinder_pressure', lambda msg: None, IN_QOS)
        sub(CrankPressureBlock, '/engine/crank_pressure_block', lambda msg: None, IN_QOS)
        sub(DiagnosticArray, '/diagnostics', self.diags.append, 10)
        self.status = (0.0, None)   # (when heard, the node's latest skirt/status)
        sub(DiagnosticStatus, node_status.STATUS_TOPIC,
            lambda msg: setattr(self, 'status', (time.monotonic(), msg)), node_status.STATUS_QOS)
        self.crank_pub = self.node.create_publisher(CrankAngle, '/engine/crank_angle', OUT_QOS)
        self.pressure_pub = self.node.create_publisher(
            FluidPressure, '/engine/cylinder_pressure', OUT_QOS)
        self.block_pub = self.node.create_publisher(
            CrankPressureBlock, '/engine/crank_pressure_block', OUT_QOS)

    def wait_for_node_inputs(self, proc, timeout_s=120.0):
        """
        Wait until the node started last hears the probe's inputs, both ways matched.

        The probe's writers matching the node's readers (the probe's own subscriptions
        count too) is not enough: DDS drops best-effort samples a reader has not matched
        yet, which came tens of ms to over 0.5 s later under a full machine (a CI run lost
        every input). The node says when its readers match, on skirt/status
        (node_status), as the virtual engine waits for it. The bound is generous: the
        node subscribes after loading its kernels, 7 s here idle and over 20 s loaded.
        """
        pubs = (self.crank_pub, self.pressure_pub, self.block_pub)

        def heard():
            when, status = self.status
            return (all(p.get_subscription_count() >= 2 for p in pubs)
                    and when > STARTED['at'] and node_status.inputs_matched(
                        status, {p.topic_name: self.node.count_publishers(p.topic_name)
                                 for p in pubs}))
        assert self.wait(heard, timeout_s, proc)

    def diagnostics(self):
        """Key/values of the latest /diagnostics, by status name."""
        out = {}
        for status in self.diags[-1].status:
            out[status.name] = {kv.key: kv.value for kv in status.values}
        return out

    def publish_crank(self, stamp_ns, angle_deg, speed_rpm=RPM):
        msg = CrankAngle(angle_deg=angle_deg, speed_rpm=speed_rpm)
        msg.header.stamp = time_from_ns(stamp_ns)
        self.crank_pub.publish(msg)

    def publish_pressure(self, stamp_ns, pressure_pa):
        msg = FluidPressure(fluid_pressure=pressure_pa)
        msg.header.stamp = time_from_ns(stamp_ns)
        self.pressure_pub.publish(msg)


@pytest.fixture(scope='module', autouse=True)
def compliance_cached():
    """
    Build the default (elastic) model of GRID once: its FE compliance and load basis cached.

    The node then reads both from the cache (elastic.cache_dir empty: the user cache)
    instead of solving the FE model and training the basis while the probe waits for it
    to subscribe.
    """
    sim = Simulation.from_config(sim_config(*GRID))
    assert sim.compliance.eigenvectors.shape == (12 * 16, 16)


@pytest.fixture(scope='module')
def probe(ros_domain_id):
    import rclpy
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=ros_domain_id)
    p = Probe(context)
    yield p
    p.close()
    context.try_shutdown()


def offline_states(config, states, changes=()):
    """
    Step a fresh Simulation with each published state's inputs; changes: {index: fn}.

    It is built as `skirt sim` and the study build it (Simulation.from_config), so
    equal outputs show that the node solves the same model, elastic skirt included.
    """
    sim = Simulation.from_config(config)
    out, summaries = [], []
    for i, s in enumerate(states):
        for fn in dict(changes).get(i, ()):
            fn(sim)
        out.append(sim.step(s.crank_angle_deg, s.cylinder_pressure_pa, s.speed_rpm))
        summary = sim.pop_cycle_summary()
        if summary is not None:
            summaries.append(summary)
    return out, summaries


def assert_states_equal(published, offline):
    for msg, result in zip(published, offline):
        got = state_msg_to_dict(msg)
        for name in STATE_SCALAR_NAMES:
            if name == 'solver_time_s':
                continue
            assert got[name] == pytest.approx(getattr(result, name), rel=1e-9, abs=1e-300), \
                f'{name} at {msg.crank_angle_deg} deg'


# -- one live cycle from the virtual engine -----------------------------------------------

@pytest.fixture(scope='module')
def live(probe, tmp_path_factory):
    """One cycle of the virtual engine at 1 deg resolution through the node."""
    out = tmp_path_factory.mktemp('live')
    mcap_path = out / 'live.mcap'
    params = GRID + ('film_every_n_steps:=4', f'mcap_path:={mcap_path}', 'rerun:=save',
                     f'rerun_target:={out / "live.rrd"}')
    node = start('skirt_ros.skirt_node', out / 'node.log', *params)
    try:
        probe.wait_for_node_inputs(node)
        run_engine('cycles:=1', 'rate_factor:=0.1')
        assert probe.wait(lambda: len(probe.states) >= 145 and probe.cycles, 120, node), \
            f'{len(probe.states)} states'
        n_diag = len(probe.diags)
        assert probe.wait(lambda: len(probe.diags) >= n_diag + 2, 10, node)
        diag = probe.diagnostics()
    finally:
        rc = stop(node)
    return {'rc': rc, 'diag': diag, 'mcap': mcap_path, 'rrd': out / 'live.rrd',
            'log': (out / 'node.log').read_text(),
            'states': list(probe.states), 'films': list(probe.films),
            'cycles': list(probe.cycles), 'crank': list(probe.crank), 'params': params}


def test_144_steps_per_cycle_at_multiples_of_5_deg_with_cycle_numbers(live):
    states = live['states']
    assert len(states) == 145
    assert [s.crank_angle_deg for s in states] == [5.0 * k for k in range(144)] + [0.0]
    assert [s.cycle for s in states] == [0] * 144 + [1]
    assert [c.cycle for c in live['cycles']] == [0]


def test_stamps_are_the_crank_step_stamps(live):
    # the probe may miss a few best-effort samples itself: compare those it has
    by_angle = {m.angle_deg: time_to_ns(m.header.stamp) for m in live['crank'] if m.cycle == 0}
    assert len(by_angle) > 600
    t0 = {stamp - round(angle * NS_PER_DEG) for angle, stamp in by_angle.items()}
    assert max(t0) - min(t0) <= 1  # the engine's stamps: t0 + k * 1 deg at 1000 rpm
    stamps = np.array([time_to_ns(s.header.stamp) for s in live['states']])
    np.testing.assert_allclose(stamps - min(t0), np.arange(145) * STEP_NS, atol=1.5)
    matched = [s for s in live['states'][:144] if s.crank_angle_deg in by_angle]
    assert len(matched) > 100
    for s in matched:  # a step on a sample carries that sample's stamp exactly
        assert time_to_ns(s.header.stamp) == by_angle[s.crank_angle_deg]
    assert time_to_ns(live['cycles'][0].header.stamp) == stamps[-1]


def test_published_values_equal_the_offline_simulation(live):
    config = sim_config(*GRID)
    model = CylinderPressureModel(config.engine, config.pressure_model)
    states = live['states']
    angles = np.array([s.crank_angle_deg for s in states])
    np.testing.assert_allclose([s.cylinder_pressure_pa for s in states],
                               model.pressure_pa(angles), rtol=1e-12)
    assert {s.speed_rpm for s in states} == {RPM}
    offline, summaries = offline_states(config, states)
    assert_states_equal(states, offline)
    got = cycle_msg_to_summary(live['cycles'][0])
    for name, value in vars(summaries[0]).items():
        if isinstance(value, float) and math.isnan(value):
            assert math.isnan(getattr(got, name))
        else:
            assert getattr(got, name) == pytest.approx(value, rel=1e-9), name


def test_film_every_n_steps(live):
    films = live['films']
    assert [f.crank_angle_deg for f in films] == [20.0 * k for k in range(36)] + [0.0]
    assert {(f.n_axial, f.n_circumferential) for f in films} == {(12, 16)}
    assert len(films[0].film_thickness_m) == 12 * 16


def test_default_node_publishes_the_elastic_deformation_of_the_offline_model(live):
    """With the defaults (elastic skirt on) the node's films deform, as offline they do."""
    config = sim_config(*GRID)
    assert config.elastic.enabled
    offline, _ = offline_states(config, live['states'])
    by_angle = {(r.cycle, r.crank_angle_deg): r for r in offline}
    peak = 0.0
    for film in live['films']:
        want = by_angle[(film.cycle, film.crank_angle_deg)].elastic_deformation_m
        got = np.asarray(film.elastic_deformation_m, dtype=np.float64).reshape(want.shape)
        # float32 on the wire
        np.testing.assert_allclose(got, want, rtol=1e-6, atol=1e-12)
        peak = max(peak, float(np.max(np.abs(want))))
    assert peak > 1e-6  # micrometres near firing TDC: the skirt does give way


def _rrd_crank_angles(path, entity):
    """Crank-angle timeline values [deg] of every row an .rrd holds for entity, in order."""
    from rerun.chunk import RrdReader
    values = []
    for chunk in RrdReader(str(path)).stream():
        if chunk.entity_path == entity and not chunk.is_static:
            values += chunk.to_record_batch().column('crank_angle').cast('int64').to_pylist()
    return sorted(values)


def test_rerun_recording_thins_the_film_fields_like_the_film_topic(live):
    """film_every_n_steps thins Rerun's film images as it thins /skirt/film; scalars stay."""
    assert _rrd_crank_angles(live['rrd'], '/state/moft_m') == [5 * k for k in range(145)]
    films = [round(f.cycle * 720 + f.crank_angle_deg) for f in live['films']]
    assert len(films) == 37
    assert _rrd_crank_angles(live['rrd'], '/film/hydrodynamic_pressure_mpa/image') == films


def test_no_input_lost_and_diagnostics(live):
    diag = live['diag']
    inputs = diag['skirt_solver: inputs']
    assert inputs['crank_angle_received'] == '721'
    assert inputs['cylinder_pressure_received'] == '721'
    assert all(v == '0' for k, v in inputs.items() if k.startswith('rejected.'))
    solver = diag['skirt_solver: solver']
    assert solver['steps_solved'] == '145'
    assert solver['steps_dropped'] == '0' and solver['steps_skipped'] == '0'
    assert diag['skirt_solver: warm-up']['cycles_completed'] == '1'
    assert live['rc'] == 0


def test_mcap_log_holds_inputs_and_everything_published(live):
    counts = {}
    for m in mcap_read.read_messages(live['mcap'], None):
        counts[m.topic] = counts.get(m.topic, 0) + 1
    assert counts.pop('/diagnostics') >= 1 and counts.pop('/skirt/status') >= 1
    assert counts == {'/engine/crank_angle': 721, '/engine/cylinder_pressure': 721,
                      '/skirt/state': 145, '/skirt/film': 37, '/skirt/cycle': 1}


# -- parameters at run time -----------------------------------------------------------------

def feed(probe, degrees, pressure=lambda deg: 1e5 + 1e3 * deg, pause_every=10):
    """Publish pressure and crank samples at 1 deg, stamps at 1000 rpm from 1 s."""
    for deg in degrees:
        stamp = 10**9 + round(deg * NS_PER_DEG)
        probe.publish_pressure(stamp, pressure(deg))
        probe.publish_crank(stamp, float(deg % 720))
        if deg % pause_every == 0:
            time.sleep(0.005)


def set_params(client, executor_probe, params):
    future = client.set_parameters(params)
    assert executor_probe.wait(future.done, 10)
    return future.result().results


def test_parameters_changed_at_run_time_or_refused_with_a_reason(probe, tmp_path):
    probe.states.clear()
    node = start('skirt_ros.skirt_node', tmp_path / 'node.log', *GRID)
    try:
        probe.wait_for_node_inputs(node)
        client = AsyncParameterClient(probe.node, 'skirt_solver')
        assert client.wait_for_services(10)
        future = client.describe_parameters(['grid.n_axial', 'contact.boundary_friction_'
                                             'coefficient'])
        assert probe.wait(future.done, 10)
        grid_desc, cf_desc = future.result().descriptors
        assert grid_desc.read_only and grid_desc.type == ParameterType.PARAMETER_INTEGER
        assert 'nodes along the skirt' in grid_desc.description
        assert not cf_desc.read_only
        assert cf_desc.floating_point_range[0].to_value == 1.0

        feed(probe, range(0, 51))
        assert probe.wait(lambda: len(probe.states) >= 11, 60, node)
        results = set_params(client, probe, [Parameter('oil.name', value='SAE-50')])
        assert results[0].successful
        results = set_params(client, probe, [
            Parameter('contact.boundary_friction_coefficient', value=0.3)])
        assert results[0].successful
        refused = {
            'oil.name': 'WD-40',
            'contact.boundary_friction_coefficient': 1.5,
            'grid.n_axial': 10,
            'piston.radial_clearance_m': 3e-5,
        }
        for key, value in refused.items():
            (result,) = set_params(client, probe, [Parameter(key, value=value)])
            assert not result.successful, key
            assert result.reason, key
            if key == 'oil.name':
                assert 'SAE-50' in result.reason and 'WD-40' in result.reason
        future = client.get_parameters(['oil.name', 'contact.boundary_friction_coefficient',
                                        'grid.n_axial'])
        assert probe.wait(future.done, 10)
        assert [v.string_value or v.double_value or v.integer_value
                for v in future.result().values] == ['SAE-50', 0.3, 12]

        feed(probe, range(51, 101))
        assert probe.wait(lambda: len(probe.states) >= 21, 60, node)
    finally:
        stop(node)
    states = probe.states[:21]
    assert [s.crank_angle_deg for s in states] == [5.0 * k for k in range(21)]
    oils = load_oils()
    sae50 = resolve_oil(validated_values({'oil.name': 'SAE-50'}, 'oil.', oils), oils)
    changes = {11: (lambda sim: sim.set_oil(sae50),
                    lambda sim: sim.set_boundary_friction_coefficient(0.3))}
    offline, _ = offline_states(sim_config(*GRID), states, changes)
    assert_states_equal(states, offline)
    # the change did something: SAE-50 is more viscous than SAE-30 at the same angle
    base, _ = offline_states(sim_config(*GRID), states)
    assert states[12].viscosity_pa_s > 1.5 * base[12].viscosity_pa_s


# -- bad input ------------------------------------------------------------------------------

def bad_input_script():
    """
    Yield (kind, deg_for_stamp, value, extra) events; good samples unless noted.

    Stamps follow deg_for_stamp at 1000 rpm; the bad samples are the issue's list.
    """
    for i in range(0, 31):
        yield 'both', i, None, None
    yield 'pressure', 31, None, None
    yield 'crank', 31, math.nan, None                 # non_finite
    yield 'pressure', 32, math.inf, None              # non_finite
    yield 'crank', 32, 32.0, None
    yield 'pressure', 33, -5.0, None                  # negative_pressure
    yield 'crank', 33, 33.0, None
    yield 'pressure', 34, None, None
    yield 'crank', 34, 800.0, None                    # angle_out_of_range
    yield 'pressure', 35, None, None
    yield 'crank', 'zero', 35.0, None                 # zero_stamp
    yield 'both', 36, None, None
    yield 'crank', 20, 37.0, None                     # stamp_out_of_order
    yield 'pressure', 37, None, None
    yield 'crank', 37, 10.0, None                     # angle_backwards
    yield 'both', 38, None, None
    yield 'pressure', 39, None, None
    yield 'crank', 39, 239.0, None                    # angle_jump
    yield 'both', 40, None, None
    for i in range(41, 46):
        yield 'both', i, None, 1e6                    # speed_absurd at the 45 deg step
    for i in range(46, 56):
        yield 'both', i, None, 0.0                    # unknown speed: derived
    for i in range(56, 201):
        yield 'crank', i, None, None                  # pressure missing: timeout
    for i in range(201, 231):
        yield 'both', i, None, None


def pressure_of(deg):
    return 1e5 + 2e3 * deg


def test_bad_input_is_counted_warned_once_and_the_node_keeps_running(probe, tmp_path):
    probe.states.clear()
    probe.diags.clear()
    log = tmp_path / 'node.log'
    mcap_path = tmp_path / 'bad.mcap'
    # The input policy does not depend on the skirt model; the counts below assume a
    # step far shorter than the 20 ms pressure timeout, which the rigid skirt gives
    # (the elastic default's steps near firing come close to it under load).
    node = start('skirt_ros.skirt_node', log, *GRID, 'pressure_timeout_s:=0.02',
                 'warn_throttle_s:=600.0', f'mcap_path:={mcap_path}', 'mcap_log_inputs:=false',
                 'elastic.enabled:=false')
    try:
        probe.wait_for_node_inputs(node)
        for n, (kind, deg, value, speed) in enumerate(bad_input_script()):
            stamp = 0 if deg == 'zero' else 10**9 + round(deg * NS_PER_DEG)
            if kind in ('both', 'pressure'):
                probe.publish_pressure(stamp, pressure_of(deg) if value is None or kind ==
                                       'both' else value)
            if kind in ('both', 'crank'):
                angle = float(deg) if value is None or kind == 'both' else value
                probe.publish_crank(stamp, angle, RPM if speed is None else speed)
            if n % 10 == 0:
                time.sleep(0.005)
        assert probe.wait(lambda: len(probe.states) >= 47, 90, node), len(probe.states)
        n_diag = len(probe.diags)
        assert probe.wait(lambda: len(probe.diags) >= n_diag + 2, 10, node)
        diag = probe.diagnostics()
        assert node.poll() is None
    finally:
        rc = stop(node)
    assert rc == 0
    states = list(probe.states)
    # every step from 0 to 230 deg is there: nothing was stepped across or lost
    assert [s.crank_angle_deg for s in states] == [5.0 * k for k in range(47)]
    rejected = {k[len('rejected.'):]: int(v)
                for k, v in diag['skirt_solver: inputs'].items()
                if k.startswith('rejected.') and v != '0'}
    assert rejected == {'non_finite': 2, 'negative_pressure': 1, 'angle_out_of_range': 1,
                        'zero_stamp': 1, 'stamp_out_of_order': 1, 'angle_backwards': 1,
                        'angle_jump': 1, 'speed_absurd': 1, 'pressure_timeout': 29}
    by_angle = {s.crank_angle_deg: s for s in states}
    assert by_angle[45.0].speed_rpm == RPM                     # last good speed
    assert by_angle[50.0].speed_rpm == pytest.approx(RPM, rel=1e-6)  # derived
    assert by_angle[55.0].speed_rpm == pytest.approx(RPM, rel=1e-6)
    for deg in range(60, 201, 5):                              # last good pressure
        assert by_angle[float(deg)].cylinder_pressure_pa == pressure_of(55)
    for deg in (30, 35, 40, 205, 230):                         # measured pressure
        assert by_angle[float(deg)].cylinder_pressure_pa == pytest.approx(pressure_of(deg))
    text = log.read_text()
    for reason, count in rejected.items():
        assert text.count(f'({reason}:') == 1, reason          # throttled: one warning each
    logged = list(mcap_read.read_messages(mcap_path, ['/skirt/state']))
    assert len(logged) == len(states)


# -- gaps, restarts, stale and implausible input (issue 16) --------------------------------

def stamp_of(deg):
    return 10**9 + round(deg * NS_PER_DEG)


def gap_script():
    """
    Yield (stamp_ns, crank angle or None, pressure or None) of the issue's faults.

    Pressure follows pressure_of(deg) unless noted; angles are deg % 720.
    """
    for d in range(0, 201):
        p = {100: 1e9, 101: 1e8}.get(d, pressure_of(d))    # pressure_too_high
        yield stamp_of(d), d, p
    for d in range(201, 211):                               # 1 s backwards, 10 samples
        yield stamp_of(d) - 10**9, d, pressure_of(d)
    for d in range(211, 401):
        yield stamp_of(d), d, pressure_of(d)
    for d in range(701, 901):                               # 300 deg (50 ms) without samples
        yield stamp_of(d), d, pressure_of(d)
    for d in range(901, 1101):                              # pressure stops: stale
        yield stamp_of(d), d, None
    for d in range(1101, 1301):
        yield stamp_of(d), d, pressure_of(d)
    restart = stamp_of(1300) + 5 * 10**9                    # a new engine 5 s later, 49 deg on
    for d in range(1349, 1501):
        yield restart + round((d - 1349) * NS_PER_DEG), d, pressure_of(1300)


def test_gaps_restarts_stale_and_implausible_pressure(probe, tmp_path):
    probe.states.clear()
    probe.diags.clear()
    node = start('skirt_ros.skirt_node', tmp_path / 'node.log', *GRID,
                 'pressure_timeout_s:=0.02', 'step_queue_size:=100000')
    try:
        probe.wait_for_node_inputs(node)
        for n, (stamp, deg, p) in enumerate(gap_script()):
            if p is not None:
                probe.publish_pressure(stamp, p)
            probe.publish_crank(stamp, float(deg % 720))
            if n % 10 == 0:
                time.sleep(0.005)
        n_expected = 81 + 40 + 40 + 40 + 31
        assert probe.wait(lambda: len(probe.states) >= n_expected, 90, node), \
            len(probe.states)
        n_diag = len(probe.diags)
        assert probe.wait(lambda: len(probe.diags) >= n_diag + 2, 10, node)
        diag = probe.diagnostics()
    finally:
        assert stop(node) == 0
    states = list(probe.states)
    travelled = list(range(0, 401, 5)) + list(range(705, 1301, 5)) + list(range(1350, 1501, 5))
    assert [s.crank_angle_deg for s in states] == [d % 720 for d in travelled]
    # the steps' stamps: none in the past, none invented inside a gap (1 ns: interpolation)
    stamps = np.array([time_to_ns(s.header.stamp) for s in states])
    expected = [stamp_of(d) for d in travelled[:-31]] + [
        stamp_of(1300) + 5 * 10**9 + round((d - 1349) * NS_PER_DEG) for d in travelled[-31:]]
    assert np.abs(stamps - np.array(expected)).max() <= 1
    solver = diag['skirt_solver: solver']
    assert (solver['resyncs'], solver['gaps_resumed']) == ('2', '2')
    rejected = {k[len('rejected.'):]: int(v)
                for k, v in diag['skirt_solver: inputs'].items()
                if k.startswith('rejected.') and v != '0'}
    assert rejected == {'pressure_too_high': 2, 'stamp_out_of_order': 20, 'time_gap': 2,
                        'pressure_timeout': 40}
    # No runaway: e stays inside the gap clearance + barrel profile leave (the stepper's
    # guard, plus the skirt's elastic opening of a few um): 20.5 + 20 um here, < 3 c.
    clearance = sim_config(*GRID).piston.radial_clearance_m
    for s, d in zip(states, travelled):
        assert s.converged, d
        assert max(abs(s.eccentricity_top_m), abs(s.eccentricity_bottom_m)) < 3 * clearance, d
        assert s.pressure_stale == (900 < d <= 1100), d
        if s.pressure_stale:
            assert s.cylinder_pressure_pa == pressure_of(900)
    # the gap closed cycle 0 as a partial cycle: the steps after it are cycle 1
    assert states[80].cycle == 0 and states[81].cycle == 1


def test_blocks_from_the_virtual_engine_give_the_per_sample_states(live, probe, tmp_path):
    probe.states.clear()
    probe.diags.clear()
    node = start('skirt_ros.skirt_node', tmp_path / 'node.log', *GRID)
    try:
        probe.wait_for_node_inputs(node)
        run_engine('cycles:=1', 'rate_factor:=0.1', 'block_samples:=72')
        assert probe.wait(lambda: len(probe.states) >= 145, 120, node), len(probe.states)
        n_diag = len(probe.diags)
        assert probe.wait(lambda: len(probe.diags) >= n_diag + 2, 10, node)
        inputs = probe.diagnostics()['skirt_solver: inputs']
    finally:
        assert stop(node) == 0
    assert (inputs['crank_angle_received'], inputs['cylinder_pressure_received']) == \
        ('721', '721')
    assert len(probe.states) == len(live['states']) == 145
    for block, sample in zip(probe.states, live['states']):
        got, want = state_msg_to_dict(block), state_msg_to_dict(sample)
        got.pop('solver_time_s'), want.pop('solver_time_s')
        assert got == want


# -- a solver that falls behind ---------------------------------------------------------------

def test_solver_behind_skips_whole_cycles_and_always_advances_one_step(probe, tmp_path):
    probe.states.clear()
    probe.diags.clear()
    # 60 sub-steps in every step make the solver (5.9 ms per step) several times slower
    # than the inputs (1.7 ms per step); 20 sub-steps (2.1 ms) were too close, and the test
    # failed once in a full run. Those times are the rigid skirt's: the elastic one is ten
    # times slower again, and solves too few steps in the run for a skip to show.
    node = start('skirt_ros.skirt_node', tmp_path / 'node.log', *GRID, 'step_queue_size:=10',
                 'solver.substeps:=60', 'solver.firing_substeps:=60', 'elastic.enabled:=false')
    try:
        probe.wait_for_node_inputs(node)
        run_engine('cycles:=4', 'rate_factor:=0.5')
        # inputs took 0.96 s: far less than the solver needs for 577 steps

        def drained():
            # Diagnostics come at 1 Hz: wait for one that has seen every published state.
            solver = probe.diags and probe.diagnostics()['skirt_solver: solver']
            return (solver and solver['steps_queued'] == '0' and
                    0 < int(solver['steps_solved']) == len(probe.states))
        assert probe.wait(drained, 120, node)
    finally:
        stop(node)
    solver = probe.diagnostics()['skirt_solver: solver']
    assert int(solver['cycles_skipped']) >= 1
    assert int(solver['steps_dropped']) > 100
    # The console says so too, with both paces: the solver's is the slower one.
    log = (tmp_path / 'node.log').read_text()
    behind = re.search(r'falling behind: a step arrives every ([0-9.]+) ms, the solver takes '
                       r'([0-9.]+) ms: (\d+) steps? dropped, (\d+) cycles? skipped so far; '
                       r'fewer films \(film_every_n_steps:=10\), a coarser grid', log)
    assert behind, log
    assert float(behind.group(2)) > float(behind.group(1)) > 0.0   # 4.7 against 1.5 ms
    assert 0 < int(behind.group(3)) <= int(solver['steps_dropped'])
    states = list(probe.states)
    assert len(states) == int(solver['steps_solved']) < 577 - 100
    steps = np.diff([s.crank_angle_deg for s in states]) % 720.0
    np.testing.assert_array_equal(steps, 5.0)  # never a step longer than 5 deg
    stamps = np.diff([time_to_ns(s.header.stamp) for s in states])
    assert stamps.min() > 0 and stamps.max() > 100 * STEP_NS  # whole cycles were skipped


def test_diagnostics_estimate_cycles_until_periodic():
    from skirt_ros.node_diagnostics import cycles_until_periodic
    assert cycles_until_periodic([math.nan], 1e-3) is None
    assert cycles_until_periodic([math.nan, 0.2], 1e-3) is None
    assert cycles_until_periodic([math.nan, 0.2, 0.02], 1e-3) == 2  # 0.02 -> 0.002 -> 2e-4
    assert cycles_until_periodic([0.1, 0.2], 1e-3) is None           # not decaying
    assert cycles_until_periodic([0.2, 4e-4], 1e-3) == 0
