"""joint_controller: loop 2, the fast loop of the configured controller (Eq 54's PID by default;
core/loops/controller.py, core/control/laws.py).

Runs once per plant state (/joint_states, joints matched by name): the command goes out as
soon as the state is in, which keeps the state-to-command latency at one round trip. Uses the
latest /exo/model_state tick, evaluated at the state's stamp; in lockstep each state waits,
in order, for the tick that its step needs, so the graph computes exactly what the offline
simulator does. Publishes /effort_controller/commands (N m, configured joint order), and
after every liveness_ratio commands their count on /liveness_controller/commands: a driver
behind a JointGroupEffortController, which holds the last command for ever, tells from that
count that this node still runs (docs/hardware.md). With driver_liveness it watches the
driver's count of measurements (/driver_liveness_broadcaster/joint_states) and answers states
with the safe torque once that count has stood still for max_state_age_s.
States, ticks and commands are taken and published as serialized bytes, in one input
thread, or in a container with the plant and the model node in the threads that publish
them.

Safety, on its own so that it holds with a real driver (docs/safety.md), lives in the loop:
every input is checked and dropped with a count per reason; safe mode (the torque -D qd) on a
stale model tick, a gap in the states or the e-stop (/exo/estop, latched until
~/reset_estop); control resumes with the integral reset and the torque ramped in, after a
long safe period from a reference model restarted at the measured pose (/exo/model_restart).
The operating mode (track, hold, gravity_compensation, zero_torque: core/control/modes.py) is
switched with ~/set_mode/<mode> (std_srvs/Trigger), ramped.

At run time only the running law's gains can change (and with kp and kv the hold mode's,
which takes them): each change is validated, and refused where the fast stability check
(core/tuning/runtime_check.py) calls the sampled loop unstable, or else applied at once; the
other controllers' gains are read-only, as every other parameter is.
"""
import time

from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from exo_rmrctc.core.loops.controller import ControllerLoop
from exo_rmrctc.core.loops.schedule import schedule_from
from exo_rmrctc.core.run_setup import build_setup
from exo_rmrctc.core.run_setup import model_subject
from exo_rmrctc.core.tuning.runtime_check import RuntimeCheck
from exo_rmrctc.io import cdr
from exo_rmrctc.io import cdr_fixed
from exo_rmrctc.io import node_table
from exo_rmrctc.io import topics
from exo_rmrctc.ros.diagnostics import Diagnostics
from exo_rmrctc.ros.diagnostics import WarningThrottle
from exo_rmrctc.ros.estop import estop_interface
from exo_rmrctc.ros.input_thread import InputThread
from exo_rmrctc.ros.local_bus import BusPublisher
from exo_rmrctc.ros.parameters import config_for
from exo_rmrctc.ros.parameters import declare_parameters
from exo_rmrctc.ros.parameters import fix_parameters
from exo_rmrctc.ros.parameters import run_time_callbacks
from exo_rmrctc.ros.parameters import writable
from exo_rmrctc.ros.qos import input_profile
from exo_rmrctc.ros.qos import qos_profile
from exo_rmrctc.ros.run import run_node


