"""A run in a bag: RunResult to the topics the node graph publishes, and back (docs/bags.md).

The offline simulator's runs are written as the graph would have published them, and any bag
of the graph (lockstep or real time) reads back into the same RunResult, so every report
works on both. Which topic fills which RunResult field, and how its values are checked, is
the contract's (io/topics.py: each Field's `result`, bound and layout); the container format
is io/mcap_ros2.py's.
"""
import json
import time

import numpy as np

from exo_rmrctc.core.discrete import extrapolate
from exo_rmrctc.core.loops.plant import MAX_STEP
from exo_rmrctc.core.loops.timing import ModelGrid
from exo_rmrctc.core.model.kinematics import JOINT_NAMES
from exo_rmrctc.core.result import RunResult
from exo_rmrctc.core.safety import checks
from exo_rmrctc.io import cdr
from exo_rmrctc.io import tf
from exo_rmrctc.io.mcap_ros2 import BagWriter
from exo_rmrctc.io.mcap_ros2 import DEFAULT_CHUNK_SIZE
from exo_rmrctc.io.mcap_ros2 import metadata_records
from exo_rmrctc.io.mcap_ros2 import read_messages
from exo_rmrctc.io.topics import by_name
from exo_rmrctc.io.topics import COMMANDS
from exo_rmrctc.io.topics import joint_state_codec
from exo_rmrctc.io.topics import JOINT_STATES
from exo_rmrctc.io.topics import MODEL_STATE
from exo_rmrctc.io.topics import offered_qos_yaml
from exo_rmrctc.io.topics import ROBOT_DESCRIPTION
from exo_rmrctc.io.topics import STATE_FRAME
from exo_rmrctc.io.topics import TF
from exo_rmrctc.io.topics import TF_RATE_HZ
from exo_rmrctc.io.topics import TF_STATIC
from exo_rmrctc.io.topics import TOPICS

__all__ = ['write_run', 'read_run', 'command_delays', 'run_metadata', 'RUN_META',
           'RECORDING', 'LOG_OFFSET', 'PLANT_STATE_READ', 'RESULT_TOPICS']

# A reference or model sample older than this many periods of its stream is a gap: no row
# is compared against its extrapolation.
GAP_PERIODS = 1.5
# the stamped topics whose fields fill RunResult fields
RESULT_TOPICS = tuple(t for t in TOPICS if t.stamp and any(f.result for f in t.fields))


# the bag's metadata record of how it was recorded: the recorder's clock ('sim', 'wall') and
# counts, or an offline run's clock ('offline') and the offset of its log times from its
# stamps (LOG_OFFSET, ns)
RECORDING = 'exo_rmrctc_recording'
LOG_OFFSET = 'log_offset_ns'
# the bag's metadata record of what the run ran (its `meta`, JSON): offline runs write it, and
# the graph's recorder from its run_meta parameter
RUN_META = 'exo_rmrctc'
# what a graph's errors are measured on (meta plant_state): the states its plant or driver
# published, its encoders' reading and velocity estimate; an offline bag holds the true state
# and says so in its own meta
PLANT_STATE_READ = "the state /joint_states carries (the encoders' reading)"


def run_metadata(path):
    """(run meta from an offline run, the recorder's metadata) of a bag."""
    meta, recording = {}, {}
    for name, values in metadata_records(path):
        if name == RUN_META:
            meta = json.loads(values.get('meta', '{}'))
        elif name == RECORDING:
            recording = values
    return meta, recording


def _ns(t):
    return int(round(float(t) * 1e9))


