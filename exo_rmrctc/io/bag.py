"""MCAP bags as rosbag2 writes them, and RunResult <-> bag.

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
defined in ``io/tf.py``.
"""
import json
import os
import pathlib
import re
import sys

from mcap.reader import make_reader
from mcap.reader import NonSeekingReader
from mcap.records import Metadata
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType
from mcap.writer import Writer
import numpy as np
import yaml

from exo_rmrctc import __version__
from exo_rmrctc.core import safety
from exo_rmrctc.core.result import RunResult
from exo_rmrctc.io import cdr
from exo_rmrctc.io import tf
from exo_rmrctc.io.topics import by_name
from exo_rmrctc.io.topics import COMMANDS
from exo_rmrctc.io.topics import FRICTION
from exo_rmrctc.io.topics import JOINT_STATES
from exo_rmrctc.io.topics import layout
from exo_rmrctc.io.topics import MODEL_FIELDS
from exo_rmrctc.io.topics import MODEL_STATE
from exo_rmrctc.io.topics import offered_qos_yaml
from exo_rmrctc.io.topics import qos_yaml
from exo_rmrctc.io.topics import REFERENCE
from exo_rmrctc.io.topics import REFERENCE_FIELDS
from exo_rmrctc.io.topics import ROBOT_DESCRIPTION
from exo_rmrctc.io.topics import TF
from exo_rmrctc.io.topics import TF_RATE_HZ
from exo_rmrctc.io.topics import TF_STATIC

__all__ = ['BagWriter', 'message_definition', 'type_hash', 'write_run', 'read_run',
           'read_messages', 'recover', 'state_to_command_latencies', 'DEFAULT_CHUNK_SIZE']

DEFAULT_CHUNK_SIZE = 256 * 1024
# A reference or model sample older than this many periods of its stream is a gap: no row
# is compared against its extrapolation.
GAP_PERIODS = 1.5
# N m: no actuator comes near it; a larger command is garbage (the plant drops it too)
MAX_COMMAND = 1e6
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
            self.add_metadata('rosbag2', rosbag2_record(self.rosbag2_metadata()))
            self._writer.finish()
            self._file.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def read_messages(path, topics=None):
    """Yield (topic, type, log_time_ns, publish_time_ns, cdr bytes) in log-time order.

    A bag whose recorder was killed (no summary, the last chunk cut short) is read in file
    order, which is the recorder's log-time order, up to the last complete chunk."""
    for schema, channel, message in _iter_records(path, topics):
        yield (channel.topic, schema.name if schema else '', message.log_time,
               message.publish_time, message.data)


def _iter_records(path, topics=None):
    """(schema, channel, message) of every readable message."""
    with open(path, 'rb') as f:
        reader = make_reader(f)
        try:
            summary = reader.get_summary()
        except Exception:          # noqa: BLE001 - a torn file may fail in many ways
            summary = None
        if summary is not None and summary.chunk_indexes:
            yield from reader.iter_messages(topics=topics, log_time_order=True)
            return
        f.seek(0)
        it = NonSeekingReader(f, validate_crcs=True).iter_messages(topics=topics,
                                                                 log_time_order=False)
        while True:
            try:
                yield next(it)
            except StopIteration:
                return
            except Exception:      # noqa: BLE001 - the torn end of a killed recording
                return


def recover(path, out):
    """Rewrite a bag that was not finalised (its recorder killed) as a complete MCAP: every
    message up to the last complete chunk, with its schema, channel, QoS metadata and times,
    and a rosbag2 record for what it holds. Returns the number of messages written."""
    n = 0
    schemas, channels = {}, {}
    topics, counts, times = {}, {}, []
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
            times.append(message.log_time)
            n += 1
        custom = {}
        for name, values in _metadata_records(path):
            if name == 'rosbag2':          # a finalised source: its record is rewritten below
                custom = yaml.safe_load(values.get('serialized_metadata', '')) or {}
                custom = custom.get('custom_data') or {}
                continue
            writer.add_metadata(name, values)
        writer.add_metadata('rosbag2', rosbag2_record(rosbag2_metadata(
            pathlib.Path(out).name, topics, counts, min(times, default=None),
            max(times, default=None), custom)))
        writer.add_metadata('exo_rmrctc_recovery', {'source': str(path), 'messages': str(n)})
        writer.finish()
    return n


def _metadata_records(path):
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


