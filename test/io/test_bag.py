import numpy as np
import pytest

from exo_rmrctc.core.params import load_config
from exo_rmrctc.core.result import FIELDS
from exo_rmrctc.core.simulator import build_setup
from exo_rmrctc.core.simulator import simulate
from exo_rmrctc.io.bag import message_definition
from exo_rmrctc.io.bag import read_run
from exo_rmrctc.io.bag import write_run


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
