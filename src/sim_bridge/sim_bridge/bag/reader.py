"""Read rosbag2 MCAP bags: a bag directory or a single .mcap (ours or ``ros2 bag record``'s).

Every file is checked on open, record by record: magic, record bounds, chunk and
data-section CRCs, profile ``ros2``, encodings ``ros2msg``/``cdr``. A file that ends
before its footer (recorder killed with SIGKILL) raises ``BagTruncatedError`` unless
``allow_truncated=True``, which keeps every message up to the last complete record.
"""
import importlib
import io
import os
import re
import struct
import zlib
from typing import NamedTuple

import yaml
from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.records import (Channel, Chunk, DataEnd, Footer, Header, Message, Metadata,
                          Schema, Statistics)
from mcap.stream_reader import breakup_chunk

from sim_bridge.bag import qos as bag_qos
from sim_bridge.bag import schema as bag_schema
from sim_bridge.bag.errors import (BagFormatError, BagNotFoundError, BagProfileError,
                                   BagTruncatedError, UnknownMessageTypeError)
from sim_bridge.bag.writer import METADATA_FILE

MAGIC = b'\x89MCAP0\r\n'
# rosbag2 writes ros2idl for types that only have an .idl definition.
SCHEMA_ENCODINGS = ('ros2msg', 'ros2idl')
_RECORD_PREFIX = struct.Struct('<BQ')
_READERS = {
    Opcode.HEADER: Header.read, Opcode.FOOTER: Footer.read, Opcode.SCHEMA: Schema.read,
    Opcode.CHANNEL: Channel.read, Opcode.CHUNK: Chunk.read, Opcode.METADATA: Metadata.read,
    Opcode.DATA_END: DataEnd.read, Opcode.STATISTICS: Statistics.read,
}


class TopicInfo(NamedTuple):
    """What a bag holds on one topic; qos is the list of offered QoS dicts."""
    name: str
    type: str
    count: int
    qos: list
    type_hash: str


class BagMessage(NamedTuple):
    topic: str
    type_name: str
    log_time_ns: int
    publish_time_ns: int
    data: bytes


def _top_level_records(path, handle, size):
    """Yield (offset, opcode, record or None, raw bytes) of each top-level record.

    Raises BagTruncatedError at a record that runs past the end of the file.
    """
    offset = len(MAGIC)
    while offset < size:
        handle.seek(offset)
        prefix = handle.read(_RECORD_PREFIX.size)
        if len(prefix) < _RECORD_PREFIX.size:
            raise BagTruncatedError(
                f'{path}: truncated: a record starts at byte {offset} but the file ends at '
                f'byte {size}')
        opcode, length = _RECORD_PREFIX.unpack(prefix)
        end = offset + _RECORD_PREFIX.size + length
        if end > size:
            raise BagTruncatedError(
                f'{path}: truncated or corrupt: record (opcode 0x{opcode:02x}) at byte {offset} '
                f'claims {length} bytes but the file ends at byte {size}')
        body = handle.read(length)
        record = None
        if opcode in _READERS or opcode == Opcode.MESSAGE:
            try:
                stream = ReadDataStream(io.BytesIO(body))
                if opcode == Opcode.MESSAGE:
                    record = Message.read(stream, length)
                else:
                    record = _READERS[opcode](stream)
            except Exception as exc:  # noqa: BLE001 - any parse failure means corrupt bytes
                raise BagFormatError(
                    f'{path}: corrupt record (opcode 0x{opcode:02x}) at byte {offset}: '
                    f'{type(exc).__name__}: {exc}') from exc
        yield offset, opcode, record, prefix + body
        offset = end
        if opcode == Opcode.FOOTER:
            return


def _chunk_records(path, offset, chunk):
    try:
        return breakup_chunk(chunk, validate_crc=True)
    except Exception as exc:  # noqa: BLE001 - CRC mismatch, bad compression, bad records
        raise BagFormatError(
            f'{path}: corrupt chunk at byte {offset}: {type(exc).__name__}: {exc}') from exc


