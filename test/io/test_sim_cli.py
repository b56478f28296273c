"""`skirt sim` from the command line: JSON layout, bad input, offline runs on a log."""

import datetime
import json

import pytest

from skirt_ros.cli.main import main
from skirt_ros.core.config import SimConfig
from skirt_ros.core.pressure_model import CylinderPressureModel
from skirt_ros.core.runner import CYCLE_KEYS, LAST_CYCLE_KEYS, run_cycles
from skirt_ros.core.simulation import Simulation
from skirt_ros.core.sinks import MemorySink
from skirt_ros.io import mcap_read, messages, offline

COARSE = ['--set', 'grid.n_axial=8', '--set', 'grid.n_circumferential=5',
          '--set', 'solver.step_deg=10', '--set', 'solver.substeps=1',
          '--set', 'solver.firing_window_deg=[]']


def test_sim_json_has_the_documented_layout_and_the_runner_values(tmp_path):
    """The JSON keys of issue 3 item 5, and FMEP equal to a direct run of the same case."""
    out = tmp_path / 'sim.json'
    assert main(['sim', '--cycles', '2', '--quiet', '--json', str(out)] + COARSE) == 0
    data = json.loads(out.read_text())
    assert set(data) == {'converged', 'failure_reason', 'failed_steps', 'steps_per_second',
                         'skirt_model', 'cycles', 'last_cycle'}
    assert (data['failure_reason'], data['failed_steps']) == ('', 0)
    assert [c['cycle'] for c in data['cycles']] == [0, 1]
    assert set(data['cycles'][0]) == set(CYCLE_KEYS) | {'periodic'}
    assert set(data['last_cycle']) == set(LAST_CYCLE_KEYS)
    assert len(data['last_cycle']['crank_angle_deg']) == 72
    cfg = SimConfig.from_flat({'grid.n_axial': 8, 'grid.n_circumferential': 5,
                               'solver.step_deg': 10.0, 'solver.substeps': 1,
                               'solver.firing_window_deg': []})
    direct = run_cycles(cfg, CylinderPressureModel(cfg.engine, cfg.pressure_model), cycles=2)
    assert data['cycles'][1]['fmep_pa'] == pytest.approx(direct.cycles[1].fmep_pa, rel=1e-12)
    assert data['skirt_model'] == direct.skirt_model == \
        Simulation.from_config(cfg).skirt_description
    assert data['skirt_model'].startswith('elastic skirt, 16 load modes trained on')


def test_sim_runs_the_elastic_skirt_by_default_and_rigid_with_the_flag(tmp_path):
    """Default: the FE compliance of config/skirt.yaml; --rigid: the rigid Simulation."""
    cfg = SimConfig.from_flat({'grid.n_axial': 8, 'grid.n_circumferential': 5,
                               'solver.step_deg': 10.0, 'solver.substeps': 1,
                               'solver.firing_window_deg': []})
    assert cfg.elastic.enabled
    pressure = CylinderPressureModel(cfg.engine, cfg.pressure_model)
    fmep = {}
    for flag, sim in (([], Simulation.from_config(cfg)), (['--rigid'], Simulation(cfg))):
        out = tmp_path / f'sim{len(flag)}.json'
        assert main(['sim', '--cycles', '1', '--quiet', '--json', str(out)] + COARSE + flag) == 0
        direct = run_cycles(cfg, pressure, cycles=1, simulation=sim)
        fmep[len(flag)] = json.loads(out.read_text())['cycles'][0]['fmep_pa']
        assert fmep[len(flag)] == pytest.approx(direct.cycles[0].fmep_pa, rel=1e-12)
    # the skirt's deformation changes the cycle (the rigid operator gives none)
    assert abs(fmep[0] - fmep[1]) > 1e-3 * fmep[1]


@pytest.mark.parametrize('args, text', [
    (['--set', 'piston.radial_clearance_m=-1e-5'], 'piston.radial_clearance_m'),
    (['--oil', 'SAE-99'], 'oil.name'),
    (['--set', 'solver.step_deg=0'], 'solver.step_deg'),
    (['--set', 'grid.n_axial=nan'], 'grid.n_axial'),
    (['--mcap', 'x.mcap'], '--mcap needs --input'),
])
def test_bad_options_exit_2_naming_the_key(args, text, capsys):
    """A wrong value is refused before any solving, with the key in the message."""
    assert main(['sim', '--cycles', '1', '--quiet'] + args) == 2
    assert text in capsys.readouterr().err


