"""A Foxglove WebSocket server as a sink of ROS 2 messages: the live view of the graph (the
live_view node) and the playback of bags (`exo-rmrctc view`).

It takes what a bag takes (topics with their ROS 2 type, CDR bytes with their log time) and
serves it with the foxglove-sdk's server, as foxglove_bridge would: each topic a channel in
the `cdr` encoding with its `ros2msg` schema text, the same texts the bags carry
(io/mcap_ros2.py), so that Foxglove decodes the live view exactly as it decodes the bag.

What it costs the graph is bounded by design: write() never blocks (the SDK queues each
message for each client and returns), a per-topic throttle (rate_hz: at most that many
messages a second on each topic, the rest counted and dropped as they are delivered), and the
SDK's outbox of message_backlog_size messages per client, whose oldest message it drops when
a client does not read (a stuck viewer); the SDK says so once per episode, and those
episodes are counted (outbox_full). Binds to 127.0.0.1 unless told (docs/viewing.md).

Viewers connect to the port of a relay (io/ws_relay.py) in front of the SDK's server, which
listens on loopback only: the relay lets in both names of the protocol, the SDK's
`foxglove.sdk.v1` and `foxglove.websocket.v1`, Lichtblick's, where the SDK's handshake
takes the first alone.
"""
import logging
import threading

from exo_rmrctc.io.mcap_ros2 import message_definition
from exo_rmrctc.io.topics import LATCHED
from exo_rmrctc.io.ws_relay import SubprotocolRelay
from exo_rmrctc.io.ws_relay import SUBPROTOCOLS

__all__ = ['LiveSink', 'SUBPROTOCOLS', 'DEFAULT_PORT', 'BACKLOG']

DEFAULT_PORT = 8765
# messages queued per client before the SDK drops the oldest: 2 s of the throttled 1 kHz
# topics at the default rate (a viewer that pauses that long catches up, one stuck longer
# costs a bounded buffer)
BACKLOG = 2048
CLOSE_S = 1.0           # s: the longest a close waits for the viewers to let go
_OUTBOX_LOGGER = 'foxglove.websocket.connected_client.send_lossy'


class _OutboxFull(logging.Handler):
    """Counts the SDK's 'outbox for client ... full' reports (one per episode of drops)."""

    def __init__(self):
        super().__init__(logging.INFO)
        self.count = 0

    def emit(self, record):
        if 'full' in record.getMessage():
            self.count += 1


class _Clients:
    """The server's listener: which clients are subscribed to what; subscribed(topic) is
    called at each new subscription."""

    def __init__(self, subscribed):
        self.lock = threading.Lock()
        self.subscriptions = {}        # client id -> set of channel ids
        self.connections = 0
        self._subscribed = subscribed

    def on_subscribe(self, client, channel):
        with self.lock:
            if client.id not in self.subscriptions:
                self.connections += 1
            self.subscriptions.setdefault(client.id, set()).add(channel.id)
        self._subscribed(channel.topic)

    def on_unsubscribe(self, client, channel):
        with self.lock:
            self.subscriptions.get(client.id, set()).discard(channel.id)

    @property
    def subscribed(self):
        with self.lock:
            return sum(1 for chans in self.subscriptions.values() if chans)


