"""Every kind of bag (offline, lockstep, real time) read by the tools users open it with:
the plain mcap reader, mcap_ros2's decoder, rosbags, and Foxglove's own reader stack in Node
(test/js). Each must decode every message; the leg must be drawable (/robot_description,
/tf_static, /tf consistent with /joint_states); times, sequence numbers and the rosbag2
record are as rosbag2's MCAP storage writes them."""
import collections
import json
import pathlib
import shutil
import subprocess

from conftest import fresh_domain
import numpy as np
import pytest
import yaml

from exo_rmrctc.core.model.dynamics import LowerLimbModel
from exo_rmrctc.core.params import load_config
from exo_rmrctc.core.run_setup import build_setup
from exo_rmrctc.core.run_setup import plant_description
from exo_rmrctc.core.simulator import simulate
from exo_rmrctc.io.run_bag import write_run
from exo_rmrctc.launcher.graph_run import run_graph

pytestmark = [pytest.mark.process]
JS = pathlib.Path(__file__).resolve().parents[1] / 'js'
KINDS = ('offline', 'lockstep', 'real_time')


@pytest.fixture(scope='module')
def bags(tmp_path_factory):
    out = tmp_path_factory.mktemp('bags')
    overrides = {'/**': {'scenario': 'simultaneous'}}
    setup = build_setup(load_config(overrides=overrides))
    made = {'offline': out / 'offline.mcap'}
    write_run(simulate(setup, 'rmrctc', duration=1.0), made['offline'],
              robot_description=plant_description(setup))
    for kind, lockstep in (('lockstep', True), ('real_time', False)):
        config = load_config(overrides={'/**': {'scenario': 'simultaneous',
                                                'lockstep': lockstep, 'duration_s': 1.0}})
        bag, info = run_graph(config, out / kind, out / f'{kind}.mcap',
                              domain_id=fresh_domain(), progress=lambda *_: None)
        assert all(code == 0 for code in info.codes.values()), info.codes
        made[kind] = bag
    return made, setup


def _records(path):
    from mcap.reader import make_reader
    with open(path, 'rb') as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        messages = [(c.topic, m) for _s, c, m in reader.iter_messages()]
        f.seek(0)
        metadata = {r.name: dict(r.metadata) for r in make_reader(f).iter_metadata()}
        return reader.get_header(), summary, messages, metadata


@pytest.mark.parametrize('kind', KINDS)
def test_plain_mcap_reader_sees_a_rosbag2_bag(bags, kind):
    header, summary, messages, metadata = _records(bags[0][kind])
    assert header.profile == 'ros2'
    for channel in summary.channels.values():
        assert channel.message_encoding == 'cdr'
        assert summary.schemas[channel.schema_id].encoding == 'ros2msg'
        assert 'offered_qos_profiles' in channel.metadata
    counts = collections.Counter(topic for topic, _m in messages)
    for topic in ('/joint_states', '/effort_controller/commands', '/robot_description',
                  '/tf_static', '/tf'):
        assert counts[topic] > 0, (topic, counts)
    assert counts['/robot_description'] == counts['/tf_static'] == 1
    # rosbag2's MCAP storage: sequence 0, publish time the sender's, never after receipt
    assert {m.sequence for _t, m in messages} == {0}
    if kind == 'real_time':
        sent = np.array([m.publish_time for t, m in messages if t == '/joint_states'])
        got = np.array([m.log_time for t, m in messages if t == '/joint_states'])
        assert (sent <= got).all() and (got - sent).max() < 10**9
    elif kind == 'offline':
        assert all(m.publish_time == m.log_time for _t, m in messages)
    # the rosbag2 record: what `ros2 bag info` shows
    record = metadata['rosbag2']
    assert record['ROS_DISTRO'] == 'jazzy'
    info = yaml.safe_load(record['serialized_metadata'])
    assert info['storage_identifier'] == 'mcap' and info['ros_distro'] == 'jazzy'
    assert info['message_count'] == len(messages)
    listed = {t['topic_metadata']['name']: t['message_count']
              for t in info['topics_with_message_count']}
    assert set(listed) == {c.topic for c in summary.channels.values()}
    assert {t: n for t, n in listed.items() if n} == dict(counts)
    assert info['starting_time']['nanoseconds_since_epoch'] == min(m.log_time
                                                                   for _t, m in messages)
    clock = {'offline': 'offline', 'lockstep': 'sim', 'real_time': 'wall'}[kind]
    assert info['custom_data']['exo_rmrctc_clock'] == clock
    # the QoS recorded is the QoS offered
    qos = {c.topic: yaml.safe_load(c.metadata['offered_qos_profiles'])[0]
           for c in summary.channels.values()}
    assert qos['/joint_states']['depth'] == 1000
    if '/diagnostics' in qos:
        assert qos['/diagnostics']['depth'] == 10
    for latched in ('/robot_description', '/tf_static'):
        assert qos[latched]['durability'] == 1 and qos[latched]['depth'] == 1


