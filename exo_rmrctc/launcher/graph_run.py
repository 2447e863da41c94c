"""`exo-rmrctc run`: the node graph, as `ros2 launch` would start it.

Starts the nodes of io.node_table.GRAPH with one parameter file, in processes grouped as asked:
by default all of them in one container process (nodes/container.py, docs/graph.md says
why), or each in its own. It waits until every topic has its publishers and subscribers,
starts the plant and the trajectory (their ~/start services), runs for the duration (wall
time, or sim time in lockstep), stops every process (SIGINT, then SIGKILL after a grace
period, also on Ctrl-C or failure) and reports from the bag. Discovery stays on this host
unless asked.

A node process that ends during the run is a crash, as ros2 launch treats it: the others
run on (the plant, or a driver, holds the safe torque once its commands stop), one line
says which process ended, how and when, and the run is marked failed (RunInfo.exits). A
node named in `respawn` is started again, as launch's `respawn` does, and control resumes
through the nodes' own recovery (the controller's resume ramp, the model restart from the
measured pose). In lockstep the run's time is the chain of messages between the nodes: a
crash breaks it for good (a restarted node never receives the message the chain waits on),
so there a crash ends the run at once, and nothing respawns.
"""
from dataclasses import dataclass
from dataclasses import field
import os
import pathlib
import time

from exo_rmrctc.core.loops.schedule import schedule_from
from exo_rmrctc.io import node_table as table
from exo_rmrctc.io import topics
from exo_rmrctc.launcher.launcher_node import call_start
from exo_rmrctc.launcher.launcher_node import CLOCKS
from exo_rmrctc.launcher.launcher_node import spin_for
from exo_rmrctc.launcher.launcher_node import wait_connected
from exo_rmrctc.launcher.processes import NodeProcesses
from exo_rmrctc.launcher.processes import ros_environment

COMPOSED = (table.graph_names(),)              # the default: one container process
SEPARATE = tuple((name,) for name in table.graph_names())
# The graph shows an endpoint before every DDS writer has matched it across processes; within
# one process the match is immediate. With nodes on another host, the announcements a
# participant sends as it starts are lost when the other host's is not up yet, and the other
# host then learns of it only at its next periodic one, every 3 s in Fast DDS's defaults,
# although the launcher already sees both: the plant's first state and /clock were then
# lost, and a lockstep run never stepped.
SETTLE_S = {'one process': 0.2, 'processes': 1.0, 'hosts': 4.0}
DRAIN_S = 0.5
# the run's time standing still this long (wall s) means the lockstep step chain is broken (a
# node died or a message never arrived); fail naming the time instead of waiting for ever
STALL_S = 30.0
# the threads of the live view in its process: its input thread (ros/input_thread.py names it
# after the node) and the foxglove-sdk server's runtime
LIVE_THREADS = ('live_view', 'tokio-rt')


@dataclass
class RunInfo:
    """What the launcher measured of one run: {process: RSS MiB}, {process: exit code at the
    stop}, {process: CPU s over the run}, s from run_graph's call to the plant's start (the
    first controlled step), the run's wall time (s), and the crashes: one dict per process
    that ended during the run (its name, how, s into the run, whether it was respawned).
    A run with a crash has failed, whatever the others did, and so has one whose processes
    did not stop cleanly (a node that crashed inside a container exits 1 at the end:
    ros/run.py, spin_isolated)."""

    memory: dict
    codes: dict
    cpu_s: dict
    startup_s: float
    wall_s: float
    crashes: list = field(default_factory=list)
    live_cpu_s: float = None        # the live view's threads, of its process's cpu_s
    errors: dict = field(default_factory=dict)   # {node: its last ERROR status's message}

    @property
    def failed(self):
        return bool(self.crashes) or any(code not in (0, -2) for code in self.codes.values())


def local_groups(groups, remote):
    """groups without the nodes in remote (and without groups left empty)."""
    kept = (tuple(n for n in g if n not in remote) for g in groups)
    return tuple(g for g in kept if g)


