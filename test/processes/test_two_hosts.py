"""The graph on two hosts: the exoskeleton's onboard computer (trajectory publisher, model
node, joint controller in one container) and the simulator station (plant simulator and
recorder, started by `exo-rmrctc run --remote`), each in a network namespace of its own,
joined by a veth pair that the test makes and removes. DDS runs over UDP only (no shared
memory between the namespaces), discovered as across real machines. In lockstep the run
must equal the offline simulator of the same (default) flags."""
import os
import signal
import subprocess
import sys

from conftest import as_read
import numpy as np
import pytest

from exo_rmrctc.config import load_setup
from exo_rmrctc.config import offline_files
from exo_rmrctc.core.params import load_config
from exo_rmrctc.core.simulator import simulate
from exo_rmrctc.io.run_reader import read_run

pytestmark = [pytest.mark.process, pytest.mark.flaky(reruns=1, reruns_delay=2)]
ONBOARD = ('trajectory_publisher', 'model_node', 'joint_controller')
DURATION_S = 3.0


def _ip(*args, check=True):
    return subprocess.run(['ip', *args], capture_output=True, text=True, check=check,
                          timeout=30)


@pytest.fixture
def two_hosts():
    """Two network namespaces (onboard 10.77.<n>.1, station .2) on one veth link; yields
    (onboard, station, their addresses); removed afterwards, whatever happened."""
    tag = f'{os.getpid() % 10000}'
    onboard, station = f'exo_onboard_{tag}', f'exo_station_{tag}'
    subnet = f'10.77.{os.getpid() % 250}'
    try:
        _ip('netns', 'add', onboard)
    except (OSError, subprocess.CalledProcessError) as exc:
        pytest.skip(f'cannot make network namespaces here (needs root and iproute2): {exc}')
    try:
        _ip('netns', 'add', station)
        _ip('link', 'add', f'exo_a{tag}', 'netns', onboard, 'type', 'veth', 'peer', 'name',
            f'exo_b{tag}', 'netns', station)
        for ns, dev, host in ((onboard, f'exo_a{tag}', 1), (station, f'exo_b{tag}', 2)):
            _ip('-n', ns, 'addr', 'add', f'{subnet}.{host}/24', 'dev', dev)
            _ip('-n', ns, 'link', 'set', dev, 'up', 'multicast', 'on')
            _ip('-n', ns, 'link', 'set', 'lo', 'up')
            # DDS discovery multicasts; on a real LAN the default route carries it
            _ip('-n', ns, 'route', 'add', '224.0.0.0/4', 'dev', dev)
        yield onboard, station, f'{subnet}.1', f'{subnet}.2', f'exo_b{tag}'
    finally:
        for ns in (station, onboard):
            # whatever still runs there (a launcher killed on a timeout leaves its graph)
            pids = _ip('netns', 'pids', ns, check=False).stdout.split()
            for pid in pids:
                try:
                    os.kill(int(pid), signal.SIGKILL)
                except (ProcessLookupError, ValueError):
                    pass
            _ip('netns', 'del', ns, check=False)


def _host_env(domain, discovery, peer):
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), FASTDDS_BUILTIN_TRANSPORTS='UDPv4')
    env.pop('ROS_STATIC_PEERS', None)
    if discovery == 'subnet':
        env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'SUBNET'
    else:                                  # unicast to the other host only
        env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
        env['ROS_STATIC_PEERS'] = peer
    return env


@pytest.mark.parametrize('discovery', ['subnet', 'static_peers'])
def test_graph_across_two_hosts_equals_offline(tmp_path, two_hosts, processes, discovery):
    from conftest import fresh_domain
    onboard, station, onboard_ip, station_ip, station_dev = two_hosts
    domain = fresh_domain()
    params = tmp_path / 'graph.yaml'
    cli = [sys.executable, '-m', 'exo_rmrctc.cli']
    subprocess.run(cli + ['params', '--sim-time', '--scenario', 'simultaneous', '--duration',
                          str(DURATION_S), '-o', str(params)], check=True, timeout=60)
    processes(['ip', 'netns', 'exec', onboard, sys.executable, '-m',
               'exo_rmrctc.nodes.container', *ONBOARD, '--ros-args', '--params-file',
               str(params)], _host_env(domain, discovery, station_ip),
              tmp_path / 'onboard.log')
    bag = tmp_path / 'run.mcap'
    station_run = subprocess.Popen(
        ['ip', 'netns', 'exec', station, *cli, 'run', '--sim-time', '--config', str(params),
         '--scenario', 'simultaneous', '--duration', str(DURATION_S), '--remote',
         ','.join(ONBOARD), '--domain-id', str(domain), '--discovery-range',
         'subnet' if discovery == 'subnet' else 'localhost', '--bag', str(bag),
         '--no-figures'], env=_host_env(domain, discovery, onboard_ip),
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, start_new_session=True)
    try:
        # generous: the launcher itself gives up after 60 s without the remote nodes
        output, _ = station_run.communicate(timeout=240)
    except subprocess.TimeoutExpired:
        os.killpg(station_run.pid, signal.SIGINT)      # its own clean-up stops its graph
        try:
            output, _ = station_run.communicate(timeout=20)
        except subprocess.TimeoutExpired:
            os.killpg(station_run.pid, signal.SIGKILL)
            output, _ = station_run.communicate()
    onboard_log = (tmp_path / 'onboard.log').read_text(errors='replace')[-2000:]
    assert station_run.returncode == 0, output[-3000:] + onboard_log
    graph = read_run(bag)
    # `params` and `simulate` start from the same condition set (realistic) and controller
    offline = simulate(load_setup(load_config(offline_files(), {'/**': {
        'scenario': 'simultaneous'}})), duration=DURATION_S)
    assert len(graph.t) == len(offline.t)
    read = as_read(offline, load_config(offline_files()))      # the encoder's reading
    for name in ('q', 'qd', 'q_model', 'tau_cmd'):
        np.testing.assert_allclose(getattr(graph, name)[:-1], read.get(name, getattr(
            offline, name))[:-1], atol=1e-9, rtol=0, err_msg=name)
    # the onboard computer's messages crossed the link: 3000 commands alone are about
    # 300 kB with their RTPS headers
    received = subprocess.run(['ip', 'netns', 'exec', station, 'cat',
                               f'/sys/class/net/{station_dev}/statistics/rx_bytes'],
                              capture_output=True, text=True, check=True).stdout
    assert int(received) > 200_000
    coverage = graph.meta['recording']
    assert coverage['/joint_states']['coverage'] == '100.00 %', coverage
