"""The live view (nodes/live_view.py, io/live.py) and `exo-rmrctc view`, with a real
WebSocket client on loopback (test/processes/viewer.py, the SDK's subprotocol): the channels
and schemas are the bag's, a lockstep run's messages and /tf are the bag's message for message,
a stuck viewer costs the graph nothing and is counted, and a bag plays with its recorded times.
And with Lichtblick's client (test/js/live_client.js: @foxglove/ws-protocol, subprotocol
foxglove.websocket.v1), which decodes what `view` and a running graph serve and runs the
layout's joints script on it as Lichtblick compiles and runs it."""
import json
import os
import pathlib
import shutil
import subprocess
import sys
import threading

import numpy as np
import pytest
from viewer import free_port
from viewer import Viewer

from exo_rmrctc.analysis.report import last_diagnostics
from exo_rmrctc.core.model.kinematics import JOINT_NAMES
from exo_rmrctc.core.params import load_config
from exo_rmrctc.io import cdr
from exo_rmrctc.io import topics
from exo_rmrctc.io.layout import foxglove_layout
from exo_rmrctc.io.live import bag_messages
from exo_rmrctc.io.live import LiveSink
from exo_rmrctc.io.live import play
from exo_rmrctc.io.mcap_ros2 import message_definition
from exo_rmrctc.io.mcap_ros2 import read_messages
from exo_rmrctc.io.run_reader import read_run
from exo_rmrctc.launcher.graph_run import run_graph

pytestmark = [pytest.mark.process, pytest.mark.flaky(reruns=1, reruns_delay=2)]
ROOT = pathlib.Path(__file__).resolve().parents[2]
JS = ROOT / 'test' / 'js'
LAYOUT = ROOT / 'config' / 'foxglove_layout.json'
JOINTS = '/studio_script/joints'
# the joints script's inputs, /joint_states first: what the client counts
SCRIPT_INPUTS = (topics.JOINT_STATES, topics.MODEL_STATE, topics.REFERENCE)

# what the 1 kHz and model-rate paths carry, all after the plant's start
STREAMS = (topics.JOINT_STATES, topics.COMMANDS, topics.REFERENCE, topics.MODEL_STATE,
           topics.FRICTION, topics.TF)


def _lockstep(duration, **live):
    return load_config(overrides={'/**': {'scenario': 'simultaneous', 'lockstep': True,
                                          'duration_s': duration},
                                  'live_view': live})


def _bag(bag):
    out = {}
    for topic, _type, log_ns, _pub, data in read_messages(bag):
        out.setdefault(topic, []).append((log_ns, bytes(data)))
    return out


def _run_with(viewer_kw, config, tmp_path, ros_env):
    port = free_port()
    held = {}

    def during(_graph, _node, elapsed):
        if 'viewer' not in held:            # connected, before the plant starts
            held['viewer'] = Viewer(port, **viewer_kw)
            # (a stuck viewer subscribes to the first advertisement only)
            held['viewer'].wait_for([t.name for t in topics.TOPICS if t.name != topics.CLOCK]
                                    + ([topics.TF] if viewer_kw.get('read', True) else []))
    try:
        bag, info = run_graph(config, tmp_path, tmp_path / 'run.mcap',
                              domain_id=int(ros_env['ROS_DOMAIN_ID']), during=during,
                              progress=lambda *_: None, live=port)
    finally:
        if 'viewer' in held:
            held['viewer'].close()
    return bag, info, held['viewer']


def test_a_lockstep_runs_live_view_is_its_bag_message_for_message(tmp_path, ros_env):
    # no throttle, and /tf at the recorder's rate: every message the bag has
    config = _lockstep(3.0, rate_hz=0.0, tf_rate_hz=100.0)
    bag, info, viewer = _run_with({}, config, tmp_path, ros_env)
    assert not info.failed, info
    recorded = _bag(bag)
    advertised = viewer.topics()
    # every topic of the bag, with the bag's schema text and encoding
    for topic in recorded:
        channel = advertised[topic]
        type_name = channel['schemaName']
        assert channel['encoding'] == 'cdr' and channel['schemaEncoding'] == 'ros2msg'
        assert channel['schema'] == message_definition(type_name), topic
    for topic in STREAMS:
        live = viewer.messages.get(topic, [])
        bagged = [data for _t, data in recorded[topic]]
        assert [data for _t, data in live] == bagged, (topic, len(live), len(bagged))
    # /tf computed live from /joint_states and the URDF is the bag's, transform for transform
    assert len(viewer.messages[topics.TF]) > 100


