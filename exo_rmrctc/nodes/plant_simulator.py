"""plant_simulator: the emulated exoskeleton (core/loops/plant.py) at the base rate.

Publishes /joint_states as a joint_state_broadcaster would, its URDF on /robot_description
(latched) as robot_state_publisher does, and takes /effort_controller/commands as a
JointGroupEffortController's hardware would, so a real driver can take its place; it also
takes the commands as a JointState on /exo/joint_commands, as a topic-based ros2_control
hardware interface sends them, so a controller_manager can drive it (docs/hardware.md).
Behind one (`behind_controller_manager`) it takes that input alone, watches the joint
controller's /liveness_controller/commands (a JointGroupEffortController holds the last
command, and topic-based hardware sends it again at every cycle, so only that count tells a
dead controller), and publishes no /robot_description (the controller_manager's URDF is the
user's). It publishes the count of its measurements on /driver_liveness_broadcaster/
joint_states at the model rate, as a driver's liveness broadcaster would.
Real time: an absolute-deadline thread collects the commands that
arrived since its last cycle, integrates the time since then with the latest one, and
publishes the state. Lockstep (`lockstep: true`): publishes the state at t_k (and /clock),
and when the command computed from it arrives, integrates [t_k, t_k+1] in the input thread
and publishes the next state. Every message of the 1 kHz path is taken and published as
serialized bytes.

Safety, as a careful driver behaves (docs/safety.md), is the loop's ActuatorGuard
(core/safety/actuator_guard.py), which a real driver reuses: checked commands, the command
watchdog, the latched e-stop (/exo/estop, until ~/reset_estop), the operator heartbeat
(/exo/heartbeat, with heartbeat_timeout_s), the effort limits, the I^2 t guard and the fade
of outward torque near the end stops. The physics is the `engine` parameter's
(core/plants/engines.py).

The 1 kHz path logs nothing: rclpy's first log call in a process finds its caller's source
through inspect, a whole scan of the loaded modules, and would stall the cycle that made it.
The loop records its mode changes and refused commands; an executor timer logs them
(log_events), and the node's first log line, at its start, leaves that scan done for the
executor's later calls too.
"""
import time

from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_msgs.msg import String
from std_srvs.srv import Trigger

from exo_rmrctc.core.loops.plant import PlantLoop
from exo_rmrctc.core.loops.schedule import schedule_from
from exo_rmrctc.core.run_setup import build_setup
from exo_rmrctc.core.run_setup import plant_description
from exo_rmrctc.core.safety.health import periods_status
from exo_rmrctc.core.safety.health import Recent
from exo_rmrctc.core.safety.health import worst
from exo_rmrctc.io import cdr
from exo_rmrctc.io import cdr_fixed
from exo_rmrctc.io import node_table
from exo_rmrctc.io import topics
from exo_rmrctc.ros.diagnostics import Diagnostics
from exo_rmrctc.ros.diagnostics import WarningThrottle
from exo_rmrctc.ros.estop import estop_interface
from exo_rmrctc.ros.estop import heartbeat_interface
from exo_rmrctc.ros.input_thread import InputThread
from exo_rmrctc.ros.input_thread import MAX_TAKES
from exo_rmrctc.ros.input_thread import received_monotonic
from exo_rmrctc.ros.input_thread import subscribe_raw
from exo_rmrctc.ros.local_bus import BusPublisher
from exo_rmrctc.ros.parameters import config_for
from exo_rmrctc.ros.parameters import declare_parameters
from exo_rmrctc.ros.qos import input_profile
from exo_rmrctc.ros.qos import qos_profile
from exo_rmrctc.ros.run import run_node
from exo_rmrctc.ros.scheduling import DeadlineLoop

LOOP_PRIORITY_ABOVE = 5
LOG_PERIOD_S = 0.1      # how often the executor logs what the loop recorded
# a liveness broadcaster of a GPIO state interface: no velocity, no effort (joint_state_
# broadcaster fills what an entry lacks with NaN)
_NAN = (float('nan'),)


