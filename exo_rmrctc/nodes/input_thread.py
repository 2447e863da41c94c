"""InputThread: a node's high-rate subscriptions, served by one thread and one wait set.

rclpy's SingleThreadedExecutor builds a new wait set, and a generator of tasks around every
ready entity, on each message: with the parameter services, timers and QoS event handlers a
node carries, that cost more than the work at 1 kHz. Measured here (bench/bench_inputs.py,
JointState at 1 kHz): 0.34 ms of CPU per message against 0.12 ms from a persistent wait set.
Summed over the plant, the controller and the recorder, the executor left the SCHED_FIFO
threads needing most of both cores, and the kernel's fair-server then took 50 ms slices for
the starved normal tasks (docs/graph.md).

So the hot subscriptions (states, commands, model ticks, everything the recorder takes) are
made here on the node's own handle, the way rclpy's `wait_for_message` waits for one: the
node's graph entry, name and remappings are unchanged, but no executor sees them. One thread
waits on them and calls each callback with the taken message, in arrival order per topic.
Services, parameters, timers and the e-stop stay with the node's executor.
"""
import contextlib
import sys
import threading
import time

from rclpy.guard_condition import GuardCondition
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.type_support import check_is_valid_msg_type

from exo_rmrctc.nodes.common import set_realtime_priority

# per wake-up and topic: a flood on one topic cannot starve the others
MAX_TAKES = 50
WAIT_NS = 100_000_000     # wake at least this often to notice a shut-down context


class InputThread:
    """Subscriptions of `node` whose callbacks run in one dedicated thread.

    add() them all before start(); close() stops the thread and destroys them. `priority`
    is the SCHED_FIFO priority the thread takes for itself (0: normal)."""

    def __init__(self, node, priority=0, name='inputs'):
        self.node = node
        self.priority = priority
        self.scheduling = 'not started'
        self.subscriptions = []          # (handle, msg_type, raw, callback, topic)
        self.failures = 0
        self._stop = threading.Event()
        self._wake = GuardCondition(None, None, context=node.context)
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)

    def add(self, msg_type, topic, callback, qos, raw=False):
        if self._thread.ident is not None:     # the wait set is sized at the start
            raise RuntimeError('InputThread.add after start')
        check_is_valid_msg_type(msg_type)      # loads the type support, as create_subscription
        with self.node.handle:                 # rcl applies the node's remappings
            handle = _rclpy.Subscription(self.node.handle, msg_type, topic,
                                         qos.get_c_qos_profile())
        self.subscriptions.append((handle, msg_type, raw, callback, topic))

    def start(self):
        self._thread.start()

    def close(self):
        self._stop.set()
        self._wake.trigger()
        if self._thread.is_alive() and threading.current_thread() is not self._thread:
            self._thread.join(timeout=2.0)
        for handle, *_ in self.subscriptions:
            handle.destroy_when_not_in_use()
        self.subscriptions = []
        self._wake.destroy()

    def _run(self):
        # set here, by the thread itself: it must not depend on when the node sets the others
        self.scheduling = set_realtime_priority(self.priority)
        context = self.node.context
        subs = list(self.subscriptions)
        with contextlib.ExitStack() as in_use:     # no handle is destroyed while we wait on it
            for handle, *_ in subs:
                in_use.enter_context(handle)
            in_use.enter_context(self._wake.handle)
            in_use.enter_context(context.handle)
            wait_set = _rclpy.WaitSet(len(subs), 1, 0, 0, 0, 0, context.handle)
            while not self._stop.is_set() and context.ok():
                try:
                    wait_set.clear_entities()
                    for handle, *_ in subs:
                        wait_set.add_subscription(handle)
                    wait_set.add_guard_condition(self._wake.handle)
                    wait_set.wait(WAIT_NS)
                    ready = wait_set.get_ready_entities('subscription')
                    for handle, msg_type, raw, callback, topic in subs:
                        if handle.pointer in ready:
                            self._take(handle, msg_type, raw, callback, topic)
                except Exception as exc:   # an input thread must never die silently
                    if self._stop.is_set() or not context.ok():
                        break
                    self.failures += 1
                    print(f'input thread: {exc!r}', file=sys.stderr, flush=True)
                    time.sleep(0.001)

    def _take(self, handle, msg_type, raw, callback, topic):
        for _ in range(MAX_TAKES):
            taken = handle.take_message(msg_type, raw)
            if taken is None:
                return
            try:
                callback(taken[0])
            except Exception as exc:   # one bad callback must not stop the others
                self.failures += 1
                print(f'input thread: callback for {topic} failed: {exc!r}',
                      file=sys.stderr, flush=True)
