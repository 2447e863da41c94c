"""A run in a bag: RunResult to the topics the node graph publishes, and back (docs/bags.md).

The offline simulator's runs are written as the graph would have published them, and any bag
of the graph (lockstep or real time) reads back into the same RunResult, so every report
works on both. The container format is io/mcap_ros2.py's.
"""
import json

import numpy as np

from exo_rmrctc.core import safety
from exo_rmrctc.core.result import RunResult
from exo_rmrctc.io import cdr
from exo_rmrctc.io import tf
from exo_rmrctc.io.mcap_ros2 import BagWriter
from exo_rmrctc.io.mcap_ros2 import DEFAULT_CHUNK_SIZE
from exo_rmrctc.io.mcap_ros2 import metadata_records
from exo_rmrctc.io.mcap_ros2 import read_messages
from exo_rmrctc.io.topics import by_name
from exo_rmrctc.io.topics import COMMANDS
from exo_rmrctc.io.topics import FRICTION
from exo_rmrctc.io.topics import JOINT_STATES
from exo_rmrctc.io.topics import layout
from exo_rmrctc.io.topics import MODEL_FIELDS
from exo_rmrctc.io.topics import MODEL_STATE
from exo_rmrctc.io.topics import offered_qos_yaml
from exo_rmrctc.io.topics import REFERENCE
from exo_rmrctc.io.topics import REFERENCE_FIELDS
from exo_rmrctc.io.topics import ROBOT_DESCRIPTION
from exo_rmrctc.io.topics import TF
from exo_rmrctc.io.topics import TF_RATE_HZ
from exo_rmrctc.io.topics import TF_STATIC

__all__ = ['write_run', 'read_run', 'state_to_command_latencies', 'run_metadata']

# A reference or model sample older than this many periods of its stream is a gap: no row
# is compared against its extrapolation.
GAP_PERIODS = 1.5
# N m: no actuator comes near it; a larger command is garbage (the plant drops it too)
MAX_COMMAND = 1e6


def run_metadata(path):
    """(run meta from an offline run, the recorder's metadata) of a bag."""
    meta, recording = {}, {}
    for name, values in metadata_records(path):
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
    meta, recording = run_metadata(path)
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
    _meta, recording = run_metadata(path)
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
