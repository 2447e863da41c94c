"""Single nodes as real processes: player into joint controller, parameters, colcon build."""
import os
import pathlib
import subprocess
import sys
import time

from conftest import as_read
from conftest import node_command
from conftest import ROOT
from conftest import wait_recorded
import numpy as np
import pytest
import yaml

from exo_rmrctc.core.params import load_config
from exo_rmrctc.core.run_setup import build_setup
from exo_rmrctc.core.run_setup import plant_description
from exo_rmrctc.core.simulator import simulate
from exo_rmrctc.io.run_bag import write_run

# Real processes on two shared cores: one rerun absorbs a scheduling accident; a test that
# fails twice fails (docs/dependencies.md).
pytestmark = [pytest.mark.process, pytest.mark.flaky(reruns=1, reruns_delay=2)]
EXECUTABLES = ('trajectory_publisher', 'model_node', 'joint_controller', 'plant_simulator',
               'recorder', 'player')


def _params_file(tmp_path, overrides=None):
    path = tmp_path / 'params.yaml'
    path.write_text(load_config(overrides=overrides).to_yaml())
    return path


def _spin_until(node, predicate, timeout):
    import rclpy
    end = time.monotonic() + timeout
    while time.monotonic() < end and not predicate():
        rclpy.spin_once(node, timeout_sec=0.05)
    return predicate()


def test_player_feeds_the_joint_controller(tmp_path, ros_env, processes, test_node):
    from std_msgs.msg import Float64MultiArray

    from exo_rmrctc.io.topics import JOINT_STATES
    from exo_rmrctc.ros.qos import qos_profile
    QOS = qos_profile(JOINT_STATES)
    setup = build_setup(load_config(overrides={'/**': {'scenario': 'simultaneous'}}))
    recorded = simulate(setup, 'rmrctc', duration=1.0)
    bag = tmp_path / 'recorded.mcap'
    write_run(recorded, bag)
    received = []
    commands = test_node.create_subscription(Float64MultiArray, '/effort_controller/commands',
                                             lambda m: received.append(np.array(m.data)), QOS)
    # As recorded, and in lockstep: the controller then answers each state, in order, with
    # the model tick that its step needs, so it computes what the offline run did whatever
    # the order in which the two topics arrive, at any host speed. The player keeps the
    # recorded stamps, which lie on the lockstep grid. A controller that lags behind answers
    # what it queued meanwhile; only a lag longer than the ticks it keeps (a second) could
    # lose a state, and playing at a fifth of the rate keeps that far off.
    params = _params_file(tmp_path, {'/**': {'scenario': 'simultaneous', 'lockstep': True}})
    processes(node_command('joint_controller', '--params-file', str(params)), ros_env,
              tmp_path / 'controller.log')
    # only once our subscription has matched the controller's command publisher may the
    # player start: volatile messages sent before matching are lost
    assert _spin_until(test_node, lambda: commands.get_publisher_count() >= 1, 60.0)
    processes(node_command('player', '-p', f'path:={bag}', '-p',
                           'topics:=[/exo/model_state, /joint_states]', '-p',
                           'start_delay_s:=30.0', '-p', 'restamp:=false', '-p', 'rate:=0.2'),
              ros_env, tmp_path / 'player.log')
    n = len(recorded.t)
    growth = {'count': 0, 'since': time.monotonic()}

    def finished():
        if len(received) != growth['count']:
            growth.update(count=len(received), since=time.monotonic())
        return len(received) >= n or (received and time.monotonic() - growth['since'] > 10.0)
    assert _spin_until(test_node, finished, 120.0), len(received)
    # the controller recomputes the recorded commands. The player waits for every topic's
    # subscriber and then a settling second, yet a fresh-clone run still lost the very first
    # message once in a while: a volatile reader drops what arrives before it has matched the
    # writer on its side (the writer's match count cannot show that). State 0's error is zero,
    # so losing it changes no later command: at most that one may be missing.
    lost = n - len(received)
    assert lost <= 1, lost
    np.testing.assert_allclose(np.array(received), recorded.tau_cmd[lost:], atol=1e-9, rtol=0)


