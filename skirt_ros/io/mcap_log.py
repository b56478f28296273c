"""
MCAP logging as rosbag2 (Jazzy, storage 'mcap') writes it, from a writer thread.

Use from a node::

    log = McapLogger('run.mcap', chunk_size_bytes=1 << 20, flush_interval_s=1.0)
    log.register('/skirt/state', SkirtState, qos_profile=publisher_qos)
    log.write('/skirt/state', msg, log_time_ns=receive_ns, publish_time_ns=stamp_ns)
    log.close()     # on shutdown (SIGINT / SIGTERM): summary, statistics, footer

`write` serializes (CDR) in the caller and appends to a bounded deque; it never
waits for the disk; a full queue counts `messages_dropped`. I/O failures never
raise from `write`/`close`: they set `error` and logging stops. Every chunk on
disk is followed by a valid DataEnd + Footer, so after SIGKILL at most
`chunk_size_bytes` / `flush_interval_s` of messages are lost (docs/MCAP.md).
A file already at the path is never overwritten: it is rotated to a numbered name
first (io/log_files.py; `rotated_to` says where), then the new file is created.
With split_size_bytes, a file that has grown to that size is finished (summary and
rosbag2 metadata) and rotated the same way, and logging goes on in a new file at the
path: the path always holds the newest piece, the finished ones keep increasing numbers
in the order they were written (`pieces` lists them), and each reads on its own.
"""

import atexit
from collections import deque
import os
import struct
import threading
import time
import zlib

from skirt_ros.io import msg_schema
from skirt_ros.io.log_files import rotate_existing
import yaml

MAGIC = b'\x89MCAP0\r\n'
PROFILE = 'ros2'
LIBRARY = 'skirt_ros mcap_log'
OP_HEADER, OP_FOOTER, OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK = 1, 2, 3, 4, 5, 6
OP_MESSAGE_INDEX, OP_CHUNK_INDEX, OP_STATISTICS, OP_METADATA = 7, 8, 11, 12
OP_METADATA_INDEX, OP_SUMMARY_OFFSET, OP_DATA_END = 13, 14, 15
COMPRESSIONS = ('zstd', 'none')
ROSBAG2_METADATA_VERSION = 9    # the BagMetadata version of Jazzy's rosbag2
_POLL_S = 0.01                  # writer thread's idle poll period


def _u16(v):
    return struct.pack('<H', v)


def _u32(v):
    return struct.pack('<I', v)


def _u64(v):
    return struct.pack('<Q', v)


def _str(text):
    raw = text.encode('utf-8')
    return _u32(len(raw)) + raw


def _bytes(raw):
    return _u32(len(raw)) + raw


def _str_map(mapping):
    body = b''.join(_str(k) + _str(v) for k, v in sorted(mapping.items()))
    return _u32(len(body)) + body


def _record(opcode, body):
    return struct.pack('<BQ', opcode, len(body)) + body


def _footer(summary_start, summary_offset_start, crc=0):
    return _record(OP_FOOTER, _u64(summary_start) + _u64(summary_offset_start) + _u32(crc))


# What follows the data section while recording: DataEnd, a summary-less Footer, magic.
OPEN_TAIL = _record(OP_DATA_END, _u32(0)) + _footer(0, 0) + MAGIC
# Message record head: opcode, record length, channel id, sequence, log time, publish time.
_MESSAGE_HEAD = struct.Struct('<BQHIQQ')


