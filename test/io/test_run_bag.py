import numpy as np
import pytest

from exo_rmrctc.core.params import load_config
from exo_rmrctc.core.result import FIELDS
from exo_rmrctc.core.run_setup import build_setup
from exo_rmrctc.core.simulator import simulate
from exo_rmrctc.io.mcap_ros2 import message_definition
from exo_rmrctc.io.run_bag import write_run
from exo_rmrctc.io.run_reader import read_run


@pytest.fixture(scope='module')
def run():
    setup = build_setup(load_config(overrides={'/**': {'scenario': 'simultaneous'}}))
    return simulate(setup, 'rmrctc', duration=0.3)


def test_schema_has_dependencies():
    text = message_definition('sensor_msgs/msg/JointState')
    assert 'MSG: std_msgs/Header' in text and 'MSG: builtin_interfaces/Time' in text
    assert text.count('=' * 80) == 2
    text = message_definition('std_msgs/msg/Float64MultiArray')
    assert 'MSG: std_msgs/MultiArrayLayout' in text and 'MSG: std_msgs/MultiArrayDimension' in text


def test_write_then_read_round_trip(tmp_path, run):
    path = tmp_path / 'run.mcap'
    write_run(run, path)
    back = read_run(path)
    np.testing.assert_allclose(back.t, run.t, atol=1e-12)
    assert back.joint_names == run.joint_names
    for name in FIELDS:
        ours, theirs = getattr(run, name), getattr(back, name)
        if name == 'tau_applied':        # carried by the next state's effort: last row unknown
            ours, theirs = ours[:-1], theirs[:-1]
        np.testing.assert_allclose(theirs, ours, atol=1e-12, err_msg=name)
    assert back.meta['controller'] == 'rmrctc'


def test_another_reader_reads_the_bag(tmp_path, run):
    rosbags = pytest.importorskip('rosbags.highlevel')
    path = tmp_path / 'run.mcap'
    write_run(run, path)
    counts = {}
    first = {}
    with rosbags.AnyReader([path]) as reader:
        for conn, _timestamp, raw in reader.messages():
            counts[conn.topic] = counts.get(conn.topic, 0) + 1
            if conn.topic not in first:
                first[conn.topic] = reader.deserialize(raw, conn.msgtype)
    n = len(run.t)
    assert counts['/joint_states'] == n and counts['/effort_controller/commands'] == n
    assert counts['/exo/model_state'] == (n + 9) // 10      # one per 10 ms tick
    js = first['/joint_states']
    assert list(js.name) == list(run.joint_names)
    np.testing.assert_allclose(js.position, run.q[0])
    model = first['/exo/model_state']
    assert model.layout.data_offset == 1 and model.layout.dim[1].label == 'joint'
    np.testing.assert_allclose(model.data[1:8], run.q_model[0])


def _real_time_bag(path, cycles_ms, lat_us):
    """A real-time bag of states at cycles_ms (ms, their stamps and publish times), each
    answered by a command lat_us later (several for one state: a list)."""
    from exo_rmrctc.io import cdr
    from exo_rmrctc.io.mcap_ros2 import BagWriter
    from exo_rmrctc.io.topics import COMMANDS
    from exo_rmrctc.io.topics import JOINT_STATES
    names = [f'j{i}' for i in range(7)]
    t0 = 1_800_000_000_000_000_000
    with BagWriter(path) as bag:
        bag.add_topic(JOINT_STATES, 'sensor_msgs/msg/JointState')
        bag.add_topic(COMMANDS, 'std_msgs/msg/Float64MultiArray')
        bag.add_metadata('exo_rmrctc_recording', {'clock': 'wall'})
        for ms, lats in zip(cycles_ms, lat_us):
            stamp = t0 + ms * 1_000_000
            bag.write(JOINT_STATES, cdr.encode_joint_state(stamp, names, [0.0] * 7, [0.0] * 7,
                                                           [0.0] * 7), stamp + 50_000, stamp)
            for lat in np.atleast_1d(lats):
                bag.write(COMMANDS, cdr.encode_float64_multi_array([0.0] * 7),
                          stamp + lat * 1000 + 50_000, stamp + lat * 1000)


def test_command_delays_of_a_real_time_bag(tmp_path):
    # states every 1 ms: a command 0.2-0.9 ms after its state is taken at the next cycle
    # (one period); one 1.2 ms after state 1 comes after state 2, so the bag has it answer
    # state 2, and state 1's period waits for it (two periods)
    from exo_rmrctc.io.run_bag import command_delays
    _real_time_bag(tmp_path / 'a.mcap', [0, 1, 2, 3], [200, 300, 900, 200])
    np.testing.assert_array_equal(command_delays(tmp_path / 'a.mcap', 1e-3), [1, 1, 1])
    _real_time_bag(tmp_path / 'b.mcap', [0, 1, 2, 3, 4], [200, 1200, 300, 200, 200])
    np.testing.assert_array_equal(command_delays(tmp_path / 'b.mcap', 1e-3), [1, 2, 1, 1])