def _read_metadata(path):
    """(run meta from an offline run, the recorder's metadata) of a bag."""
    meta, recording = {}, {}
    for name, values in _metadata_records(path):
        if name == 'exo_rmrctc':
            meta = json.loads(values.get('meta', '{}'))
        elif name == 'exo_rmrctc_recording':
            recording = values
    return meta, recording


def _ns(t):
    return int(round(float(t) * 1e9))


def write_run(result, path, chunk_size=DEFAULT_CHUNK_SIZE, robot_description=None):
    """Write a RunResult as the node graph would have published it (docs/bags.md).

    robot_description: the plant's URDF; with it the bag also holds /robot_description,
    /tf_static and /tf (TF_RATE_HZ), so that a viewer draws the leg. Stamps are the run's
    simulation time, from 0, as in a lockstep recording (docs/bags.md says why).
    """
    names = list(result.joint_names)
    n_j = len(names)
    written = [JOINT_STATES, COMMANDS, REFERENCE]
    has_model = bool(np.isfinite(result.tau_model).any())
    has_friction = bool(np.isfinite(result.tau_friction).any())
    if has_model:
        written.append(MODEL_STATE)
    if has_friction:
        written.append(FRICTION)
    transforms = None
    if robot_description is not None:
        transforms = tf.JointStateTf(robot_description, TF_RATE_HZ)
        written += [ROBOT_DESCRIPTION, TF_STATIC, TF]
    base = result.meta.get('base_period_s', float(result.t[1] - result.t[0]))
    ratio = int(round(result.meta.get('model_period_s', base) / base))
    ref_dims = layout(REFERENCE_FIELDS, n_j)
    model_dims = layout(MODEL_FIELDS, n_j)
    joint_dims = layout((), n_j)
    custom = {'exo_rmrctc_clock': 'offline'}
    if 'wall_start_ns' in result.meta:
        custom['wall_start_ns'] = result.meta['wall_start_ns']
    with BagWriter(path, chunk_size=chunk_size, custom_data=custom) as bag:
        for topic in written:
            bag.add_topic(topic, by_name(topic).type, offered_qos_yaml(topic))
        bag.add_metadata('exo_rmrctc', {'meta': json.dumps(result.meta, default=str)})
        if transforms is not None:
            start = _ns(result.t[0])
            bag.write(ROBOT_DESCRIPTION, cdr.encode_string(robot_description), start)
            bag.write(TF_STATIC, transforms.static_message(start), start)
        previous = np.zeros(n_j)
        for k, t in enumerate(result.t):
            stamp = _ns(t)
            bag.write(REFERENCE, cdr.encode_float64_multi_array(
                np.concatenate([[t], result.q_ref[k], result.qd_ref[k], result.qdd_ref[k]]),
                ref_dims, data_offset=1), stamp)
            if has_model and k % ratio == 0:
                bag.write(MODEL_STATE, cdr.encode_float64_multi_array(
                    np.concatenate([[t], result.q_model[k], result.qd_model[k],
                                    result.qdd_model[k], result.tau_model[k]]),
                    model_dims, data_offset=1), stamp)
            bag.write(JOINT_STATES, cdr.encode_joint_state(
                stamp, names, result.q[k], result.qd[k], previous), stamp)
            if transforms is not None:
                message = transforms.message(stamp, names, result.q[k])
                if message is not None:
                    bag.write(TF, message, stamp)
            bag.write(COMMANDS,
                      cdr.encode_float64_multi_array(result.tau_cmd[k]), stamp)
            if has_friction:
                bag.write(FRICTION, cdr.encode_float64_multi_array(
                    np.concatenate([[t], result.tau_friction[k]]), joint_dims, data_offset=1),
                    stamp)
            applied = result.tau_applied[k]
            previous = np.where(np.isfinite(applied), applied, 0.0)


