"""model_node: loop 1, the reference model of the configured controller (core/loops/model.py).

Ticks on the model grid (model_rate_ratio base periods, 100 Hz by default; every base period
for mrctc and ctc) as reference stamps pass it, and publishes each tick's state, held
acceleration, tau_M and mass matrix on /exo/model_state (for ctc, the reference itself). A
tick uses the latest reference, moved to the tick time with its own velocity and acceleration;
ticks missed in real time are stepped in turn, so the model's time never slips. References are
taken and ticks published as serialized bytes, in one thread, which also watches for a stale
reference.

Safety (docs/safety.md): a reference is dropped (counted per reason) unless it has the right
length, is finite, in range and newer than the last; positions outside the ranges of motion
are clamped to them (counted). In real time, with no valid reference for
reference_timeout_s the model holds its last position at rest, on its own clock, until
references return. On /exo/model_restart (the joint controller, leaving a long safe period)
it restarts from the measured pose and rejoins the reference over rejoin_s.

At run time kp and kv can change: refused where the reference model's sampled loop would be
unstable (core/tuning/runtime_check.model_refusal), else applied at once; with ctc, which runs
no model, they are read-only, as every other parameter is.
"""
import time

from rclpy.node import Node
from std_msgs.msg import Float64MultiArray

from exo_rmrctc.core.control.laws import by_name
from exo_rmrctc.core.loops.model import ModelLoop
from exo_rmrctc.core.loops.schedule import schedule_from
from exo_rmrctc.core.run_setup import build_setup
from exo_rmrctc.core.tuning.runtime_check import model_refusal
from exo_rmrctc.io import node_table
from exo_rmrctc.io import topics
from exo_rmrctc.ros.diagnostics import Diagnostics
from exo_rmrctc.ros.diagnostics import WarningThrottle
from exo_rmrctc.ros.input_thread import InputThread
from exo_rmrctc.ros.local_bus import BusPublisher
from exo_rmrctc.ros.parameters import config_for
from exo_rmrctc.ros.parameters import declare_parameters
from exo_rmrctc.ros.parameters import fix_parameters
from exo_rmrctc.ros.parameters import run_time_callbacks
from exo_rmrctc.ros.qos import input_profile
from exo_rmrctc.ros.qos import qos_profile
from exo_rmrctc.ros.run import run_node

# Loop 1 feeds the 1 kHz loop: its thread runs just below it, so that its ticks are not
# queued behind normal work on a busy host.
PRIORITY_BELOW = 5


class ModelNode(Node):
    SPEC = node_table.node('model_node')

    def __init__(self):
        super().__init__(self.SPEC.name)
        p = self.params = declare_parameters(self, 'model_node')
        self.loop = ModelLoop(p, build_setup(config_for('model_node', p)).model,
                              schedule_from(p))
        n = self.loop.n
        self.reference_codec = topics.by_name(topics.REFERENCE).codec(n)
        self.tick_codec = topics.by_name(topics.MODEL_STATE).codec(n)
        self.restart_codec = topics.by_name(topics.MODEL_RESTART).codec(n)
        self.warn = WarningThrottle(self)
        self.holding = False
        qos = qos_profile(topics.MODEL_STATE)
        self.pub = BusPublisher(self, Float64MultiArray, topics.MODEL_STATE, qos)
        priority = max(0, p['realtime_priority'] - PRIORITY_BELOW) \
            if p['realtime_priority'] else 0
        # the stale reference is watched where the schedule has a reference timeout
        self.inputs = InputThread(self, priority, tick=None if self.loop.timeout is None
                                  else (self.loop.period_ns * 1e-9, self.watch_reference))
        # restarts first: one that came with a reference applies to the ticks it makes
        self.inputs.add(Float64MultiArray, topics.MODEL_RESTART, self.on_restart,
                        input_profile(topics.MODEL_RESTART))
        self.inputs.add(Float64MultiArray, topics.REFERENCE, self.on_reference,
                        input_profile(topics.REFERENCE))
        period = self.loop.period_ns * 1e-9
        if by_name(p['controller']).model == 'pass':
            fix_parameters(self, ('kp', 'kv'), f'{p["controller"]} runs no reference model')
        run_time_callbacks(self, 'model_node', p, lambda new, changed: model_refusal(
            new['kp'], new['kv'], period, changed), self.loop.set_gains)
        Diagnostics(self, self.diagnostics, lambda: self.loop.status(time.monotonic()))
        self.inputs.start()

    def publish(self, ticks):
        for tick_ns, s in ticks:
            blocks = {'position': s.q, 'velocity': s.qd, 'acceleration': s.qdd, 'effort': s.tau}
            if s.mass is not None:          # (CTC's reference passed on has none)
                blocks['mass'] = s.mass
            self.pub.publish(self.tick_codec.encode(tick_ns * 1e-9, blocks))

    def on_reference(self, data):
        ref, reason = self.reference_codec.decode(data)
        ticks, reason, clamped = self.loop.on_reference(ref, time.monotonic(), reason)
        if reason is not None:
            self.warn.warning(reason, f'reference rejected: {reason}')
            return
        if clamped:
            self.warn.warning('clamped', 'reference outside the range of motion: clamped')
        if self.holding:
            self.get_logger().info('reference back: following it')
            self.holding = False
        self.publish(ticks)

    def on_restart(self, data):
        reason = self.loop.on_restart(*self.restart_codec.decode(data))
        if reason is not None:
            self.warn.warning(reason, f'restart rejected: {reason}')
        else:
            self.get_logger().warning('restart from the measured pose: rejoining the '
                                      'reference')

    def watch_reference(self):
        ticks = self.loop.watch(time.time_ns(), time.monotonic())
        if ticks and not self.holding:
            self.holding = True
            self.get_logger().warning('reference stale: holding the model at rest')
        self.publish(ticks)

    def diagnostics(self):
        values = self.loop.diagnostics(time.monotonic())
        values['input_scheduling'] = self.inputs.scheduling
        return values

    def close(self):
        self.inputs.close()


def main(args=None):
    return run_node(ModelNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