def test_the_throttle_keeps_at_most_its_rate_on_each_topic(tmp_path, ros_env):
    from exo_rmrctc.config import packaged
    rate = 50.0
    config = load_config(packaged('realtime.yaml'), overrides={
        '/**': {'scenario': 'sequential', 'duration_s': 3.0}, 'live_view': {'rate_hz': rate}})
    bag, info, viewer = _run_with({}, config, tmp_path, ros_env)
    assert not info.failed
    states = viewer.messages[topics.JOINT_STATES]
    bagged = {data for _t, data in _bag(bag)[topics.JOINT_STATES]}
    # in real time the log time is the receive time the throttle gates on
    gaps = np.diff([t for t, _data in states])
    assert len(states) > 100 and gaps.min() >= 1e9 / rate, gaps.min()
    assert all(data in bagged for _t, data in states)
    diag = last_diagnostics(bag)['live_view']
    assert int(diag['messages_throttled']) > 0 and int(diag['viewers_subscribed']) == 1
    assert diag[f'lost {topics.JOINT_STATES}'] == '0'      # throttled is not lost


def test_a_stuck_viewer_does_not_stop_the_run_and_is_counted(tmp_path, ros_env):
    config = _lockstep(20.0, rate_hz=0.0)
    bag, info, _viewer = _run_with({'read': False}, config, tmp_path, ros_env)
    assert not info.failed, (info, (tmp_path / 'logs').glob('*.log') and [
        log.read_text()[-3000:] for log in (tmp_path / 'logs').glob('*.log')])
    result = read_run(bag)
    assert result.t[-1] >= 19.9                           # the whole run, every step
    assert result.t.size >= 20000
    diag = last_diagnostics(bag)['live_view']
    assert int(diag['viewer_outbox_full']) >= 1, diag
    assert int(diag['messages_sent']) > 20000


def test_view_serves_a_bag_with_its_recorded_times(tmp_path):
    from exo_rmrctc.core.run_setup import build_setup
    from exo_rmrctc.core.run_setup import plant_description
    from exo_rmrctc.core.simulator import simulate
    from exo_rmrctc.io.run_bag import write_run
    setup = build_setup(load_config(overrides={'/**': {'scenario': 'sequential'}}))
    bag = tmp_path / 'run.mcap'
    write_run(simulate(setup, duration=0.5), bag, robot_description=plant_description(setup))
    types, messages = bag_messages(bag)
    sink = LiveSink(port=0, playback=True)
    for topic, type_name in types.items():
        sink.add_topic(topic, type_name)
    viewer = Viewer(sink.port)
    try:
        viewer.wait_for(types)
        served = play(sink, messages, rate=5.0)
        threading.Event().wait(1.0)
    finally:
        viewer.close()
        sink.close()
    assert served == len(messages)
    got = sorted((t, topic, data) for topic, items in viewer.messages.items()
                 for t, data in items)
    assert got == sorted(messages)
    assert viewer.times == sorted(viewer.times) and viewer.times[-1] == messages[-1][0]
    assert 'time' in viewer.info['capabilities']


def test_a_viewer_that_connects_late_gets_the_latched_topics_again():
    from exo_rmrctc.io import cdr
    sink = LiveSink(port=0)
    for topic in (topics.ROBOT_DESCRIPTION, topics.JOINT_STATES):
        sink.add_topic(topic, topics.by_name(topic).type)
    urdf = cdr.encode_string('<robot name="leg"/>')
    sink.write(topics.ROBOT_DESCRIPTION, urdf, 5)
    viewer = Viewer(sink.port)                      # after the description was sent
    try:
        viewer.wait_for([topics.ROBOT_DESCRIPTION])
        threading.Event().wait(0.5)
    finally:
        viewer.close()
        sink.close()
    assert viewer.messages[topics.ROBOT_DESCRIPTION] == [(5, urdf)]
    assert topics.JOINT_STATES not in viewer.messages       # nothing else is replayed


