"""What a node reports: 1 Hz /diagnostics, and warnings at most once per period each."""
import math
import time

from diagnostic_msgs.msg import DiagnosticArray
from diagnostic_msgs.msg import DiagnosticStatus
from diagnostic_msgs.msg import KeyValue

from exo_rmrctc.core.safety.health import own_stall_status
from exo_rmrctc.core.safety.health import worst
from exo_rmrctc.io.topics import DIAGNOSTICS
from exo_rmrctc.ros import local_bus
from exo_rmrctc.ros.input_thread import threads_of
from exo_rmrctc.ros.qos import qos_profile

__all__ = ['Diagnostics', 'WarningThrottle']


class WarningThrottle:
    """At most one warning per key and period from a node.

    rclpy's own `throttle_duration_sec` finds its caller with `inspect` on every call, the
    suppressed ones too (a walk of the stack per call): a node that rejects a burst of
    messages (stale states after a stall, a flood of garbage) would spend its CPU on log
    calls that print nothing, and fall further behind.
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
    """1 Hz /diagnostics from a node: its key/value pairs (`values()`: its loop statistics and
    whatever it adds) under the level its loop decides (`status()`: a core.safety.health.Status;
    the message is the node's mode, then why the level is not OK). A report that comes a
    period or more late also says that this node's own process did not run (the node's
    clock: in sim time the graph waits for a stopped node, whose reports are then on time)."""

    PERIOD_S = 1.0

    def __init__(self, node, values, status):
        self.node = node
        self.values = values
        self.status = status
        self.pub = node.create_publisher(DiagnosticArray, DIAGNOSTICS, qos_profile(DIAGNOSTICS))
        self._last_ns = None
        node.create_timer(self.PERIOD_S, self.publish)

    def publish(self):
        msg = DiagnosticArray()
        now = self.node.get_clock().now()
        msg.header.stamp = now.to_msg()
        gap_s = None if self._last_ns is None else (now.nanoseconds - self._last_ns) * 1e-9
        self._last_ns = now.nanoseconds
        values = self.values()
        health = worst(own_stall_status(gap_s, self.PERIOD_S), self.status(),
                       *(thread.health() for thread in threads_of(self.node)))
        status = DiagnosticStatus(level=bytes([health.level]), name=self.node.get_name(),
                                  hardware_id='exo_rmrctc')
        bus = local_bus.current()
        if bus is not None and bus.unheard:
            values['outside_publishers_not_heard'] = ', '.join(sorted(bus.unheard))
        mode = str(values.get('mode', 'ok'))
        status.message = f'{mode}: {health.message}' if health.message else mode
        status.values = [KeyValue(key=k, value=_fmt(v)) for k, v in values.items()]
        msg.status = [status]
        self.pub.publish(msg)


def _fmt(v):
    if isinstance(v, float):
        return f'{v:.6g}'
    return str(v)
