"""`exo-rmrctc run`: the node graph, as `ros2 launch` would start it.

Starts recorder, plant_simulator, joint_controller, model_node and trajectory_publisher with
one parameter file, in processes grouped as asked: by default all of them in one container
process (nodes/container.py, docs/graph.md says why), or each in its own. It waits until
every topic has its publishers and subscribers, starts the plant and the trajectory (their
~/start services), runs for the duration (wall time, or sim time in lockstep), stops every
process (SIGINT, then SIGKILL after a grace period, also on Ctrl-C or failure) and reports
from the bag. Discovery stays on this host unless asked.
"""
from dataclasses import dataclass
from dataclasses import field
import os
import pathlib
import signal
import subprocess
import sys
import time

from exo_rmrctc.io import topics

GRAPH_NODES = ('recorder', 'plant_simulator', 'joint_controller', 'model_node',
               'trajectory_publisher')
COMPOSED = (GRAPH_NODES,)                      # the default: one container process
SEPARATE = tuple((name,) for name in GRAPH_NODES)
# topic -> (publishers, subscribers) a connected graph has (the recorder subscribes to all)
EXPECTED = {topics.JOINT_STATES: (1, 2), topics.COMMANDS: (1, 2), topics.REFERENCE: (1, 2),
            topics.MODEL_STATE: (1, 2), topics.FRICTION: (1, 1)}
START_SERVICES = ('/plant_simulator/start', '/trajectory_publisher/start')
# The graph shows an endpoint before every DDS writer has matched it across processes; within
# one process the match is immediate. With nodes on another host, the announcements a
# participant sends as it starts are lost when the other host's is not up yet, and the other
# host then learns of it only at its next periodic one, every 3 s in Fast DDS's defaults,
# although the launcher already sees both: the plant's first state and /clock were then
# lost, and a lockstep run never stepped.
SETTLE_S = {'one process': 0.2, 'processes': 1.0, 'hosts': 4.0}
DRAIN_S = 0.5
START_STAGGER_S = 0.5
# lockstep: sim time that stands still this long (wall s) means the step chain is broken (a
# node died or a message never arrived); fail naming the time instead of waiting for ever
LOCKSTEP_STALL_S = 30.0


def ros_environment(domain_id, discovery_range='LOCALHOST', base=None):
    env = dict(os.environ if base is None else base)
    env['ROS_DOMAIN_ID'] = str(int(domain_id))
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = discovery_range
    env.setdefault('RCUTILS_LOGGING_BUFFERED_STREAM', '1')
    return env


@dataclass
class NodeProcess:
    nodes: tuple
    popen: subprocess.Popen
    log: pathlib.Path

    @property
    def name(self):
        return '+'.join(self.nodes)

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

    def cpu_s(self):
        """User + system CPU seconds of the process so far."""
        try:
            fields = pathlib.Path(f'/proc/{self.popen.pid}/stat').read_text().rsplit(')', 1)
            utime, stime = fields[1].split()[11:13]
            return (int(utime) + int(stime)) / os.sysconf('SC_CLK_TCK')
        except (OSError, IndexError, ValueError):
            return None


