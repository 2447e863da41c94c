"""plant_simulator: the emulated exoskeleton (core.plant.Plant) at the base rate.

Publishes /joint_states as a joint_state_broadcaster would and takes
/effort_controller/commands as a JointGroupEffortController's hardware would, so a real
driver can take its place. Real time: an absolute-deadline loop integrates the time since
its last cycle with the latest command, then publishes the state. Lockstep (`lockstep: true`):
publishes the state at t_k (and /clock), and when the command computed from it arrives,
integrates [t_k, t_k+1] in that callback and publishes the next state.

Safety, as a careful driver behaves (docs/safety.md): a command is used only if it has the
configured length, is finite and within ten times the largest effort limit (else dropped and
counted per reason); with no valid command for command_timeout_s (real time), or with the
e-stop engaged (/exo/estop, latched until ~/reset_estop), the actuators apply the safe torque
-D qd. The plant models the end stops.
"""
import threading
import time

from builtin_interfaces.msg import Time
import numpy as np
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from exo_rmrctc.core import safety
from exo_rmrctc.core.plant import Plant
from exo_rmrctc.core.simulator import build_setup
from exo_rmrctc.nodes.common import config_for
from exo_rmrctc.nodes.common import DeadlineLoop
from exo_rmrctc.nodes.common import declare_parameters
from exo_rmrctc.nodes.common import Diagnostics
from exo_rmrctc.nodes.common import estop_interface
from exo_rmrctc.nodes.common import Histogram
from exo_rmrctc.nodes.common import labelled_array
from exo_rmrctc.nodes.common import now_ns
from exo_rmrctc.nodes.common import QOS
from exo_rmrctc.nodes.common import run_node
from exo_rmrctc.nodes.common import set_realtime_priority
from exo_rmrctc.nodes.common import WarningThrottle
from exo_rmrctc.nodes.input_thread import InputThread

MAX_STEP = 10   # periods: the longest stall integrated as elapsed time
LOOP_PRIORITY_ABOVE = 5


def _age_ms(received):
    return 'never' if received is None else 1e3 * (time.monotonic() - received)


def loop_priority(priority):
    """The deadline thread's SCHED_FIFO priority: LOOP_PRIORITY_ABOVE over the node's other
    threads, which share the cores with the controller's at the same `priority`."""
    return min(99, priority + LOOP_PRIORITY_ABOVE) if priority > 0 else 0