def check_respawn(respawn, groups, schedule):
    """respawn (node names) as run_graph takes it: ValueError unless each runs in a process of
    its own, is not the recorder (a new recorder would start its bag afresh over the one
    recorded so far) and the run is in real time (see the module's docstring)."""
    respawn = tuple(respawn)
    alone = {g[0] for g in groups if len(g) == 1}
    bad = [n for n in respawn if n not in alone or n == 'recorder']
    if bad or len(set(respawn)) != len(respawn):
        raise ValueError(f'--respawn must name nodes that run in a process of their own '
                         f'(--separate), each once, the recorder not among them '
                         f'(--respawn: {",".join(respawn)})')
    if respawn and schedule.publishes_clock:
        raise ValueError(f'--respawn needs a real-time run: a lockstep chain that a crash '
                         f'broke does not resume (--respawn: {",".join(respawn)})')
    return respawn


def with_live_view(groups):
    """groups with the live view added: in the first group of several nodes (the container,
    where it takes the graph's topics from the bus, as the recorder does), else in a process
    of its own."""
    groups = [tuple(g) for g in groups]
    for k, group in enumerate(groups):
        if len(group) > 1:
            groups[k] = group + ('live_view',)
            return tuple(groups)
    return tuple(groups) + (('live_view',),)


def run_graph(config, out_dir, bag, domain_id=0, during=None, discovery_range='LOCALHOST',
              connect_timeout=60.0, progress=print, groups=COMPOSED, remote=(), bus=True,
              respawn=(), live=None):
    """Run the whole graph once, for the configuration's /** duration_s (its schedule's time:
    sim time in lockstep, wall time in real time); returns (bag path, RunInfo).
    groups: the nodes of each process (COMPOSED: one container; SEPARATE: one each).
    bus=False: containers deliver their own topics through DDS too (`container --no-bus`),
    so that their nodes also hear outside publishers of them.
    remote: nodes that run on another host, started there with the same parameters
    (docs/graph.md, two hosts); the launcher waits for them and starts the run, but neither
    starts nor stops them.
    during(graph, node, elapsed_s), if given, is called throughout the run with the graph, the
    launcher's rclpy node and the seconds since the start, of the schedule's time, so that
    what it does lands at the same point of the run at any host speed (fault injection in
    the tests). Its first call comes once the graph is connected, before the plant starts
    (elapsed 0): endpoints it creates then can match the graph's while the graph settles.
    respawn: nodes started again when their process ends during the run (check_respawn).
    live: a port for the live view (nodes/live_view.py, docs/viewing.md; 0: any free one),
    or None for none."""
    schedule = schedule_from(config['/**'])
    if not schedule.duration_s > 0:
        raise ValueError(f'parameter duration_s: a run of the graph needs one > 0 '
                         f'(duration_s: {schedule.duration_s})')
    respawn = check_respawn(respawn, groups, schedule)
    if live is not None:
        groups = with_live_view(groups)
    run = GraphRun(config, schedule, out_dir, bag, domain_id, discovery_range, groups, remote,
                   bus, progress, respawn, live)
    try:
        run.start(connect_timeout, during)
        run.run_for(during)
        run.measure()
    finally:
        run.stop()
    return run.bag, run.info


