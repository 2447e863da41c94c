"""model_node: loop 1 of RMRCTC, the reference model (core.controllers.ReferenceModel).

Ticks on the model grid (model_rate_ratio base periods, 100 Hz by default) as reference
stamps pass it, and publishes each tick's state, held acceleration and tau_M on
/exo/model_state. A tick uses the latest reference, moved to the tick time with its own
velocity and acceleration; ticks missed in real time are stepped in turn, so the model's time
never slips.

Safety (docs/safety.md): a reference is dropped (counted per reason) unless it has the right
length, is finite, in range and newer than the last; positions outside the ranges of motion
are clamped to them (counted). In real time, with no valid reference for
reference_timeout_s the model holds its last position at rest, on its own clock, until
references return.
"""
import time

import numpy as np
from rclpy.node import Node
from std_msgs.msg import Float64MultiArray

from exo_rmrctc.core import safety
from exo_rmrctc.core.controllers import ReferenceModel
from exo_rmrctc.core.kinematics import position_limits
from exo_rmrctc.core.simulator import build_setup
from exo_rmrctc.io.topics import MODEL_FIELDS
from exo_rmrctc.nodes.common import config_for
from exo_rmrctc.nodes.common import declare_parameters
from exo_rmrctc.nodes.common import Diagnostics
from exo_rmrctc.nodes.common import gain_callbacks
from exo_rmrctc.nodes.common import labelled_array
from exo_rmrctc.nodes.common import now_ns
from exo_rmrctc.nodes.common import QOS
from exo_rmrctc.nodes.common import run_node
from exo_rmrctc.nodes.common import set_realtime_priority
from exo_rmrctc.nodes.common import WarningThrottle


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
        self.rejects = safety.Rejects()
        self.warn = WarningThrottle(self)
        self.lower, self.upper = position_limits()
        self.clamped = 0
        self.last_stamp = None
        self.holding = None          # the position held while the reference is stale
        self.hold_episodes = 0
        self.received = None
        self.pub = self.create_publisher(Float64MultiArray, '/exo/model_state', QOS)
        self.create_subscription(Float64MultiArray, '/exo/reference', self.on_reference, QOS)
        gain_callbacks(self, 'model_node', ('kp', 'kv'), self.set_gains)
        if not p['lockstep']:
            self.create_timer(self.period_ns * 1e-9, self.watch_reference)
        # Loop 1 feeds the 1 kHz loop: at normal priority, next to the two SCHED_FIFO loops on
        # two cores, its ticks reached the joint controller 30-45 ms late (median).
        self.scheduling = set_realtime_priority(
            max(0, p['realtime_priority'] - 5) if p['realtime_priority'] else 0, all_threads=True)
        Diagnostics(self, self.diagnostics)

    def set_gains(self, updates):
        for name, value in updates.items():
            setattr(self.model, name, np.asarray(value, dtype=float))

    def on_reference(self, msg):
        data = np.asarray(msg.data, dtype=float)
        reason = safety.check_array(data, 3 * self.n, 1e6, stamped=True)
        if reason is None and self.last_stamp is not None and data[0] <= self.last_stamp:
            reason = 'stamp_backwards'
        if reason is not None:
            self.rejects.add(reason)
            self.warn.warning(reason, f'reference rejected: {reason}')
            return
        self.last_stamp = data[0]
        self.received = time.monotonic()
        if self.holding is not None:
            self.get_logger().info('reference back: following it')
            self.holding = None
        stamp_ns = int(round(data[0] * 1e9))
        ref = [data[1 + i * self.n:1 + (i + 1) * self.n] for i in range(3)]
        outside = (ref[0] < self.lower - 1e-9) | (ref[0] > self.upper + 1e-9)
        if np.any(outside):
            self.clamped += 1
            self.warn.warning('clamped', 'reference outside the range of motion: clamped')
            ref = [np.where(outside, np.clip(ref[0], self.lower, self.upper), ref[0]),
                   np.where(outside, 0.0, ref[1]), np.where(outside, 0.0, ref[2])]
        self.advance(ref, stamp_ns)

    def watch_reference(self):
        """Real time: a stale reference means holding the model's position at rest."""
        if self.next_tick_ns is None or time.monotonic() - self.received < \
                self.params['reference_timeout_s']:
            return
        if self.holding is None:
            self.holding = self.model.q.copy()
            self.hold_episodes += 1
            self.get_logger().warning('reference stale: holding the model at rest')
        zero = np.zeros(self.n)
        self.advance([self.holding, zero, zero], now_ns(self))

    def advance(self, ref, stamp_ns):
        """Step the model over every tick up to stamp_ns with the reference ref at stamp_ns."""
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
        mode = 'running' if self.ticks else 'waiting for the reference'
        return {'mode': 'HOLDING (reference stale)' if self.holding is not None else mode,
                'ticks': self.ticks, 'hold_episodes': self.hold_episodes,
                'clamped_references': self.clamped, 'rejected_messages': self.rejects.total,
                'scheduling': self.scheduling,
                **self.rejects.summary('reference'),
                'reference_age_ms': 'never' if self.received is None else
                1e3 * (time.monotonic() - self.received),
                'model_period_ms': self.period_ns * 1e-6,
                'include_coriolis': self.params['include_coriolis']}


def main(args=None):
    return run_node(ModelNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