def write_run(result, path, chunk_size=DEFAULT_CHUNK_SIZE, robot_description=None):
    """Write a RunResult as the node graph would have published it (docs/bags.md).

    robot_description: the plant's URDF; with it the bag also holds /robot_description,
    /tf_static and /tf (TF_RATE_HZ), so that a viewer draws the leg. The messages' own stamps
    (headers, data[0]) are the run's simulation time, from 0, as in a lockstep recording
    (docs/bags.md says why); their log and publish times are the wall clock's from the run's
    start (meta wall_start_ns; the time of writing for a run without it), as rosbag2
    records a simulation, so that a viewer's timeline shows when the run was made. The
    offset is the `exo_rmrctc_recording` record's log_offset_ns, with clock 'offline'. Each
    topic of RESULT_TOPICS whose result fields the run holds is written with those fields
    (the model's ticks on its grid, the others every row).
    """
    names = list(result.joint_names)
    n_j = len(names)
    base = result.meta.get('base_period_s') or float(result.t[1] - result.t[0])
    grid = ModelGrid(base, int(round(result.meta.get('model_period_s', base) / base)))
    stamped = []                      # (topic, codec, {field: RunResult array})
    for topic in RESULT_TOPICS:
        fields = {f.name: getattr(result, f.result) for f in topic.fields if f.result}
        if all(np.isfinite(v).any() for v in fields.values()):
            stamped.append((topic, topic.codec(n_j), fields))
    written = [JOINT_STATES, COMMANDS] + [topic.name for topic, *_ in stamped]
    transforms = None
    if robot_description is not None:
        transforms = tf.JointStateTf(robot_description, TF_RATE_HZ)
        written += [ROBOT_DESCRIPTION, TF_STATIC, TF]
    commands = by_name(COMMANDS).codec(n_j)
    custom = {'exo_rmrctc_clock': 'offline'}
    if 'wall_start_ns' in result.meta:
        custom['wall_start_ns'] = result.meta['wall_start_ns']
    offset = int(result.meta.get('wall_start_ns') or time.time_ns())
    with BagWriter(path, chunk_size=chunk_size, custom_data=custom) as bag:
        for topic in written:
            bag.add_topic(topic, by_name(topic).type, offered_qos_yaml(topic))
        bag.add_metadata(RUN_META, {'meta': json.dumps(result.meta, default=str)})
        bag.add_metadata(RECORDING, {'clock': 'offline', LOG_OFFSET: str(offset)})
        if transforms is not None:
            start = _ns(result.t[0])
            bag.write(ROBOT_DESCRIPTION, cdr.encode_string(robot_description), start + offset)
            bag.write(TF_STATIC, transforms.static_message(start), start + offset)
        previous = np.zeros(n_j)
        for k, t in enumerate(result.t):
            stamp = _ns(t)
            logged = stamp + offset
            for topic, codec, fields in stamped:
                if topic.name != MODEL_STATE or grid.is_tick(k):
                    bag.write(topic.name, codec.encode(t, {name: values[k] for name, values
                                                           in fields.items()}), logged)
            bag.write(JOINT_STATES, cdr.encode_joint_state(
                stamp, names, result.q[k], result.qd[k], previous, frame_id=STATE_FRAME),
                logged)
            if transforms is not None:
                message = transforms.message(stamp, names, result.q[k])
                if message is not None:
                    bag.write(TF, message, logged)
            bag.write(COMMANDS, commands.encode(result.tau_cmd[k]), logged)
            applied = result.tau_applied[k]
            previous = np.where(np.isfinite(applied), applied, 0.0)


def read_run(path):
    """A RunResult from a bag: the plant's /joint_states stamps are the time base.

    Row k takes the command computed from state k: in a lockstep recording or an offline
    run (one command per state, in order) the k-th command; otherwise the first command
    logged at or after the state's stamp and before the next state's. It takes the latest
    sample of each topic of RESULT_TOPICS at or before the stamp; a topic sampled as
    'motion' (the reference, the model's ticks) is moved to the stamp with its velocity and
    acceleration, as the joint controller does, but never across a gap in its stream: a row
    whose latest sample is older than GAP_PERIODS of the stream's own period has none (NaN;
    counted in meta['rows_without_fresh_reference']). Messages the nodes would drop (the
    contract's checks, stamps that do not move forward) are left out and counted in
    meta['dropped_messages']. Joints are matched by name: the leg's seven when a driver's
    states carry more (joint_state_broadcaster publishes every joint). meta['recording'] holds each
    topic's coverage from the recorder's counts, where the bag has them.
    """
    states, names, dropped = _read_states(path)
    if not states:
        raise ValueError(f'{path}: no valid /joint_states messages')
    n_j = len(names)
    raw = {name: [] for name in [t.name for t in RESULT_TOPICS] + [COMMANDS]}
    for topic, _type, log_ns, _pub, data in read_messages(path, topics=list(raw)):
        raw[topic].append((log_ns, data))
    t_ns = np.array([s[0] for s in states], dtype=np.int64)
    meta, recording = run_metadata(path)
    result = RunResult.allocate((t_ns - t_ns[0]) / 1e9, names, meta=meta)
    result.meta['t0_ns'] = int(t_ns[0])
    result.q[:] = [s[1] for s in states]
    result.qd[:] = [s[2] for s in states]
    result.tau_applied[:-1] = [s[3] for s in states[1:]]
    dropped += _fill_commands(result, raw[COMMANDS], t_ns, n_j, recording.get('clock'))
    stale = np.zeros(len(t_ns), dtype=bool)
    for topic in RESULT_TOPICS:
        samples, rejected = _valid_samples(topic, raw[topic.name], n_j)
        dropped += rejected
        stale |= _fill_stamped(result, topic, samples, t_ns)
    result.meta.setdefault('plant_state', PLANT_STATE_READ)
    result.meta.update({'bag': str(path), 'dropped_messages': dropped,
                        'recording_clock': recording.get('clock', 'offline'),
                        'rows_without_fresh_reference': int(stale.sum()),
                        'recording': _coverage(recording)})
    return result


