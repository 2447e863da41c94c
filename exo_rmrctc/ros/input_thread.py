"""InputThread: a node's high-rate subscriptions, served by one thread and one wait set.

rclpy's SingleThreadedExecutor builds a new wait set, and a generator of tasks around every
ready entity, on each message: with the parameter services, timers and QoS event handlers a
node carries, that costs more than the work at 1 kHz, and more than one persistent wait set
does (bench/bench_inputs.py prints the CPU per message of both). Summed over the plant, the
controller and the recorder, the executor would be most of what the SCHED_FIFO threads
need (docs/graph.md).

So the hot subscriptions (states, commands, model ticks, everything the recorder takes) are
made here on the node's own handle, the way rclpy's `wait_for_message` waits for one: the
node's graph entry, name and remappings are unchanged, but no executor sees them. One thread
waits on them and calls each callback with the taken message, in arrival order per topic.
Services, parameters, timers and the e-stop stay with the node's executor. Every hot input
is taken as serialized bytes: the nodes decode them with numpy (io/cdr.py), with no message
object built. In a container, a topic its own nodes publish comes from the process's bus
(ros/local_bus.py) instead of DDS: the thread wakes on the bus's guard condition.
"""
import sys
import threading
import time

from rclpy.guard_condition import GuardCondition

from exo_rmrctc.core.safety.health import ERROR
from exo_rmrctc.core.safety.health import OK
from exo_rmrctc.core.safety.health import Status
from exo_rmrctc.core.safety.health import WARN
from exo_rmrctc.ros import local_bus
from exo_rmrctc.ros.qos import graph_entry_profile
from exo_rmrctc.ros.rclpy_private import RawSubscription
from exo_rmrctc.ros.rclpy_private import WaitSet
from exo_rmrctc.ros.scheduling import name_os_thread
from exo_rmrctc.ros.scheduling import set_realtime_priority

# per wake-up and topic: a flood on one topic cannot starve the others (a batching thread
# takes a whole batch: at 1 kHz, a second's worth is the writers' history)
MAX_TAKES = 50
MAX_BATCH_TAKES = 1000
WAIT_NS = 100_000_000     # wake at least this often to notice a shut-down context


class ThinnedSubscription:
    """A RawSubscription whose take() returns only the messages keep(received ns) accepts,
    each with the count passed over before it in its info's 'skipped': the thinning a
    LocalSubscription does at delivery, for a topic that comes through DDS."""

    def __init__(self, raw, keep):
        self.raw = raw
        self.handle = raw.handle
        self.topic = raw.topic
        self.depth = raw.depth
        self.keep = keep
        self.skipped = 0      # passed over since the last message returned

    def take(self):
        while True:
            taken = self.raw.take()
            if taken is None:
                return None
            if self.keep(taken[1]['received_timestamp']):
                taken[1]['skipped'], self.skipped = self.skipped, 0
                return taken
            self.skipped += 1

    def destroy(self):
        self.raw.destroy()


def subscribe_raw(node, msg_type, topic, qos, keep=None):
    """A RawSubscription, or in a container whose bus serves the resolved name, the bus's
    LocalSubscription (same take(); its `wake` is set by whoever waits on it). The latter
    keeps a DDS subscription that matches none of the graph's publishers, as its graph
    entry. keep(received ns) -> bool thins the topic (LocalSubscription says how)."""
    bus = local_bus.current()
    resolved = node.resolve_topic_name(topic)
    if bus is not None and bus.serves(resolved):
        entry = RawSubscription(node, msg_type, topic, graph_entry_profile(resolved))
        return bus.subscribe(resolved, qos.depth, graph_entry=entry, keep=keep)
    raw = RawSubscription(node, msg_type, topic, qos)
    return raw if keep is None else ThinnedSubscription(raw, keep)


def received_monotonic(received_ns):
    """(now, received) on the monotonic clock (s), for a message that rmw stamped
    received_ns on arrival (ns, on the system clock; 0 where the rmw gives none: now)."""
    wall_ns, mono_s = time.time_ns(), time.monotonic()
    if received_ns <= 0:
        return mono_s, mono_s
    return mono_s, mono_s - max(0, wall_ns - received_ns) * 1e-9