def _duration_yaml(duration):
    ns = int(duration.nanoseconds)
    return {'sec': ns // 1_000_000_000, 'nsec': ns % 1_000_000_000}


def qos_profiles_yaml(profiles):
    """YAML of rclpy QoS profiles in rosbag2's channel-metadata form (metadata version 9)."""
    items = []
    for p in profiles:
        items.append({
            'history': p.history.name.lower(),
            'depth': int(p.depth),
            'reliability': p.reliability.name.lower(),
            'durability': p.durability.name.lower(),
            'deadline': _duration_yaml(p.deadline),
            'lifespan': _duration_yaml(p.lifespan),
            'liveliness': p.liveliness.name.lower(),
            'liveliness_lease_duration': _duration_yaml(p.liveliness_lease_duration),
            'avoid_ros_namespace_conventions': bool(p.avoid_ros_namespace_conventions),
        })
    return yaml.safe_dump(items, sort_keys=False) if items else ''


class McapFileWriter:
    """Synchronous MCAP writer: chunked, indexed, always followed by a valid footer."""

    def __init__(self, path, *, chunk_size_bytes=1 << 20, compression='zstd'):
        if compression not in COMPRESSIONS:
            raise ValueError(f'compression {compression!r}: must be one of {COMPRESSIONS}')
        if chunk_size_bytes <= 0:
            raise ValueError(f'chunk_size_bytes = {chunk_size_bytes}: must be > 0')
        self.path = os.fspath(path)
        self.chunk_size_bytes = int(chunk_size_bytes)
        self.compression = '' if compression == 'none' else compression
        if self.compression == 'zstd':
            import zstandard
            self._compressor = zstandard.ZstdCompressor(level=3)
        # Never destroy a log: move an existing one aside, then create (never truncate).
        self.rotated_to = rotate_existing(self.path)   # OSError: caller reports it
        self._file = open(self.path, 'xb', buffering=0)
        self._end = 0            # end of the data section written so far (tail goes here)
        self.schemas = {}        # name -> (id, record body)
        self.channels = {}       # topic -> (id, record body)
        self.chunk_indexes = []
        self.metadata_indexes = []
        self.channel_counts = {}
        self.message_count = 0       # messages added
        self.messages_on_disk = 0    # messages in chunks written to the file (statistics)
        self.start_time = None
        self.end_time = None
        self._floor_ns = 0           # log time of the last message written to the file
        self.log_times_raised = 0    # messages whose log time was raised to it
        self._new_chunk()
        self._append(MAGIC + _record(OP_HEADER, _str(PROFILE) + _str(LIBRARY)))

    @property
    def bytes_written(self):
        """Bytes of the data section on disk (without the tail)."""
        return self._end

    @property
    def pending_bytes(self):
        """Bytes of messages buffered in the open chunk."""
        return self._chunk_bytes

    def _new_chunk(self):
        self._chunk = []         # (log time, channel id, message record)
        self._chunk_bytes = 0

    def _append(self, data, tail=OPEN_TAIL):
        """Write data at the end of the data section, then the tail; one write call."""
        blob = bytes(data) + tail
        self._file.seek(self._end)
        view = memoryview(blob)
        try:
            while view:
                view = view[self._file.write(view):]
        except OSError:
            self._restore_tail()
            raise
        self._end += len(data)

    def _restore_tail(self):
        """After a failed write, put the previous tail back so the file stays readable."""
        try:
            self._file.seek(self._end)
            self._file.write(OPEN_TAIL)
            self._file.truncate(self._end + len(OPEN_TAIL))
        except OSError:
            pass

    def add_schema(self, name, encoding, data):
        """Add a schema once per type name; return its id."""
        if name in self.schemas:
            return self.schemas[name][0]
        sid = len(self.schemas) + 1
        body = _u16(sid) + _str(name) + _str(encoding) + _bytes(data)
        self.schemas[name] = (sid, body)
        self._append(_record(OP_SCHEMA, body))
        return sid

    def add_channel(self, topic, schema_id, message_encoding, metadata):
        """Add a channel once per topic; return its id."""
        if topic in self.channels:
            return self.channels[topic][0]
        cid = len(self.channels) + 1
        body = _u16(cid) + _u16(schema_id) + _str(topic) + _str(message_encoding)
        body += _str_map(metadata)
        self.channels[topic] = (cid, body)
        self.channel_counts[cid] = 0
        self._append(_record(OP_CHANNEL, body))
        return cid

    def add_message(self, channel_id, sequence, log_time_ns, publish_time_ns, data):
        """Buffer one message in the open chunk; write the chunk when it is full."""
        if log_time_ns < self._floor_ns:
            # Later than a written chunk's end (a race between writing threads): keep the
            # file in log-time order for readers that scan it without an index.
            log_time_ns = self._floor_ns
            self.log_times_raised += 1
        record = _MESSAGE_HEAD.pack(OP_MESSAGE, 22 + len(data), channel_id,
                                    sequence & 0xFFFFFFFF, log_time_ns, publish_time_ns)
        self._chunk.append((log_time_ns, channel_id, record + data))
        self._chunk_bytes += 31 + len(data)
        self.message_count += 1
        if self._chunk_bytes >= self.chunk_size_bytes:
            self.flush_chunk()

    def flush_chunk(self):
        """Write the open chunk, sorted by log time, with its message indexes (and a tail)."""
        if not self._chunk:
            return
        records = sorted(self._chunk, key=lambda r: r[0])   # stable: file order on ties
        index, offset = {}, 0
        for log_ns, cid, record in records:
            index.setdefault(cid, []).append(_u64(log_ns) + _u64(offset))
            offset += len(record)
        raw = b''.join(r[2] for r in records)
        packed = self._compressor.compress(raw) if self.compression else raw
        t0, t1 = records[0][0], records[-1][0]
        chunk = _record(OP_CHUNK, _u64(t0) + _u64(t1) + _u64(len(raw)) + _u32(zlib.crc32(raw))
                        + _str(self.compression) + _u64(len(packed)) + packed)
        start = self._end
        indexes, offsets = b'', {}
        for cid in sorted(index):
            offsets[cid] = start + len(chunk) + len(indexes)
            indexes += _record(OP_MESSAGE_INDEX, _u16(cid) + _bytes(b''.join(index[cid])))
        self._append(chunk + indexes)
        for cid, entries in index.items():
            self.channel_counts[cid] += len(entries)
            self.messages_on_disk += len(entries)
        self.start_time = t0 if self.start_time is None else min(self.start_time, t0)
        self.end_time = t1 if self.end_time is None else max(self.end_time, t1)
        self._floor_ns = max(self._floor_ns, t1)
        offset_map = b''.join(_u16(c) + _u64(o) for c, o in sorted(offsets.items()))
        self.chunk_indexes.append(_record(OP_CHUNK_INDEX, (
            _u64(t0) + _u64(t1) + _u64(start) + _u64(len(chunk)) + _bytes(offset_map)
            + _u64(len(indexes)) + _str(self.compression) + _u64(len(packed))
            + _u64(len(raw)))))
        self._new_chunk()

    def add_metadata(self, name, metadata):
        """Write a Metadata record (after the open chunk)."""
        self.flush_chunk()
        record = _record(OP_METADATA, _str(name) + _str_map(metadata))
        self.metadata_indexes.append(_record(
            OP_METADATA_INDEX, _u64(self._end) + _u64(len(record)) + _str(name)))
        self._append(record)

    def close(self):
        """Flush, then write DataEnd, the summary (with statistics) and the footer."""
        if self._file is None:
            return
        self.flush_chunk()
        summary_start = self._end + len(_record(OP_DATA_END, _u32(0)))
        groups = [
            (OP_SCHEMA, [_record(OP_SCHEMA, b) for _, b in self.schemas.values()]),
            (OP_CHANNEL, [_record(OP_CHANNEL, b) for _, b in self.channels.values()]),
            (OP_STATISTICS, [self._statistics()]),
            (OP_CHUNK_INDEX, self.chunk_indexes),
            (OP_METADATA_INDEX, self.metadata_indexes),
        ]
        summary, offsets = b'', b''
        for opcode, records in groups:
            if records:
                group = b''.join(records)
                offsets += _record(OP_SUMMARY_OFFSET, bytes([opcode])
                                   + _u64(summary_start + len(summary)) + _u64(len(group)))
                summary += group
        footer = _footer(summary_start, summary_start + len(summary))[:-4]
        crc = zlib.crc32(summary + offsets + footer)
        self._append(_record(OP_DATA_END, _u32(0)) + summary + offsets + footer + _u32(crc),
                     tail=MAGIC)
        self._file.truncate(self._end + len(MAGIC))
        self._file.close()
        self._file = None

    def abandon(self):
        """Close the file handle without writing more (after an I/O error)."""
        if self._file is not None:
            try:
                self._file.close()
            except OSError:
                pass
            self._file = None

    def _statistics(self):
        counts = b''.join(_u16(c) + _u64(n) for c, n in sorted(self.channel_counts.items()))
        return _record(OP_STATISTICS, (
            _u64(self.messages_on_disk) + _u16(len(self.schemas)) + _u32(len(self.channels))
            + _u32(0) + _u32(len(self.metadata_indexes)) + _u32(len(self.chunk_indexes))
            + _u64(self.start_time or 0) + _u64(self.end_time or 0) + _bytes(counts)))


def _stamp_ns(msg):
    stamp = getattr(getattr(msg, 'header', None), 'stamp', None)
    if stamp is None:
        return None
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


class McapLogger:
    """Non-blocking rosbag2-compatible MCAP logger: bounded queue + writer thread."""

    def __init__(self, path, *, chunk_size_bytes=1 << 20, flush_interval_s=1.0,
                 compression='zstd', queue_size=10000, split_size_bytes=0):
        if flush_interval_s <= 0:
            raise ValueError(f'flush_interval_s = {flush_interval_s}: must be > 0 [s]')
        if queue_size <= 0:
            raise ValueError(f'queue_size = {queue_size}: must be > 0')
        if split_size_bytes < 0:
            raise ValueError(f'split_size_bytes = {split_size_bytes}: must be >= 0 (0: no split)')
        self.path = os.fspath(path)
        self.split_size_bytes = int(split_size_bytes)
        self._chunk_size_bytes, self._compression = chunk_size_bytes, compression
        self.pieces = []            # finished pieces, in the order written (their paths)
        self._before = [0, 0]       # messages and bytes of the finished pieces
        self.flush_interval_s = float(flush_interval_s)
        self._dropped_caller = 0    # each counter has one writing thread
        self._dropped_writer = 0
        self.error = None
        self._topics = {}       # topic -> [type_name, qos yaml, type hash, count]
        self.queue_size = int(queue_size)
        self._pending = deque()     # appends and pops are atomic: no lock per message
        self._wake = threading.Event()
        self._closed = False
        self._lock = threading.Lock()
        self.rotated_to = None      # where an existing file at path was moved
        try:
            self._writer = McapFileWriter(self.path, chunk_size_bytes=chunk_size_bytes,
                                          compression=compression)
            self.rotated_to = self._writer.rotated_to
        except OSError as exc:
            self._writer = None
            self.error = f'MCAP log {self.path}: cannot open for writing: {exc.strerror}'
        self._thread = threading.Thread(target=self._run, name='mcap_log', daemon=True)
        self._thread.start()
        atexit.register(self.close)     # an exit without close() still finishes the file

    @property
    def ok(self):
        """Tell whether the log is being written without error."""
        return self.error is None and not self._closed

    @property
    def messages_written(self):
        """Messages in chunks already written to the file (and to its finished pieces)."""
        return self._before[0] + (self._writer.messages_on_disk if self._writer else 0)

    @property
    def messages_dropped(self):
        """Messages given to write() that will not be in the file."""
        return self._dropped_caller + self._dropped_writer

    @property
    def queue_depth(self):
        """Messages waiting for the writer thread."""
        return len(self._pending)

    @property
    def bytes_written(self):
        """Bytes on disk so far (data sections, the finished pieces' too)."""
        return self._before[1] + (self._writer.bytes_written if self._writer else 0)

    def status(self):
        """Counters and state for /diagnostics."""
        return {'path': self.path, 'ok': self.ok, 'error': self.error or '',
                'messages_written': self.messages_written,
                'messages_dropped': self.messages_dropped,
                'queue_depth': self.queue_depth, 'bytes_written': self.bytes_written,
                'pieces_finished': len(self.pieces),
                'log_times_raised': self._writer.log_times_raised if self._writer else 0}

    def register(self, topic, type_name, qos_profile=None):
        """
        Declare a topic: its type ('pkg/msg/Type' or message class) and offered QoS.

        Raises msg_schema.SchemaError when the type's .msg file is not installed.
        """
        if not isinstance(type_name, str):
            type_name = msg_schema.type_name_of(type_name)
        pkg, namespace, name = msg_schema.split_type_name(type_name)
        type_name = f'{pkg}/{namespace}/{name}'
        text = msg_schema.full_text(type_name)
        profiles = [] if qos_profile is None else [qos_profile]
        entry = [type_name, qos_profiles_yaml(profiles), msg_schema.type_hash(type_name), 0]
        with self._lock:
            if topic in self._topics:
                if self._topics[topic][0] != type_name:
                    raise ValueError(f'topic {topic} already registered as '
                                     f'{self._topics[topic][0]}, not {type_name}')
                return
            self._topics[topic] = entry
        self._pending.append(('register', topic, type_name, text, entry[1], entry[2]))

    def write(self, topic, msg, log_time_ns, publish_time_ns=None):
        """
        Queue one message (rclpy message or CDR bytes); False if dropped. Never blocks.

        publish_time_ns defaults to msg.header.stamp, else to log_time_ns.
        """
        if topic not in self._topics:
            raise ValueError(f'topic {topic} is not registered with the MCAP logger')
        if self.error is not None or self._closed:
            self._dropped_caller += 1
            return False
        if isinstance(msg, (bytes, bytearray, memoryview)):
            data = bytes(msg)
        else:
            from rclpy.serialization import serialize_message
            data = serialize_message(msg)
            if publish_time_ns is None:
                publish_time_ns = _stamp_ns(msg)
        if publish_time_ns is None:
            publish_time_ns = log_time_ns
        if len(self._pending) >= self.queue_size:
            self._dropped_caller += 1
            return False
        self._pending.append(('msg', topic, int(log_time_ns), int(publish_time_ns), data))
        return True

    def close(self, timeout_s=10.0):
        """Write what is queued, the rosbag2 metadata, summary and footer; idempotent."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
        self._pending.append(('close',))
        self._wake.set()
        self._thread.join(timeout_s)

    def _run(self):
        channels = {}
        registered = {}     # topic -> its register item, in order: a new piece repeats them
        sequences = {}
        next_flush = time.monotonic() + self.flush_interval_s
        while True:
            try:
                item = self._pending.popleft()
            except IndexError:
                # Idle: poll (the caller never signals per message, that would cost it).
                item = None
                self._wake.wait(min(_POLL_S, max(0.0, next_flush - time.monotonic())))
            try:
                if item is None:
                    pass
                elif item[0] == 'msg':
                    _, topic, log_ns, pub_ns, data = item
                    if self._writer is not None and self.error is None:
                        # Split before a message, not after a chunk: no piece is empty.
                        if (self.split_size_bytes and self._writer.messages_on_disk
                                and self._writer.bytes_written >= self.split_size_bytes):
                            self._next_piece(registered, channels)
                        seq = sequences[topic] = sequences.get(topic, 0) + 1
                        self._topics[topic][3] += 1
                        self._writer.add_message(channels[topic], seq, log_ns, pub_ns, data)
                    else:
                        self._dropped_writer += 1
                elif item[0] == 'register':
                    if self._writer is not None and self.error is None:
                        registered[item[1]] = item
                        channels[item[1]] = self._add_channel(item)
                elif item[0] == 'close':
                    if self._writer is not None and self.error is None:
                        self._finish()
                    return
                if time.monotonic() >= next_flush:
                    if self._writer is not None and self.error is None:
                        self._writer.flush_chunk()
                    next_flush = time.monotonic() + self.flush_interval_s
            except OSError as exc:
                self.error = (f'MCAP log {self.path}: write failed: {exc.strerror or exc}; '
                              f'logging stopped, the file holds what was written before')
                # The open chunk (and the message that overflowed it) is lost.
                self._dropped_writer += self._writer.message_count - self._writer.messages_on_disk
                self._writer.abandon()
                if item is not None and item[0] == 'close':
                    return

    def _add_channel(self, item):
        """Add a register item's schema and channel to the open file; return the channel id."""
        _, topic, type_name, text, qos_yaml, type_hash = item
        sid = self._writer.add_schema(type_name, 'ros2msg', text.encode())
        return self._writer.add_channel(
            topic, sid, 'cdr', {'offered_qos_profiles': qos_yaml, 'topic_type_hash': type_hash})

    def _finish(self):
        """Write the open chunk, the rosbag2 metadata, summary and footer of the open file."""
        self._writer.flush_chunk()
        self._writer.add_metadata('rosbag2', {'serialized_metadata': self._bag_metadata_yaml()})
        self._writer.close()

    def _next_piece(self, registered, channels):
        """Finish the file, move it to its numbered name, go on in a new one at the path."""
        self._finish()
        done = self._writer
        self.pieces.append(rotate_existing(self.path))
        writer = McapFileWriter(self.path, chunk_size_bytes=self._chunk_size_bytes,
                                compression=self._compression)
        # Back to back, the new file first: the counters other threads read never hold a
        # piece twice (for an instant they may lack the one just finished).
        self._writer = writer
        self._before = [self._before[0] + done.messages_on_disk,
                        self._before[1] + done.bytes_written]
        for topic, item in registered.items():  # each piece reads on its own
            channels[topic] = self._add_channel(item)
            self._topics[topic][3] = 0

    def _bag_metadata_yaml(self):
        """rosbag2 BagMetadata (version 9), as the 'rosbag2' metadata record holds it."""
        w = self._writer
        start = w.start_time or 0
        duration = (w.end_time - w.start_time) if w.messages_on_disk else 0
        name = os.path.basename(self.path)
        topics = []
        for topic, (type_name, qos_yaml, type_hash, count) in self._topics.items():
            topics.append({'topic_metadata': {
                'name': topic, 'type': type_name, 'serialization_format': 'cdr',
                'offered_qos_profiles': yaml.safe_load(qos_yaml) if qos_yaml else [],
                'type_description_hash': type_hash}, 'message_count': count})
        meta = {
            'version': ROSBAG2_METADATA_VERSION, 'storage_identifier': 'mcap',
            'duration': {'nanoseconds': duration},
            'starting_time': {'nanoseconds_since_epoch': start},
            'message_count': w.messages_on_disk, 'topics_with_message_count': topics,
            'compression_format': '', 'compression_mode': '',
            'relative_file_paths': [name],
            'files': [{'path': name, 'starting_time': {'nanoseconds_since_epoch': start},
                       'duration': {'nanoseconds': duration},
                       'message_count': w.messages_on_disk}],
            'custom_data': {}, 'ros_distro': os.environ.get('ROS_DISTRO', 'jazzy'),
        }
        return yaml.safe_dump(meta, sort_keys=False)
