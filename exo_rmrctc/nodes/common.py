"""What every node shares: parameters from the tables, the deadline loop, diagnostics, main.

Kept apart from the nodes so that each node file is only its own wiring.
"""
import gc
import math
import os
import sys
import threading
import time

from diagnostic_msgs.msg import DiagnosticArray
from diagnostic_msgs.msg import DiagnosticStatus
from diagnostic_msgs.msg import KeyValue
from rcl_interfaces.msg import FloatingPointRange
from rcl_interfaces.msg import IntegerRange
from rcl_interfaces.msg import ParameterDescriptor
from rcl_interfaces.msg import SetParametersResult
import rclpy
import rclpy.executors
import rclpy.logging
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.executors import ExternalShutdownException

from exo_rmrctc.core.params import load_config
from exo_rmrctc.core.params import NODES
from exo_rmrctc.core.params import SHARED
from exo_rmrctc.core.params import validate
from exo_rmrctc.core.timing import PeriodStats
from exo_rmrctc.io.topics import DIAGNOSTICS
from exo_rmrctc.io.topics import ESTOP
from exo_rmrctc.io.topics import estop_any_publisher_profile
from exo_rmrctc.io.topics import JOINT_STATES
from exo_rmrctc.io.topics import qos_profile
from exo_rmrctc.nodes import local_bus
from exo_rmrctc.nodes.cpu_quota import fit_to_quota

__all__ = ['QOS', 'declare_parameters', 'config_for', 'DeadlineLoop', 'Diagnostics', 'run_node',
           'run_nodes', 'gain_callbacks', 'set_realtime_priority', 'ESTOP_QOS',
           'estop_interface', 'WarningThrottle']

QOS = qos_profile(JOINT_STATES)          # every contract topic but the e-stop and diagnostics
ESTOP_QOS = qos_profile(ESTOP)

SWITCH_INTERVAL_S = 2e-4
_KINDS = {'float': 3, 'int': 2, 'bool': 1, 'str': 4, 'float[]': 8, 'str[]': 9}
_EMPTY = {'float[]': [0.0], 'str[]': ['']}


def declare_parameters(node, section, shared=True):
    """Declare the section's (and the shared) parameters with descriptors; return their
    validated values. Raises ValueError naming the parameter when a value is bad."""
    table = (SHARED if shared else ()) + NODES[section]
    values = {}
    for param in table:
        desc = ParameterDescriptor(name=param.name, type=_KINDS[param.kind],
                                   description=f'{param.description}'
                                               + (f' [{param.unit}]' if param.unit else ''),
                                   read_only=param.read_only)
        if param.kind == 'float' and math.isfinite(param.lo) and math.isfinite(param.hi):
            desc.floating_point_range = [FloatingPointRange(from_value=float(param.lo),
                                                            to_value=float(param.hi))]
        if param.kind == 'int' and math.isfinite(param.lo) and math.isfinite(param.hi):
            desc.integer_range = [IntegerRange(from_value=int(param.lo), to_value=int(param.hi),
                                               step=1)]
        default = param.default
        if param.kind in _EMPTY and not default:
            desc.dynamic_typing = True      # an empty list has no type of its own
        try:
            declared = node.declare_parameter(param.name, default, desc)
        except Exception as exc:   # rclpy's own range/type checks on declaration
            raise ValueError(f'parameter {param.name}: {exc}') from None
        value = declared.value
        if value is None and param.kind.endswith('[]'):
            value = []       # an empty list default declares as NOT_SET
        if isinstance(value, (list, tuple)) or hasattr(value, 'tolist'):
            value = list(value)
        if param.kind == 'float[]' and value is not None:
            value = [float(v) if isinstance(v, int) and not isinstance(v, bool) else v
                     for v in value]
        if param.kind == 'float' and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        values[param.name] = validate(param, value)
    return values


def config_for(section, values):
    """A full Config (defaults elsewhere) holding this node's values: for build_setup."""
    shared = {p.name: values[p.name] for p in SHARED}
    own = {p.name: values[p.name] for p in NODES[section]}
    return load_config(overrides={'/**': shared, section: own})


