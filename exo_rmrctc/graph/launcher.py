"""`exo-rmrctc run`: the node graph, each node its own process, as `ros2 launch` would start it.

Starts recorder, plant_simulator, joint_controller, model_node and trajectory_publisher with
one parameter file, waits until every topic has its publishers and subscribers, starts the
plant and the trajectory (their ~/start services), runs for the duration (wall time, or sim
time in lockstep), stops every process (SIGINT, then SIGKILL after a grace period, also on
Ctrl-C or failure) and reports from the bag. Discovery stays on this host unless asked.
"""
from dataclasses import dataclass
from dataclasses import field
import os
import pathlib
import signal
import subprocess
import sys
import time

GRAPH_NODES = ('recorder', 'plant_simulator', 'joint_controller', 'model_node',
               'trajectory_publisher')
# topic -> (publishers, subscribers) a connected graph has (the recorder subscribes to all)
EXPECTED = {'/joint_states': (1, 2), '/effort_controller/commands': (1, 2),
            '/exo/reference': (1, 2), '/exo/model_state': (1, 2),
            '/exo/plant/friction_torque': (1, 1)}
START_SERVICES = ('/plant_simulator/start', '/trajectory_publisher/start')
SETTLE_S = 1.0
DRAIN_S = 0.5
START_STAGGER_S = 0.5
LOCKSTEP_RECORDER_PRIORITY = 70


def ros_environment(domain_id, discovery_range='LOCALHOST', base=None):
    env = dict(os.environ if base is None else base)
    env['ROS_DOMAIN_ID'] = str(int(domain_id))
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = discovery_range
    env.setdefault('RCUTILS_LOGGING_BUFFERED_STREAM', '1')
    return env


@dataclass
class NodeProcess:
    name: str
    popen: subprocess.Popen
    log: pathlib.Path

    def tail(self, lines=15):
        try:
            return '\n'.join(self.log.read_text(errors='replace').splitlines()[-lines:])
        except OSError:
            return ''

    def rss_mib(self):
        try:
            for line in pathlib.Path(f'/proc/{self.popen.pid}/status').read_text().splitlines():
                if line.startswith('VmRSS:'):
                    return int(line.split()[1]) / 1024
        except OSError:
            return None
        return None


@dataclass
class Graph:
    """A set of node processes sharing one parameter file, domain and discovery range."""

    params_file: pathlib.Path
    log_dir: pathlib.Path
    env: dict
    lockstep: bool = False
    extra: dict = field(default_factory=dict)     # node -> ['-p', 'name:=value', ...]
    processes: list = field(default_factory=list)

    def start(self, nodes=GRAPH_NODES, priority=0):
        """Start node processes, at normal priority; each node then sets its own scheduling.
        priority > 0 starts them at SCHED_FIFO `priority` instead. A joint controller
        restarted next to the running graph commands 1.2-5.9 s after its start at normal
        priority; at SCHED_FIFO its start-up ran ahead of every normal task (docs/safety.md)."""
        self.log_dir.mkdir(parents=True, exist_ok=True)

        def fifo():
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
        for name in nodes:
            log = self.log_dir / f'{name}.log'
            cmd = [sys.executable, '-m', f'exo_rmrctc.nodes.{name}', '--ros-args',
                   '--params-file', str(self.params_file),
                   '-p', f'use_sim_time:={"true" if self.lockstep else "false"}',
                   *self.extra.get(name, [])]
            with open(log, 'w') as out:
                popen = subprocess.Popen(cmd, stdout=out, stderr=subprocess.STDOUT,
                                         env=self.env, start_new_session=True,
                                         preexec_fn=fifo if priority > 0 else None)
            self.processes.append(NodeProcess(name, popen, log))

    def kill(self, name):
        """SIGKILL one node (a crash); it is no longer part of the graph."""
        for p in [p for p in self.processes if p.name == name]:
            _signal(p.popen, signal.SIGKILL)
            p.popen.wait(5.0)
            self.processes.remove(p)

    def check_alive(self):
        for p in self.processes:
            code = p.popen.poll()
            if code is not None:
                raise RuntimeError(f'{p.name} exited with code {code}:\n{p.tail()}')

    def memory(self):
        return {p.name: p.rss_mib() for p in self.processes}

    def stop(self, grace=5.0):
        """SIGINT everything but the recorder, then the recorder; SIGKILL what remains."""
        codes = {}
        first = [p for p in self.processes if p.name != 'recorder']
        last = [p for p in self.processes if p.name == 'recorder']
        for group in (first, last):
            for p in group:
                if p.popen.poll() is None:
                    _signal(p.popen, signal.SIGINT)
            deadline = time.monotonic() + grace
            for p in group:
                try:
                    p.popen.wait(max(0.1, deadline - time.monotonic()))
                except subprocess.TimeoutExpired:
                    _signal(p.popen, signal.SIGKILL)
                    p.popen.wait(5.0)
                codes[p.name] = p.popen.returncode
        return codes


def _signal(popen, sig):
    try:
        os.killpg(popen.pid, sig)
    except ProcessLookupError:
        pass


