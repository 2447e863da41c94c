"""The whole graph as real processes (exo-rmrctc run's launcher), isolated domain."""
import collections

from conftest import as_read
import numpy as np
import pytest

from exo_rmrctc.analysis.report import last_diagnostics
from exo_rmrctc.config import load_setup
from exo_rmrctc.config import offline_files
from exo_rmrctc.config import packaged
from exo_rmrctc.core.params import load_config
from exo_rmrctc.core.run_setup import conditions_meta
from exo_rmrctc.core.safety import checks
from exo_rmrctc.core.simulator import PLANT_STATE_TRUE
from exo_rmrctc.core.simulator import simulate
from exo_rmrctc.io.mcap_ros2 import read_messages
from exo_rmrctc.io.run_bag import command_delays
from exo_rmrctc.io.run_bag import PLANT_STATE_READ
from exo_rmrctc.io.run_reader import read_run
from exo_rmrctc.launcher.graph_run import run_graph

# Real processes on two shared cores: one rerun absorbs a scheduling accident; a test that
# fails twice fails (docs/dependencies.md).
pytestmark = [pytest.mark.process, pytest.mark.flaky(reruns=1, reruns_delay=2)]


@pytest.mark.slow
@pytest.mark.parametrize('conditions, controller, duration, engine', [
    ('ideal', None, 8.0, 'builtin'),      # Eq 54 as printed on the controller's own model
    ('realistic', None, 8.0, 'builtin'),  # rmrctc-observer: the mass matrix over DDS
    ('realistic', 'ctc', 2.0, 'builtin'),  # the reference and the model ticks at 1 kHz
    ('realistic', None, 4.0, 'mujoco'),   # the other physics behind the same topics
])
def test_lockstep_graph_equals_the_offline_simulator(tmp_path, ros_env, conditions,
                                                     controller, duration, engine):
    shared = {'scenario': 'simultaneous'} | ({'controller': controller} if controller else {})
    files = offline_files(conditions)
    plant = {'plant_simulator': {'engine': engine}}
    config = load_config(files, {'/**': dict(shared, lockstep=True, duration_s=duration)}
                         | plant)
    bag, info = run_graph(config, tmp_path, tmp_path / 'run.mcap',
                          domain_id=int(ros_env['ROS_DOMAIN_ID']), progress=lambda *_: None)
    assert all(code == 0 for code in info.codes.values()), info.codes
    graph = read_run(bag)
    offline = simulate(load_setup(load_config(files, {'/**': shared} | plant)),
                       duration=duration)
    assert offline.meta['plant_engine'] == engine
    assert len(graph.t) == len(offline.t) == int(round(duration * 1000)) + 1
    np.testing.assert_allclose(graph.t, offline.t, atol=1e-12)
    # every row but the last: the plant stops at the end, the offline loop steps once more;
    # the bag holds the state as the plant's encoder reads it (what a driver publishes)
    read = as_read(offline, config)
    for name in ('q', 'qd', 'q_model', 'tau_cmd'):
        np.testing.assert_allclose(getattr(graph, name)[:-1], read.get(name, getattr(
            offline, name))[:-1], atol=1e-9, rtol=0, err_msg=name)
    # and the bag says what ran, as an offline run's does, and what its errors are of
    for key, value in conditions_meta(load_setup(config)).items():
        assert graph.meta[key] == offline.meta[key] == value, key
    assert (graph.meta['plant_state'], offline.meta['plant_state']) == (PLANT_STATE_READ,
                                                                         PLANT_STATE_TRUE)