def loop_priority(priority):
    """The deadline thread's SCHED_FIFO priority: LOOP_PRIORITY_ABOVE over the node's other
    threads, which share the cores with the controller's at the same `priority`."""
    return min(99, priority + LOOP_PRIORITY_ABOVE) if priority > 0 else 0


class PlantSimulator(Node):
    SPEC = node_table.node('plant_simulator')

    def __init__(self):
        super().__init__(self.SPEC.name)
        p = self.params = declare_parameters(self, 'plant_simulator')
        setup = build_setup(config_for('plant_simulator', p))
        schedule = schedule_from(p)
        self.loop = PlantLoop(p, setup, schedule)
        n = self.loop.n
        self.state_codec = topics.joint_state_codec(p['joints'])
        self.command_codec = topics.by_name(topics.COMMANDS).codec(n)
        self.joint_command_codec = topics.joint_command_codec(p['joints'])
        self.friction_codec = topics.by_name(topics.FRICTION).codec(n)
        self.liveness_codec = topics.by_name(topics.LIVENESS).codec(n)
        self.measured_codec = cdr_fixed.JointStateCodec([topics.DRIVER_NAME],
                                                        frame_id=topics.STATE_FRAME)
        self.behind = p['behind_controller_manager']
        self.liveness_ratio = int(p['model_rate_ratio'])
        self.measurements = 0
        self.warn = WarningThrottle(self)
        qos = qos_profile(topics.JOINT_STATES)
        self.state_pub = BusPublisher(self, JointState, topics.JOINT_STATES, qos)
        self.friction_pub = BusPublisher(self, Float64MultiArray, topics.FRICTION, qos)
        # the leg's URDF, latched, as robot_state_publisher offers it: viewers and the
        # recorder's /tf take it from here
        self.measured_pub = BusPublisher(self, JointState, topics.DRIVER_LIVENESS, qos)
        self.description_pub = self.create_publisher(
            String, topics.ROBOT_DESCRIPTION, qos_profile(topics.ROBOT_DESCRIPTION))
        if not self.behind:
            self.description_pub.publish(cdr.encode_string(plant_description(setup)))
        self.create_service(Trigger, '~/start', self.on_start)
        guard = self.loop.guard
        estop_interface(self, self.loop.estop, on_engage=self.loop.on_estop,
                        reset=lambda: guard.reset(time.monotonic()))
        heartbeat_interface(self, guard)
        self.recent = Recent()
        Diagnostics(self, self.diagnostics, self.status)
        self.create_timer(LOG_PERIOD_S, self.log_events)
        self.get_logger().info(
            f'plant ready ({schedule.name}; command timeout '
            + (f'{p["command_timeout_s"]:g} s)' if self.loop.watched else 'off)'))
        self.clock_pub = self.deadline = self.inputs = None
        if schedule.publishes_clock:
            # the clock master: each command steps the plant, in this thread
            self.clock_pub = BusPublisher(self, Clock, topics.CLOCK, qos)
            self.inputs = InputThread(self, p['realtime_priority'])
            self.inputs.add(Float64MultiArray, topics.COMMANDS, self.on_command,
                            input_profile(topics.COMMANDS), info=True)
            self.inputs.add(JointState, topics.JOINT_COMMANDS, self.on_joint_command,
                            input_profile(topics.JOINT_COMMANDS), info=True)
            self.inputs.add(Float64MultiArray, topics.LIVENESS, self.on_liveness,
                            input_profile(topics.LIVENESS), info=True)
            self.inputs.start()
        else:
            # the leg's clock: above every other thread of the graph, as hardware would be;
            # it takes the commands itself at each cycle, so no thread wakes per command
            self.commands_in = subscribe_raw(self, Float64MultiArray, topics.COMMANDS,
                                             input_profile(topics.COMMANDS))
            self.joint_commands_in = subscribe_raw(self, JointState, topics.JOINT_COMMANDS,
                                                   input_profile(topics.JOINT_COMMANDS))
            self.liveness_in = subscribe_raw(self, Float64MultiArray, topics.LIVENESS,
                                             input_profile(topics.LIVENESS))
            self.deadline = DeadlineLoop(self.loop.dt, self.cycle, catch_up=False,
                                         priority=loop_priority(p['realtime_priority']),
                                         name='plant cycles')
            self.deadline.start()

    def on_start(self, _request, response):
        if self.loop.start() and self.clock_pub is not None:     # the first lockstep step
            self.publish_step()
        response.success = True
        response.message = 'plant running'
        return response

    def on_command(self, data, info, codec=None):
        if self.behind and codec is None:
            # behind a controller_manager its commands are the only ones: the joint
            # controller's own reach the leg through it, or not at all
            self.loop.bypassed += 1
            return
        values, reason = (codec or self.command_codec).decode(data)
        received_ns = info['received_timestamp']
        mono_s, received_s = received_monotonic(received_ns)
        reason, stepped = self.loop.on_command(values, received_ns, mono_s, reason, received_s)
        if reason is None and stepped is not None:
            if self.loop.friction_due(stepped):
                self.publish_friction(stepped * self.loop.dt_ns)
            self.publish_step()

    def on_joint_command(self, data, info):
        self.on_command(data, info, self.joint_command_codec)

    def on_liveness(self, data, info):
        values, reason = self.liveness_codec.decode(data)
        if reason is None:
            mono_s, received_s = received_monotonic(info['received_timestamp'])
            self.loop.guard.on_liveness(values[0], mono_s, received_s)

    def publish_state(self, stamp_ns):
        q, qd = self.loop.measured()
        data = self.state_codec.encode(stamp_ns, q, qd, self.loop.plant.applied)
        self.loop.state_sent(time.time_ns())
        self.state_pub.publish(data)
        self.measurements += 1
        if self.measurements % self.liveness_ratio == 0:
            self.measured_pub.publish(self.measured_codec.encode(
                stamp_ns, (float(self.measurements),), _NAN, _NAN))

    def publish_friction(self, stamp_ns):
        self.friction_pub.publish(self.friction_codec.encode(
            stamp_ns * 1e-9, {'friction': self.loop.plant.friction_torque}))

    def publish_step(self):
        t_ns, clock = self.loop.publish_step()
        if clock:
            self.clock_pub.publish(cdr.encode_clock(t_ns))
        self.publish_state(t_ns)

    def cycle(self, k):
        # the commands that arrived since the last cycle, of either form
        for source, take in ((self.commands_in, self.on_command),
                             (self.joint_commands_in, self.on_joint_command),
                             (self.liveness_in, self.on_liveness)):
            for _ in range(MAX_TAKES):
                taken = source.take()
                if taken is None:
                    break
                take(*taken)
        stamp = time.time_ns()
        friction_ns = self.loop.cycle(stamp, time.monotonic(), k)
        if friction_ns is not None:
            self.publish_friction(friction_ns)
        self.publish_state(stamp)

    def log_events(self):
        """Log what the loop recorded since the last call (PlantLoop.take_events), here in
        the executor's thread: each change of the actuators' mode, and the refused commands
        per reason once a second."""
        changes, refused = self.loop.take_events()
        for _t, mode, why in changes:
            self.get_logger().warning(f'actuators: {mode}' + (f' ({why})' if why else ''))
        for reason, n in refused.items():
            self.warn.warning(reason, f'command rejected: {reason}'
                              + (f' ({n} since the last log)' if n > 1 else ''))

    def status(self):
        own = self.loop.status(time.monotonic())
        if self.deadline is None:
            return own
        return worst(own, periods_status(self.deadline.stats, self.recent))

    def diagnostics(self):
        values = self.loop.diagnostics(time.monotonic())
        if self.deadline is not None:
            values.update(self.deadline.stats.summary())
            values['loop_scheduling'] = self.deadline.scheduling
        else:
            values['input_scheduling'] = self.inputs.scheduling
        return values

    def parent_lost(self):
        """The launcher is gone (ros.run.ParentWatch): the safe torque until the end."""
        self.loop.guard.stop()

    def close(self):
        if self.deadline is not None:
            self.deadline.stop()
            self.commands_in.destroy()
            self.joint_commands_in.destroy()
            self.liveness_in.destroy()
        if self.inputs is not None:
            self.inputs.close()


def main(args=None):
    return run_node(PlantSimulator, args)


if __name__ == '__main__':
    raise SystemExit(main())