def read_run(path):
    """A RunResult from a bag: the plant's /joint_states stamps are the time base.

    Row k takes the command computed from state k: in a lockstep recording (one command per
    state, in order) the k-th command; otherwise the first command logged at or after the
    state's stamp and before the next state's. It takes the latest reference, model tick and
    friction sample at or before the stamp; references and ticks are extrapolated to the stamp
    with their acceleration, as the joint controller does, but never across a gap in their
    stream: a row whose latest sample is older than GAP_PERIODS of the stream's own period
    has no reference (NaN; counted in meta['rows_without_fresh_reference']). Joints are
    matched by name. meta['recording'] holds each topic's coverage from the recorder's
    counts, where the bag has them.
    """
    states, commands, refs, ticks, frictions = [], [], [], [], []
    stamped = {REFERENCE: refs, MODEL_STATE: ticks,
               FRICTION: frictions}
    arrays = {topic: _ArrayStream() for topic in (*stamped, COMMANDS)}
    names = None
    codec = None
    dropped = 0
    for topic, _type, log_ns, _pub, data in read_messages(path):
        try:
            if topic == JOINT_STATES:
                if codec is None:
                    stamp, msg_names, pos, vel, eff = cdr.decode_joint_state(data)
                    if len(msg_names) and len(pos) == len(msg_names):
                        names = list(msg_names)
                        codec = cdr.JointStateCodec(names)
                else:
                    stamp, msg_names, pos, vel, eff = codec.decode(data)
            elif topic in arrays:
                offset, values = arrays[topic].decode(data)
        except cdr.MALFORMED:
            dropped += 1
            continue
        if topic == JOINT_STATES:
            # what the joint controller would drop is not part of the run: a bag may hold
            # garbage that was injected into the graph (test/graph/test_faults.py). Values
            # and stamps are checked below for all rows at once.
            if names is None:
                dropped += 1
                continue
            if msg_names is not None:         # not the codec's layout: match the names
                order = safety.match_names(names, msg_names)
                if order is None or not (len(pos) == len(vel) == len(eff) == len(names)):
                    dropped += 1
                    continue
                pos, vel, eff = pos[order], vel[order], eff[order]
            states.append((stamp, pos, vel, eff))
        elif topic == COMMANDS:
            commands.append((log_ns, values))
        elif topic in stamped:
            if len(values) <= offset or not np.all(np.isfinite(values)):
                dropped += 1
                continue
            stamped[topic].append((_ns(values[0]), values[offset:]))
    states, rejected = _valid_states(states)
    dropped += rejected
    if not states:
        raise ValueError(f'{path}: no valid /joint_states messages')
    n_j = len(names)
    # what the plant would drop is not part of the run either
    commands = [c for c in commands if safety.check_array(c[1], n_j, MAX_COMMAND) is None]
    refs = _valid_samples(refs, 3 * n_j)
    ticks = _valid_samples(ticks, 4 * n_j)
    frictions = _valid_samples(frictions, n_j)
    n_j = len(names)
    t_ns = np.array([s[0] for s in states], dtype=np.int64)
    meta, recording = _read_metadata(path)
    result = RunResult.allocate((t_ns - t_ns[0]) / 1e9, names, meta=meta)
    result.meta['bag'] = str(path)
    result.meta['dropped_messages'] = dropped
    result.meta['recording_clock'] = recording.get('clock', 'offline')
    result.meta['t0_ns'] = int(t_ns[0])
    result.q[:] = [s[1] for s in states]
    result.qd[:] = [s[2] for s in states]
    result.tau_applied[:-1] = [s[3] for s in states[1:]]
    if commands and recording.get('clock') == 'sim':
        n = min(len(commands), len(states))
        result.tau_cmd[:n] = [c[1] for c in commands[:n]]
    elif commands:
        c_t = np.array([c[0] for c in commands], dtype=np.int64)
        idx = np.searchsorted(c_t, t_ns, side='left')
        ok = idx < len(commands)
        ok[:-1] &= idx[:-1] < np.searchsorted(c_t, t_ns[1:], side='left')
        values = np.array([c[1] for c in commands])
        result.tau_cmd[ok] = values[idx[ok]]
    stale = np.zeros(len(t_ns), dtype=bool)
    for samples, fill in ((refs, _fill_reference), (ticks, _fill_model),
                          (frictions, _fill_friction)):
        if samples:
            s_t = np.array([s[0] for s in samples], dtype=np.int64)
            idx = np.searchsorted(s_t, t_ns, side='right') - 1
            ok = idx >= 0
            if fill is not _fill_friction and len(s_t) > 1:
                period = np.median(np.diff(s_t))
                fresh = t_ns - s_t[np.maximum(idx, 0)] <= GAP_PERIODS * period
                stale |= ok & ~fresh
                ok &= fresh
            fill(result, ok, np.array([s[1] for s in samples]), idx[ok],
                 (t_ns[ok] - s_t[idx[ok]]) / 1e9, n_j)
    result.meta['rows_without_fresh_reference'] = int(stale.sum())
    result.meta['recording'] = _coverage(recording)
    return result


