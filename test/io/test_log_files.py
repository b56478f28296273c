"""Logs are never overwritten: rotation to numbered names, and the MCAP logger uses it."""

from rosbags.highlevel import AnyReader
from sensor_msgs.msg import FluidPressure

from skirt_ros.io.log_files import rotate_existing, rotated_name
from skirt_ros.io.mcap_log import McapLogger


def test_rotation_moves_the_file_to_the_next_number_and_keeps_every_byte(tmp_path):
    path = tmp_path / 'run.mcap'
    assert rotate_existing(path) is None            # nothing there: nothing to do
    contents = [b'first', b'second', b'third']
    for text in contents:
        path.write_bytes(text)
        rotate_existing(path)
    assert not path.exists()
    assert [rotated_name(path, n).rsplit('/', 1)[1] for n in (1, 2, 3)] == [
        'run.1.mcap', 'run.2.mcap', 'run.3.mcap']
    assert [open(rotated_name(path, n), 'rb').read() for n in (1, 2, 3)] == contents


def test_rotation_numbers_after_the_highest_one_there(tmp_path):
    path = tmp_path / 'run.mcap'
    (tmp_path / 'run.7.mcap').write_bytes(b'old')
    (tmp_path / 'run.x.mcap').write_bytes(b'not a number')
    path.write_bytes(b'new')
    assert rotate_existing(path) == str(tmp_path / 'run.8.mcap')
    assert (tmp_path / 'run.7.mcap').read_bytes() == b'old'


def _log(path, values):
    log = McapLogger(path)
    log.register('/p', FluidPressure)
    for i, v in enumerate(values):
        log.write('/p', FluidPressure(fluid_pressure=v), 10**9 + i)
    log.close()
    return log


def _values(path):
    with AnyReader([path]) as reader:
        return [reader.deserialize(raw, c.msgtype).fluid_pressure
                for c, _, raw in reader.messages()]


def test_a_second_logger_on_the_same_path_keeps_the_first_log(tmp_path):
    path = tmp_path / 'run.mcap'
    first = _log(path, [1.0, 2.0, 3.0])
    assert first.rotated_to is None
    second = _log(path, [4.0, 5.0])
    assert second.rotated_to == str(tmp_path / 'run.1.mcap')
    assert _values(tmp_path / 'run.1.mcap') == [1.0, 2.0, 3.0]   # read independently
    assert _values(path) == [4.0, 5.0]