def test_bad_parameter_file_exits_naming_the_parameter(tmp_path, ros_env):
    doc = yaml.safe_load(load_config().to_yaml())
    doc['joint_controller']['ros__parameters']['kv'] = [1.0] * 6
    bad = tmp_path / 'bad.yaml'
    bad.write_text(yaml.safe_dump(doc))
    done = subprocess.run(node_command('joint_controller', '--params-file', str(bad)),
                          env=ros_env, capture_output=True, text=True, timeout=60)
    assert done.returncode == 2
    assert 'parameter kv' in done.stderr and 'must have 7 values' in done.stderr
    doc = yaml.safe_load(load_config().to_yaml())
    doc['/**']['ros__parameters']['base_period_s'] = 5.0
    bad.write_text(yaml.safe_dump(doc))
    done = subprocess.run(node_command('plant_simulator', '--params-file', str(bad)),
                          env=ros_env, capture_output=True, text=True, timeout=60)
    assert done.returncode == 2 and 'base_period_s' in done.stderr


def _parameter_calls(client, node):
    """(set(name, ParameterValue msg) -> SetParametersResult, set_atomically(list of
    (name, value msg)), get(name) -> ParameterValue msg) through an AsyncParameterClient."""
    from rcl_interfaces.msg import Parameter as ParameterMsg
    import rclpy
    from rclpy.parameter import Parameter

    def wait(future):
        rclpy.spin_until_future_complete(node, future, timeout_sec=10.0)
        assert future.done()
        return future.result()

    def as_parameters(pairs):
        return [Parameter.from_parameter_msg(ParameterMsg(name=name, value=value))
                for name, value in pairs]

    def set_one(name, value):
        return wait(client.set_parameters(as_parameters([(name, value)]))).results[0]

    def set_atomically(pairs):
        return wait(client.set_parameters_atomically(as_parameters(pairs))).result

    def get(name):
        return wait(client.get_parameters([name])).values[0]
    return set_one, set_atomically, get


def _doubles(values):
    from rcl_interfaces.msg import ParameterType
    from rcl_interfaces.msg import ParameterValue
    return ParameterValue(type=ParameterType.PARAMETER_DOUBLE_ARRAY,
                          double_array_value=[float(v) for v in values])


@pytest.mark.parametrize('conditions, controller', [('ideal', 'rmrctc'),
                                                    ('realistic', 'rmrctc-observer')])
def test_every_writable_parameter_is_applied_or_refused(tmp_path, ros_env, processes,
                                                        test_node, conditions, controller):
    # Every parameter the running joint controller declares: the read-only ones (the table's,
    # and the gains of the controllers it does not run) refuse any change; each of the
    # running law's gains refuses a value with a NaN, the wrong length, a negative element or
    # one that destabilises the loop, naming the parameter, and takes a value within the
    # design; get_parameters then shows the good value and never a bad one
    from rclpy.parameter_client import AsyncParameterClient

    from exo_rmrctc.config import offline_files
    from exo_rmrctc.core.control.laws import by_name
    from exo_rmrctc.core.params import NODES
    from exo_rmrctc.core.params import SHARED
    config = load_config(offline_files(conditions), {'/**': {'controller': controller}})
    path = tmp_path / 'params.yaml'
    path.write_text(config.to_yaml())
    processes(node_command('joint_controller', '--params-file', str(path)), ros_env,
              tmp_path / 'controller.log')
    client = AsyncParameterClient(test_node, 'joint_controller')
    assert client.wait_for_services(timeout_sec=30.0)
    set_one, _set_atomically, get = _parameter_calls(client, test_node)
    gains = [name for name in by_name(controller).gains if name]
    table = SHARED + NODES['joint_controller']
    for param in table:
        if param.name in gains:
            continue
        before = get(param.name)
        result = set_one(param.name, before)
        assert not result.successful, param.name
        assert 'read-only' in result.reason, (param.name, result.reason)
        assert get(param.name) == before, param.name
    p = config['joint_controller']
    for name in gains:
        nominal = list(p[name])
        for bad, why in (([float('nan')] + nominal[1:], 'must be finite'),
                         (nominal[:6], 'must have 7 values'),
                         ([-5.0] + nominal[1:], 'must be finite and in [0, inf]'),
                         ([50.0 * v for v in nominal], 'must keep the sampled loop stable')):
            result = set_one(name, _doubles(bad))
            assert not result.successful, (name, bad)
            assert why in result.reason and f'{name}: ' in result.reason, result.reason
            assert list(get(name).double_array_value) == nominal, (name, bad)
        good = [0.9 * v for v in nominal]
        result = set_one(name, _doubles(good))
        assert result.successful, (name, result.reason)
        assert list(get(name).double_array_value) == good, name
        assert set_one(name, _doubles(nominal)).successful, name


