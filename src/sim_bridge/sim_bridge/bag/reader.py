"""Read rosbag2 MCAP bags: a bag directory or a single .mcap (ours or ``ros2 bag record``'s).

Every file is checked on open, record by record: magic, record bounds, chunk and
data-section CRCs, profile ``ros2``, encodings ``ros2msg``/``cdr``. A file that ends
before its footer (recorder killed with SIGKILL) raises ``BagTruncatedError`` unless
``allow_truncated=True``, which keeps every message up to the last complete record.
``salvage=True`` (used by recovery) also reads past damaged chunks: each is skipped and
named in ``damage``. A directory's ``metadata.yaml`` is an index of the .mcap files: the
files are what is read, and where the two disagree ``BagReader.warnings`` says how.
Every error names the file, the offset where known, and what to do.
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
from sim_bridge.bag.errors import (BagError, BagFormatError, BagNotFoundError,
                                   BagProfileError, BagTruncatedError, UnknownMessageTypeError)
from sim_bridge.bag.writer import METADATA_FILE, METADATA_VERSION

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
    """Yield (offset, opcode, record or None, raw bytes, problem or None) of each
    top-level record; problem says why a record of a known kind did not parse.

    Raises BagTruncatedError at a record that runs past the end of the file.
    """
    offset = len(MAGIC)
    while offset < size:
        handle.seek(offset)
        prefix = handle.read(_RECORD_PREFIX.size)
        if len(prefix) < _RECORD_PREFIX.size:
            raise BagTruncatedError(
                f'{path}: truncated: a record starts at byte {offset} but the file ends at '
                f'byte {size}', offset=offset)
        opcode, length = _RECORD_PREFIX.unpack(prefix)
        end = offset + _RECORD_PREFIX.size + length
        if end > size:
            raise BagTruncatedError(
                f'{path}: truncated or corrupt: record (opcode 0x{opcode:02x}) at byte {offset} '
                f'claims {length} bytes but the file ends at byte {size}', offset=offset)
        body = handle.read(length)
        record = problem = None
        if opcode in _READERS or opcode == Opcode.MESSAGE:
            try:
                stream = ReadDataStream(io.BytesIO(body))
                if opcode == Opcode.MESSAGE:
                    record = Message.read(stream, length)
                else:
                    record = _READERS[opcode](stream)
            except Exception as exc:  # noqa: BLE001 - any parse failure means corrupt bytes
                problem = (f'corrupt record (opcode 0x{opcode:02x}) at byte {offset}: '
                           f'{type(exc).__name__}: {exc}')
        yield offset, opcode, record, prefix + body, problem
        offset = end
        if opcode == Opcode.FOOTER and problem is None:
            return


# A chunk claiming more than this uncompressed is corrupt (and would exhaust memory).
MAX_CHUNK_BYTES = 1 << 30


def _chunk_records(path, offset, chunk):
    """The records of a chunk, its CRC checked; BagFormatError naming the offset."""
    try:
        if chunk.uncompressed_size > MAX_CHUNK_BYTES or (
                chunk.compression == '' and chunk.uncompressed_size != len(chunk.data)):
            raise ValueError(f'implausible uncompressed size {chunk.uncompressed_size} '
                             f'for {len(chunk.data)} bytes of {chunk.compression or "raw"} '
                             f'data')
        return breakup_chunk(chunk, validate_crc=True)
    except Exception as exc:  # noqa: BLE001 - CRC mismatch, bad compression, bad records
        raise BagFormatError(
            f'{path}: corrupt chunk at byte {offset}: {type(exc).__name__}: {exc}',
            offset=offset) from exc


class McapFile:
    """One .mcap file of a bag, validated by a full scan on construction.

    ``salvage=True`` keeps going past damage that leaves the record framing intact (a
    chunk failing its CRC or decompression, an unparseable record, a message on an
    unknown channel, a bad summary or data CRC): it is skipped and described in
    ``damage``. A file cut short is then read up to its last complete record, as with
    ``allow_truncated``.
    """

    def __init__(self, path, allow_truncated=False, salvage=False):
        self.path = path
        if not os.path.isfile(path):
            raise BagNotFoundError(f'{path}: no such bag file')
        self.size = os.path.getsize(path)
        self.salvage = salvage
        self.schemas = {}
        self.channels = {}
        self.counts = {}
        self.metadata_records = {}
        self.statistics = None
        self.footer = None
        self.truncation = None
        self.truncated_at = None
        self.damage = []
        self.start_ns = None
        self.end_ns = None
        self._valid_end = len(MAGIC)
        self._skipped = set()           # offsets of top-level records not to read
        self._times = {}                # channel id -> [count, first, last] log time
        try:
            self._scan(allow_truncated or salvage)
        except OSError as exc:           # unreadable (permissions, I/O error): one line
            raise BagError(f'{path}: cannot read the file: {exc.strerror or exc}') from exc

    def _damaged(self, message, offset=None, skip=True):
        """Strict: raise; salvage: note the damage and skip the record at offset."""
        if not self.salvage:
            raise BagFormatError(f'{self.path}: {message}', offset=offset)
        self.damage.append(message)
        if skip and offset is not None:
            self._skipped.add(offset)

    def _scan(self, allow_truncated):
        with open(self.path, 'rb') as handle:
            magic = handle.read(len(MAGIC))
            if self.size == 0:
                raise BagFormatError(f'{self.path}: empty file (0 bytes): not an MCAP bag, '
                                     'nothing was recorded into it')
            if magic != MAGIC:
                if len(magic) < len(MAGIC) and MAGIC.startswith(magic):
                    self._truncated(allow_truncated, BagTruncatedError(
                        f'{self.path}: truncated inside the MCAP magic: the file is only '
                        f'{self.size} bytes', offset=self.size))
                    return
                raise BagFormatError(
                    f'{self.path}: not an MCAP file: bad magic {magic!r} (expected {MAGIC!r})',
                    offset=0)
            crc = zlib.crc32(magic)
            try:
                for offset, opcode, record, raw, problem in _top_level_records(
                        self.path, handle, self.size):
                    data_crc, crc = crc, zlib.crc32(raw, crc)   # CRC of what precedes it
                    self._valid_end = offset + len(raw)
                    if problem is not None:
                        self._damaged(problem, offset)
                    elif opcode == Opcode.HEADER:
                        self._check_header(record)
                    elif opcode == Opcode.DATA_END:
                        recorded = record.data_section_crc
                        if recorded not in (0, data_crc) and not self.damage:
                            self._damaged(
                                f'corrupt data: data-section CRC {data_crc:#010x} != '
                                f'recorded {recorded:#010x} (a record outside the chunks '
                                f'is damaged)', offset, skip=False)
                    elif opcode == Opcode.CHUNK:
                        try:
                            inner_records = _chunk_records(self.path, offset, record)
                        except BagFormatError as exc:
                            self._damaged(str(exc).split(': ', 1)[1], offset)
                            continue
                        for inner in inner_records:
                            self._note(inner, offset)
                    elif opcode == Opcode.STATISTICS:
                        self.statistics = record
                    elif opcode == Opcode.FOOTER:
                        self.footer = record
                    else:
                        self._note(record, offset)
            except BagTruncatedError as exc:
                self._totals()
                self._truncated(allow_truncated, exc)
                return
            self._totals()
            if self.footer is None:
                self._truncated(allow_truncated, BagTruncatedError(
                    f'{self.path}: truncated: no footer record', offset=self._valid_end))
                return
            handle.seek(self._valid_end)
            tail = handle.read(len(MAGIC))
            if tail != MAGIC:
                self._damaged(f'corrupt: bad closing magic {tail!r} at byte '
                              f'{self._valid_end}', skip=False)
            self._check_summary_crc(handle)

    def _truncated(self, allow_truncated, exc):
        """Note where the file ends (allowed) or raise, saying how much is readable."""
        self.truncated_at = exc.offset
        if not allow_truncated:
            raise BagTruncatedError(
                f'{exc}; {sum(self.counts.values())} messages are readable before it',
                offset=exc.offset) from exc
        self.truncation = str(exc)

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
        if not len(MAGIC) <= footer.summary_start <= footer_offset:
            self._damaged(f'corrupt footer: summary start {footer.summary_start} outside '
                          f'the file', footer_offset, skip=False)
            return
        handle.seek(footer.summary_start)
        covered = handle.read(footer_offset + _RECORD_PREFIX.size + 16 - footer.summary_start)
        if zlib.crc32(covered) != footer.summary_crc:
            self._damaged('corrupt summary section: CRC mismatch', footer.summary_start,
                          skip=False)

    def _note(self, record, offset):
        if isinstance(record, Schema):
            if record.id != 0 and record.encoding not in SCHEMA_ENCODINGS:
                raise BagProfileError(
                    f'{self.path}: schema {record.name!r} has encoding {record.encoding!r}, '
                    f'not one of the ros2 profile\'s {SCHEMA_ENCODINGS}')
            # The first definition wins: the summary section repeats it (a damaged copy
            # there must not replace the chunk's, which passed its CRC).
            self.schemas.setdefault(record.id, record)
        elif isinstance(record, Channel):
            if record.message_encoding != 'cdr':
                raise BagProfileError(
                    f'{self.path}: channel {record.topic!r} has message encoding '
                    f'{record.message_encoding!r}, not \'cdr\'')
            if record.schema_id not in self.schemas:
                self._damaged(f'channel {record.topic!r} (record at byte {offset}) refers to '
                              f'unknown schema id {record.schema_id}', skip=False)
                return
            self.channels.setdefault(record.id, record)
        elif isinstance(record, Message):
            if record.channel_id not in self.channels and not self.salvage:
                raise BagFormatError(
                    f'{self.path}: message (record at byte {offset}) refers to unknown '
                    f'channel id {record.channel_id}', offset=offset)
            times = self._times.setdefault(record.channel_id, [0, record.log_time,
                                                               record.log_time])
            times[0] += 1
            times[1] = min(times[1], record.log_time)
            times[2] = max(times[2], record.log_time)
        elif isinstance(record, Metadata):
            self.metadata_records[record.name] = dict(record.metadata)

    def _totals(self):
        """Counts and time range per known channel (salvage: orphans are damage)."""
        self.counts = {cid: t[0] for cid, t in self._times.items() if cid in self.channels}
        known = [t for cid, t in self._times.items() if cid in self.channels]
        self.start_ns = min((t[1] for t in known), default=None)
        self.end_ns = max((t[2] for t in known), default=None)
        orphans = sum(t[0] for cid, t in self._times.items() if cid not in self.channels)
        if orphans:
            self.damage.append(f'{orphans} messages on channels with no surviving '
                               f'definition skipped')

    def topic_type(self, channel):
        return self.schemas[channel.schema_id].name

    def messages(self):
        """Yield (Channel, Message) in file order, up to the last valid record (and
        past the records salvage skipped)."""
        with open(self.path, 'rb') as handle:
            handle.read(len(MAGIC))
            for offset, opcode, record, raw, problem in _top_level_records(
                    self.path, handle, self._valid_end):
                if offset in self._skipped or problem is not None:
                    continue
                if opcode == Opcode.CHUNK:
                    for inner in _chunk_records(self.path, offset, record):
                        if isinstance(inner, Message) and inner.channel_id in self.channels:
                            yield self.channels[inner.channel_id], inner
                elif isinstance(record, Message) and record.channel_id in self.channels:
                    yield self.channels[record.channel_id], record
                elif opcode == Opcode.DATA_END:
                    return


def _natural_key(name):
    return [int(p) if p.isdigit() else p for p in re.split(r'(\d+)', name)]


def recovery_hint(bag_path):
    """What a person can do about a damaged bag: the recovery command line."""
    return (f'copy every readable message into a new bag with: scripts/bag_info.sh '
            f'{bag_path} --recover NEW_BAG')


def _metadata_problem(meta_path, problem, mcaps):
    """A BagFormatError for a metadata.yaml that cannot be used, saying what to do."""
    where = mcaps[0] if mcaps else None
    advice = (f'; the .mcap files are intact without it: move {METADATA_FILE} aside to read '
              f'them, or rewrite the bag with: scripts/bag_info.sh {where} --recover NEW_BAG'
              if where else '')
    return BagFormatError(f'{meta_path}: not a rosbag2 metadata.yaml: {problem}{advice}')


def read_metadata_yaml(meta_path, mcaps=()):
    """The ``rosbag2_bagfile_information`` mapping of a metadata.yaml and its listed
    relative file paths; BagFormatError / BagProfileError when it is not usable."""
    try:
        with open(meta_path, encoding='utf-8') as handle:
            document = yaml.safe_load(handle)
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as exc:
        raise _metadata_problem(meta_path, f'{type(exc).__name__}: {exc}'.replace('\n', ' '),
                                mcaps) from exc
    if not isinstance(document, dict) or \
            not isinstance(document.get('rosbag2_bagfile_information'), dict):
        raise _metadata_problem(meta_path, 'no rosbag2_bagfile_information mapping', mcaps)
    metadata = document['rosbag2_bagfile_information']
    version = metadata.get('version')
    if isinstance(version, bool) or not isinstance(version, int) or version < 1:
        raise _metadata_problem(meta_path, f'version {version!r} is not a positive integer',
                                mcaps)
    rel = metadata.get('relative_file_paths')
    if not rel:
        files = metadata.get('files')
        rel = [f.get('path') for f in files if isinstance(f, dict)] \
            if isinstance(files, list) else None
    if not rel or not isinstance(rel, list) or \
            not all(isinstance(r, str) and r for r in rel):
        raise _metadata_problem(meta_path, f'no list of .mcap files (relative_file_paths: '
                                           f'{metadata.get("relative_file_paths")!r})', mcaps)
    if metadata.get('storage_identifier') != 'mcap':
        raise BagProfileError(
            f'{meta_path}: storage_identifier is {metadata.get("storage_identifier")!r}, '
            f'not \'mcap\'')
    return metadata, rel


def _directory_mcaps(path):
    return sorted((os.path.join(path, n) for n in os.listdir(path) if n.endswith('.mcap')),
                  key=lambda p: _natural_key(os.path.basename(p)))


def bag_files(path):
    """The .mcap files of a bag path (directory or file) and its metadata.yaml (or None)."""
    if not isinstance(path, (str, os.PathLike)):
        raise BagNotFoundError(f'bag path must be a path, got {path!r}')
    path = os.path.abspath(os.fspath(path))
    if not os.path.exists(path):
        raise BagNotFoundError(f'{path}: no such bag directory or file')
    if os.path.isfile(path):
        return [path], None
    if not os.path.isdir(path):
        raise BagNotFoundError(f'{path}: not a bag directory or .mcap file')
    present = _directory_mcaps(path)
    meta_path = os.path.join(path, METADATA_FILE)
    if os.path.lexists(meta_path):
        metadata, rel = read_metadata_yaml(meta_path, present)
        files = [os.path.normpath(os.path.join(path, r)) for r in rel]
        for f in files:
            if not os.path.isfile(f):
                unlisted = [p for p in present if p not in files]
                advice = (f'; the directory has {", ".join(os.path.basename(p) for p in unlisted)}'
                          f' that it does not list: metadata.yaml is stale or wrong; read a '
                          f'file directly, or rewrite the bag with: scripts/bag_info.sh '
                          f'{unlisted[0]} --recover NEW_BAG' if unlisted else '')
                raise BagNotFoundError(f'{f}: listed in {meta_path} but missing{advice}')
        return files, metadata
    if not present:
        raise BagNotFoundError(f'{path}: directory holds no .mcap file and no {METADATA_FILE}')
    return present, None


def _limited(items, limit=4):
    """'a; b; c; and 3 more' (warnings stay one readable line)."""
    shown = '; '.join(items[:limit])
    return shown + (f'; and {len(items) - limit} more' if len(items) > limit else '')


def metadata_disagreements(metadata, topics, message_count):
    """How a metadata.yaml mapping disagrees with what the .mcap files hold (pure).

    topics: name -> TopicInfo read from the files. Returns a list of short texts; empty
    when the two agree. The files are the record; metadata.yaml is their index.
    """
    problems = []
    version = metadata.get('version')
    if isinstance(version, int) and version > METADATA_VERSION:
        problems.append(f'version {version} is newer than {METADATA_VERSION}, the newest '
                        f'this reader knows')
    listed = {}
    entries = metadata.get('topics_with_message_count')
    if not isinstance(entries, list):
        problems.append('no topics_with_message_count list')
        entries = []
    for entry in entries:
        meta = entry.get('topic_metadata') if isinstance(entry, dict) else None
        if not isinstance(meta, dict) or not isinstance(meta.get('name'), str):
            problems.append(f'unreadable topic entry {entry!r:.60}')
            continue
        listed[meta['name']] = (meta.get('type'), entry.get('message_count'))
    missing = sorted(set(topics) - set(listed))
    extra = sorted(set(listed) - set(topics))
    if missing:
        problems.append(f'topics in the files but not listed: {_limited(missing)}')
    if extra:
        problems.append(f'listed topics the files do not have: {_limited(extra)}')
    types = [f'{name} is {topics[name].type}, listed as {listed[name][0]!r}'
             for name in sorted(set(topics) & set(listed)) if listed[name][0] != topics[name].type]
    if types:
        problems.append(f'types differ: {_limited(types)}')
    counts = [f'{name} has {topics[name].count}, listed {listed[name][1]!r}'
              for name in sorted(set(topics) & set(listed))
              if listed[name][1] != topics[name].count]
    if counts:
        problems.append(f'message counts differ: {_limited(counts)}')
    total = metadata.get('message_count')
    if total != message_count and not counts:
        problems.append(f'message_count is {total!r}, the files hold {message_count}')
    return problems


class BagReader:
    """A validated bag: ``.topics`` (name -> TopicInfo) and ``.messages(topics)``.

    ``warnings``: one line each for what was read around (a missing or disagreeing
    metadata.yaml); ``damage``: what ``allow_truncated`` / ``salvage`` read around in
    each file (truncation, skipped chunks). Errors carry the recovery command.
    """

    def __init__(self, path, allow_truncated=False, salvage=False):
        self.path = os.path.abspath(os.fspath(path)) if isinstance(path, (str, os.PathLike)) \
            else path
        paths, self.metadata_yaml = bag_files(path)
        self.files = []
        for file_path in paths:
            try:
                self.files.append(McapFile(file_path, allow_truncated, salvage))
            except BagFormatError as exc:
                if not (isinstance(exc, BagTruncatedError) or exc.offset):
                    raise           # not an MCAP file at all: nothing to recover
                raise type(exc)(f'{exc}; {recovery_hint(self.path)}', offset=exc.offset) \
                    from exc
        self.topics = self._collect_topics()
        self.warnings = self._warnings()

    def _warnings(self):
        if self.metadata_yaml is None:
            if os.path.isdir(self.path):
                return [f'{self.path}: no {METADATA_FILE} (a recorder that was killed '
                        f'writes none): read the .mcap files alone']
            return []
        if not self.complete:       # the counts cannot agree: say only what is left
            listed = self.metadata_yaml.get('message_count')
            return [f'{os.path.join(self.path, METADATA_FILE)} lists {listed!r} messages; '
                    f'{self.message_count} are readable in the damaged .mcap files']
        problems = metadata_disagreements(self.metadata_yaml, self.topics,
                                          self.message_count)
        if not problems:
            return []
        return [f'{os.path.join(self.path, METADATA_FILE)} disagrees with the .mcap files, '
                f'which are what is read: {_limited(problems)}']

    @property
    def damage(self):
        """[(file path, text)] of everything read around, truncation included."""
        notes = []
        for f in self.files:
            notes += [(f.path, text) for text in f.damage]
            if f.truncation:
                notes.append((f.path, f.truncation.split(': ', 1)[1]
                              if f.truncation.startswith(f.path) else f.truncation))
        return notes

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
                except (ValueError, TypeError, KeyError, AttributeError,
                        yaml.YAMLError) as exc:
                    raise BagFormatError(
                        f'{f.path}: channel {channel.topic}: bad offered_qos_profiles: '
                        f'{type(exc).__name__}: {exc}') from exc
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
        """True if every file ends with its footer and nothing was read around."""
        return all(f.truncation is None and not f.damage for f in self.files)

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


def open_bag(path, allow_truncated=False, salvage=False):
    """Open and validate a bag directory or .mcap file -> BagReader."""
    return BagReader(path, allow_truncated=allow_truncated, salvage=salvage)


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
