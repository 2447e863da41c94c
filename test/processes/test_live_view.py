"""The live view (nodes/live_view.py, io/live.py) and `exo-rmrctc view`, with a real
WebSocket client on loopback (test/processes/viewer.py): the channels and schemas are the bag's,
a lockstep run's messages and /tf are the bag's message for message, a stuck viewer costs the
graph nothing and is counted, and a bag plays with its recorded times."""
import threading

import numpy as np
import pytest
from viewer import free_port
from viewer import Viewer

from exo_rmrctc.analysis.report import last_diagnostics
from exo_rmrctc.core.params import load_config
from exo_rmrctc.io import topics
from exo_rmrctc.io.live import bag_messages
from exo_rmrctc.io.live import LiveSink
from exo_rmrctc.io.live import play
from exo_rmrctc.io.mcap_ros2 import message_definition
from exo_rmrctc.io.mcap_ros2 import read_messages
from exo_rmrctc.io.run_bag import read_run
from exo_rmrctc.launcher.graph_run import run_graph

pytestmark = [pytest.mark.process, pytest.mark.flaky(reruns=1, reruns_delay=2)]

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