class McapFile:
    """One .mcap file of a bag, validated by a full scan on construction."""

    def __init__(self, path, allow_truncated=False):
        self.path = path
        if not os.path.isfile(path):
            raise BagNotFoundError(f'{path}: no such bag file')
        self.size = os.path.getsize(path)
        self.schemas = {}
        self.channels = {}
        self.counts = {}
        self.metadata_records = {}
        self.statistics = None
        self.footer = None
        self.truncation = None
        self.start_ns = None
        self.end_ns = None
        self._valid_end = len(MAGIC)
        self._scan(allow_truncated)

    def _scan(self, allow_truncated):
        with open(self.path, 'rb') as handle:
            magic = handle.read(len(MAGIC))
            if magic != MAGIC:
                raise BagFormatError(
                    f'{self.path}: not an MCAP file: bad magic {magic!r} (expected {MAGIC!r})')
            crc = zlib.crc32(magic)
            try:
                records = _top_level_records(self.path, handle, self.size)
                for offset, opcode, record, raw in records:
                    if opcode == Opcode.HEADER:
                        self._check_header(record)
                    elif opcode == Opcode.DATA_END:
                        if record.data_section_crc not in (0, crc):
                            raise BagFormatError(
                                f'{self.path}: corrupt data: data-section CRC '
                                f'{crc:#010x} != recorded {record.data_section_crc:#010x}')
                    elif opcode == Opcode.CHUNK:
                        for inner in _chunk_records(self.path, offset, record):
                            self._note(inner)
                    elif opcode == Opcode.STATISTICS:
                        self.statistics = record
                    elif opcode == Opcode.FOOTER:
                        self.footer = record
                    else:
                        self._note(record)
                    crc = zlib.crc32(raw, crc)
                    self._valid_end = offset + len(raw)
            except BagTruncatedError as exc:
                if not allow_truncated:
                    raise BagTruncatedError(
                        f'{exc}; {sum(self.counts.values())} messages are readable before it '
                        f'(open with allow_truncated=True or run recover_bag)') from exc
                self.truncation = str(exc)
                return
            if self.footer is None:
                message = f'{self.path}: truncated: no footer record'
                if not allow_truncated:
                    raise BagTruncatedError(message)
                self.truncation = message
                return
            handle.seek(self._valid_end)
            tail = handle.read(len(MAGIC))
            if tail != MAGIC:
                raise BagFormatError(f'{self.path}: corrupt: bad closing magic {tail!r}')
            self._check_summary_crc(handle)

    def _check_header(self, header):
        if header.profile != 'ros2':
            raise BagProfileError(
                f'{self.path}: MCAP profile is {header.profile!r}, not \'ros2\': not a '
                f'ROS 2 bag')

    def _check_summary_crc(self, handle):
        footer = self.footer
        if footer.summary_crc == 0 or footer.summary_start == 0:
            return
        footer_offset = self._valid_end - (_RECORD_PREFIX.size + 20)
        handle.seek(footer.summary_start)
        covered = handle.read(footer_offset + _RECORD_PREFIX.size + 16 - footer.summary_start)
        if zlib.crc32(covered) != footer.summary_crc:
            raise BagFormatError(f'{self.path}: corrupt summary section: CRC mismatch')

    def _note(self, record):
        if isinstance(record, Schema):
            if record.id != 0 and record.encoding not in SCHEMA_ENCODINGS:
                raise BagProfileError(
                    f'{self.path}: schema {record.name!r} has encoding {record.encoding!r}, '
                    f'not one of the ros2 profile\'s {SCHEMA_ENCODINGS}')
            self.schemas[record.id] = record
        elif isinstance(record, Channel):
            if record.message_encoding != 'cdr':
                raise BagProfileError(
                    f'{self.path}: channel {record.topic!r} has message encoding '
                    f'{record.message_encoding!r}, not \'cdr\'')
            if record.schema_id not in self.schemas:
                raise BagFormatError(
                    f'{self.path}: channel {record.topic!r} refers to unknown schema id '
                    f'{record.schema_id}')
            self.channels[record.id] = record
        elif isinstance(record, Message):
            if record.channel_id not in self.channels:
                raise BagFormatError(
                    f'{self.path}: message refers to unknown channel id {record.channel_id}')
            self.counts[record.channel_id] = self.counts.get(record.channel_id, 0) + 1
            t = record.log_time
            self.start_ns = t if self.start_ns is None else min(self.start_ns, t)
            self.end_ns = t if self.end_ns is None else max(self.end_ns, t)
        elif isinstance(record, Metadata):
            self.metadata_records[record.name] = dict(record.metadata)

    def topic_type(self, channel):
        return self.schemas[channel.schema_id].name

    def messages(self):
        """Yield (Channel, Message) in file order, up to the last valid record."""
        with open(self.path, 'rb') as handle:
            handle.read(len(MAGIC))
            for offset, opcode, record, raw in _top_level_records(self.path, handle,
                                                                  self._valid_end):
                if opcode == Opcode.CHUNK:
                    for inner in _chunk_records(self.path, offset, record):
                        if isinstance(inner, Message):
                            yield self.channels[inner.channel_id], inner
                elif isinstance(record, Message):
                    yield self.channels[record.channel_id], record
                elif opcode == Opcode.DATA_END:
                    return


