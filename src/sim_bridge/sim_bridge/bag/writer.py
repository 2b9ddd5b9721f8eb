"""Write a bag directory the way ``ros2 bag record -s mcap`` (Jazzy) does.

Layout: ``<dir>/metadata.yaml`` (version 9) and ``<dir>/<dir_name>_<i>.mcap``. Each .mcap
has profile ``ros2``, one ``ros2msg`` schema per type, one ``cdr`` channel per topic with
``offered_qos_profiles`` and ``topic_type_hash`` metadata, chunk indexes, a Statistics
record and a ``rosbag2`` metadata record holding ``serialized_metadata``.
"""
import math
import os
import shutil

import yaml
from mcap.writer import CompressionType, Writer

from sim_bridge.bag import qos as bag_qos
from sim_bridge.bag import schema as bag_schema
from sim_bridge.bag.errors import BagError, BagExistsError

METADATA_FILE = 'metadata.yaml'
METADATA_VERSION = 9
COMPRESSIONS = {'none': CompressionType.NONE, 'zstd': CompressionType.ZSTD,
                'lz4': CompressionType.LZ4}
LIBRARY = 'sim_bridge.bag (mcap python writer)'


def bag_metadata(topics, files, ros_distro='jazzy'):
    """The ``rosbag2_bagfile_information`` mapping (metadata.yaml v9, without the top key).

    topics: list of dicts name, type, offered_qos_profiles, type_description_hash,
    message_count; files: list of dicts path, start_ns, end_ns, message_count.
    """
    counted = [f for f in files if f['message_count']]
    start = min((f['start_ns'] for f in counted), default=0)
    end = max((f['end_ns'] for f in counted), default=0)
    return {
        'version': METADATA_VERSION,
        'storage_identifier': 'mcap',
        'duration': {'nanoseconds': end - start},
        'starting_time': {'nanoseconds_since_epoch': start},
        'message_count': sum(f['message_count'] for f in files),
        'topics_with_message_count': [{
            'topic_metadata': {
                'name': t['name'], 'type': t['type'], 'serialization_format': 'cdr',
                'offered_qos_profiles': [bag_qos.normalize(p)
                                         for p in t['offered_qos_profiles']],
                'type_description_hash': t['type_description_hash']},
            'message_count': t['message_count']} for t in topics],
        'compression_format': '',
        'compression_mode': '',
        'relative_file_paths': [f['path'] for f in files],
        'files': [{
            'path': f['path'],
            'starting_time': {
                'nanoseconds_since_epoch': f['start_ns'] if f['message_count'] else 0},
            'duration': {
                'nanoseconds': (f['end_ns'] - f['start_ns']) if f['message_count'] else 0},
            'message_count': f['message_count']} for f in files],
        'custom_data': {},
        'ros_distro': ros_distro,
    }


def dump_metadata_yaml(info):
    """metadata.yaml text for a ``bag_metadata`` mapping."""
    return yaml.safe_dump({'rosbag2_bagfile_information': info}, sort_keys=False)


def _looks_like_bag_dir(path):
    names = os.listdir(path)
    return all(n == METADATA_FILE or n.endswith('.mcap') or n.endswith('.tmp')
               for n in names)


def prepare_output_dir(path, overwrite):
    """Create ``path`` for a new bag; refuse an existing path unless ``overwrite``.

    Even with ``overwrite`` only an empty directory or a bag directory (metadata.yaml and
    .mcap files only) is removed, never an arbitrary directory or file.
    """
    if not isinstance(path, (str, os.PathLike)) or not str(path):
        raise BagError(f'bag output path must be a non-empty path, got {path!r}')
    path = os.path.abspath(os.fspath(path))
    if os.path.lexists(path):
        if not overwrite:
            raise BagExistsError(
                f'{path}: output bag already exists; choose another path or set overwrite')
        if not os.path.isdir(path) or not _looks_like_bag_dir(path):
            raise BagExistsError(
                f'{path}: exists and is not a bag directory (only metadata.yaml and .mcap '
                f'files); refusing to overwrite it even with overwrite set')
        shutil.rmtree(path)
    os.makedirs(path)
    return path