def queue_depth(sub):
    """How many messages a Raw or LocalSubscription can hold."""
    return sub.queue.maxlen if isinstance(sub, local_bus.LocalSubscription) else sub.depth


def threads_of(node):
    """The node's input threads (InputThread registers itself), for its /diagnostics."""
    if not hasattr(node, '_exo_rmrctc_input_threads'):
        node._exo_rmrctc_input_threads = []
    return node._exo_rmrctc_input_threads


class InputThread:
    """Subscriptions of `node` whose callbacks run in one dedicated thread.

    add() them all before start(); close() stops the thread and destroys them. Callbacks
    take the serialized bytes (and, with info, rmw's message info: its received_timestamp
    and publication_sequence_number). `priority` is the SCHED_FIFO priority the thread takes
    for itself (0: normal). tick=(period_s, fn) calls fn() in the same thread at least that
    often (a watchdog that must see the loop's own state). batch_s > 0 sleeps that long after
    each round of takes, so that a consumer that needs no low latency (the recorder) wakes
    once per batch instead of once per message; after_round() is called after each round.

    inline=True: when every subscription comes from the container's bus, no thread is
    started; each delivery runs a round in the publisher's thread instead, one round at a
    time (a lock). A consumer that answers each message at once (the joint controller) then
    costs no thread wake-up per message, which on a virtual machine is the largest part of
    a 1 kHz hand-over. Callbacks must not publish back into a consumer that is itself
    inline on the same thread (the lock is not reentrant).
    """

    def __init__(self, node, priority=0, name=None, tick=None, batch_s=0.0,
                 after_round=None, inline=False):
        self.node = node
        self.priority = priority
        self.scheduling = 'not started'
        self.subscriptions = []          # (Raw or LocalSubscription, callback, with_info)
        self.failures = 0
        self.last_error = ''             # the last error caught in the thread, named
        self._reported = 0               # failures already in a status
        self.tick = tick
        self.batch_s = batch_s
        self.after_round = after_round
        self.inline = inline and tick is None and not batch_s
        self._inline_lock = threading.Lock()
        self._stop = threading.Event()
        self._wake = GuardCondition(None, None, context=node.context)
        self.name = name or f'{node.get_name()[:12]} in'
        self._thread = threading.Thread(target=self._run, name=self.name, daemon=True)
        threads_of(node).append(self)

    def health(self):
        """Its core.safety.health.Status for the node's /diagnostics: ERROR once its thread
        has died (what it catches it counts; something it cannot catch ended it), WARN for
        the callbacks that failed since the last call, naming the last error; else OK."""
        if (self._thread.ident is not None and not self._thread.is_alive()
                and not self._stop.is_set()):
            return Status(ERROR, f'input thread {self.name!r} stopped'
                          + (f' ({self.last_error})' if self.last_error else ''))
        new, self._reported = self.failures - self._reported, self.failures
        if new:
            return Status(WARN, f'{new} input errors since the last report '
                          f'({self.last_error})')
        return Status(OK, '')

    def add(self, msg_type, topic, callback, qos, info=False, keep=None):
        """keep(received ns) -> bool: only the messages it accepts reach the callback
        (subscribe_raw)."""
        if self._thread.ident is not None:     # the wait set is sized at the start
            raise RuntimeError('InputThread.add after start')
        # bus deliveries before the start wait in the queue: start() decides how they wake
        self.subscriptions.append((subscribe_raw(self.node, msg_type, topic, qos, keep),
                                   callback, info))

    def start(self):
        if self.inline and all(isinstance(sub, local_bus.LocalSubscription)
                               for sub, *_ in self.subscriptions):
            self.scheduling = "inline (each publisher's thread)"
            for sub, *_ in self.subscriptions:
                sub.wake = self._inline_round
            self._inline_round()            # what was delivered before the start
            return
        for sub, *_ in self.subscriptions:
            # a batching thread wakes on its own schedule: a delivery need not wake it
            if isinstance(sub, local_bus.LocalSubscription) and not self.batch_s:
                sub.wake = self._bus_wake
        self._thread.start()

    def _inline_round(self):
        with self._inline_lock:
            for sub, callback, info in self.subscriptions:
                if sub.queue:
                    self._take(sub, callback, info)

    def _bus_wake(self):
        try:
            self._wake.trigger()
        except Exception:   # noqa: BLE001 - closed meanwhile: nobody waits any more
            pass

    def close(self, drain=False):
        """Stop the thread and destroy the subscriptions. drain=True first hands the
        callbacks what is still queued: a consumer that lags behind (the recorder, at normal
        priority and batching) would otherwise lose the tail its publishers sent before they
        stopped. The middleware keeps a subscription's history after the context has shut
        down (SIGINT), so the messages can still be taken then."""
        for sub, *_ in self.subscriptions:
            if isinstance(sub, local_bus.LocalSubscription):
                sub.wake = None
        self._stop.set()
        self._wake.trigger()
        if self._thread.is_alive() and threading.current_thread() is not self._thread:
            self._thread.join(timeout=2.0)
        if drain and not self._thread.is_alive():
            with self._inline_lock:
                for sub, callback, info in self.subscriptions:
                    # at most one history's worth: a publisher still running cannot hold
                    # the close up
                    self._take(sub, callback, info, limit=queue_depth(sub))
        for sub, *_ in self.subscriptions:
            sub.destroy()
        self.subscriptions = []
        self._wake.destroy()

    def _run(self):
        name_os_thread(self.name)
        # set here, by the thread itself: it must not depend on when the node sets the others
        self.scheduling = set_realtime_priority(self.priority)
        context = self.node.context
        subs = [(sub, callback, info, isinstance(sub, local_bus.LocalSubscription))
                for sub, callback, info in self.subscriptions]
        dds = [sub for sub, _, _, on_bus in subs if not on_bus]
        local = [sub for sub, _, _, on_bus in subs if on_bus]
        wait_ns = WAIT_NS if self.tick is None else min(WAIT_NS, int(self.tick[0] * 1e9))
        if self.batch_s and len(dds) < len(subs):      # bus deliveries do not wake it
            wait_ns = min(wait_ns, int(self.batch_s * 1e9))
        next_tick = time.monotonic()
        with WaitSet(dds, [self._wake], context) as wait_set:
            while not self._stop.is_set() and context.ok():
                try:
                    # what a round left on the bus (MAX_TAKES) is taken at once
                    ready = wait_set.wait(0 if any(sub.queue for sub in local) else wait_ns)
                    for sub, callback, info, on_bus in subs:
                        if sub.queue if on_bus else any(sub is r for r in ready):
                            self._take(sub, callback, info)
                    if self.after_round is not None:
                        self.after_round()
                    if self.tick is not None and time.monotonic() >= next_tick:
                        next_tick = time.monotonic() + self.tick[0]
                        self.tick[1]()
                    if self.batch_s:
                        self._stop.wait(self.batch_s)
                except Exception as exc:   # an input thread must never die silently
                    if self._stop.is_set() or not context.ok():
                        break
                    self.failures += 1
                    self.last_error = f'{type(exc).__name__}: {exc}'
                    print(f'input thread: {exc!r}', file=sys.stderr, flush=True)
                    time.sleep(0.001)

    def _take(self, sub, callback, info, limit=None):
        if limit is None:
            limit = MAX_BATCH_TAKES if self.batch_s else MAX_TAKES
        for _ in range(limit):
            taken = sub.take()
            if taken is None:
                return
            try:
                if info:
                    callback(*taken)
                else:
                    callback(taken[0])
            except Exception as exc:   # one bad callback must not stop the others
                self.failures += 1
                self.last_error = f'{sub.topic}: {type(exc).__name__}: {exc}'
                print(f'input thread: callback for {sub.topic} failed: {exc!r}',
                      file=sys.stderr, flush=True)
