"""
Read MCAP logs: ours and those of `ros2 bag record -s mcap` (file or bag directory).

A finished file is read through its summary (indexed, in log-time order). A file
without a usable summary (the writer was killed) is scanned record by record up to
the last complete one; `LogReader.truncated` then says whether a torn tail was cut.
What that scan finds besides the messages (topics, counts, metadata, the torn tail) is
kept per file for the process, so reading a killed log's topics, its messages and
whether it was finished scans it twice, not once per question.
`recover(src, dst)` rewrites such a file as a finished one.
"""

from collections import OrderedDict
import copy
from dataclasses import dataclass
import importlib
import os
from pathlib import Path
import re
import struct
import threading

from mcap.exceptions import McapError
from mcap.reader import SeekingReader
from mcap.records import Channel, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
import yaml


# What the mcap readers raise on a file cut inside a record (a writer killed mid-write);
# struct.error when the cut falls inside a record's fixed-size fields.
_TORN = (McapError, ValueError, EOFError, IndexError, KeyError, OSError, struct.error)


class McapReadError(ValueError):
    """A file that is not a readable ROS 2 MCAP log."""


@dataclass
class TopicInfo:
    """One recorded topic: type, offered QoS profiles (dicts) and type hash."""

    topic: str
    type_name: str
    qos_profiles: list
    type_hash: str
    message_count: int = 0


@dataclass(frozen=True)
class LoggedMessage:
    """One recorded message: CDR bytes and both times [ns]."""

    topic: str
    type_name: str
    log_time_ns: int
    publish_time_ns: int
    data: bytes

    def decode(self):
        """Deserialize with rclpy into the installed message class."""
        from rclpy.serialization import deserialize_message
        return deserialize_message(self.data, message_class(self.type_name))


def message_class(type_name):
    """Return the rclpy message class of 'pkg/msg/Type' (or 'pkg/Type')."""
    parts = type_name.split('/')
    if len(parts) == 2:
        parts.insert(1, 'msg')
    if len(parts) != 3:
        raise McapReadError(f'invalid message type name {type_name!r}')
    try:
        return getattr(importlib.import_module(f'{parts[0]}.{parts[1]}'), parts[2])
    except (ImportError, AttributeError) as exc:
        raise McapReadError(f'message type {type_name} is not installed: {exc}') from None


def _name_order(path):
    """Sort key of a file name with its numbers as numbers: run.2 before run.10, bag_9 bag_10."""
    return [int(part) if k % 2 else part for k, part in enumerate(re.split(r'(\d+)', path.name))]


def log_files(path):
    """
    Return the .mcap files of a log: the file itself, or those of a directory in order.

    A directory's files sort with their numbers as numbers, so the pieces of a split
    log (run.2.mcap ... run.10.mcap, then run.mcap) and a rosbag2 bag's (bag_0.mcap ...
    bag_10.mcap) come in the order they were written.
    """
    path = Path(path)
    if path.is_dir():
        files = sorted(path.glob('*.mcap'), key=_name_order)
        if not files:
            raise McapReadError(f'{path}: bag directory without .mcap files')
        return files
    if not path.is_file():
        raise McapReadError(f'{path}: no such file')
    return [path]


def _topic_info(channel, schema):
    qos_text = channel.metadata.get('offered_qos_profiles', '')
    try:
        profiles = yaml.safe_load(qos_text) if qos_text else []
    except yaml.YAMLError:
        profiles = []
    return TopicInfo(channel.topic, schema.name if schema else '', profiles or [],
                     channel.metadata.get('topic_type_hash', ''))


# What the scan of an unfinished file found, by the file's identity (_file_key): a long
# killed log costs about 14 us per record to scan (2026-12-18), and `skirt sim --input`
# asked for its topics, then its messages, then whether it was finished.
# One lock over it: readers in several threads (a replay beside a check) share it.
_SCANNED = OrderedDict()
_SCANNED_LOCK = threading.Lock()
_SCANNED_MAX_FILES = 16
# Bytes of a file's end in its identity: a file rewritten in place, to the same size within
# one tick of its modification time, is still told apart by its torn tail.
_KEY_TAIL_BYTES = 4096


def _file_key(file, path):
    """Return the identity of an open file: path, inode, size, modification time, tail."""
    stat = os.fstat(file.fileno())
    file.seek(max(0, stat.st_size - _KEY_TAIL_BYTES))
    return (os.path.realpath(path), stat.st_dev, stat.st_ino, stat.st_size,
            stat.st_mtime_ns, file.read(_KEY_TAIL_BYTES))


