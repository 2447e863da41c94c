"""A Foxglove WebSocket client for the tests (Python `websockets`, the SDK's subprotocol
foxglove.sdk.v1): it subscribes to every channel the server advertises, as Foxglove does with
every panel open, and keeps what arrives."""
import json
import socket
import struct
import threading
import time

SUBPROTOCOL = 'foxglove.sdk.v1'
MESSAGE_DATA, TIME = 1, 2


def free_port():
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


class Viewer:
    """Connects to ws://127.0.0.1:port (retrying until timeout); with read=False it
    subscribes and then never reads again (a stuck viewer)."""

    def __init__(self, port, read=True, timeout=30.0):
        from websockets.sync.client import connect
        deadline = time.monotonic() + timeout
        while True:
            try:
                self._connection = connect(f'ws://127.0.0.1:{port}', subprotocols=[SUBPROTOCOL],
                                           open_timeout=2.0, max_size=None)
                self.ws = self._connection.__enter__()
                break
            except OSError:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.2)
        self.channels = {}           # id -> advertised channel
        self.messages = {}           # topic -> [(log ns, payload)]
        self.times = []
        self.info = None
        self.lock = threading.Lock()
        self.read = read
        self.cpu_s = None
        self._stop = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self):
        try:
            self._read()
        finally:
            self.cpu_s = time.thread_time()      # what reading cost this viewer's thread

    def _read(self):
        while not self._stop.is_set():
            try:
                message = self.ws.recv(timeout=0.2)
            except TimeoutError:
                continue
            except Exception:        # noqa: BLE001 - closed
                return
            if isinstance(message, str):
                self._control(json.loads(message))
            elif message[0] == MESSAGE_DATA:
                sub, log_ns = struct.unpack_from('<IQ', message, 1)
                with self.lock:
                    topic = self.channels[sub]['topic']
                    self.messages.setdefault(topic, []).append((log_ns, bytes(message[13:])))
            elif message[0] == TIME:
                self.times.append(struct.unpack_from('<Q', message, 1)[0])

    def _control(self, op):
        if op['op'] == 'serverInfo':
            self.info = op
        elif op['op'] == 'advertise':
            with self.lock:
                for channel in op['channels']:
                    self.channels[channel['id']] = channel
            self.ws.send(json.dumps({'op': 'subscribe', 'subscriptions': [
                {'id': c['id'], 'channelId': c['id']} for c in op['channels']]}))
            if not self.read:
                self._stop.set()     # subscribed: from now on it reads nothing

    def wait_for(self, topics, timeout=30.0):
        """Until every topic is advertised (and subscribed)."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            with self.lock:
                if set(topics) <= {c['topic'] for c in self.channels.values()}:
                    time.sleep(0.3)          # the subscriptions reach the server
                    return
            time.sleep(0.05)
        raise TimeoutError(f'not advertised: {set(topics) - set(self.topics())}')

    def topics(self):
        with self.lock:
            return {c['topic']: c for c in self.channels.values()}

    def close(self):
        self._stop.set()
        self.thread.join(2.0)
        self._connection.__exit__(None, None, None)