def state_to_command_latencies(path):
    """The state-to-command latencies (s, one per command) a real-time bag records.

    Each message's publish time is its sender's source timestamp (the clock of the host it
    ran on), so a command's latency is its publish time minus that of the newest
    /joint_states published before it: the time from the plant sending a state to the
    joint controller sending the command it computed. Bags on simulated time (offline,
    lockstep) have no such delays: ValueError.
    """
    _meta, recording = _read_metadata(path)
    if recording.get('clock') != 'wall':
        raise ValueError(f'delays come from a real-time bag only (clock: '
                         f'{recording.get("clock", "offline")!r} in {path})')
    sent = {JOINT_STATES: [], COMMANDS: []}
    for topic, _type, _log, pub_ns, _data in read_messages(path, topics=list(sent)):
        sent[topic].append(pub_ns)
    states = np.sort(np.asarray(sent[JOINT_STATES], dtype=np.int64))
    commands = np.sort(np.asarray(sent[COMMANDS], dtype=np.int64))
    newest = np.searchsorted(states, commands, side='right') - 1
    answered = newest >= 0
    if not answered.any():
        raise ValueError(f'no command after a state in {path} (commands: {commands.size})')
    return (commands[answered] - states[newest[answered]]) * 1e-9


def _coverage(recording):
    """{topic: {received, lost, coverage}} from the recorder's counts ('received T', 'lost T')."""
    out = {}
    for key, value in recording.items():
        if not key.startswith('received '):
            continue
        topic = key[len('received '):]
        received = int(value)
        lost = recording.get(f'lost {topic}', 'n/a')
        if str(lost).isdigit() and received + int(lost):
            share = f'{100.0 * received / (received + int(lost)):.2f} %'
        else:
            share = f'lost: {lost}'
        out[topic] = {'received': received, 'lost': lost, 'coverage': share}
    return out


def _valid_states(states):
    """(the states the joint controller would accept, how many it would drop): finite, in
    range (safety.check_values' bounds) and stamps moving forward."""
    if not states:
        return [], 0
    q = np.array([s[1] for s in states])
    qd = np.array([s[2] for s in states])
    good = (np.isfinite(q).all(axis=1) & np.isfinite(qd).all(axis=1)
            & (np.abs(q) <= safety.MAX_POSITION).all(axis=1)
            & (np.abs(qd) <= safety.MAX_VELOCITY).all(axis=1))
    out = []
    for state, ok in zip(states, good):
        if ok and (not out or state[0] > out[-1][0]):
            out.append(state)
    return out, len(states) - len(out)


class _ArrayStream:
    """Float64MultiArray messages of one topic: (data_offset, values), decoded through a byte
    template of the layout the stream had last (one layout per stream, as a rule)."""

    def __init__(self):
        self.codec = None
        self.offset = 0

    def decode(self, data):
        values = None if self.codec is None else self.codec.decode_same_layout(data)
        if values is not None:
            return self.offset, values
        dims, self.offset, values = cdr.decode_float64_multi_array(data)
        self.codec = cdr.ArrayCodec(len(values), dims, self.offset)
        return self.offset, values


def _valid_samples(samples, width):
    """The (stamp, values) samples the nodes would accept: the right width, finite, in range
    (the model node's bound) and stamps moving forward."""
    sized = [(stamp, values) for stamp, values in samples if len(values) == width]
    if not sized:
        return []
    block = np.array([values for _stamp, values in sized])
    good = np.isfinite(block).all(axis=1) & (np.abs(block) <= 1e6).all(axis=1)
    out = []
    for (stamp, values), ok in zip(sized, good):
        if ok and (not out or stamp > out[-1][0]):
            out.append((stamp, values))
    return out


def _fill_reference(result, ok, values, idx, age, n):
    q, qd, qdd = (values[idx, i * n:(i + 1) * n] for i in range(3))
    dt = age[:, None]
    result.q_ref[ok] = q + qd * dt + 0.5 * qdd * dt * dt
    result.qd_ref[ok] = qd + qdd * dt
    result.qdd_ref[ok] = qdd


def _fill_model(result, ok, values, idx, age, n):
    q, qd, qdd, tau = (values[idx, i * n:(i + 1) * n] for i in range(4))
    dt = age[:, None]
    result.q_model[ok] = q + qd * dt + 0.5 * qdd * dt * dt
    result.qd_model[ok] = qd + qdd * dt
    result.qdd_model[ok] = qdd
    result.tau_model[ok] = tau


def _fill_friction(result, ok, values, idx, _age, n):
    result.tau_friction[ok] = values[idx, :n]