def gain_callbacks(node, section, names, apply):
    """Run-time changes of the named (7,) gain parameters: validated, then applied."""
    params = {p.name: p for p in NODES[section] if p.name in names}

    def on_set(changes):
        for change in changes:
            if change.name in params:
                try:
                    validate(params[change.name], list(change.value))
                except (ValueError, TypeError) as exc:
                    return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def post_set(changes):
        updates = {c.name: list(c.value) for c in changes if c.name in params}
        if updates:
            apply(updates)
            node.get_logger().info(f'gains changed: {sorted(updates)}')

    node.add_on_set_parameters_callback(on_set)
    node.add_post_set_parameters_callback(post_set)


def estop_interface(node, estop, on_engage=None):
    """Subscribe `estop` (core.safety.EStop) to /exo/estop and offer ~/reset_estop
    (std_srvs/Trigger): the reset succeeds only once false has been published. on_engage()
    is called when it engages."""
    from std_msgs.msg import Bool
    from std_srvs.srv import Trigger

    def on_estop(msg):
        was = estop.engaged
        estop.on_message(msg.data)
        if estop.engaged and not was:
            node.get_logger().error('E-STOP engaged: safe torque until ~/reset_estop')
            if on_engage is not None:
                on_engage()

    def on_reset(_request, response):
        response.success, response.message = estop.reset()
        node.get_logger().warning(f'reset_estop: {response.message}')
        return response

    def unmatched(info):
        node.get_logger().error(
            f'{ESTOP}: a publisher offers QoS this node cannot match (policy '
            f'{info.last_policy_kind}), so its e-stop would not arrive: publish with the '
            'default deadline, lifespan and liveliness (reliability and durability may be '
            'either), e.g. `exo-rmrctc estop on`')

    # Two subscriptions: the latched one, which a stop pressed before this node started
    # reaches (from a transient-local publisher), and one that matches a publisher of any
    # QoS. A message may arrive on both; the latch takes it twice to the same state.
    node.create_subscription(Bool, ESTOP, on_estop, ESTOP_QOS, event_callbacks=(
        SubscriptionEventCallbacks(incompatible_qos=lambda _info: None)))   # the other serves
    node.create_subscription(Bool, ESTOP, on_estop, estop_any_publisher_profile(),
                             event_callbacks=SubscriptionEventCallbacks(
                                 incompatible_qos=unmatched))
    node.create_service(Trigger, '~/reset_estop', on_reset)


def name_os_thread(name):
    """Give the calling thread `name` (at most 15 bytes) where the OS shows it (`top -H`,
    /proc/<pid>/task/*/comm): in a container every node's threads are otherwise `python`.
    Linux only; elsewhere a no-op."""
    try:
        import ctypes
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(15, name.encode()[:15], 0, 0, 0)        # PR_SET_NAME
    except (OSError, AttributeError):
        pass


def set_realtime_priority(priority):
    """SCHED_FIFO `priority` for the calling thread (Linux); 0 leaves it at normal
    scheduling. Returns the policy obtained, as text (a host may refuse it)."""
    if priority <= 0:
        return 'normal (realtime_priority 0)'
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(int(priority)))
    except (AttributeError, OSError) as exc:
        return f'normal (SCHED_FIFO {priority} refused: {exc})'
    return f'SCHED_FIFO {priority}'


class DeadlineLoop:
    """Calls fn(cycle_index) in its own thread at absolute deadlines t0 + k * period.

    Sleeps until each deadline (no rclpy timer: at 1 kHz its period drifts). A
    cycle that starts late runs at once. With catch_up, up to `max_behind` missed periods are
    run back to back; without it (the plant), any missed deadline is dropped and counted as
    skipped: a stalled emulator must not run several periods of physics while its controller
    cannot answer, which no real leg does.
    """

    def __init__(self, period, fn, catch_up=True, max_behind=5, priority=0, name='deadline'):
        self.period = float(period)
        self.name = name
        self.fn = fn
        self.priority = priority
        self.scheduling = 'normal'
        self.max_behind = max_behind if catch_up else 1
        self.stats = PeriodStats(self.period)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def start(self):
        self._thread.start()

    def stop(self):
        self._stop.set()
        if self._thread.is_alive() and threading.current_thread() is not self._thread:
            self._thread.join(timeout=2.0)

    def _run(self):
        name_os_thread(self.name)
        self.scheduling = set_realtime_priority(self.priority)
        clock = time.monotonic
        t0 = clock()
        k = 0
        while not self._stop.is_set():
            deadline = t0 + k * self.period
            now = clock()
            if deadline > now:
                time.sleep(deadline - now)
            elif now - deadline >= self.max_behind * self.period:
                behind = int((now - deadline) / self.period)
                self.stats.skipped += behind
                k += behind
                deadline = t0 + k * self.period
            start = clock()
            try:
                self.fn(k)
            except Exception as exc:   # a loop must never die silently
                print(f'deadline loop: cycle {k} failed: {exc!r}', file=sys.stderr, flush=True)
            self.stats.record(start, deadline, clock())
            k += 1