class _Topic:
    def __init__(self, name, type_name, offered, type_hash, schema_text):
        self.name = name
        self.type = type_name
        self.offered = offered
        self.type_hash = type_hash
        self.schema_text = schema_text
        self.count = 0
        self.channel_id = None
        self.sequence = 0


class BagWriter:
    """Writes messages (already CDR-serialized bytes) into a new rosbag2 MCAP bag dir.

    Usage: ``w = BagWriter(path); w.add_topic('/a', 'std_msgs/msg/Float64', [qos]);
    w.write('/a', data, log_time_ns); w.close()``. ``flush()`` closes the current chunk
    and pushes it to the OS, so a later SIGKILL loses only what came after.
    """

    def __init__(self, path, *, compression='zstd', chunk_size=256 * 1024,
                 max_bag_size=0, max_bag_duration_ns=0, overwrite=False):
        if compression not in COMPRESSIONS:
            raise ValueError(f'compression {compression!r} must be one of {sorted(COMPRESSIONS)}')
        for name, value in (('chunk_size', chunk_size), ('max_bag_size', max_bag_size),
                            ('max_bag_duration_ns', max_bag_duration_ns)):
            if not isinstance(value, int) or isinstance(value, bool) or value < 0:
                raise ValueError(f'{name} must be an int >= 0, got {value!r}')
        if chunk_size == 0:
            raise ValueError('chunk_size must be > 0 [bytes]')
        self.path = prepare_output_dir(path, overwrite)
        self._name = os.path.basename(self.path)
        self._compression = COMPRESSIONS[compression]
        self._chunk_size = chunk_size
        self._max_size = max_bag_size
        self._max_duration = max_bag_duration_ns
        self._topics = {}
        self._files = []
        self._stream = None
        self._writer = None
        self._closed = False
        self._open_next_file()

    # -- topics and messages ---------------------------------------------------------
    def add_topic(self, name, type_name, offered_qos_profiles=(), type_hash=None,
                  schema_text=None):
        """Declare a topic before writing to it.

        The schema text and type hash come from the installed definitions unless given
        (recovery keeps the ones stored in the source bag).
        """
        self._check_open()
        if not isinstance(name, str) or not name.startswith('/'):
            raise ValueError(f'topic name must be an absolute name like "/a/b", got {name!r}')
        type_name = bag_schema.schema_name(type_name)
        offered = [bag_qos.normalize(p) for p in offered_qos_profiles]
        if name in self._topics:
            if self._topics[name].type != type_name:
                raise ValueError(f'topic {name} already has type {self._topics[name].type}, '
                                 f'not {type_name}')
            return
        text = bag_schema.schema_text(type_name) if schema_text is None else schema_text
        if type_hash is None:
            type_hash = bag_schema.type_hash(type_name)
        topic = _Topic(name, type_name, offered, type_hash, text)
        self._topics[name] = topic
        self._register(topic)

    def write(self, topic, data, log_time_ns, publish_time_ns=None):
        """Append one serialized message; log time [ns] is the receive time."""
        self._check_open()
        entry = self._topics.get(topic)
        if entry is None:
            raise KeyError(f'topic {topic!r} was not added to bag {self.path}')
        if not isinstance(data, (bytes, bytearray, memoryview)):
            raise TypeError(f'message data for {topic} must be bytes, got {type(data).__name__}')
        if not isinstance(log_time_ns, int) or isinstance(log_time_ns, bool) or log_time_ns < 0:
            raise ValueError(f'log_time_ns for {topic} must be an int >= 0, got {log_time_ns!r}')
        if publish_time_ns is None:
            publish_time_ns = log_time_ns
        current = self._files[-1]
        if (self._max_duration and current['message_count']
                and log_time_ns - current['start_ns'] >= self._max_duration):
            self._split()
            current = self._files[-1]
        self._writer.add_message(entry.channel_id, log_time_ns, bytes(data), publish_time_ns,
                                 entry.sequence)
        entry.sequence = (entry.sequence + 1) & 0xFFFFFFFF
        entry.count += 1
        if current['message_count'] == 0:
            current['start_ns'] = current['end_ns'] = log_time_ns
        else:
            current['start_ns'] = min(current['start_ns'], log_time_ns)
            current['end_ns'] = max(current['end_ns'], log_time_ns)
        current['message_count'] += 1
        if self._max_size and self._stream.tell() >= self._max_size:
            self._split()

    def flush(self):
        """Finish the open chunk and hand everything to the OS (survives SIGKILL)."""
        self._check_open()
        self._writer.flush()

    def close(self):
        """Finalize the current .mcap (summary, statistics, rosbag2 record) and metadata.yaml."""
        if self._closed:
            return
        self._finish_file()
        self._closed = True
        self._write_metadata_yaml()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    # -- state -------------------------------------------------------------------------
    @property
    def message_count(self):
        return sum(f['message_count'] for f in self._files)

    @property
    def files(self):
        """Absolute paths of the .mcap files written so far."""
        return [os.path.join(self.path, f['path']) for f in self._files]

    def metadata(self):
        """The bag's current metadata mapping (see ``bag_metadata``)."""
        topics = [{'name': t.name, 'type': t.type, 'offered_qos_profiles': t.offered,
                   'type_description_hash': t.type_hash, 'message_count': t.count}
                  for t in self._topics.values()]
        return bag_metadata(topics, self._files)

    # -- internals ---------------------------------------------------------------------
    def _check_open(self):
        if self._closed:
            raise BagError(f'bag {self.path} is closed')

    def _open_next_file(self):
        rel = f'{self._name}_{len(self._files)}.mcap'
        self._stream = open(os.path.join(self.path, rel), 'wb')
        self._writer = Writer(self._stream, chunk_size=self._chunk_size,
                              compression=self._compression, enable_data_crcs=True)
        self._writer.start(profile='ros2', library=LIBRARY)
        self._files.append({'path': rel, 'start_ns': 0, 'end_ns': 0, 'message_count': 0})
        self._schema_ids = {}
        for topic in self._topics.values():
            self._register(topic)

    def _register(self, topic):
        schema_id = self._schema_ids.get(topic.type)
        if schema_id is None:
            schema_id = self._writer.register_schema(
                name=topic.type, encoding='ros2msg', data=topic.schema_text.encode('utf-8'))
            self._schema_ids[topic.type] = schema_id
        topic.channel_id = self._writer.register_channel(
            topic=topic.name, message_encoding='cdr', schema_id=schema_id,
            metadata={'offered_qos_profiles': bag_qos.profiles_to_yaml(topic.offered),
                      'topic_type_hash': topic.type_hash})

    def _finish_file(self):
        # rosbag2's MetadataIo::serialize_metadata: the same YAML as metadata.yaml.
        self._writer.add_metadata('rosbag2',
                                  {'serialized_metadata': dump_metadata_yaml(self.metadata())})
        self._writer.finish()
        self._stream.flush()
        os.fsync(self._stream.fileno())
        self._stream.close()

    def _split(self):
        self._finish_file()
        self._open_next_file()
        self._write_metadata_yaml()

    def _write_metadata_yaml(self):
        target = os.path.join(self.path, METADATA_FILE)
        with open(target + '.tmp', 'w', encoding='utf-8') as handle:
            handle.write(dump_metadata_yaml(self.metadata()))
        os.replace(target + '.tmp', target)


def duration_to_ns(seconds):
    """[s] float -> [ns] int, rejecting NaN/inf/negative."""
    if isinstance(seconds, bool) or not isinstance(seconds, (int, float)) \
            or not math.isfinite(seconds) or seconds < 0:
        raise ValueError(f'duration must be a finite number >= 0 [s], got {seconds!r}')
    return int(round(seconds * 1e9))