def _read_states(path):
    """(the states the joint controller would accept as (stamp, q, qd, effort) in the leg's
    joint order, or the first valid message's for another robot, those names, how many were
    dropped)."""
    states, names, codec, dropped = [], None, None, 0
    for _topic, _type, _log, _pub, data in read_messages(path, topics=[JOINT_STATES]):
        try:
            if codec is None:
                stamp, msg_names, pos, vel, eff = cdr.decode_joint_state(data)
                if len(msg_names) and len(pos) == len(msg_names):
                    leg = checks.match_names(JOINT_NAMES, msg_names) is not None
                    names = list(JOINT_NAMES) if leg else list(msg_names)
                    codec = joint_state_codec(names)
            else:
                stamp, msg_names, pos, vel, eff = codec.decode(data)
        except cdr.MALFORMED:
            dropped += 1
            continue
        # what the joint controller would drop is not part of the run: a bag may hold garbage
        # that was injected into the graph (test/processes/test_faults.py). Values and stamps are
        # checked below for all rows at once.
        if names is None:
            dropped += 1
            continue
        if msg_names is not None:         # not the codec's layout: match the names
            order = checks.match_names(names, msg_names)
            if order is None or not (len(pos) == len(vel) == len(eff) == len(msg_names)):
                dropped += 1
                continue
            pos, vel, eff = pos[order], vel[order], eff[order]
        states.append((stamp, pos, vel, eff))
    states, rejected = _valid_states(states)
    return states, names, dropped + rejected


def _fill_commands(result, raw, t_ns, n_j, clock):
    """Each row's command (see read_run); returns how many commands were dropped."""
    codec = by_name(COMMANDS).codec(n_j)
    commands = []
    for log_ns, data in raw:
        values, reason = codec.decode(data)
        if reason is None:
            commands.append((log_ns, values))
    # one command per state, in order, where the run stepped in lockstep (an offline run's
    # log times are on another clock than its stamps: they cannot be matched)
    if commands and clock in ('sim', 'offline'):
        n = min(len(commands), len(t_ns))
        result.tau_cmd[:n] = [c[1] for c in commands[:n]]
    elif commands:
        c_t = np.array([c[0] for c in commands], dtype=np.int64)
        idx = np.searchsorted(c_t, t_ns, side='left')
        ok = idx < len(commands)
        ok[:-1] &= idx[:-1] < np.searchsorted(c_t, t_ns[1:], side='left')
        values = np.array([c[1] for c in commands])
        result.tau_cmd[ok] = values[idx[ok]]
    return len(raw) - len(commands)


def _valid_samples(topic, raw, n_j):
    """(the samples of a stamped topic the nodes would accept: the contract's checks and
    stamps moving forward, as (stamp ns, Stamped); how many were dropped)."""
    codec = topic.codec(n_j)
    out = []
    for _log_ns, data in raw:
        sample, reason = codec.decode(data)
        if reason is None and (not out or sample.t > out[-1][1].t):
            out.append((_ns(sample.t), sample))
    return out, len(raw) - len(out)


