"""io.offline: a run on recorded inputs equals driving the Simulation directly."""

import dataclasses
import os
import threading

import numpy as np
import pytest
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import FluidPressure
from skirt_msgs.msg import CrankAngle, CrankPressureBlock
from skirt_ros.core.pressure_model import CylinderPressureModel
from skirt_ros.core.results import FIELD_ARRAY_NAMES, STATE_SCALAR_NAMES
from skirt_ros.core.simulation import Simulation
from skirt_ros.core.sinks import MemorySink
from skirt_ros.io import mcap_read, messages, offline
from skirt_ros.io.config_file import load_sim_config
from skirt_ros.io.mcap_log import McapLogger

RPM = 1000.0
DEG_PER_S = RPM * 6.0
T0_NS = 1_760_000_000_000_000_000
FIRST_DEG, LAST_DEG = 620, 745       # starts mid-cycle, wraps once at 720 deg
OVERRIDES = ['grid.n_axial=10', 'grid.n_circumferential=6']


def stamp_ns(k):
    return T0_NS + round(k * 1e9 / DEG_PER_S)


@pytest.fixture(scope='module')
def config():
    return load_sim_config(overrides=OVERRIDES)


@pytest.fixture(scope='module')
def input_log(tmp_path_factory, config):
    """Crank angle at 1 deg, pressure from the core model at the same stamps."""
    path = tmp_path_factory.mktemp('offline') / 'inputs.mcap'
    model = CylinderPressureModel(config.engine, config.pressure_model)
    log = McapLogger(path, chunk_size_bytes=4096)
    log.register(offline.CRANK_TOPIC, CrankAngle, qos_profile_sensor_data)
    log.register(offline.PRESSURE_TOPIC, FluidPressure, qos_profile_sensor_data)
    for k, deg in enumerate(range(FIRST_DEG, LAST_DEG + 1)):
        t = stamp_ns(k)
        crank = CrankAngle(angle_deg=float(deg % 720), speed_rpm=RPM, cycle=deg // 720)
        crank.header.stamp = messages.time_from_ns(t)
        pressure = FluidPressure(fluid_pressure=model.pressure_pa(deg % 720))
        pressure.header.stamp = messages.time_from_ns(t)
        # Received a little after the stamp; pressure after the crank angle.
        log.write(offline.CRANK_TOPIC, crank, t + 100_000)
        log.write(offline.PRESSURE_TOPIC, pressure, t + 200_000)
    log.close()
    return path, model


def test_read_engine_inputs_in_receive_order(input_log):
    path, model = input_log
    samples = list(offline.read_engine_inputs(path))
    n = LAST_DEG - FIRST_DEG + 1
    assert [s.kind for s in samples] == ['crank', 'pressure'] * n
    assert [s.angle_deg for s in samples[::2]] == [float(d % 720)
                                                   for d in range(FIRST_DEG, LAST_DEG + 1)]
    assert [s.stamp_ns for s in samples[1::2]] == [stamp_ns(k) for k in range(n)]
    assert samples[1].pressure_pa == model.pressure_pa(FIRST_DEG)


def test_missing_input_topic_is_a_clear_error(input_log):
    path, _ = input_log
    with pytest.raises(mcap_read.McapReadError, match="no input topics \\['/bench/p'\\]"):
        list(offline.read_engine_inputs(path, pressure_topic='/bench/p'))


def comparable(result):
    """Return the fields of a StepResult that must agree (not the wall-clock solver time)."""
    d = dataclasses.asdict(result)
    d.pop('solver_time_s')
    return d


def test_offline_run_equals_driving_the_simulation_directly(input_log, config, tmp_path):
    path, model = input_log
    out = tmp_path / 'outputs.mcap'
    memory = MemorySink()
    n = offline.run_offline(Simulation.from_config(config), path, out, sinks=[memory])
    summaries = dict(memory.cycles)   # a summary has the stamp of the step that closed it
    seen = [(stamp, result, summaries.get(stamp)) for stamp, result in memory.steps]
    assert n == len(seen) and len(summaries) == 1

    # The schedule: every multiple of 5 deg the crank passed, the model's pressure there.
    angles = [r.crank_angle_deg for _, r, _ in seen]
    assert angles == [float(d % 720) for d in range(FIRST_DEG, LAST_DEG + 1, 5)]
    for _, request, _ in seen:   # the StepResult carries the request's inputs
        assert request.speed_rpm == RPM
        assert request.cylinder_pressure_pa == pytest.approx(
            model.pressure_pa(request.crank_angle_deg), rel=1e-9)

    direct = Simulation.from_config(config)
    summaries = []
    for _, result, summary in seen:
        request = result
        expected = direct.step(request.crank_angle_deg, request.cylinder_pressure_pa,
                               request.speed_rpm)
        got, want = comparable(result), comparable(expected)
        for name in STATE_SCALAR_NAMES:
            if name != 'solver_time_s':
                assert got[name] == want[name], (request.crank_angle_deg, name)
        for name in FIELD_ARRAY_NAMES + ('axial_position_m', 'theta_rad'):
            np.testing.assert_array_equal(got[name], want[name])
        want_summary = direct.pop_cycle_summary()
        assert (summary is None) == (want_summary is None)
        if summary is not None:
            assert dataclasses.asdict(summary) == pytest.approx(
                dataclasses.asdict(want_summary), nan_ok=True)
            summaries.append(summary)
    assert len(summaries) == 1

    # The output log: inputs copied, one state per step, the film, the cycle summary.
    topics = mcap_read.read_topics(out)
    assert {t: i.message_count for t, i in topics.items()} == {
        offline.CRANK_TOPIC: LAST_DEG - FIRST_DEG + 1,
        offline.PRESSURE_TOPIC: LAST_DEG - FIRST_DEG + 1, offline.BLOCK_TOPIC: 0,
        offline.STATE_TOPIC: n, offline.FILM_TOPIC: n, offline.CYCLE_TOPIC: 1}
    states = [m.decode() for m in mcap_read.read_messages(out, [offline.STATE_TOPIC])]
    for msg, (stamp, result, _) in zip(states, seen):
        assert messages.time_to_ns(msg.header.stamp) == stamp
        assert messages.state_msg_to_dict(msg) == messages.state_msg_to_dict(
            messages.step_to_state_msg(result, msg.header.stamp))
    films = [m.decode() for m in mcap_read.read_messages(out, [offline.FILM_TOPIC])]
    arrays = messages.film_msg_to_arrays(films[-1])
    np.testing.assert_array_equal(
        arrays['film_thickness_m'], seen[-1][1].film_thickness_m.astype(np.float32))


@pytest.fixture(scope='module')
def block_log(tmp_path_factory, input_log):
    """Record the input log's samples as a node fed blocks of 18 samples records them."""
    path, _ = input_log
    samples = list(offline.read_engine_inputs(path))
    crank, pressure = samples[0::2], samples[1::2]
    out = tmp_path_factory.mktemp('offline_blocks') / 'blocks.mcap'
    log = McapLogger(out, chunk_size_bytes=4096)
    log.register(offline.BLOCK_TOPIC, CrankPressureBlock, qos_profile_sensor_data)
    for start in range(0, len(crank), 18):
        c, p = crank[start:start + 18], pressure[start:start + 18]
        block = CrankPressureBlock(speed_rpm=RPM, stamp_ns=[s.stamp_ns for s in c],
                                   crank_angle_deg=[s.angle_deg for s in c],
                                   cylinder_pressure_pa=[s.pressure_pa for s in p])
        block.header.stamp = messages.time_from_ns(c[-1].stamp_ns)
        log.write(offline.BLOCK_TOPIC, block, p[-1].log_time_ns)
    log.close()
    return out, len(crank)


def test_a_log_of_blocks_runs_as_the_log_of_the_same_samples_per_topic(
        input_log, block_log, config, tmp_path):
    """`skirt sim --input` on what a node fed by blocks recorded: the same steps, copied out."""
    path, _ = input_log
    blocks_path, n_samples = block_log
    per_topic, blocks = MemorySink(), MemorySink()
    offline.run_offline(Simulation.from_config(config), path, sinks=[per_topic])
    out = tmp_path / 'outputs.mcap'
    n = offline.run_offline(Simulation.from_config(config), blocks_path, out, sinks=[blocks])
    assert n == len(per_topic.steps) == len(blocks.steps) > 20
    for (stamp_a, a), (stamp_b, b) in zip(per_topic.steps, blocks.steps):
        assert stamp_a == stamp_b
        got, want = comparable(b), comparable(a)
        for name in STATE_SCALAR_NAMES:
            if name != 'solver_time_s':
                assert got[name] == want[name], (a.crank_angle_deg, name)
        for name in FIELD_ARRAY_NAMES:
            np.testing.assert_array_equal(got[name], want[name])
    counts = {t: i.message_count for t, i in mcap_read.read_topics(out).items()}
    assert counts[offline.BLOCK_TOPIC] == -(-n_samples // 18)     # the blocks copied out
    assert counts[offline.CRANK_TOPIC] == counts[offline.PRESSURE_TOPIC] == 0
    copied = [m.decode() for m in mcap_read.read_messages(out, [offline.BLOCK_TOPIC])]
    original = [m.decode() for m in mcap_read.read_messages(blocks_path)]
    assert [list(b.crank_angle_deg) for b in copied] == [list(b.crank_angle_deg)
                                                         for b in original]


def test_a_log_without_inputs_names_both_kinds_it_looked_for(input_log, tmp_path):
    path, _ = input_log
    with pytest.raises(mcap_read.McapReadError) as err:
        list(offline.read_engine_inputs(path, crank_topic='/bench/c', pressure_topic='/bench/p'))
    assert f"no input topics ['/bench/c', '/bench/p'] and no {offline.BLOCK_TOPIC}" in str(
        err.value)


def test_an_unfinished_input_log_is_read_to_its_last_whole_record_and_named(
        input_log, tmp_path, capsys):
    """A log whose writer stopped (no summary, torn tail): sim --input warns how far it read."""
    from skirt_ros.cli.main import main
    path, _ = input_log
    assert mcap_read.unfinished_warnings(path) == []          # a finished log: nothing
    data = path.read_bytes()
    torn = tmp_path / 'torn.mcap'
    torn.write_bytes(data[:len(data) // 2])
    read = sum(1 for _ in mcap_read.read_messages(torn))
    assert 0 < read < 2 * (LAST_DEG - FIRST_DEG + 1)
    lines = mcap_read.unfinished_warnings(torn)
    assert lines == [f'{torn}: not finished (no summary: its writer stopped before closing '
                     f'it); read up to its last complete record, {read} messages (a torn '
                     'last record was left out)']
    args = ['sim', '--input', str(torn), '--quiet']
    for override in OVERRIDES:
        args += ['--set', override]
    assert main(args) == 0
    assert f'skirt sim: warning: --input {lines[0]}' in capsys.readouterr().err


def test_a_killed_log_is_scanned_once_for_its_topics_and_once_for_its_messages(
        input_log, tmp_path, monkeypatch):
    """`skirt sim --input` asks a killed log its topics, messages and whether it ended: 2 scans."""
    path, _ = input_log
    data = path.read_bytes()
    torn = tmp_path / 'torn.mcap'
    torn.write_bytes(data[:len(data) * 3 // 4])
    scans = []

    class CountingStreamReader(mcap_read.StreamReader):

        def __init__(self, *args, **kwargs):
            scans.append(1)
            super().__init__(*args, **kwargs)

    monkeypatch.setattr(mcap_read, 'StreamReader', CountingStreamReader)
    topics = mcap_read.read_topics(torn)
    read = [m.topic for m in mcap_read.read_messages(torn)]
    lines = mcap_read.unfinished_warnings(torn)
    assert len(scans) == 2
    # What the kept scan tells equals what the messages read say.
    assert {t: i.message_count for t, i in topics.items()} == {
        t: read.count(t) for t in set(read)}
    assert f'{len(read)} messages' in lines[0]
    # read_topics adds up counts over a bag's files: the kept scan is not changed by it.
    topics[offline.CRANK_TOPIC].message_count += 1000
    assert mcap_read.read_topics(torn)[offline.CRANK_TOPIC].message_count == read.count(
        offline.CRANK_TOPIC)
    assert len(scans) == 2


def test_a_killed_log_rewritten_to_the_same_size_and_time_is_scanned_afresh(input_log,
                                                                            tmp_path):
    """The kept scan is the file's: other bytes at the same path, size and mtime are read anew."""
    path, _ = input_log
    data = path.read_bytes()
    torn = tmp_path / 'torn.mcap'
    size = len(data) * 3 // 4
    torn.write_bytes(data[:size])
    stamp = torn.stat().st_mtime_ns
    first = sum(i.message_count for i in mcap_read.read_topics(torn).values())
    torn.write_bytes(data[:size // 2] + bytes(size - size // 2))
    os.utime(torn, ns=(stamp, stamp))
    second = sum(i.message_count for i in mcap_read.read_topics(torn).values())
    assert second == sum(1 for _ in mcap_read.read_messages(torn)) < first


def test_killed_logs_read_from_several_threads_equal_one_thread_reading_them(input_log,
                                                                             tmp_path):
    """The kept scans are shared: threads that fill and evict them all get the right topics."""
    path, _ = input_log
    data = path.read_bytes()
    files = []
    for k in range(mcap_read._SCANNED_MAX_FILES + 8):    # more than are kept: evictions
        torn = tmp_path / f'torn{k}.mcap'
        torn.write_bytes(data[:len(data) // 2 + 97 * k])
        files.append(torn)
    mcap_read._SCANNED.clear()
    expected = [{t: i.message_count for t, i in mcap_read.read_topics(f).items()}
                for f in files]
    assert len(set(map(str, expected))) > 1          # the cuts give different counts
    errors, results = [], {}

    def read_all(worker):
        try:
            for _ in range(5):
                for k, f in enumerate(files):
                    got = {t: i.message_count for t, i in mcap_read.read_topics(f).items()}
                    results.setdefault((worker, k), []).append(got)
        except Exception as exc:  # noqa: B902 any failure in a thread fails the test
            errors.append(repr(exc))

    threads = [threading.Thread(target=read_all, args=(w,)) for w in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert errors == []
    assert len(results) == 4 * len(files)
    for (_, k), got in results.items():
        assert got == [expected[k]] * 5


def test_a_log_cut_at_any_byte_reads_as_a_prefix_of_its_messages(input_log, tmp_path):
    """A writer killed anywhere: the reader never raises, and keeps the messages before the cut."""
    path, _ = input_log
    data = path.read_bytes()
    whole = [(m.topic, m.log_time_ns, bytes(m.data)) for m in mcap_read.read_messages(path)]
    torn = tmp_path / 'cut.mcap'
    counts = set()
    for cut in range(8, len(data), 61):
        torn.write_bytes(data[:cut])
        read = [(m.topic, m.log_time_ns, bytes(m.data)) for m in mcap_read.read_messages(torn)]
        assert read == whole[:len(read)], cut
        counts.add(len(read))
    assert min(counts) == 0 and len(counts) > 5      # cuts before, inside and after chunks