def test_destabilising_gains_are_refused_on_the_running_graph(tmp_path, ros_env):
    # Lockstep on the realistic set (rmrctc-observer): before the plant's first step,
    # observer_kp 1e9, then observer_kp 1.6e5 with observer_kv 0 together, are refused, and
    # observer_kp x 0.9 is applied. The run is then the offline simulation with that one
    # change, to the lockstep's 1e-9: the refused gains never reached the loop, the good one
    # did at once; and no following-error fault occurs
    import rclpy
    from rclpy.parameter_client import AsyncParameterClient

    from exo_rmrctc.analysis.report import last_diagnostics
    from exo_rmrctc.config import load_setup
    from exo_rmrctc.config import offline_files
    from exo_rmrctc.io.run_reader import read_run
    from exo_rmrctc.launcher.graph_run import run_graph
    files = offline_files('realistic')
    shared = {'scenario': 'simultaneous'}
    config = load_config(files, {'/**': dict(shared, lockstep=True, duration_s=2.0)})
    nominal = config['joint_controller']['observer_kp']
    good = [0.9 * v for v in nominal]
    results = {}

    def during(_graph, node, elapsed):
        if results:
            return
        client = AsyncParameterClient(node, 'joint_controller')
        assert client.wait_for_services(timeout_sec=30.0)
        set_one, set_atomically, get = _parameter_calls(client, node)
        results['1e9'] = set_one('observer_kp', _doubles([1e9] * 7))
        results['no damping'] = set_atomically([('observer_kp', _doubles([1.6e5] * 7)),
                                                ('observer_kv', _doubles([0.0] * 7))])
        results['shown after the refusals'] = (list(get('observer_kp').double_array_value),
                                               list(get('observer_kv').double_array_value))
        results['good'] = set_one('observer_kp', _doubles(good))
        results['elapsed'] = elapsed
        rclpy.spin_once(node, timeout_sec=0.01)

    bag, info = run_graph(config, tmp_path, tmp_path / 'run.mcap',
                          domain_id=int(ros_env['ROS_DOMAIN_ID']), during=during,
                          progress=lambda *_: None)
    assert all(code == 0 for code in info.codes.values()), info.codes
    assert results['elapsed'] == 0.0            # before the plant's first step
    for key in ('1e9', 'no damping'):
        assert not results[key].successful, key
        assert 'must keep the sampled loop stable' in results[key].reason, results[key].reason
    assert results['shown after the refusals'] == (
        nominal, config['joint_controller']['observer_kv'])
    assert results['good'].successful, results['good'].reason
    # a lockstep run this short can end before the node's first 1 Hz report; the equality
    # with the offline run below holds only without a fault (its safe torque would differ)
    diag = last_diagnostics(bag).get('joint_controller')
    assert diag is None or diag['following_error_faults'] == '0', diag
    graph = read_run(bag)
    changed = {'/**': shared, 'joint_controller': {'observer_kp': good}}
    offline = simulate(load_setup(load_config(files, changed)), duration=2.0)
    read = as_read(offline, config)
    for name in ('q', 'tau_cmd'):
        np.testing.assert_allclose(getattr(graph, name)[:-1], read.get(name, getattr(
            offline, name))[:-1], atol=1e-9, rtol=0, err_msg=name)