def _node():
    """Node.js with test/js's packages; skips, saying why, without them."""
    node = shutil.which('node')
    if node is None:
        pytest.skip('node is not installed: the Lichtblick client check needs Node.js')
    for package in ('@foxglove/ws-protocol', 'ws', 'typescript'):
        if not (JS / 'node_modules' / package).is_dir():
            pytest.skip(f'test/js has no {package}: `make test` installs it with npm ci')
    return node


def _lichtblick(port, count, timeout_s):
    """The command of Lichtblick's client (test/js/live_client.js) on the port, with the
    shipped layout's scripts."""
    return [_node(), str(JS / 'live_client.js'), f'ws://127.0.0.1:{port}',
            ','.join(SCRIPT_INPUTS), str(count), str(LAYOUT), str(timeout_s)]


def _served(done, log=None):
    """What the client printed, once it connected as Lichtblick does and its script ran."""
    assert done.returncode == 0, (done.stderr, done.stdout[-2000:],
                                  log.read_text()[-2000:] if log else '')
    got = json.loads(done.stdout)
    assert got['subprotocol'] == 'foxglove.websocket.v1' and got['errors'] == [], got['errors']
    assert got['scripts'][JOINTS]['diagnostics'] == []
    states = got['messages'][topics.JOINT_STATES]
    outputs = got['scripts'][JOINTS]['messages']
    assert len(outputs) == len(states)            # one per state, in order
    for state, out in zip(states, outputs):
        assert state['receiveTime'] == out['receiveTime']
        message = state['message']
        assert sorted(message['name']) == sorted(JOINT_NAMES)
        for name, position in zip(message['name'], message['position']):
            assert out['message'][name]['position_deg'] == pytest.approx(np.degrees(position),
                                                                        abs=1e-12)
    return got, states, outputs


def _stamp_ns(state):
    stamp = state['message']['header']['stamp']
    return stamp['sec'] * 10**9 + stamp['nanosec']


def _rows(out, field):
    """(states, joints) of one field of the script's outputs, in the leg's joint order (NaN
    where the script had no sample yet)."""
    return np.array([[np.nan if out_j[field] is None else out_j[field] for out_j in
                      (o['message'][name] for name in JOINT_NAMES)] for o in out])


def test_lichtblicks_client_reads_a_bag_that_view_serves_and_its_script_is_the_bags_run(
        tmp_path, processes):
    from exo_rmrctc.core.run_setup import build_setup
    from exo_rmrctc.core.run_setup import plant_description
    from exo_rmrctc.core.simulator import simulate
    from exo_rmrctc.io.run_bag import write_run
    port = free_port()
    client = _lichtblick(port, 400, 60)
    setup = build_setup(load_config(overrides={'/**': {'scenario': 'simultaneous'}}))
    run = simulate(setup, duration=1.0)
    write_run(run, tmp_path / 'run.mcap', robot_description=plant_description(setup))
    log = tmp_path / 'view.log'
    processes([sys.executable, '-m', 'exo_rmrctc.cli', 'view', str(tmp_path), '--port',
               str(port), '--loop'], dict(os.environ), log)
    got, states, outputs = _served(subprocess.run(client, capture_output=True, text=True,
                                                  timeout=120), log)
    assert got['serverInfo']['name'] == 'exo_rmrctc view run.mcap'
    assert len(states) >= 400
    # the bag's timeline is the wall clock's from when the run was made, its stamps the
    # simulation's: each message's log time is its stamp after the run's start
    start = run.meta['wall_start_ns']
    assert all(int(s['receiveTime']) == start + _stamp_ns(s) for s in states)
    # the script's fields are the bag's run, row for row, where it had its samples
    back = read_run(tmp_path / 'run.mcap')
    k = np.searchsorted(np.round(back.t * 1e9).astype(np.int64),
                        [_stamp_ns(s) for s in states])
    for field, values in (('position_deg', back.q), ('reference_model_deg', back.q_model),
                          ('trajectory_deg', back.q_ref),
                          ('error_deg', back.q_model - back.q)):
        shown = _rows(outputs, field)
        held = np.isfinite(shown).all(axis=1)
        assert held.sum() >= len(states) - 20, field      # all but those before a sample
        np.testing.assert_allclose(shown[held], np.degrees(values[k[held]]), rtol=0,
                                   atol=1e-9, err_msg=field)


