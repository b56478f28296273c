"""
io.mcap_log under signals, with real child processes.

SIGINT / SIGTERM: an rclpy node (the node's shutdown pattern) closes the log: the
file is finished. SIGKILL: every message written a flush interval before the kill
is read back, gapless, by mcap, rosbags and our reader, and recover() finishes it.
"""

from pathlib import Path
import signal
import subprocess
import sys
import textwrap
import time

from mcap.reader import make_reader, NonSeekingReader
from mcap_ros2.decoder import DecoderFactory
import pytest
from rosbags.highlevel import AnyReader
from rosbags.typesys import get_typestore, Stores

from skirt_ros.io import mcap_read

FLUSH_INTERVAL_S = 0.05

# A stand-in for skirt_node: rclpy's signal handlers shut the context down, and the
# log is closed on the way out. It logs one FluidPressure per timer tick (value = index).
NODE_CHILD = textwrap.dedent("""
    import sys
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from sensor_msgs.msg import FluidPressure
    from skirt_ros.io.mcap_log import McapLogger

    rclpy.init()
    node = rclpy.create_node('mcap_signal_child')
    log = McapLogger(sys.argv[1], chunk_size_bytes=1 << 20, flush_interval_s=%(flush)r)
    log.register('/engine/cylinder_pressure', FluidPressure)
    count = [0]

    def tick():
        i = count[0]
        log.write('/engine/cylinder_pressure', FluidPressure(fluid_pressure=float(i)),
                  10**18 + i * 1000)
        count[0] += 1
        if i %% 50 == 0:
            print('wrote', i, flush=True)

    node.create_timer(0.001, tick)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:   # RCLError when the shutdown lands inside spin (an rclpy race)
        if rclpy.ok():
            raise
    finally:
        log.close()
        node.destroy_node()
        rclpy.try_shutdown()
        print('closed', count[0], log.messages_written, log.messages_dropped, flush=True)
""") % {'flush': FLUSH_INTERVAL_S}


def start_child(path):
    child = subprocess.Popen([sys.executable, '-c', NODE_CHILD, str(path)],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    return child


def wait_for_index(child, at_least):
    """Read 'wrote i' lines until i >= at_least; return i."""
    while True:
        line = child.stdout.readline()
        assert line, 'child exited early: ' + child.stderr.read()
        if line.startswith('wrote') and int(line.split()[1]) >= at_least:
            return int(line.split()[1])


def values_rosbags(path):
    with AnyReader([Path(path)], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as r:
        return [r.deserialize(raw, c.msgtype).fluid_pressure for c, _, raw in r.messages()]


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
def test_sigint_sigterm_finish_the_file(tmp_path, sig, ros_domain_id):
    path = tmp_path / 'run.mcap'
    child = start_child(path)
    try:
        wait_for_index(child, 200)
        child.send_signal(sig)
        out, err = child.communicate(timeout=30)
    finally:
        child.kill()
    assert child.returncode == 0, err
    closed = [line for line in out.splitlines() if line.startswith('closed')]
    assert closed, out + err
    _, count, written, dropped = closed[0].split()
    assert int(written) == int(count) > 200 and int(dropped) == 0
    with open(path, 'rb') as f:
        assert f.read()[-8:] == b'\x89MCAP0\r\n'
        f.seek(0)
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics.message_count == int(count)
        assert 'rosbag2' in {m.name for m in reader.iter_metadata()}
    assert values_rosbags(path) == [float(i) for i in range(int(count))]
    with mcap_read.LogReader(path) as log:
        assert log.finished and not log.truncated


def test_sigkill_keeps_every_chunk_flushed_before_the_kill(tmp_path, ros_domain_id):
    path = tmp_path / 'killed.mcap'
    child = start_child(path)
    try:
        sure = wait_for_index(child, 300)   # written before this line was read
        time.sleep(10 * FLUSH_INTERVAL_S)
        child.send_signal(signal.SIGKILL)
        child.communicate(timeout=30)
    finally:
        child.kill()
    assert child.returncode == -signal.SIGKILL
    expected_prefix = [float(i) for i in range(sure + 1)]

    # mcap's reader without the summary (there is none): a gapless prefix.
    with open(path, 'rb') as f:
        reader = NonSeekingReader(f, decoder_factories=[DecoderFactory()])
        values = [decoded.fluid_pressure for *_, decoded in reader.iter_decoded_messages()]
    assert values[:sure + 1] == expected_prefix
    assert values == [float(i) for i in range(len(values))]

    assert values_rosbags(path) == values
    with mcap_read.LogReader(path) as log:
        assert not log.finished
        assert [m.decode().fluid_pressure for m in log.messages()] == values

    finished = tmp_path / 'recovered.mcap'
    assert mcap_read.recover(path, finished) == len(values)
    with open(finished, 'rb') as f:
        assert make_reader(f).get_summary().statistics.message_count == len(values)
    assert values_rosbags(finished) == values


def test_torn_tail_is_cut_and_recovered(tmp_path):
    """A kill in the middle of a chunk write: readers get every complete chunk."""
    from sensor_msgs.msg import FluidPressure
    from skirt_ros.io.mcap_log import McapLogger

    path = tmp_path / 'torn.mcap'
    log = McapLogger(path, chunk_size_bytes=2000)
    log.register('/p', FluidPressure)
    for i in range(500):
        log.write('/p', FluidPressure(fluid_pressure=float(i)), 10**9 + i)
    log.close()
    data = path.read_bytes()
    with open(path, 'rb') as f:
        chunks = make_reader(f).get_summary().chunk_indexes
    last = chunks[-1]
    # Keep the file up to the middle of the last chunk record, as a torn write leaves it.
    path.write_bytes(data[:last.chunk_start_offset + last.chunk_length // 2])
    with mcap_read.LogReader(path) as reader:
        values = [m.decode().fluid_pressure for m in reader.messages()]
        assert reader.truncated and not reader.finished
    assert values == [float(i) for i in range(len(values))]
    assert len(values) == 500 - _messages_in(data, last) > 400
    assert mcap_read.recover(path, tmp_path / 'fixed.mcap') == len(values)
    assert values_rosbags(tmp_path / 'fixed.mcap') == values


def _messages_in(data, chunk_index):
    """Count the messages in one chunk, from its message index records."""
    start = chunk_index.chunk_start_offset + chunk_index.chunk_length
    end = start + chunk_index.message_index_length
    n, pos = 0, start
    while pos < end:
        length = int.from_bytes(data[pos + 1:pos + 9], 'little')
        n += (length - 2 - 4) // 16
        pos += 9 + length
    return n


def test_exit_without_close_still_finishes_the_file(tmp_path):
    """An unhandled exception ends the process: the atexit hook closes the log."""
    path = tmp_path / 'exit.mcap'
    child = ('import sys\n'
             'from sensor_msgs.msg import FluidPressure\n'
             'from skirt_ros.io.mcap_log import McapLogger\n'
             'log = McapLogger(sys.argv[1])\n'
             "log.register('/p', FluidPressure)\n"
             'for i in range(100):\n'
             "    log.write('/p', FluidPressure(fluid_pressure=float(i)), 10**9 + i)\n"
             "raise RuntimeError('solver crashed')\n")
    out = subprocess.run([sys.executable, '-c', child, str(path)], capture_output=True,
                         text=True, timeout=60)
    assert out.returncode == 1 and 'solver crashed' in out.stderr
    with mcap_read.LogReader(path) as log:
        assert log.finished and 'rosbag2' in log.metadata
    assert values_rosbags(path) == [float(i) for i in range(100)]
