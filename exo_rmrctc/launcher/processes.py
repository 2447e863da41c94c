"""The node processes of a run: started with the graph's parameter files, in an isolated ROS
domain, watched, measured (CPU, memory) and stopped in an order that leaves no uncontrolled
leg in the bag."""
from dataclasses import dataclass
from dataclasses import field
import os
import pathlib
import signal
import subprocess
import sys
import time

from exo_rmrctc.io import node_table as table

__all__ = ['ros_environment', 'NodeProcess', 'NodeProcesses', 'Exit']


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
    started: float = 0.0            # monotonic s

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

    def threads_cpu_s(self, prefixes):
        """User + system CPU seconds so far of the process's threads whose names start with
        one of prefixes (what one node of a container costs, by its threads' names)."""
        total = 0.0
        for task in pathlib.Path(f'/proc/{self.popen.pid}/task').glob('*'):
            try:
                if not (task / 'comm').read_text().startswith(tuple(prefixes)):
                    continue
            except OSError:
                continue
            total += _stat_cpu_s(task / 'stat') or 0.0
        return total

    def cpu_s(self):
        """User + system CPU seconds of the process so far."""
        return _stat_cpu_s(pathlib.Path(f'/proc/{self.popen.pid}/stat'))


def _stat_cpu_s(stat):
    """User + system CPU seconds in a /proc stat file (a process's or a thread's), or None."""
    try:
        utime, stime = stat.read_text().rsplit(')', 1)[1].split()[11:13]
        return (int(utime) + int(stime)) / os.sysconf('SC_CLK_TCK')
    except (OSError, IndexError, ValueError):
        return None


@dataclass
class Exit:
    """A node process that ended on its own during a run: its nodes, its return code
    (negative: the signal) and when (monotonic s)."""

    nodes: tuple
    code: int
    at: float

    @property
    def name(self):
        return '+'.join(self.nodes)

    @property
    def how(self):
        """'exit code 3' or 'signal SIGKILL'."""
        if self.code < 0:
            try:
                return f'signal {signal.Signals(-self.code).name}'
            except ValueError:
                return f'signal {-self.code}'
        return f'exit code {self.code}'


@dataclass
class NodeProcesses:
    """Node processes sharing parameter files, domain and discovery range."""

    params_files: list
    log_dir: pathlib.Path
    env: dict
    bus: bool = True               # containers hand their own topics over in-process
    processes: list = field(default_factory=list)
    exits: list = field(default_factory=list)      # Exit of each process that ended alone

    def start(self, groups, priority=0):
        """Start one process per group of node names (a group of one runs the node's own
        executable, as `ros2 run` would), at normal priority; each node then sets its own
        scheduling. priority > 0 starts them at SCHED_FIFO `priority` instead. A joint
        controller restarted next to the running graph commands within seconds of its start
        at normal priority (bench/bench_faults.py --only kill prints the delay); at SCHED_FIFO
        its start-up ran ahead of every normal task (docs/safety.md)."""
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
            # a respawned node appends to the log of the one it replaces
            with open(log, 'a' if any(p.nodes == group for p in self.exits) else 'w') as out:
                popen = subprocess.Popen(cmd, stdout=out, stderr=subprocess.STDOUT,
                                         env={**self.env, table.PARENT_ENV: str(os.getpid())},
                                         start_new_session=True,
                                         preexec_fn=fifo if priority > 0 else None)
            self.processes.append(NodeProcess(group, popen, log, time.monotonic()))

    def kill(self, name):
        """SIGKILL the process holding node `name` (a crash); it leaves the graph."""
        for p in [p for p in self.processes if name in p.nodes]:
            _signal(p.popen, signal.SIGKILL)
            p.popen.wait(5.0)
            self.processes.remove(p)

    def check_alive(self):
        """Raise naming the first process that has ended (while the graph starts, any exit
        is a failure to start)."""
        for p in self.processes:
            code = p.popen.poll()
            if code is not None:
                raise RuntimeError(f'{p.name} exited with code {code}:\n{p.tail()}')

    def take_exits(self):
        """The processes that have ended since the last call, as Exit, taken out of the
        graph (the others run on) and kept in exits."""
        ended = []
        for p in list(self.processes):
            code = p.popen.poll()
            if code is not None:
                self.processes.remove(p)
                ended.append(Exit(p.nodes, code, time.monotonic()))
        self.exits += ended
        return ended

    def memory(self):
        return {p.name: p.rss_mib() for p in self.processes}

    def cpu(self):
        return {p.name: p.cpu_s() for p in self.processes}

    def stop(self, grace=5.0):
        """SIGINT the processes of the nodes that close first (the plant: no uncontrolled
        leg left in the bag), then the others but the recorder's, then the recorder's;
        SIGKILL what remains."""
        codes = {}
        first = [p for p in self.processes
                 if any(table.node(n).closes_first for n in p.nodes)]
        last = [p for p in self.processes if 'recorder' in p.nodes and p not in first]
        middle = [p for p in self.processes if p not in first and p not in last]
        for group in (first, middle, last):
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