class PlantSimulator(Node):

    def __init__(self):
        super().__init__('plant_simulator')
        p = self.params = declare_parameters(self, 'plant_simulator')
        setup = build_setup(config_for('plant_simulator', p))
        self.names = list(p['joints'])
        self.dt = p['base_period_s']
        self.dt_ns = int(round(self.dt * 1e9))
        self.plant = Plant(setup.plant_model, setup.plant_friction, self.dt, p['effort_limit'],
                           p['substeps_min'], end_stops=p['end_stops'])
        q0, qd0, _ = setup.trajectory.sample_at(0.0)
        self.plant.reset(q0, qd0)
        self.plant.warm_up()
        self.command = np.zeros(len(self.names))
        self.commands = 0
        self.rejects = safety.Rejects()
        self.warn = WarningThrottle(self)
        self.command_bound = 10.0 * float(np.max(p['effort_limit']))
        self.watchdog = safety.Watchdog(p['command_timeout_s'])
        self.estop = safety.EStop()
        self.safe_damping = np.asarray(p['safe_damping'], dtype=float)
        self.safe_reason = None
        self.ramp = safety.Ramp(p['resume_ramp_s'])
        self.waiting = False
        self.started = threading.Event()
        if not p['start_paused']:
            self.started.set()
        self.latency = Histogram()      # state published -> its command received (s)
        self._state_sent = None
        self._last_ns = 0
        self.command_received = None
        self.sim_time_ns = 0
        self.state_pub = self.create_publisher(JointState, '/joint_states', QOS)
        self.friction_pub = self.create_publisher(Float64MultiArray,
                                                  '/exo/plant/friction_torque', QOS)
        self.clock_pub = self.create_publisher(Clock, '/clock', QOS) if p['lockstep'] else None
        # commands: in lockstep each one steps the plant in this thread
        self.inputs = InputThread(self, p['realtime_priority'])
        self.inputs.add(Float64MultiArray, '/effort_controller/commands', self.on_command, QOS)
        self.create_service(Trigger, '~/start', self.on_start)
        self.estop_step = None       # lockstep: the step at which the e-stop arrived
        estop_interface(self, self.estop, on_engage=lambda: setattr(self, 'estop_step',
                                                                    self.step_k))
        self.step_k = 0
        self.end_ns = int(round(p['duration_s'] * 1e9))
        # the executor thread (start, e-stop, diagnostics) and the middleware's threads
        self.scheduling = set_realtime_priority(p['realtime_priority'], all_threads=True)
        if not self.scheduling.startswith('SCHED'):
            self.get_logger().warning(f'scheduling: {self.scheduling}')
        Diagnostics(self, self.diagnostics)
        self.inputs.start()
        if p['lockstep']:
            self.loop = None
        else:
            # the leg's clock: above every other thread of the graph, as hardware would be
            self.loop = DeadlineLoop(self.dt, self.cycle, catch_up=False,
                                     priority=loop_priority(p['realtime_priority']))
            self.loop.start()

    def on_start(self, _request, response):
        first = not self.started.is_set()
        self.started.set()
        if first and self.params['lockstep']:
            self.publish_step()
        response.success = True
        response.message = 'plant running'
        return response

    def on_command(self, msg):
        data = np.asarray(msg.data, dtype=float)
        reason = safety.check_array(data, len(self.names), self.command_bound)
        if reason is not None:
            self.rejects.add(reason)
            self.warn.warning(reason, f'command rejected: {reason}')
            return
        if self._state_sent is not None:
            self.latency.add(time.monotonic() - self._state_sent)
        self.command = data
        self.commands += 1
        self.command_received = time.monotonic()
        self.watchdog.feed(self.command_received)
        if self.params['lockstep'] and self.started.is_set() and self.waiting:
            # lockstep: the command for step k is in, integrate [t_k, t_k+1], publish k + 1
            # (time stands still without commands, so only the e-stop applies here)
            self.plant.step(self.actuator_torque(self.command, timed_out=False))
            if self.step_k % self.params['friction_ratio'] == 0:
                self.publish_friction(self.step_k * self.dt_ns)
            self.step_k += 1
            self.publish_step()

    def publish_state(self, stamp_ns):
        msg = JointState()
        msg.header.stamp = Time(sec=stamp_ns // 1_000_000_000, nanosec=stamp_ns % 1_000_000_000)
        msg.name = self.names
        msg.position = self.plant.q.tolist()
        msg.velocity = self.plant.qd.tolist()
        msg.effort = self.plant.applied.tolist()
        self._state_sent = time.monotonic()
        self.state_pub.publish(msg)

    def publish_friction(self, stamp_ns):
        self.friction_pub.publish(labelled_array(stamp_ns * 1e-9,
                                                 [self.plant.friction_torque], ()))

    def actuator_torque(self, command, timed_out):
        """The command, or the safe torque under the e-stop or a command timeout; commands
        that return after either ramp in from the safe torque over resume_ramp_s."""
        reason = 'e-stop' if self.estop.engaged else 'command timeout' if timed_out else None
        if reason is None and self.safe_reason is None and self.ramp.since is None:
            return command                    # the common case, on the hot path: no work
        safe = safety.damping_torque(self.plant.qd, self.safe_damping, self.plant.effort_limit)
        # the ramp runs on the plant's time: sim time in lockstep, so that it is deterministic
        now = self.step_k * self.dt if self.params['lockstep'] else time.monotonic()
        if reason != self.safe_reason:
            if reason:
                self.get_logger().warning(f'safe torque: {reason}')
            else:
                self.get_logger().info('commands valid again: ramping them in')
                self.ramp.restart(now)
            self.safe_reason = reason
        if reason is not None:
            return safe
        return self.ramp.blend(now, command, safe)

    def cycle(self, k):
        """Real time: integrate the time since the last cycle with the latest command, held,
        and publish. After a stall the leg has moved for the whole stall, as a real one would
        (capped at MAX_STEP periods), in steps of at most one period: the controller sees one
        state per cycle."""
        stamp = now_ns(self)
        if self.started.is_set():
            elapsed = (stamp - self._last_ns) * 1e-9 if self._last_ns else self.dt
            elapsed = min(max(elapsed, 0.1 * self.dt), MAX_STEP * self.dt)
            timed_out = self.watchdog.expired(time.monotonic())
            steps = max(1, int(round(elapsed / self.dt)))
            for _ in range(steps):
                self.plant.step(self.actuator_torque(self.command, timed_out), elapsed / steps)
            if k % self.params['friction_ratio'] == 0:
                self.publish_friction(self._last_ns or stamp - self.dt_ns)
        self._last_ns = stamp
        self.publish_state(stamp)

    def publish_step(self):
        """Lockstep: /clock (every clock_ratio steps) and the state at t_k; then wait for the
        command computed from it, unless the run has reached duration_s."""
        t_ns = self.step_k * self.dt_ns
        self.sim_time_ns = t_ns
        if self.step_k % self.params['clock_ratio'] == 0:
            self.clock_pub.publish(Clock(clock=Time(sec=t_ns // 1_000_000_000,
                                                    nanosec=t_ns % 1_000_000_000)))
        self.waiting = not (self.end_ns and t_ns >= self.end_ns)
        self.publish_state(t_ns)

    def diagnostics(self):
        values = {'mode': ('lockstep' if self.params['lockstep'] else 'realtime')
                  + ('' if self.started.is_set() else ', paused')
                  + (f', SAFE TORQUE ({self.safe_reason})' if self.safe_reason else ''),
                  'estop_engaged': self.estop.engaged, 'estop_engagements':
                  self.estop.engagements, 'estop_step': self.estop_step
                  if self.estop_step is not None and self.params['lockstep'] else 'n/a',
                  'command_timeouts': self.watchdog.expirations,
                  'commands_received': self.commands,
                  'rejected_messages': self.rejects.total, **self.rejects.summary('commands'),
                  'plant_substeps': self.plant.substeps, 'scheduling': self.scheduling,
                  'command_age_ms': _age_ms(self.command_received),
                  'input_scheduling': self.inputs.scheduling}
        if self.loop is not None:
            values.update(self.loop.stats.summary())
            values['loop_scheduling'] = self.loop.scheduling
        else:
            values['sim_time_s'] = self.sim_time_ns * 1e-9
        if self.latency.n:
            values['state_to_command_p50_ms'] = 1e3 * self.latency.percentile(50)
            values['state_to_command_p99_ms'] = 1e3 * self.latency.percentile(99)
        return values

    def close(self):
        if self.loop is not None:
            self.loop.stop()
        self.inputs.close()


def main(args=None):
    return run_node(PlantSimulator, args)


if __name__ == '__main__':
    raise SystemExit(main())