@dataclass
class Graph:
    """Node processes sharing parameter files, domain and discovery range."""

    params_files: list
    log_dir: pathlib.Path
    env: dict
    bus: bool = True               # containers hand their own topics over in-process
    processes: list = field(default_factory=list)

    def start(self, groups=COMPOSED, priority=0):
        """Start one process per group of node names (a group of one runs the node's own
        executable, as `ros2 run` would), at normal priority; each node then sets its own
        scheduling. priority > 0 starts them at SCHED_FIFO `priority` instead. A joint
        controller restarted next to the running graph commands 1.2-5.9 s after its start at
        normal priority; at SCHED_FIFO its start-up ran ahead of every normal task
        (docs/safety.md)."""
        self.log_dir.mkdir(parents=True, exist_ok=True)

        def fifo():
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
        for group in groups:
            group = tuple(group)
            module = [f'exo_rmrctc.nodes.{group[0]}'] if len(group) == 1 else \
                ['exo_rmrctc.nodes.container', *group, *(() if self.bus else ('--no-bus',))]
            log = self.log_dir / f'{"+".join(group)}.log'
            files = [arg for f in self.params_files for arg in ('--params-file', str(f))]
            cmd = [sys.executable, '-m', *module, '--ros-args', *files]
            with open(log, 'w') as out:
                popen = subprocess.Popen(cmd, stdout=out, stderr=subprocess.STDOUT,
                                         env=self.env, start_new_session=True,
                                         preexec_fn=fifo if priority > 0 else None)
            self.processes.append(NodeProcess(group, popen, log))

    def kill(self, name):
        """SIGKILL the process holding node `name` (a crash); it leaves the graph."""
        for p in [p for p in self.processes if name in p.nodes]:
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

    def cpu(self):
        return {p.name: p.cpu_s() for p in self.processes}

    def stop(self, grace=5.0):
        """SIGINT the plant's process first (no uncontrolled leg left in the bag), then the
        others but the recorder's, then the recorder's; SIGKILL what remains."""
        codes = {}
        plant = [p for p in self.processes if 'plant_simulator' in p.nodes]
        last = [p for p in self.processes if 'recorder' in p.nodes and p not in plant]
        middle = [p for p in self.processes if p not in plant and p not in last]
        for group in (plant, middle, last):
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
        expected[topics.CLOCK] = (1, 2)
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


@dataclass
class RunInfo:
    """What the launcher measured of one run: {process: RSS MiB}, {process: exit code},
    {process: CPU s over the run}, s from run_graph's call to the plant's start (the first
    controlled step), and the run's wall time (s)."""

    memory: dict
    codes: dict
    cpu_s: dict
    startup_s: float
    wall_s: float


def local_groups(groups, remote):
    """groups without the nodes in remote (and without groups left empty)."""
    kept = (tuple(n for n in g if n not in remote) for g in groups)
    return tuple(g for g in kept if g)