class GraphRun:
    """One run of the graph in its phases: files and processes, the wait for the graph and
    the start services (start), the run itself (run_for), the figures (measure) and the stop
    (stop)."""

    def __init__(self, config, schedule, out_dir, bag, domain_id, discovery_range, groups,
                 remote, bus, progress, respawn=(), live=None):
        self.groups = tuple(tuple(g) for g in groups)
        self.remote = tuple(remote)
        self.respawn = tuple(respawn)
        self.live = live
        names = sorted([n for g in self.groups for n in g if n != 'live_view']
                       + list(self.remote))
        if names != sorted(table.graph_names()):
            raise ValueError(f'groups and remote must hold every graph node once (groups: '
                             f'{self.groups}, remote: {self.remote})')
        self.called = time.monotonic()
        self.schedule = schedule
        self.domain_id = domain_id
        self.discovery_range = discovery_range
        self.progress = progress
        self.out = pathlib.Path(out_dir)
        self.out.mkdir(parents=True, exist_ok=True)
        self.bag = pathlib.Path(bag)
        if self.bag.exists():
            self.bag.unlink()
        env = ros_environment(domain_id, discovery_range)
        self.processes = NodeProcesses(self._parameter_files(config), self.out / 'logs', env, bus)
        os.environ.update({k: env[k] for k in ('ROS_DOMAIN_ID',
                                               'ROS_AUTOMATIC_DISCOVERY_RANGE')})
        self.info = RunInfo({}, {}, {}, float('nan'), float('nan'))
        self.node = self.clock = None
        self.cpu0 = {}

    def _parameter_files(self, config):
        params = self.out / 'params.yaml'
        params.write_text(config.to_yaml())
        # The recorder's per-run parameters, in a section of their own: a `-p` would reach
        # every node of a container. Always an explicit priority: the parameter file's "/**"
        # realtime_priority (for the control loops) would otherwise reach it too.
        import json

        import yaml

        from exo_rmrctc.core.run_setup import build_setup
        from exo_rmrctc.core.run_setup import conditions_meta
        per_run = self.out / 'recorder.yaml'
        recorder = {'path': str(self.bag), 'realtime_priority': 0,
                    'run_meta': json.dumps(conditions_meta(build_setup(config)))}
        per_run.write_text(yaml.safe_dump({'recorder': {'ros__parameters': recorder}},
                                          default_flow_style=None, width=99)
                           + ('' if self.live is None else self._live_section(config)))
        return [params, per_run]

    def _live_section(self, config):
        """The live view's per-run section: the configuration's, on the asked port, at normal
        priority (as the recorder)."""
        import yaml

        from exo_rmrctc.core.params import NODES
        values = {p.name: config['live_view'][p.name] for p in NODES['live_view']}
        values.update(port=int(self.live), realtime_priority=0)
        return yaml.safe_dump({'live_view': {'ros__parameters': values}},
                              default_flow_style=None)

    def start(self, connect_timeout, during):
        """Start the processes and the launcher's own node, wait for the graph, settle, and
        call the start services: the plant's (the first controlled step), then the
        trajectory's, the schedule's stagger apart."""
        import rclpy
        rclpy.init(args=None)
        self.node = rclpy.create_node('exo_rmrctc_launcher')
        self.clock = CLOCKS[self.schedule.recording_clock](self.node)
        self._watch_errors()
        self.processes.start(self.groups)
        local = len(table.graph_names()) - len(self.remote)
        self.progress(f'started {len(self.processes.processes)} processes for {local} nodes '
                      f'(domain {self.domain_id}, discovery {self.discovery_range}); waiting '
                      'for the graph' + (f' and the remote {", ".join(self.remote)}'
                                         if self.remote else ''))
        wait_connected(self.node, self.processes, connect_timeout, self.schedule, self.remote)
        if during is not None:
            during(self.processes, self.node, 0.0)
        spin_for(self.node, SETTLE_S['hosts' if self.remote else 'one process'
                                     if len(self.groups) == 1 else 'processes'])
        plant, trajectory = table.start_services()
        offered = {name for name, _types in self.node.get_service_names_and_types()}
        if plant in offered or plant not in table.optional_of(self.remote):
            call_start(self.node, plant)
        else:
            self.progress(f'no {plant}: the driver in its place runs on its own')
        self.info.startup_s = time.monotonic() - self.called
        self.cpu0 = self.processes.cpu()
        self.live_cpu0 = self._live_cpu() if self.live is not None else 0.0
        spin_for(self.node, self.schedule.start_stagger_s)
        call_start(self.node, trajectory)
        self.clock.start()

    def run_for(self, during):
        import rclpy
        duration = self.schedule.duration_s
        self.progress(f'graph connected and started ({self.info.startup_s:.1f} s to the '
                      f'first controlled step); running {duration:g} s '
                      f'({self.schedule.recording_clock} time, {self.schedule.name})')
        started = self.started = time.monotonic()
        moved_at, moved = started, -1.0
        while True:
            elapsed = self.clock.elapsed()
            if during is not None:                  # fault injection (tests)
                during(self.processes, self.node, elapsed)
            if not self.take_crashes():
                break
            rclpy.spin_once(self.node, timeout_sec=0.01)
            if elapsed >= duration:
                break
            if elapsed != moved:
                moved_at, moved = time.monotonic(), elapsed
            elif time.monotonic() - moved_at > STALL_S:
                raise RuntimeError(f'the run stalled: its time has stood at {elapsed:.3f} s '
                                   f'for {STALL_S:g} s')
        self.info.wall_s = time.monotonic() - started
        if elapsed < duration:
            self.progress(f'stopped at {elapsed:.3f} s of {duration:g} s, '
                          f'{self.info.wall_s:.2f} s wall')
        else:
            self.progress(f'ran {duration:g} s in {self.info.wall_s:.2f} s wall '
                          f'({duration / self.info.wall_s:.2f} simulated s per wall s)')

    def take_crashes(self):
        """Note the processes that ended since the last look, one line each, and respawn
        those asked for; False when the run cannot go on (lockstep, or nothing left)."""
        for end in self.processes.take_exits():
            at = end.at - self.started
            again = self.respawn and all(n in self.respawn for n in end.nodes)
            self.progress(f'{end.name} ended ({end.how}) {at:.2f} s into the run; '
                          + ('respawning it' if again else 'the others run on'
                             if not self.schedule.publishes_clock else
                             'a lockstep run cannot go on: stopping'))
            self.info.crashes.append({'process': end.name, 'how': end.how,
                                      'at_s': round(at, 3), 'respawned': bool(again)})
            if again:
                self.processes.start([end.nodes])
                self._start_again(end.nodes)
        return not (self.info.crashes and self.schedule.publishes_clock) \
            and bool(self.processes.processes)

    def _start_again(self, nodes):
        """A respawned node that waits for its ~/start (the plant's brakes, the trajectory)
        is started once it offers it, as at the run's start: the plant from the trajectory's
        first pose, the scenario from its beginning."""
        for name in nodes:
            if topics.START in table.node(name).services:
                call_start(self.node, f'/{name}/{topics.START}', timeout=STALL_S, retry_s=1.0)
                self.progress(f'{name} respawned and started again')

    def _live_cpu(self):
        """CPU s so far of the live view's threads (its input thread and the WebSocket
        server's), in the process that holds it."""
        return sum(p.threads_cpu_s(LIVE_THREADS) for p in self.processes.processes
                   if 'live_view' in p.nodes)

    def measure(self):
        cpu1 = self.processes.cpu()
        self.info.cpu_s = {k: cpu1[k] - self.cpu0[k] for k in cpu1
                           if cpu1.get(k) is not None and self.cpu0.get(k) is not None}
        if self.live is not None:
            self.info.live_cpu_s = self._live_cpu() - self.live_cpu0
        spin_for(self.node, DRAIN_S)              # let the last messages reach the recorder
        self.info.memory = self.processes.memory()

    def stop(self):
        import rclpy
        self.info.codes = self.processes.stop()
        if any('recorder' in end.nodes for end in self.processes.exits) and self.bag.exists():
            self._recover_bag()
        if self.clock is not None:
            self.clock.destroy()
        if self.node is not None:
            self.node.destroy_node()
        rclpy.try_shutdown()


    def _watch_errors(self):
        """Keep each node's last ERROR status (/diagnostics): what the run says when it
        fails, also where the bag cannot (a recorder whose disk filled)."""
        from diagnostic_msgs.msg import DiagnosticArray

        from exo_rmrctc.core.safety.health import ERROR
        from exo_rmrctc.ros.qos import qos_profile

        def on_diagnostics(msg):
            for status in msg.status:
                if status.level[0] == ERROR:
                    self.info.errors[status.name] = status.message
        self.node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, on_diagnostics,
                                      qos_profile(topics.DIAGNOSTICS))

    def _recover_bag(self):
        """The recorder crashed: its bag has no summary. Rewrite it as a complete MCAP, up
        to its last complete chunk (io.mcap_ros2.recover), so that the report can read it;
        the torn file stays beside it."""
        from exo_rmrctc.io.mcap_ros2 import recover
        torn = self.bag.with_suffix('.torn.mcap')
        self.bag.replace(torn)
        n = recover(torn, self.bag)
        self.progress(f'recorder crashed: {n} messages recovered into {self.bag} '
                      f'(the torn file: {torn})')