def wait_connected(node, graph, timeout, lockstep):
    """Block until every expected endpoint and start service exists; raise naming the gap."""
    import rclpy
    expected = dict(EXPECTED)
    if lockstep:
        expected['/clock'] = (1, 2)
    deadline = time.monotonic() + timeout
    missing = []
    while time.monotonic() < deadline:
        graph.check_alive()
        rclpy.spin_once(node, timeout_sec=0.1)
        missing = []
        for topic, (pubs, subs) in expected.items():
            if node.count_publishers(topic) < pubs or node.count_subscribers(topic) < subs:
                missing.append(f'{topic} ({node.count_publishers(topic)} publishers, '
                               f'{node.count_subscribers(topic)} subscribers)')
        services = {name for name, _types in node.get_service_names_and_types()}
        missing += [s for s in START_SERVICES if s not in services]
        if not missing:
            return
    raise TimeoutError(f'graph not connected after {timeout:g} s: {", ".join(missing)}')


def call_start(node, service, timeout=10.0):
    import rclpy
    from std_srvs.srv import Trigger
    client = node.create_client(Trigger, service)
    if not client.wait_for_service(timeout_sec=timeout):
        raise TimeoutError(f'{service} did not appear')
    future = client.call_async(Trigger.Request())
    rclpy.spin_until_future_complete(node, future, timeout_sec=timeout)
    if not future.done() or not future.result().success:
        raise RuntimeError(f'{service} failed')


def run_graph(config, out_dir, bag, duration, lockstep=False, domain_id=0, during=None,
              discovery_range='LOCALHOST', connect_timeout=60.0, progress=print):
    """Run the whole graph once; returns (bag path, {node: RSS MiB}, {node: exit code}).
    during(graph, node, elapsed_s), if given, is called throughout the run with the graph, the
    launcher's rclpy node and the seconds since the start (fault injection in the tests)."""
    import rclpy
    from rosgraph_msgs.msg import Clock

    from exo_rmrctc.nodes.common import QOS
    out = pathlib.Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    bag = pathlib.Path(bag)
    if bag.exists():
        bag.unlink()
    params = out / 'params.yaml'
    params.write_text(config.to_yaml())
    env = ros_environment(domain_id, discovery_range)
    # In lockstep the graph runs as fast as it can: the recorder must not be starved by the
    # SCHED_FIFO control threads. In real time it keeps up at normal priority, and a priority
    # would delay the control processes instead. Always explicit: the parameter file's "/**"
    # realtime_priority (80, for the control loops) would otherwise reach the recorder too.
    recorder = ['-p', f'path:={bag}', '-p', 'realtime_priority:='
                f'{LOCKSTEP_RECORDER_PRIORITY if lockstep else 0}']
    graph = Graph(params, out / 'logs', env, lockstep=lockstep, extra={'recorder': recorder})
    os.environ.update({k: env[k] for k in ('ROS_DOMAIN_ID', 'ROS_AUTOMATIC_DISCOVERY_RANGE')})
    rclpy.init(args=None)
    node = rclpy.create_node('exo_rmrctc_launcher')
    sim_ns = [0]
    if lockstep:
        node.create_subscription(Clock, '/clock', lambda m: sim_ns.__setitem__(
            0, m.clock.sec * 1_000_000_000 + m.clock.nanosec), QOS)
    memory, codes = {}, {}
    try:
        graph.start()
        progress(f'started {len(graph.processes)} node processes (domain {domain_id}, '
                 f'discovery {discovery_range}); waiting for the graph')
        wait_connected(node, graph, connect_timeout, lockstep)
        # The graph shows an endpoint before every DDS writer has matched it; in lockstep the
        # first 0.4 s of sim time can pass in that gap (seen: a recorder missing them).
        settle_end = time.monotonic() + SETTLE_S
        while time.monotonic() < settle_end:
            rclpy.spin_once(node, timeout_sec=0.05)
        call_start(node, START_SERVICES[0])
        # the leg settles under its gravity feed-forward before the reference moves: the
        # trajectory's first acceleration step then does not meet every node's start-up
        settle_end = time.monotonic() + START_STAGGER_S
        while time.monotonic() < settle_end:
            rclpy.spin_once(node, timeout_sec=0.05)
        call_start(node, START_SERVICES[1])
        progress(f'graph connected and started; running {duration:g} s '
                 f'({"sim time, lockstep" if lockstep else "real time"})')
        start = time.monotonic()
        while True:
            if during is not None:
                during(graph, node, time.monotonic() - start)   # fault injection (tests)
            graph.check_alive()
            rclpy.spin_once(node, timeout_sec=0.05)
            if lockstep and sim_ns[0] >= duration * 1e9:
                break
            if not lockstep and time.monotonic() - start >= duration:
                break
        wall = time.monotonic() - start
        progress(f'ran {duration:g} s in {wall:.2f} s wall '
                 f'({duration / wall:.2f} simulated s per wall s)')
        drain_end = time.monotonic() + DRAIN_S     # let the last messages reach the recorder
        while time.monotonic() < drain_end:
            rclpy.spin_once(node, timeout_sec=0.05)
        memory = graph.memory()
    finally:
        codes = graph.stop()
        node.destroy_node()
        rclpy.try_shutdown()
    return bag, memory, codes
