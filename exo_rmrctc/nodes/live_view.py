"""live_view: every topic of the contract, live, to Foxglove and Lichtblick (docs/viewing.md).

The recorder's node with a Foxglove WebSocket server (io/live.py: foxglove-sdk's server,
behind a relay that takes both subprotocols, the SDK's foxglove.sdk.v1 and Lichtblick's
foxglove.websocket.v1) where the recorder has its bag: the same topics, taken as CDR bytes
in batches off the 1 kHz path, the same /tf and /tf_static computed from /joint_states and
/robot_description with the URDF's kinematics (tf_rate_hz, from the states that pass the
throttle), the same schemas; each topic throttled to rate_hz as its messages are
delivered. In a container
(`exo-rmrctc run --live`) it takes the graph's topics from the container's bus, as the
recorder does. A viewer that does not keep up costs the graph nothing: the server drops its
oldest messages once its outbox is full, and the node reports the episodes
(viewer_outbox_full), the messages it throttled and its viewers in /diagnostics.
"""
from exo_rmrctc.core.safety.health import OK
from exo_rmrctc.core.safety.health import Status
from exo_rmrctc.core.safety.health import WARN
from exo_rmrctc.io import node_table
from exo_rmrctc.io.live import LiveSink
from exo_rmrctc.nodes.recorder import Recorder
from exo_rmrctc.ros.run import run_node


class LiveView(Recorder):
    SPEC = node_table.node('live_view')

    def open_sink(self, p):
        self._reported_full = 0
        return LiveSink(host=p['host'], port=p['port'], rate_hz=p['rate_hz'],
                        name='exo_rmrctc live view')

    def keep(self, topic):
        # the throttle as the message is delivered, on its receive time: a viewer wants at
        # most rate_hz a wall second (in lockstep too, where sim time runs faster), and what
        # it drops is never queued, taken, batched or sorted (in a container the publisher's
        # thread decides, and this node's thread wakes only for the rate_hz that pass); the counts
        # still tell the throttled messages (received) from lost ones
        return lambda received_ns: self.bag.passes(topic, received_ns)

    def sink_where(self):
        return f'ws://{self.params["host"]}:{self.bag.port}'

    def sink_values(self):
        return {'mode': 'serving' if not self.bag.closed else 'closed',
                'url': self.sink_where(), **self.bag.summary()}

    def status(self):
        full = self.bag.outbox.count
        since, self._reported_full = full - self._reported_full, full
        if since:
            return Status(WARN, f'a viewer fell behind: its oldest messages dropped '
                          f'({since} times since the last report)')
        return Status(OK, '')


def main(args=None):
    return run_node(LiveView, args)


if __name__ == '__main__':
    raise SystemExit(main())