def run_graph(config, out_dir, bag, duration, lockstep=False, domain_id=0, during=None,
              discovery_range='LOCALHOST', connect_timeout=60.0, progress=print,
              groups=COMPOSED, remote=(), bus=True):
    """Run the whole graph once; returns (bag path, RunInfo).
    groups: the nodes of each process (COMPOSED: one container; SEPARATE: one each).
    bus=False: containers deliver their own topics through DDS too (`container --no-bus`),
    so that their nodes also hear outside publishers of them.
    remote: nodes that run on another host, started there with the same parameters
    (docs/graph.md, two hosts); the launcher waits for them and starts the run, but neither
    starts nor stops them.
    during(graph, node, elapsed_s), if given, is called throughout the run with the graph, the
    launcher's rclpy node and the seconds since the start, of sim time in lockstep, so that
    what it does lands at the same point of the run at any host speed (fault injection in
    the tests). Its first call comes once the graph is connected, before the plant starts
    (elapsed 0): endpoints it creates then can match the graph's while the graph settles."""
    import rclpy
    from rclpy.qos import QoSProfile
    from rclpy.qos import ReliabilityPolicy
    from rosgraph_msgs.msg import Clock

    from exo_rmrctc.io import cdr
    from exo_rmrctc.ros.rclpy_private import RawSubscription
    called = time.monotonic()
    groups = tuple(tuple(g) for g in groups)
    remote = tuple(remote)
    names = sorted([n for g in groups for n in g] + list(remote))
    if names != sorted(GRAPH_NODES):
        raise ValueError(f'groups and remote must hold every graph node once (groups: '
                         f'{groups}, remote: {remote})')
    out = pathlib.Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    bag = pathlib.Path(bag)
    if bag.exists():
        bag.unlink()
    params = out / 'params.yaml'
    params.write_text(config.to_yaml())
    # The recorder's per-run parameters, in a section of their own: a `-p` would reach every
    # node of a container. Always an explicit priority: the parameter file's "/**"
    # realtime_priority (for the control loops) would otherwise reach it too.
    per_run = out / 'recorder.yaml'
    per_run.write_text(f'recorder:\n  ros__parameters:\n    path: "{bag}"\n'
                       f'    realtime_priority: 0\n    sim_time: {str(lockstep).lower()}\n')
    env = ros_environment(domain_id, discovery_range)
    graph = Graph([params, per_run], out / 'logs', env, bus)
    os.environ.update({k: env[k] for k in ('ROS_DOMAIN_ID', 'ROS_AUTOMATIC_DISCOVERY_RANGE')})
    rclpy.init(args=None)
    node = rclpy.create_node('exo_rmrctc_launcher')
    # sim time from the newest /clock, taken without an executor (it comes at 100 Hz of sim
    # time, several hundred per wall second)
    clock_in = RawSubscription(node, Clock, topics.CLOCK, QoSProfile(
        depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)) if lockstep else None
    sim_ns = 0
    info = RunInfo({}, {}, {}, float('nan'), float('nan'))
    try:
        graph.start(groups)
        progress(f'started {len(graph.processes)} processes for '
                 f'{len(GRAPH_NODES) - len(remote)} nodes (domain {domain_id}, discovery '
                 f'{discovery_range}); waiting for the graph'
                 + (f' and the remote {", ".join(remote)}' if remote else ''))
        wait_connected(node, graph, connect_timeout, lockstep)
        if during is not None:
            during(graph, node, 0.0)
        _spin_for(node, SETTLE_S['hosts' if remote else
                                 'one process' if len(groups) == 1 else 'processes'])
        call_start(node, START_SERVICES[0])
        info.startup_s = time.monotonic() - called
        cpu0 = graph.cpu()
        # lockstep: sim time runs from the plant's start, so the wall time does too
        start = time.monotonic()
        # Real time: the leg settles under its gravity feed-forward before the reference
        # moves, so that the trajectory's first acceleration step does not meet every node's
        # start-up. In lockstep the scenario runs on sim time from the plant's start, and a
        # wall-clock wait would only let a host-speed-dependent stretch of it pass unseen.
        if not lockstep:
            _spin_for(node, START_STAGGER_S)
        call_start(node, START_SERVICES[1])
        progress(f'graph connected and started ({info.startup_s:.1f} s to the first '
                 f'controlled step); running {duration:g} s '
                 f'({"sim time, lockstep" if lockstep else "real time"})')
        if not lockstep:
            start = time.monotonic()
        moved_at, moved_ns = time.monotonic(), -1
        while True:
            if during is not None:                  # fault injection (tests)
                during(graph, node, sim_ns * 1e-9 if lockstep else time.monotonic() - start)
            graph.check_alive()
            rclpy.spin_once(node, timeout_sec=0.01 if lockstep else 0.05)
            if lockstep:
                while (taken := clock_in.take()) is not None:
                    sim_ns = cdr.decode_clock(taken[0])
                if sim_ns >= duration * 1e9:
                    break
                if sim_ns != moved_ns:
                    moved_at, moved_ns = time.monotonic(), sim_ns
                elif time.monotonic() - moved_at > LOCKSTEP_STALL_S:
                    raise RuntimeError(f'lockstep stalled: sim time has stood at '
                                       f'{sim_ns * 1e-9:.3f} s for {LOCKSTEP_STALL_S:g} s')
            elif time.monotonic() - start >= duration:
                break
        info.wall_s = time.monotonic() - start
        progress(f'ran {duration:g} s in {info.wall_s:.2f} s wall '
                 f'({duration / info.wall_s:.2f} simulated s per wall s)')
        cpu1 = graph.cpu()
        info.cpu_s = {k: cpu1[k] - cpu0[k] for k in cpu1
                      if cpu1.get(k) is not None and cpu0.get(k) is not None}
        _spin_for(node, DRAIN_S)              # let the last messages reach the recorder
        info.memory = graph.memory()
    finally:
        info.codes = graph.stop()
        if clock_in is not None:
            clock_in.destroy()
        node.destroy_node()
        rclpy.try_shutdown()
    return bag, info


def _spin_for(node, seconds):
    import rclpy
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.05)
