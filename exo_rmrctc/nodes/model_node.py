"""model_node: loop 1 of RMRCTC, the reference model (core.controllers.ReferenceModel).

Ticks on the model grid (model_rate_ratio base periods, 100 Hz by default) as reference
stamps pass it, and publishes each tick's state, held acceleration and tau_M on
/exo/model_state. A tick uses the latest reference, moved to the tick time with its own
velocity and acceleration; ticks missed in real time are stepped in turn, so the model's time
never slips.
"""
import time

import numpy as np
from rclpy.node import Node
from std_msgs.msg import Float64MultiArray

from exo_rmrctc.core.controllers import ReferenceModel
from exo_rmrctc.core.simulator import build_setup
from exo_rmrctc.io.topics import MODEL_FIELDS
from exo_rmrctc.nodes.common import config_for
from exo_rmrctc.nodes.common import declare_parameters
from exo_rmrctc.nodes.common import Diagnostics
from exo_rmrctc.nodes.common import gain_callbacks
from exo_rmrctc.nodes.common import labelled_array
from exo_rmrctc.nodes.common import QOS
from exo_rmrctc.nodes.common import run_node


class ModelNode(Node):

    def __init__(self):
        super().__init__('model_node')
        p = self.params = declare_parameters(self, 'model_node')
        setup = build_setup(config_for('model_node', p))
        self.n = len(p['joints'])
        self.period_ns = int(round(p['base_period_s'] * p['model_rate_ratio'] * 1e9))
        self.model = ReferenceModel(setup.model, p['kp'], p['kv'], self.period_ns * 1e-9,
                                    include_coriolis=p['include_coriolis'])
        self.next_tick_ns = None
        self.ticks = 0
        self.rejected = 0
        self.received = None
        self.pub = self.create_publisher(Float64MultiArray, '/exo/model_state', QOS)
        self.create_subscription(Float64MultiArray, '/exo/reference', self.on_reference, QOS)
        gain_callbacks(self, 'model_node', ('kp', 'kv'), self.set_gains)
        Diagnostics(self, self.diagnostics)

    def set_gains(self, updates):
        for name, value in updates.items():
            setattr(self.model, name, np.asarray(value, dtype=float))

    def on_reference(self, msg):
        data = np.asarray(msg.data, dtype=float)
        if data.shape != (1 + 3 * self.n,) or not np.all(np.isfinite(data)):
            self.rejected += 1
            self.get_logger().warning('reference rejected', throttle_duration_sec=1.0)
            return
        self.received = time.monotonic()
        stamp_ns = int(round(data[0] * 1e9))
        ref = [data[1 + i * self.n:1 + (i + 1) * self.n] for i in range(3)]
        if self.next_tick_ns is None:
            # the first tick: the model grid point at or after the first reference
            self.next_tick_ns = -(-stamp_ns // self.period_ns) * self.period_ns
            self.model.reset(*self.at(ref, stamp_ns, self.next_tick_ns)[:2],
                             self.next_tick_ns * 1e-9)
        while stamp_ns >= self.next_tick_ns:
            sample = self.model.step(*self.at(ref, stamp_ns, self.next_tick_ns))
            self.pub.publish(labelled_array(self.next_tick_ns * 1e-9,
                                            [sample.q, sample.qd, sample.qdd, sample.tau],
                                            MODEL_FIELDS))
            self.next_tick_ns += self.period_ns
            self.ticks += 1

    @staticmethod
    def at(ref, stamp_ns, tick_ns):
        """The reference moved from its stamp to the tick time with its own acceleration
        (exact in lockstep, where the two coincide)."""
        q, qd, qdd = ref
        dt = (tick_ns - stamp_ns) * 1e-9
        return q + qd * dt + 0.5 * qdd * dt * dt, qd + qdd * dt, qdd

    def diagnostics(self):
        return {'mode': 'running' if self.ticks else 'waiting for the reference',
                'ticks': self.ticks, 'rejected_messages': self.rejected,
                'reference_age_ms': 'never' if self.received is None else
                1e3 * (time.monotonic() - self.received),
                'model_period_ms': self.period_ns * 1e-6,
                'include_coriolis': self.params['include_coriolis']}


def main(args=None):
    return run_node(ModelNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
