"""joint_controller: loop 2 of RMRCTC, the PID of Eq 54 (core.controllers.JointController).

Runs once per plant state (/joint_states, joints matched by name): the command goes out as
soon as the state is in, which keeps the state-to-command latency at one round trip. Uses the
latest /exo/model_state tick, evaluated at the state's stamp; in lockstep it waits for the
tick that the state's step needs, so the graph computes exactly what the offline simulator
does. Publishes /effort_controller/commands (N m, configured joint order).
"""
import time

import numpy as np
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from exo_rmrctc.core.controllers import JointController
from exo_rmrctc.core.controllers import ModelSample
from exo_rmrctc.core.simulator import build_setup
from exo_rmrctc.nodes.common import config_for
from exo_rmrctc.nodes.common import declare_parameters
from exo_rmrctc.nodes.common import Diagnostics
from exo_rmrctc.nodes.common import gain_callbacks
from exo_rmrctc.nodes.common import PeriodStats
from exo_rmrctc.nodes.common import QOS
from exo_rmrctc.nodes.common import run_node
from exo_rmrctc.nodes.common import set_realtime_priority


class JointControllerNode(Node):

    def __init__(self):
        super().__init__('joint_controller')
        p = self.params = declare_parameters(self, 'joint_controller')
        setup = build_setup(config_for('joint_controller', p))
        self.names = list(p['joints'])
        self.n = len(self.names)
        self.base_ns = int(round(p['base_period_s'] * 1e9))
        self.ratio = p['model_rate_ratio']
        self.controller = JointController(
            p['kp'], p['ki'], p['kv'], p['effort_limit'], p['base_period_s'],
            friction=setup.friction if p['friction_feedforward'] else None)
        self.sample = None
        self.sample_ns = None
        self.pending = None
        self.rejected = {'joint_states': 0, 'model_state': 0}
        self.received = {'joint_states': None, 'model_state': None}
        self.commands = 0
        self.stats = PeriodStats(p['base_period_s'])
        self.pub = self.create_publisher(Float64MultiArray, '/effort_controller/commands', QOS)
        self.create_subscription(JointState, '/joint_states', self.on_state, QOS)
        self.create_subscription(Float64MultiArray, '/exo/model_state', self.on_model, QOS)
        gain_callbacks(self, 'joint_controller', ('kp', 'ki', 'kv'),
                       lambda updates: self.controller.set_gains(**updates))
        # the executor thread is the control loop: it runs once per state
        self.scheduling = set_realtime_priority(p['realtime_priority'])
        if not self.scheduling.startswith('SCHED'):
            self.get_logger().warning(f'scheduling: {self.scheduling}')
        Diagnostics(self, self.diagnostics)

    def on_model(self, msg):
        data = np.asarray(msg.data, dtype=float)
        if data.shape != (1 + 4 * self.n,) or not np.all(np.isfinite(data)):
            self.rejected['model_state'] += 1
            self.get_logger().warning('model state rejected', throttle_duration_sec=1.0)
            return
        blocks = [data[1 + i * self.n:1 + (i + 1) * self.n].copy() for i in range(4)]
        self.sample = ModelSample(data[0], *blocks)
        self.received['model_state'] = time.monotonic()
        self.sample_ns = int(round(data[0] * 1e9))
        self.try_command()

    def on_state(self, msg):
        try:
            order = [list(msg.name).index(name) for name in self.names]
        except ValueError:
            order = None
        q = np.asarray(msg.position, dtype=float)
        qd = np.asarray(msg.velocity, dtype=float)
        if order is None or q.shape != (len(msg.name),) or qd.shape != q.shape \
                or not (np.all(np.isfinite(q)) and np.all(np.isfinite(qd))):
            self.rejected['joint_states'] += 1
            self.get_logger().warning('joint state rejected', throttle_duration_sec=1.0)
            return
        stamp_ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        self.received['joint_states'] = time.monotonic()
        self.pending = (stamp_ns, np.ascontiguousarray(q[order]),
                        np.ascontiguousarray(qd[order]))
        self.try_command()

    def try_command(self):
        if self.pending is None or self.sample is None:
            return
        stamp_ns, q, qd = self.pending
        if self.params['lockstep']:
            tick = (int(round(stamp_ns / self.base_ns)) // self.ratio) * self.ratio
            if self.sample_ns != tick * self.base_ns:
                return                      # the tick this step needs is still on its way
        self.pending = None
        tau = self.controller.step(stamp_ns * 1e-9, self.sample, q, qd)
        msg = Float64MultiArray()
        msg.data = tau.tolist()
        self.pub.publish(msg)
        self.commands += 1
        self.stats.record(stamp_ns * 1e-9, stamp_ns * 1e-9, stamp_ns * 1e-9)   # state periods

    def diagnostics(self):
        values = {'mode': 'running' if self.sample is not None else 'waiting for the model',
                  'commands': self.commands,
                  'rejected_joint_states': self.rejected['joint_states'],
                  'rejected_model_state': self.rejected['model_state'],
                  'scheduling': self.scheduling}
        for name, when in self.received.items():
            values[f'{name}_age_ms'] = 'never' if when is None else \
                1e3 * (time.monotonic() - when)
        summary = self.stats.summary()
        values.update({f'state_{k}': v for k, v in summary.items()
                       if k in ('rate_hz', 'period_p50_ms', 'period_p99_ms', 'period_max_ms')})
        return values


def main(args=None):
    return run_node(JointControllerNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