@pytest.mark.parametrize('kind', KINDS)
def test_mcap_ros2_decodes_every_message_and_tf_follows_the_joints(bags, kind):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    made, setup = bags
    states, tfs, description = {}, [], None
    with open(made[kind], 'rb') as f:
        for _s, channel, _m, msg in make_reader(
                f, decoder_factories=[DecoderFactory()]).iter_decoded_messages():
            if channel.topic == '/joint_states':
                stamp = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
                states[stamp] = dict(zip(msg.name, msg.position))
            elif channel.topic == '/tf':
                tfs.append(msg)
            elif channel.topic == '/robot_description':
                description = msg.data
    assert description == plant_description(setup)
    model = LowerLimbModel(setup.plant_model.subject)
    assert len(tfs) >= 50
    for msg in tfs[::10]:
        t = msg.transforms[-1]
        assert (t.header.frame_id, t.child_frame_id) == ('ankle_dorsiflexion_link', 'foot')
        stamp = t.header.stamp.sec * 10**9 + t.header.stamp.nanosec
        q = np.array([states[stamp][name] for name in setup.config['/**']['joints']])
        # the last joint's transform is frame 7 in frame 6 of the model
        frames = model.forward_kinematics(q)
        rel = np.linalg.inv(frames[6]) @ frames[7]
        got = t.transform.translation
        np.testing.assert_allclose([got.x, got.y, got.z], rel[:3, 3], atol=1e-12)


@pytest.mark.parametrize('kind', KINDS)
def test_rosbags_reads_every_message(bags, kind):
    from rosbags.highlevel import AnyReader
    counts = collections.Counter()
    with AnyReader([bags[0][kind]]) as reader:
        for conn, _timestamp, raw in reader.messages():
            reader.deserialize(raw, conn.msgtype)
            counts[conn.topic] += 1
    assert counts['/tf'] > 0 and counts['/tf_static'] == 1 and counts['/joint_states'] > 0


@pytest.mark.parametrize('kind', KINDS)
def test_foxglove_reader_stack_decodes_every_message(bags, kind):
    node = shutil.which('node')
    if node is None:
        pytest.skip('node is not installed: the Foxglove reader check needs Node.js')
    if not (JS / 'node_modules' / '@mcap' / 'core').is_dir():
        pytest.skip('test/js has no node_modules: `make test` installs them with npm ci')
    done = subprocess.run([node, str(JS / 'decode_bag.js'), str(bags[0][kind])],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    seen = json.loads(done.stdout)
    assert seen['profile'] == 'ros2' and 'rosbag2' in seen['metadata']
    _header, _summary, messages, _metadata = _records(bags[0][kind])
    counts = collections.Counter(topic for topic, _m in messages)
    assert {t: v['count'] for t, v in seen['topics'].items()} == dict(counts)
    tf = seen['topics']['/tf']['first']['transforms']
    assert tf[0]['header']['frame_id'] == 'pelvis'
    assert seen['topics']['/joint_states']['first']['name'][0] == 'hip_abduction'