# Real time on this shared host: a 3 s run can meet a stall of the host that trips the
# watchdogs (bench/bench_host_stalls.py prints the host's stalls; CHANGELOG.md, "Real time:
# what was tried", item 8); two reruns, not one.
@pytest.mark.flaky(reruns=2, reruns_delay=2)
@pytest.mark.parametrize('engine', ['builtin', 'mujoco'])
def test_real_time_graph_runs_and_records_every_topic(tmp_path, ros_env, engine):
    # Real time on two shared cores: the graph runs on the wall clock, every topic is
    # recorded at its rate, everything exits cleanly, and the plant tracks the reference
    # (with the coupled real-time gains and every thread of the control processes at
    # SCHED_FIFO; docs/graph.md), with either physics engine.
    config = load_config(packaged('realtime.yaml'),
                         overrides={'/**': {'scenario': 'sequential', 'duration_s': 3.0},
                                    'plant_simulator': {'engine': engine}})
    bag, info = run_graph(config, tmp_path, tmp_path / 'run.mcap',
                          domain_id=int(ros_env['ROS_DOMAIN_ID']), progress=lambda *_: None)
    assert all(code == 0 for code in info.codes.values()), info.codes
    assert all(m and m > 20 for m in info.memory.values()), info.memory
    counts = collections.Counter()
    for topic, *_ in read_messages(bag):
        counts[topic] += 1
    result = read_run(bag)
    running = np.abs(result.qd).max(axis=1) > 0
    span = result.t[running][-1] - result.t[running][0]
    assert span > 2.5
    # every topic is in the bag, and nothing is lost silently: the bag holds what the
    # recorder counted as received, and on a topic with one publisher the publisher sent
    # nothing the recorder did not get (rmw's sequence numbers). How many cycles the plant
    # ran in a host stall is a benchmark figure (bench/bench_graph.py), not a test.
    for topic in ('/joint_states', '/effort_controller/commands', '/exo/reference',
                  '/exo/model_state', '/exo/plant/friction_torque'):
        assert counts[topic] > 0, topic
    assert counts['/joint_states'] > 1000 * span * 0.5      # the plant ran at the base rate
    assert counts['/diagnostics'] >= 2
    for topic, coverage in result.meta['recording'].items():
        assert coverage['received'] == counts[topic], (topic, coverage, counts[topic])
        if coverage['lost'] != 'n/a (several publishers)':
            assert int(coverage['lost']) == 0, (topic, coverage)
    # the bag records every command's state-to-command delay (publish times), which offline
    # runs replay (--delay-from)
    delays = command_delays(bag, 1e-3)
    # one per period from the first command on; most commands act at the next cycle
    assert len(delays) >= 0.9 * counts['/effort_controller/commands']
    assert np.all(delays >= 1) and np.median(delays) == 1
    replay = simulate(load_setup(load_config(overrides={
        '/**': {'scenario': 'sequential'}, 'simulator': {'delay_from': str(bag)}})),
        'rmrctc', duration=0.2)
    assert replay.meta['delay_periods'] == f'from {bag}'
    # the model follows the reference (it runs open loop, so real-time jitter cannot upset
    # it): the reference model really ran on the wall clock
    moving = result.t >= result.t[running][0]
    gap = np.nanmax(np.abs(result.q_model[moving] - result.q_ref[moving]))
    assert gap < np.radians(0.5), np.degrees(gap)
    # ... and the plant follows the model, unless the host could not keep up. A host slower
    # than the graph's budget (seen on this machine kind on slow days, and reproduced with a
    # CPU quota of 0.4 core) makes commands time out; the safety layer then holds safe
    # torque and the leg leaves the reference. That is correct behaviour, so the verdict
    # cannot be "tracks" at any host speed: it is "tracks, or says in /diagnostics that it
    # went to safe torque and why". On a quiet host it tracks well inside the bound below
    # (bench/bench_graph.py prints the max error per joint against the offline run).
    diag = last_diagnostics(bag)
    plant, controller = diag['plant_simulator'], diag['joint_controller']
    assert plant['plant_engine'] == engine
    safe_entries = int(plant['safe_mode_entries']) + int(controller['safe_mode_entries'])
    worst = np.degrees(np.nanmax(np.abs(result.error[moving])))
    if safe_entries == 0:
        assert int(plant['command_timeouts']) == 0, plant
        assert worst < 1.0, (worst, plant, controller)
        limit = np.asarray(config['plant_simulator']['effort_limit'])
        assert np.nanmax(np.abs(result.tau_applied) / limit) < 0.95      # never saturated
    else:
        # the host fell behind: the reason is reported (the plant's missed cycles or the
        # timeouts that sent it to safe torque), and safe torque kept the leg in range
        assert int(plant['skipped']) > 0 or int(plant['command_timeouts']) > 0, plant
        assert np.isfinite(result.q).all()
        assert np.abs(result.q).max() < checks.MAX_POSITION


def test_recorded_bag_reads_with_another_reader(tmp_path, ros_env):
    rosbags = pytest.importorskip('rosbags.highlevel')
    config = load_config(overrides={'/**': {'scenario': 'simultaneous', 'lockstep': True,
                                            'duration_s': 0.5}})
    bag, info = run_graph(config, tmp_path, tmp_path / 'run.mcap',
                          domain_id=int(ros_env['ROS_DOMAIN_ID']), progress=lambda *_: None)
    ours = read_run(bag)
    seen = collections.Counter()
    with rosbags.AnyReader([bag]) as reader:
        assert {c.topic for c in reader.connections} >= {
            '/joint_states', '/effort_controller/commands', '/exo/reference',
            '/exo/model_state', '/diagnostics', '/clock'}
        for conn, _ts, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            if conn.topic == '/joint_states':
                np.testing.assert_allclose(msg.position, ours.q[seen[conn.topic]])
            seen[conn.topic] += 1
    assert seen['/joint_states'] == len(ours.t) == 501
