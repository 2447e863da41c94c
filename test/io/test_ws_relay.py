"""The live view's port takes both names of the Foxglove WebSocket protocol (io/ws_relay.py in
front of foxglove-sdk's server, io/live.py): the handshake rewritten for a client that offers
only `foxglove.websocket.v1`, everything else as foxglove-sdk's handshake answers it
(rust/foxglove/src/websocket/handshake.rs: its subprotocol when offered, HTTP 400 otherwise),
and the bytes after the handshake passed through unchanged."""
import json
import socket
import struct
import time

import pytest

from exo_rmrctc.io.live import LiveSink
from exo_rmrctc.io.topics import ROBOT_DESCRIPTION
from exo_rmrctc.io.ws_relay import LEGACY_SUBPROTOCOL
from exo_rmrctc.io.ws_relay import rewrite_request
from exo_rmrctc.io.ws_relay import rewrite_response
from exo_rmrctc.io.ws_relay import SDK_SUBPROTOCOL

REQUEST = ('GET / HTTP/1.1\r\nHost: 127.0.0.1:8765\r\nUpgrade: websocket\r\n'
           'Connection: Upgrade\r\nSec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\n'
           'Sec-WebSocket-Version: 13\r\n{protocols}\r\n')
ANSWER = ('HTTP/1.1 {status}\r\nconnection: Upgrade\r\nupgrade: websocket\r\n'
          'sec-websocket-protocol: foxglove.sdk.v1\r\n'
          'sec-websocket-accept: s3pPLMBiTxaQ9kYGzzhZRbK+xOo=\r\n\r\n')


def _request(*lines):
    return REQUEST.format(protocols=''.join(f'{line}\r\n' for line in lines)).encode()


def test_a_client_offering_the_legacy_name_alone_has_the_sdks_asked_for():
    head, legacy = rewrite_request(_request('Sec-WebSocket-Protocol: foxglove.websocket.v1'))
    assert legacy
    assert head == _request(f'Sec-WebSocket-Protocol: {SDK_SUBPROTOCOL}')
    # several headers and values, in any case: one header, the SDK's name
    head, legacy = rewrite_request(_request('sec-websocket-protocol: other',
                                            'SEC-WEBSOCKET-PROTOCOL:foxglove.websocket.v1 , x'))
    assert legacy and head == _request(f'Sec-WebSocket-Protocol: {SDK_SUBPROTOCOL}')


def test_every_other_request_reaches_the_sdk_as_sent():
    for lines in ([], ['Sec-WebSocket-Protocol: foxglove.sdk.v1'],
                  ['Sec-WebSocket-Protocol: foxglove.websocket.v1, foxglove.sdk.v1'],
                  ['Sec-WebSocket-Protocol: foxglove.websocket.v2']):
        assert rewrite_request(_request(*lines)) == (_request(*lines), False)


def test_the_sdks_answer_names_what_the_legacy_client_offered():
    switched = ANSWER.format(status='101 Switching Protocols').encode()
    assert rewrite_response(switched) == switched.replace(
        b'sec-websocket-protocol: foxglove.sdk.v1', b'Sec-WebSocket-Protocol: '
        + LEGACY_SUBPROTOCOL.encode())
    refused = ANSWER.format(status='400 Bad Request').encode()
    assert rewrite_response(refused) == refused


@pytest.fixture
def sink():
    sink = LiveSink(port=0)
    sink.add_topic(ROBOT_DESCRIPTION, 'std_msgs/msg/String')
    yield sink
    sink.close()


def _connect(port, offer):
    from websockets.sync.client import connect
    return connect(f'ws://127.0.0.1:{port}', subprotocols=offer, open_timeout=5.0,
                   max_size=None)


@pytest.mark.parametrize('offer, chosen', [
    ([SDK_SUBPROTOCOL], SDK_SUBPROTOCOL),
    ([LEGACY_SUBPROTOCOL], LEGACY_SUBPROTOCOL),
    (['other', LEGACY_SUBPROTOCOL, SDK_SUBPROTOCOL], SDK_SUBPROTOCOL)])
def test_both_names_connect_and_are_served_byte_for_byte(sink, offer, chosen):
    payload = bytes(range(256)) * 4096             # 1 MiB: many reads and writes of the relay
    with _connect(sink.port, offer) as ws:
        assert ws.subprotocol == chosen
        info = json.loads(ws.recv(timeout=5.0))
        assert info['op'] == 'serverInfo' and info['name'] == 'exo_rmrctc'
        channels = json.loads(ws.recv(timeout=5.0))['channels']
        ws.send(json.dumps({'op': 'subscribe', 'subscriptions': [
            {'id': 7, 'channelId': channels[0]['id']}]}))
        time.sleep(0.3)                            # the subscription reaches the server
        sink.write(ROBOT_DESCRIPTION, payload, 123)
        message = ws.recv(timeout=5.0)
    assert message[0] == 1 and struct.unpack_from('<IQ', message, 1) == (7, 123)
    assert message[13:] == payload


@pytest.mark.parametrize('offer', [None, ['foxglove.websocket.v2']])
def test_a_client_offering_neither_name_is_refused_by_the_sdk(sink, offer):
    from websockets.exceptions import InvalidStatus
    with pytest.raises(InvalidStatus) as refused:
        _connect(sink.port, offer)
    assert refused.value.response.status_code == 400


def test_close_cuts_a_viewer_that_never_reads():
    sink = LiveSink(port=0)
    client = socket.create_connection(('127.0.0.1', sink.port))
    client.sendall(_request(f'Sec-WebSocket-Protocol: {LEGACY_SUBPROTOCOL}'))
    answer = client.recv(4096)
    assert answer.startswith(b'HTTP/1.1 101') and LEGACY_SUBPROTOCOL.encode() in answer
    start = time.monotonic()
    sink.close()
    assert time.monotonic() - start < 3.0
    client.settimeout(5.0)
    try:
        while client.recv(65536):                # what was sent, then the end
            pass
    except ConnectionResetError:                 # (or a reset: the relay's unread request)
        pass
    client.close()
    with pytest.raises(OSError):
        socket.create_connection(('127.0.0.1', sink.port), timeout=1.0)


def test_a_taken_port_is_refused_and_leaves_nothing_running():
    taken = socket.create_server(('127.0.0.1', 0))
    port = taken.getsockname()[1]
    with pytest.raises(OSError, match='in use'):
        LiveSink(port=port)
    taken.close()
    LiveSink(port=port).close()                # free again: nothing of the first held it
