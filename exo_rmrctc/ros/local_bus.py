"""LocalBus: the serialized topics between the nodes of one container, handed over in-process.

Within one process the middleware still delivers each message through its own machinery: a
reader history, a listener, a wait set woken through the DDS layer, a take that copies. For
the 1 kHz topics that costs more than a Python queue does, and the graph's CPU and
its lockstep speed are made of those hand-overs. So in a container the topics that its own
nodes publish as bytes (io.node_table.bus_topics) go from publisher to subscriber through a
queue per subscription, with a sequence number per publisher, as rmw would number them.
The publisher also publishes on DDS, when anything outside the process subscribes (a
recorder of its own, a viewer), so outside tools see the same graph.

The contract this gives (docs/graph.md): a subscriber in a container takes a bus topic from
its container's publisher only; a publisher of that topic outside the process is not heard.
Nothing in the graph publishes its topics twice; when something does (a second driver, a
test's garbage), every node of the container reports it (`outside_publishers_not_heard` in
/diagnostics, and an error in the log). Nodes that must hear it run in a container without
the bus (`container --no-bus`) or in processes of their own. A name remapped away from the
contract goes through DDS as before.
"""
import collections
import threading
import time

from exo_rmrctc.ros.rclpy_private import RCLError

__all__ = ['LocalBus', 'LocalSubscription', 'BusPublisher', 'current', 'install', 'uninstall']

_CURRENT = None
# s: how often a bus publisher asks DDS whether a subscriber outside the process is matched
COUNT_EVERY_S = 0.01


def current():
    """The bus of this process's container, or None (a node run on its own)."""
    return _CURRENT


def install(topics):
    """Make a bus for `topics` (contract names the container's nodes publish) current."""
    global _CURRENT
    _CURRENT = LocalBus(topics)
    return _CURRENT


def uninstall():
    global _CURRENT
    _CURRENT = None


class LocalSubscription:
    """One subscriber's queue of (bytes, message info), at most `depth` deep (keep last, as
    the topic's QoS): take() returns the oldest, or None. `wake()`, if given, is called after
    each delivery (an input thread's guard condition); a consumer that polls needs none.

    keep(received ns) -> bool, if given, thins the topic at delivery, in the publisher's
    thread: a message it refuses is never queued, and the next one queued says in its
    info's 'skipped' how many were passed over before it (what a consumer that wants a
    fraction of a 1 kHz topic, the live view, then costs: a call per message, no queueing,
    no take, no wake-up)."""

    def __init__(self, bus, topic, depth, wake=None, graph_entry=None, keep=None):
        self.bus = bus
        self.graph_entry = graph_entry
        self.topic = topic
        self.queue = collections.deque(maxlen=depth)
        self.wake = wake
        self.keep = keep
        self.skipped = 0

    def take(self):
        try:
            return self.queue.popleft()
        except IndexError:
            return None

    def destroy(self):
        self.bus.unsubscribe(self)
        self.queue.clear()
        if self.graph_entry is not None:
            self.graph_entry.destroy()


class LocalBus:
    """Routes of the container's bus topics: publishers count, subscribers queue.

    deliver() runs in the publisher's thread; deques are safe for one appending and one
    popping thread, so no lock is taken on the 1 kHz path.
    """

    def __init__(self, topics):
        self.topics = frozenset(topics)
        self.subscriptions = {t: [] for t in self.topics}
        self.publishers = collections.Counter()
        self.unheard = set()          # bus topics with a publisher outside the process
        self._lock = threading.Lock()  # creation only

    def serves(self, topic):
        """Whether a publisher or subscriber on this resolved name uses the bus."""
        return topic in self.topics

    def subscribe(self, topic, depth, wake=None, graph_entry=None, keep=None):
        sub = LocalSubscription(self, topic, depth, wake, graph_entry, keep)
        with self._lock:
            self.subscriptions[topic] = self.subscriptions[topic] + [sub]
        return sub

    def unsubscribe(self, sub):
        with self._lock:
            self.subscriptions[sub.topic] = [s for s in self.subscriptions[sub.topic]
                                             if s is not sub]

    def add_publisher(self, topic):
        with self._lock:
            self.publishers[topic] += 1

    def deliver(self, topic, data, sequence):
        now = time.time_ns()
        info = {'source_timestamp': now, 'received_timestamp': now,
                'publication_sequence_number': sequence}
        for sub in self.subscriptions[topic]:
            if sub.keep is None:
                sub.queue.append((data, info))
            elif not sub.keep(now):
                sub.skipped += 1
                continue
            else:
                sub.queue.append((data, {**info, 'skipped': sub.skipped}))
                sub.skipped = 0
            if sub.wake is not None:
                sub.wake()

    def check_outside(self, count_publishers):
        """Topics newly found with a publisher outside the process: count_publishers(topic)
        is the graph's count, which includes this container's own publishers."""
        found = [t for t in sorted(self.topics)
                 if t not in self.unheard and self.subscriptions[t]
                 and count_publishers(t) > self.publishers[t]]
        self.unheard.update(found)
        return found


class BusPublisher:
    """A node's publisher of serialized messages on a contract topic: on the bus, when the
    container serves its resolved name, and on DDS whenever a subscriber outside the
    process (or any subscriber, without a bus) is matched."""

    def __init__(self, node, msg_type, topic, qos):
        from rclpy.event_handler import PublisherEventCallbacks
        from rclpy.qos import QoSPolicyKind
        bus = current()
        self.topic = node.resolve_topic_name(topic)
        self.context = node.context
        self.bus = bus if bus is not None and bus.serves(self.topic) else None
        self.sequence = 0
        events = None
        if self.bus is not None:
            self.bus.add_publisher(self.topic)

            def incompatible(info):
                # the container's graph entries do not match by design (durability)
                if info.last_policy_kind != QoSPolicyKind.DURABILITY:
                    node.get_logger().warning(
                        f'{self.topic}: a subscriber requests QoS this publisher does not '
                        f'offer (policy {info.last_policy_kind.name}); it receives nothing')

            events = PublisherEventCallbacks(incompatible_qos=incompatible)
        self.outside = 0               # DDS subscribers matched (the graph entries never are)
        self._counted = -float('inf')  # monotonic s of the last count
        self.dds = node.create_publisher(msg_type, topic, qos, event_callbacks=events)

    def publish(self, data):
        if self.bus is None:
            self._publish_dds(data)
            return
        self.sequence += 1
        self.bus.deliver(self.topic, data, self.sequence)
        # DDS is asked who is matched at most every COUNT_EVERY_S, from this thread: on
        # every publish it would cost more than the bus's delivery, and a matched event
        # would come through the executor, late enough for a lockstep chain's first state
        # to miss a subscriber that DDS had already matched
        now = time.monotonic()
        if now - self._counted >= COUNT_EVERY_S:
            self._counted = now
            try:
                self.outside = self.dds.get_subscription_count()
            except RCLError as exc:
                self._shut_down(exc)
        if self.outside:
            self._publish_dds(data)

    def _publish_dds(self, data):
        try:
            self.dds.publish(data)
        except RCLError as exc:
            self._shut_down(exc)

    def _shut_down(self, exc):
        # At a shutdown (SIGINT) the context goes first, while the loops still run until
        # their nodes close: their last messages still go on the bus (the recorder takes
        # them), but DDS has nobody left to tell, and each publish would raise.
        if self.context.ok():
            raise exc
        self.outside = 0
