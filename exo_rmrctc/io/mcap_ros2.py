"""MCAP files as rosbag2 writes them: the container of every bag of this package.

Format (what ``ros2 bag info/play`` on Jazzy and Foxglove read): profile ``ros2``; one schema
per type, encoding ``ros2msg``, holding the type's .msg text followed by each dependency as a
line of 80 ``=``, ``MSG: pkg/Type`` and its text; channels with message encoding ``cdr`` and
metadata ``offered_qos_profiles`` (rosbag2's QoS YAML) and ``topic_type_hash`` (RIHS01); log
time = receive time, publish time = send time, both ns, and sequence 0, as rosbag2's MCAP
storage writes them; at the end a ``rosbag2`` Metadata record (``serialized_metadata``: the
bag's metadata.yaml content, and ``ROS_DISTRO``). The message definitions come from the
installed interface packages (``<prefix>/share/<pkg>/msg/<Type>.msg``), found through
AMENT_PREFIX_PATH and the running interpreter's prefix, so a ROS 2 install and the virtual
environment give the same text; tf2_msgs/TFMessage, which is not installable here, is
defined in ``io/tf.py``. What a run's topics mean is io/run_bag.py's.
"""
import json
import os
import pathlib
import re
import sys

from mcap.reader import make_reader
from mcap.records import Metadata
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType
from mcap.writer import Writer
import yaml

from exo_rmrctc import __version__
from exo_rmrctc.io import tf
from exo_rmrctc.io.bag_reader import BagReader
from exo_rmrctc.io.bag_reader import MAGIC
from exo_rmrctc.io.topics import qos_yaml

__all__ = ['BagWriter', 'MAGIC', 'message_definition', 'type_hash', 'read_messages', 'recover',
           'metadata_records', 'DEFAULT_CHUNK_SIZE']

DEFAULT_CHUNK_SIZE = 256 * 1024
_BUILTINS = {'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16',
             'int32', 'uint32', 'int64', 'uint64', 'string', 'wstring'}
_SEPARATOR = '=' * 80
# message definitions that no installed package provides
_EMBEDDED = {('tf2_msgs', 'TFMessage'): tf.TF_MESSAGE_DEFINITION}
# rosbag2's metadata format: version 8 keeps the QoS enums numeric, as the channels'
# offered_qos_profiles are written; Jazzy reads it
ROSBAG2_VERSION = 8
ROS_DISTRO = 'jazzy'


