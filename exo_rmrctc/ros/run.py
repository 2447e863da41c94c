"""The one Jazzy main of the nodes: a node on its own, or several in one process (a container)."""
import gc
import os
import signal
import sys
import threading
import time

import rclpy
import rclpy.executors
from rclpy.executors import ExternalShutdownException
import rclpy.logging

from exo_rmrctc.io import node_table
from exo_rmrctc.io import topics
from exo_rmrctc.ros import local_bus
from exo_rmrctc.ros.cpu_quota import fit_to_quota

__all__ = ['run_node', 'run_nodes', 'node_help', 'spin_isolated', 'crashed_nodes',
           'StartupInterrupts', 'ParentWatch']

SWITCH_INTERVAL_S = 2e-4
PARENT_POLL_S = 0.1


def node_help(specs, argv):
    """The usage of a node executable (or a container) running the io.node_table.NodeSpecs
    specs, when argv asks for it (-h or --help before any --ros-args); else None."""
    argv = list(argv)
    head = argv[:argv.index('--ros-args')] if '--ros-args' in argv else argv
    if not {'-h', '--help'} & set(head):
        return None
    names = ' '.join(spec.name for spec in specs)
    usage = (f'usage: {names}' if len(specs) == 1 else f'usage: container {names} [--no-bus]')
    lines = [usage + ' [--ros-args --params-file FILE] [--ros-args -p NAME:=VALUE ...]', '']
    for spec in specs:
        lines.append(f'{spec.name}: {spec.role}')
        lines.append(f'  takes: {", ".join(spec.subscribes) or "-"}')
        lines.append(f'  publishes: {", ".join(spec.publishes) or "-"}')
        if spec.services:
            lines.append(f'  services: {", ".join("~/" + s for s in spec.services)}')
    lines += ['', 'parameters: `exo-rmrctc params -o FILE` writes those of every node for a '
              'run (the realistic set unless --conditions ideal); the domain is ROS_DOMAIN_ID.']
    if any(topics.START in spec.services for spec in specs):
        lines.append('started by hand, the plant and the trajectory wait for their ~/start: '
                     '`exo-rmrctc start` calls them, as `exo-rmrctc run` does.')
    return '\n'.join(lines)


def run_node(factory, args=None):
    """Jazzy's node main: init, spin, clean shutdown; a bad parameter exits 2, naming it.
    factory : a Node subclass whose SPEC is its io.node_table.NodeSpec."""
    return run_nodes([factory], args)


def run_nodes(factories, args=None, bus=True):
    """run_node for several nodes in one process, served by one executor (a container):
    the topics they publish to each other go through the process's bus (local_bus), unless
    bus is False. The nodes close in io.node_table.close_order: the plant first, whose loop would
    otherwise go on stepping the leg while the others close one by one."""
    text = node_help([f.SPEC for f in factories], sys.argv[1:] if args is None else args[1:])
    if text is not None:
        print(text)
        return 0
    pinned = fit_to_quota()                 # before rclpy.init starts the middleware's threads
    interrupts = StartupInterrupts()       # before rclpy.init, whose handler chains to it
    watch = ParentWatch.from_environment()
    rclpy.init(args=args)
    if pinned is not None:
        rclpy.logging.get_logger('exo_rmrctc').info(pinned)
    names = [f.SPEC.name for f in factories]
    bus = local_bus.install(node_table.bus_topics(names)) if bus and len(factories) > 1 else None
    # A 1 kHz thread that wakes while another thread of the process holds the GIL waits for
    # the holder to reach the switch interval (5 ms by default): at most a fraction of a
    # period instead.
    sys.setswitchinterval(SWITCH_INTERVAL_S)
    nodes = []
    code = 0
    executor = rclpy.executors.SingleThreadedExecutor()
    try:
        for factory in factories:
            nodes.append(factory())
            executor.add_node(nodes[-1])
        interrupts.started()
        domain = os.environ.get('ROS_DOMAIN_ID') or '0'
        for factory, node in zip(factories, nodes):
            node.get_logger().info(node_table.startup_line(factory.SPEC, domain))
        if watch is not None:
            watch.start(nodes)
        if bus is not None:
            nodes[0].create_timer(1.0, lambda: _check_outside(bus, nodes[0]))
        # Everything built so far lives for the whole run: keep it out of the collector's way,
        # so that collections inside the 1 kHz loops stay short.
        gc.freeze()
        crashed = spin_isolated(executor, nodes)
        code = 1 if crashed else 0
    except (KeyboardInterrupt, ExternalShutdownException):
        code = 1 if crashed_nodes(nodes) else 0
    except ValueError as exc:
        print(f'error: {exc}', file=sys.stderr, flush=True)
        code = 2
    except RuntimeError:
        # A SIGINT that lands inside rclpy's take_message makes it raise before the context
        # is marked shut down; give the shutdown a moment to show.
        time.sleep(0.2)
        if rclpy.ok():
            raise
    finally:
        interrupts.closing()
        built = {node.get_name(): node for node in nodes}
        for node in [built[name] for name in node_table.close_order(names) if name in built]:
            if not getattr(node, 'crashed', False):      # (spin_isolated closed those)
                close = getattr(node, 'close', None)
                if close is not None:
                    close()
                executor.remove_node(node)
            node.destroy_node()
        rclpy.try_shutdown()
        local_bus.uninstall()
        interrupts.restore()
    return code


def crashed_nodes(nodes):
    """The names of the nodes that spin_isolated took out after a crash."""
    return [node.get_name() for node in nodes if getattr(node, 'crashed', False)]