class LogReader:
    """Topics, metadata and messages of one MCAP file (ros2 profile)."""

    def __init__(self, path):
        self.path = os.fspath(path)
        self.truncated = False
        self.finished = False
        try:
            self._file = open(self.path, 'rb')
        except OSError as exc:
            raise McapReadError(f'{self.path}: cannot open: {exc.strerror}') from None
        if self._file.read(8) != b'\x89MCAP0\r\n':
            self._file.close()
            raise McapReadError(f'{self.path}: not an MCAP file (bad magic)')
        self._summary = None
        try:
            self._file.seek(0)
            summary = SeekingReader(self._file).get_summary()
            if summary is not None and summary.chunk_indexes:
                self._summary = summary
                self.finished = True
        except _TORN:
            self._summary = None
        self.topics = {}
        self.metadata = {}
        self.header_profile = None
        if self._summary is not None:
            self._read_finished()
        else:
            self._read_unfinished()

    def close(self):
        """Close the file."""
        self._file.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def _read_finished(self):
        s = self._summary
        self._file.seek(0)
        reader = SeekingReader(self._file)
        self.header_profile = reader.get_header().profile
        for channel in s.channels.values():
            info = _topic_info(channel, s.schemas.get(channel.schema_id))
            if s.statistics is not None:
                info.message_count = s.statistics.channel_message_counts.get(channel.id, 0)
            self.topics[channel.topic] = info
        self._file.seek(0)
        for record in reader.iter_metadata():
            self.metadata[record.name] = dict(record.metadata)
        self._check_profile()

    def _read_unfinished(self):
        """Topics, metadata and truncated of an unfinished file: one scan per process."""
        key = _file_key(self._file, self.path)
        with _SCANNED_LOCK:
            found = _SCANNED.get(key)
            if found is not None:
                _SCANNED.move_to_end(key)
        if found is None:
            for _ in self._scan():
                pass
            found = copy.deepcopy(
                (self.header_profile, self.topics, self.metadata, self.truncated))
            with _SCANNED_LOCK:
                _SCANNED[key] = found
                while len(_SCANNED) > _SCANNED_MAX_FILES:
                    _SCANNED.popitem(last=False)
        else:
            # Copies: callers change what they get (read_topics adds up counts).
            self.header_profile, self.topics, self.metadata, self.truncated = \
                copy.deepcopy(found)
            self._check_profile()

    def _check_profile(self):
        if self.header_profile != 'ros2':
            raise McapReadError(f'{self.path}: MCAP profile {self.header_profile!r}, not ros2')

    def _records(self):
        """Yield Schema, Channel, Metadata and Message records up to the last complete one."""
        self._file.seek(0)
        records = StreamReader(self._file, validate_crcs=True).records
        while True:
            try:
                record = next(records)
            except StopIteration:
                return
            except _TORN:
                self.truncated = True
                return
            if type(record).__name__ == 'Header':
                self.header_profile = record.profile
                self._check_profile()
            elif isinstance(record, (Schema, Channel, Metadata, Message)):
                yield record

    def _scan(self, topics=None):
        """Yield (channel, schema, message) in file order; fill topics and metadata."""
        schemas, channels, counts = {}, {}, {}
        for record in self._records():
            if isinstance(record, Schema):
                schemas[record.id] = record
            elif isinstance(record, Channel):
                channels[record.id] = record
                if record.topic not in self.topics:
                    self.topics[record.topic] = _topic_info(
                        record, schemas.get(record.schema_id))
            elif isinstance(record, Metadata):
                self.metadata[record.name] = dict(record.metadata)
            elif record.channel_id in channels:
                channel = channels[record.channel_id]
                counts[channel.topic] = counts.get(channel.topic, 0) + 1
                if topics is None or channel.topic in topics:
                    yield channel, schemas.get(channel.schema_id), record
        for topic, n in counts.items():
            self.topics[topic].message_count = n

    def messages(self, topics=None, start_ns=None, end_ns=None):
        """
        Yield LoggedMessage in log-time order (file order for an unfinished file).

        start_ns inclusive, end_ns exclusive, on log time.
        """
        topics = None if topics is None else set(topics)
        if self._summary is not None:
            self._file.seek(0)
            source = ((c, s, m) for s, c, m in SeekingReader(self._file).iter_messages(
                topics=topics, starting_at=start_ns, ending_before=end_ns))
        else:
            source = self._scan(topics)
        for channel, schema, msg in source:
            if start_ns is not None and msg.log_time < start_ns:
                continue
            if end_ns is not None and msg.log_time >= end_ns:
                continue
            yield LoggedMessage(channel.topic, schema.name if schema else '',
                                msg.log_time, msg.publish_time, bytes(msg.data))


def read_messages(path, topics=None, start_ns=None, end_ns=None):
    """Yield the LoggedMessage of a log file or bag directory, file by file."""
    for file in log_files(path):
        with LogReader(file) as reader:
            yield from reader.messages(topics, start_ns, end_ns)


def read_topics(path):
    """Topic -> TopicInfo over all files of a log."""
    topics = {}
    for file in log_files(path):
        with LogReader(file) as reader:
            for name, info in reader.topics.items():
                if name in topics:
                    topics[name].message_count += info.message_count
                else:
                    topics[name] = info
    return topics


def unfinished_warnings(path):
    """
    One line per file of a log that was never finished (its writer stopped): read how far.

    Such a file has no summary, so a reader scans it to its last complete record; the
    user should know the log may end early, and can rewrite it with recover().
    """
    lines = []
    for file in log_files(path):
        with LogReader(file) as reader:
            if reader.finished:
                continue
            count = sum(info.message_count for info in reader.topics.values())
            tail = ('a torn last record was left out' if reader.truncated
                    else 'its records are whole')
            lines.append(f'{file}: not finished (no summary: its writer stopped before '
                         f'closing it); read up to its last complete record, {count} '
                         f'messages ({tail})')
    return lines


def recover(src, dst, *, chunk_size_bytes=1 << 20):
    """Rewrite every complete record of a (killed) log as a finished file; return messages."""
    from skirt_ros.io.mcap_log import McapFileWriter
    with LogReader(src) as reader:
        writer = McapFileWriter(dst, chunk_size_bytes=chunk_size_bytes)
        schemas, channels, n = {}, {}, 0
        for record in reader._records():
            if isinstance(record, Schema):
                schemas[record.id] = writer.add_schema(record.name, record.encoding, record.data)
            elif isinstance(record, Channel):
                channels[record.id] = writer.add_channel(
                    record.topic, schemas.get(record.schema_id, 0), record.message_encoding,
                    dict(record.metadata))
            elif isinstance(record, Metadata):
                writer.add_metadata(record.name, dict(record.metadata))
            elif record.channel_id in channels:
                writer.add_message(channels[record.channel_id], record.sequence,
                                   record.log_time, record.publish_time, record.data)
                n += 1
        writer.close()
    return n