def _natural_key(name):
    return [int(p) if p.isdigit() else p for p in re.split(r'(\d+)', name)]


def bag_files(path):
    """The .mcap files of a bag path (directory or file) and its metadata.yaml (or None)."""
    if not isinstance(path, (str, os.PathLike)):
        raise BagNotFoundError(f'bag path must be a path, got {path!r}')
    path = os.path.abspath(os.fspath(path))
    if not os.path.exists(path):
        raise BagNotFoundError(f'{path}: no such bag directory or file')
    if os.path.isfile(path):
        return [path], None
    meta_path = os.path.join(path, METADATA_FILE)
    metadata = None
    if os.path.isfile(meta_path):
        try:
            with open(meta_path, encoding='utf-8') as handle:
                metadata = yaml.safe_load(handle)['rosbag2_bagfile_information']
            rel = metadata.get('relative_file_paths') or [f['path'] for f in metadata['files']]
        except Exception as exc:  # noqa: BLE001 - any malformed YAML or layout
            raise BagFormatError(f'{meta_path}: not a rosbag2 metadata.yaml: {exc}') from exc
        if metadata.get('storage_identifier') != 'mcap':
            raise BagProfileError(
                f'{meta_path}: storage_identifier is {metadata.get("storage_identifier")!r}, '
                f'not \'mcap\'')
        files = [os.path.join(path, r) for r in rel]
        for f in files:
            if not os.path.isfile(f):
                raise BagNotFoundError(f'{f}: listed in {meta_path} but missing')
        return files, metadata
    files = sorted((os.path.join(path, n) for n in os.listdir(path) if n.endswith('.mcap')),
                   key=lambda p: _natural_key(os.path.basename(p)))
    if not files:
        raise BagNotFoundError(f'{path}: directory holds no .mcap file and no {METADATA_FILE}')
    return files, None


