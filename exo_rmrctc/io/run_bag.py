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

from exo_rmrctc.core.loops.plant import MAX_STEP
from exo_rmrctc.core.loops.timing import ModelGrid
from exo_rmrctc.io import cdr
from exo_rmrctc.io import tf
from exo_rmrctc.io.mcap_ros2 import BagWriter
from exo_rmrctc.io.mcap_ros2 import DEFAULT_CHUNK_SIZE
from exo_rmrctc.io.mcap_ros2 import metadata_records
from exo_rmrctc.io.mcap_ros2 import read_messages
from exo_rmrctc.io.topics import by_name
from exo_rmrctc.io.topics import COMMANDS
from exo_rmrctc.io.topics import JOINT_STATES
from exo_rmrctc.io.topics import MODEL_STATE
from exo_rmrctc.io.topics import offered_qos_yaml
from exo_rmrctc.io.topics import RESULT_TOPICS
from exo_rmrctc.io.topics import ROBOT_DESCRIPTION
from exo_rmrctc.io.topics import STATE_FRAME
from exo_rmrctc.io.topics import TF
from exo_rmrctc.io.topics import TF_RATE_HZ
from exo_rmrctc.io.topics import TF_STATIC

__all__ = ['write_run', 'command_delays', 'run_metadata', 'RUN_META', 'RECORDING',
           'LOG_OFFSET', 'PLANT_STATE_READ']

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