@pytest.mark.slow
def test_colcon_build_and_ros2_run_resolution(tmp_path, ros_env):
    ws = tmp_path / 'ws'
    (ws / 'src').mkdir(parents=True)
    (ws / 'src' / 'exo_rmrctc').symlink_to(ROOT)
    colcon = [sys.executable, '-m', 'colcon']
    listed = subprocess.run(colcon + ['list'], cwd=ws, capture_output=True, text=True,
                            env=ros_env, timeout=120)
    assert 'ros.ament_python' in listed.stdout, listed.stdout + listed.stderr
    built = subprocess.run(colcon + ['build'], cwd=ws, capture_output=True, text=True,
                           env=ros_env, timeout=300)
    assert built.returncode == 0, built.stdout + built.stderr
    bag = tmp_path / 'b.mcap'
    # with /tf, whose type (tf2_msgs) the player cannot publish here: it leaves it out
    setup = build_setup(load_config(overrides={'/**': {'scenario': 'simultaneous'}}))
    write_run(simulate(setup, 'rmrctc', duration=0.2), bag,
              robot_description=plant_description(setup))
    params = _params_file(tmp_path)
    extra = {'recorder': f'-p path:={tmp_path / "rec.mcap"}', 'player': f'-p path:={bag}'}
    for exe in EXECUTABLES:
        # what `ros2 run exo_rmrctc <exe>` does: the package prefix from the ament index,
        # then <prefix>/lib/exo_rmrctc/<exe>
        script = (f'source {ws}/install/setup.bash && '
                  f'prefix=$({sys.executable} -c "from ament_index_python.packages import '
                  f'get_package_prefix; print(get_package_prefix(\'exo_rmrctc\'))") && '
                  f'exec "$prefix/lib/exo_rmrctc/{exe}" --ros-args --params-file {params} '
                  f'{extra.get(exe, "")}')
        p = subprocess.Popen(['bash', '-c', script], env=ros_env, stdout=subprocess.PIPE,
                             stderr=subprocess.STDOUT, start_new_session=True, text=True)
        try:
            # up, then stopped with SIGINT: a fixed 4 s once caught a node still importing
            # on a slow host (its KeyboardInterrupt then exits -2). Up is built: the install
            # is new to numba's cache, so a node compiles its kernels while it is already in
            # the graph, and a SIGINT the compiler drops is only raised once it is built
            assert _wait_built(exe, p), f'{exe} never started: {p.stdout.read()}'
            time.sleep(1.0)
            assert p.poll() is None, f'{exe} exited early: {p.stdout.read()}'
        finally:
            if p.poll() is None:
                os.killpg(p.pid, 2)
            try:
                code = p.wait(10)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, 9)
                code = p.wait(5)
        assert code == 0, (exe, code, p.stdout.read())
    assert pathlib.Path(ws / 'install/exo_rmrctc/share/exo_rmrctc/config/default.yaml').is_file()


def _wait_built(name, process, timeout=120.0):
    """Whether a node called `name` was built (it publishes /diagnostics, which every node
    of the package sets up after its loop and compiled kernels) before `process` exited or
    `timeout` s passed; the deadline only ends a test whose node never starts."""
    import rclpy
    context = rclpy.context.Context()
    rclpy.init(context=context)
    try:
        probe = rclpy.create_node('start_probe', context=context)
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline and process.poll() is None:
            if name in probe.get_node_names() and any(
                    topic == '/diagnostics' for topic, _ in
                    probe.get_publisher_names_and_types_by_node(name, '/')):
                return True
            time.sleep(0.2)
        return False
    finally:
        rclpy.shutdown(context=context)


@pytest.mark.parametrize('sig', ['SIGINT', 'SIGTERM'])
def test_recorder_finalises_the_bag_on_signal(tmp_path, ros_env, processes, sig):
    import signal as signals

    from mcap.reader import make_reader
    bag = tmp_path / 'rec.mcap'
    rec = processes(node_command('recorder', '-p', f'path:={bag}'), ros_env,
                    tmp_path / 'recorder.log')
    plant = processes(node_command('plant_simulator', '--params-file',
                                   str(_params_file(tmp_path))), ros_env, tmp_path / 'plant.log')
    # both up, the plant publishing its paused state, and its states recorded
    assert wait_recorded(bag) > 500
    os.killpg(rec.pid, getattr(signals, sig))
    assert rec.wait(15) == 0
    del plant
    with open(bag, 'rb') as f:
        summary = make_reader(f).get_summary()   # written only when the file is finalised
    assert summary is not None and summary.statistics.message_count > 500


