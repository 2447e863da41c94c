"""The launcher's own rclpy node and what it asks of the running graph: that every endpoint
and start service exists (wait_connected), the start services themselves (call_start), and
the run's time as the launcher reads it (wall time, or the sim time of /clock in lockstep).
launcher/graph_run.py runs the graph with them.
"""
import time

from exo_rmrctc.io import node_table as table
from exo_rmrctc.io import topics

__all__ = ['wait_connected', 'call_start', 'WallClock', 'SimClock', 'CLOCKS', 'spin_for']


def wait_connected(node, graph, timeout, schedule, remote=()):
    """Block until every expected endpoint and start service exists; raise naming the gap.
    Of the remote nodes, only what a driver in their place has is waited for."""
    import rclpy
    expected = table.expected_endpoints(
        lambda topic: schedule.publishes_clock or topic != topics.CLOCK, remote)
    optional = table.optional_of(remote)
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
        missing += [s for s in table.start_services()
                    if s not in services and s not in optional]
        if not missing:
            return
    raise TimeoutError(f'graph not connected after {timeout:g} s: {", ".join(missing)}')


def call_start(node, service, timeout=10.0, retry_s=None):
    """Call a start service (std_srvs/Trigger). retry_s: call again every this many s until
    one succeeds or timeout passes: a node respawned after a crash is called while its dead
    predecessor's service can still be in the graph (until discovery drops it), and a call
    that reached the dead one is never answered."""
    import rclpy
    from std_srvs.srv import Trigger
    client = node.create_client(Trigger, service)
    deadline = time.monotonic() + timeout
    if not client.wait_for_service(timeout_sec=timeout):
        raise TimeoutError(f'{service} did not appear')
    while True:
        future = client.call_async(Trigger.Request())
        left = deadline - time.monotonic()
        rclpy.spin_until_future_complete(node, future, timeout_sec=max(
            0.1, left if retry_s is None else min(retry_s, left)))
        if future.done() and future.result().success:
            return
        if retry_s is None or time.monotonic() >= deadline:
            raise RuntimeError(f'{service} failed')


class WallClock:
    """The launcher's time in real time: wall seconds since the start."""

    def __init__(self, node):
        self.started_at = None

    def start(self):
        self.started_at = time.monotonic()

    def elapsed(self):
        return time.monotonic() - self.started_at

    def destroy(self):
        pass


class SimClock(WallClock):
    """The launcher's time in lockstep: sim seconds of the newest /clock, taken without an
    executor (it comes at 100 Hz of sim time, several hundred per wall second)."""

    def __init__(self, node):
        from rclpy.qos import QoSProfile
        from rclpy.qos import ReliabilityPolicy
        from rosgraph_msgs.msg import Clock

        from exo_rmrctc.ros.rclpy_private import RawSubscription
        super().__init__(node)
        self.sub = RawSubscription(node, Clock, topics.CLOCK, QoSProfile(
            depth=1, reliability=ReliabilityPolicy.BEST_EFFORT))
        self.sim_ns = 0

    def elapsed(self):
        from exo_rmrctc.io import cdr
        while (taken := self.sub.take()) is not None:
            self.sim_ns = cdr.decode_clock(taken[0])
        return self.sim_ns * 1e-9

    def destroy(self):
        self.sub.destroy()


CLOCKS = {'sim': SimClock, 'wall': WallClock}


def spin_for(node, seconds):
    """Serve node's callbacks for `seconds` (s, wall time)."""
    import rclpy
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.05)