def test_a_stall_of_the_plant_is_replayed_as_its_held_command(tmp_path):
    # the cycle at 6 ms came 4 periods after the one at 2 ms and integrated them on the
    # command it took then (state 2's): that command takes effect at period 6, and the
    # stall's periods 3-5 wait for state 6's (4, 3 and 2 periods); a second command of one
    # state changes nothing
    from exo_rmrctc.io.run_bag import command_delays
    _real_time_bag(tmp_path / 'rt.mcap', [0, 1, 2, 6, 7], [200, 300, [400, 900], 200, 300])
    np.testing.assert_array_equal(command_delays(tmp_path / 'rt.mcap', 1e-3),
                                  [1, 1, 4, 4, 3, 2, 1])


def test_a_stall_of_the_controller_is_replayed_as_the_command_the_plant_held(tmp_path):
    # the plant's cycles each millisecond; the controller answers state 0, then nothing
    # until state 4: periods 1-3 wait with state 4's command, which takes effect at 5
    from exo_rmrctc.io.run_bag import command_delays
    _real_time_bag(tmp_path / 'rt.mcap', range(7), [200, [], [], [], 100, 200, []])
    np.testing.assert_array_equal(command_delays(tmp_path / 'rt.mcap', 1e-3),
                                  [1, 4, 3, 2, 1, 1])


def test_a_stall_longer_than_the_plant_integrates_is_replayed_as_it_integrated(tmp_path):
    from exo_rmrctc.core.loops.plant import MAX_STEP
    from exo_rmrctc.io.run_bag import command_delays
    _real_time_bag(tmp_path / 'rt.mcap', [0, 1, 1 + 3 * MAX_STEP], [200, 200, 200])
    np.testing.assert_array_equal(command_delays(tmp_path / 'rt.mcap', 1e-3), [1, MAX_STEP])


def test_delays_need_a_real_time_bag_with_commands(tmp_path, run):
    from exo_rmrctc.io.run_bag import command_delays
    write_run(run, tmp_path / 'offline.mcap')
    with pytest.raises(ValueError, match='real-time bag'):
        command_delays(tmp_path / 'offline.mcap', 1e-3)
    _real_time_bag(tmp_path / 'rt.mcap', [0, 1, 2], [[], [], []])
    with pytest.raises(ValueError, match='no command taken'):
        command_delays(tmp_path / 'rt.mcap', 1e-3)


def test_model_ticks_with_and_without_the_mass_matrix_read_the_same(tmp_path, run):
    # /exo/model_state gained the model's mass matrix; a bag recorded before (4 x 7 ticks, as
    # offline bags still write them) reads as one with it does
    from exo_rmrctc.io import topics
    from exo_rmrctc.io.mcap_ros2 import BagWriter
    from exo_rmrctc.io.mcap_ros2 import metadata_records
    from exo_rmrctc.io.mcap_ros2 import read_messages
    older = tmp_path / 'older.mcap'
    write_run(run, older)
    codec = topics.by_name(topics.MODEL_STATE).codec(7)
    newer = tmp_path / 'newer.mcap'
    rewritten = 0
    with BagWriter(newer) as bag:
        for name, values in metadata_records(older):
            if name != 'rosbag2':            # (the writer makes its own)
                bag.add_metadata(name, values)
        for topic, type_name, log_ns, _publish_ns, data in read_messages(older):
            bag.add_topic(topic, type_name)
            if topic == topics.MODEL_STATE:
                tick, reason = codec.decode(data)
                assert reason is None and 'mass' not in tick
                data = codec.encode(tick.t, dict(tick.blocks, mass=np.eye(7)))
                assert 'mass' in codec.decode(data)[0]
                rewritten += 1
            bag.write(topic, data, log_ns)
    assert rewritten == (len(run.t) + 9) // 10
    a, b = read_run(older), read_run(newer)
    for name in FIELDS:
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)


def test_an_offline_bag_is_logged_on_the_wall_clock_from_the_runs_start(tmp_path, run):
    # a viewer's timeline (log times) starts when the run was made, as rosbag2 records a
    # simulation; the messages' own stamps stay the simulation's, from 0
    from exo_rmrctc.io import cdr
    from exo_rmrctc.io.mcap_ros2 import read_messages
    from exo_rmrctc.io.run_bag import LOG_OFFSET
    from exo_rmrctc.io.run_bag import run_metadata
    path = tmp_path / 'run.mcap'
    write_run(run, path)
    start = run.meta['wall_start_ns']
    states = [(log_ns, pub_ns, cdr.decode_joint_state(data)[0]) for _t, _ty, log_ns, pub_ns, data
              in read_messages(path, ['/joint_states'])]
    assert [s[0] for s in states] == [start + s[2] for s in states]
    assert all(log_ns == pub_ns for log_ns, pub_ns, _stamp in states)
    assert states[0][2] == 0 and start > 1_600_000_000 * 10**9
    _meta, recording = run_metadata(path)
    assert recording == {'clock': 'offline', LOG_OFFSET: str(start)}
    # read back as before: the stamps are its time base, one command per state in order
    back = read_run(path)
    assert back.meta['t0_ns'] == 0 and back.meta['recording_clock'] == 'offline'
    np.testing.assert_array_equal(back.tau_cmd, run.tau_cmd)
    # a run without its start is logged from the time it is written
    del run.meta['wall_start_ns']
    try:
        write_run(run, tmp_path / 'later.mcap')
    finally:
        run.meta['wall_start_ns'] = start
    first = next(read_messages(tmp_path / 'later.mcap', ['/joint_states']))[2]
    assert first > start