class WarningThrottle:
    """At most one warning per key and period from a node.

    rclpy's own `throttle_duration_sec` finds its caller with `inspect` on every call, the
    suppressed ones too: 1.2 ms per call measured here. A node that rejects a burst of
    messages (stale states after a stall, a flood of garbage) then spent a quarter of its CPU
    on log calls that printed nothing, and fell further behind.
    """

    def __init__(self, node, period_s=1.0):
        self.logger = node.get_logger()
        self.period_s = period_s
        self._last = {}

    def warning(self, key, text):
        now = time.monotonic()
        if now - self._last.get(key, -math.inf) >= self.period_s:
            self._last[key] = now
            self.logger.warning(text)


class Diagnostics:
    """1 Hz /diagnostics from a node: its loop statistics and whatever `values()` adds."""

    def __init__(self, node, values):
        self.node = node
        self.values = values
        self.pub = node.create_publisher(DiagnosticArray, DIAGNOSTICS, qos_profile(DIAGNOSTICS))
        node.create_timer(1.0, self.publish)

    def publish(self):
        msg = DiagnosticArray()
        msg.header.stamp = self.node.get_clock().now().to_msg()
        status = DiagnosticStatus(level=DiagnosticStatus.OK, name=self.node.get_name(),
                                  hardware_id='exo_rmrctc')
        values = self.values()
        bus = local_bus.current()
        if bus is not None and bus.unheard:
            values['outside_publishers_not_heard'] = ', '.join(sorted(bus.unheard))
        status.message = str(values.get('mode', 'ok'))
        status.values = [KeyValue(key=k, value=_fmt(v)) for k, v in values.items()]
        msg.status = [status]
        self.pub.publish(msg)


def _fmt(v):
    if isinstance(v, float):
        return f'{v:.6g}'
    return str(v)


def run_node(factory, args=None):
    """Jazzy's node main: init, spin, clean shutdown; a bad parameter exits 2, naming it."""
    return run_nodes([factory], args)


def run_nodes(factories, args=None, bus=True):
    """run_node for several nodes in one process, served by one executor (a container):
    the topics they publish to each other go through the process's bus (local_bus), unless
    bus is False."""
    pinned = fit_to_quota()                 # before rclpy.init starts the middleware's threads
    rclpy.init(args=args)
    if pinned is not None:
        rclpy.logging.get_logger('exo_rmrctc').info(pinned)
    bus = local_bus.install({t for f in factories for t in getattr(f, 'BUS_TOPICS', ())}) \
        if bus and len(factories) > 1 else None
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
        if bus is not None:
            nodes[0].create_timer(1.0, lambda: _check_outside(bus, nodes[0]))
        # Everything built so far lives for the whole run: keep it out of the collector's way,
        # so that collections inside the 1 kHz loops stay short.
        gc.freeze()
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except ValueError as exc:
        print(f'error: {exc}', file=sys.stderr, flush=True)
        code = 2
    except RuntimeError:
        # A signal that lands inside rclpy's take_message makes it raise before the context
        # is marked shut down (seen here at SIGINT); give the shutdown a moment to show.
        time.sleep(0.2)
        if rclpy.ok():
            raise
    finally:
        for node in reversed(nodes):
            close = getattr(node, 'close', None)
            if close is not None:
                close()
            executor.remove_node(node)
            node.destroy_node()
        rclpy.try_shutdown()
        local_bus.uninstall()
    return code


def _check_outside(bus, node):
    for topic in bus.check_outside(node.count_publishers):
        node.get_logger().error(
            f'{topic} has a publisher outside this container: its nodes do not hear it (the '
            "container's own messages go in-process); run the nodes that must hear it in a "
            'process of their own')