def _prefixes():
    paths = [p for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
    return paths + [sys.prefix]


def _interface_text(pkg, name):
    if (pkg, name) in _EMBEDDED:
        return _EMBEDDED[(pkg, name)]
    return _interface_file(pkg, name, '.msg').read_text()


def _interface_file(pkg, name, suffix):
    for prefix in _prefixes():
        path = pathlib.Path(prefix) / 'share' / pkg / 'msg' / f'{name}{suffix}'
        if path.is_file():
            return path
    raise FileNotFoundError(f'no {pkg}/msg/{name}{suffix} under {_prefixes()} '
                            '(is the ROS 2 interface package installed?)')


def _split(type_name):
    parts = type_name.split('/')
    if len(parts) == 3 and parts[1] == 'msg':
        return parts[0], parts[2]
    if len(parts) == 2:
        return parts[0], parts[1]
    raise ValueError(f'message type must be pkg/msg/Type (type: {type_name!r})')


def _dependencies(pkg, text):
    deps = []
    for line in text.splitlines():
        fields = line.split('#', 1)[0].split()
        if len(fields) < 2 or '=' in fields[1] or (len(fields) > 2 and fields[2][0] == '='):
            continue   # blank, comment, or a constant ("int8 FOO=1")
        base = re.sub(r'\[.*\]$', '', fields[0])
        base = re.sub(r'<=\d+$', '', base)
        if base in _BUILTINS:
            continue
        if base == 'Header':
            deps.append(('std_msgs', 'Header'))
        elif '/' in base:
            deps.append(_split(base))
        else:
            deps.append((pkg, base))
    return deps


def message_definition(type_name):
    """rosbag2's ros2msg schema text of a message type, dependencies appended depth-first."""
    pkg, name = _split(type_name)
    text = _interface_text(pkg, name)
    parts = [text]
    seen = {(pkg, name)}
    stack = list(reversed(_dependencies(pkg, text)))
    while stack:
        dep = stack.pop()
        if dep in seen:
            continue
        seen.add(dep)
        dep_text = _interface_text(dep[0], dep[1])
        parts.append(f'{_SEPARATOR}\nMSG: {dep[0]}/{dep[1]}\n{dep_text}')
        stack.extend(reversed(_dependencies(dep[0], dep_text)))
    return '\n'.join(p.rstrip('\n') for p in parts) + '\n'


def type_hash(type_name):
    """The RIHS01 type hash from the interface package's type description."""
    pkg, name = _split(type_name)
    try:
        desc = json.loads(_interface_file(pkg, name, '.json').read_text())
    except FileNotFoundError:
        return ''
    full = f'{pkg}/msg/{name}'
    for entry in desc.get('type_hashes', []):
        if entry.get('type_name') == full:
            return entry.get('hash_string', '')
    return ''


def rosbag2_metadata(name, topics, counts, first_ns, last_ns, custom_data):
    """rosbag2_bagfile_information of a one-file MCAP bag: topics {topic: (type, offered QoS
    YAML, type hash)}, counts {topic: messages}, first and last log times (ns)."""
    start = first_ns or 0
    duration = (last_ns or 0) - start
    count = sum(counts.values())
    listed = [{'topic_metadata': {'name': topic, 'type': type_name,
                                  'serialization_format': 'cdr',
                                  'offered_qos_profiles': qos,
                                  'type_description_hash': digest},
               'message_count': counts.get(topic, 0)}
              for topic, (type_name, qos, digest) in topics.items()]
    return {'version': ROSBAG2_VERSION, 'storage_identifier': 'mcap',
            'duration': {'nanoseconds': duration},
            'starting_time': {'nanoseconds_since_epoch': start},
            'message_count': count, 'topics_with_message_count': listed,
            'compression_format': '', 'compression_mode': '', 'relative_file_paths': [name],
            'files': [{'path': name, 'starting_time': {'nanoseconds_since_epoch': start},
                       'duration': {'nanoseconds': duration}, 'message_count': count}],
            'custom_data': dict(custom_data), 'ros_distro': ROS_DISTRO}


def rosbag2_record(info):
    """The values of the ``rosbag2`` Metadata record for rosbag2_metadata's `info`."""
    return {'serialized_metadata': yaml.safe_dump(info, sort_keys=False),
            'ROS_DISTRO': ROS_DISTRO}


class BagWriter:
    """An MCAP file in rosbag2's layout. Messages are CDR bytes, written as given.

    chunk_size bounds what a crash can lose: a chunk is written when it fills, and the file
    is flushed to the operating system as soon as the writer has written anything, so a
    killed process loses only the chunk it was filling (docs/bags.md). custom_data: strings
    for the rosbag2 record's custom_data, as ``ros2 bag record --custom-data`` gives them.
    """

    def __init__(self, path, chunk_size=DEFAULT_CHUNK_SIZE, compression='zstd',
                 custom_data=None):
        self.path = pathlib.Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = open(self.path, 'wb')
        kinds = {'zstd': CompressionType.ZSTD, 'lz4': CompressionType.LZ4,
                 'none': CompressionType.NONE}
        if compression not in kinds:
            raise ValueError(f'compression must be one of {sorted(kinds)} '
                             f'(compression: {compression!r})')
        self._writer = Writer(self._file, chunk_size=chunk_size, compression=kinds[compression])
        self._writer.start(profile='ros2', library=f'exo_rmrctc {__version__}')
        self._schemas = {}
        self._channels = {}
        self._topics = {}              # topic -> (type, qos yaml, type hash)
        self._counts = {}
        self._first_ns = None
        self._last_ns = None
        self.custom_data = {str(k): str(v) for k, v in (custom_data or {}).items()}
        self.closed = False

    def add_topic(self, topic, type_name, qos=None):
        """Register a topic (idempotent); qos: rosbag2 QoS YAML text (default: reliable)."""
        if topic in self._channels:
            return self._channels[topic]
        if type_name not in self._schemas:
            self._schemas[type_name] = self._writer.register_schema(
                name=type_name, encoding='ros2msg',
                data=message_definition(type_name).encode('utf-8'))
        metadata = {'offered_qos_profiles': qos or qos_yaml()}
        digest = type_hash(type_name)
        if digest:
            metadata['topic_type_hash'] = digest
        channel = self._writer.register_channel(topic=topic, message_encoding='cdr',
                                                schema_id=self._schemas[type_name],
                                                metadata=metadata)
        self._channels[topic] = channel
        self._topics[topic] = (type_name, metadata['offered_qos_profiles'], digest)
        self._counts[topic] = 0
        return channel

    def write(self, topic, data, log_time_ns, publish_time_ns=None):
        """One message: log time = when it was received, publish time = when it was sent
        (default: the log time), both ns."""
        log_time_ns = int(log_time_ns)
        self._counts[topic] += 1
        if self._first_ns is None or log_time_ns < self._first_ns:
            self._first_ns = log_time_ns
        if self._last_ns is None or log_time_ns > self._last_ns:
            self._last_ns = log_time_ns
        self._writer.add_message(channel_id=self._channels[topic], log_time=log_time_ns,
                                 data=data,
                                 publish_time=int(log_time_ns if publish_time_ns is None
                                                  else publish_time_ns),
                                 sequence=0)
        # hand a completed chunk to the operating system at once (a no-op between chunks)
        self._file.flush()

    def add_metadata(self, name, values):
        self._writer.add_metadata(name=name, data={k: str(v) for k, v in values.items()})

    def rosbag2_metadata(self):
        """The bag's metadata.yaml content (rosbag2_bagfile_information), as ``ros2 bag
        info`` reads it from the rosbag2 record."""
        return rosbag2_metadata(self.path.name, self._topics, self._counts, self._first_ns,
                                self._last_ns, self.custom_data)

    def close(self):
        if not self.closed:
            self.closed = True
            try:
                self.add_metadata('rosbag2', rosbag2_record(self.rosbag2_metadata()))
                self._writer.finish()
            finally:
                self._file.close()

    def abandon(self):
        """Close the file as it is, unfinished, after a write failed (a full disk, a lost
        mount): it reads back up to its last complete chunk, as a torn bag does, and
        `exo-rmrctc recover` rewrites it whole. The operating system's own error on the
        buffered rest is the one already met, and is not raised again."""
        if not self.closed:
            self.closed = True
            try:
                self._file.close()
            except OSError:
                pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def read_messages(path, topics=None, damage=None):
    """Yield (topic, type, log_time_ns, publish_time_ns, cdr bytes): in log-time order for a
    finished bag, in file order (the recorder's, its log-time order) up to the last complete
    chunk for one whose recorder was killed; a corrupted chunk is skipped (io/bag_reader.py).
    damage : a list that receives the read's io.bag_reader.Damage once it is complete."""
    reader = BagReader(path, topics)
    for schema, channel, message in reader:
        yield (channel.topic, schema.name if schema else '', message.log_time,
               message.publish_time, message.data)
    if damage is not None:
        damage.append(reader.damage)


def _iter_records(path, topics=None):
    """(schema, channel, message) of every readable message (io.bag_reader.BagReader)."""
    return iter(BagReader(path, topics))


def recover(path, out):
    """Rewrite a bag that was not finalised (its recorder killed) as a complete MCAP: every
    message up to the last complete chunk, with its schema, channel, QoS metadata and times,
    and a rosbag2 record for what it holds. Returns the number of messages written."""
    n = 0
    schemas, channels = {}, {}
    topics, counts = {}, {}
    first = last = None                   # log times, ns (kept as two: the bag may be long)
    with open(out, 'wb') as f:
        writer = Writer(f, compression=CompressionType.ZSTD)
        writer.start(profile='ros2', library=f'exo_rmrctc {__version__} (recover)')
        for schema, channel, message in _iter_records(path):
            if channel.id not in channels:
                sid = 0
                if schema is not None:
                    if schema.id not in schemas:
                        schemas[schema.id] = writer.register_schema(schema.name,
                                                                    schema.encoding,
                                                                    schema.data)
                    sid = schemas[schema.id]
                channels[channel.id] = writer.register_channel(
                    channel.topic, channel.message_encoding, sid, dict(channel.metadata))
                topics[channel.topic] = (schema.name if schema else '',
                                         channel.metadata.get('offered_qos_profiles', ''),
                                         channel.metadata.get('topic_type_hash', ''))
            writer.add_message(channels[channel.id], message.log_time, message.data,
                               message.publish_time, message.sequence)
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
            first = message.log_time if first is None else min(first, message.log_time)
            last = message.log_time if last is None else max(last, message.log_time)
            n += 1
        custom = {}
        for name, values in metadata_records(path):
            if name == 'rosbag2':          # a finalised source: its record is rewritten below
                custom = _custom_data(values.get('serialized_metadata', ''))
                continue
            writer.add_metadata(name, values)
        writer.add_metadata('rosbag2', rosbag2_record(rosbag2_metadata(
            pathlib.Path(out).name, topics, counts, first, last, custom)))
        writer.add_metadata('exo_rmrctc_recovery', {'source': str(path), 'messages': str(n)})
        writer.finish()
    return n


def _custom_data(serialized):
    """The custom_data of a rosbag2 record's YAML; {} for one that a damaged bag garbled
    (metadata records carry no CRC of their own)."""
    try:
        record = yaml.safe_load(serialized)
    except yaml.YAMLError:
        return {}
    custom = record.get('custom_data') if isinstance(record, dict) else None
    return custom if isinstance(custom, dict) else {}


def metadata_records(path):
    """Every readable Metadata record (name, dict), from the index or, for a bag that was
    not finalised, by reading the stream up to its torn end."""
    with open(path, 'rb') as f:
        try:
            if make_reader(f).get_summary() is not None:
                f.seek(0)
                return [(r.name, dict(r.metadata)) for r in make_reader(f).iter_metadata()]
        except Exception:          # noqa: BLE001 - a torn file may fail in many ways
            pass
        f.seek(0)
        out = []
        try:
            for record in StreamReader(f, skip_magic=False).records:
                if isinstance(record, Metadata):
                    out.append((record.name, dict(record.metadata)))
        except Exception:          # noqa: BLE001 - the torn end of a killed recording
            pass
        return out