def spin_isolated(executor, nodes):
    """executor.spin(), but a callback of one node that raises takes only that node down, as
    its own process would have died alone: one line on stderr names the node and the error
    (no traceback), the node is closed and leaves the executor, and the others run on (the
    plant then holds the safe torque once its commands stop, and says so). The node threads'
    own callbacks are kept apart already (ros/input_thread.py, ros/scheduling.py). Returns
    the names of the nodes taken out, when the context shuts down or none is left."""
    live = list(nodes)
    while live and executor.context.ok():
        try:
            executor.spin_once(timeout_sec=0.5)
        except (KeyboardInterrupt, ExternalShutdownException):
            raise
        except Exception as exc:        # noqa: BLE001 - one node's crash, not the process's
            node = _raising_node(exc, live)
            if node is None:
                raise
            node.crashed = True
            print(f'error: node {node.get_name()} crashed ({type(exc).__name__}: {exc}); '
                  f'the other nodes of this process run on', file=sys.stderr, flush=True)
            live.remove(node)
            close = getattr(node, 'close', None)
            if close is not None:
                close()
            executor.remove_node(node)
    return crashed_nodes(nodes)


def _raising_node(exc, nodes):
    """The node whose method raised exc: the innermost frame of its traceback that runs with
    one of the nodes as self, or whose closure holds one (a lambda a node registered)."""
    found = None
    tb = exc.__traceback__
    while tb is not None:
        frame = tb.tb_frame
        held = [frame.f_locals.get('self')]
        if frame.f_code.co_name == '<lambda>':
            held += list(frame.f_locals.values())
        for node in nodes:
            if any(v is node for v in held):
                found = node
        tb = tb.tb_next
    return found


class ParentWatch:
    """A node started by the launcher stops when the launcher is gone.

    Each node process runs in a session of its own (so that the launcher can stop it as a
    whole), so nothing stops it when its launcher dies: a SIGKILLed launcher left recorder,
    model and trajectory running for as long as nobody looked. The watch polls the parent's
    pid every PARENT_POLL_S (a daemon thread, off the loops: one getppid call); when the
    process has been handed to another parent, it calls each node's parent_lost() if it has
    one (the plant: the safe torque) and interrupts the process as a SIGINT would, so that
    every node closes as in a normal stop: the recorder closes its bag."""

    def __init__(self, parent_pid, poll_s=PARENT_POLL_S):
        self.parent_pid = int(parent_pid)
        self.poll_s = poll_s
        self.nodes = []
        self._thread = None

    @classmethod
    def from_environment(cls):
        """A watch of the parent pid the launcher put in io.node_table.PARENT_ENV, or None (a node
        started by hand or by ros2 run: its parent is not ours to watch)."""
        pid = os.environ.get(node_table.PARENT_ENV, '')
        return cls(pid) if pid.isdigit() else None

    def gone(self):
        return os.getppid() != self.parent_pid

    def start(self, nodes):
        self.nodes = list(nodes)
        if self.gone():                  # died while the nodes were built
            self._lost()
            return
        self._thread = threading.Thread(target=self._run, name='parent watch', daemon=True)
        self._thread.start()

    def _run(self):
        while not self.gone():
            time.sleep(self.poll_s)
        self._lost()

    def _lost(self):
        for node in self.nodes:
            node.get_logger().error(f'the launcher (pid {self.parent_pid}) is gone: stopping')
            lost = getattr(node, 'parent_lost', None)
            if lost is not None:
                lost()
        os.kill(os.getpid(), signal.SIGINT)


class StartupInterrupts:
    """A SIGINT while the nodes are built is not lost, and one while they close is not obeyed.

    Building a node loads (from a cold cache, compiles) its compiled kernels, and a
    KeyboardInterrupt raised inside the compiler's ctypes callbacks is printed and dropped:
    the node then started and ran on, deaf to the SIGINT it had been sent. So a SIGINT during
    start-up raises KeyboardInterrupt at once, as by default, and is also kept: should it be
    dropped, it is raised again once the nodes are built.
    """

    def __init__(self):
        self.building = True
        self.pending = False
        self.told = False
        self.previous_term = None
        try:
            self.previous = signal.signal(signal.SIGINT, self._handle)
        except ValueError:                  # not the main thread: signals are not ours
            self.previous = None

    def _handle(self, _signum, _frame):
        self.pending = self.building
        raise KeyboardInterrupt

    def started(self):
        self.building = False
        if self.pending:
            raise KeyboardInterrupt

    def closing(self):
        """The nodes close from here on: a second SIGINT or SIGTERM (a second Ctrl-C within
        ms of the first) would interrupt what they finish, a bag's summary among it, and tear
        it; both are passed over until the close is done."""
        try:
            self.previous_term = signal.signal(signal.SIGTERM, self._during_close)
            signal.signal(signal.SIGINT, self._during_close)
        except ValueError:                  # not the main thread: signals are not ours
            pass

    def _during_close(self, _signum, _frame):
        if not self.told:
            self.told = True
            print('closing: a second interrupt waits until the nodes have closed',
                  file=sys.stderr, flush=True)

    def restore(self):
        if self.previous_term is not None:
            signal.signal(signal.SIGTERM, self.previous_term)
            self.previous_term = None
        if self.previous is not None:
            signal.signal(signal.SIGINT, self.previous)
            self.previous = None


def _check_outside(bus, node):
    for topic in bus.check_outside(node.count_publishers):
        node.get_logger().error(
            f'{topic} has a publisher outside this container: its nodes do not hear it (the '
            "container's own messages go in-process); run the nodes that must hear it in a "
            'process of their own')