class JointControllerNode(Node):
    SPEC = node_table.node('joint_controller')

    def __init__(self):
        super().__init__(self.SPEC.name)
        p = self.params = declare_parameters(self, 'joint_controller')
        self.loop = ControllerLoop(p, build_setup(config_for('joint_controller', p)),
                                   schedule_from(p))
        n = self.loop.n
        self.state_codec = topics.joint_state_codec(p['joints'])
        self.model_codec = topics.by_name(topics.MODEL_STATE).codec(n)
        self.command_codec = topics.by_name(topics.COMMANDS).codec(n)
        self.restart_codec = topics.by_name(topics.MODEL_RESTART).codec(n)
        self.liveness_codec = topics.by_name(topics.LIVENESS).codec(n)
        self.driver_codec = cdr_fixed.JointStateCodec([topics.DRIVER_NAME],
                                                      frame_id=topics.STATE_FRAME)
        self.liveness_ratio = p['liveness_ratio']
        self.sent = 0
        self.received = {'joint_states': None, 'model_state': None}
        self.warn = WarningThrottle(self)
        qos = qos_profile(topics.COMMANDS)
        self.pub = BusPublisher(self, Float64MultiArray, topics.COMMANDS, qos)
        self.restart_pub = BusPublisher(self, Float64MultiArray, topics.MODEL_RESTART, qos)
        self.liveness_pub = BusPublisher(self, Float64MultiArray, topics.LIVENESS, qos)
        # in a container with the plant and the model node, each state is answered in the
        # thread that published it (no wake-up per state), and a model tick in the model
        # node's thread (in lockstep, the tick a waiting state needs answers it there)
        self.inputs = InputThread(self, p['realtime_priority'], inline=True)
        self.inputs.add(JointState, topics.JOINT_STATES, self.on_state,
                        input_profile(topics.JOINT_STATES))
        self.inputs.add(Float64MultiArray, topics.MODEL_STATE, self.on_model,
                        input_profile(topics.MODEL_STATE))
        self.inputs.add(JointState, topics.DRIVER_LIVENESS, self.on_driver_liveness,
                        input_profile(topics.DRIVER_LIVENESS))
        # run time: the running law's gains, checked, then applied; the rest read-only
        law = self.loop.law
        self.short = {name: short for name, short in zip(law.gains, ('kp', 'ki', 'kv'))
                      if name}
        fix_parameters(self, sorted(set(writable('joint_controller')) - set(self.short)),
                       f'not a gain of the running controller, {law.name}')
        self.check = RuntimeCheck(law.sampled_loop, law.gains, p, model_subject(p))
        run_time_callbacks(self, 'joint_controller', p, self.check.refusal, self.set_gains)
        # the reset also clears a latched following-error fault
        estop_interface(self, self.loop.estop, reset=self.loop.reset)
        for service in topics.SET_MODE:
            self.create_service(Trigger, f'~/{service}', self._mode_service(service))
        # judged on this node's clock, as its states are, so that states that stopped show
        Diagnostics(self, self.diagnostics, lambda: self.loop.status(time.time_ns()))
        self.inputs.start()

    def set_gains(self, changed):
        """Apply checked gains: the law's, and kp, kv to the hold mode where they are the
        law's (in place: the loop's thread reads them at its next state)."""
        self.loop.controller.set_gains(**{self.short[name]: value
                                          for name, value in changed.items()})
        if self.check.hold:
            for name in ('kp', 'kv'):
                if name in changed:
                    getattr(self.loop.modes, name)[:] = changed[name]

    def _mode_service(self, service):
        mode = service.split('/')[1]

        def on_call(_request, response):
            response.success, response.message = self.loop.request_mode(mode)
            self.get_logger().warning(f'set_mode: {response.message}')
            return response
        return on_call

    def _answer(self, topic, out):
        """Publish what the loop's Answer holds, and say what went wrong."""
        if out.reject is not None:
            self.warn.warning((topic, out.reject), f'{topic} rejected: {out.reject}')
            return
        self.received[topic] = time.monotonic()
        if out.dropped:
            self.warn.warning('no_model_tick', 'joint states dropped: the model tick of their '
                              'step never came ('
                              f"{self.loop.rejects['joint_states'].counts['no_model_tick']} in "
                              'all)')
        if out.faults:
            self.get_logger().error(
                'following error beyond max_following_error_deg: the safe torque holds, then '
                "the model restarts from the measured pose (a host too slow for the loop's "
                'gains?)')
        if out.restart is not None:
            stamp_ns, q, qd, repeat = out.restart
            if not repeat:
                self.get_logger().warning('leaving a long safe period: the reference model '
                                          'restarts from the measured pose')
            else:
                self.warn.warning('model_restart', 'the reference model has not restarted '
                                  'yet: asking again')
            self.restart_pub.publish(self.restart_codec.encode(
                stamp_ns * 1e-9, {'position': q, 'velocity': qd}))
        for _stamp_ns, tau in out.commands:
            self.pub.publish(self.command_codec.encode(tau))
            self.sent += 1
            if self.sent % self.liveness_ratio == 0:
                self.liveness_pub.publish(self.liveness_codec.encode((float(self.sent),)))

    def on_model(self, data):
        self._answer('model_state', self.loop.on_model(*self.model_codec.decode(data)))

    def on_driver_liveness(self, data):
        try:
            _stamp_ns, names, count, _qd, _effort = self.driver_codec.decode(data)
            if names is not None:        # a broadcaster of several entries: ours by name
                count = count[list(names).index(topics.DRIVER_NAME)]
            else:
                count = count[0]
        except cdr.MALFORMED:
            return
        self.loop.on_driver_liveness(count, time.time_ns())

    def on_state(self, data):
        try:
            stamp_ns, names, q, qd, effort = self.state_codec.decode(data)
        except cdr.MALFORMED:
            return self._answer('joint_states', self.loop.reject('joint_states', 'malformed'))
        self._answer('joint_states', self.loop.on_state(stamp_ns, names, q, qd, time.time_ns(),
                                                        effort))

    def diagnostics(self):
        values = self.loop.diagnostics()
        values['input_scheduling'] = self.inputs.scheduling
        for name, when in self.received.items():
            values[f'{name}_age_ms'] = 'never' if when is None else \
                1e3 * (time.monotonic() - when)
        return values

    def close(self):
        self.inputs.close()


def main(args=None):
    return run_node(JointControllerNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