def test_lichtblicks_client_follows_a_running_graphs_live_view(tmp_path, ros_env):
    from exo_rmrctc.config import packaged
    port = free_port()
    client = _lichtblick(port, 30, 120)
    held = {}

    def during(_graph, _node, _elapsed):
        if 'client' not in held:       # started before the live view listens: it retries
            held['client'] = subprocess.Popen(client, stdout=subprocess.PIPE,
                                              stderr=subprocess.PIPE, text=True)
    try:
        # in real time, where a viewer watches at the throttle's 50 Hz
        config = load_config(packaged('realtime.yaml'), overrides={
            '/**': {'scenario': 'sequential', 'duration_s': 3.0}})
        bag, info = run_graph(config, tmp_path, tmp_path / 'run.mcap',
                              domain_id=int(ros_env['ROS_DOMAIN_ID']), during=during,
                              progress=lambda *_: None, live=port)
        out, err = held['client'].communicate(timeout=120)
    finally:
        if held['client'].poll() is None:
            held['client'].kill()
    assert not info.failed, info
    _got, states, outputs = _served(subprocess.CompletedProcess(
        client, held['client'].returncode, out, err))
    assert len(states) >= 30
    # what it decoded is what the graph published: the bag's states, at the same stamps
    recorded = {}
    for _topic, _type, _log, _pub, data in read_messages(bag, [topics.JOINT_STATES]):
        stamp, names, position, _v, _e = cdr.decode_joint_state(data)
        recorded[stamp] = dict(zip(names, position))
    for state in states:
        message = state['message']
        assert dict(zip(message['name'], message['position'])) == recorded[_stamp_ns(state)]
    # and the script's fields are sane: the tracking error the fast loop keeps small, the
    # reference model and the trajectory where the state is, within the joints' range
    fields = {field: _rows(outputs, field) for field in
              ('error_deg', 'reference_model_deg', 'trajectory_deg', 'position_deg')}
    sampled = np.all([np.isfinite(v).all(axis=1) for v in fields.values()], axis=0)
    assert sampled.sum() >= len(states) // 2, fields
    assert np.abs(fields.pop('error_deg')[sampled]).max() < 5.0
    for field, values in fields.items():
        assert np.abs(values[sampled]).max() < 180.0, field


def test_the_script_check_reports_what_lichtblick_would_not_compile(tmp_path):
    # the layout's script compiles against Lichtblick's message types; the same script
    # reading the stamp's `nanosec` (how ROS 2 decodes it, where those types say `nsec`)
    # does not, and is not run
    node = _node()
    script = foxglove_layout()['userNodes']['joints']['sourceCode']
    broken = script.replace('seconds(state.header.stamp)', 'state.header.stamp.nanosec * 1e-9')
    assert broken != script
    channels = [{'name': topic, 'schemaName': topics.by_name(topic).type,
                 'schema': message_definition(topics.by_name(topic).type)}
                for topic in SCRIPT_INPUTS]
    check = ('const { userScripts } = require("./user_scripts");'
             'const { parse } = require("@foxglove/rosmsg");'
             'const [scripts, channels] = JSON.parse(require("fs").readFileSync(0, "utf8"));'
             'const datatypes = new Map();'
             'for (const c of channels) { const d = parse(c.schema, { ros2: true });'
             '  datatypes.set(c.schemaName, d[0].definitions);'
             '  for (const t of d.slice(1)) datatypes.set(t.name, t.definitions); }'
             'const out = scripts.map((source) => userScripts({ userNodes: { s: { name: "s",'
             '  sourceCode: source } } }, channels, datatypes)[0]);'
             'process.stdout.write(JSON.stringify(out.map((s) => [s.diagnostics,'
             '  typeof s.process])));')
    done = subprocess.run([node, '-e', check], cwd=JS, input=json.dumps([[script, broken],
                                                                         channels]),
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    (shipped, shipped_run), (wrong, wrong_run) = json.loads(done.stdout)
    assert shipped == [] and shipped_run == 'function'
    assert any("'nanosec' does not exist" in d for d in wrong) and wrong_run == 'undefined'