class LiveSink:
    """A foxglove-sdk WebSocket server that takes messages as a bag writer does.

    host, port : where to listen (port 0: any free one; `port` tells which); rate_hz : the
    per-topic throttle on log time (0: none); name : the server's name for the viewer;
    playback : True for a bag's playback (the server then broadcasts the time)."""

    def __init__(self, host='127.0.0.1', port=DEFAULT_PORT, rate_hz=0.0, name='exo_rmrctc',
                 backlog=BACKLOG, playback=False):
        import foxglove
        from foxglove.websocket import Capability
        self.context = foxglove.Context()
        self.clients = _Clients(self._replay_latched)
        self.outbox = _OutboxFull()
        lossy = logging.getLogger(_OUTBOX_LOGGER)
        lossy.setLevel(logging.INFO)
        lossy.propagate = False            # counted here, reported in /diagnostics
        lossy.addHandler(self.outbox)
        # the SDK hands its log records to Python's logging from here on (once per process);
        # of its own only warnings and errors reach the process's output
        logging.getLogger('foxglove').setLevel(logging.WARNING)
        foxglove.set_log_level('INFO')
        self.server = foxglove.start_server(
            name=name, host='127.0.0.1', port=0, context=self.context,
            server_listener=self.clients, message_backlog_size=backlog,
            capabilities=[Capability.Time] if playback else [])
        try:
            self.relay = SubprotocolRelay(self.server.port, host=host, port=port)
        except OSError:                    # the port is taken, or the host is not this one's
            self.server.stop()
            lossy.removeHandler(self.outbox)
            raise
        self.port = self.relay.port
        self.min_gap_ns = int(1e9 / rate_hz) if rate_hz > 0 else 0
        self._channels = {}
        self._last_ns = {}
        self._types = {}
        self.sent = {}
        self.throttled = {}
        # the last message of each latched topic (the URDF, /tf_static, the e-stop), sent
        # again to a viewer that subscribes later, as a transient-local publisher would: the
        # 3D panel needs the URDF whenever the viewer connects
        self._latched = {}
        self.closed = False

    def add_topic(self, topic, type_name, qos=None):
        """A channel for the topic (idempotent); qos is the bags' and not served."""
        from foxglove import Channel
        from foxglove import Schema
        if topic in self._channels:
            return
        schema = Schema(name=type_name, encoding='ros2msg',
                        data=message_definition(type_name).encode('utf-8'))
        self._channels[topic] = Channel(topic, schema=schema, message_encoding='cdr',
                                        context=self.context)
        self._types[topic] = type_name
        self.sent[topic] = 0
        self.throttled[topic] = 0

    def passes(self, topic, t_ns):
        """The throttle: whether a message on topic at t_ns (ns, the caller's clock) is sent,
        at most rate_hz a second on each topic; one that is not is counted. The caller
        asks as early as it can (the live view, as the bus delivers a message: what does not
        pass is never queued for it), and write()s only what passes. Latched topics always
        pass. Called from the publishers' threads, one topic each."""
        if topic in LATCHED or not self.min_gap_ns:
            return True
        last = self._last_ns.get(topic)
        if last is not None and 0 <= t_ns - last < self.min_gap_ns:
            self.throttled[topic] = self.throttled.get(topic, 0) + 1
            return False
        self._last_ns[topic] = t_ns
        return True

    def write(self, topic, data, log_time_ns, publish_time_ns=None):
        """One message (CDR bytes) with its log time, to every viewer subscribed to topic
        (never blocks: the server queues it per viewer)."""
        if self.closed:
            return
        if topic in LATCHED:
            self._latched[topic] = (bytes(data), int(log_time_ns))
        self.sent[topic] += 1
        self._channels[topic].log(bytes(data), log_time=int(log_time_ns))

    def _replay_latched(self, topic):
        """A viewer subscribed to topic: a latched topic's last message again (every viewer
        of it receives it once more, which a latched topic's meaning allows)."""
        held = self._latched.get(topic)
        if held is not None and not self.closed:
            self._channels[topic].log(held[0], log_time=held[1])

    def broadcast_time(self, t_ns):
        self.server.broadcast_time(int(t_ns))

    def add_metadata(self, name, values):
        """(A bag's metadata record: nothing to serve.)"""

    @property
    def topics(self):
        return dict(self._types)

    def summary(self):
        """What it served: clients, messages sent and throttled, and the SDK's reports of a
        full client outbox (a viewer that does not keep up: its oldest messages dropped)."""
        return {'viewer_port': self.port, 'viewers_subscribed': self.clients.subscribed,
                'viewer_connections': self.clients.connections,
                'messages_sent': sum(self.sent.values()),
                'messages_throttled': sum(self.throttled.values()),
                'viewer_outbox_full': self.outbox.count}

    def close(self, timeout_s=CLOSE_S):
        """Stop serving. The server's stop waits for each client's close handshake, which a
        stuck viewer never completes (the stop then waits until the SDK gives up on it, longer
        than a node may take to close): it is given timeout_s, in a thread of its own, so
        that a node closes in time whatever its viewers do; then the relay cuts what is
        left."""
        if not self.closed:
            self.closed = True
            stopping = threading.Thread(target=self.server.stop, name='live view stop',
                                        daemon=True)
            stopping.start()
            stopping.join(timeout_s)
            self.relay.close()
            logging.getLogger(_OUTBOX_LOGGER).removeHandler(self.outbox)


def bag_messages(path):
    """(topics {topic: type}, messages [(log ns, topic, data)] in log-time order) of a bag of
    this package, for playback."""
    from exo_rmrctc.io.mcap_ros2 import read_messages
    types, messages = {}, []
    for topic, type_name, log_ns, _pub_ns, data in read_messages(path):
        types.setdefault(topic, type_name)
        messages.append((int(log_ns), topic, bytes(data)))
    messages.sort(key=lambda m: m[0])
    if not messages:
        raise ValueError(f'BAG must hold messages ({path}: none)')
    return types, messages


def play(sink, messages, rate=1.0, loop=False, stop=None, clock=None, sleep=None):
    """Serve messages [(log ns, topic, data)] through sink at `rate` times their recorded
    pace, each with its recorded log time, the server's time broadcast with it (Foxglove's
    timeline follows it); again from the start with loop, until stop (a threading.Event) is
    set. Returns the number of messages served (those the sink's throttle passed)."""
    import time
    clock = clock or time.monotonic
    sleep = sleep or time.sleep
    served = 0
    first = messages[0][0]
    while stop is None or not stop.is_set():
        start = clock()
        for log_ns, topic, data in messages:
            due = start + (log_ns - first) * 1e-9 / rate
            wait = due - clock()
            if wait > 0:
                if stop is None:
                    sleep(wait)
                elif stop.wait(wait):
                    return served
            sink.broadcast_time(log_ns)
            if sink.passes(topic, log_ns):
                sink.write(topic, data, log_ns)
                served += 1
        if not loop:
            break
    return served