class BagReader:
    """A validated bag: ``.topics`` (name -> TopicInfo) and ``.messages(topics)``."""

    def __init__(self, path, allow_truncated=False):
        self.path = os.path.abspath(os.fspath(path)) if isinstance(path, (str, os.PathLike)) \
            else path
        paths, self.metadata_yaml = bag_files(path)
        self.files = [McapFile(p, allow_truncated) for p in paths]
        self.topics = self._collect_topics()

    def _collect_topics(self):
        topics = {}
        for f in self.files:
            for cid, channel in f.channels.items():
                type_name = f.topic_type(channel)
                count = f.counts.get(cid, 0)
                old = topics.get(channel.topic)
                if old is not None:
                    if old.type != type_name:
                        raise BagFormatError(
                            f'{f.path}: topic {channel.topic} has type {type_name} here but '
                            f'{old.type} elsewhere in the bag')
                    topics[channel.topic] = old._replace(count=old.count + count)
                    continue
                try:
                    offered = bag_qos.profiles_from_yaml(
                        channel.metadata.get('offered_qos_profiles', ''))
                except ValueError as exc:
                    raise BagFormatError(
                        f'{f.path}: channel {channel.topic}: bad offered_qos_profiles: {exc}'
                    ) from exc
                topics[channel.topic] = TopicInfo(
                    channel.topic, type_name, count, offered,
                    channel.metadata.get('topic_type_hash', ''))
        return topics

    @property
    def message_count(self):
        return sum(t.count for t in self.topics.values())

    @property
    def rosbag2_metadata(self):
        """The bag's metadata mapping: metadata.yaml, else the last file's 'rosbag2'
        record (with or without the rosbag2_bagfile_information key), else None."""
        if self.metadata_yaml is not None:
            return self.metadata_yaml
        for f in reversed(self.files):
            text = f.metadata_records.get('rosbag2', {}).get('serialized_metadata')
            if text:
                try:
                    loaded = yaml.safe_load(text)
                except yaml.YAMLError:
                    return None
                if isinstance(loaded, dict):
                    return loaded.get('rosbag2_bagfile_information', loaded)
        return None

    @property
    def start_ns(self):
        return min((f.start_ns for f in self.files if f.start_ns is not None), default=0)

    @property
    def end_ns(self):
        return max((f.end_ns for f in self.files if f.end_ns is not None), default=0)

    @property
    def duration_ns(self):
        return self.end_ns - self.start_ns

    @property
    def size_bytes(self):
        return sum(f.size for f in self.files)

    @property
    def complete(self):
        """True if every file ends with its footer (nothing truncated)."""
        return all(f.truncation is None for f in self.files)

    def messages(self, topics=None):
        """Iterate BagMessage(topic, type_name, log_time_ns, publish_time_ns, data).

        File order, which is log-time order for bags written by a recorder.
        """
        wanted = None if topics is None else set([topics] if isinstance(topics, str) else topics)
        if wanted is not None:
            unknown = wanted - self.topics.keys()
            if unknown:
                raise KeyError(f'{self.path}: no topic(s) {sorted(unknown)} in the bag '
                               f'(has {sorted(self.topics)})')
        for f in self.files:
            for channel, message in f.messages():
                if wanted is None or channel.topic in wanted:
                    yield BagMessage(channel.topic, f.topic_type(channel), message.log_time,
                                     message.publish_time, message.data)


def open_bag(path, allow_truncated=False):
    """Open and validate a bag directory or .mcap file -> BagReader."""
    return BagReader(path, allow_truncated=allow_truncated)


def message_class(type_name):
    """The installed Python class of a ROS 2 message type, or UnknownMessageTypeError.

    rosidl_runtime_py (home of ``get_message``) is not among the wheels installed here,
    so this imports ``pkg.msg`` and takes ``Type`` from it, as get_message does.
    """
    package, name = bag_schema.split_type_name(type_name)
    try:
        return getattr(importlib.import_module(f'{package}.msg'), name)
    except (AttributeError, ImportError) as exc:
        raise UnknownMessageTypeError(
            f'unknown message type {type_name!r}: no installed Python module for it '
            f'({exc})') from exc


def decode(type_name, data):
    """CDR bytes -> ROS 2 message object (rclpy's deserializer)."""
    from rclpy.serialization import deserialize_message
    return deserialize_message(data, message_class(type_name))