def test_sim_on_a_recorded_log_writes_the_live_topics(tmp_path):
    """`skirt sim --input LOG --mcap OUT`: one state per 5 deg step, equal to run_offline."""
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import FluidPressure
    from skirt_msgs.msg import CrankAngle
    from skirt_ros.io.config_file import load_sim_config
    from skirt_ros.io.mcap_log import McapLogger
    overrides = ['grid.n_axial=8', 'grid.n_circumferential=5', 'solver.substeps=1']
    config = load_sim_config(overrides=overrides)
    model = CylinderPressureModel(config.engine, config.pressure_model)
    log_path = tmp_path / 'inputs.mcap'
    log = McapLogger(log_path, chunk_size_bytes=4096)
    log.register(offline.CRANK_TOPIC, CrankAngle, qos_profile_sensor_data)
    log.register(offline.PRESSURE_TOPIC, FluidPressure, qos_profile_sensor_data)
    t0 = 1_760_000_000_000_000_000
    for k, deg in enumerate(range(100, 161)):
        t = t0 + round(k * 1e9 / 6000.0)
        crank = CrankAngle(angle_deg=float(deg), speed_rpm=1000.0, cycle=0)
        crank.header.stamp = messages.time_from_ns(t)
        pressure = FluidPressure(fluid_pressure=model.pressure_pa(deg))
        pressure.header.stamp = messages.time_from_ns(t)
        log.write(offline.CRANK_TOPIC, crank, t + 100_000)
        log.write(offline.PRESSURE_TOPIC, pressure, t + 200_000)
    log.close()
    out = tmp_path / 'outputs.mcap'
    argv = ['sim', '--quiet', '--input', str(log_path), '--mcap', str(out)]
    for o in overrides:
        argv += ['--set', o]
    assert main(argv) == 0
    states = [m.decode() for m in mcap_read.read_messages(out, [offline.STATE_TOPIC])]
    memory = MemorySink()
    offline.run_offline(Simulation.from_config(config), log_path, sinks=[memory])
    seen = [result for _, result in memory.steps]
    assert [s.crank_angle_deg for s in states] == [float(d) for d in range(100, 161, 5)]
    assert [s.friction_force_n for s in states] == [r.friction_force_n for r in seen]


def test_bench_json_counts_the_work_and_relates_the_times(tmp_path):
    """`skirt bench`: the work counters obey their invariants; the factor is engine / wall time."""
    out = tmp_path / 'bench.json'
    assert main(['bench', '--cycles', '2', '--warmup-cycles', '0', '--json', str(out)]
                + COARSE) == 0
    data = json.loads(out.read_text())
    assert data['steps_per_cycle'] == 72 and data['cycles_timed'] == 2
    # At least one sub-step per 10 deg step (substeps = 1, no firing window); a step the
    # stepper redoes adds whole sub-steps, so their count over the 144 steps is an
    # integer. Every exact solve factors both lands at least once.
    assert data['substeps_per_step'] >= 1.0
    substeps = data['substeps_per_step'] * 144
    assert substeps == pytest.approx(round(substeps), abs=1e-9)
    assert data['land_solves_per_step'] >= data['substeps_per_step']
    assert data['factorizations_per_step'] >= 2 * data['land_solves_per_step']
    step_engine_s = 10.0 / (6.0 * data['speed_rpm'])
    assert data['real_time_factor'] == pytest.approx(
        step_engine_s * 1e3 / data['ms_per_step'], rel=1e-12)
    assert data['ms_per_step_min'] <= data['ms_per_step'] <= data['ms_per_step_max']
    assert 0.0 < data['cpu_ms_per_step_min'] <= data['cpu_ms_per_step']
    # The machine's phase goes beside the figures: when (UTC, this minute) and how loaded.
    when = datetime.datetime.strptime(data['utc'], '%Y-%m-%d %H:%M:%S').replace(
        tzinfo=datetime.timezone.utc)
    assert abs((datetime.datetime.now(datetime.timezone.utc) - when).total_seconds()) < 600
    assert data['load_average_1min'] >= 0.0
