"""joint_controller: loop 2 of RMRCTC, the PID of Eq 54 (core.controllers.JointController).

Runs once per plant state (/joint_states, joints matched by name): the command goes out as
soon as the state is in, which keeps the state-to-command latency at one round trip. Uses the
latest /exo/model_state tick, evaluated at the state's stamp; in lockstep it waits for the
tick that the state's step needs, so the graph computes exactly what the offline simulator
does. Publishes /effort_controller/commands (N m, configured joint order).

Safety, on its own so that it holds with a real driver (docs/safety.md): every input is
checked (names, lengths, finite, in range, stamps forward and, in real time, not older than
max_state_age_s) and dropped with a count per reason. Safe mode, the torque -D qd, when the
model tick is older than model_timeout_s at the state's stamp, when valid states stopped
for state_timeout_s, or under the e-stop (/exo/estop, latched until ~/reset_estop). Control
resumes with the integral reset and the torque ramped from the safe torque over
resume_ramp_s.
"""
import time

import numpy as np
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from exo_rmrctc.core import safety
from exo_rmrctc.core.controllers import JointController
from exo_rmrctc.core.controllers import ModelSample
from exo_rmrctc.core.simulator import build_setup
from exo_rmrctc.nodes.common import config_for
from exo_rmrctc.nodes.common import declare_parameters
from exo_rmrctc.nodes.common import Diagnostics
from exo_rmrctc.nodes.common import estop_interface
from exo_rmrctc.nodes.common import gain_callbacks
from exo_rmrctc.nodes.common import now_ns
from exo_rmrctc.nodes.common import PeriodStats
from exo_rmrctc.nodes.common import QOS
from exo_rmrctc.nodes.common import run_node
from exo_rmrctc.nodes.common import set_realtime_priority
from exo_rmrctc.nodes.common import WarningThrottle
from exo_rmrctc.nodes.input_thread import InputThread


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
        # load the compiled kernel now, not inside the first real period (a restarted
        # controller's first commands otherwise came 50+ ms apart and tripped the plant's
        # command timeout on and off)
        zero = np.zeros(self.n)
        self.controller.step(0.0, ModelSample(0.0, zero, zero, zero, zero), zero, zero)
        self.controller.reset()
        self.sample = None
        self.sample_ns = None
        self.pending = None
        self.last_state_ns = None
        self.rejects = {'joint_states': safety.Rejects(), 'model_state': safety.Rejects()}
        self.warn = WarningThrottle(self)
        self.model_bound = 10.0 * max(float(np.max(p['effort_limit'])), safety.MAX_POSITION,
                                      safety.MAX_VELOCITY)
        self.estop = safety.EStop()
        # in real time it may start next to a moving leg (a restart): its first commands ramp
        self.supervisor = safety.Supervisor(p['safe_damping'], p['effort_limit'],
                                            p['resume_ramp_s'], self.controller.reset,
                                            mode='running' if p['lockstep'] else 'safe')
        self.received = {'joint_states': None, 'model_state': None}
        self.commands = 0
        self.stats = PeriodStats(p['base_period_s'])
        self.pub = self.create_publisher(Float64MultiArray, '/effort_controller/commands', QOS)
        # states and model ticks: the control loop runs in this thread, once per state
        self.inputs = InputThread(self, p['realtime_priority'])
        self.inputs.add(JointState, '/joint_states', self.on_state, QOS)
        self.inputs.add(Float64MultiArray, '/exo/model_state', self.on_model, QOS)
        gain_callbacks(self, 'joint_controller', ('kp', 'ki', 'kv'),
                       lambda updates: self.controller.set_gains(**updates))
        estop_interface(self, self.estop)
        # the executor thread (gains, e-stop, diagnostics) and the middleware's threads too
        self.scheduling = set_realtime_priority(p['realtime_priority'], all_threads=True)
        if not self.scheduling.startswith('SCHED'):
            self.get_logger().warning(f'scheduling: {self.scheduling}')
        Diagnostics(self, self.diagnostics)
        self.inputs.start()

    def _reject(self, topic, reason):
        self.rejects[topic].add(reason)
        self.warn.warning((topic, reason), f'{topic} rejected: {reason}')

    def on_model(self, msg):
        data = np.asarray(msg.data, dtype=float)
        reason = safety.check_array(data, 4 * self.n, self.model_bound, stamped=True)
        if reason is None and self.sample is not None and data[0] <= self.sample.t:
            reason = 'stamp_backwards'
        if reason is not None:
            return self._reject('model_state', reason)
        blocks = [data[1 + i * self.n:1 + (i + 1) * self.n].copy() for i in range(4)]
        self.sample = ModelSample(data[0], *blocks)
        self.received['model_state'] = time.monotonic()
        self.sample_ns = int(round(data[0] * 1e9))
        self.try_command()

    def on_state(self, msg):
        stamp_ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        realtime = not self.params['lockstep']
        reason, order = safety.check_state(
            self.names, msg.name, msg.position, msg.velocity, stamp_ns, self.last_state_ns,
            now_ns(self), int(self.params['max_state_age_s'] * 1e9) if realtime else 0)
        if reason is not None:
            return self._reject('joint_states', reason)
        q = np.asarray(msg.position, dtype=float)[order]
        qd = np.asarray(msg.velocity, dtype=float)[order]
        gap = None if self.last_state_ns is None else (stamp_ns - self.last_state_ns) * 1e-9
        self.last_state_ns = stamp_ns
        if realtime and gap is not None and gap > self.params['state_timeout_s']:
            # states stopped for a while: hold the safe torque for this one, ramp back after
            self.supervisor.command(stamp_ns * 1e-9, False, self.estop.engaged, None, qd)
        self.received['joint_states'] = time.monotonic()
        self.pending = (stamp_ns, np.ascontiguousarray(q), np.ascontiguousarray(qd))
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
        t = stamp_ns * 1e-9
        fresh = t - self.sample.t <= self.params['model_timeout_s']
        tau = self.supervisor.command(t, fresh, self.estop.engaged,
                                      lambda: self.controller.step(t, self.sample, q, qd), qd)
        msg = Float64MultiArray()
        msg.data = tau.tolist()
        self.pub.publish(msg)
        self.commands += 1
        self.stats.record(stamp_ns * 1e-9, stamp_ns * 1e-9, stamp_ns * 1e-9)   # state periods

    def diagnostics(self):
        mode = self.supervisor.mode if self.sample is not None else 'waiting for the model'
        values = {'mode': mode if mode in ('running', 'waiting for the model') else
                  f'SAFE TORQUE ({mode})', 'safe_mode_entries': self.supervisor.safe_entries,
                  'estop_engaged': self.estop.engaged, 'commands': self.commands,
                  'scheduling': self.scheduling, 'input_scheduling': self.inputs.scheduling}
        for topic, rejects in self.rejects.items():
            values.update(rejects.summary(topic))
        for name, when in self.received.items():
            values[f'{name}_age_ms'] = 'never' if when is None else \
                1e3 * (time.monotonic() - when)
        summary = self.stats.summary()
        values.update({f'state_{k}': v for k, v in summary.items()
                       if k in ('rate_hz', 'period_p50_ms', 'period_p99_ms', 'period_max_ms')})
        return values

    def close(self):
        self.inputs.close()


def main(args=None):
    return run_node(JointControllerNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
