"""What a node reports: 1 Hz /diagnostics, and warnings at most once per period each."""
import math
import time

from diagnostic_msgs.msg import DiagnosticArray
from diagnostic_msgs.msg import DiagnosticStatus
from diagnostic_msgs.msg import KeyValue

from exo_rmrctc.io.topics import DIAGNOSTICS
from exo_rmrctc.ros import local_bus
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
    the message is the node's mode, then why the level is not OK)."""

    def __init__(self, node, values, status):
        self.node = node
        self.values = values
        self.status = status
        self.pub = node.create_publisher(DiagnosticArray, DIAGNOSTICS, qos_profile(DIAGNOSTICS))
        node.create_timer(1.0, self.publish)

    def publish(self):
        msg = DiagnosticArray()
        msg.header.stamp = self.node.get_clock().now().to_msg()
        values = self.values()
        health = self.status()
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