def _fill_stamped(result, topic, samples, t_ns):
    """Fill the RunResult fields of one topic at the rows' stamps from its latest sample;
    returns the rows that a 'motion' topic's stream left without a fresh sample."""
    stale = np.zeros(len(t_ns), dtype=bool)
    if not samples:
        return stale
    s_t = np.array([s[0] for s in samples], dtype=np.int64)
    idx = np.searchsorted(s_t, t_ns, side='right') - 1
    ok = idx >= 0
    motion = topic.sampled == 'motion'
    if motion and len(s_t) > 1:
        fresh = t_ns - s_t[np.maximum(idx, 0)] <= GAP_PERIODS * np.median(np.diff(s_t))
        stale = ok & ~fresh
        ok &= fresh
    blocks = {f.name: np.array([s[1][f.name] for s in samples])[idx[ok]]
              for f in topic.fields if f.result}
    if motion:
        dt = ((t_ns[ok] - s_t[idx[ok]]) / 1e9)[:, None]
        blocks['position'], blocks['velocity'] = extrapolate(
            blocks['position'], blocks['velocity'], blocks['acceleration'], dt)
    for f in topic.fields:
        if f.result:
            getattr(result, f.result)[ok] = blocks[f.name]
    return stale


def command_delays(path, base_period_s):
    """The command delays (base periods, one per period of the plant's run) a real-time bag
    records: what an offline run replays (--delay-from, core.plants.sensors.CommandDelay).

    A delay d_k says that the command computed from the state of period k takes effect d_k
    periods later, at the first period boundary after it arrived, as a drive applies it. Each
    message's publish time is its sender's source timestamp (the clock of the host it ran
    on), so a command answers the newest /joint_states published before it, and the plant
    took, at each cycle, the newest command published before that cycle's stamp. The
    periods come from the states' stamps: a cycle g periods after the one before (the host
    stalled the plant's loop; the plant integrated the g periods on the command it held, at
    most MAX_STEP) counts g. So one formula replays what a stall of either side does: a
    stalled plant holds a command over the stall, and a stalled controller leaves the
    plant's cycles without a new command; the periods whose command never came (or came
    too late to act) wait for the next one that acted. The sequence starts at the state the
    first command answered, and ends at the last command the plant took. Bags on simulated
    time (offline, lockstep) have no such delays: ValueError.
    """
    _meta, recording = run_metadata(path)
    if recording.get('clock') != 'wall':
        raise ValueError(f'delays come from a real-time bag only (clock: '
                         f'{recording.get("clock", "offline")!r} in {path})')
    sent = {JOINT_STATES: [], COMMANDS: []}
    stamps = []
    for topic, _type, _log, pub_ns, data in read_messages(path, topics=list(sent)):
        sent[topic].append(pub_ns)
        if topic == JOINT_STATES:
            stamps.append(cdr.decode_clock(data))
    order = np.argsort(np.asarray(sent[JOINT_STATES], dtype=np.int64), kind='stable')
    published = np.asarray(sent[JOINT_STATES], dtype=np.int64)[order]
    stamps = np.asarray(stamps, dtype=np.int64)[order]
    commands = np.sort(np.asarray(sent[COMMANDS], dtype=np.int64))
    # each state's period, and the period of the state that each command answers
    periods = np.zeros(published.size, dtype=np.int64)
    periods[1:] = np.cumsum(np.clip(np.round(np.diff(stamps) * 1e-9 / base_period_s), 1,
                                    MAX_STEP)).astype(np.int64)
    answers = np.searchsorted(published, commands, side='right') - 1
    commands, answers = commands[answers >= 0], periods[answers[answers >= 0]]
    # the command each cycle took (-1: none yet), as the period of the state it answers
    taken = np.searchsorted(commands, stamps, side='left') - 1
    if not (taken >= 0).any():
        raise ValueError(f'no command taken after a state in {path} '
                         f'(commands: {commands.size})')
    acting = np.maximum.accumulate(np.where(taken >= 0, answers[np.maximum(taken, 0)], -1))
    first, last = answers[0], acting[-1]
    k = np.arange(first, last + 1)
    # the first cycle whose command answers period k or later: there it takes effect
    return periods[np.searchsorted(acting, k, side='left')] - k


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
    range (checks.check_values' bounds) and stamps moving forward."""
    if not states:
        return [], 0
    q = np.array([s[1] for s in states])
    qd = np.array([s[2] for s in states])
    good = (np.isfinite(q).all(axis=1) & np.isfinite(qd).all(axis=1)
            & (np.abs(q) <= checks.MAX_POSITION).all(axis=1)
            & (np.abs(qd) <= checks.MAX_VELOCITY).all(axis=1))
    out = []
    for state, ok in zip(states, good):
        if ok and (not out or state[0] > out[-1][0]):
            out.append(state)
    return out, len(states) - len(out)