@pytest.mark.parametrize('gap_ms', [2, 10, 20])
def test_a_second_interrupt_during_the_close_does_not_tear_the_bag(tmp_path, ros_env, processes,
                                                                   gap_ms):
    # a second Ctrl-C a few ms after the first, while the recorder finalises its bag
    import signal as signals

    from exo_rmrctc.io.bag_reader import scan
    bag = tmp_path / 'rec.mcap'
    rec = processes(node_command('recorder', '-p', f'path:={bag}'), ros_env,
                    tmp_path / 'recorder.log')
    processes(node_command('plant_simulator', '--params-file', str(_params_file(tmp_path))),
              ros_env, tmp_path / 'plant.log')
    assert wait_recorded(bag) > 500
    os.killpg(rec.pid, signals.SIGINT)
    time.sleep(gap_ms * 1e-3)
    os.killpg(rec.pid, signals.SIGINT)
    # passed over while the nodes close; one that comes after the close is done ends the
    # exiting process as interrupted, as Python does (the close may take less than the gap)
    assert rec.wait(15) in (0, -signals.SIGINT)
    damage = scan(bag)
    assert damage.whole and damage.messages > 500, damage


def test_nodes_started_by_hand_run_after_exo_rmrctc_start(tmp_path, ros_env, processes,
                                                         test_node):
    # The README's recipe for nodes started by hand: the graph's parameters from `params`,
    # the nodes in a container, then `exo-rmrctc start`, which calls the plant's ~/start and
    # the trajectory's as `run` does; the reference then flows and the leg is commanded.
    # Without the nodes, start waits --wait s and says what is missing.
    from std_msgs.msg import Float64MultiArray

    from exo_rmrctc.io import topics
    from exo_rmrctc.ros.qos import input_profile
    cli = [sys.executable, '-m', 'exo_rmrctc.cli']
    alone = subprocess.run(cli + ['start', '--wait', '1'], env=ros_env, capture_output=True,
                           text=True, timeout=60)
    assert alone.returncode == 1 and alone.stderr.splitlines() == [
        f'error: no /trajectory_publisher/start within 1 s (domain {ros_env["ROS_DOMAIN_ID"]}): '
        'start the nodes first'], alone.stderr
    params = tmp_path / 'params.yaml'
    subprocess.run(cli + ['params', '--scenario', 'sequential', '-o', str(params)],
                   env=ros_env, check=True, timeout=120, capture_output=True)
    processes([sys.executable, '-m', 'exo_rmrctc.nodes.container', 'trajectory_publisher',
               'model_node', 'joint_controller', 'plant_simulator', '--ros-args',
               '--params-file', str(params)], ros_env, tmp_path / 'container.log')
    references, commands = [], []
    test_node.create_subscription(Float64MultiArray, topics.REFERENCE, references.append,
                                  input_profile(topics.REFERENCE))
    test_node.create_subscription(Float64MultiArray, topics.COMMANDS, commands.append,
                                  input_profile(topics.COMMANDS))
    done = subprocess.run(cli + ['start', '--wait', '60'], env=ros_env, capture_output=True,
                          text=True, timeout=120)
    assert done.returncode == 0, (done.stdout, done.stderr)
    assert done.stdout.splitlines() == ['/plant_simulator/start: started',
                                        '/trajectory_publisher/start: started'], done.stdout
    assert _spin_until(test_node, lambda: len(references) > 100 and len(commands) > 1000,
                       60.0), (len(references), len(commands))
    # each node said, once up, what it waits for
    log = (tmp_path / 'container.log').read_text()
    domain = ros_env['ROS_DOMAIN_ID']
    assert (f'[plant_simulator]: up in domain {domain}; waits for ~/start (`exo-rmrctc start`, '
            'or `exo-rmrctc run`), then /effort_controller/commands') in log, log
    assert (f'[joint_controller]: up in domain {domain}; waits for /joint_states, then '
            '/exo/model_state') in log, log
