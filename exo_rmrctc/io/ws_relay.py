"""The live view's port, open to both names of the Foxglove WebSocket protocol.

Foxglove's viewers speak one protocol (foxglove/ws-protocol's docs/spec.md, which
foxglove-sdk's protocol types cite) under two WebSocket subprotocol names: `foxglove.sdk.v1`,
the only one the foxglove-sdk server accepts, and `foxglove.websocket.v1`, the one Lichtblick
asks for (its client is foxglove/ws-protocol's FoxgloveClient,
typescript/ws-protocol/src/FoxgloveClient.ts, SUPPORTED_SUBPROTOCOL). foxglove-sdk has no
option for another name: its handshake (foxglove/foxglove-sdk,
rust/foxglove/src/websocket/handshake.rs, do_handshake) answers `foxglove.sdk.v1` when the
client offers it and HTTP 400 otherwise, in every release on PyPI (0.5.0 to 0.30.3; before
0.5.0 it answered other clients without a subprotocol, which FoxgloveClient refuses too).

So the SDK's server listens on an ephemeral loopback port and this relay owns the viewers'
port: it passes every connection through byte for byte, and in the handshake alone it
rewrites the one header that differs. A client that offers `foxglove.websocket.v1` and not
`foxglove.sdk.v1` has its Sec-WebSocket-Protocol request header replaced by
`foxglove.sdk.v1`, and the server's 101 answer by `foxglove.websocket.v1`, the name that
client offered (RFC 6455 4.1: a client fails a connection whose server picked a subprotocol
it did not offer, and FoxgloveClient throws on any other). Nothing else of the WebSocket
depends on the name (Sec-WebSocket-Accept comes from the key only), and every other request,
a bad one too, reaches the SDK's handshake as sent and is answered by it.

A viewer that does not read still holds up only its own connection: each direction is one
blocking send at a time, so the SDK's writes to it stop once the sockets' buffers are full,
and the SDK's outbox drops its oldest messages as it does without the relay.
"""
import socket
import threading

__all__ = ['SubprotocolRelay', 'SDK_SUBPROTOCOL', 'LEGACY_SUBPROTOCOL', 'SUBPROTOCOLS',
           'rewrite_request', 'rewrite_response']

SDK_SUBPROTOCOL = 'foxglove.sdk.v1'
LEGACY_SUBPROTOCOL = 'foxglove.websocket.v1'
SUBPROTOCOLS = (SDK_SUBPROTOCOL, LEGACY_SUBPROTOCOL)
HEADER = 'sec-websocket-protocol'
MAX_HEAD = 16384                # bytes: a WebSocket client's request head is a few hundred
HANDSHAKE_S = 10.0              # s: the longest a client may take to send its request
CHUNK = 65536


def _split(head):
    """The lines of an HTTP head (bytes up to and including its blank line)."""
    return head.decode('latin-1').split('\r\n')[:-2]


def _join(lines):
    return ('\r\n'.join(lines) + '\r\n\r\n').encode('latin-1')


def _offered(lines):
    """The subprotocols a request's Sec-WebSocket-Protocol headers offer (one or several
    headers, comma-separated values)."""
    out = []
    for line in lines[1:]:
        name, _, value = line.partition(':')
        if name.strip().lower() == HEADER:
            out += [v.strip() for v in value.split(',') if v.strip()]
    return out


def rewrite_request(head):
    """(the request head the SDK's handshake is to see, whether the client asked for the
    legacy name only). head: bytes up to and including the blank line."""
    lines = _split(head)
    offered = _offered(lines)
    if SDK_SUBPROTOCOL in offered or LEGACY_SUBPROTOCOL not in offered:
        return head, False
    kept = [lines[0]] + [line for line in lines[1:]
                         if line.partition(':')[0].strip().lower() != HEADER]
    return _join(kept + [f'Sec-WebSocket-Protocol: {SDK_SUBPROTOCOL}']), True


def rewrite_response(head):
    """The SDK's answer to a legacy client: its subprotocol renamed to the one the client
    offered (any other answer, a 400 say, unchanged)."""
    lines = _split(head)
    if lines[0].split()[1:2] != ['101']:
        return head
    return _join([lines[0]] + [
        f'Sec-WebSocket-Protocol: {LEGACY_SUBPROTOCOL}'
        if line.partition(':')[0].strip().lower() == HEADER else line for line in lines[1:]])


def _read_head(sock):
    """(the HTTP head up to its blank line, the bytes read after it), or (None, b'') if the
    peer closed, sent more than MAX_HEAD or timed out first."""
    data = b''
    while b'\r\n\r\n' not in data:
        if len(data) > MAX_HEAD:
            return None, b''
        try:
            chunk = sock.recv(CHUNK)
        except OSError:
            return None, b''
        if not chunk:
            return None, b''
        data += chunk
    end = data.index(b'\r\n\r\n') + 4
    return data[:end], data[end:]


def _pump(src, dst):
    """src's bytes to dst until src ends (then dst's sending side is shut, as src's was) or
    either fails."""
    try:
        while True:
            data = src.recv(CHUNK)
            if not data:
                dst.shutdown(socket.SHUT_WR)
                return
            dst.sendall(data)
    except OSError:
        return


class SubprotocolRelay:
    """Listens on host:port (port 0: any free one; `port` tells which) and relays each
    connection to the WebSocket server on 127.0.0.1:upstream_port (see the module's
    docstring). close() stops listening and cuts every connection."""

    def __init__(self, upstream_port, host='127.0.0.1', port=0):
        self.upstream_port = int(upstream_port)
        self.listener = socket.create_server((host, port))
        self.port = self.listener.getsockname()[1]
        self.lock = threading.Lock()
        self.sockets = set()
        self.closed = False
        self.thread = threading.Thread(target=self._accept, name='live view relay',
                                       daemon=True)
        self.thread.start()

    def _accept(self):
        while True:
            try:
                client, _address = self.listener.accept()
            except OSError:             # closed
                return
            threading.Thread(target=self._serve, args=(client,), name='live view relay client',
                             daemon=True).start()

    def _held(self, *socks):
        """Hold the sockets for close(); False (and closed) if the relay closed already."""
        with self.lock:
            if not self.closed:
                self.sockets.update(socks)
                return True
        for s in socks:
            s.close()
        return False

    def _serve(self, client):
        upstream = None
        try:
            if not self._held(client):
                return
            client.settimeout(HANDSHAKE_S)
            head, rest = _read_head(client)
            if head is None:
                return
            head, legacy = rewrite_request(head)
            upstream = socket.create_connection(('127.0.0.1', self.upstream_port),
                                                timeout=HANDSHAKE_S)
            if not self._held(upstream):
                return
            upstream.sendall(head + rest)
            answer, rest = _read_head(upstream)
            if answer is None:
                return
            if legacy:
                answer = rewrite_response(answer)
            client.sendall(answer + rest)
            client.settimeout(None)
            upstream.settimeout(None)
            back = threading.Thread(target=_pump, args=(upstream, client),
                                    name='live view relay out', daemon=True)
            back.start()
            _pump(client, upstream)
            back.join()
        except OSError:
            return
        finally:
            with self.lock:
                for s in (client, upstream):
                    if s is not None:
                        self.sockets.discard(s)
                        s.close()

    def close(self):
        """Stop listening and end every connection (a blocked send included)."""
        with self.lock:
            if self.closed:
                return
            self.closed = True
            held = list(self.sockets)
        for s in [self.listener] + held:
            try:
                s.shutdown(socket.SHUT_RDWR)
            except OSError:
                pass
        self.listener.close()
        self.thread.join(1.0)
